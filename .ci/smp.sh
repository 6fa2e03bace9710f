#!/usr/bin/env bash
# Interop with the real MCUmgr tools: unmodified smpmgr (pinned, in its own venv) against
# `hwirl-fw serve`, over UDP and over a pseudo-terminal: upgrade, image state-read,
# image state-write --confirm, os reset; then the firmware drives what smpmgr installed.
# Then, over UDP, MCUmgr's staging (an upload alone does not boot; a state-write test marks
# it pending; the reset tests it; its self-test confirms it) and the security counter (a
# downgrade after the newer slot is damaged is refused, and the older image never boots).
# Last, `hwirl-fw run` drives while smpmgr manages it over UDP and the pty at once: the
# statistics group (list, get), the recorded drive over the file group (downloaded over
# UDP and the pty, learned from by `hwirl train --demo`), an upload and a state-read while
# the car drives, a test and the reset that swaps the image; no control step overran its
# period. Beside it, `hwirl-fw run --replan` in dense traffic with an image that carries its
# reward: smpmgr's `statistics get replan` shows a plan finished, with no overrun.
# Prints each upload's time.
#
# `upgrade` runs with smpmgr's default `--format mcuboot`: it parses the image's MCUboot
# header and TLVs (hwirl images are MCUboot images) for the hash it names.
set -euo pipefail
cd "$(dirname "$0")/.."

venv=target/smp-venv
# The full lock: every package smpmgr brings, pinned, with hashes (.ci/smp-requirements.in
# says how it is made). Installed again unless the venv holds exactly the lock's packages
# (the README's firmware session, which runs first in CI, installs the same lock).
requirements=.ci/smp-requirements.txt
pins() { tr 'A-Z_.' 'a-z--' | sort; }
locked=$(sed -n 's/^\([A-Za-z0-9_.-]*==[^ ]*\).*/\1/p' "$requirements" | pins)
if [ "$("$venv/bin/pip" freeze 2>/dev/null | pins)" != "$locked" ]; then
    rm -rf "$venv"
    python3 -m venv "$venv"
    "$venv/bin/pip" install -q --require-hashes -r "$requirements"
fi
[ "$("$venv/bin/pip" freeze | pins)" = "$locked" ]
smpmgr="$PWD/$venv/bin/smpmgr"
smpmgr_python="$PWD/$venv/bin/python"
cargo build -q -p hwirl -p hwirl-fw
bin="$PWD/target/debug"
work=$(mktemp -d)
trap 'kill $(jobs -p) 2>/dev/null || true; rm -rf "$work"' EXIT
cd "$work"
"$bin/hwirl" keygen --out keys >/dev/null
"$bin/hwirl" export --rules LM3 --key keys/hwirl.key --seq 1 --version 0.0.1 --out lm3.hwi >/dev/null
"$bin/hwirl" export --rules MN --key keys/hwirl.key --seq 2 --version 0.0.2 --out mn.hwi >/dev/null
# MN learned with its reward in the default traffic, for the re-planning run at the end
# (trained while the sessions below run).
"$bin/hwirl" export --train-style MN --with-reward --key keys/hwirl.key --seq 1 --version 0.1.0 --out mn-reward.hwi >export.log 2>&1 &
export_job=$!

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

# The image hash smpmgr's state-write takes: the SHA256 TLV, read with smpclient's own
# MCUboot parser (as `smpmgr upgrade` reads it).
image_hash() {
    "$smpmgr_python" -c 'import sys
from smpclient.mcuboot import IMAGE_TLV, ImageInfo
print(ImageInfo.load_file(sys.argv[1]).get_tlv(IMAGE_TLV.SHA256).value.hex())' "$1"
}
# The state-read entry of the image with version $2 in the state-read output $1, one line.
entry() {
    echo "$1" | tr -d '\n' | sed 's/ImageState(/\n/g' | grep "version='$2'" || true
}
expect() {
    case "$1" in
    *"$2"*) ;;
    *)
        echo "expected '$2' in: $1" >&2
        return 1
        ;;
    esac
}

"$bin/hwirl-fw" serve --flash stage.bin --udp 127.0.37.2:1337 --pubkey keys/hwirl.pub --resets 4 >stage.log 2>&1 &
wait_log stage.log "hwirl-fw: SMP over UDP on " >/dev/null
ip="--ip 127.0.37.2"
# shellcheck disable=SC2086
$smpmgr $ip upgrade lm3.hwi >/dev/null
# Run smpmgr with $1 (its words), then read the states: the image of version $2 has
# each of the flags that follow.
after() {
    local words=$1 version=$2 e
    shift 2
    # shellcheck disable=SC2086 # the options are words
    $smpmgr $ip $words >/dev/null
    # shellcheck disable=SC2086
    e=$(entry "$($smpmgr $ip image state-read)" "$version")
    for flag in "$@"; do
        expect "$e" "$flag"
    done
}
# An upload alone stages the image: listed, bootable, not pending; a reset keeps it staged.
after "image upload mn.hwi" 0.0.2 bootable=True pending=False
after "os reset" 0.0.2 pending=False active=False
# A test marks it pending; the reset boots it in its test state; its self-test confirms it.
after "image state-write $(image_hash mn.hwi)" 0.0.2 pending=True
after "os reset" 0.0.2 active=True confirmed=True
# shellcheck disable=SC2086
$smpmgr $ip image state-write --confirm >/dev/null
# shellcheck disable=SC2086
$smpmgr $ip os reset >/dev/null
wait
grep -q "self-test of sequence 2 passed" stage.log
grep -q "security counter raised from 1 to 2" stage.log

# One byte of slot B's image (sequence 2) overwritten: the older image in slot A is below the security
# counter, so the fallback drives, and smpmgr's upgrade back to it is refused.
printf '\x55' | dd of=stage.bin bs=1 seek=$((8192 + 454656 + 500)) conv=notrunc status=none
"$bin/hwirl-fw" serve --flash stage.bin --udp 127.0.37.2:1337 --pubkey keys/hwirl.pub --resets 1 >down.log 2>&1 &
wait_log down.log "hwirl-fw: SMP over UDP on " >/dev/null
grep -q "booted no valid image" down.log
grep -q "below the security counter 2" down.log
# shellcheck disable=SC2086
if out=$($smpmgr $ip upgrade lm3.hwi 2>&1); then
    echo "smpmgr's downgrade after slot corruption was not refused: $out" >&2
    exit 1
fi
expect "$out" "security counter"
grep -q "refused: image sequence number is below the security counter (2)" down.log
# shellcheck disable=SC2086
$smpmgr $ip os reset >/dev/null
wait
"$bin/hwirl-fw" drive --flash stage.bin --ticks 100 --pubkey keys/hwirl.pub --json | grep -q '"boot":"fallback"'

# Re-planning while managed, beside the run below: `hwirl-fw run --replan` in dense
# traffic; smpmgr installs MN with its reward (upload, test, reset: the self-test confirms
# it), and its `statistics get replan` shows a plan finished (checked after the run below;
# 20 sweeps a period, so the plan finishes soon after the estimate leaves the band).
# (An earlier `wait` may have reaped the export already: its image is the check.)
wait "$export_job" 2>/dev/null || true
[ -s mn-reward.hwi ] || { cat export.log >&2; exit 1; }
replan_start=$(date +%s.%N)
"$bin/hwirl-fw" run --flash replan.bin --udp 127.0.37.4:1337 --pubkey keys/hwirl.pub --resets 2 \
    --traffic 0.4,0.6,0.8,0.39,0.65,0.91 --replan --replan-budget 20000 --json >replan.log 2>&1 &
replan_job=$!
wait_log replan.log "hwirl-fw: SMP over UDP on " >/dev/null
$smpmgr --ip 127.0.37.4 upgrade mn-reward.hwi >/dev/null

# Drive while managed: `hwirl-fw run` drives at its period while smpmgr uploads over UDP,
# reads the states over the pty and the statistics over UDP; the reset swaps the image.
"$bin/hwirl-fw" run --flash run.bin --udp 127.0.37.3:1337 --serial-pty --pubkey keys/hwirl.pub --resets 1 >run.log 2>&1 &
run_job=$!
pty=$(wait_log run.log "hwirl-fw: SMP serial on ")
ip="--ip 127.0.37.3"
# The value of field $2 in the output of `smpmgr statistics get` ($1).
field() {
    echo "$1" | tr -d ' \n' | sed -n "s/.*'$2':\([0-9]*\).*/\1/p"
}
# shellcheck disable=SC2086
groups=$($smpmgr $ip statistics list)
expect "$groups" drive
expect "$groups" firmware
# shellcheck disable=SC2086
before=$(field "$($smpmgr $ip statistics get drive)" steps)
# shellcheck disable=SC2086
$smpmgr $ip image upload lm3.hwi >/dev/null
e=$(entry "$($smpmgr --port "$pty" image state-read)" 0.0.1)
expect "$e" bootable=True
# shellcheck disable=SC2086
after=$(field "$($smpmgr $ip statistics get drive)" steps)
[ "$after" -gt "$before" ] || { echo "the car did not drive during the upload ($before -> $after steps)" >&2; exit 1; }
# The recorded drive over the file group while the car drives (over UDP and the pty): the
# CSV `hwirl drive --csv` writes, which `hwirl train --demo` learns from; another name is
# not found (Zephyr's FS_MGMT_ERR_FILE_NOT_FOUND).
# shellcheck disable=SC2086
$smpmgr $ip file download /drive.csv drive.csv >/dev/null
$smpmgr --port "$pty" file download /drive.csv drive-pty.csv >/dev/null
for f in drive.csv drive-pty.csv; do
    [ "$(head -1 "$f")" = "t,lane,d1,d2,d3,action" ] || { echo "$f: not a drive: $(head -2 "$f")" >&2; exit 1; }
done
recorded=$(($(wc -l <drive.csv) - 1))
[ "$recorded" -ge 1 ] || { echo "no step recorded" >&2; exit 1; }
# shellcheck disable=SC2086
if out=$($smpmgr $ip file download /nope.csv nope.csv 2>&1); then
    echo "a download of a file that is not there succeeded: $out" >&2
    exit 1
fi
expect "$out" FILE_NOT_FOUND
"$bin/hwirl" train --demo drive.csv --out trained >/dev/null
[ -s trained/policy.csv ]
# shellcheck disable=SC2086
fw=$($smpmgr $ip statistics get firmware)
[ "$(field "$fw" flash_erases)" -ge 1 ] || { echo "no erase counted: $fw" >&2; exit 1; }
[ "$(field "$fw" boots)" = 1 ] || { echo "boots: $fw" >&2; exit 1; }
# shellcheck disable=SC2086
$smpmgr $ip image state-write "$(image_hash lm3.hwi)" >/dev/null
# shellcheck disable=SC2086
$smpmgr $ip os reset >/dev/null
wait "$run_job"
grep -q "self-test of sequence 1 passed" run.log
grep "^hwirl-fw: drove " run.log
grep -q "; 0 overruns$" run.log
"$bin/hwirl-fw" drive --flash run.bin --ticks 100 --pubkey keys/hwirl.pub --json | grep -q '"sequence":1'

# The re-planning run: a plan finished, as smpmgr reads it; then the reset that ends it,
# whose last line is the `--json` summary (re-planning since that reset: none yet).
replans=0
for _ in $(seq 600); do
    replan=$($smpmgr --ip 127.0.37.4 statistics get replan)
    replans=$(field "$replan" replans)
    [ "${replans:-0}" -ge 1 ] && break
    sleep 0.1
done
[ "${replans:-0}" -ge 1 ] || { echo "no plan finished: $replan" >&2; cat replan.log >&2; exit 1; }
[ "$(field "$replan" last_sweeps)" -ge 1 ] || { echo "a plan of no sweeps: $replan" >&2; exit 1; }
replan_took=$(awk "BEGIN { printf \"%.1f\", $(date +%s.%N) - $replan_start }")
$smpmgr --ip 127.0.37.4 os reset >/dev/null
wait "$replan_job"
grep -q "self-test of sequence 1 passed" replan.log
grep -q "^hwirl-fw: re-planned for traffic" replan.log
grep "^hwirl-fw: drove " replan.log | grep -q "; 0 overruns;"
tail -1 replan.log | grep -q '"resets":2,"replan":{"replans":0,'
echo "smpmgr interop passed over UDP and the pty; staging, test, confirm and the security counter over UDP;"
echo "statistics, the recorded drive ($recorded steps downloaded, learned from) and drive-while-managed ($before -> $after steps during the upload)"
echo "re-planning while managed: MN with its reward in dense traffic, $replans plan(s) finished $replan_took s after its run started, 0 overruns"
