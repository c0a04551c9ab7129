#!/usr/bin/python3
"""Check eigcal-export's wide-field files with their clients (tests/e2e/export_wide.sh).

For each file: read it the way its client does, project rays over the whole valid field
(theta up to the file's valid_theta_max_deg, 36 azimuths, theta steps offset from the ones
eigcal-export measured on) and compare with eigcal's model, computed here from the model
equation (rho + a1 rho^3 + ... = h(theta) f / f0, Newton in rho) without eigcal's C code.
Asserts, per theta band, that the measured error is within what the file reports, and below
0.1 px where `must_fit` says the target model can represent the lens.

Clients: cv2.FileStorage + cv2.omnidir.projectPoints (omnidir), mrcal.cameramodel +
mrcal.project (mrcal); Kalibr, Basalt and OCamCalib are not in Debian, so their published
projection formulas are implemented below (Kalibr's and Basalt's validity tests included)
on the file read with a YAML / JSON parser or the line layout OCamCalib's get_ocam_model
reads.

Usage: export_wide.py EIGCAL_BIN TMPDIR
"""
import json
import math
import re
import subprocess
import sys

try:  # the clients, checked here (one start of the interpreter): exit 77 without them
    import numpy as np
    import cv2
    import mrcal
    import yaml
    cv2.omnidir  # pylint: disable=pointless-statement
except (ImportError, AttributeError) as missing:
    print("export_wide.py: %s" % missing, file=sys.stderr)
    sys.exit(77)

BIN, TMP = sys.argv[1], sys.argv[2]
FAILS = []


def fail(msg):
    FAILS.append(msg)
    print("FAIL: " + msg)


# ---- eigcal's model, independently -------------------------------------------------------

H = {
    "stereographic": lambda t: 2.0 * np.tan(t / 2.0),
    "equidistant": lambda t: t,
    "equisolid": lambda t: 2.0 * np.sin(t / 2.0),
}


def eigcal_radius(model, theta):
    rhs = H[model["projection"]](theta) * model["f"] / model["f0"]
    rho = rhs.copy()
    a = model["a"]
    for _ in range(100):
        g = rho - rhs
        dg = np.ones_like(rho)
        for k, ak in enumerate(a):
            g += ak * rho ** (2 * k + 3)
            dg += (2 * k + 3) * ak * rho ** (2 * k + 2)
        rho = rho - g / dg
    return rho * model["f0"]


def eigcal_project(model, theta, phi):
    r = eigcal_radius(model, theta)
    return np.stack([model["u0"] + r * np.cos(phi), model["v0"] + r * np.sin(phi)], axis=-1)


def rays(theta, phi):
    return np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)],
                    axis=-1)


# ---- the clients -------------------------------------------------------------------------

def project_omnidir(path, X):
    import cv2
    fs = cv2.FileStorage(path, cv2.FILE_STORAGE_READ)
    K = fs.getNode("camera_matrix").mat()
    D = fs.getNode("distortion_coefficients").mat()
    xi = fs.getNode("xi").mat()
    assert K.shape == (3, 3) and D.size == 4 and xi.size == 1, (K, D, xi)
    q, _ = cv2.omnidir.projectPoints(X.reshape(1, -1, 3).astype(np.float64),
                                     np.zeros((3, 1), np.float64), np.zeros((3, 1), np.float64), K,
                                     float(xi.ravel()[0]), D.reshape(1, 4))
    return q.reshape(-1, 2), np.ones(len(X), bool)


def ds_project(X, fx, fy, cx, cy, xi, alpha):
    # Usenko et al. 2018, eqs. 40-47 (and Basalt's / Kalibr's validity test)
    x, y, z = X[:, 0], X[:, 1], X[:, 2]
    d1 = np.sqrt(x * x + y * y + z * z)
    k = xi * d1 + z
    d2 = np.sqrt(x * x + y * y + k * k)
    den = alpha * d2 + (1.0 - alpha) * k
    w1 = alpha / (1.0 - alpha) if alpha <= 0.5 else (1.0 - alpha) / alpha
    w2 = (w1 + xi) / math.sqrt(2.0 * w1 * xi + xi * xi + 1.0)
    valid = (z > -w2 * d1) & (den > 0)
    return np.stack([fx * x / den + cx, fy * y / den + cy], axis=-1), valid


def eucm_project(X, fx, fy, cx, cy, alpha, beta):
    # Khomutenko et al. 2016 (Basalt's ExtendedUnifiedCamera::project)
    x, y, z = X[:, 0], X[:, 1], X[:, 2]
    d = np.sqrt(beta * (x * x + y * y) + z * z)
    den = alpha * d + (1.0 - alpha) * z
    w = alpha / (1.0 - alpha) if alpha <= 0.5 else (1.0 - alpha) / alpha
    valid = (z > -w * d) & (den > 0)
    return np.stack([fx * x / den + cx, fy * y / den + cy], axis=-1), valid


def project_kalibr(path, X, model):
    import yaml
    cam = yaml.safe_load(open(path))["cam0"]
    assert cam["camera_model"] == model and cam["distortion_model"] == "none"
    assert cam["distortion_coeffs"] == [] and len(cam["resolution"]) == 2
    v = cam["intrinsics"]
    if model == "ds":
        xi, alpha, fu, fv, pu, pv = v
        return ds_project(X, fu, fv, pu, pv, xi, alpha)
    alpha, beta, fu, fv, pu, pv = v
    return eucm_project(X, fu, fv, pu, pv, alpha, beta)


def project_basalt(path, X, model):
    d = json.load(open(path))
    assert list(d.keys())[0] == "value0"
    cam = d["value0"]["intrinsics"][0]
    assert cam["camera_type"] == model
    p = cam["intrinsics"]
    assert len(d["value0"]["T_imu_cam"]) == 1 and len(d["value0"]["resolution"]) == 1
    # every member basalt::Calibration's cereal serialize() reads by name
    for key in ("T_imu_cam", "intrinsics", "resolution", "calib_accel_bias", "calib_gyro_bias",
                "imu_update_rate", "accel_noise_std", "gyro_noise_std", "accel_bias_std",
                "gyro_bias_std", "cam_time_offset_ns", "vignette"):
        assert key in d["value0"], key
    assert set(d["value0"]["T_imu_cam"][0]) == {"px", "py", "pz", "qx", "qy", "qz", "qw"}
    want = {"fx", "fy", "cx", "cy"} | ({"xi", "alpha"} if model == "ds" else {"alpha", "beta"})
    assert set(p) == want, p
    if model == "ds":
        return ds_project(X, p["fx"], p["fy"], p["cx"], p["cy"], p["xi"], p["alpha"])
    return eucm_project(X, p["fx"], p["fy"], p["cx"], p["cy"], p["alpha"], p["beta"])


def read_ocam(path):
    """The fields in the order OCamCalib's get_ocam_model reads them: header line, blank,
    values, for ss, invpol, centre (row col), affine (c d e), size (height width)."""
    lines = open(path).read().split("\n")
    vals = [ln for ln in lines if ln.strip() and not ln.startswith("#")]
    hdrs = [i for i, ln in enumerate(lines) if ln.startswith("#")]
    # the five sections each start with a header line followed by one blank line
    for h in hdrs[:5]:
        assert lines[h + 1] == "", "no blank line after header %d" % h
    ss = [float(t) for t in vals[0].split()]
    inv = [float(t) for t in vals[1].split()]
    assert int(ss[0]) == len(ss) - 1 and int(inv[0]) == len(inv) - 1
    xc, yc = (float(t) for t in vals[2].split())
    c, dd, e = (float(t) for t in vals[3].split())
    height, width = (int(t) for t in vals[4].split())
    return dict(ss=ss[1:], inv=inv[1:], xc=xc, yc=yc, c=c, d=dd, e=e, height=height,
                width=width)


def project_ocam(path, X):
    o = read_ocam(path)
    # world2cam of ocam_functions.c: point3D in OCamCalib's frame (x' rows, y' cols,
    # z' = -z), theta = atan(z' / norm), rho = invpol(theta)
    p3 = np.stack([X[:, 1], X[:, 0], -X[:, 2]], axis=-1)
    norm = np.hypot(p3[:, 0], p3[:, 1])
    t = np.arctan(p3[:, 2] / np.where(norm > 0, norm, 1))
    rho = np.zeros_like(t)
    for i, a in enumerate(o["inv"]):
        rho += a * t ** i
    x = np.where(norm > 0, p3[:, 0] / np.where(norm > 0, norm, 1) * rho, 0)
    y = np.where(norm > 0, p3[:, 1] / np.where(norm > 0, norm, 1) * rho, 0)
    row = x * o["c"] + y * o["d"] + o["xc"]
    col = x * o["e"] + y + o["yc"]
    return np.stack([col, row], axis=-1), np.ones(len(X), bool), o


def ocam_cam2world_angle(o, q):
    """cam2world: the ray of pixel q (col, row); returns its angle off -z'."""
    xp = (q[:, 1] - o["xc"]) - o["d"] * (q[:, 0] - o["yc"])
    yp = -o["e"] * (q[:, 1] - o["xc"]) + o["c"] * (q[:, 0] - o["yc"])
    xp, yp = xp / (o["c"] - o["d"] * o["e"]), yp / (o["c"] - o["d"] * o["e"])
    r = np.hypot(xp, yp)
    zp = np.zeros_like(r)
    for i, a in enumerate(o["ss"]):
        zp += a * r ** i
    return np.arctan2(r, -zp)


def within_valid_region(m, q):
    """mrcal.is_within_valid_intrinsics_region(q, m), the same GEOS "contains" on the same
    polygon, vectorised (mrcal tests one shapely Point at a time: 3.7 s of this script for
    the 84000 rays); mrcal's own function agrees on every 50th point."""
    import mrcal
    from shapely.geometry import Polygon
    import shapely.vectorized
    r = m.valid_intrinsics_region()
    assert r is not None, "no valid-intrinsics region"
    mask = shapely.vectorized.contains(Polygon(r), q[:, 0], q[:, 1])
    assert (mrcal.is_within_valid_intrinsics_region(q[::50], m) == mask[::50]).all()
    return mask


def project_mrcal(path, X):
    import mrcal
    m = mrcal.cameramodel(path)
    lensmodel, intr = m.intrinsics()
    assert lensmodel.startswith("LENSMODEL_SPLINED_STEREOGRAPHIC_order=3"), lensmodel
    assert np.allclose(m.extrinsics_rt_fromref(), 0)
    q = mrcal.project(np.ascontiguousarray(X), lensmodel, intr)
    # the valid-intrinsics region holds every ray of the valid field that lands in the imager
    # (away from the contour's own sampling, 1 degree in)
    th = np.arccos(np.clip(X[:, 2] / np.linalg.norm(X, axis=1), -1, 1))
    w, h = m.imagersize()
    inside = ((q[:, 0] > 1) & (q[:, 0] < w - 2) & (q[:, 1] > 1) & (q[:, 1] < h - 2) &
              (th < th.max() - np.radians(1.0)))
    mask = within_valid_region(m, q[inside])
    assert mask.all(), "rays outside the valid-intrinsics region"
    far = mrcal.project(np.array([[np.sin(th.max() + 0.1), 0, np.cos(th.max() + 0.1)]]),
                        lensmodel, intr)
    if 0 < far[0, 0] < w - 1:
        assert not within_valid_region(m, far).any(), \
            "a ray beyond the valid field lies in the valid-intrinsics region"
    return q, np.ones(len(X), bool)


# ---- reading what the file reports --------------------------------------------------------

def reported(path, fmt):
    if fmt.endswith("basalt"):
        fit = json.load(open(path))["eigcal_fit"]
        bands = [(b["lo_deg"], b["hi_deg"], b.get("max_px")) for b in fit["bands"]]
        return bands, fit["valid_theta_max_deg"], fit["accurate_theta_max_deg"]
    text = open(path).read()
    bands = []
    for m in re.finditer(r"band ([0-9.]+)-([0-9.]+) deg: (?:max ([0-9.e+-]+) px|NOT VALID)",
                         text):
        bands.append((float(m.group(1)), float(m.group(2)),
                      float(m.group(3)) if m.group(3) else None))
    valid = float(re.search(r"valid_theta_max_deg: ([0-9.]+)", text).group(1))
    acc = float(re.search(r"accurate_theta_max_deg: ([0-9.]+)", text).group(1))
    return bands, valid, acc


def check(name, calib, fmt, must_fit, covered):
    out = "%s/%s.%s" % (TMP, name, fmt)
    res = subprocess.run([BIN + "/eigcal-export", calib, "--format", fmt, "-o", out],
                         capture_output=True, text=True)
    if res.returncode != 0:
        fail("%s %s: exit %d: %s" % (name, fmt, res.returncode, res.stderr))
        return None
    model = json.load(open(calib))["model"]
    bands, valid, acc = reported(out, fmt)
    # the same report is printed: every band line of the file is on stdout
    printed = re.findall(r"band [0-9.]+-[0-9.]+ deg: [^\n]*", res.stdout)
    if not printed or "valid_theta_max_deg: %.2f" % valid not in res.stdout:
        fail("%s %s: the fit report is not printed" % (name, fmt))
    if not fmt.endswith("basalt") and printed != re.findall(r"band [0-9.]+-[0-9.]+ deg: [^\n]*",
                                                           open(out).read()):
        fail("%s %s: the printed bands differ from the file's" % (name, fmt))
    if not bands or abs(bands[0][0]) > 1e-9 or abs(bands[-1][1] - covered) > 0.01:
        fail("%s %s: bands %s do not span 0-%g deg" % (name, fmt, bands, covered))
    want_edges = [0, 60, 90] + list(range(100, int(math.ceil(covered)), 10))
    got_edges = [b[0] for b in bands]
    if [round(e, 6) for e in got_edges] != [e for e in want_edges if e < covered]:
        fail("%s %s: band edges %s, expected %s" % (name, fmt, got_edges, want_edges))
    if valid > covered + 1e-9:
        fail("%s %s: valid to %g deg, beyond the covered %g" % (name, fmt, valid, covered))
    theta = np.radians(np.concatenate([np.arange(0.0137, valid, 0.0731), [valid]]))
    phi = 2 * np.pi * (np.arange(36) + 0.37) / 36
    T, P = np.meshgrid(theta, phi, indexing="ij")
    T, P = T.ravel(), P.ravel()
    X = rays(T, P)
    truth = eigcal_project(model, T, P)
    o = None
    if fmt == "omnidir":
        q, ok = project_omnidir(out, X)
    elif fmt.endswith("kalibr"):
        q, ok = project_kalibr(out, X, fmt.split("-")[0])
    elif fmt.endswith("basalt"):
        q, ok = project_basalt(out, X, fmt.split("-")[0])
    elif fmt == "ocamcalib":
        q, ok, o = project_ocam(out, X)
    else:
        q, ok = project_mrcal(out, X)
    if not ok.all():
        fail("%s %s: the client rejects %d rays inside the valid field (first at %.2f deg)"
             % (name, fmt, (~ok).sum(), np.degrees(T[~ok].min())))
    err = np.hypot(*(q - truth).T)
    deg = np.degrees(T)
    line = []
    for lo, hi, rmax in bands:
        sel = (deg >= lo) & (deg <= hi)
        if rmax is None:
            if lo < valid - 1e-9:
                fail("%s %s: band %g-%g is marked invalid inside the valid field" %
                     (name, fmt, lo, hi))
            continue
        e = err[sel].max()
        line.append("%g-%g: %.4f/%.4f (file %.4f)" % (lo, hi, e, math.sqrt((err[sel] ** 2).mean()),
                                                    rmax))
        if not e <= rmax * 1.05 + 2e-3:
            fail("%s %s: band %g-%g deg: %.4g px measured, the file reports %.4g" %
                 (name, fmt, lo, hi, e, rmax))
    if must_fit and not err.max() < 0.1:
        fail("%s %s: %.4g px, expected < 0.1 px over the field" % (name, fmt, err.max()))
    # the file's accurate_theta_max_deg: the error is below 0.1 px up to it
    sel = deg <= acc - 0.06
    if sel.any() and not err[sel].max() < 0.1 + 2e-3:
        fail("%s %s: %.4g px below accurate_theta_max_deg %g" % (name, fmt, err[sel].max(), acc))
    if o is not None:
        # cam2world (ss) agrees with the ray eigcal gives to the pixel: angle error as px
        ang = ocam_cam2world_angle(o, truth)
        h = 1e-6
        drdt = (eigcal_radius(model, T + h) - eigcal_radius(model, np.maximum(T - h, 0))) / (
            T + h - np.maximum(T - h, 0))
        e2 = np.abs(ang - T) * drdt
        line.append("cam2world %.4f" % e2.max())
        if must_fit and not e2.max() < 0.1:
            fail("%s %s: cam2world %.4g px" % (name, fmt, e2.max()))
    print("%-6s %-12s valid %6.2f deg, max %.4g px, RMS %.4g px | %s" % (
        name, fmt, valid, err.max(), math.sqrt((err ** 2).mean()), "; ".join(line)))
    return err.max()


def write_calib(path, w, h, model, covered):
    json.dump({"format": "eigcal-calibration", "version": 1,
               "image": {"width": w, "height": h}, "model": model,
               "coverage": {"theta_min_deg": 1.0, "theta_max_deg": covered}}, open(path, "w"))


# the demo lens: eigcal-synth's built-in 216-degree lens (640x480, stereographic f = f0 = 150,
# a = [-0.01, 0.002]); its image corners are at about 108 degrees
demo = {"projection": "stereographic", "f0": 150.0, "u0": 321.3, "v0": 238.2, "f": 150.0,
        "a": [-0.01, 0.002]}
write_calib(TMP + "/demo.json", 640, 480, demo, 108.0)
# a pure stereographic lens that every target model represents exactly (Mei xi = 1, double
# sphere xi = 0 alpha = 1/2, EUCM alpha = 1/2 beta = 1)
stereo = {"projection": "stereographic", "f0": 300.0, "u0": 640.5, "v0": 399.25, "f": 330.0,
          "a": []}
write_calib(TMP + "/stereo.json", 1280, 800, stereo, 112.0)

FMTS = ["omnidir", "ds-kalibr", "ds-basalt", "eucm-kalibr", "eucm-basalt", "ocamcalib", "mrcal"]
for fmt in FMTS:
    check("stereo", TMP + "/stereo.json", fmt, True, 112.0)
for fmt in FMTS:
    # OCamCalib's polynomials and mrcal's spline can follow any smooth lens
    check("demo", TMP + "/demo.json", fmt, fmt in ("ocamcalib", "mrcal"), 108.0)

if FAILS:
    print("%d failure(s)" % len(FAILS))
    sys.exit(1)
print("export_wide.py: all checks passed")
