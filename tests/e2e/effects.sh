#!/bin/sh
# End to end: rendering effects (eigcal-synth --effect, host/synth/effects.h) and what the
# extractor and the calibration make of them. Quick: a bad --effect is a usage error; a
# session with strong flicker has its spoiled frames named and left out by eigcal-extract;
# JPEG and an exposure that changes between frames keep the edges within the targets of
# issue 14 (mean 0.02 px, RMS 0.15 px); a curved screen is named by the calibration; colour
# frames are read on their green channel unless --channel luma.
# EIGCAL_LONG=1: scripts/effects-table.sh over the effects that meet every target.
set -eu
. "$(dirname "$0")/lib.sh"
e2e_tmpdir effects

# 1. usage errors
rc=0; "$BIN/eigcal-synth" --effect sparkle -o "$T/x" 2> "$T/err1.txt" || rc=$?
[ "$rc" -eq 2 ] || fail "unknown effect: exit $rc, expected 2"
grep -q "unknown effect 'sparkle'" "$T/err1.txt" || fail "unknown effect not named"
rc=0; "$BIN/eigcal-synth" --effect jpeg=500 -o "$T/x" 2> "$T/err2.txt" || rc=$?
[ "$rc" -eq 2 ] || fail "bad strength: exit $rc, expected 2"
grep -q "jpeg takes 1..100" "$T/err2.txt" || fail "bad strength not explained"

# 2. flicker that no renormalisation undoes: the frames are named and left out, and the
# session refused with what to do
"$BIN/eigcal-synth" --effect flicker=0.8 --positions 2 --seed 3 -o "$T/s1" > /dev/null
rc=0; "$BIN/eigcal-extract" "$T/s1" -o "$T/s1.lines" > "$T/out2.txt" 2> "$T/err3.txt" || rc=$?
grep -q "p00[01]_a[0-9]*\.png left out: brightness bands across the rows" "$T/err3.txt" ||
    fail "spoiled frame not named: $(cat "$T/err3.txt")"
# more than half of them spoiled: refused, with what to do, and no lines file
[ "$rc" -eq 1 ] || fail "flicker=0.8: exit $rc, expected 1 (refused)"
grep -q "stripe frames left out for brightness bands.*lock the camera's exposure.*power-line" \
    "$T/err3.txt" || fail "flicker=0.8: no advice: $(cat "$T/err3.txt")"
[ ! -e "$T/s1.lines" ] || fail "flicker=0.8: a lines file was written"

# 2b. one position spoiled of three (its stripes from a flicker=0.8 render of the same
# scene): its frames left out, the rest extracted, and the advice given once, in the
# library's report that the tool prints, beside the frames it sums up
"$BIN/eigcal-synth" --positions 3 --seed 3 -o "$T/s2" > /dev/null
"$BIN/eigcal-synth" --effect flicker=0.8 --positions 3 --seed 3 -o "$T/s3" > /dev/null
cp "$T"/s3/p000_a*.png "$T/s2/"
rc=0; "$BIN/eigcal-extract" "$T/s2" -o "$T/s2.lines" -q 2> "$T/err4.txt" || rc=$?
[ "$rc" -eq 0 ] || fail "one spoiled position: exit $rc: $(cat "$T/err4.txt")"
[ "$(grep -c "lock the camera's exposure" "$T/err4.txt")" -eq 1 ] ||
    fail "one spoiled position: the advice not given exactly once: $(cat "$T/err4.txt")"
grep -q "warning: 4 of 12 stripe frames left out for brightness bands.*p000_a000\.png left out" \
    "$T/err4.txt" || fail "one spoiled position: advice and frames not in one warning"
[ -s "$T/s2.lines" ] || fail "one spoiled position: no lines file"

# 2c. flicker with the white at the top of the camera's range (a tone curve's shoulder:
# eigcal-synth's response curve puts it at 254 of 255): the bands cannot be measured there,
# so the banded frames are left out and the session refused, with the exposure advice; the
# same curve without flicker is used, with the advice as a warning
"$BIN/eigcal-synth" --effect flicker --effect response --positions 2 --seed 3 -o "$T/s4" > /dev/null
rc=0; "$BIN/eigcal-extract" "$T/s4" -o "$T/s4.lines" > /dev/null 2> "$T/err5.txt" || rc=$?
[ "$rc" -eq 1 ] || fail "flicker at the ceiling: exit $rc, expected 1 (refused)"
grep -q "left out: brightness bands across the rows that cannot be measured with the white reference at the top" \
    "$T/err5.txt" || fail "flicker at the ceiling: frames not named: $(cat "$T/err5.txt")"
grep -q "error: .*left out for brightness bands.*2 of 2 positions.*lower the exposure or gain" \
    "$T/err5.txt" || fail "flicker at the ceiling: no exposure advice: $(cat "$T/err5.txt")"
[ ! -e "$T/s4.lines" ] || fail "flicker at the ceiling: a lines file was written"
"$BIN/eigcal-synth" --effect response --positions 2 --seed 3 -o "$T/s5" > /dev/null
rc=0; "$BIN/eigcal-extract" "$T/s5" -o "$T/s5.lines" > /dev/null 2> "$T/err6.txt" || rc=$?
[ "$rc" -eq 0 ] || fail "white at the ceiling without flicker: exit $rc: $(cat "$T/err6.txt")"
grep -q "warning: 2 of 2 positions (position 0 first) have their white reference at the top" \
    "$T/err6.txt" || fail "white at the ceiling: no warning: $(cat "$T/err6.txt")"
[ -s "$T/s5.lines" ] || fail "white at the ceiling without flicker: no lines file"

# 3. edges through JPEG and a changing exposure, measured against the true edges
for e in jpeg exposure; do
    set -- $("$BIN/eigcal-effects" --effect "$e" --positions 4)
    echo "effect $e: mean $1 rms $2 calibration $3 left out $4"
    awk -v m="$1" -v r="$2" 'BEGIN { exit !(m >= -0.02 && m <= 0.02 && r <= 0.15) }' ||
        fail "effect $e: edges off the targets (mean $1, RMS $2)"
    [ "$4" -eq 0 ] || fail "effect $e: $4 frames left out"
    [ "$6" = flat ] || fail "effect $e: a flat screen named curved"
done

# 4. a curved monitor (radius 1500 mm) is named (and absorbed by the lens if not named)
set -- $("$BIN/eigcal-effects" --effect curved --positions 6)
[ "$6" = curved ] || fail "curved screen not named: $*"
awk -v c="$3" 'BEGIN { exit !(c > 0.5) }' || fail "curved screen: calibration error $3 (the lens absorbed nothing?)"

# 5. colour frames: the extractor reads a colour PNG's green channel (the lens lateral
# chromatic aberration is measured against); --channel luma the grey of the three
rc=0; "$BIN/eigcal-extract" --channel blue "$T/s1" -o "$T/x.lines" 2> "$T/err4.txt" || rc=$?
[ "$rc" -eq 2 ] || fail "bad --channel: exit $rc, expected 2"
"$BIN/eigcal-synth" --size 320x240 --positions 2 --no-clutter -o "$T/grey" > /dev/null
cp -r "$T/grey" "$T/colour"
/usr/bin/python3 - "$T/grey" "$T/colour" <<'PY'
import glob, os, sys
import cv2, numpy as np
for f in glob.glob(os.path.join(sys.argv[1], "*.png")):
    g = cv2.imread(f, cv2.IMREAD_UNCHANGED)
    # red 2 px right, blue 2 px left of green (BGR order for cv2)
    bgr = np.dstack([np.roll(g, -2, axis=1), g, np.roll(g, 2, axis=1)])
    cv2.imwrite(os.path.join(sys.argv[2], os.path.basename(f)), bgr)
PY
"$BIN/eigcal-extract" -q --gamma 2.2 "$T/grey" -o "$T/grey.lines"
"$BIN/eigcal-extract" -q --gamma 2.2 "$T/colour" -o "$T/green.lines"
"$BIN/eigcal-extract" -q --gamma 2.2 --channel luma "$T/colour" -o "$T/luma.lines"
cmp -s "$T/grey.lines" "$T/green.lines" || fail "colour frames: green lines differ from the grey ones"
cmp -s "$T/grey.lines" "$T/luma.lines" && fail "colour frames: --channel luma gave the green lines"

if [ "${EIGCAL_LONG:-0}" = 1 ]; then
    BIN=$BIN sh scripts/effects-table.sh none grid subpixels viewangle chroma fieldblur bayer exposure \
        flicker response jpeg flicker=0.8 curved || fail "effects table: a row missed its target"
fi
echo "effects: OK"
