#!/bin/sh
# make demo: calibrate the committed example lines (a stereographic lens with odd
# deviations, 10 screen positions x 4 stripe angles, 0.3 px noise) and compare r(theta) with
# the true lens. Leaves the calibration file in demo-out/.
set -eu
B=${1:-build}
OUT=demo-out
mkdir -p "$OUT"
echo "eigcal demo: calibrating examples/stereo640_noisy.lines (true lens: examples/stereo640_true.json)"
"$B/bin/eigcal-calibrate" examples/stereo640_noisy.lines -o "$OUT/calibration.json"
python3 - "$OUT/calibration.json" examples/stereo640_true.json <<'PY'
import json, math, sys
est, tru = (json.load(open(p)) for p in sys.argv[1:3])
def r_of(m, t):
    lo, hi = 0.0, 4.0 * m["f0"]
    q = m["f"] * 2 * math.tan(t / 2) / m["f0"]
    P = lambda rho: rho + sum(a * rho ** (2 * k + 3) for k, a in enumerate(m["a"]))
    for _ in range(200):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if P(mid / m["f0"]) < q else (lo, mid)
    return lo
std = {int(round(row[0])): row[2] for row in est["r_theta"]}
print("\n theta   r true    r estimated   error    reported std")
for d in range(0, 96, 5):
    t = math.radians(d)
    rt, re = r_of(tru["model"], t), r_of(est["model"], t)
    print("%5d  %9.3f  %9.3f  %+8.3f   %6.3f" % (d, rt, re, re - rt, std.get(d, float('nan'))))
m, tm = est["model"], tru["model"]
print("\nprincipal point: (%.3f, %.3f), true (%.3f, %.3f)" % (m["u0"], m["v0"], tm["u0"], tm["v0"]))
PY
echo "eigcal demo: the calibration file is $OUT/calibration.json"
