#!/usr/bin/env python3
"""The Python package's `model.indices` on a (200000, 7) array of ssrms-5m configurations,
beside the NumPy baseline's same pipeline (numpy_baseline.py: FK + Jacobian + SVD + s, k, w,
vectorised) and Pinocchio's Python API in a loop (pinocchio_baseline.py, when `pin` is
installed), in ns per configuration, best of several runs. The Rust figure for the same work
is `cargo bench -p kinfault --bench best_of` ("per configuration: FK + Jacobian + σ_min, k, w").

    RAYON_NUM_THREADS=1 python3 bench/indices.py [--n 200000] [--repeats 10]

Needs the package installed (`pip install .`, docs/PYTHON.md). Not run by the tests.
"""

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import numpy_baseline  # noqa: E402
from arm import LIMIT  # noqa: E402

import kinfault  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=200_000)
    ap.add_argument("--repeats", type=int, default=10)
    args = ap.parse_args()
    arm = kinfault.Model.preset("ssrms-5m")
    q = np.random.default_rng(1).uniform(-LIMIT, LIMIT, size=(args.n, arm.dof))
    print(f"ssrms-5m, N = {args.n}, RAYON_NUM_THREADS={os.environ.get('RAYON_NUM_THREADS', 'unset')}; ns per configuration")
    ours, t = numpy_baseline._best(args.repeats, lambda: arm.indices(q))
    print(f"  kinfault model.indices (FK + Jacobian + s, k, D, w)   {t / args.n * 1e9:9.1f}")
    (_, s, k, w), t = numpy_baseline._best(max(1, args.repeats // 5), lambda: numpy_baseline.pipeline_1a(np.ascontiguousarray(q.T)))
    # The baseline's arm is the same ssrms-5m: the same numbers, to the SVD's accuracy.
    assert np.allclose(s, ours["sigma_min"], rtol=1e-9, atol=1e-12), "NumPy's s differs from kinfault's"
    print(f"  NumPy baseline, vectorised (FK + Jacobian + SVD)       {t / args.n * 1e9:9.1f}")
    import pinocchio_baseline

    if pinocchio_baseline.pin is None:
        print("  Pinocchio: not installed (pip install pin)")
        return
    model, tool = pinocchio_baseline.build_model()
    loop = pinocchio_baseline.python_loop_timing(model, model.createData(), tool, 20_000, 3, 1)["ns_per_config"]
    print(f"  Pinocchio, Python loop (Jacobian + eigvalsh, 20,000)   {loop['frame_jacobian_eigvalsh']:9.1f}")


if __name__ == "__main__":
    started = time.perf_counter()
    main()
    print(f"({time.perf_counter() - started:.1f} s)")
