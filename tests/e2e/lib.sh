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
