"""The driver of a design study on Ray: one task per design not yet in the output folder,
rows written as the tasks finish, progress on stderr."""

from __future__ import annotations

import os
import sys
import time
from typing import Any, Dict, Optional, TextIO, Tuple

from ._evaluate import evaluate
from ._spec import Spec, StudyError
from ._store import Store

# The local Ray's object store: the tasks exchange rows of a few hundred bytes.
LOCAL_OBJECT_STORE_BYTES = 100 * 2**20


def _task(spec: Spec, i: int, quick: bool) -> Tuple[Dict[str, Any], int]:
    """A Ray task: design ``i``'s row, and the threads its rayon pool had."""
    row, doc = evaluate(spec, i, quick)
    return row, int(doc["settings"]["threads"])


def _clock(seconds: float) -> str:
    s = int(round(seconds))
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}"


class Progress:
    """Designs done / total, failures and the ETA, one line per finished design."""

    def __init__(self, total: int, done: int, stream: TextIO):
        self.total, self.done, self.failed, self.stream = total, done, 0, stream
        self.start, self.first = time.monotonic(), done

    def __call__(self, running: int, note: str = "") -> None:
        elapsed = time.monotonic() - self.start
        finished = self.done - self.first
        left = self.total - self.done - self.failed
        eta = _clock(elapsed / finished * left) if finished else "?"
        line = f"study: {self.done}/{self.total} designs done, {self.failed} failed, {running} in flight, elapsed {_clock(elapsed)}, ETA {eta}"
        print(line + (f" ({note})" if note else ""), file=self.stream, flush=True)


def connect(address: Optional[str]) -> bool:
    """Starts a local Ray on this machine's cores (``address`` None) or joins the cluster at
    ``address`` (``auto``, ``host:port``, ``ray://host:port``), unless this process is already
    connected; True if this call connected."""
    import ray

    if ray.is_initialized():
        return False
    try:
        if address is None:
            ray.init(num_cpus=os.cpu_count(), include_dashboard=False, object_store_memory=LOCAL_OBJECT_STORE_BYTES, log_to_driver=False)
        else:
            ray.init(address=address, log_to_driver=False)
    except (ConnectionError, ValueError, RuntimeError) as e:
        raise StudyError(f"--address {address}: cannot {'start a local Ray' if address is None else 'join the Ray cluster'}: {e}") from None
    return True


def run(
    spec: Spec,
    out: "os.PathLike[str] | str",
    address: Optional[str] = None,
    quick: bool = False,
    stream: Optional[TextIO] = None,
) -> int:
    """Runs the designs of ``spec`` not yet in ``out`` as Ray tasks (each declaring the spec's
    ``resources``: ``num_cpus``, its rayon pool of that many threads, ``memory_gb``,
    ``max_retries``), writing each row as its task finishes; returns the number of designs
    that failed. ``address``: see :func:`connect`; ``stream``: where the progress lines go
    (stderr)."""
    import ray

    store = Store(out, spec, quick)
    started = False
    try:
        store.rebuild_csv()
        total = len(spec.table())
        todo = [i for i in range(total) if i not in store.done()]
        progress = Progress(total, total - len(todo), stream or sys.stderr)
        if not todo:
            progress(0, "nothing to do")
            return 0
        started = connect(address)
        res = spec.resources
        cpus = int(res["num_cpus"])
        task = ray.remote(_task).options(
            name="kinfault-design",
            num_cpus=cpus,
            memory=int(res["memory_gb"] * 2**30),
            max_retries=int(res["max_retries"]),
            runtime_env={"env_vars": {"RAYON_NUM_THREADS": str(cpus)}},
        )
        shared = ray.put(spec)
        pending = {task.remote(shared, i, quick): i for i in todo}
        progress(len(pending), f"{len(todo)} designs submitted, {cpus} CPU each")
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                i = pending.pop(ref)
                try:
                    row, threads = ray.get(ref)
                except Exception as e:  # a design's error, or a task out of retries: reported, not fatal
                    progress.failed += 1
                    progress(len(pending), f"design {i} failed: {str(e).strip().splitlines()[-1]}")
                    continue
                store.write(row)
                progress.done += 1
                progress(len(pending), f"design {i}" + ("" if threads == cpus else f"; warning: its rayon pool had {threads} threads, not {cpus}"))
    finally:
        store.rebuild_csv()
        store.close()
        if started:
            ray.shutdown()
    return progress.failed
