"""eigcal: a calibrated fisheye lens from Python, through ctypes (no pip, numpy optional).

Loads a calibration file written by eigcal-calibrate (through the C reader of
libeigcal-files.so, so a file is accepted or refused exactly as the tools do it), projects
rays to pixels and pixels to rays with the core library (libeigcal.so), and builds the float
maps that cv2.remap takes for a perspective view or a panorama, the same maps eigcal-rectify
samples through.

    import sys; sys.path.insert(0, "/path/to/eigcal/python")
    import eigcal
    cal = eigcal.load("calib.json")              # eigcal.EigcalError carries the C message
    px = cal.project([[0.0, 0.0, 1.0], [1.0, 0.0, 0.2]])      # N x 3 -> N x 2, NaN: invalid
    rays = cal.unproject(px)                                  # N x 2 -> N x 3 unit rays
    mx, my = cal.remap_maps(size=(640, 480), fov=90, view="left")  # or yaw=, pitch=, roll=
    out = cv2.remap(img, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)

Conventions are eigcal's: pixels x right, y down, origin at the centre of the top-left pixel;
the camera frame X right, Y down, Z along the optical axis. A ray is any non-zero direction
(it need not be in front of the camera: the lens may see beyond 180 degrees). project gives
NaN for a ray beyond the lens model's valid branch (or non-finite); unproject gives NaN for
a pixel beyond the branch's image radius.

Arrays: with numpy, project and unproject take any array-like of shape (..., 3) or (..., 2)
and return float64 numpy arrays of shape (..., 2) or (..., 3); remap_maps returns two float32
arrays of shape (height, width). Without numpy (or with as_numpy=False) they take a point or a
list of points and return a tuple or a list of tuples, and remap_maps returns two lists of
rows. The C functions take one point: the loops run in Python over prepared ctypes calls
(measured 2 us a point for project, 3.5 us for unproject); remap_maps runs in C
(eigcal_remap_build: 0.17 s for a 640x480 view).

Views (remap_maps), as eigcal-rectify and eigcal-lut take them (include/eigcal/view.h):
kind "perspective" (default), "cylindrical" or "equirect"; size (width, height), default
the calibration's image size; fov (horizontal, degrees: default 90, 180 for panoramas) or
focal (px, or px per radian); view "front", "left", "right", "up", "down", or yaw/pitch/roll
in degrees (yaw > 0 turns right, pitch > 0 up, roll > 0 clockwise); covered_only=True also
blanks rays beyond the theta range the calibration data covered. Invalid output pixels map
to (-1, -1), which cv2.remap with BORDER_CONSTANT fills with borderValue. The maps are for
source images of the calibrated size.

The libraries are looked up in this order: the folder (or libeigcal.so file) named by the
environment variable EIGCAL_LIB, the tree this file sits in (../build/lib, as `make` builds
it), the prefix `make install` put it in (it installs this file as
PREFIX/share/eigcal/python/eigcal.py, beside PREFIX/lib), then the system
(ctypes.util.find_library).
"""

import ctypes
import ctypes.util
import math
import operator
import os

try:
    import numpy
except ImportError:  # also when sys.modules["numpy"] is None
    numpy = None

__all__ = ["EigcalError", "Calibration", "load", "library_paths", "HAVE_NUMPY"]

HAVE_NUMPY = numpy is not None

# ---- the C structs, field for field (include/eigcal/*.h, src/host/io/calib_io.h) ----

MAX_DEGREE = 13            # EIGCAL_MAX_DEGREE
CALIB_MAX_WARNINGS = 64    # EIGCAL_CALIB_MAX_WARNINGS
CALIB_WARNING_LEN = 512    # EIGCAL_CALIB_WARNING_LEN
CALIB_MAX_RTHETA = 400     # EIGCAL_CALIB_MAX_RTHETA
CALIB_MAX_BOW = 256        # EIGCAL_CALIB_MAX_BOW

OK, EINVAL, ENONFINITE, EDOMAIN = 0, -1, -2, -3
REMAP_FLOAT = 0
VIEW_KINDS = ("perspective", "cylindrical", "equirect")
VIEW_NAMES = ("front", "left", "right", "up", "down")


class Model(ctypes.Structure):
    """struct eigcal_model"""
    _fields_ = [("projection", ctypes.c_int), ("degree", ctypes.c_int),
                ("f0", ctypes.c_double), ("u0", ctypes.c_double), ("v0", ctypes.c_double),
                ("f", ctypes.c_double), ("a", ctypes.c_double * MAX_DEGREE)]


class CalibFit(ctypes.Structure):
    """struct eigcal_calib_fit"""
    _fields_ = [("constraints", ctypes.c_char * 16), ("degree", ctypes.c_int),
                ("iterations", ctypes.c_int), ("stop", ctypes.c_char * 32),
                ("weighting", ctypes.c_char * 32), ("gamma", ctypes.c_double * 3),
                ("cost", ctypes.c_double * 3), ("cost_initial", ctypes.c_double * 3),
                ("lines", ctypes.c_int), ("points", ctypes.c_int), ("groups", ctypes.c_int),
                ("ortho_pairs", ctypes.c_int), ("rejected_lines", ctypes.c_int),
                ("degenerate", ctypes.c_int), ("degenerate_reason", ctypes.c_char * 512),
                ("ortho", ctypes.c_char * 24), ("skew_deg", ctypes.c_double),
                ("skew_se_deg", ctypes.c_double)]


class CalibStd(ctypes.Structure):
    """struct eigcal_calib_std"""
    _fields_ = [("u0", ctypes.c_double), ("v0", ctypes.c_double), ("f", ctypes.c_double),
                ("a", ctypes.c_double * MAX_DEGREE)]


class CalibCoverage(ctypes.Structure):
    """struct eigcal_calib_coverage"""
    _fields_ = [("theta_min_deg", ctypes.c_double), ("theta_max_deg", ctypes.c_double),
                ("valid_theta_max_deg", ctypes.c_double), ("valid_r_max", ctypes.c_double)]


class CalibResiduals(ctypes.Structure):
    """struct eigcal_calib_residuals"""
    _fields_ = [("rms_px", ctypes.c_double), ("median_px", ctypes.c_double),
                ("max_px", ctypes.c_double), ("rms_rad", ctypes.c_double)]


class CalibConsistency(ctypes.Structure):
    """struct eigcal_calib_consistency"""
    _fields_ = [("sigma_px", ctypes.c_double), ("used", ctypes.c_int * 3),
                ("cost", ctypes.c_double * 3), ("dof", ctypes.c_double * 3),
                ("leverage", ctypes.c_double * 3), ("expected", ctypes.c_double * 3),
                ("ratio", ctypes.c_double * 3)]


class CalibResampled(ctypes.Structure):
    """struct eigcal_calib_resampled"""
    _fields_ = [("unit", ctypes.c_char * 16), ("n", ctypes.c_int), ("failed", ctypes.c_int)]


class CalibBow(ctypes.Structure):
    """struct eigcal_calib_bow"""
    _fields_ = [("position", ctypes.c_int), ("bow_px", ctypes.c_double),
                ("se_px", ctypes.c_double), ("rms_px", ctypes.c_double), ("z", ctypes.c_double)]


class Calib(ctypes.Structure):
    """struct eigcal_calib (about 50 kB)"""
    _fields_ = [("version", ctypes.c_int), ("width", ctypes.c_int), ("height", ctypes.c_int),
                ("model", Model),
                ("has_fit", ctypes.c_int), ("has_std", ctypes.c_int),
                ("has_coverage", ctypes.c_int), ("has_residuals", ctypes.c_int),
                ("fit", CalibFit), ("std", CalibStd), ("coverage", CalibCoverage),
                ("residuals", CalibResiduals),
                ("has_consistency", ctypes.c_int), ("has_std_resampled", ctypes.c_int),
                ("has_resampled", ctypes.c_int), ("consistency", CalibConsistency),
                ("std_resampled", CalibStd), ("resampled", CalibResampled),
                ("nbow", ctypes.c_int), ("bow", CalibBow * CALIB_MAX_BOW),
                ("n_r_theta", ctypes.c_int), ("r_theta_columns", ctypes.c_int),
                ("r_theta", (ctypes.c_double * 5) * CALIB_MAX_RTHETA),
                ("nwarnings", ctypes.c_int),
                ("warnings", (ctypes.c_char * CALIB_WARNING_LEN) * CALIB_MAX_WARNINGS),
                ("tool", ctypes.c_char * 64), ("input", ctypes.c_char * 4096)]


class View(ctypes.Structure):
    """struct eigcal_view"""
    _fields_ = [("kind", ctypes.c_int), ("width", ctypes.c_int), ("height", ctypes.c_int),
                ("focal", ctypes.c_double), ("cx", ctypes.c_double), ("cy", ctypes.c_double),
                ("R", ctypes.c_double * 9)]


class ViewBounds(ctypes.Structure):
    """struct eigcal_view_bounds"""
    _fields_ = [("width", ctypes.c_int), ("height", ctypes.c_int),
                ("theta_max", ctypes.c_double), ("theta_lens", ctypes.c_double),
                ("r_lens", ctypes.c_double)]


class RemapTable(ctypes.Structure):
    """struct eigcal_remap_table"""
    _fields_ = [("format", ctypes.c_int), ("width", ctypes.c_int), ("height", ctypes.c_int),
                ("mesh_log2", ctypes.c_int), ("frac_bits", ctypes.c_int),
                ("cols", ctypes.c_int), ("rows", ctypes.c_int),
                ("stride", ctypes.c_size_t), ("map_bytes", ctypes.c_size_t),
                ("frac_bytes", ctypes.c_size_t), ("mask_bytes", ctypes.c_size_t),
                ("src_width", ctypes.c_int), ("src_height", ctypes.c_int),
                ("map", ctypes.c_void_p), ("frac", ctypes.c_void_p), ("mask", ctypes.c_void_p),
                ("span_runs", ctypes.c_int), ("spans", ctypes.c_void_p)]


STRUCTS = {"eigcal_model": Model, "eigcal_calib_fit": CalibFit, "eigcal_calib_std": CalibStd,
           "eigcal_calib_coverage": CalibCoverage, "eigcal_calib_residuals": CalibResiduals,
           "eigcal_calib_consistency": CalibConsistency, "eigcal_calib_resampled": CalibResampled,
           "eigcal_calib_bow": CalibBow,
           "eigcal_calib": Calib, "eigcal_view": View, "eigcal_view_bounds": ViewBounds,
           "eigcal_remap_table": RemapTable}


class EigcalError(Exception):
    """A calibration file refused by the C reader, a library that cannot be found or loaded,
    or a bad argument to a view; str() is the message (for files the C reader's,
    "PATH: KEY ..." or "PATH:LINE:COLUMN: ...")."""


# ---- finding and loading the libraries ----

_CORE = ("libeigcal.so", "libeigcal.so.0")
_FILES = ("libeigcal-files.so", "libeigcal-files.so.0")
_libs = None


def _in_dir(d, names):
    for n in names:
        p = os.path.join(d, n)
        if os.path.isfile(p):
            return p
    return None


def library_paths():
    """(core, files): the paths of libeigcal.so and libeigcal-files.so that would be loaded,
    searched as the module docstring says. Raises EigcalError when they are not found."""
    env = os.environ.get("EIGCAL_LIB")
    if env:
        d = os.path.dirname(env) if os.path.isfile(env) else env
        core = env if os.path.isfile(env) else _in_dir(d, _CORE)
        files = _in_dir(d, _FILES)
        if core and files:
            return core, files
        raise EigcalError("EIGCAL_LIB=%s holds no libeigcal.so and libeigcal-files.so; point "
                          "it at the build/lib folder of an eigcal tree after running `make`"
                          % env)
    tree = os.path.join(os.path.dirname(os.path.abspath(__file__)), os.pardir, "build", "lib")
    tree = os.path.normpath(tree)
    core, files = _in_dir(tree, _CORE), _in_dir(tree, _FILES)
    if core and files:
        return core, files
    here = os.path.dirname(os.path.abspath(__file__))
    prefix_lib = os.path.normpath(os.path.join(here, os.pardir, os.pardir, os.pardir, "lib"))
    core, files = _in_dir(prefix_lib, _CORE), _in_dir(prefix_lib, _FILES)
    if core and files:
        return core, files
    core, files = ctypes.util.find_library("eigcal"), ctypes.util.find_library("eigcal-files")
    if core and files:
        return core, files
    raise EigcalError("cannot find libeigcal.so and libeigcal-files.so (looked in $EIGCAL_LIB, "
                      "%s and the system's library path); run `make` in the eigcal tree (it "
                      "builds build/lib/), `make install`, or set EIGCAL_LIB to the folder "
                      "holding them" % tree)


def _bind(lib, name, restype, *argtypes):
    fn = getattr(lib, name)
    fn.restype = restype
    fn.argtypes = list(argtypes)
    return fn


class _Libs(object):
    def __init__(self):
        core_path, files_path = library_paths()
        try:
            # the core first and global: the file library needs it by its soname
            core = ctypes.CDLL(core_path, mode=ctypes.RTLD_GLOBAL)
            files = ctypes.CDLL(files_path)
        except OSError as e:
            raise EigcalError("cannot load the eigcal libraries (%s, %s): %s; rebuild them "
                              "with `make`" % (core_path, files_path, e))
        self.paths = (core_path, files_path)
        I, D, P, V = ctypes.c_int, ctypes.c_double, ctypes.POINTER, ctypes.c_void_p
        S = ctypes.c_char_p
        self.calib_read = _bind(files, "eigcal_calib_read", I, S, P(Calib), S, ctypes.c_size_t)
        self.strerror = _bind(core, "eigcal_strerror", S, I)
        self.projection_name = _bind(core, "eigcal_projection_name", S, I)
        self.model_limits = _bind(core, "eigcal_model_limits", I, P(Model), P(D), P(D))
        # X, x, y as addresses (ints) so that numpy buffers are used in place
        self.project = _bind(core, "eigcal_model_project_bounded", I, P(Model), V, D, V, V)
        self.ray = _bind(core, "eigcal_model_ray", I, P(Model), D, D, V, V)
        self.view_kind_from_name = _bind(core, "eigcal_view_kind_from_name", I, S)
        self.view_dir_from_name = _bind(core, "eigcal_view_dir_from_name", I, S)
        self.view_init = _bind(core, "eigcal_view_init", I, P(View), I, I, I, D)
        self.view_focal_for_fov = _bind(core, "eigcal_view_focal_for_fov", D, I, I, D)
        self.view_rotate = _bind(core, "eigcal_view_rotate", I, P(View), D, D, D)
        self.view_set_direction = _bind(core, "eigcal_view_set_direction", I, P(View), I)
        self.view_bounds_init = _bind(core, "eigcal_view_bounds_init", I, P(ViewBounds),
                                      P(Model), I, I, D)
        self.view_source = _bind(core, "eigcal_view_source", I, P(Model), P(View),
                                 P(ViewBounds), D, D, P(D), P(D))
        self.remap_layout = _bind(core, "eigcal_remap_layout", I, P(RemapTable), I, I, I, I)
        self.remap_build = _bind(core, "eigcal_remap_build", I, P(RemapTable), P(Model),
                                 P(View), P(ViewBounds), V, V, V)


def _lib():
    global _libs
    if _libs is None:
        _libs = _Libs()
    return _libs


def _strerror(rc):
    return _lib().strerror(rc).decode()


def _text(b):
    return b.decode("utf-8", "replace")


# ---- the calibration ----

def load(path):
    """The calibration in the file at path (an eigcal-calibration JSON), read and checked by
    eigcal_calib_read. Raises EigcalError with the reader's message."""
    return Calibration(path)


class Calibration(object):
    """A calibration file's lens and image size. Attributes: path, width, height,
    projection (name), f0, u0, v0, f (px), a (coefficients a1..aK), degree, theta_max_deg and
    r_max (end of the valid branch: incidence angle, degrees, and its image radius, px),
    covered_theta_max_deg (the data's coverage, or None when the file has none), warnings
    (the file's), tool, and calib (the ctypes struct eigcal_calib itself)."""

    def __init__(self, path):
        lib = _lib()
        self.path = os.fspath(path)
        c = Calib()
        err = ctypes.create_string_buffer(1024)
        if lib.calib_read(os.fsencode(self.path), ctypes.byref(c), err, len(err)) != 0:
            raise EigcalError(_text(err.value))
        self.calib = c
        self.model = c.model
        m = c.model
        self.width, self.height = c.width, c.height
        self.projection = _text(lib.projection_name(m.projection))
        self.f0, self.u0, self.v0, self.f = m.f0, m.u0, m.v0, m.f
        self.degree = m.degree
        self.a = tuple(m.a[k] for k in range(m.degree))
        tmax, rmax = ctypes.c_double(), ctypes.c_double()
        rc = lib.model_limits(ctypes.byref(m), ctypes.byref(tmax), ctypes.byref(rmax))
        if rc != OK:
            raise EigcalError("%s: the lens model has no valid range (%s)"
                              % (self.path, _strerror(rc)))
        self.theta_max = tmax.value
        self.theta_max_deg = math.degrees(tmax.value)
        self.r_max = rmax.value
        cov = c.coverage.theta_max_deg
        self.covered_theta_max_deg = cov if c.has_coverage and math.isfinite(cov) else None
        self.warnings = [_text(c.warnings[i].value) for i in range(c.nwarnings)]
        self.tool = _text(c.tool)

    def __repr__(self):
        return ("<eigcal.Calibration %s: %dx%d %s f=%.3f u0=%.3f v0=%.3f a=%r, valid to "
                "%.2f deg>" % (self.path, self.width, self.height, self.projection, self.f,
                               self.u0, self.v0, list(self.a), self.theta_max_deg))

    # -- points --

    def project(self, rays, as_numpy=None):
        """Pixels (x, y) of rays (X, Y, Z) in the camera frame: shape (..., 3) -> (..., 2),
        NaN where a ray is beyond the valid branch, zero or non-finite. as_numpy=False
        returns tuples even when numpy is installed."""
        lib, m, rmax = _lib(), ctypes.byref(self.model), self.r_max
        if _use_numpy(as_numpy):
            X = numpy.ascontiguousarray(rays, dtype=numpy.float64)
            if X.ndim == 0 or X.shape[-1] != 3:
                raise ValueError("rays must have shape (..., 3), not %r" % (X.shape,))
            out = numpy.empty(X.shape[:-1] + (2,), dtype=numpy.float64)
            n = out.size // 2
            xa, oa = X.ctypes.data, out.ctypes.data
            fn = lib.project
            flat = out.reshape(-1)
            for i in range(n):
                o = oa + 16 * i
                if fn(m, xa + 24 * i, rmax, o, o + 8) != OK:
                    flat[2 * i] = flat[2 * i + 1] = math.nan
            return out
        pts, single = _points(rays, 3, "rays")
        X, x, y = (ctypes.c_double * 3)(), ctypes.c_double(), ctypes.c_double()
        xa, px, py = ctypes.addressof(X), ctypes.addressof(x), ctypes.addressof(y)
        res = []
        for p in pts:
            X[0], X[1], X[2] = p
            if lib.project(m, xa, rmax, px, py) == OK:
                res.append((x.value, y.value))
            else:
                res.append((math.nan, math.nan))
        return res[0] if single else res

    def unproject(self, pixels, as_numpy=None):
        """Unit rays (X, Y, Z) of pixels (x, y): shape (..., 2) -> (..., 3), NaN for a pixel
        farther from the principal point than r_max (the valid branch) or non-finite."""
        lib, m, rmax, u0, v0 = _lib(), ctypes.byref(self.model), self.r_max, self.u0, self.v0
        if _use_numpy(as_numpy):
            P = numpy.ascontiguousarray(pixels, dtype=numpy.float64)
            if P.ndim == 0 or P.shape[-1] != 2:
                raise ValueError("pixels must have shape (..., 2), not %r" % (P.shape,))
            out = numpy.empty(P.shape[:-1] + (3,), dtype=numpy.float64)
            flat = out.reshape(-1, 3)
            pts = P.reshape(-1, 2).tolist()
            oa, fn = out.ctypes.data, lib.ray
            for i, (x, y) in enumerate(pts):
                if not (math.hypot(x - u0, y - v0) <= rmax) \
                        or fn(m, x, y, oa + 24 * i, None) != OK:
                    flat[i] = math.nan
            return out
        pts, single = _points(pixels, 2, "pixels")
        ray = (ctypes.c_double * 3)()
        ra = ctypes.addressof(ray)
        res = []
        for x, y in pts:
            x, y = float(x), float(y)
            if math.hypot(x - u0, y - v0) <= rmax and lib.ray(m, x, y, ra, None) == OK:
                res.append((ray[0], ray[1], ray[2]))
            else:
                res.append((math.nan, math.nan, math.nan))
        return res[0] if single else res

    # -- views --

    def view(self, size=None, fov=None, focal=None, view=None, yaw=None, pitch=None,
             roll=None, kind="perspective"):
        """The ctypes struct eigcal_view that remap_maps uses (arguments as there)."""
        lib = _lib()
        k = lib.view_kind_from_name(kind.encode()) if isinstance(kind, str) else -1
        if k < 0:
            raise EigcalError("unknown view kind %r (known: %s)" % (kind, ", ".join(VIEW_KINDS)))
        try:
            w, h = (self.width, self.height) if size is None else map(operator.index, size)
        except (TypeError, ValueError):
            raise EigcalError("view size must be (width, height) integers, not %r" % (size,))
        if not (0 < w <= 32767 and 0 < h <= 32767):
            raise EigcalError("view size %dx%d out of range (1..32767)" % (w, h))
        if fov is not None and focal is not None:
            raise EigcalError("give fov or focal, not both")
        rotation = yaw is not None or pitch is not None or roll is not None
        if view is not None and rotation:
            raise EigcalError("give a named view or yaw/pitch/roll, not both")
        if focal is None:
            if fov is None:
                fov = 90.0 if k == 0 else 180.0
            focal = lib.view_focal_for_fov(k, w, float(fov))
            if not focal > 0.0:
                raise EigcalError("field of view %g degrees is out of range for a %s view "
                                  "(perspective: below 180, panoramas: up to 360)"
                                  % (fov, VIEW_KINDS[k]))
        v = View()
        rc = lib.view_init(ctypes.byref(v), k, w, h, float(focal))
        if rc == OK and rotation:
            rc = lib.view_rotate(ctypes.byref(v), float(yaw or 0.0), float(pitch or 0.0),
                                 float(roll or 0.0))
        elif rc == OK and view is not None:
            d = lib.view_dir_from_name(view.encode()) if isinstance(view, str) else -1
            if d < 0:
                raise EigcalError("unknown view %r (known: %s)" % (view, ", ".join(VIEW_NAMES)))
            rc = lib.view_set_direction(ctypes.byref(v), d)
        if rc != OK:
            raise EigcalError("bad view: %s" % _strerror(rc))
        return v

    def bounds(self, covered_only=False):
        """The ctypes struct eigcal_view_bounds for source images of the calibrated size."""
        covered = 0.0
        if covered_only:
            if self.covered_theta_max_deg is None:
                raise EigcalError("%s records no coverage (theta_max_deg); drop covered_only "
                                  "or recalibrate with eigcal-calibrate" % self.path)
            covered = math.radians(self.covered_theta_max_deg)
        b = ViewBounds()
        rc = _lib().view_bounds_init(ctypes.byref(b), ctypes.byref(self.model), self.width,
                                     self.height, covered)
        if rc != OK:
            raise EigcalError("%s: the lens model has no valid range (%s)"
                              % (self.path, _strerror(rc)))
        return b

    def remap_maps(self, size=None, fov=None, focal=None, view=None, yaw=None, pitch=None,
                   roll=None, kind="perspective", covered_only=False, as_numpy=None):
        """(map_x, map_y) for cv2.remap: the fisheye source point of every output pixel of
        the view, (-1, -1) where it is invalid (beyond the lens's valid branch or the
        coverage, or outside the source image). See the module docstring for the view
        arguments. float32 arrays of shape (height, width), or lists of rows without numpy."""
        lib = _lib()
        v = self.view(size, fov, focal, view, yaw, pitch, roll, kind)
        b = self.bounds(covered_only)
        t = RemapTable()
        rc = lib.remap_layout(ctypes.byref(t), REMAP_FLOAT, v.width, v.height, 0)
        if rc != OK:
            raise EigcalError("remap layout: %s" % _strerror(rc))
        n = v.width * v.height
        use_np = _use_numpy(as_numpy)
        if use_np:
            buf = numpy.empty((v.height, v.width, 2), dtype=numpy.float32)
            addr = buf.ctypes.data
        else:
            buf = (ctypes.c_float * (2 * n))()
            addr = ctypes.addressof(buf)
        if t.map_bytes != 8 * n:
            raise EigcalError("remap layout: %d bytes for %d pixels" % (t.map_bytes, n))
        rc = lib.remap_build(ctypes.byref(t), ctypes.byref(self.model), ctypes.byref(v),
                             ctypes.byref(b), addr, None, None)
        if rc != OK:
            raise EigcalError("remap build: %s" % _strerror(rc))
        if use_np:
            return numpy.ascontiguousarray(buf[:, :, 0]), numpy.ascontiguousarray(buf[:, :, 1])
        w = v.width
        flat = list(buf)
        mx = [flat[2 * w * y:2 * w * (y + 1):2] for y in range(v.height)]
        my = [flat[2 * w * y + 1:2 * w * (y + 1):2] for y in range(v.height)]
        return mx, my


def _use_numpy(flag):
    if flag is None:
        return numpy is not None
    if flag and numpy is None:
        raise EigcalError("as_numpy=True but numpy cannot be imported")
    return bool(flag)


def _points(obj, dim, what):
    """A list of dim-tuples of floats from one point or a sequence of points, and whether it
    was one point."""
    seq = list(obj)
    single = len(seq) == dim and all(isinstance(c, (int, float)) for c in seq)
    pts = [seq] if single else seq
    res = []
    for p in pts:
        q = tuple(float(c) for c in p)
        if len(q) != dim:
            raise ValueError("%s must be %d-tuples, got %r" % (what, dim, p))
        res.append(q)
    return res, single
