#!/usr/bin/env python3
"""Print a true and an estimated lens's r(theta) side by side (eigcal calibration files).

usage: rtheta.py ESTIMATED.json TRUE.json [MAX_DEG]
"""
import json
import math
import sys

H = {
    "stereographic": lambda t: 2 * math.tan(t / 2),
    "equidistant": lambda t: t,
    "equisolid": lambda t: 2 * math.sin(t / 2),
    "orthographic": math.sin,
    "perspective": math.tan,
}


def radius(m, t):
    """r(theta) on the monotone branch of eq. (2): march until P passes q, then bisect."""
    q = m["f"] * H[m["projection"]](t) / m["f0"]
    P = lambda rho: rho + sum(a * rho ** (2 * k + 3) for k, a in enumerate(m["a"]))
    lo, hi, step = 0.0, 0.0, 0.005
    while P(hi) < q:
        lo, hi = hi, hi + step
        if P(hi) < P(lo):
            return float("nan")  # the branch ends before theta: outside the model
        if hi > 1e3:
            return float("nan")
    for _ in range(100):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if P(mid) < q else (lo, mid)
    return lo * m["f0"]


def main():
    est, tru = (json.load(open(p)) for p in sys.argv[1:3])
    top = float(sys.argv[3]) if len(sys.argv) > 3 else 95.0
    std = {int(round(r[0])): r[2] for r in est.get("r_theta", [])}
    print(" theta    r true   r estimated    error   reported std")
    worst = 0.0
    for d in range(0, int(top) + 1, 5):
        t = math.radians(d)
        rt, re = radius(tru["model"], t), radius(est["model"], t)
        if d <= 90:
            worst = max(worst, abs(re - rt))
        s = std.get(d)
        print("%5d  %9.3f  %9.3f  %+9.4f   %s" % (d, rt, re, re - rt, "%.4f" % s if s is not None else "-"))
    m, tm = est["model"], tru["model"]
    print("principal point (%.3f, %.3f), true (%.3f, %.3f); max |error| over 0-90 deg: %.4f px"
          % (m["u0"], m["v0"], tm["u0"], tm["v0"], worst))


if __name__ == "__main__":
    main()
