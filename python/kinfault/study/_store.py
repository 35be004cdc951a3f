"""A study's output folder: ``results.parquet`` (a dataset folder of one part file per
design, each written whole or not at all), ``results.csv`` and ``study.json`` (the spec it
was run with, so that a second run resumes only the same study)."""

from __future__ import annotations

import csv
import fcntl
import json
import os
from typing import Any, Dict, List, Set

from .. import __version__
from ._spec import Spec, StudyError

PARTS = "results.parquet"
CSV = "results.csv"
RECORD = "study.json"


def _atomic_write(path: str, write: Any) -> None:
    """Calls ``write(tmp)`` on a temporary path beside ``path``, then renames it into place."""
    folder, name = os.path.split(path)
    tmp = os.path.join(folder, f".{name}.{os.getpid()}.tmp")
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def _write_text(path: str, text: str) -> None:
    with open(path, "w") as f:
        f.write(text)


class Store:
    """The output folder ``out`` of ``spec``, created or resumed."""

    def __init__(self, out: "os.PathLike[str] | str", spec: Spec, quick: bool):
        self.out = os.fspath(out)
        self.parts = os.path.join(self.out, PARTS)
        os.makedirs(self.parts, exist_ok=True)
        # Held while this run writes (the system drops it when the process dies, however).
        self._lock = open(os.path.join(self.out, ".lock"), "w")
        try:
            fcntl.flock(self._lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            self._lock.close()
            raise StudyError(f"{self.out}: another run is writing into this folder") from None
        for name in os.listdir(self.parts):  # a killed run's half-written part
            if name.startswith(".") and name.endswith(".tmp"):
                os.remove(os.path.join(self.parts, name))
        record = {"fingerprint": spec.fingerprint(), "quick": quick, "kinfault_version": __version__, "spec": spec.to_json()}
        path = os.path.join(self.out, RECORD)
        if os.path.exists(path):
            with open(path) as f:
                old = json.load(f)
            for key, what in (("fingerprint", "another spec"), ("quick", "another --quick"), ("kinfault_version", "another kinfault version")):
                if old.get(key) != record[key]:
                    raise StudyError(f"{self.out}: this folder holds a study run with {what} ({key} {old.get(key)!r}); use another --out")
        else:
            _atomic_write(path, lambda tmp: _write_text(tmp, json.dumps(record, indent=1)))

    def close(self) -> None:
        """Lets another run write into the folder."""
        self._lock.close()

    def done(self) -> Set[int]:
        """The designs whose rows are written."""
        return {int(name[5:-8]) for name in os.listdir(self.parts) if name.startswith("part-") and name.endswith(".parquet")}

    def write(self, row: Dict[str, Any]) -> None:
        """Writes design ``row["design"]``'s part file (replacing any earlier one, so a design
        never has two rows) and appends the row to the CSV file."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        table = pa.Table.from_pylist([row])
        _atomic_write(os.path.join(self.parts, f"part-{row['design']:06d}.parquet"), lambda tmp: pq.write_table(table, tmp))
        new = not os.path.exists(os.path.join(self.out, CSV))
        with open(os.path.join(self.out, CSV), "a", newline="") as f:
            writer = csv.writer(f)
            if new:
                writer.writerow(list(row))
            writer.writerow(list(row.values()))

    def rebuild_csv(self) -> None:
        """Writes ``results.csv`` afresh from the part files, one row per design in design
        order (a killed run may have left a partial last line)."""
        rows = read_rows(self.out)
        if not rows:
            return

        def write(tmp: str) -> None:
            with open(tmp, "w", newline="") as f:
                writer = csv.writer(f)
                writer.writerow(list(rows[0]))
                writer.writerows(list(r.values()) for r in rows)

        _atomic_write(os.path.join(self.out, CSV), write)


def read_rows(out: "os.PathLike[str] | str") -> List[Dict[str, Any]]:
    """The rows of the study in ``out``, one per design (the first of any duplicates), in
    design order."""
    import pyarrow.parquet as pq

    parts = os.path.join(os.fspath(out), PARTS)
    if not os.path.isdir(parts) or not any(n.endswith(".parquet") for n in os.listdir(parts)):
        return []
    seen: Dict[int, Dict[str, Any]] = {}
    for row in pq.read_table(parts).to_pylist():
        seen.setdefault(int(row["design"]), row)
    return [seen[i] for i in sorted(seen)]


def read_spec(out: "os.PathLike[str] | str") -> Spec:
    """The spec the study in ``out`` was run with."""
    path = os.path.join(os.fspath(out), RECORD)
    try:
        with open(path) as f:
            return Spec.from_json(json.load(f)["spec"])
    except OSError:
        raise StudyError(f"{path}: no study was run into this folder (`python -m kinfault.study run SPEC --out DIR` first)") from None

