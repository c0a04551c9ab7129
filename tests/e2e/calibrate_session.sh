#!/bin/sh
# eigcal-calibrate on session folders: a rendered session through a known lens calibrates
# to the truth with the defaults; broken sessions fail with exit 1, a message naming the
# problem and no output file; --report writes its pictures.
set -u
. "$(dirname "$0")/lib.sh"
e2e_tmpdir calibrate-session

"$BIN/eigcal-synth" --base equidistant --circle-fov 190 --seed 7 -o "$T/s" >/dev/null 2>&1 || fail "synth"
"$BIN/eigcal-calibrate" "$T/s" -o "$T/c.json" --report "$T/rep" --quiet 2>"$T/log" || { cat "$T/log"; fail "calibrate exited $?"; }
python3 scripts/rtheta.py "$T/c.json" "$T/s/true_lens.json" 95 > "$T/cmp" || fail "compare"
tail -n 1 "$T/cmp"
python3 - "$T/c.json" "$T/s/true_lens.json" <<'PY' || fail "not within 0.1 px of the truth"
import json, math, sys
sys.path.insert(0, "scripts")
from rtheta import radius
est, tru = (json.load(open(p)) for p in sys.argv[1:3])
e90 = max(abs(radius(est["model"], math.radians(d)) - radius(tru["model"], math.radians(d))) for d in range(0, 91))
e95 = max(abs(radius(est["model"], math.radians(d)) - radius(tru["model"], math.radians(d))) for d in range(0, 96))
pp = math.hypot(est["model"]["u0"] - tru["model"]["u0"], est["model"]["v0"] - tru["model"]["v0"])
print("session: r error %.4f px (0-90), %.4f px (0-95), principal point %.4f px" % (e90, e95, pp))
assert e90 < 0.1 and e95 < 0.3 and pp < 0.2
# no --base given: the base that fits best is chosen, here the lens's own
assert est["model"]["projection"] == "equidistant", est["model"]["projection"]
PY
# A full-frame fisheye: 1280x800, equidistant f = 229, no image circle, so the corners see
# 180 degrees off the axis. The starting f used to come out twice too large and the fit
# ended 170 px from the truth; the search of f fixes it. Skipped under EIGCAL_QUICK
# (make sanitize): about 20 s.
if [ -z "${EIGCAL_QUICK:-}" ]; then
    cat > "$T/ff_lens.json" <<'JSON'
{"format":"eigcal-calibration","version":1,"image":{"width":1280,"height":800},
 "model":{"projection":"equidistant","f0":250.0,"u0":639.5,"v0":399.5,"f":229.18,"a":[]}}
JSON
    "$BIN/eigcal-synth" --lens "$T/ff_lens.json" --supersample 2 --seed 5 -o "$T/ff" >/dev/null 2>&1 || fail "synth full frame"
    "$BIN/eigcal-calibrate" "$T/ff" -o "$T/ff.json" --quiet 2>/dev/null || fail "full frame: calibrate exited $?"
    python3 - "$T/ff.json" "$T/ff/true_lens.json" <<'PY' || fail "full frame: not within 0.1 px of the truth"
import json, math, sys
sys.path.insert(0, "scripts")
from rtheta import radius
est, tru = (json.load(open(p)) for p in sys.argv[1:3])
e90 = max(abs(radius(est["model"], math.radians(d)) - radius(tru["model"], math.radians(d))) for d in range(0, 91))
pp = math.hypot(est["model"]["u0"] - tru["model"]["u0"], est["model"]["v0"] - tru["model"]["v0"])
print("full-frame session: r error %.4f px (0-90), principal point %.4f px, base %s" % (e90, pp, est["model"]["projection"]))
assert e90 < 0.1 and pp < 0.2
PY
fi
for f in rtheta.png coverage.png residuals.png report.txt; do [ -s "$T/rep/$f" ] || fail "report lacks $f"; done

# a corrupt frame: named, exit 1, no output
cp -r "$T/s" "$T/bad"
f=$(ls "$T/bad" | grep a045 | head -n 1)
head -c 300 "$T/s/$f" > "$T/bad/$f"
"$BIN/eigcal-calibrate" "$T/bad" -o "$T/bad.json" --quiet 2>"$T/err"; rc=$?
[ $rc -eq 1 ] || fail "truncated frame: exit $rc"
grep -q "$f" "$T/err" || { cat "$T/err"; fail "truncated frame not named"; }
[ ! -e "$T/bad.json" ] || fail "output left after a failure"
# a missing frame
rm "$T/bad/$f"
"$BIN/eigcal-calibrate" "$T/bad" -o "$T/bad.json" --quiet 2>"$T/err"; rc=$?
[ $rc -eq 1 ] && grep -q "$f" "$T/err" || { cat "$T/err"; fail "missing frame: exit $rc"; }
# an empty session
mkdir "$T/empty"
printf 'eigcal-session 1\nimage 640 480\n' > "$T/empty/session.txt"
"$BIN/eigcal-calibrate" "$T/empty" -o "$T/e.json" --quiet 2>"$T/err"; rc=$?
[ $rc -eq 1 ] && [ ! -e "$T/e.json" ] || { cat "$T/err"; fail "empty session: exit $rc"; }
# not a session at all
mkdir "$T/nothing"
"$BIN/eigcal-calibrate" "$T/nothing" -o "$T/n.json" --quiet 2>"$T/err"; rc=$?
[ $rc -eq 1 ] && grep -q "session.txt" "$T/err" || { cat "$T/err"; fail "folder without session.txt: exit $rc"; }
# one position: a warning, and either a result or a clear failure
"$BIN/eigcal-synth" --positions 1 --seed 3 -o "$T/one" >/dev/null 2>&1 || fail "synth one"
"$BIN/eigcal-calibrate" "$T/one" -o "$T/one.json" --quiet 2>"$T/err"; rc=$?
grep -qi "position" "$T/err" || { cat "$T/err"; fail "one position: no warning"; }
[ $rc -eq 0 ] || [ $rc -eq 1 ] || fail "one position: exit $rc"
echo "calibrate session e2e: ok"
