"""The view cameras of eigcal-lut --camera-out against eigcal's own tables (tests/e2e/viewcam.sh).

argv: DIR (lut.h with float tables of the views front, left, up; cam_NAME.yaml; ros_NAME.yaml;
cyl.h/cyl.yaml and eq.h/eq.yaml: one cylindrical and one equirectangular view; kb.yaml: an
eigcal-export --format opencv file of the same calibration; calib.json).
For every valid pixel of every table: the ray through the file's K and R (Xcam = Rr^T K^-1 x),
projected by the calibration (python/eigcal.py), lands where the table maps the pixel
(within 0.01 px); cv2.projectPoints with the file's K, D and Rr takes the table's fisheye
point, unprojected, back to the pixel (0.01 px); cv2.fisheye.initUndistortRectifyMap with
the Kannala-Brandt export and the file's Rr and P rebuilds the table below 85 degrees (0.05 px).
"""
import math
import os
import re
import sys

import cv2
import numpy as np
import yaml

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "python"))
import eigcal  # noqa: E402

D = sys.argv[1]
cal = eigcal.load(os.path.join(D, "calib.json"))
worst = {}


def check(ok, what):
    if not ok:
        print("FAIL: " + what)
        sys.exit(1)


def table(header, prefix, name, w, h):
    text = open(os.path.join(D, header)).read()
    m = re.search(r"%s_%s_map_u = \{ \{(.*?)\} \}" % (prefix, name), text, re.S)
    check(m is not None, "no map of view %s in %s" % (name, header))
    vals = np.array([float(v.rstrip("f")) for v in m.group(1).replace("\n", " ").split(",")
                     if v.strip()])
    check(vals.size == 2 * w * h, "map size of %s" % name)
    return vals.reshape(h, w, 2)


def read_cv(path):
    fs = cv2.FileStorage(path, cv2.FileStorage_READ)
    check(fs.isOpened(), "cv2.FileStorage cannot open " + path)
    return fs


def valid(mp):
    return np.isfinite(mp[..., 0]) & (mp[..., 0] >= 0) & (mp[..., 1] >= 0)


def note(key, v):
    worst[key] = max(worst.get(key, 0.0), v)


for name in ("front", "left", "up"):
    fs = read_cv(os.path.join(D, "cam_%s.yaml" % name))
    K = fs.getNode("camera_matrix").mat()
    Dc = fs.getNode("distortion_coefficients").mat()
    Rr = fs.getNode("rectification_matrix").mat()
    P = fs.getNode("projection_matrix").mat()
    w, h = int(fs.getNode("image_width").real()), int(fs.getNode("image_height").real())
    check(fs.getNode("view_kind").string() == "perspective", "view_kind")
    check(np.allclose(Rr @ Rr.T, np.eye(3), atol=1e-12) and abs(np.linalg.det(Rr) - 1) < 1e-12,
          "R of %s is not a rotation" % name)
    check(np.allclose(P[:, :3], K) and not P[:, 3].any() and not Dc.any(), "P != [K|0] or D != 0")
    mp = table("lut.h", "eigcal_lut", name, w, h)
    ok = valid(mp)
    check(ok.sum() > 0.1 * w * h, "too few valid pixels in %s: %d" % (name, ok.sum()))
    ys, xs = np.nonzero(ok)
    pix = np.stack([xs, ys, np.ones_like(xs)], axis=1).astype(np.float64)
    rays = (Rr.T @ np.linalg.inv(K) @ pix.T).T
    proj = cal.project(rays)
    d = np.hypot(*(proj - mp[ys, xs]).T)
    check(np.isfinite(d).all(), "a valid table pixel of %s does not project" % name)
    note("K,R -> eigcal project vs table", d.max())
    check(d.max() < 0.01, "%s: K,R ray projected by the calibration is %.4f px from the table"
          % (name, d.max()))
    # cv2's pinhole projection of the table's fisheye points, unprojected by the calibration
    back = cal.unproject(mp[ys, xs])
    rvec, _ = cv2.Rodrigues(Rr)
    sel = (Rr @ back.T)[2] > 1e-6
    img, _ = cv2.projectPoints(back[sel].reshape(-1, 1, 3), rvec, np.zeros(3), K, Dc)
    d2 = np.hypot(*(img.reshape(-1, 2) - np.stack([xs, ys], 1)[sel]).T)
    note("table -> unproject -> cv2.projectPoints vs pixel", d2.max())
    check(d2.max() < 0.01, "%s: cv2.projectPoints is %.4f px off" % (name, d2.max()))
    # cv2.fisheye rebuilds the view from the Kannala-Brandt export and the file's Rr, P
    kb = read_cv(os.path.join(D, "kb.yaml"))
    mx, my = cv2.fisheye.initUndistortRectifyMap(kb.getNode("camera_matrix").mat(),
                                                 kb.getNode("distortion_coefficients").mat(),
                                                 Rr, P, (w, h), cv2.CV_32FC1)
    theta = np.degrees(np.arccos(np.clip(back[:, 2], -1, 1)))
    below = theta < 85.0
    d3 = np.hypot(mx[ys, xs] - mp[ys, xs, 0], my[ys, xs] - mp[ys, xs, 1])[below]
    if d3.size:
        note("cv2.fisheye map (KB export) vs table, theta < 85", d3.max())
        check(d3.max() < 0.05, "%s: cv2.fisheye map %.4f px off" % (name, d3.max()))
    # the ROS file of the same view
    txt = open(os.path.join(D, "ros_%s.yaml" % name)).read()
    ros = yaml.safe_load(txt)
    check(ros["distortion_model"] == "plumb_bob" and not any(ros["distortion_coefficients"]["data"]),
          "ROS D")
    check(np.allclose(np.reshape(ros["camera_matrix"]["data"], (3, 3)), K, rtol=0, atol=0), "ROS K")
    check(np.allclose(np.reshape(ros["projection_matrix"]["data"], (3, 4)), P, atol=0), "ROS P")
    check(np.allclose(np.reshape(ros["rectification_matrix"]["data"], (3, 3)), np.eye(3)), "ROS R")
    check(np.allclose(np.reshape(ros["eigcal_rectification_matrix"]["data"], (3, 3)), Rr, atol=0),
          "ROS eigcal_rectification_matrix")
    check(ros["image_width"] == w and ros["image_height"] == h, "ROS size")

for hdr, kind in (("cyl.h", "cylindrical"), ("eq.h", "equirect")):
    fs = read_cv(os.path.join(D, hdr.replace(".h", ".yaml")))
    check(fs.getNode("view_kind").string() == kind, "view_kind " + kind)
    f = fs.getNode("focal_px_per_rad").real()
    cx, cy = fs.getNode("cx").real(), fs.getNode("cy").real()
    Rr = fs.getNode("rectification_matrix").mat()
    w, h = int(fs.getNode("image_width").real()), int(fs.getNode("image_height").real())
    a0, a1 = fs.getNode("azimuth_min_deg").real(), fs.getNode("azimuth_max_deg").real()
    check(abs((a1 - a0) - math.degrees(w / f)) < 1e-9, kind + " azimuth range is not width / f")
    mp = table(hdr, hdr[:-2], "front", w, h)
    ok = valid(mp)
    ys, xs = np.nonzero(ok)
    a, t = (xs - cx) / f, (ys - cy) / f
    if kind == "cylindrical":
        v = np.stack([np.sin(a), t, np.cos(a)], 1)
        e0, e1 = math.atan((-0.5 - cy) / f), math.atan((h - 0.5 - cy) / f)
    else:
        v = np.stack([np.cos(t) * np.sin(a), np.sin(t), np.cos(t) * np.cos(a)], 1)
        e0, e1 = (-0.5 - cy) / f, (h - 0.5 - cy) / f
    check(abs(fs.getNode("elevation_min_deg").real() - math.degrees(e0)) < 1e-9
          and abs(fs.getNode("elevation_max_deg").real() - math.degrees(e1)) < 1e-9,
          kind + " elevation range")
    d = np.hypot(*(cal.project((Rr.T @ v.T).T) - mp[ys, xs]).T)
    note(kind + ": the file's formula vs table", d.max())
    check(d.max() < 0.01, "%s: the file's parameters are %.4f px from the table" % (kind, d.max()))

for k, v in sorted(worst.items()):
    print("viewcam: max |%s| %.2g px" % (k, v))
