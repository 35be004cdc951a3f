"""Fig. 10 of the paper: the six sub-indices and the CKPI of ssrms-5m against the lock angle of
J4, the other joints at their physical limits (Δq = 3°, N = 200,000: the paper's settings).

    python examples/python/fig10.py [--samples N] [--step DEG] [--out fig10.png]

Prints the peak of the CKPI and where it lies, and plots the curves when matplotlib is
installed. The same numbers as the `lock_analysis` of `kinfault paper` at the same N and seed.
"""

import argparse
import math

import numpy as np

import kinfault

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--samples", type=int, default=200_000, help="Monte Carlo samples N")
parser.add_argument("--step", type=float, default=3.0, help="Δq, degrees (the paper's 3°)")
parser.add_argument("--out", default="fig10.png", help="the figure's file (with matplotlib)")
args = parser.parse_args()

arm = kinfault.Model.preset("ssrms-5m")
r = kinfault.sweep(arm, 4, step=math.radians(args.step), samples=args.samples)
angles = np.degrees(r.sweep.angles)
ci = r.ckpi.ci
peak = ci.max()
print(f"J4 lock analysis on {arm.name}: N = {r.samples}, Δq = {args.step}°, m = {len(angles)} lock angles")
print(f"CKPI peaks at {peak:.6g} with J4 at {', '.join(f'{a:g}°' for a in angles[ci >= peak * (1 - 1e-9)])}")
print("entropy weights: " + ", ".join(f"{w:.4f}" for w in r.ckpi.weights))

try:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
except ImportError:
    print("matplotlib is not installed: no figure")
else:
    table = r.to_dict()["result"]["sweep"]["results"]
    names = [
        ("reachable_volume_m3", "W_P"),
        ("partial_orientation_volume_m3", "W_OP"),
        ("full_orientation_volume_m3", "W_OF"),
        ("min_singular_value_mean", "s̄_G"),
        ("min_singular_value_std", "ŝ_G"),
        ("condition_number_mean", "k̄_G"),
    ]
    fig, axes = plt.subplots(4, 2, figsize=(10, 11), sharex=True)
    for ax, (field, label) in zip(axes.flat, names):
        ax.plot(angles, [row[field] for row in table])
        ax.set_ylabel(label)
    for ax, (values, label) in zip(axes.flat[6:], [(ci, "CI"), (r.ckpi.normalized, "m·CI")]):
        ax.plot(angles, values, color="black")
        ax.set_ylabel(label)
        ax.set_xlabel("J4 lock angle (°)")
    fig.suptitle(f"Fig. 10: J4 lock analysis, {arm.name}, N = {r.samples}")
    fig.tight_layout()
    fig.savefig(args.out, dpi=120)
    print(f"wrote {args.out}")
