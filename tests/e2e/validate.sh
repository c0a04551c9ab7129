#!/bin/sh
# End to end: calibrate on some positions of the committed example, validate on the others
# (pass), a wrong calibration fails with exit 1, compare calibrations (known 0 and 0.5 px
# answers), a rendered session validated directly, bad inputs exit 1 with a clear message
# and no output, usage errors exit 2.
set -u
. "$(dirname "$0")/lib.sh"
e2e_tmpdir validate
V="$BIN/eigcal-validate"
C="$BIN/eigcal-compare"
EX=examples/stereo640_noisy.lines

# 1. Calibrate on positions 0-6 of the example (0.3 px point noise), validate on 7-9.
sh scripts/split-positions.sh $EX 7,8,9 "$T/train.lines" "$T/held.lines" >/dev/null || fail "split"
grep -q 'position=7' "$T/train.lines" && fail "split: position 7 left in the training set"
grep -q 'position=0' "$T/held.lines" && fail "split: position 0 in the held-out set"
"$BIN/eigcal-calibrate" "$T/train.lines" -o "$T/c.json" --quiet 2>/dev/null || fail "calibrate exited $?"
"$V" "$T/c.json" "$T/held.lines" --max-rms 0.4 --max-px 1.5 --json "$T/v.json" --report "$T/rep" >"$T/out" 2>"$T/err" ||
    { cat "$T/out" "$T/err"; fail "validation of a good calibration exited $?"; }
cat "$T/out"
tail -n 1 "$T/out" | grep -q '^verdict: PASS' || fail "last line is not the PASS verdict"
for f in straightness_theta.png straightness_position.png; do
    head -c 8 "$T/rep/$f" | od -An -c | grep -q 'P   N   G' || fail "report lacks $f"
done
python3 - "$T/v.json" "$T/out" <<'PY' || fail "validation JSON"
import json, math, sys
v = json.load(open(sys.argv[1]))
out = open(sys.argv[2]).read()
assert v["format"] == "eigcal-validation" and v["verdict"] == "pass"
o = v["overall"]
n, l = o["points"], v["lines_valid"]
expect = 0.3 * math.sqrt((n - 2 * l) / n)   # the noise the example was made with
print("held-out straightness %.4f px RMS (noise-only expectation %.4f), max %.3f px; ortho %.4f deg" %
      (o["rms_px"], expect, o["max_px"], v["orthogonal"]["rms_deg"]))
assert abs(o["rms_px"] - expect) < 0.02, "straightness is not the point noise"
assert [p["position"] for p in v["by_position"]] == [7, 8, 9]
assert sum(b["points"] for b in v["by_theta"]) == n == sum(p["points"] for p in v["by_position"])
assert len(v["lines"]) == v["lines_total"] and v["orthogonal"]["pairs"] == 6
assert "%.3f" % o["rms_px"] in out, "table and JSON disagree"
PY

# 2. A wrong calibration of the same camera (f 10 % too long, as from a bad start) fails.
python3 - "$T/c.json" "$T/wrong.json" <<'PY' || fail "wrong calibration"
import json, sys
d = json.load(open(sys.argv[1]))
d["model"]["f"] *= 1.10
json.dump(d, open(sys.argv[2], "w"))
PY
"$V" "$T/wrong.json" "$T/held.lines" --max-rms 0.4 --max-px 1.5 --json "$T/vw.json" >"$T/out" 2>&1; rc=$?
[ $rc -eq 1 ] || { cat "$T/out"; fail "wrong calibration: exit $rc, wanted 1"; }
tail -n 1 "$T/out" | grep -q '^verdict: FAIL' || fail "wrong calibration: last line is not FAIL"
echo "wrong calibration: $(grep overall "$T/out" | tr -s ' ') -> $(tail -n 1 "$T/out")"
python3 -c "import json,sys; assert json.load(open(sys.argv[1]))['verdict'] == 'fail'" "$T/vw.json" || fail "verdict in JSON"

# 3. Compare: the calibration against the true lens, itself, and a 0.5 px shift of u0.
#    Within the theta range the training data covered (beyond it r(theta) is extrapolated).
"$C" "$T/c.json" examples/stereo640_true.json --covered-only --max-px 0.5 --json "$T/cmp.json" --report "$T/crep" >"$T/out" 2>&1 ||
    { cat "$T/out"; fail "compare with the truth exited $?"; }
cat "$T/out"
for f in rdiff.png map.png; do [ -s "$T/crep/$f" ] || fail "compare report lacks $f"; done
"$C" "$T/c.json" "$T/c.json" --json "$T/self.json" >/dev/null 2>&1 || fail "compare with itself"
python3 - "$T/c.json" "$T/shift.json" <<'PY' || fail "shift"
import json, sys
d = json.load(open(sys.argv[1]))
d["model"]["u0"] += 0.5
json.dump(d, open(sys.argv[2], "w"))
PY
"$C" "$T/c.json" "$T/shift.json" --max-px 0.4 --json "$T/sh.json" >"$T/out" 2>&1; rc=$?
[ $rc -eq 1 ] || { cat "$T/out"; fail "a 0.5 px shift against --max-px 0.4: exit $rc, wanted 1"; }
tail -n 1 "$T/out" | grep -q '^verdict: FAIL' || fail "shift: no FAIL verdict"
python3 - "$T/self.json" "$T/sh.json" "$T/cmp.json" <<'PY' || fail "compare JSON"
import json, sys
s, h, c = (json.load(open(p)) for p in sys.argv[1:4])
assert s["format"] == "eigcal-comparison" and s["overall"]["max_px"] < 1e-9
assert abs(h["overall"]["max_px"] - 0.5) < 1e-6 and abs(h["overall"]["rms_px"] - 0.5) < 1e-6
assert all(abs(b["rms_px"] - 0.5) < 1e-6 for b in h["by_theta"]) and abs(h["principal_point"]["du0"] - 0.5) < 1e-9
print("compare: itself %.1e px; u0 + 0.5: %.6f px; calibration vs truth max %.3f px, rms %.3f px" %
      (s["overall"]["max_px"], h["overall"]["max_px"], c["overall"]["max_px"], c["overall"]["rms_px"]))
assert c["overall"]["max_px"] < 0.5 and c["verdict"] == "pass"
PY

# 4. A rendered session as INPUT: its true lens passes, the example's lens fails.
"$BIN/eigcal-synth" --seed 2 --positions 4 -o "$T/s" >/dev/null 2>&1 || fail "synth"
"$V" "$T/s/true_lens.json" "$T/s" --max-rms 0.1 --quiet >"$T/out" 2>&1 || { cat "$T/out"; fail "session with its true lens exited $?"; }
echo "session, true lens: $(grep overall "$T/out" | tr -s ' ')"
"$V" examples/stereo640_true.json "$T/s" --max-rms 0.1 --quiet >"$T/out" 2>&1; rc=$?
[ $rc -eq 1 ] || { cat "$T/out"; fail "session with another lens: exit $rc, wanted 1"; }
echo "session, another lens: $(grep overall "$T/out" | tr -s ' ')"

# 5. Bad inputs: exit 1, a message naming the problem, no output left behind.
check_bad() {
    want=$1; shift
    rm -rf "$T/o.json" "$T/orep"
    "$@" --json "$T/o.json" --report "$T/orep" >"$T/out" 2>"$T/err"; rc=$?
    [ $rc -eq 1 ] || { cat "$T/out" "$T/err"; fail "$*: exit $rc, wanted 1"; }
    grep -q "error: .*$want" "$T/err" || { cat "$T/err"; fail "$*: message lacks '$want'"; }
    [ ! -e "$T/o.json" ] && [ ! -e "$T/orep" ] || fail "$*: output left after a failure"
    ls "$T" | grep -q '\.tmp' && fail "$*: temporary file left"
    return 0
}
printf '{"format": "eigcal-calibration", "image": {"width": 640' > "$T/corrupt.json"
printf '{"format":"eigcal-calibration","version":1,"image":{"width":640,"height":480},"model":{"projection":"stereographic","f0":150,"u0":NaN,"v0":240,"f":150,"a":[]}}\n' > "$T/nan.json"
printf 'eigcal-lines 1\nimage 640 480\n' > "$T/empty.lines"
printf 'eigcal-lines 1\nimage 640 480\nline -1 3\n1 2\nnan 3\n4 5\n' > "$T/nan.lines"
printf 'eigcal-lines 1\nimage 1280 800\nline -1 3\n1 2\n3 3\n4 5\nline -1 3\n1 2\n3 3\n4 5\nline -1 3\n1 2\n3 3\n4 5\n' > "$T/size.lines"
check_bad "missing.json" "$V" "$T/missing.json" "$T/held.lines"
check_bad "corrupt.json" "$V" "$T/corrupt.json" "$T/held.lines"
check_bad "nan.json" "$V" "$T/nan.json" "$T/held.lines"
check_bad "missing.lines" "$V" "$T/c.json" "$T/missing.lines"
check_bad "empty.lines" "$V" "$T/c.json" "$T/empty.lines"
check_bad "nan.lines:5" "$V" "$T/c.json" "$T/nan.lines"
check_bad "1280x800" "$V" "$T/c.json" "$T/size.lines"
check_bad "corrupt.json" "$C" "$T/c.json" "$T/corrupt.json"
check_bad "missing.json" "$C" "$T/missing.json" "$T/c.json"
check_bad "nan.json" "$C" "$T/nan.json" "$T/c.json"
# an output that cannot be written is refused before any work
"$V" "$T/c.json" "$T/held.lines" --json "$T/nofolder/v.json" --report "$T/orep" >/dev/null 2>"$T/err"; rc=$?
[ $rc -eq 1 ] && grep -q "nofolder" "$T/err" && [ ! -e "$T/orep" ] || fail "unwritable --json: exit $rc"

# 6. Usage errors exit 2; --help exits 0.
for args in "" "$T/c.json" "$T/c.json $T/held.lines extra" "$T/c.json $T/held.lines --max-rms" \
            "$T/c.json $T/held.lines --max-rms -1" "$T/c.json $T/held.lines --max-px abc" "$T/c.json $T/held.lines --bogus"; do
    "$V" $args >/dev/null 2>&1; rc=$?
    [ $rc -eq 2 ] || fail "eigcal-validate $args: exit $rc, wanted 2"
done
for args in "" "$T/c.json" "$T/c.json $T/c.json --step 0" "$T/c.json $T/c.json --theta-max 200" "$T/c.json $T/c.json --max-px"; do
    "$C" $args >/dev/null 2>&1; rc=$?
    [ $rc -eq 2 ] || fail "eigcal-compare $args: exit $rc, wanted 2"
done
"$V" --help | grep -q "usage: eigcal-validate" || fail "validate --help"
"$C" --help | grep -q "usage: eigcal-compare" || fail "compare --help"
echo "validate e2e: ok"
