#!/bin/sh
# End to end: eigcal-export's formats that keep the field beyond 90 degrees (omnidir, ds and
# eucm for Kalibr and Basalt, ocamcalib, mrcal), each read back by its client or by an
# independent implementation of its published formulas (tests/e2e/export_wide.py) and
# compared with eigcal's model over the whole valid field; and the refusal of absurd models
# (exit 1, the value and the limit named, no output file).
set -eu
HERE=$(dirname "$0")
. "$HERE/lib.sh"
e2e_tmpdir export-wide

# 1. absurd and non-finite models are refused for every format
calib() { # u0 f
    printf '{"format":"eigcal-calibration","version":1,"image":{"width":1280,"height":800},\n'
    printf ' "model":{"projection":"stereographic","f0":300,"u0":%s,"v0":399.25,"f":%s,"a":[]}}\n' "$1" "$2"
}
calib 640.5 1e300 > "$T/f_huge.json"
calib 1e300 330 > "$T/u0_huge.json"
calib 640.5 1e-9 > "$T/f_tiny.json"
calib -5000 330 > "$T/u0_far.json"
for case in f_huge:"f = 1e+300 px is outside" u0_huge:"u0 = 1e+300 px lies far outside" \
            f_tiny:"f = 1e-09 px is outside" u0_far:"u0 = -5000 px lies far outside"; do
    name=${case%%:*}
    want=${case#*:}
    for fmt in opencv ros omnidir ds-kalibr eucm-basalt ocamcalib mrcal; do
        set +e
        "$BIN/eigcal-export" "$T/$name.json" --format "$fmt" -o "$T/$name.$fmt" > "$T/out" 2> "$T/err"
        rc=$?
        set -e
        [ "$rc" -eq 1 ] || fail "$name --format $fmt: exit $rc, expected 1"
        grep -q "eigcal-export: error: .*$want" "$T/err" || { cat "$T/err"; fail "$name: no '$want' in the message"; }
        grep -q "limit\|\[" "$T/err" || fail "$name: the message names no limit"
        [ -e "$T/$name.$fmt" ] && fail "$name --format $fmt: output written"
        grep -q "inf px" "$T/out" && fail "$name --format $fmt: printed an infinite error"
    done
done
# a non-finite value does not get through the reader or the check
printf '{"format":"eigcal-calibration","version":1,"image":{"width":640,"height":480},"model":{"projection":"stereographic","f0":150,"u0":320,"v0":240,"f":1e999,"a":[]}}\n' > "$T/inf.json"
set +e
"$BIN/eigcal-export" "$T/inf.json" --format mrcal -o "$T/inf.out" 2> "$T/err"; rc=$?
set -e
[ "$rc" -eq 1 ] || fail "f = 1e999: exit $rc, expected 1"
[ -e "$T/inf.out" ] && fail "f = 1e999: output written"
grep -q "eigcal-export: error:" "$T/err" || fail "f = 1e999: no error line"
set +e
"$BIN/eigcal-export" "$T/f_huge.json" --format fisheye-wide -o "$T/x" 2> /dev/null; rc=$?
set -e
[ "$rc" -eq 2 ] || fail "unknown format: exit $rc, expected 2"
"$BIN/eigcal-export" --help | grep -q "ds-basalt" || fail "--help does not list ds-basalt"

# 2. every wide format against its client
set +e
/usr/bin/python3 "$HERE/export_wide.py" "$BIN" "$T"; rc=$?
set -e
[ "$rc" -eq 77 ] && fail "python3-numpy, python3-yaml, python3-opencv and python3-mrcal are needed (sh scripts/deps.sh)"
[ "$rc" -eq 0 ] || fail "a wide export does not reproduce the lens"
ls "$T" | grep -q '\.tmp' && fail "temporary file left behind"
echo "export_wide: all checks passed"
