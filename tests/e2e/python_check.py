"""Checks of python/eigcal.py with numpy and cv2, run by tests/e2e/python.sh:

    python_check.py MODULE_DIR CALIB.json TMPDIR IMAGE.png

TMPDIR holds what python.sh made: layout.txt (the C struct layouts), views.txt and
rect_NAME.png (eigcal-rectify's views), NAME.err (eigcal-rectify's messages for bad files)
and nonumpy.json (the no-numpy run's answers). Prints the measured numbers; exits non-zero
on the first failed check.
"""
import ctypes
import json
import math
import os
import sys

import cv2
import numpy as np

sys.path.insert(0, sys.argv[1])
import eigcal  # noqa: E402

CAL, T, IMG = sys.argv[2], sys.argv[3], sys.argv[4]
failures = []


def check(cond, what):
    if not cond:
        failures.append(what)
        print("FAIL: " + what)


# ---- 1. ctypes layouts against the C compiler's ----
c_layout = {}
for line in open(os.path.join(T, "layout.txt")):
    s, f, n = line.split()
    c_layout.setdefault(s, {})[f] = int(n)
check(set(c_layout) == set(eigcal.STRUCTS), "structs: C %s, Python %s"
      % (sorted(c_layout), sorted(eigcal.STRUCTS)))
for name, cls in eigcal.STRUCTS.items():
    c = c_layout.get(name, {})
    check(c.get("sizeof") == ctypes.sizeof(cls), "sizeof %s: C %s, ctypes %d"
          % (name, c.get("sizeof"), ctypes.sizeof(cls)))
    py_fields = [f[0] for f in cls._fields_]
    check(sorted(py_fields) == sorted(k for k in c if k != "sizeof"),
          "%s fields: C %s, ctypes %s" % (name, sorted(c), py_fields))
    for f in py_fields:
        check(c.get(f) == getattr(cls, f).offset, "offsetof %s.%s: C %s, ctypes %d"
              % (name, f, c.get(f), getattr(cls, f).offset))
print("layout: %d structs, sizeof and every field offset as in C (struct eigcal_calib %d bytes)"
      % (len(eigcal.STRUCTS), ctypes.sizeof(eigcal.Calib)))

# ---- 2. the file as read ----
cal = eigcal.load(CAL)
doc = json.load(open(CAL))
m = doc["model"]
check((cal.width, cal.height) == (doc["image"]["width"], doc["image"]["height"]), "image size")
check((cal.projection, cal.f0, cal.u0, cal.v0, cal.f, list(cal.a))
      == (m["projection"], m["f0"], m["u0"], m["v0"], m["f"], m["a"]), "model as read")

# ---- 3. project against the README's lens equation, solved here by bisection ----
# rho + a1 rho^3 + ... + aK rho^(2K+1) = g(theta) / f0, rho = r / f0, g = 2 f tan(theta/2)
assert m["projection"] == "stereographic"
A = m["a"]


def lhs(rho):
    return rho + sum(a * rho ** (2 * k + 3) for k, a in enumerate(A))


def dlhs(rho):
    return 1.0 + sum((2 * k + 3) * a * rho ** (2 * k + 2) for k, a in enumerate(A))


def bisect(fn, lo, hi, n=200):
    """The root of fn in [lo, hi] (fn(lo) < 0 <= fn(hi)), elementwise for arrays."""
    lo, hi = np.broadcast_arrays(np.asarray(lo, float), np.asarray(hi, float))
    lo, hi = lo.copy(), hi.copy()
    for _ in range(n):
        mid = 0.5 * (lo + hi)
        neg = fn(mid) < 0
        lo = np.where(neg, mid, lo)
        hi = np.where(neg, hi, mid)
    return 0.5 * (lo + hi)


# the branch ends at the first zero of d lhs / d rho (a scan, then bisection)
rhos = np.linspace(0, 50, 500001)
first = np.argmax(dlhs(rhos) <= 0)
check(first > 0, "the oracle finds no end of the branch")
rho_end = float(bisect(lambda r: -dlhs(r), rhos[first - 1], rhos[first]))
theta_end = 2 * math.atan(lhs(rho_end) * m["f0"] / (2 * m["f"]))
check(abs(theta_end - cal.theta_max) < 1e-9, "theta_max: oracle %.12f, eigcal %.12f"
      % (theta_end, cal.theta_max))
check(abs(rho_end * m["f0"] - cal.r_max) < 1e-6, "r_max: oracle %.9f, eigcal %.9f"
      % (rho_end * m["f0"], cal.r_max))

rng = np.random.default_rng(11)
n = 20000
theta = rng.uniform(0, theta_end, n)
theta[:4] = [0.0, 1e-9, theta_end * (1 - 1e-7), theta_end * (1 - 1e-12)]
phi = rng.uniform(-math.pi, math.pi, n)
length = rng.uniform(0.1, 10.0, n)  # any length
rays = np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], 1)
rays *= length[:, None]
target = 2 * m["f"] * np.tan(theta / 2) / m["f0"]
rho = bisect(lambda r: lhs(r) - target, np.zeros(n), np.full(n, rho_end))
oracle = np.stack([m["u0"] + m["f0"] * rho * np.cos(phi), m["v0"] + m["f0"] * rho * np.sin(phi)], 1)
px = cal.project(rays)
check(px.shape == (n, 2) and px.dtype == np.float64, "project shape %r" % (px.shape,))
# r(theta) is vertical at the branch end (dr/dtheta ~ 1/sqrt(theta_max - theta)), so a ray
# rounded by 1e-16 rad moves the pixel by ~1e-8 px at theta_max (1 - 1e-12), and the oracle's
# own root is as uncertain there: that one ray (index 3) gets 1e-6 px, the others 1e-9 px
e = np.abs(px - oracle).max(1)
err, err_end = np.delete(e, 3).max(), e[3]
print("project vs the bisection oracle: max %.3g px over %d rays, theta 0..(1 - 1e-7) theta_max"
      " = %.4f deg; %.3g px at (1 - 1e-12) theta_max" % (err, n - 1, math.degrees(theta_end),
                                                        err_end))
check(err < 1e-9, "project differs from the oracle by %.3g px" % err)
check(err_end < 1e-6, "project differs from the oracle by %.3g px at the branch end" % err_end)
beyond = rays.copy()
tb = rng.uniform(theta_end + 1e-6, math.pi, 1000)
beyond = np.stack([np.sin(tb) * np.cos(phi[:1000]), np.sin(tb) * np.sin(phi[:1000]), np.cos(tb)], 1)
check(np.isnan(cal.project(beyond)).all(), "rays beyond the branch are not NaN")
bad = cal.project([[0, 0, 0], [np.nan, 0, 1], [np.inf, 0, 1]])
check(np.isnan(bad).all(), "zero and non-finite rays are not NaN: %r" % bad)
check(cal.project([0, 0, 1]).shape == (2,), "one ray -> shape (2,)")
check(cal.project(rays.reshape(100, 200, 3)).shape == (100, 200, 2), "shape (..., 3)")
check(np.array_equal(cal.project(rays[:50].tolist()), px[:50]), "lists give the same pixels")

# ---- 4. round trips over the valid field ----
back = cal.unproject(px)
unit = rays / np.linalg.norm(rays, axis=1)[:, None]
check(np.allclose(np.linalg.norm(back, axis=1), 1.0, atol=1e-15, rtol=0), "unit rays")
rt_ray = np.abs(back - unit).max()
print("round trip ray -> pixel -> ray: max %.3g over %d rays" % (rt_ray, n))
check(rt_ray < 1e-9, "ray round trip error %.3g" % rt_ray)
# every half pixel (1.2 million points, most of this script's time: make test-long); under
# EIGCAL_QUICK every pixel row, the odd rows shifted by half a pixel (whole and half-pixel
# positions still, a quarter of the points)
if os.environ.get("EIGCAL_QUICK"):
    ys, xs = np.mgrid[0:cal.height:1.0, 0:cal.width:1.0]
    xs = xs + 0.5 * (ys % 2)
    grid = "staggered whole-pixel"
else:
    ys, xs = np.mgrid[0:cal.height:0.5, 0:cal.width:0.5]
    grid = "half-pixel"
pix = np.stack([xs.ravel(), ys.ravel()], 1)
r = np.hypot(pix[:, 0] - cal.u0, pix[:, 1] - cal.v0)
inside = r <= cal.r_max
rays_p = cal.unproject(pix)
check(not np.isnan(rays_p[inside]).any(), "valid pixels give NaN")
check(np.isnan(rays_p[~inside]).all(), "pixels beyond r_max are not NaN")
again = cal.project(rays_p[inside])
rt_px = np.abs(again - pix[inside]).max()
print("round trip pixel -> ray -> pixel: max %.3g px over %d %s points (r <= %.2f px;"
      " %d beyond give NaN)" % (rt_px, inside.sum(), grid, cal.r_max, (~inside).sum()))
check(rt_px < 1e-9, "pixel round trip error %.3g px" % rt_px)
# the image lies within r_max: pixels beyond it, in any direction
ang = rng.uniform(-math.pi, math.pi, 100)
for f, valid_px in ((1 - 1e-9, True), (1 + 1e-9, False), (1.5, False)):
    q = np.stack([cal.u0 + f * cal.r_max * np.cos(ang), cal.v0 + f * cal.r_max * np.sin(ang)], 1)
    got = np.isnan(cal.unproject(q)).any(axis=1)
    check((~got).all() if valid_px else got.all(), "unproject at %.9f r_max: %d of 100 NaN"
          % (f, got.sum()))

# ---- 5. errors: the C reader's message as an exception, as eigcal-rectify prints it ----
for name in ("missing.json", "corrupt.json", "bad_f.json"):
    path = os.path.join(T, name)
    tool = open(os.path.join(T, name + ".err")).read().strip()
    prefix = "eigcal-rectify: error: "
    check(tool.startswith(prefix), "rectify's message for %s: %r" % (name, tool))
    try:
        eigcal.load(path)
        check(False, "%s loaded" % name)
    except eigcal.EigcalError as e:
        check(str(e) == tool[len(prefix):], "%s: Python %r, C tool %r" % (name, str(e), tool))
        check(path in str(e), "%s: the message does not name the file" % name)
        print("error %s: %s" % (name, e))

# ---- 6. cv2.remap with remap_maps against eigcal-rectify ----
img = cv2.imread(IMG, cv2.IMREAD_UNCHANGED)
check(img is not None and img.shape[:2] == (cal.height, cal.width), "the test image")


def rot(yaw, pitch, roll):
    """R = Ry(yaw) Rx(pitch) Rz(roll) as include/eigcal/view.h states it."""
    y, p, q = (math.radians(v) for v in (yaw, pitch, roll))
    ry = np.array([[math.cos(y), 0, math.sin(y)], [0, 1, 0], [-math.sin(y), 0, math.cos(y)]])
    rx = np.array([[1, 0, 0], [0, math.cos(p), -math.sin(p)], [0, math.sin(p), math.cos(p)]])
    rz = np.array([[math.cos(q), -math.sin(q), 0], [math.sin(q), math.cos(q), 0], [0, 0, 1]])
    return ry @ rx @ rz


named = {"left": (-90, 0, 0), "right": (90, 0, 0), "up": (0, 90, 0), "down": (0, -90, 0)}
for line in open(os.path.join(T, "views.txt")):
    name, opts, kw = line.rstrip("\n").split("|")
    kwargs = eval("dict(%s)" % kw)
    mx, my = cal.remap_maps(**kwargs)
    h, w = mx.shape
    check(mx.dtype == np.float32 and my.dtype == np.float32, "%s: float32 maps" % name)
    ref = cv2.imread(os.path.join(T, "rect_%s.png" % name), cv2.IMREAD_UNCHANGED)
    check(ref is not None and ref.shape == (h, w), "%s: rectify size %r vs maps %r"
          % (name, None if ref is None else ref.shape, (h, w)))
    out = cv2.remap(img, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                    borderValue=7)
    invalid = (mx == -1) & (my == -1)
    diff = np.abs(out.astype(np.int32) - ref.astype(np.int32))
    valid = ~invalid
    mean = diff.mean()
    print("remap %-5s %dx%d (%s): mean |cv2.remap - eigcal-rectify| %.4f grey levels over all"
          " pixels, %.4f over the %d valid ones, max %d; %d invalid"
          % (name, w, h, opts, mean, diff[valid].mean(), valid.sum(), diff.max(), invalid.sum()))
    check(mean < 1.0, "%s: mean difference %.3f levels" % (name, mean))
    check(valid.sum() > w * h // 4, "%s: only %d valid pixels" % (name, valid.sum()))
    # invalid where the tool filled (fill 7 is rare in the image: compare the sets where it
    # matters, pixels the maps call invalid must be filled by the tool)
    check((ref[invalid] == 7).all(), "%s: invalid map pixels that eigcal-rectify sampled" % name)
    check(diff[valid].max() <= 3, "%s: a valid pixel differs by %d levels" % (name, diff.max()))
    if "kind" in kwargs:
        continue
    # the perspective view's geometry from view.h's formulas and the oracle lens
    yaw, pitch, roll = named.get(kwargs.get("view"), (kwargs.get("yaw", 0), kwargs.get("pitch", 0),
                                                     kwargs.get("roll", 0)))
    focal = kwargs.get("focal") or (w / 2) / math.tan(math.radians(kwargs.get("fov", 90)) / 2)
    vy, vx = np.nonzero(valid)
    pick = rng.choice(len(vx), 500, replace=False)
    vx, vy = vx[pick], vy[pick]
    ray_v = np.stack([vx - (w - 1) / 2, vy - (h - 1) / 2, np.full(len(vx), focal)], 1)
    ray_c = ray_v @ rot(yaw, pitch, roll).T
    th = np.arctan2(np.hypot(ray_c[:, 0], ray_c[:, 1]), ray_c[:, 2])
    ph = np.arctan2(ray_c[:, 1], ray_c[:, 0])
    rr = bisect(lambda r: lhs(r) - 2 * m["f"] * np.tan(th / 2) / m["f0"], np.zeros(len(th)),
                np.full(len(th), rho_end)) * m["f0"]
    ox, oy = m["u0"] + rr * np.cos(ph), m["v0"] + rr * np.sin(ph)
    geo = max(np.abs(mx[vy, vx] - ox).max(), np.abs(my[vy, vx] - oy).max())
    print("      %-5s maps vs view.h's rotation and the oracle lens: max %.2g px (500 pixels)"
          % (name, geo))
    check(geo < 2e-4, "%s: maps differ from the oracle view by %.3g px" % (name, geo))

# ---- 7. the no-numpy run gave the same answers ----
nn = json.load(open(os.path.join(T, "nonumpy.json")))
un = lambda rows: np.array([[np.nan if v is None else v for v in p] for p in rows])
check(np.array_equal(un(nn["px"]), cal.project(nn["rays"]), equal_nan=True),
      "no-numpy project differs")
check(np.array_equal(un(nn["back"]), cal.unproject(un(nn["px"])), equal_nan=True),
      "no-numpy unproject differs")
mx, my = cal.remap_maps(view="left", size=(64, 48), fov=100)
check(np.array_equal(np.array(nn["mx"], np.float32), mx)
      and np.array_equal(np.array(nn["my"], np.float32), my), "no-numpy maps differ")
print("no numpy: project, unproject and remap_maps on lists equal the numpy results")

# ---- 8. bad view arguments ----
for kw, want in ((dict(view="sideways"), "unknown view"), (dict(fov=180), "out of range"),
                 (dict(fov=90, focal=300), "not both"), (dict(view="left", yaw=3), "not both"),
                 (dict(size=(0, 10)), "out of range"), (dict(kind="fish"), "unknown view kind")):
    try:
        cal.remap_maps(**kw)
        check(False, "remap_maps(%r) did not raise" % kw)
    except eigcal.EigcalError as e:
        check(want in str(e), "remap_maps(%r): %s" % (kw, e))

if failures:
    sys.exit("%d check(s) failed" % len(failures))
print("python_check: all checks passed")
