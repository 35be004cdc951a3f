#!/usr/bin/env bash
# Compile bench/pinocchio_bench.cpp against the Pinocchio headers shipped in the
# `pin` wheel (PyPI), header-only, single thread, -O3 -march=native.
#   output: bench/target/pinocchio_bench
# Needs: g++ (C++17), `pip install pin cmeel-eigen` (the pin wheel ships
# Pinocchio's and Boost's headers; Eigen's headers come from cmeel-eigen).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
PY="${PYTHON:-python3}"

# Install what is missing (ordinary PyPI client).
if ! "$PY" -c "import pinocchio" 2>/dev/null; then
  echo "build_pinocchio: installing pin from PyPI" >&2
  "$PY" -m pip install --quiet pin >&2
fi

# The cmeel prefix that holds include/pinocchio, found from the Python package.
prefix="$("$PY" - <<'EOF'
import os, pinocchio
d = os.path.dirname(os.path.abspath(pinocchio.__file__))
while d != os.path.dirname(d):
    if os.path.isdir(os.path.join(d, "include", "pinocchio")):
        print(d)
        break
    d = os.path.dirname(d)
else:
    raise SystemExit("include/pinocchio not found above " + pinocchio.__file__)
EOF
)"
if [ ! -f "$prefix/include/eigen3/Eigen/Core" ]; then
  echo "build_pinocchio: installing cmeel-eigen (Eigen headers) from PyPI" >&2
  "$PY" -m pip install --quiet cmeel-eigen >&2
fi
[ -f "$prefix/include/eigen3/Eigen/Core" ] || { echo "Eigen headers not found under $prefix" >&2; exit 1; }
[ -d "$prefix/include/boost" ] || { echo "Boost headers not found under $prefix" >&2; exit 1; }

mkdir -p "$here/target"
CXX="${CXX:-g++}"
# Compile definitions are those of pinocchio::pinocchio_headers
# (lib/cmake/pinocchio/pinocchioTargets.cmake); no template instantiation, so
# everything is inlined and compiled with -march=native here.
set -x
"$CXX" -std=c++17 -O3 -march=native -DNDEBUG \
  -DBOOST_MPL_LIMIT_LIST_SIZE=30 -DBOOST_MPL_LIMIT_VECTOR_SIZE=30 \
  -DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS -DBOOST_FUSION_INVOKE_MAX_ARITY=12 \
  -isystem "$prefix/include" -isystem "$prefix/include/eigen3" \
  "$here/pinocchio_bench.cpp" -o "$here/target/pinocchio_bench"
