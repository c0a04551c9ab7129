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
"$B/bin/eigcal-synth" --seed 1 -o "$OUT/session"
echo "== extracting and calibrating (eigcal-calibrate $OUT/session)"
report=""
if "$B/bin/eigcal-calibrate" --help | grep -q -- '--report'; then report="--report $OUT/report"; fi
"$B/bin/eigcal-calibrate" "$OUT/session" -o "$OUT/calibration.json" $report --quiet
echo "== true lens ($OUT/session/true_lens.json) against the estimate ($OUT/calibration.json)"
python3 scripts/rtheta.py "$OUT/calibration.json" "$OUT/session/true_lens.json" 105
echo "== the calibration file is $OUT/calibration.json${report:+, the report is in $OUT/report/}"
