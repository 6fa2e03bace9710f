#!/usr/bin/env bash
# Interop with MCUboot's own tool: hwirl images are MCUboot images, so the real `imgtool`
# (pinned in .ci/mcuboot-requirements.txt, installed into its own venv under target/)
# must verify and dump every image hwirl exports, and the firmware must boot what
# imgtool signs and refuse what is tampered with or signed by another key.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD

venv=target/mcuboot-venv
requirements=.ci/mcuboot-requirements.txt
if ! cmp -s "$requirements" "$venv/requirements.txt" 2>/dev/null; then
    rm -rf "$venv"
    python3 -m venv "$venv"
    "$venv/bin/pip" install --quiet --disable-pip-version-check -r "$requirements"
    cp "$requirements" "$venv/requirements.txt"
fi
imgtool() { "$root/$venv/bin/imgtool" "$@"; }
[ "$("$root/$venv/bin/pip" show imgtool | sed -n 's/^Version: //p')" = 2.5.0 ]

cargo build --quiet -p hwirl -p hwirl-fw
export PATH="$root/target/debug:$PATH"
work=$(mktemp -d)
trap 'kill $(jobs -p) 2>/dev/null || true; rm -rf "$work"' EXIT
cd "$work"

fail() { echo "mcuboot interop: $*" >&2; exit 1; }
# `must_fail WHAT CMD...`: CMD must exit non-zero.
must_fail() {
    what=$1
    shift
    if "$@" >"$work/out" 2>&1; then
        cat "$work/out" >&2
        fail "$what: accepted, but must be refused"
    fi
}

# Keys: hwirl's PEM files are what imgtool reads, and imgtool's keys work in hwirl.
hwirl keygen --out keys >/dev/null
imgtool getpub -k keys/hwirl.key --encoding pem | grep -v '^#' >getpub.pem
cmp getpub.pem keys/hwirl.pub || fail "imgtool getpub -k keys/hwirl.key differs from keys/hwirl.pub"
imgtool keygen -t ed25519 -k other.pem
chmod 600 other.pem
imgtool getpub -k other.pem --encoding pem | grep -v '^#' >other.pub

# Every kind of image the CLI exports passes `imgtool verify` with the public key, and
# `imgtool dumpinfo` shows its version and TLVs.
hwirl export --rules LM3 --key keys/hwirl.key --seq 1 --version 1.2.3+4 --out lm3.hwi
hwirl export --rules MN --key other.pem --seq 2 --version 2.0.1 --out mn-other.hwi
hwirl train --style RM2 --learner bc --out rm2 >/dev/null
hwirl export --policy rm2/policy.csv --key keys/hwirl.key --seq 3 --style RM2-learned --out rm2.hwi
hwirl export --train-style LM2 --with-projection --with-reward --key keys/hwirl.key --seq 4 --version 0.4.0+7 --out lm2-full.hwi >/dev/null
hwirl export --train-style MA --with-projection --no-importance --key keys/hwirl.key --seq 5 --out ma-proj.hwi >/dev/null
hwirl export --train-style RN --with-reward --key keys/hwirl.key --seq 6 --out rn-reward.hwi >/dev/null
check_image() { # FILE PUBKEY VERSION
    imgtool verify -k "$2" "$1" >verify.txt || { cat verify.txt >&2; fail "imgtool verify -k $2 $1 failed"; }
    grep -q "Image version: $3\$" verify.txt || fail "$1: imgtool verify shows $(cat verify.txt)"
    imgtool dumpinfo "$1" >dump.txt
    grep -q "version: *$3\$" dump.txt || fail "$1: dumpinfo has no version $3"
    for tlv in 'SEC_CNT (0x50)' 'SHA256 (0x10)' 'KEYHASH (0x1)' 'ED25519 (0x24)'; do
        grep -qF "type: $tlv" dump.txt || fail "$1: dumpinfo shows no $tlv TLV"
    done
    hwirl inspect "$1" --pubkey "$2" >/dev/null || fail "hwirl inspect $1 --pubkey $2 failed"
}
check_image lm3.hwi keys/hwirl.pub 1.2.3+4
check_image mn-other.hwi other.pub 2.0.1+0
check_image rm2.hwi keys/hwirl.pub 0.0.0+0
check_image lm2-full.hwi keys/hwirl.pub 0.4.0+7
check_image ma-proj.hwi keys/hwirl.pub 0.0.0+0
check_image rn-reward.hwi keys/hwirl.pub 0.0.0+0
echo "imgtool verify and dumpinfo read all 6 exported images"

# Wrong key and tampering: imgtool and hwirl refuse.
must_fail "imgtool verify with another key" imgtool verify -k other.pub lm3.hwi
cp lm3.hwi tampered.hwi
printf '\x01' | dd of=tampered.hwi bs=1 seek=500 conv=notrunc status=none
must_fail "imgtool verify of a tampered image" imgtool verify -k keys/hwirl.pub tampered.hwi
must_fail "hwirl inspect of a tampered image" hwirl inspect tampered.hwi --pubkey keys/hwirl.pub
grep -q "SHA-256 mismatch" out || fail "hwirl inspect: $(cat out)"
# Tampered with the hash recomputed (what a careless attacker does): still refused.
python3 - <<'PY'
import hashlib, struct
b = bytearray(open("lm3.hwi", "rb").read())
hdr, ptlv, img = struct.unpack_from("<HHI", b, 8)
b[hdr + 600] ^= 0x04
at = hdr + img + ptlv
b[at + 8:at + 40] = hashlib.sha256(b[:at]).digest()
open("rehashed.hwi", "wb").write(b)
# The payload alone, for imgtool sign below.
open("payload.bin", "wb").write(bytes(b[hdr:hdr + img]))
PY
must_fail "imgtool verify of a re-hashed tampered image" imgtool verify -k keys/hwirl.pub rehashed.hwi

# imgtool signs a hwirl payload (lm3.hwi's, with byte 600 changed back below), and the
# firmware boots it. The payload of lm2-full.hwi is taken as it is.
python3 - <<'PY'
import struct
b = open("lm2-full.hwi", "rb").read()
hdr, ptlv, img = struct.unpack_from("<HHI", b, 8)
open("lm2-payload.bin", "wb").write(b[hdr:hdr + img])
b = open("lm3.hwi", "rb").read()
hdr, ptlv, img = struct.unpack_from("<HHI", b, 8)
open("lm3-payload.bin", "wb").write(b[hdr:hdr + img])
PY
sign() { # KEY VERSION SECURITY_COUNTER HEADER_SIZE PAYLOAD OUT
    imgtool sign --key "$1" --version "$2" --security-counter "$3" --header-size "$4" \
        --pad-header --align 4 --slot-size 0x6f000 "$5" "$6" >/dev/null
}
sign keys/hwirl.key 1.2.3 10 0x20 lm3-payload.bin lm3-imgtool.hwi
sign keys/hwirl.key 1.2.4+5 11 0x200 lm2-payload.bin lm2-imgtool.hwi
sign other.pem 9.9.9 12 0x20 lm3-payload.bin lm3-other.hwi
check_image lm3-imgtool.hwi keys/hwirl.pub 1.2.3+0
hwirl inspect lm2-imgtool.hwi --pubkey keys/hwirl.pub >/dev/null

# The firmware: boot what imgtool signed; refuse the tampered and the wrong-key images
# and keep driving the image it runs.
addr=127.14.0.1:1337
flash_image() { # IMAGE: one SMP upload (`hwirl flash`) to a firmware on flash.bin
    rm -f serve.txt
    # One reset: the one a completed upload asks for; a refused upload asks for none, so
    # the firmware is stopped after a failed flash.
    hwirl-fw serve --flash flash.bin --udp "$addr" --pubkey keys/hwirl.pub --resets 1 \
        >serve.txt 2>&1 &
    serve=$!
    for _ in $(seq 100); do grep -qs "SMP over UDP on" serve.txt && break; sleep 0.1; done
    status=0
    hwirl flash "$1" --udp "$addr" >flash.txt 2>&1 || status=$?
    if [ "$status" -ne 0 ]; then kill "$serve" 2>/dev/null || true; fi
    wait "$serve" 2>/dev/null || true
    return "$status"
}
booted() { # the line `hwirl-fw drive` prints about what it booted
    hwirl-fw drive --flash flash.bin --ticks 100 --seed 7 --pubkey keys/hwirl.pub | grep '^booted'
}
flash_image lm3-imgtool.hwi || fail "flashing the imgtool-signed image: $(cat flash.txt)"
booted | grep -q "sequence 10, style LM3" || fail "the imgtool-signed image did not boot: $(booted)"
flash_image lm2-imgtool.hwi || fail "flashing the imgtool-signed image (header 0x200): $(cat flash.txt)"
booted | grep -q "sequence 11, style LM2" || fail "the imgtool-signed LM2 image did not boot: $(booted)"
if flash_image lm3-other.hwi; then fail "the firmware accepted an image signed with another key"; fi
grep -q "signed for another key" flash.txt || fail "wrong key: $(cat flash.txt)"
if flash_image rehashed.hwi; then fail "the firmware accepted a tampered image"; fi
grep -q "signature does not verify" flash.txt || fail "tampered: $(cat flash.txt)"
booted | grep -q "sequence 11, style LM2" || fail "a refused image changed what boots: $(booted)"
echo "the firmware booted 2 imgtool-signed images and refused the wrong-key and tampered ones"
