#!/usr/bin/env bash
# Runs the README's firmware session exactly as written (the shell blocks between the
# `firmware-session` markers, in order, in one shell), from the repository root, and
# fails if any command fails.
set -euo pipefail
cd "$(dirname "$0")/.."
script=$(sed -n '/<!-- firmware-session:begin -->/,/<!-- firmware-session:end -->/p' README.md \
    | sed -n '/^```sh$/,/^```$/{/^```/d;p}')
if [ -z "$script" ]; then
    echo "README.md has no firmware session block" >&2
    exit 1
fi
printf '%s\n' "$script"
# If a command fails, do not leave the background firmware waiting for a connection.
bash -euo pipefail -c "trap 'kill \$(jobs -p) 2>/dev/null || true' EXIT
$script"
