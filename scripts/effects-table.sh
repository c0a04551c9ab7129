#!/bin/sh
# The README's table of what real cameras and screens do to eigcal: for each effect of
# host/synth/effects.h alone at its default (realistic) strength, then all together, a
# session of the eigcal-synth default lens rendered, extracted, calibrated and compared with
# the true lens by build/bin/eigcal-effects. Columns: the mean and RMS edge offset from the
# true edges (px), the calibration's largest difference from the true lens over 0-90
# degrees (px), stripe frames left out, and pass/FAIL against the targets of issue 14
# (|mean| <= 0.02, RMS <= 0.15, calibration <= 0.05 px alone and 0.1 px all together; the
# curved screen passes when the calibration names it, a flat one fails when it is named
# curved (a false alarm); a session refused because more than
# half of its frames were spoiled by flicker passes when the refusal says what to do, except
# all together, which must calibrate).
#
#   sh scripts/effects-table.sh [EFFECT...]     (default: every effect; POSITIONS=24)
#   BIN=build/bin POSITIONS=10 sh scripts/effects-table.sh flicker jpeg
# Exit status: 0 when every row passes, 1 otherwise.
set -u
BIN=${BIN:-${EIGCAL_BIN:-build/bin}}
POSITIONS=${POSITIONS:-24}
effects=${*:-"none grid subpixels viewangle chroma fieldblur bayer exposure flicker response jpeg flicker=0.8 all curved"}
status=0
echo "| effect | edge offset (px) | RMS (px) | calibration error 0-90 deg (px) | frames left out | verdict |"
echo "|---|---|---|---|---|---|"
for e in $effects; do
    if [ "$e" = none ]; then set --; else set -- --effect "$e"; fi
    errf=${TMPDIR:-/tmp}/effects-table.$$.err
    if ! out=$("$BIN/eigcal-effects" --positions "$POSITIONS" "$@" 2> "$errf"); then
        # A session refused for frames spoiled by flicker, with what to do, is the target
        # where the frames cannot be saved; any other failure fails the row.
        why=$(sed -n 's/^eigcal-effects: error: \([^:;]*\).*/\1/p' "$errf" | head -n 1)
        case $e:$(cat "$errf") in
        all:*"left out for brightness bands"*"lock the camera's exposure"*)
            # all together must calibrate (0.1 px): a refusal, however well explained,
            # misses that target
            echo "| $e | (refused: $why) | | | | not met (refused, says what to do) |"; status=1 ;;
        *"left out for brightness bands"*"lock the camera's exposure"*)
            echo "| $e | (refused: $why) | | | | pass (refused, says what to do) |" ;;
        *)
            echo "| $e | failed: ${why:-see eigcal-effects} | | | | FAIL |"; status=1 ;;
        esac
        rm -f "$errf"
        continue
    fi
    rm -f "$errf"
    set -- $out
    verdict=$(awk -v e="$e" -v m="$1" -v r="$2" -v c="$3" -v s="$6" 'BEGIN {
        if (e ~ /^curved/) { print (s == "curved" ? "pass (named curved)" : "FAIL (not named)"); exit }
        lim = (e == "all") ? 0.1 : 0.05
        v = "pass"
        if (m < -0.02 || m > 0.02) v = "FAIL (offset)"
        else if (r > 0.15) v = "FAIL (RMS)"
        else if (c > lim) v = "FAIL (calibration)"
        if (s == "curved") v = (v == "pass" ? "FAIL" : v) " (flat screen named curved)"
        print v }')
    case $verdict in FAIL*) status=1 ;; esac
    echo "| $e | $1 | $2 | $3 | $4 | $verdict |"
done
exit $status
