#!/usr/bin/env bash
# Run kinfault's criterion kernels bench, the NumPy and Pinocchio baselines,
# and print a table of ns/config and ratios.
#
#   bench/run_all.sh [--skip-cargo] [--cargo-filter REGEX] [--skip-pinocchio] [--n N]
#
# --cargo-filter passes a criterion filter, e.g. 'per_config|workspace' to
# skip the (slow, unused here) sweep group.
# RAYON_NUM_THREADS=1 bench/run_all.sh   gives kinfault's one-thread figures
# (the baselines are single-threaded).  Results and logs: bench/target/results/.
set -uo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/.." && pwd)"
out="$here/target/results"
PY="${PYTHON:-python3}"
skip_cargo=0
skip_pin=0
n=200000
filter=()
while [ $# -gt 0 ]; do
  case "$1" in
    --skip-cargo) skip_cargo=1 ;;
    --skip-pinocchio) skip_pin=1 ;;
    --n) n="$2"; shift ;;
    --cargo-filter) filter=("$2"); shift ;;
    -h|--help) sed -n '2,10p' "$0"; exit 0 ;;
    *) echo "unknown option: $1" >&2; exit 2 ;;
  esac
  shift
done
mkdir -p "$out"

echo "== machine"
model="$(lscpu 2>/dev/null | sed -n 's/^Model name:[[:space:]]*//p' | head -1)"
cpus="$(lscpu 2>/dev/null | sed -n 's/^CPU(s):[[:space:]]*//p' | head -1)"
tpc="$(lscpu 2>/dev/null | sed -n 's/^Thread(s) per core:[[:space:]]*//p' | head -1)"
echo "CPU: ${model:-unknown}; ${cpus:-$(nproc)} logical CPU(s), ${tpc:-?} thread(s) per core; $(uname -sr)"
echo "python: $("$PY" --version 2>&1); RAYON_NUM_THREADS=${RAYON_NUM_THREADS:-unset}"
echo "load average: $(cut -d' ' -f1-3 /proc/loadavg) (figures are only comparable on an otherwise idle machine)"
echo

# Python packages (ordinary PyPI client) when missing.
"$PY" -c "import numpy" 2>/dev/null || "$PY" -m pip install --quiet numpy
if [ "$skip_pin" = 0 ] && ! "$PY" -c "import pinocchio" 2>/dev/null; then
  "$PY" -m pip install --quiet pin cmeel-eigen || echo "pip install pin failed: Pinocchio skipped"
fi

echo "== kinfault: cargo bench -p kinfault --bench kernels -- --noplot ${filter[*]:-}"
if [ "$skip_cargo" = 1 ]; then
  echo "skipped (--skip-cargo); the table uses whatever criterion results already exist"
elif [ ! -f "$root/crates/kinfault/benches/kernels.rs" ] && ! grep -qs 'name *= *"kernels"' "$root/crates/kinfault/Cargo.toml"; then
  echo "kinfault's criterion bench 'kernels' does not exist (yet); continuing without it"
else
  if (cd "$root" && cargo bench -p kinfault --bench kernels -- --noplot "${filter[@]}") >"$out/cargo_bench.log" 2>&1; then
    grep -E '^(per_config|workspace|sweep)/|time:|thrpt:' "$out/cargo_bench.log" || tail -20 "$out/cargo_bench.log"
  else
    echo "cargo bench failed (see $out/cargo_bench.log); continuing — older criterion results, if any, are used:"
    tail -15 "$out/cargo_bench.log"
  fi
fi
echo

# The fastest of many repetitions of the same kernels (criterion's means follow this VM's load).
rm -f "$out/best_of.log"
if [ "$skip_cargo" = 0 ]; then
  echo "== kinfault: cargo bench -p kinfault --bench best_of"
  (cd "$root" && cargo bench -p kinfault --bench best_of) 2>/dev/null | tee "$out/best_of.log" | grep ' ns$' \
    || echo "best_of failed; the table has criterion's figures only"
  echo
fi

echo "== NumPy baseline (bench/numpy_baseline.py --n $n)"
rm -f "$out/numpy.json"
"$PY" "$here/numpy_baseline.py" --n "$n" | tee "$out/numpy.log" | grep -v '^{'
tail -1 "$out/numpy.log" | grep '^{' >"$out/numpy.json" || echo "NumPy baseline produced no JSON"
echo

rm -f "$out/pinocchio.json"
if [ "$skip_pin" = 0 ]; then
  echo "== Pinocchio baseline (bench/pinocchio_baseline.py --n $n)"
  if "$PY" -c "import pinocchio" 2>/dev/null; then
    [ -x "$here/target/pinocchio_bench" ] || bash "$here/build_pinocchio.sh" >"$out/build_pinocchio.log" 2>&1 \
      || echo "C++ build failed (see $out/build_pinocchio.log): Python-loop timing only"
    "$PY" "$here/pinocchio_baseline.py" --n "$n" --no-build | tee "$out/pinocchio.log" | grep -v '^{'
    tail -1 "$out/pinocchio.log" | grep '^{' >"$out/pinocchio.json" || echo "Pinocchio baseline produced no JSON"
  else
    echo "pinocchio not importable: skipped"
  fi
  echo
fi

# V_P from kinfault's own CLI, if a release binary already exists (never built here).
rm -f "$out/kinfault_workspace.json"
bin="${CARGO_TARGET_DIR:-$root/target}/release/kinfault"
if [ -x "$bin" ]; then
  # V_P only: the closing, not IK, decides the orientation sets (seconds saved, W_P the same).
  "$bin" workspace --model ssrms-5m --samples "$n" --orientation-estimator closing --json >"$out/kinfault_workspace.json" 2>/dev/null \
    || { echo "kinfault workspace failed; no CLI V_P"; rm -f "$out/kinfault_workspace.json"; }
fi

echo "== comparison"
"$PY" "$here/compare.py" --criterion "${CARGO_TARGET_DIR:-$root/target}/criterion" \
  --numpy "$out/numpy.json" --pinocchio "$out/pinocchio.json" --kinfault-workspace "$out/kinfault_workspace.json" \
  --best-of "$out/best_of.log"
