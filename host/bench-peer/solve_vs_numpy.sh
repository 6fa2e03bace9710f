#!/bin/sh
# The whole value iteration of numpy/scipy against `hwirl solve` (generic CSR and factored
# highway) on the exported highway, end to end, back to back, and their ratios (issue 23;
# figures in BENCHMARKS.md). Run from the workspace root:
#
#   host/bench-peer/solve_vs_numpy.sh [ROUNDS]
#
# Builds the release binary, writes the highway folder with `hwirl export-mdp` and the
# sweep bench's dense reward (`((i * 7919) % 1000) / 1000 - 0.5` per pair i) into
# $HWIRL_SOLVE_DIR (default: $CARGO_TARGET_DIR/solve-mdp) unless it is there, and makes a
# venv with numpy and scipy under $CARGO_TARGET_DIR (default: target) unless $VENV points
# at one. HWIRL_BINARIES=A,B runs each of these binaries in every round instead (before
# and after a change, back to back).
set -eu
target=${CARGO_TARGET_DIR:-target}
dir="${HWIRL_SOLVE_DIR:-$target/solve-mdp}/highway"
venv=${VENV:-$target/venv}
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
    "$venv/bin/pip" install --quiet numpy scipy
fi
here=$(dirname "$0")
cargo build --release -p hwirl
hwirl="$target/release/hwirl"
if [ ! -f "$dir/reward.csv" ]; then
    "$hwirl" export-mdp --out "$dir"
    "$venv/bin/python" - "$dir/reward.csv" <<'PY'
import sys
with open(sys.argv[1], "w") as f:
    f.write("state,action,reward\n")
    for i in range(25000):
        f.write(f"{i // 5},{i % 5},{((i * 7919) % 1000) / 1000 - 0.5!r}\n")
PY
fi
echo "# $(uname -m), $(nproc) cores, load average: $(cut -d' ' -f1-3 /proc/loadavg)"
env -u OPENBLAS_CORETYPE -u OPENBLAS_L2_SIZE \
    "$venv/bin/python" "$here/numpy_solve.py" "${HWIRL_BINARIES:-$hwirl}" "$dir" "${1:-3}"
echo "# load average: $(cut -d' ' -f1-3 /proc/loadavg)"
