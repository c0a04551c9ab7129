# eigcal-test: library (sourced by the end-to-end scripts, never run on its own)
# The preamble of the end-to-end scripts, sourced from the repository root where `make test`
# runs them:
#
#   . "$(dirname "$0")/lib.sh"
#   e2e_tmpdir NAME        T=($TMPDIR or /tmp)/eigcal-e2e-NAME.XXXXXX, removed on exit
#   e2e_cflags             CC, ROOT, BASEFLAGS and CFLAGS for C programs a script compiles
#   ... "$BIN/eigcal-TOOL" ... || fail "what went wrong"
#
# BIN and BUILD are the tools' folder and the build folder (EIGCAL_BIN and EIGCAL_BUILD as
# scripts/run-tests.sh passes them; build/bin and build by default).
BIN=${EIGCAL_BIN:-build/bin}
BUILD=${EIGCAL_BUILD:-build}

fail() { echo "FAIL: $*" >&2; exit 1; }

# A fresh temporary folder in T, removed with everything in it when the script exits.
e2e_tmpdir() {
    T=$(mktemp -d "${TMPDIR:-/tmp}/eigcal-e2e-$1.XXXXXX") || fail "mktemp"
    trap 'rm -rf "$T"' EXIT
}

# Flags for a C program against the tree's headers (BASEFLAGS), and the same with the
# sanitizers when the libraries of BUILD are instrumented (`make sanitize`: link the checks
# the same way) in CFLAGS.
e2e_cflags() {
    CC=${CC:-cc}
    ROOT=$(pwd)
    BASEFLAGS="-std=c99 -pedantic -Wall -Wextra -Werror -D_POSIX_C_SOURCE=200809L -I$ROOT/include -I$ROOT/src"
    CFLAGS=$BASEFLAGS
    if nm "$BUILD/lib/libeigcal.a" 2>/dev/null | grep -q '__asan\|__ubsan'; then
        CFLAGS="$CFLAGS -fsanitize=address,undefined"
    fi
}

# The fake devices of tests/shim for eigcal-capture: SHIM is the LD_PRELOAD list (the fake
# DRM card, then the fake camera that films it or the fake framebuffer; a sanitizer runtime
# first when the tool is instrumented), and the caller's EIGCAL_FAKECAM_* / EIGCAL_FAKEDRM_*
# variables are unset.
e2e_fake_devices() {
    SHIM="$(cd "$BUILD/tests" && pwd)/libfakedrm.so $(cd "$BUILD/tests" && pwd)/libfakecam.so"
    for f in $SHIM; do [ -f "$f" ] || fail "no $f (make $BUILD/tests/$(basename "$f"))"; done
    [ -x "$BIN/eigcal-capture" ] || fail "no $BIN/eigcal-capture"
    for v in $(env | sed -n 's/^\(EIGCAL_FAKE\(CAM\|DRM\)_[A-Z_]*\)=.*/\1/p'); do unset "$v"; done
    asan=$(ldd "$BIN/eigcal-capture" 2>/dev/null | sed -n 's/.*libasan[^ ]* => \([^ ]*\) .*/\1/p' | head -n 1)
    [ -n "$asan" ] && SHIM="$asan $SHIM"
    return 0
}

# N empty lines (one Enter per position).
enters() { i=0; while [ "$i" -lt "$1" ]; do echo; i=$((i + 1)); done; }

# Every frame session.txt of folder $1 lists exists and is a PNG, nothing temporary is left;
# prints the frame count.
check_session() {
    [ "$(head -n 1 "$1/session.txt")" = "eigcal-session 1" ] || fail "$1: bad header"
    for f in $(sed -n 's/^frame .*file=\([^ ]*\).*/\1/p' "$1/session.txt"); do
        [ -s "$1/$f" ] || fail "$1: $f listed but missing"
        head -c 8 "$1/$f" | od -An -tx1 | tr -d ' \n' | grep -q '^89504e470d0a1a0a$' ||
            fail "$1: $f is not a PNG"
    done
    ls "$1" | grep -q '\.tmp' && fail "$1: temporary file left behind"
    grep -c '^frame ' "$1/session.txt"
}

# Value of "key": NUMBER in a calibration JSON file (first occurrence after "model").
json_num() { sed -n '/"model"/,$p' "$1" | tr ',{}' '\n\n\n' | sed -n "s/^ *\"$2\": *\([-0-9.eE+]*\).*/\1/p" | head -n 1; }
# |a - b| <= tol
near() { awk -v a="$1" -v b="$2" -v t="$3" 'BEGIN { d = a - b; if (d < 0) d = -d; exit !(d <= t) }'; }

# Calibrate session $1 into $2 and check the fake camera's lens (stereographic, u0 322.5,
# v0 237.5, f 125) comes back within 2 px (centre) and 3 px (f); prints the recovered values.
check_fake_lens() {
    ${RUN:-} "$BIN/eigcal-calibrate" "$1" -o "$2" > "$2.log" 2>&1 || { cat "$2.log"; fail "eigcal-calibrate failed on $1"; }
    u0=$(json_num "$2" u0); v0=$(json_num "$2" v0); f=$(json_num "$2" f)
    echo "recovered: u0 $u0 v0 $v0 f $f (true 322.5 237.5 125)"
    near "$u0" 322.5 2.0 || fail "u0 $u0, true 322.5"
    near "$v0" 237.5 2.0 || fail "v0 $v0, true 237.5"
    near "$f" 125 3.0 || fail "f $f, true 125"
}
