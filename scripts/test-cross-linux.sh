#!/bin/sh
# make test-cross-linux: the capture end-to-end test (tests/e2e/capture.sh) on the board
# builds under qemu-user, with the fake camera (tests/shim) built for the same architecture,
# then the board's results compared with the native run's.
#
#   scripts/test-cross-linux.sh [ARCH...]     (aarch64 armhf; the builds from make cross-linux)
#
# No binfmt registration is needed: each tool runs as qemu-ARCH -L /usr/TRIPLET TOOL, and the
# shim is preloaded into the emulated program only (QEMU_SET_ENV), not into the host's.
# Compared, for each ARCH, with the native build on the same input:
#   1. the noise-free closed loop of capture.sh (EIGCAL_CAPTURE_KEEP): the sessions are
#      compared and the result reported, not required: the fake camera's automatic gain is
#      locked after a number of frames that follows the wall clock, so a run several times
#      slower (qemu) films slightly different grey levels;
#   2. the native eigcal-extract on the board's session against the board's lines: the same
#      lines and points, every coordinate within 1e-9 px (measured: 1.1e-13 px, ulp-level,
#      but not byte-identical: glibc's libm differs per architecture; the code itself is
#      compiled without contraction, -std=c99 meaning -ffp-contract=off);
#   3. the native eigcal-calibrate on the board's session against the board's calibration:
#      eigcal-compare, required within 1e-3 px (measured: 3.4e-5 px over 0-116 degrees: the
#      ulp-level differences of the points move where the LM stops within its tolerance; the
#      1e-9 px the issue hoped for holds for neither build against the other).
#   0. before any capture, the deterministic pipeline: a native eigcal-synth session extracted
#      on the board (lines within 1e-9 px of the native extraction) and the native lines
#      calibrated on the board (within 1e-9 px of the native calibration over the image;
#      measured 2.5e-13 px on aarch64 and on armhf, 3.3e-11 px on armhf before lm.c's step
#      test stopped hanging on the cost's last bits). EIGCAL_CROSS_CAPTURE=0 stops
#      after this stage (CI: the capture run under qemu does not pass reliably yet).
set -eu
cd "$(dirname "$0")/.."
# Debian 12's qemu-user cannot run a guest's pthread_create (qemu-aarch64 hangs in it,
# qemu-arm crashes: even a five-line program), so the tools extract with one thread here
# (EIGCAL_JOBS, read by the extraction; the output is the same for every thread count). The
# threaded extraction itself is tested natively (test_extract: 1, 2 and 5 threads).
export EIGCAL_JOBS=1
[ $# -gt 0 ] || set -- aarch64 armhf
OUT=${EIGCAL_CROSS_OUT:-build/cross-linux} # (one per run: the two can run side by side)
rm -rf "$OUT"
mkdir -p "$OUT"
fail() { echo "FAIL: $*" >&2; exit 1; }
command -v qemu-aarch64 > /dev/null || fail "no qemu-aarch64: sh scripts/deps.sh --cross-linux"

# The calibrations A and B: "bit-identical", or their largest difference over the image
# (exit 1 beyond TOL px, default 1e-3). The "input" member, the session's path, is left out.
same_calib() {
    tol=${4:-1e-3}
    sed '/^  "input": /d' "$1" > "$3.a"
    sed '/^  "input": /d' "$2" > "$3.b"
    if cmp -s "$3.a" "$3.b"; then
        echo "bit-identical"
    else
        build/bin/eigcal-compare "$1" "$2" --max-px "$tol" --json "$3.json" > "$3" 2>&1 ||
            { cat "$3" >&2; fail "$1 and $2 differ by more than $tol px"; }
        echo "not bit-identical, largest difference $(sed -n 's/.*"max_px": \([^,}]*\).*/\1/p' "$3.json" | head -n 1) px"
    fi
}
# Lines files A and B: the same lines, every coordinate within 1e-9 px; prints the largest.
same_lines() {
    awk 'NR == FNR { a[FNR] = $0; next }
         { if (NF != split(a[FNR], f, " ")) { bad = 1; exit }
           for (i = 1; i <= NF; i++) if ($i != f[i]) {
               if ($i !~ /^[-0-9.eE+]+$/) { bad = 1; exit }
               d = $i - f[i]; if (d < 0) d = -d; if (d > m) m = d } }
         END { if (bad || FNR != length(a)) exit 1; printf "%g\n", m + 0; exit !(m <= 1e-9) }' "$1" "$2"
}
# Every file of session folder A is byte-identical in B and the other way round (prints the
# count; else says the first difference and returns 1: reported, not required).
same_session() {
    (cd "$1" && find . -type f | sort) > "$OUT/files-a.txt"
    (cd "$2" && find . -type f | sort) > "$OUT/files-b.txt"
    cmp -s "$OUT/files-a.txt" "$OUT/files-b.txt" || { echo "the two list different files"; return 1; }
    while read -r f; do
        cmp -s "$1/$f" "$2/$f" || { echo "${f#./} first differs"; return 1; }
    done < "$OUT/files-a.txt"
    echo "$(wc -l < "$OUT/files-a.txt") files byte-identical"
}

board() { # ARCH: sets q (the qemu program) and t (the triplet)
    case "$1" in
    aarch64) q=qemu-aarch64 t=aarch64-linux-gnu ;;
    armhf) q=qemu-arm t=arm-linux-gnueabihf ;;
    *) fail "unknown board architecture $1 (aarch64 or armhf)" ;;
    esac
}

start=$(date +%s)
build/bin/eigcal-synth --positions 6 -q -o "$OUT/pipe-session" || fail "native eigcal-synth"
build/bin/eigcal-extract -q "$OUT/pipe-session" -o "$OUT/pipe-lines.txt" || fail "native eigcal-extract"
build/bin/eigcal-calibrate "$OUT/pipe-lines.txt" -o "$OUT/pipe-calib.json" > /dev/null 2>&1 ||
    fail "native eigcal-calibrate"
for a in "$@"; do
    board "$a"
    [ -x "build/$a/bin/eigcal-extract" ] || fail "no build/$a: make cross-linux"
    $q -L "/usr/$t" "build/$a/bin/eigcal-extract" -q "$OUT/pipe-session" -o "$OUT/pipe-lines-$a.txt" ||
        fail "$a eigcal-extract under $q"
    d=$(same_lines "$OUT/pipe-lines.txt" "$OUT/pipe-lines-$a.txt") ||
        fail "$a: its lines differ from the native ones (largest $d px)"
    cmp -s "$OUT/pipe-lines.txt" "$OUT/pipe-lines-$a.txt" && d="byte-identical" || d="within $d px"
    echo "$a lines of a synthetic session against the native ones: $d"
    $q -L "/usr/$t" "build/$a/bin/eigcal-calibrate" "$OUT/pipe-lines.txt" -o "$OUT/pipe-calib-$a.json" \
        > "$OUT/pipe-calib-$a.log" 2>&1 || { cat "$OUT/pipe-calib-$a.log"; fail "$a eigcal-calibrate under $q"; }
    echo "$a calibration of the native lines against the native one: $(same_calib "$OUT/pipe-calib.json" "$OUT/pipe-calib-$a.json" "$OUT/pipe-$a-cmp" 1e-9)"
done
echo "pipeline under qemu: $(( $(date +%s) - start )) s"
if [ "${EIGCAL_CROSS_CAPTURE:-1}" = 0 ]; then
    echo "test-cross-linux passed (pipeline only, EIGCAL_CROSS_CAPTURE=0): $*"
    exit 0
fi

start=$(date +%s)
EIGCAL_QUICK=1 EIGCAL_CAPTURE_KEEP="$OUT/native" EIGCAL_BIN=build/bin EIGCAL_BUILD=build \
    sh tests/e2e/capture.sh > "$OUT/native.log" 2>&1 || { cat "$OUT/native.log"; fail "native capture test"; }
echo "native capture test: $(( $(date +%s) - start )) s"

for a in "$@"; do
    board "$a"
    [ -x "build/$a/bin/eigcal-capture" ] && [ -f "build/$a/tests/libfakecam.so" ] ||
        fail "no build/$a: make cross-linux"
    run="$q -L /usr/$t"
    start=$(date +%s)
    EIGCAL_QUICK=1 EIGCAL_CAPTURE_KEEP="$OUT/$a" EIGCAL_BIN="build/$a/bin" EIGCAL_BUILD="build/$a" \
        EIGCAL_RUN="$run" EIGCAL_PRELOAD_ENV=QEMU_SET_ENV=LD_PRELOAD \
        sh tests/e2e/capture.sh > "$OUT/$a.log" 2>&1 || { cat "$OUT/$a.log"; fail "$a capture test under $q"; }
    echo "$a capture test under $q: $(( $(date +%s) - start )) s ($(tail -n 1 "$OUT/$a.log"))"

    if r=$(same_session "$OUT/native/session" "$OUT/$a/session" 2>&1); then
        echo "$a noise-free session against the native one: $r"
    else
        echo "$a noise-free session against the native one: differs ($r; the fake camera's gain locks on the wall clock)"
    fi
    build/bin/eigcal-extract "$OUT/$a/session" -o "$OUT/$a/lines-native.txt" > /dev/null ||
        fail "native eigcal-extract on the $a session"
    d=$(same_lines "$OUT/$a/lines-native.txt" "$OUT/$a/lines.txt") ||
        fail "$a: its lines differ from the native extraction of its session (largest $d px)"
    cmp -s "$OUT/$a/lines-native.txt" "$OUT/$a/lines.txt" && d="byte-identical" || d="within $d px"
    echo "$a lines of its session against the native extraction: $d"
    build/bin/eigcal-calibrate "$OUT/$a/session" -o "$OUT/$a/calib-native.json" > /dev/null 2>&1 ||
        fail "native eigcal-calibrate on the $a session"
    echo "$a calibration of its session against the native one: $(same_calib "$OUT/$a/calib-native.json" "$OUT/$a/calib.json" "$OUT/$a-cmp")"
done
echo "test-cross-linux passed: $*"
