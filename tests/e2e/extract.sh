#!/bin/sh
# End to end: eigcal-synth renders a session, eigcal-extract turns it into a lines file (one
# group per stripe frame, ortho pairs for angles 90 degrees apart), with debug images; bad
# sessions fail with exit 1 and a message naming the file; usage errors exit 2; a failure
# leaves no output file behind. When eigcal-calibrate is built, the lines calibrate.
set -eu
. "$(dirname "$0")/lib.sh"
e2e_tmpdir extract

[ -x "$BIN/eigcal-synth" ] || fail "eigcal-synth not built"

# 1. a 3-position session (white, black, 4 angles each): one group per stripe frame that
#    gives at least 2 lines (IDs = stripe frame index), ortho pairs for angles 90 apart
"$BIN/eigcal-synth" --positions 3 --seed 3 -o "$T/s" > /dev/null
"$BIN/eigcal-extract" "$T/s" -o "$T/lines.txt" --debug "$T/dbg" > "$T/out.txt"
cat "$T/out.txt"
[ "$(head -n 1 "$T/lines.txt")" = "eigcal-lines 1" ] || fail "bad header line"
grep -qx "image 640 480" "$T/lines.txt" || fail "bad image line"
ng=$(grep -c '^group ' "$T/lines.txt")
no=$(grep -c '^ortho ' "$T/lines.txt")
[ "$ng" -ge 8 ] && [ "$ng" -le 12 ] || fail "expected 8..12 groups, got $ng"
[ "$no" -ge 4 ] || fail "expected at least 4 ortho pairs, got $no"
grep -qx "group 0 position=0 angle=0" "$T/lines.txt" || fail "no group 0 position=0 angle=0"
grep -qx "group 3 position=0 angle=135" "$T/lines.txt" || fail "no group 3 position=0 angle=135"
grep -qx "ortho 0 2" "$T/lines.txt" || fail "no ortho 0 2 (angles 0 and 90)"
grep -qx "ortho 1 3" "$T/lines.txt" || fail "no ortho 1 3 (angles 45 and 135)"
nl=$(grep -c '^line ' "$T/lines.txt")
[ "$nl" -ge 60 ] || fail "only $nl lines"
# every group has 2 lines or more; every ortho pair is one position, angles 90 apart; the
# group IDs follow the session's stripe frames (position = ID / 4, angle = 45 (ID mod 4))
awk '$1 == "group" { split($3, p, "="); split($4, a, "="); pos[$2] = p[2]; ang[$2] = a[2];
                     if (p[2] != int($2 / 4) || a[2] != 45 * ($2 % 4)) { print "bad group " $0; bad++ } }
     $1 == "line" { n[$2]++ }
     $1 == "ortho" { d = ang[$2] - ang[$3]; if (d < 0) d = -d;
                     if (pos[$2] != pos[$3] || d != 90) { print "bad pair " $0; bad++ } }
     END { for (g in pos) if (n[g] < 2) { print "group " g " has " n[g] " lines"; bad++ }
           exit bad ? 1 : 0 }' "$T/lines.txt" || fail "groups or pairs wrong"
# points lie inside the image
awk 'NF == 2 && $1 + 0 == $1 { if ($1 < 0 || $1 > 639 || $2 < 0 || $2 > 479) bad++ }
     END { exit bad ? 1 : 0 }' "$T/lines.txt" || fail "a point outside the image"
# debug images: one per stripe frame and one mask per position, all PNG
[ "$(ls "$T/dbg" | grep -c '_edges\.png$')" -eq 12 ] || fail "expected 12 edge images"
[ "$(ls "$T/dbg" | grep -c '_mask\.png$')" -eq 3 ] || fail "expected 3 mask images"
head -c 8 "$T/dbg/p001_a045_edges.png" | od -An -tx1 | tr -d ' \n' | grep -q '^89504e470d0a1a0a$' ||
    fail "edge image is not a PNG"
ls "$T" | grep -q 'tmp' && fail "temporary file left behind"

# 2. deterministic: the same session gives the same file
"$BIN/eigcal-extract" "$T/s" -o "$T/lines2.txt" -q
cmp -s "$T/lines.txt" "$T/lines2.txt" || fail "two runs gave different lines"

# 3. without white and black frames, 16-bit frames, two angles: still lines, 1 ortho pair each
"$BIN/eigcal-synth" --positions 2 --seed 4 --angles 0,90 --no-white-black --bits 16 -o "$T/s16" > /dev/null
"$BIN/eigcal-extract" "$T/s16" -o "$T/l16.txt" -q
[ "$(grep -c '^group ' "$T/l16.txt")" -eq 4 ] || fail "expected 4 groups without references"
[ "$(grep -c '^ortho ' "$T/l16.txt")" -eq 2 ] || fail "expected 2 ortho pairs without references"
[ "$(grep -c '^line ' "$T/l16.txt")" -ge 15 ] || fail "too few lines without references"

# 4. one position: success with a warning
"$BIN/eigcal-synth" --positions 1 --seed 6 -o "$T/s1" > /dev/null
"$BIN/eigcal-extract" "$T/s1" -o "$T/l1.txt" -q 2> "$T/err1.txt"
grep -q "warning: .*one camera position" "$T/err1.txt" || fail "no warning for one position"

# 5. a truncated frame: exit 1, the message names it, no output written
cp -r "$T/s" "$T/bad"
head -c 3000 "$T/s/p001_a090.png" > "$T/bad/p001_a090.png"
set +e
"$BIN/eigcal-extract" "$T/bad" -o "$T/bad.txt" 2> "$T/err.txt"; rc=$?
set -e
cat "$T/err.txt"
[ "$rc" -eq 1 ] || fail "truncated frame: exit $rc, expected 1"
grep -q "^eigcal-extract: error: .*p001_a090.png" "$T/err.txt" || fail "message does not name the frame"
[ -e "$T/bad.txt" ] && fail "output written despite the error"
ls "$T" | grep -q 'bad.txt.tmp' && fail "temporary output left behind"

# 6. usage errors exit 2, --help exits 0, a missing session exits 1
set +e
"$BIN/eigcal-extract" > /dev/null 2>&1; rc1=$?
"$BIN/eigcal-extract" "$T/s" > /dev/null 2>&1; rc2=$?
"$BIN/eigcal-extract" "$T/s" -o "$T/x.txt" --bogus > /dev/null 2>&1; rc3=$?
"$BIN/eigcal-extract" "$T/s" -o "$T/x.txt" --gamma abc > /dev/null 2>&1; rc4=$?
"$BIN/eigcal-extract" --help > "$T/help.txt"; rc5=$?
"$BIN/eigcal-extract" "$T/nowhere" -o "$T/x.txt" 2> "$T/err2.txt"; rc6=$?
set -e
[ "$rc1" -eq 2 ] && [ "$rc2" -eq 2 ] && [ "$rc3" -eq 2 ] && [ "$rc4" -eq 2 ] ||
    fail "usage errors exit $rc1 $rc2 $rc3 $rc4, expected 2"
[ "$rc5" -eq 0 ] && grep -q "Usage: eigcal-extract" "$T/help.txt" || fail "--help"
[ "$rc6" -eq 1 ] && grep -q "session.txt" "$T/err2.txt" || fail "missing session: exit $rc6"

# 7. the lines calibrate (when the calibration tool is there)
if [ -x "$BIN/eigcal-calibrate" ]; then
    "$BIN/eigcal-calibrate" "$T/lines.txt" -o "$T/calib.json" > "$T/cal.txt" 2>&1 ||
        { cat "$T/cal.txt"; fail "eigcal-calibrate failed on the extracted lines"; }
    grep -q '"format": "eigcal-calibration"' "$T/calib.json" || fail "no calibration written"
fi
echo "extract e2e ok"
