#!/bin/sh
# End-to-end refusals of eigcal-calibrate (issue 9, section 1): calibrations the data do not
# determine, lines with no extent, and outputs that cannot be written exit 1 with one
# sentence saying what is missing, and leave no file; --allow-degenerate writes the file,
# marked, with unknown deviations as null.
set -u
. "$(dirname "$0")/lib.sh"
e2e_tmpdir calibrate-refuse
FE=tests/data/fisheye1.lines

# refuse NAME WANT ARGS...: exit 1, WANT in the message, no calibration file or temporary.
refuse() {
    name=$1; want=$2; shift 2
    rm -f "$T/out.json"
    "$BIN/eigcal-calibrate" -o "$T/out.json" "$@" --quiet 2>"$T/err"; rc=$?
    [ "$rc" -eq 1 ] || { cat "$T/err"; fail "$name: exit $rc, wanted 1"; }
    grep -q "^eigcal-calibrate: error: .*$want" "$T/err" || { cat "$T/err"; fail "$name: message lacks '$want'"; }
    [ "$(grep -c error "$T/err")" -eq 1 ] || { cat "$T/err"; fail "$name: more than one error line"; }
    [ ! -e "$T/out.json" ] || fail "$name: an output file was left"
    ls "$T" | grep -q 'out.json.tmp' && fail "$name: a temporary file was left"
    echo "refused $name: $(sed -n 's/^eigcal-calibrate: error: //p' "$T/err" | cut -c1-100)..."
    return 0
}

# 1. Real checkerboard lines without orthogonality, or through a base that cannot map them.
refuse c-only "the fit ran away: f went from" "$FE" --constraints c
refuse cp-singular "the data do not determine every parameter: the normal matrix is singular" "$FE" --constraints cp
refuse perspective "no valid branch over the data" "$FE" --base perspective
refuse orthographic "no valid branch over the data" "$FE" --base orthographic

# 2. Lines with no extent: all one repeated point, or one line of 4 identical points.
{
    printf 'eigcal-lines 1\nimage 640 480\n'
    for k in 1 2 3 4; do printf 'line -1 4\n'; for i in 1 2 3 4; do printf '100.5 200.25\n'; done; done
} > "$T/point.lines"
refuse one-point "has no extent: its points span 0 px" "$T/point.lines"
{ cat examples/stereo640_noisy.lines; printf 'line -1 4\n5 5\n5 5\n5 5\n5 5\n'; } > "$T/flat.lines"
refuse flat-line "line .* (group -1, 4 points) has no extent" "$T/flat.lines" --degree 2

# 3. --allow-degenerate writes the singular fit, marked, std and the r_theta std column null.
"$BIN/eigcal-calibrate" "$FE" -o "$T/deg.json" --constraints cp --allow-degenerate 2>"$T/err" || { cat "$T/err"; fail "--allow-degenerate exited $?"; }
grep -q "+- unknown" "$T/err" || { cat "$T/err"; fail "no 'unknown' deviation in the text"; }
python3 - "$T/deg.json" <<'PY' || fail "degenerate file not marked or deviations not null"
import json, sys
d = json.load(open(sys.argv[1]))
assert d["fit"]["degenerate"] is True and "singular" in d["fit"]["degenerate_reason"], d["fit"]
assert any("--allow-degenerate" in w for w in d["warnings"])
assert d["std"]["f"] is None and d["std"]["u0"] is None, d["std"]
assert all(row[2] is None for row in d["r_theta"]), "an r_theta std is not null"
PY
# a determined fit has no degenerate key and numbers for every deviation
"$BIN/eigcal-calibrate" examples/stereo640_noisy.lines -o "$T/ok.json" --degree 3 --quiet || fail "good fit exited $?"
python3 -c "
import json,sys; d=json.load(open(sys.argv[1]))
assert 'degenerate' not in d['fit'] and d['std']['f'] > 0
assert all(r[2] is not None for r in d['r_theta'])" "$T/ok.json" || fail "good fit marked or with null deviations"

# 4. Outputs checked before any work, and all or nothing.
mkdir "$T/adir"; : > "$T/afile"
refuse out-is-dir "it is a folder, not a file" examples/stereo640_noisy.lines -o "$T/adir"
refuse out-missing-dir "folder $T/nope" examples/stereo640_noisy.lines -o "$T/nope/c.json"
refuse report-is-file "cannot write the report into $T/afile: it is a file" examples/stereo640_noisy.lines --report "$T/afile"
refuse report-missing-parent "cannot write the report" examples/stereo640_noisy.lines --report "$T/nope/report"
# the checks come before the work: no "extracting"/fit progress was printed
"$BIN/eigcal-calibrate" examples/stereo640_noisy.lines -o "$T/adir" 2>"$T/err"
[ "$(wc -l < "$T/err")" -eq 1 ] || { cat "$T/err"; fail "work was done before the output check"; }
echo "calibrate refuse e2e: ok"
