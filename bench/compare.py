#!/usr/bin/env python3
"""Table of kinfault's criterion figures against the NumPy and Pinocchio baselines.

kinfault: target/criterion/<group>/<function>/new/estimates.json
(mean.point_estimate, ns per iteration) divided by the Elements of
.../new/benchmark.json (throughput) = ns per configuration.
NumPy / Pinocchio: the JSON lines printed by numpy_baseline.py and
pinocchio_baseline.py.

Ratio columns are baseline / kinfault: how many times longer the baseline
takes per configuration (> 1 = kinfault faster).
"""

import argparse
import datetime
import json
import re
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))


def criterion_ns(crit_dir, bench_id):
    """(ns per element, elements, mtime) of one criterion bench, or None."""
    base = os.path.join(crit_dir, *bench_id.split("/"), "new")
    est, bench = os.path.join(base, "estimates.json"), os.path.join(base, "benchmark.json")
    if not (os.path.exists(est) and os.path.exists(bench)):
        return None
    try:
        with open(est) as f:
            mean = json.load(f)["mean"]["point_estimate"]
        with open(bench) as f:
            thr = json.load(f).get("throughput") or {}
    except (OSError, ValueError, KeyError):
        return None
    elements = thr.get("Elements") or thr.get("Bytes") or 1
    return mean / elements, elements, os.path.getmtime(est)


# best_of's line for each criterion bench id it also measures.
BEST_OF_LABELS = {
    "per_config/fk_jacobian_indices": "per configuration: FK + Jacobian + σ_min, k, w",
    "per_config/fk_positions": "per configuration: tool positions",
}


def best_of_ns(path):
    """{label: ns} from the output of `cargo bench --bench best_of` ({} if absent)."""
    out = {}
    try:
        with open(path, encoding="utf-8") as f:
            for line in f:
                m = re.match(r"^(.*?)\s+([0-9.]+) ns$", line.rstrip())
                if m:
                    out[m.group(1)] = float(m.group(2))
    except OSError:
        pass
    return out


def load_json(path):
    if not path or not os.path.exists(path):
        return None
    try:
        with open(path) as f:
            lines = [x for x in f.read().splitlines() if x.strip().startswith("{")]
        return json.loads(lines[-1]) if lines else None
    except (OSError, ValueError):
        return None


def get(d, *keys):
    for k in keys:
        if not isinstance(d, dict) or k not in d:
            return None
        d = d[k]
    return d


def fmt(x, width=10, prec=1):
    return f"{x:{width}.{prec}f}" if isinstance(x, (int, float)) else f"{'—':>{width}s}"


def ratio(a, b):
    if isinstance(a, (int, float)) and isinstance(b, (int, float)) and b > 0:
        return a / b
    return None


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    default_target = os.environ.get("CARGO_TARGET_DIR") or os.path.join(HERE, "..", "target")
    ap.add_argument("--criterion", default=os.path.join(default_target, "criterion"),
                    help="criterion output folder (default: <cargo target>/criterion)")
    ap.add_argument("--numpy", default=os.path.join(HERE, "target", "results", "numpy.json"))
    ap.add_argument("--pinocchio", default=os.path.join(HERE, "target", "results", "pinocchio.json"))
    ap.add_argument("--kinfault-workspace", default=os.path.join(HERE, "target", "results", "kinfault_workspace.json"),
                    help="optional `kinfault workspace --json` output, for V_P")
    ap.add_argument("--best-of", default=os.path.join(HERE, "target", "results", "best_of.log"),
                    help="optional output of `cargo bench --bench best_of` (fastest repetitions)")
    ap.add_argument("--json", action="store_true", help="print the table as JSON rows instead")
    args = ap.parse_args()

    npj = load_json(args.numpy)
    pnj = load_json(args.pinocchio)
    kws = load_json(args.kinfault_workspace)
    npn = get(npj, "ns_per_config") or {}
    pcpp = get(pnj, "cpp", "ns_per_config") or {}
    ploop = get(pnj, "python_loop", "ns_per_config") or {}

    # (work item, kinfault bench id, NumPy key, Pinocchio value, Pinocchio label)
    rows = [
        ("FK + Jacobian + s,k,w (SVD in NumPy)", "per_config/fk_jacobian_indices",
         npn.get("fk_jacobian_indices_svd"), pcpp.get("frame_jacobian_eig_indices"), "C++: Jacobian + eig(JJ^T)"),
        ("FK + Jacobian + s,k,w (eigvalsh JJ^T)", "per_config/fk_jacobian_indices",
         npn.get("fk_jacobian_indices_eigh"), pcpp.get("frame_jacobian_eig_indices"), "C++: Jacobian + eig(JJ^T)"),
        ("FK tool positions only", "per_config/fk_positions",
         npn.get("fk_positions"), pcpp.get("fk_positions"), "C++: forwardKinematics + frame"),
        ("FK + Jacobian only (no SVD)", None,
         (npn["fk_frames"] + npn["jacobian"]) if "fk_frames" in npn and "jacobian" in npn else None,
         pcpp.get("frame_jacobian"), "C++: computeFrameJacobian"),
        ("workspace: all indices, 200k (1a+1b)", "workspace/evaluate_all_indices",
         npn.get("workspace_all_indices"), None, ""),
        ("workspace: all indices, eigvalsh path", "workspace/evaluate_all_indices",
         npn.get("workspace_all_indices_eigh"), None, ""),
        ("workspace: volume only, 200k", "workspace/evaluate_volume",
         npn.get("workspace_volume"), None, ""),
        ("workspace: binning/volume estimate only", "workspace/estimate_volume",
         npn.get("workspace_binning_volume_only"), None, ""),
        ("Python-loop pin.computeFrameJacobian", None, None, ploop.get("frame_jacobian"), "Python-loop (bindings)"),
        ("Python-loop pin Jacobian + eigvalsh", "per_config/fk_jacobian_indices", None,
         ploop.get("frame_jacobian_eigvalsh"), "Python-loop (bindings)"),
    ]

    best = best_of_ns(args.best_of)
    table = []
    stale = []
    for item, bid, nv, pv, plabel in rows:
        k = criterion_ns(args.criterion, bid) if bid else None
        kv = k[0] if k else None
        if k:
            stale.append((bid, k[2]))
        kb = best.get(BEST_OF_LABELS.get(bid))
        table.append({"work_item": item, "kinfault_bench": bid, "kinfault_ns": kv, "kinfault_best_ns": kb,
                      "numpy_ns": nv, "pinocchio_ns": pv, "pinocchio_route": plabel,
                      "numpy_over_kinfault": ratio(nv, kv), "pinocchio_over_kinfault": ratio(pv, kv),
                      "numpy_over_best": ratio(nv, kb), "pinocchio_over_best": ratio(pv, kb)})

    if args.json:
        print(json.dumps(table))
        return

    w0 = max(len(r["work_item"]) for r in table)
    head = (f"{'work item':{w0}s} | {'kinfault bench id':31s} | {'kinfault':>9s} | {'kf best':>8s} | {'NumPy':>9s} |"
            f" {'Pinocchio':>9s} | {'NumPy/kf':>8s} | {'Pin/kf':>7s} | {'Pin/best':>8s} | Pinocchio route")
    print("ns per configuration (lower is better); ratios = baseline / kinfault (>1: kinfault faster);")
    print("kinfault = criterion's mean, kf best = fastest repetition (bench best_of), as the baselines' best-of-N")
    print(head)
    print("-" * len(head))
    for r in table:
        print(f"{r['work_item']:{w0}s} | {(r['kinfault_bench'] or '— (no kinfault bench)'):31s} |"
              f" {fmt(r['kinfault_ns'], 9)} | {fmt(r['kinfault_best_ns'], 8)} | {fmt(r['numpy_ns'], 9)} |"
              f" {fmt(r['pinocchio_ns'], 9)} | {fmt(r['numpy_over_kinfault'], 8, 2)} |"
              f" {fmt(r['pinocchio_over_kinfault'], 7, 2)} | {fmt(r['pinocchio_over_best'], 8, 2)} | {r['pinocchio_route']}")

    missing = sorted({r["kinfault_bench"] for r in table if r["kinfault_bench"] and r["kinfault_ns"] is None})
    if missing:
        print(f"\nno criterion results (yet) for: {', '.join(missing)} under {os.path.normpath(args.criterion)}")
    if stale:
        oldest = min(t for _, t in stale)
        print(f"criterion results from {datetime.datetime.fromtimestamp(oldest):%Y-%m-%d %H:%M:%S}"
              f" (oldest file read) in {os.path.normpath(args.criterion)}")
    if npj is None:
        print(f"NumPy results missing ({args.numpy})")
    if pnj is None:
        print(f"Pinocchio results missing ({args.pinocchio})")
    elif "cpp" not in pnj:
        print("Pinocchio: no compiled (C++) figures; only the Python-loop timing" +
              (f" — {pnj.get('error') or pnj.get('cpp_build_error', '')[:200]}" if pnj.get("error") or pnj.get("cpp_build_error") else ""))

    ws = get(npj, "workspace")
    if ws:
        line = (f"\nV_P (NumPy, N={npj['n']}): {ws['V_P_m3']:.1f} m^3, cell {ws['cell_size_m']:.4f} m,"
                f" {ws['occupied_cells']} cells; volume-weighted mean s {ws['mean_s']:.4f}, mean k {ws['mean_k']:.3f}")
        print(line)
    if kws and "reachable_volume_m3" in kws:
        print(f"V_P (kinfault CLI, N={kws.get('samples')}, seed {kws.get('seed')}): {kws['reachable_volume_m3']:.1f} m^3,"
              f" cell {kws.get('cell_size_m', float('nan')):.4f} m, {kws.get('occupied_cells')} cells;"
              f" mean s {kws.get('min_singular_value_mean', float('nan')):.4f},"
              f" mean k {kws.get('condition_number_mean', float('nan')):.3f}")
    notes = []
    if npj:
        notes.append(f"NumPy {npj.get('numpy_version')}: whole-array, best of {npj.get('repeats')},"
                     f" N={npj.get('n')} (sampling not included)")
    if get(pnj, "cpp"):
        c = pnj["cpp"]
        notes.append(f"Pinocchio {c.get('pinocchio_version')} C++: header-only, -O3 -march=native, 1 thread,"
                     f" best of {c.get('repeats')}, N={c.get('n')}")
    rt = os.environ.get("RAYON_NUM_THREADS")
    notes.append(f"kinfault: criterion, RAYON_NUM_THREADS={rt if rt else 'unset (all cores)'}")
    print("\n" + "\n".join("note: " + n for n in notes))
    sys.exit(0)


if __name__ == "__main__":
    main()
