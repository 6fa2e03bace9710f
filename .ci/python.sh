#!/usr/bin/env bash
# The Python bindings (host/python): format, clippy, then a fresh virtual environment with
# the locked packages (host/python/requirements/highway-env.txt), `pip install ./host/python`
# and the pytest suite. Runs on a clean clone with a Rust toolchain and Python 3.11 (with
# venv; the lock was resolved for it: numpy 2.4 needs >= 3.11); needs PyPI.
set -euo pipefail
cd "$(dirname "$0")/.."

step() { printf '\n==> [%ds] %s\n' "$SECONDS" "$*"; }
# Absolute, so the tests (run from their own folder) find the binary.
target=$(realpath -m "${CARGO_TARGET_DIR:-target}")

step "python bindings: format and clippy (warnings are errors)"
cargo fmt --manifest-path host/python/Cargo.toml --check
# --locked: a stale host/python/Cargo.lock fails, not rewritten (so does the pip build
# below: pyproject.toml's [tool.maturin] sets `locked = true`).
cargo clippy --locked --manifest-path host/python/Cargo.toml -- -D warnings

step "the hwirl binary the tests compare against (hwirl reproduce)"
# The debug build the README session and the interop steps already made (the same package
# selection, so nothing is compiled again): its reproduce takes about 2.5 s, and a release
# build only for this comparison cost about six minutes of CI.
cargo build -q -p hwirl -p hwirl-fw

step "fresh virtual environment, the locked packages, pip install ./host/python"
venv="$target/python-venv"
rm -rf "$venv"
python3 -m venv "$venv"
# Every package of the test environment (highway-env and all it brings, pygame-ce among
# them, run headless; pytest, scipy) pinned with hashes in one lock; then hwirl itself,
# adding nothing the lock did not pin (--no-deps; pip check: the lock satisfies it).
# --no-compile: no bytecode for all of matplotlib and pandas; Python compiles what the
# tests import when they import it.
"$venv/bin/pip" install --quiet --disable-pip-version-check --no-compile --require-hashes \
    -r host/python/requirements/highway-env.txt
"$venv/bin/pip" install --quiet --disable-pip-version-check --no-deps ./host/python
"$venv/bin/pip" check

step "pytest (host/python/tests)"
status=0
# From the tests folder, so `import hwirl` is the installed package, not the source tree.
(cd host/python/tests && HWIRL_CLI="$target/debug/hwirl" "$venv/bin/python" -m pytest -q -p no:cacheprovider) || status=$?
if [ "$status" -eq 5 ]; then
    echo "pytest collected no tests: that is a failure here" >&2
fi
if [ "$status" -ne 0 ]; then
    exit "$status"
fi

echo
echo "python bindings passed in ${SECONDS}s"
