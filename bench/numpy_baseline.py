#!/usr/bin/env python3
"""NumPy baseline for kinfault's kernels on the `ssrms-5m` arm.

Vectorised over N configurations (no Python loop over configurations):

  1a. FK + geometric Jacobian (6x7, base frame, at the tool origin) + singular
      values, two ways: batched np.linalg.svd(J, compute_uv=False) and batched
      np.linalg.eigvalsh(J @ J^T); then s = sigma_min, k = sigma_max/sigma_min,
      w = prod(sigma).
  1b. The axisymmetric workspace volume estimate V_P on an (r, h) grid, with the
      volume-weighted means of s and k (k clamped at 1000).

Each stage is timed (best of --repeats) and reported in ns per configuration
(stage time / N).  The last line is a JSON object with every figure; with
--json only that line is printed.
"""

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from arm import CHECK_CONFIGS_DEG, DOF, JOINTS, LIMIT, TOOL  # noqa: E402

# ---------------------------------------------------------------------------
# Kinematics, structure-of-arrays: q has shape (7, N); a rotation is stored as
# cols[k] = its k-th column, an array (3, N); a position is an array (3, N).
# ---------------------------------------------------------------------------


def _rotate(cols, axis, c, s):
    """cols <- cols @ Rot(axis, q) in place (c = cos q, s = sin q)."""
    b, d = (axis + 1) % 3, (axis + 2) % 3
    cb = cols[b].copy()
    cd = cols[d]
    cols[b] = c * cb + s * cd
    cols[d] = c * cd - s * cb


def _translate(p, cols, offset):
    for k, v in enumerate(offset):
        if v != 0.0:
            p += v * cols[k]


def fk_positions(q):
    """Tool positions only, (3, N)."""
    n = q.shape[1]
    c, s = np.cos(q), np.sin(q)
    cols = np.zeros((3, 3, n))
    for k in range(3):
        cols[k, k] = 1.0
    p = np.zeros((3, n))
    for i, (offset, axis) in enumerate(JOINTS):
        _translate(p, cols, offset)
        _rotate(cols, axis, c[i], s[i])
    _translate(p, cols, TOOL)
    return p


def fk_frames(q):
    """Tool position (3,N), tool rotation columns (3,3,N), joint origins
    (7,3,N) and joint axes (7,3,N), all in the base frame."""
    n = q.shape[1]
    c, s = np.cos(q), np.sin(q)
    cols = np.zeros((3, 3, n))
    for k in range(3):
        cols[k, k] = 1.0
    p = np.zeros((3, n))
    origins = np.empty((DOF, 3, n))
    axes = np.empty((DOF, 3, n))
    for i, (offset, axis) in enumerate(JOINTS):
        _translate(p, cols, offset)
        origins[i] = p
        axes[i] = cols[axis]
        _rotate(cols, axis, c[i], s[i])
    _translate(p, cols, TOOL)
    return p, cols, origins, axes


def jacobian(p, origins, axes):
    """Geometric Jacobian, (N, 6, 7): column i = [z_i x (p_e - p_i); z_i]."""
    n = p.shape[1]
    jt = np.empty((DOF, 6, n))  # (column, row, config)
    d = p[None, :, :] - origins  # (7, 3, N)
    z = axes
    jt[:, 0] = z[:, 1] * d[:, 2] - z[:, 2] * d[:, 1]
    jt[:, 1] = z[:, 2] * d[:, 0] - z[:, 0] * d[:, 2]
    jt[:, 2] = z[:, 0] * d[:, 1] - z[:, 1] * d[:, 0]
    jt[:, 3:6] = z
    # a strided (N, 6, 7) view: the batched LAPACK gufuncs copy each matrix
    # into their own buffer anyway, and measured faster on this view than on a
    # transposed contiguous copy (which costs ~150 ns/config by itself)
    return jt.transpose(2, 1, 0)


def singular_values_svd(j):
    """(N, 6), descending."""
    return np.linalg.svd(j, compute_uv=False)


def singular_values_eigh(j):
    """(N, 6), descending, from the eigenvalues of J J^T."""
    jjt = np.matmul(j, j.transpose(0, 2, 1))
    lam = np.linalg.eigvalsh(jjt)  # ascending
    return np.sqrt(np.clip(lam[:, ::-1], 0.0, None))


def local_indices(sigma):
    """s = sigma_min, k = sigma_max / sigma_min (inf when singular), w = prod."""
    s = sigma[:, -1]
    with np.errstate(divide="ignore", invalid="ignore"):
        k = np.where(s > 0.0, sigma[:, 0] / s, np.inf)
    w = np.prod(sigma, axis=1)
    return s, k, w


# ---------------------------------------------------------------------------
# Workspace volume on the (r, h) grid of joint 1's frame.
# ---------------------------------------------------------------------------


def workspace_volume(p, s=None, k=None, k_cap=1000.0, factor=2.5, max_iter=8, tol=0.05):
    """V_P from tool positions p (3, N) in joint 1's frame (axis x, origin at
    joint 1).  h = p.x, r = |(p_y, p_z)|; both are invariant under joint 1's
    rotation, so base-frame positions at any q1 give the same (r, h) as q1 = 0.
    """
    n = p.shape[1]
    h = p[0]
    r = np.hypot(p[1], p[2])
    target = factor * n ** (2.0 / 3.0)
    h_min = h.min()
    area = r.max() * (h.max() - h_min)
    delta = math.sqrt(area / target)
    h0 = h - h_min
    iterations = 0
    for it in range(max_iter):
        iterations = it + 1
        ir = (r / delta).astype(np.int64)
        ih = (h0 / delta).astype(np.int64)
        nr, nh = int(ir.max()) + 1, int(ih.max()) + 1
        flat = ir * nh + ih
        counts = np.bincount(flat, minlength=nr * nh)
        occupied = int(np.count_nonzero(counts))
        if abs(occupied / target - 1.0) <= tol or it == max_iter - 1:
            break
        delta *= math.sqrt(occupied / target)

    occ = (counts > 0).reshape(nr, nh)
    pad = np.zeros((nr + 2, nh + 2), dtype=bool)
    pad[1:-1, 1:-1] = occ
    pad[0, :] = True  # r < 0 side of the first column is the axis, not a boundary
    interior = pad[:-2, 1:-1] & pad[2:, 1:-1] & pad[1:-1, :-2] & pad[1:-1, 2:]
    ring = math.pi * (2.0 * np.arange(nr, dtype=np.float64) + 1.0) * delta**3
    vol = np.where(occ, np.where(interior, 1.0, 0.5), 0.0) * ring[:, None]
    vol = vol.ravel()
    v_p = float(vol.sum())
    out = {
        "V_P_m3": v_p,
        "cell_size_m": delta,
        "occupied_cells": occupied,
        "target_cells": target,
        "iterations": iterations,
        "boundary_cell_fraction": float(np.count_nonzero(occ & ~interior) / occupied),
    }
    if s is not None:
        # each sample weighted by its cell's volume / samples in its cell
        safe = np.where(counts > 0, counts, 1)
        wcell = vol / safe
        sw = wcell[flat]
        out["mean_s"] = float(np.dot(sw, s) / v_p)
        out["mean_k"] = float(np.dot(sw, np.minimum(k, k_cap)) / v_p)
    return out


# ---------------------------------------------------------------------------
# Correctness checks
# ---------------------------------------------------------------------------


def _skew_to_vec(m):
    return 0.5 * np.array([m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1]])


def pose_one(qv):
    p, cols, _, _ = fk_frames(np.asarray(qv, dtype=float).reshape(DOF, 1))
    rot = np.stack([cols[0, :, 0], cols[1, :, 0], cols[2, :, 0]], axis=1)
    return p[:, 0], rot


def verify(rng, n_fd=20, h=1e-6):
    res = {}
    # q = 0: sum of the offsets, identity orientation
    p0, r0 = pose_one(np.zeros(DOF))
    expected = np.array([5 + 5 + 0.6, -0.5 - 0.5, 0.5 - 0.5])
    res["q0_tool_position"] = p0.tolist()
    res["q0_position_error"] = float(np.abs(p0 - expected).max())
    res["q0_rotation_error"] = float(np.abs(r0 - np.eye(3)).max())
    # Jacobian vs central finite differences of position and orientation
    qs = rng.uniform(-LIMIT, LIMIT, size=(DOF, n_fd))
    p, _, o, a = fk_frames(qs)
    jac = jacobian(p, o, a)
    err_lin = err_ang = 0.0
    for c in range(n_fd):
        _, rc = pose_one(qs[:, c])
        for i in range(DOF):
            qp, qm = qs[:, c].copy(), qs[:, c].copy()
            qp[i] += h
            qm[i] -= h
            pp, rp = pose_one(qp)
            pm, rm = pose_one(qm)
            dp = (pp - pm) / (2 * h)
            omega = _skew_to_vec(((rp - rm) / (2 * h)) @ rc.T)
            err_lin = max(err_lin, float(np.abs(dp - jac[c, 0:3, i]).max()))
            err_ang = max(err_ang, float(np.abs(omega - jac[c, 3:6, i]).max()))
    res["fd_linear_error"] = err_lin
    res["fd_angular_error"] = err_ang
    # svd vs eigvalsh
    res["svd_vs_eigh_error"] = float(
        np.abs(singular_values_svd(jac) - singular_values_eigh(jac)).max()
    )
    res["ok"] = bool(
        res["q0_position_error"] < 1e-12
        and res["q0_rotation_error"] < 1e-12
        and err_lin < 1e-6
        and err_ang < 1e-6
        and res["svd_vs_eigh_error"] < 1e-6
    )
    return res


def check_configs():
    """Tool position and singular values at the five fixed configurations."""
    q = np.deg2rad(np.array(CHECK_CONFIGS_DEG, dtype=float)).T.copy()
    p, _, o, a = fk_frames(q)
    sigma = singular_values_svd(jacobian(p, o, a))
    return p.T, sigma


def compare_with_cli(binary):
    """Compare with `kinfault indices --json` (an existing binary; never built here)."""
    if not binary or not os.path.exists(binary):
        return None
    lines = "\n".join(",".join(repr(float(x)) for x in q) for q in CHECK_CONFIGS_DEG) + "\n"
    try:
        out = subprocess.run(
            [binary, "indices", "--model", "ssrms-5m", "--json"],
            input=lines, capture_output=True, text=True, timeout=60, check=True,
        ).stdout
        rows = [json.loads(x) for x in out.splitlines() if x.strip()]
    except Exception as e:  # the CLI may be mid-edit; never fatal
        return {"error": str(e)[:200]}
    p, sigma = check_configs()
    ep = max(float(np.abs(np.array(r["position"]) - p[i]).max()) for i, r in enumerate(rows))
    es = max(
        float(np.abs(np.array(r["singular_values"]) - sigma[i]).max()) for i, r in enumerate(rows)
    )
    return {"binary": binary, "position_error": ep, "singular_value_error": es,
            "ok": bool(ep < 1e-9 and es < 1e-9)}


# ---------------------------------------------------------------------------
# Benchmark
# ---------------------------------------------------------------------------


def _best(repeats, fn, *args):
    """(result of the last call, best wall time over `repeats` calls)."""
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        r = fn(*args)
        best = min(best, time.perf_counter() - t0)
    return r, best


def run_stages(q, repeats):
    """Each stage timed on its own, best of `repeats` back-to-back calls (the
    inputs of a stage are the outputs of the stage before it)."""
    t = {}
    _, t["fk_positions"] = _best(repeats, fk_positions, q)
    (p, _, o, a), t["fk_frames"] = _best(repeats, fk_frames, q)
    j, t["jacobian"] = _best(repeats, jacobian, p, o, a)
    sig, t["svd"] = _best(repeats, singular_values_svd, j)
    (s, k, w), t["indices"] = _best(repeats, local_indices, sig)
    sig2, t["jjt_eigvalsh"] = _best(repeats, singular_values_eigh, j)
    (s2, _, _), t["indices_eigh"] = _best(repeats, local_indices, sig2)
    ws, t["workspace_binning"] = _best(repeats, workspace_volume, p, s, k)
    _, t["workspace_binning_volume_only"] = _best(repeats, workspace_volume, p)
    return t, ws, (s, k, w), float(np.abs(s - s2).max())


def pipeline_1a(q, eigh=False):
    p, _, o, a = fk_frames(q)
    j = jacobian(p, o, a)
    sig = singular_values_eigh(j) if eigh else singular_values_svd(j)
    s, k, w = local_indices(sig)
    return p, s, k, w


def pipeline_workspace_all(q, eigh=False):
    p, s, k, w = pipeline_1a(q, eigh)
    return workspace_volume(p, s, k)


def pipeline_workspace_volume(q):
    return workspace_volume(fk_positions(q))


def run_totals(q, repeats):
    """End-to-end totals, each best of `repeats` whole runs."""
    t = {}
    _, t["fk_jacobian_indices_svd"] = _best(repeats, pipeline_1a, q, False)
    _, t["fk_jacobian_indices_eigh"] = _best(repeats, pipeline_1a, q, True)
    _, t["workspace_all_indices"] = _best(repeats, pipeline_workspace_all, q, False)
    _, t["workspace_all_indices_eigh"] = _best(repeats, pipeline_workspace_all, q, True)
    _, t["workspace_volume"] = _best(repeats, pipeline_workspace_volume, q)
    return t


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=200_000, help="configurations (default 200000)")
    ap.add_argument("--repeats", type=int, default=5, help="best of this many runs (default 5)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--json", action="store_true", help="print only the JSON line")
    ap.add_argument("--no-check", action="store_true", help="skip the correctness checks")
    ap.add_argument("--cli", default=os.path.join(os.path.dirname(os.path.abspath(__file__)),
                                                  "..", "target", "release", "kinfault"),
                    help="kinfault binary to cross-check against if it exists (never built here)")
    args = ap.parse_args()
    say = (lambda *a, **k: None) if args.json else print

    rng = np.random.default_rng(args.seed)
    result = {
        "tool": "numpy",
        "numpy_version": np.__version__,
        "python": platform.python_version(),
        "n": args.n,
        "repeats": args.repeats,
        "seed": args.seed,
        "loadavg_1min_at_start": os.getloadavg()[0],
        "threads_env": {k: os.environ.get(k) for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")},
    }

    if not args.no_check:
        chk = verify(np.random.default_rng(args.seed + 1))
        cli = compare_with_cli(os.path.normpath(args.cli))
        if cli is not None:
            chk["rust_cli"] = cli
        result["checks"] = chk
        say("checks:")
        say(f"  q=0 tool position {chk['q0_tool_position']} (expected [10.6, -1.0, 0.0]),"
            f" error {chk['q0_position_error']:.2e}, rotation error {chk['q0_rotation_error']:.2e}")
        say(f"  Jacobian vs central finite differences (h=1e-6): linear {chk['fd_linear_error']:.2e},"
            f" angular {chk['fd_angular_error']:.2e}")
        say(f"  svd vs eigvalsh(J J^T) singular values: {chk['svd_vs_eigh_error']:.2e}")
        if cli is not None:
            if "error" in cli:
                say(f"  kinfault CLI: not compared ({cli['error']})")
            else:
                say(f"  kinfault CLI ({cli['binary']}) at 5 configs: position {cli['position_error']:.2e},"
                    f" singular values {cli['singular_value_error']:.2e}  {'OK' if cli['ok'] else 'MISMATCH'}")
        say(f"  {'OK' if chk['ok'] else 'FAILED'}")
        p5, s5 = check_configs()
        result["check_configs"] = {"q_deg": CHECK_CONFIGS_DEG, "position": p5.tolist(),
                                   "singular_values": s5.tolist()}

    t0 = time.perf_counter()
    q = rng.uniform(-LIMIT, LIMIT, size=(DOF, args.n))
    t_sample = time.perf_counter() - t0

    best, ws, (s, k, w), s_err = run_stages(q, args.repeats)
    best["sample"] = t_sample
    sums = {
        "fk_jacobian_indices_svd": best["fk_frames"] + best["jacobian"] + best["svd"] + best["indices"],
        "fk_jacobian_indices_eigh": best["fk_frames"] + best["jacobian"] + best["jjt_eigvalsh"] + best["indices_eigh"],
    }
    sums["workspace_all_indices"] = sums["fk_jacobian_indices_svd"] + best["workspace_binning"]
    sums["workspace_all_indices_eigh"] = sums["fk_jacobian_indices_eigh"] + best["workspace_binning"]
    sums["workspace_volume"] = best["fk_positions"] + best["workspace_binning_volume_only"]
    best.update(run_totals(q, args.repeats))
    result["ns_per_config_sum_of_stages"] = {key: v / args.n * 1e9 for key, v in sums.items()}
    ns = {key: v / args.n * 1e9 for key, v in best.items()}
    order = ["sample", "fk_positions", "fk_frames", "jacobian", "svd", "indices", "jjt_eigvalsh",
             "indices_eigh", "fk_jacobian_indices_svd", "fk_jacobian_indices_eigh",
             "workspace_binning", "workspace_binning_volume_only", "workspace_all_indices",
             "workspace_all_indices_eigh", "workspace_volume"]
    result["ns_per_config"] = {key: ns[key] for key in order}
    result["ms_total"] = {key: best[key] * 1e3 for key in order}
    result["workspace"] = ws
    result["joint_space_mean_s"] = float(s.mean())
    result["joint_space_mean_k"] = float(np.minimum(k, 1000.0).mean())
    result["mean_w"] = float(w.mean())
    result["svd_vs_eigh_max_s_diff"] = s_err

    say(f"\nNumPy {np.__version__}, N = {args.n}, best of {args.repeats}, seed {args.seed}")
    say("stages: each timed alone; totals: the whole pipeline timed end to end")
    say(f"{'stage':34s} {'ns/config':>10s} {'ms total':>10s}")
    labels = {
        "sample": "sample q (not in totals)",
        "fk_positions": "FK tool positions only",
        "fk_frames": "FK with joint frames",
        "jacobian": "Jacobian 6x7 assembly",
        "svd": "svd(J, compute_uv=False)",
        "indices": "s, k, w",
        "jjt_eigvalsh": "eigvalsh(J J^T) incl. J J^T",
        "indices_eigh": "s, k, w (eigh path)",
        "fk_jacobian_indices_svd": "1a total, svd path (end to end)",
        "fk_jacobian_indices_eigh": "1a total, eigvalsh path",
        "workspace_binning": "1b binning + weighted means",
        "workspace_binning_volume_only": "1b binning, volume only",
        "workspace_all_indices": "1a(svd) + 1b total (end to end)",
        "workspace_all_indices_eigh": "1a(eigvalsh) + 1b total",
        "workspace_volume": "FK positions + volume binning",
    }
    for key in order:
        say(f"{labels[key]:34s} {ns[key]:10.1f} {best[key] * 1e3:10.2f}")
    say(f"\nV_P = {ws['V_P_m3']:.1f} m^3  (cell {ws['cell_size_m']:.4f} m, {ws['occupied_cells']} cells,"
        f" target {ws['target_cells']:.0f}, {ws['iterations']} iteration(s),"
        f" boundary fraction {ws['boundary_cell_fraction']:.3f})")
    say(f"volume-weighted mean s = {ws['mean_s']:.4f}, mean k (clamped 1000) = {ws['mean_k']:.3f}")
    say(f"joint-space mean s = {result['joint_space_mean_s']:.4f}, mean k = {result['joint_space_mean_k']:.3f}")
    print(json.dumps(result, sort_keys=True))
    if not args.no_check and not result["checks"]["ok"]:
        sys.exit(1)


if __name__ == "__main__":
    main()
