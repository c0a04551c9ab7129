/*
 * host/calib/export.h: a calibration in the models other tools use.
 *
 * OpenCV's fisheye model (cv::fisheye) and ROS's "equidistant" camera_info are the
 * Kannala-Brandt model with four coefficients:
 *
 *     theta_d = theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6 + k4 theta^8),
 *     r = fx theta_d                    (fy = fx, principal point (cx, cy) = (u0, v0)),
 *
 * theta in radians, r in px. eigcal_export_fit_kb fits (fx, k1..k4) to eigcal's r(theta)
 * (eigcal_model_radius) by linear least squares in r over theta samples spread evenly on
 * (0, theta_fit], theta_fit = min(90 deg, the covered theta, the lens limit), and measures
 * the error |r_KB - r_eigcal| (px) in the ranges 0-30, 30-60, 60-90 deg and beyond 90 deg
 * (up to the covered theta: the polynomial extrapolated, for information only).
 *
 * Where the model stops: OpenCV projects a ray through the pinhole plane (theta =
 * atan(|(x/z, y/z)|)) and undistorts to that plane, so no ray at or beyond 90 degrees can
 * be projected or undistorted, whatever the coefficients. A lens calibrated past 90 degrees
 * loses that part of its field of view in these formats.
 *
 *   struct eigcal_kb_fit fit;
 *   char *yaml, err[256];
 *   eigcal_export_fit_kb(&calib.model, covered_rad, &fit, err, sizeof err);
 *   eigcal_export_format(&calib, &fit, EIGCAL_EXPORT_OPENCV, NULL, &yaml, err, sizeof err);
 *   or eigcal_export_write("cam.yaml", &calib, &fit, EIGCAL_EXPORT_ROS, "front", err, sizeof err);
 *
 * Numbers are written with 17 significant digits, so they read back exactly. The fit report
 * (eigcal_export_report) is also written into the YAML as '#' comments.
 *
 * The formats that keep the field beyond 90 degrees (EIGCAL_EXPORT_OMNIDIR and after) are
 * fitted and written by host/calib/export_wide.h.
 */
#ifndef EIGCAL_HOST_EXPORT_H
#define EIGCAL_HOST_EXPORT_H

#include <stddef.h>
#include <stdio.h>
#include "eigcal/model.h"
#include "host/io/calib_io.h"

enum eigcal_export_format {
    EIGCAL_EXPORT_OPENCV = 0, /* OpenCV FileStorage YAML, cv::fisheye */
    EIGCAL_EXPORT_ROS = 1,    /* ROS camera_info YAML, distortion_model equidistant */
    /* models valid beyond 90 degrees (host/calib/export_wide.h) */
    EIGCAL_EXPORT_OMNIDIR = 2,     /* OpenCV FileStorage YAML for cv::omnidir (Mei) */
    EIGCAL_EXPORT_DS_KALIBR = 3,   /* Kalibr camchain YAML, camera_model ds */
    EIGCAL_EXPORT_DS_BASALT = 4,   /* Basalt calibration JSON, camera_type ds */
    EIGCAL_EXPORT_EUCM_KALIBR = 5, /* Kalibr camchain YAML, camera_model eucm */
    EIGCAL_EXPORT_EUCM_BASALT = 6, /* Basalt calibration JSON, camera_type eucm */
    EIGCAL_EXPORT_OCAMCALIB = 7,   /* OCamCalib calib_results.txt */
    EIGCAL_EXPORT_MRCAL = 8        /* mrcal .cameramodel, splined stereographic */
};

#define EIGCAL_KB_NRANGES 4      /* 0-30, 30-60, 60-90, beyond 90 degrees */
#define EIGCAL_KB_SAMPLES 2000   /* theta samples of the least-squares fit */
#define EIGCAL_KB_THETA_MAX_DEG 90.0 /* the model's own limit */

/* The fit error in one theta range. */
struct eigcal_kb_range {
    double lo_deg, hi_deg; /* the range as measured (hi cut to the covered theta) */
    double max_px, rms_px; /* |r_KB - r_eigcal| over it */
    int count;             /* samples (every 0.05 deg); 0: the range was not covered */
};

struct eigcal_kb_fit {
    double fx, fy, cx, cy;   /* px */
    double k[4];             /* k1..k4 */
    double theta_fit_deg;    /* the fit used theta in (0, theta_fit_deg] */
    double theta_covered_deg; /* the covered theta (or the lens limit without coverage) */
    double theta_monotone_deg; /* theta_d(theta) increases up to here (searched to 180) */
    double max_px, rms_px;   /* error over the fitted range */
    struct eigcal_kb_range range[EIGCAL_KB_NRANGES];
    double P[12];            /* the ROS file's projection matrix (row-major 3x4); all zero:
                              * [K | 0] (eigcal_export_ros_projection sets another) */
};

/* Kannala-Brandt r(theta) in px of a fit. */
double eigcal_kb_radius(const struct eigcal_kb_fit *fit, double theta);

/* Fit the Kannala-Brandt model to m (see the top). covered_rad is the theta the calibration
 * data reached (radians); <= 0 or NaN means unknown (the lens limit is used). Returns 0,
 * or -EINVAL (a bad model, NaN from the model or the fit), -ENODATA (a usable range below
 * 1 degree) or -ERANGE (a singular fit), with err filled ("the Kannala-Brandt fit failed
 * (REASON)"). */
int eigcal_export_fit_kb(const struct eigcal_model *m, double covered_rad,
                         struct eigcal_kb_fit *fit, char *err, size_t errlen);

/* The projection matrix P of the ROS file, for rectifying with R = identity
 * (cv::fisheye::initUndistortRectifyMap(K, D, I, P[:, :3], size)), into fit->P:
 * - balance in [0, 1] (view_fov_deg 0): what
 *   cv::fisheye::estimateNewCameraMatrixForUndistortRectify gives for the file's K and D, image size c->width x c->height, R = identity, new size the
 *   same and fov_scale 1: the midpoints of the four image edges (w/2, 0), (w, h/2), (w/2, h),
 *   (0, h/2) (w/2, h/2 in integers, as OpenCV) are undistorted by the Kannala-Brandt fit;
 *   f = balance fmin + (1 - balance) fmax over the four focal lengths that put each of them
 *   on its edge, and the centre keeps their centre of mass at the image centre. balance 0
 *   keeps only valid pixels on the axes' edges, 1 the whole edge midpoints in view;
 * - view_fov_deg in (0, 180) (balance ignored): f = (w / 2) / tan(fov / 2) (that horizontal
 *   field of view across the width, as eigcal-rectify --fov) and centre ((w-1)/2, (h-1)/2).
 * As OpenCV, theta_d = r / fx of a midpoint is clamped to pi/2 first (the scale then divides
 * by the clamped value): P is OpenCV's, but a clamped midpoint is not on its edge.
 * Returns 0; 1 when a midpoint was clamped (P is set, err holds a note to print as a
 * warning); -EINVAL with err filled for bad arguments, or a midpoint whose theta reaches 90
 * degrees (or the end of the fit's monotone part), which OpenCV cannot undistort (use a view
 * field of view then). */
int eigcal_export_ros_projection(const struct eigcal_calib *c, struct eigcal_kb_fit *fit,
                                 double balance, double view_fov_deg, char *err, size_t errlen);

/* The covered theta (radians) recorded in a calibration, or 0 when it has none. */
double eigcal_export_covered(const struct eigcal_calib *c);

/* Print the fit report to out, each line starting with prefix ("" or "# "). */
void eigcal_export_report(FILE *out, const struct eigcal_kb_fit *fit, const char *prefix);

/* K = [fx 0 cx; 0 fy cy; 0 0 1] and P = [K | 0] (row-major 3x3 and 3x4). */
void eigcal_export_pinhole(double fx, double fy, double cx, double cy, double K[9],
                           double P[12]);

/* A double with 17 significant digits that YAML readers take as a float (never an int), and
 * a list "[ a, b, ... ]\n" of n of them (the writers of host/calib share them). */
void eigcal_export_put_num(FILE *f, double v);
void eigcal_export_put_list(FILE *f, const double *v, int n);

/* The YAML text of the fit for calibration c in the format, malloc'ed into *text.
 * camera_name (ROS only; NULL: "eigcal") must be non-empty [A-Za-z0-9_-]. Returns 0, or
 * -EINVAL (bad arguments or fit) or -ENOMEM, with err filled. */
int eigcal_export_format(const struct eigcal_calib *c, const struct eigcal_kb_fit *fit,
                         int format, const char *camera_name, char **text, char *err,
                         size_t errlen);

/* The same written atomically to path. Returns 0, or a negative errno (those of
 * eigcal_export_format, the -errno of the write) with err filled; a failure leaves
 * no partial file. */
int eigcal_export_write(const char *path, const struct eigcal_calib *c,
                        const struct eigcal_kb_fit *fit, int format, const char *camera_name,
                        char *err, size_t errlen);

#endif
