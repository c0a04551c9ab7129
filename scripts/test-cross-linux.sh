#!/bin/sh
# make test-cross-linux: the capture end-to-end test (tests/e2e/capture.sh) on the board
# builds under qemu-user, with the fake camera (tests/shim) built for the same architecture,
# then the board's results compared with the native run's.
#
#   scripts/test-cross-linux.sh [ARCH...]     (aarch64 armhf; the builds from make cross-linux)
#
# No binfmt registration is needed: each tool runs as qemu-ARCH -L /usr/TRIPLET TOOL, and the
# shim is preloaded into the emulated program only (QEMU_SET_ENV), not into the host's.
# Compared, for each ARCH, byte for byte (cmp):
#   1. the noise-free closed loop of capture.sh (EIGCAL_CAPTURE_KEEP): session.txt, every
#      frame PNG, lines.txt and the calibration JSON of the native and the board run;
#   2. the native extract and calibrate run on the board's session against the board's own
#      lines and calibration (the same input for both, so this is the pipeline alone).
# (The calibration's "input" member, the session's path, is left out.) A calibration that is
# not byte-identical is accepted only within 1e-9 px over the image
# (eigcal-compare --max-px 1e-9); the script says which of the two it found.
set -eu
cd "$(dirname "$0")/.."
[ $# -gt 0 ] || set -- aarch64 armhf
OUT=${EIGCAL_CROSS_OUT:-build/cross-linux} # (one per run: the two can run side by side)
rm -rf "$OUT"
mkdir -p "$OUT"
fail() { echo "FAIL: $*" >&2; exit 1; }
command -v qemu-aarch64 > /dev/null || fail "no qemu-aarch64: sh scripts/deps.sh --cross-linux"

# The calibrations A and B: "bit-identical", or "within 1e-9 px" (exit 1 beyond it). The
# "input" member, the session's path, is left out of the byte comparison.
same_calib() {
    sed '/^  "input": /d' "$1" > "$3.a"
    sed '/^  "input": /d' "$2" > "$3.b"
    if cmp -s "$3.a" "$3.b"; then
        echo "bit-identical"
    else
        build/bin/eigcal-compare "$1" "$2" --max-px 1e-9 > "$3" 2>&1 ||
            { cat "$3" >&2; fail "$1 and $2 differ by more than 1e-9 px"; }
        echo "within 1e-9 px ($(grep -i 'max' "$3" | head -n 1))"
    fi
}
# Every file of session folder A is byte-identical in B and the other way round.
same_session() {
    (cd "$1" && find . -type f | sort) > "$OUT/files-a.txt"
    (cd "$2" && find . -type f | sort) > "$OUT/files-b.txt"
    cmp -s "$OUT/files-a.txt" "$OUT/files-b.txt" || fail "$1 and $2 list different files"
    while read -r f; do
        cmp -s "$1/$f" "$2/$f" || fail "$1/$f and $2/$f differ"
    done < "$OUT/files-a.txt"
    echo "$(wc -l < "$OUT/files-a.txt") files byte-identical"
}

start=$(date +%s)
EIGCAL_QUICK=1 EIGCAL_CAPTURE_KEEP="$OUT/native" EIGCAL_BIN=build/bin EIGCAL_BUILD=build \
    sh tests/e2e/capture.sh > "$OUT/native.log" 2>&1 || { cat "$OUT/native.log"; fail "native capture test"; }
echo "native capture test: $(( $(date +%s) - start )) s"

for a in "$@"; do
    case "$a" in
    aarch64) q=qemu-aarch64 t=aarch64-linux-gnu ;;
    armhf) q=qemu-arm t=arm-linux-gnueabihf ;;
    *) fail "unknown board architecture $a (aarch64 or armhf)" ;;
    esac
    [ -x "build/$a/bin/eigcal-capture" ] && [ -f "build/$a/tests/libfakecam.so" ] ||
        fail "no build/$a: make cross-linux"
    run="$q -L /usr/$t"
    start=$(date +%s)
    EIGCAL_QUICK=1 EIGCAL_CAPTURE_KEEP="$OUT/$a" EIGCAL_BIN="build/$a/bin" EIGCAL_BUILD="build/$a" \
        EIGCAL_RUN="$run" EIGCAL_PRELOAD_ENV=QEMU_SET_ENV=LD_PRELOAD \
        sh tests/e2e/capture.sh > "$OUT/$a.log" 2>&1 || { cat "$OUT/$a.log"; fail "$a capture test under $q"; }
    echo "$a capture test under $q: $(( $(date +%s) - start )) s ($(tail -n 1 "$OUT/$a.log"))"

    echo "$a session against the native one: $(same_session "$OUT/native/session" "$OUT/$a/session")"
    cmp -s "$OUT/native/lines.txt" "$OUT/$a/lines.txt" || fail "$a: lines.txt differs from the native run's"
    echo "$a lines against the native ones: byte-identical"
    echo "$a calibration against the native one: $(same_calib "$OUT/native/calib.json" "$OUT/$a/calib.json" "$OUT/$a-cmp1.txt")"

    build/bin/eigcal-extract "$OUT/$a/session" -o "$OUT/$a/lines-native.txt" > /dev/null ||
        fail "native eigcal-extract on the $a session"
    cmp -s "$OUT/$a/lines-native.txt" "$OUT/$a/lines.txt" || fail "$a: native extract of the $a session differs"
    build/bin/eigcal-calibrate "$OUT/$a/session" -o "$OUT/$a/calib-native.json" > /dev/null ||
        fail "native eigcal-calibrate on the $a session"
    echo "$a pipeline on its own session against the native tools': lines byte-identical, calibration $(same_calib "$OUT/$a/calib-native.json" "$OUT/$a/calib.json" "$OUT/$a-cmp2.txt")"
done
echo "test-cross-linux passed: $*"
