#!/usr/bin/env bash
# Wall time of unmodified smpmgr's `image upload` of one image to `hwirl-fw serve` (release
# build), over UDP and the pty, with smpmgr's default and faster settings, on a fresh flash
# each time (BENCHMARKS.md, "Upload time of the format's largest image").
#
#   cargo build --release -p hwirl -p hwirl-fw
#   cargo run --release -p hwirl --example largest_image -- keys/hwirl.key 5 largest.hwi
#   firmware-sim/bench/smp_upload_times.sh largest.hwi keys/hwirl.pub [ROUNDS]
#
# smpmgr comes from target/smp-venv (the README's firmware session installs it there).
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
img=$(realpath "${1:?usage: smp_upload_times.sh IMAGE PUBKEY [ROUNDS]}")
pub=$(realpath "${2:?usage: smp_upload_times.sh IMAGE PUBKEY [ROUNDS]}")
rounds=${3:-3}
fw=$root/target/release/hwirl-fw
smp=$root/target/smp-venv/bin/smpmgr
for tool in "$fw" "$smp"; do
    [ -x "$tool" ] || { echo "missing $tool (see the header of this script)" >&2; exit 1; }
done
dir=$(mktemp -d)
trap 'kill $(jobs -p) 2>/dev/null || true; rm -rf "$dir"' EXIT
# One upload: the transport (udp or pty), then smpmgr's own options.
upload() {
    local transport=$1 log=$dir/fw.log
    shift
    rm -f "$dir/flash.bin"
    if [ "$transport" = udp ]; then
        "$fw" serve --flash "$dir/flash.bin" --udp 127.0.57.1:1337 --pubkey "$pub" >"$log" 2>&1 &
        ready="SMP over UDP"
        target=(--ip 127.0.57.1)
    else
        "$fw" serve --flash "$dir/flash.bin" --serial-pty --pubkey "$pub" >"$log" 2>&1 &
        ready="SMP serial on"
    fi
    local pid=$!
    for _ in $(seq 100); do grep -q "$ready" "$log" && break; sleep 0.1; done
    [ "$transport" = udp ] || target=(--port "$(sed -n 's/.*SMP serial on \([^ ]*\).*/\1/p' "$log")")
    local start end
    start=$(date +%s.%N)
    "$smp" "${target[@]}" "$@" image upload "$img" >/dev/null
    end=$(date +%s.%N)
    kill "$pid"
    wait "$pid" 2>/dev/null || true
    echo "$start $end" | awk '{printf "%.2f s", $2 - $1}'
}
echo "$(basename "$img"): $(stat -c %s "$img") bytes, $rounds rounds, load $(cut -d' ' -f1-3 /proc/loadavg)"
for round in $(seq "$rounds"); do
    start=$(date +%s.%N)
    "$smp" --help >/dev/null
    echo "round $round: smpmgr start-up $(echo "$start $(date +%s.%N)" | awk '{printf "%.2f s", $2 - $1}')"
    echo "  UDP, default:                         $(upload udp)"
    echo "  UDP, --mtu 2048:                      $(upload udp --mtu 2048)"
    echo "  pty, default:                         $(upload pty)"
    echo "  pty, --line-length 512 --line-buffers 4: $(upload pty --line-length 512 --line-buffers 4)"
done
