#!/usr/bin/env python3
"""Pinocchio baseline for kinfault's per-configuration kernel on `ssrms-5m`.

  * Builds the arm as a pinocchio Model (JointModelRX/RY/RZ, placements = the
    origin offsets, an OP_FRAME "tool" at the tool offset) and cross-checks,
    at five fixed configurations, the tool position, the Jacobian
    (LOCAL_WORLD_ALIGNED at the tool frame) and the singular values against
    the NumPy baseline's FK (and the C++ program's, when built): they must
    agree to 1e-9.
  * Compiled timing: runs bench/target/pinocchio_bench (built by
    bench/build_pinocchio.sh if missing; header-only Pinocchio, -O3
    -march=native, one thread, best of 3) and reports its ns/config.
  * Python-loop timing (labelled as such): pin.computeFrameJacobian called
    from Python in a loop over --loop-n configurations (default 20,000), and
    the same plus np.linalg.eigvalsh(J J^T).  This measures the binding
    overhead as much as Pinocchio.

The last line is a JSON object with every figure; with --json only that line
is printed.
"""

import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from arm import CHECK_CONFIGS_DEG, JOINTS, LIMIT, TOOL  # noqa: E402
import numpy_baseline as nb  # noqa: E402

try:
    import pinocchio as pin
except ImportError:  # pragma: no cover
    pin = None

BENCH_BIN = os.path.join(HERE, "target", "pinocchio_bench")


def build_model():
    model = pin.Model()
    model.name = "ssrms-5m"
    parent = 0
    kinds = {0: pin.JointModelRX, 1: pin.JointModelRY, 2: pin.JointModelRZ}
    for i, (offset, axis) in enumerate(JOINTS):
        placement = pin.SE3(np.eye(3), np.array(offset, dtype=float))
        parent = model.addJoint(parent, kinds[axis](), placement, f"joint{i + 1}")
    model.lowerPositionLimit = -LIMIT * np.ones(model.nq)
    model.upperPositionLimit = LIMIT * np.ones(model.nq)
    tool = model.addFrame(
        pin.Frame("tool", parent, pin.SE3(np.eye(3), np.array(TOOL, dtype=float)), pin.FrameType.OP_FRAME)
    )
    return model, tool


def pin_pose_jacobian(model, data, tool, q):
    jac = pin.computeFrameJacobian(model, data, q, tool, pin.LOCAL_WORLD_ALIGNED)
    pin.framesForwardKinematics(model, data, q)
    return np.array(data.oMf[tool].translation), np.array(jac)


def cross_check(model, data, tool, cpp_bin):
    qs = np.deg2rad(np.array(CHECK_CONFIGS_DEG, dtype=float))
    # NumPy baseline
    p_np, _, o, a = nb.fk_frames(qs.T.copy())
    j_np = np.asarray(nb.jacobian(p_np, o, a))
    s_np = nb.singular_values_svd(j_np)
    s_np_eig = nb.singular_values_eigh(j_np)
    p_np = p_np.T
    rows = []
    worst = {"position": 0.0, "jacobian": 0.0, "sigma_svd": 0.0}
    for i, q in enumerate(qs):
        p, jac = pin_pose_jacobian(model, data, tool, q)
        sig = np.linalg.svd(jac, compute_uv=False)
        rows.append({"q_deg": CHECK_CONFIGS_DEG[i], "pin_position": p.tolist(), "numpy_position": p_np[i].tolist(),
                     "pin_sigma": sig.tolist(), "numpy_sigma": s_np[i].tolist()})
        worst["position"] = max(worst["position"], float(np.abs(p - p_np[i]).max()))
        worst["jacobian"] = max(worst["jacobian"], float(np.abs(jac - j_np[i]).max()))
        worst["sigma_svd"] = max(worst["sigma_svd"], float(np.abs(sig - s_np[i]).max()))
    res = {"configs": rows, "pin_python_vs_numpy": worst}
    ok = all(v < 1e-9 for v in worst.values())
    if cpp_bin and os.path.exists(cpp_bin):
        text = "\n".join(" ".join(repr(float(x)) for x in q) for q in qs) + "\n"
        out = subprocess.run([cpp_bin, "--check"], input=text, capture_output=True, text=True,
                             check=True, timeout=60).stdout
        cpp = [json.loads(x) for x in out.splitlines() if x.strip()]
        wc = {"position": 0.0, "jacobian": 0.0, "sigma_svd": 0.0, "sigma_eig": 0.0}
        for i, r in enumerate(cpp):
            wc["position"] = max(wc["position"], float(np.abs(np.array(r["position"]) - p_np[i]).max()))
            wc["jacobian"] = max(wc["jacobian"], float(np.abs(np.array(r["jacobian"]).reshape(6, 7) - j_np[i]).max()))
            wc["sigma_svd"] = max(wc["sigma_svd"], float(np.abs(np.array(r["sigma_svd"]) - s_np[i]).max()))
            wc["sigma_eig"] = max(wc["sigma_eig"], float(np.abs(np.array(r["sigma_eig"]) - s_np_eig[i]).max()))
        res["pin_cpp_vs_numpy"] = wc
        # sigma from eigenvalues of J J^T is only good to ~sqrt(eps)*sigma_max at a
        # singular configuration (q = 0 is one), so it gets a looser bound
        ok = ok and all(wc[k] < 1e-9 for k in ("position", "jacobian", "sigma_svd")) and wc["sigma_eig"] < 1e-6
    res["ok"] = bool(ok)
    return res


def python_loop_timing(model, data, tool, n, repeats, seed):
    rng = np.random.default_rng(seed)
    qs = rng.uniform(-LIMIT, LIMIT, size=(n, model.nq))
    best_j = best_e = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        for q in qs:
            pin.computeFrameJacobian(model, data, q, tool, pin.LOCAL_WORLD_ALIGNED)
        best_j = min(best_j, time.perf_counter() - t0)
        t0 = time.perf_counter()
        acc = 0.0
        for q in qs:
            jac = pin.computeFrameJacobian(model, data, q, tool, pin.LOCAL_WORLD_ALIGNED)
            lam = np.linalg.eigvalsh(jac @ jac.T)
            sig = np.sqrt(np.clip(lam, 0.0, None))
            acc += sig[0]
        best_e = min(best_e, time.perf_counter() - t0)
    return {"n": n, "repeats": repeats,
            "ns_per_config": {"frame_jacobian": best_j / n * 1e9,
                              "frame_jacobian_eigvalsh": best_e / n * 1e9}}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=200_000, help="configurations for the C++ timing (default 200000)")
    ap.add_argument("--repeats", type=int, default=3, help="best of (default 3)")
    ap.add_argument("--loop-n", type=int, default=20_000, help="configurations for the Python-loop timing (default 20000)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--no-build", action="store_true", help="do not run build_pinocchio.sh when the C++ binary is missing")
    ap.add_argument("--json", action="store_true", help="print only the JSON line")
    args = ap.parse_args()
    say = (lambda *a, **k: None) if args.json else print

    if pin is None:
        print(json.dumps({"tool": "pinocchio", "error": "python module pinocchio not importable (pip install pin)"}))
        return
    result = {"tool": "pinocchio", "pinocchio_version": pin.__version__,
              "loadavg_1min_at_start": os.getloadavg()[0]}
    model, tool = build_model()
    data = model.createData()

    if not os.path.exists(BENCH_BIN) and not args.no_build:
        say("building bench/target/pinocchio_bench (takes ~2 min) ...")
        r = subprocess.run(["bash", os.path.join(HERE, "build_pinocchio.sh")], capture_output=True, text=True)
        if r.returncode != 0:
            result["cpp_build_error"] = (r.stderr or r.stdout)[-2000:]
            say("C++ build failed; only the Python-loop timing will be reported:\n" + result["cpp_build_error"])
    cpp_bin = BENCH_BIN if os.path.exists(BENCH_BIN) else None

    chk = cross_check(model, data, tool, cpp_bin)
    result["checks"] = chk
    say("cross-check at 5 fixed configurations (tool position, singular values):")
    for r in chk["configs"]:
        say(f"  q = {r['q_deg']} deg")
        say(f"    pinocchio p = [{', '.join(f'{x:.12f}' for x in r['pin_position'])}]")
        say(f"    numpy     p = [{', '.join(f'{x:.12f}' for x in r['numpy_position'])}]")
        say(f"    pinocchio sigma = [{', '.join(f'{x:.12f}' for x in r['pin_sigma'])}]")
        say(f"    numpy     sigma = [{', '.join(f'{x:.12f}' for x in r['numpy_sigma'])}]")
    w = chk["pin_python_vs_numpy"]
    say(f"  max |pin(Python) - numpy|: position {w['position']:.1e}, Jacobian {w['jacobian']:.1e}, sigma {w['sigma_svd']:.1e}")
    if "pin_cpp_vs_numpy" in chk:
        w = chk["pin_cpp_vs_numpy"]
        say(f"  max |pin(C++) - numpy|: position {w['position']:.1e}, Jacobian {w['jacobian']:.1e},"
            f" sigma (SVD) {w['sigma_svd']:.1e}, sigma (eig of JJ^T vs eigvalsh) {w['sigma_eig']:.1e}")
    say(f"  {'OK (agree to 1e-9)' if chk['ok'] else 'MISMATCH'}")

    if cpp_bin:
        out = subprocess.run([cpp_bin, "--n", str(args.n), "--repeats", str(args.repeats), "--seed", str(args.seed)],
                             capture_output=True, text=True, check=True).stdout
        cpp = json.loads(out.strip().splitlines()[-1])
        result["cpp"] = cpp
        ns = cpp["ns_per_config"]
        say(f"\nPinocchio {cpp['pinocchio_version']} C++ (header-only, -O3 -march=native, 1 thread),"
            f" N = {cpp['n']}, best of {cpp['repeats']}:")
        say(f"  computeFrameJacobian (LOCAL_WORLD_ALIGNED)        {ns['frame_jacobian']:9.1f} ns/config")
        say(f"  + SelfAdjointEigenSolver(J J^T) + s, k, w          {ns['frame_jacobian_eig_indices']:9.1f} ns/config")
        say(f"  forwardKinematics + updateFramePlacement (position) {ns['fk_positions']:8.1f} ns/config")

    loop = python_loop_timing(model, data, tool, args.loop_n, args.repeats, args.seed)
    result["python_loop"] = loop
    ns = loop["ns_per_config"]
    say(f"\nPython-loop timing (pin bindings called from a Python for-loop), N = {loop['n']}, best of {loop['repeats']}:")
    say(f"  pin.computeFrameJacobian                           {ns['frame_jacobian']:9.1f} ns/config")
    say(f"  + np.linalg.eigvalsh(J J^T)                        {ns['frame_jacobian_eigvalsh']:9.1f} ns/config")
    print(json.dumps(result, sort_keys=True))
    if not chk["ok"]:
        sys.exit(1)


if __name__ == "__main__":
    main()
