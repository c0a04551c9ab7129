#!/bin/sh
# End to end: the firmware example (firmware_examples/) builds for the Cortex-M7 with
# arm-none-eabi-gcc from a header that eigcal-lut generates, runs under QEMU (MPS2 AN500,
# semihosting) when qemu-system-arm is installed, and prints the same checksums as its host
# build; the hosted ECU example rectifies the same frame from stdin to the same bytes.
# Skipped (exit 0) without arm-none-eabi-gcc.
set -eu
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
BIN=${EIGCAL_BIN:-build/bin}
case $BIN in /*) ;; *) BIN="$ROOT/$BIN" ;; esac
T=$(mktemp -d "${TMPDIR:-/tmp}/eigcal-e2e-fw.XXXXXX")
trap 'rm -rf "$T"' EXIT

fail() { echo "FAIL: $*" >&2; exit 1; }

if ! command -v arm-none-eabi-gcc > /dev/null 2>&1; then
    echo "SKIP: arm-none-eabi-gcc not installed (apt-get install gcc-arm-none-eabi)"
    exit 0
fi
[ -x "$BIN/eigcal-lut" ] || fail "no $BIN/eigcal-lut: run make first"

# 1. build: header, firmware (with its size), host build, ECU example (EIGCAL_QUICK: the two
#    host programs link the tree's core archive instead of compiling the core twice more,
#    unless it is instrumented, as in make sanitize)
BUILD=${EIGCAL_BUILD:-build}
case $BUILD in /*) ;; *) BUILD="$ROOT/$BUILD" ;; esac
host_core=
if [ -n "${EIGCAL_QUICK:-}" ] && [ -f "$BUILD/lib/libeigcal.a" ] &&
    ! nm "$BUILD/lib/libeigcal.a" 2> /dev/null | grep -q '__asan\|__ubsan'; then
    host_core="HOST_CORE=$BUILD/lib/libeigcal.a"
fi
# shellcheck disable=SC2086
make -s -C "$ROOT/firmware_examples" LUT="$BIN/eigcal-lut" OUT="$T/fw" $host_core all > "$T/build.txt" 2>&1 \
    || { cat "$T/build.txt"; fail "firmware build failed"; }
cat "$T/build.txt"
grep -q "text.*data.*bss" "$T/build.txt" || fail "no size printed"
grep -q "const union { int32_t v\[[0-9]*\]; EIGCAL_LUT_ALIGN_MEMBERS } cam_front_map_u" "$T/fw/lut_cam.h" || fail "header not generated"
arm-none-eabi-readelf -h "$T/fw/rectify-m7.elf" | grep -q "Machine:.*ARM" || fail "not an ARM ELF"
arm-none-eabi-readelf -A "$T/fw/rectify-m7.elf" | grep -q "Tag_ABI_VFP_args: VFP registers" \
    || fail "firmware not built for the hard-float ABI"
# the tables are constant data (flash), not copied to RAM
data=$(arm-none-eabi-size "$T/fw/rectify-m7.elf" | awk 'NR == 2 { print $2 }')
[ "$data" -lt 1024 ] || fail "tables landed in .data ($data bytes)"

# 2. host build of the firmware program
"$T/fw/rectify-host" > "$T/host.txt"
cat "$T/host.txt"
grep -q "^checksum fnv1a64 0x[0-9a-f]\{16\}$" "$T/host.txt" || fail "no checksum from the host build"
grep -q "^view front 640x400 .* output fnv1a64 0x" "$T/host.txt" || fail "no front view line"
grep -q "^view left 640x400 .* output fnv1a64 0x" "$T/host.txt" || fail "no left view line"

# 3. the firmware under QEMU: the same lines, byte for byte
if command -v qemu-system-arm > /dev/null 2>&1; then
    timeout 120 qemu-system-arm -machine mps2-an500 -nographic -monitor none -serial none \
        -chardev file,id=semi,path="$T/target.txt" \
        -semihosting-config enable=on,target=native,chardev=semi \
        -kernel "$T/fw/rectify-m7.elf" || fail "the firmware failed under QEMU (status $?)"
    cat "$T/target.txt"
    cmp -s "$T/host.txt" "$T/target.txt" || fail "target and host checksums differ"
    echo "target (QEMU mps2-an500, Cortex-M7) and host checksums agree"
else
    echo "qemu-system-arm not installed: checked only the host build (apt-get install qemu-system-arm)"
fi

# 4. the hosted ECU example: the pattern through stdin gives the front view's checksum
"$T/fw/ecu_rectify" --pattern 1 > "$T/frame.raw"
[ "$(wc -c < "$T/frame.raw")" -eq 256000 ] || fail "pattern frame has the wrong size"
"$T/fw/ecu_rectify" < "$T/frame.raw" > "$T/out.raw" 2> "$T/ecu.txt"
cat "$T/ecu.txt"
want=$(sed -n 's/^view front .* output fnv1a64 \(0x[0-9a-f]*\)$/\1/p' "$T/host.txt")
got=$(sed -n 's/.*1 frames, view front 640x400, output fnv1a64 \(0x[0-9a-f]*\)$/\1/p' "$T/ecu.txt")
[ -n "$want" ] && [ "$want" = "$got" ] || fail "ECU example checksum $got, firmware $want"
"$T/fw/ecu_rectify" --pattern 3 | "$T/fw/ecu_rectify" --view left > "$T/out3.raw" 2> "$T/ecu3.txt"
grep -q "3 frames, view left" "$T/ecu3.txt" || fail "three frames not counted"
[ "$(wc -c < "$T/out3.raw")" -eq 768000 ] || fail "three output frames have the wrong size"
# a truncated frame is an error (1), an unknown view a usage error (2)
set +e
head -c 1000 "$T/frame.raw" | "$T/fw/ecu_rectify" > /dev/null 2>&1; rc=$?
[ "$rc" -eq 1 ] || fail "truncated frame: exit $rc, expected 1"
"$T/fw/ecu_rectify" --view back < /dev/null > /dev/null 2>&1; rc=$?
[ "$rc" -eq 2 ] || fail "unknown view: exit $rc, expected 2"
set -e
echo "firmware: all checks passed"
