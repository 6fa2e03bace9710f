#!/usr/bin/env bash
# Interop with the real MCUmgr tools: unmodified smpmgr (pinned, in its own venv) against
# `hwirl-fw serve`, over UDP and over a pseudo-terminal: upgrade, image state-read,
# image state-write --confirm, os reset; then the firmware drives what smpmgr installed.
# Prints each upload's time.
#
# `upgrade` runs with smpmgr's default `--format mcuboot`: it parses the image's MCUboot
# header and TLVs (hwirl images are MCUboot images) for the hash it names.
set -euo pipefail
cd "$(dirname "$0")/.."

venv=target/smp-venv
if [ "$("$venv/bin/pip" show smpmgr 2>/dev/null | sed -n 's/^Version: //p')" != 0.19.1 ]; then
    python3 -m venv "$venv"
    "$venv/bin/pip" install -q smpmgr==0.19.1 smpclient==7.3.0 smp==4.3.0
fi
smpmgr="$PWD/$venv/bin/smpmgr"
cargo build -q -p hwirl -p hwirl-fw
bin="$PWD/target/debug"
work=$(mktemp -d)
trap 'kill $(jobs -p) 2>/dev/null || true; rm -rf "$work"' EXIT
cd "$work"
"$bin/hwirl" keygen --out keys >/dev/null
"$bin/hwirl" export --rules LM3 --key keys/hwirl.key --seq 1 --version 0.0.1 --out lm3.hwi >/dev/null
"$bin/hwirl" export --rules MN --key keys/hwirl.key --seq 2 --version 0.0.2 --out mn.hwi >/dev/null

# Wait until the firmware's log ($1) has a line starting with $2; print the rest.
wait_log() {
    for _ in $(seq 200); do
        if line=$(grep -m1 "^$2" "$1"); then
            echo "${line#"$2"}"
            return 0
        fi
        sleep 0.05
    done
    echo "the firmware did not log '$2':" >&2
    cat "$1" >&2
    return 1
}

# Upgrade with $1 (smpmgr's transport options), then read, confirm and reset.
session() {
    local how=$1 name=$2
    start=$(date +%s.%N)
    # shellcheck disable=SC2086 # the options are words
    $smpmgr $how upgrade lm3.hwi >/dev/null
    end=$(date +%s.%N)
    echo "$name: smpmgr upgrade of a policy-only image ($(stat -c %s lm3.hwi) bytes): $(awk "BEGIN { printf \"%.2f\", $end - $start }") s"
    # shellcheck disable=SC2086
    states=$($smpmgr $how image state-read)
    echo "$states" | grep -q "version='0.0.1'" || { echo "$states" >&2; return 1; }
    echo "$states" | grep -q "confirmed=True" || { echo "$states" >&2; return 1; }
    # shellcheck disable=SC2086
    $smpmgr $how upgrade mn.hwi >/dev/null
    # shellcheck disable=SC2086
    $smpmgr $how image state-write --confirm >/dev/null
    # shellcheck disable=SC2086
    states=$($smpmgr $how image state-read)
    echo "$states" | grep -q "version='0.0.2'" || { echo "$states" >&2; return 1; }
    # shellcheck disable=SC2086
    $smpmgr $how os reset >/dev/null
}

"$bin/hwirl-fw" serve --flash udp.bin --udp 127.0.37.1:1337 --pubkey keys/hwirl.pub --resets 3 >udp.log 2>&1 &
wait_log udp.log "hwirl-fw: SMP over UDP on " >/dev/null
session "--ip 127.0.37.1" udp
wait
"$bin/hwirl-fw" drive --flash udp.bin --ticks 100 --pubkey keys/hwirl.pub --json | grep -q '"sequence":2'

"$bin/hwirl-fw" serve --flash pty.bin --serial-pty --pubkey keys/hwirl.pub --resets 3 >pty.log 2>&1 &
pty=$(wait_log pty.log "hwirl-fw: SMP serial on ")
session "--port $pty" pty
wait
"$bin/hwirl-fw" drive --flash pty.bin --ticks 100 --pubkey keys/hwirl.pub --json | grep -q '"sequence":2'
grep -c "booted slot" udp.log pty.log
echo "smpmgr interop passed over UDP and the pty"
