"""Ray's overhead on a design study (docs/STUDIES.md): the same designs evaluated in a plain
loop in this process (rayon on every core, one design at a time), then as Ray tasks of
every core each (one at a time: the same work, so the difference is Ray's), then as tasks of
one core each (one design per core at once).

    PYTHONPATH=target/py-package target/py-venv/bin/python bench/study_overhead.py [--designs 4] [--depth 2]

The designs: ssrms-5m with its upper and lower boom varied, by default at the quick settings
(N = 20,000, Δq = ν = 5°, the CKPI's Δq 6°), the failure-tolerance map to ``--depth``;
``--samples 2000 --step 15 --depth 1`` gives designs of a second or two, whose difference
is Ray's fixed cost. Prints one
JSON line of timings; the load average before and after says how quiet the machine was."""

import argparse
import json
import os
import tempfile
import time

import ray

from kinfault import study

SPEC = """
name = "overhead"
base = "ssrms-5m"
method = "{method}"
{designs}
metrics = ["wp_m3", "wof_m3", "ckpi_peak", "single_survival_with_limits", "double_survival_with_limits"]
[parameters]
"joints.4.xyz.0" = {{ range = [4.0, 6.0]{steps} }}
"joints.5.xyz.0" = {{ range = [4.0, 6.0]{steps} }}
[resources]
num_cpus = {cpus}
[study]
samples = {samples}
step = {step}
ckpi_step = {ckpi_step}
tolerance = {step}
tolerance_depth = {depth}
"""


def spec(folder: str, args: argparse.Namespace, cpus: int) -> study.Spec:
    """``designs`` designs (a square grid when ``designs`` is a square, else a Latin hypercube)."""
    side = round(args.designs**0.5)
    grid = side * side == args.designs
    text = SPEC.format(
        method="grid" if grid else "lhs",
        designs="" if grid else f"designs = {args.designs}",
        steps=f", steps = {side}" if grid else "",
        cpus=cpus,
        depth=args.depth,
        samples=args.samples,
        step=args.step,
        ckpi_step=max(args.step, 6.0),
    )
    path = os.path.join(folder, f"spec-{cpus}.toml")
    with open(path, "w") as f:
        f.write(text)
    return study.load(path)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--designs", type=int, default=4)
    parser.add_argument("--depth", type=int, default=2)
    parser.add_argument("--samples", type=int, default=20000)
    parser.add_argument("--step", type=float, default=5.0, help="Δq and ν, degrees (the CKPI's Δq: this or 6°, the larger)")
    args = parser.parse_args()
    cores = os.cpu_count() or 1
    out = {**vars(args), "cores": cores, "load_before": os.getloadavg()}
    with tempfile.TemporaryDirectory() as tmp:
        whole = spec(tmp, args, cores)
        t = time.perf_counter()
        for i in range(args.designs):
            study.evaluate_design(whole, i)
        out["plain_loop_s"] = time.perf_counter() - t
        t = time.perf_counter()
        ray.init(num_cpus=cores, include_dashboard=False, object_store_memory=100 * 2**20, log_to_driver=False)
        out["ray_init_s"] = time.perf_counter() - t
        for cpus in (cores, 1):
            s = spec(tmp, args, cpus)
            t = time.perf_counter()
            with open(os.devnull, "w") as quiet:
                study.run(s, os.path.join(tmp, f"out-{cpus}"), stream=quiet)
            out[f"ray_{cores // cpus}x{cpus}cpu_s"] = time.perf_counter() - t
        ray.shutdown()
    out["ray_overhead_same_parallelism"] = out[f"ray_1x{cores}cpu_s"] / out["plain_loop_s"] - 1
    out["per_design_loop_s"] = out["plain_loop_s"] / args.designs
    out["load_after"] = os.getloadavg()
    print(json.dumps(out))


if __name__ == "__main__":
    main()
