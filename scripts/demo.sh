#!/bin/sh
# make demo: render a session through the built-in lens (wider than 180 degrees), extract
# its lines, calibrate, and print the true and the estimated r(theta) side by side. Leaves
# the session, the calibration file and the report in demo-out/.
set -eu
B=${1:-build}
OUT=demo-out
rm -rf "$OUT"
mkdir -p "$OUT"
echo "== eigcal demo: rendering a session (10 screen positions, stripes at 0/45/90/135 deg)"
"$B/bin/eigcal-synth" --seed 1 -o "$OUT/session" > /dev/null
echo "== extracting and calibrating (eigcal-calibrate $OUT/session)"
report=""
if "$B/bin/eigcal-calibrate" --help | grep -q -- '--report'; then report="--report $OUT/report"; fi
"$B/bin/eigcal-calibrate" "$OUT/session" -o "$OUT/calibration.json" $report --quiet
echo "== true lens ($OUT/session/true_lens.json) against the estimate ($OUT/calibration.json)"
python3 scripts/rtheta.py "$OUT/calibration.json" "$OUT/session/true_lens.json" 105 \
    | tee "$OUT/rtheta.txt"
echo "== the calibration file is $OUT/calibration.json${report:+, the report is in $OUT/report/}"
# the verdict: r(theta) within the 0.25 px the remap tables are held to, over 0-90 degrees
awk -v limit=0.25 '
    $1 ~ /^[0-9]+$/ && NF >= 4 {
        e = $4 < 0 ? -$4 : $4; n++
        if ($1 <= 90) { if (e > a) a = e } else { if (e > b) b = e; top = $1 }
    }
    /^principal point/ { pp = $0; sub(/;.*/, "", pp) }
    END {
        printf "demo: %s max |error| 0-90 deg %.3f px (limit %.2f px), 90-%d deg %.3f px; %s\n",
               (n > 0 && a <= limit) ? "PASS" : "FAIL", a, limit, top, b, pp
        exit !(n > 0 && a <= limit)
    }' "$OUT/rtheta.txt"
