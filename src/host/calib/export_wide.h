/*
 * host/calib/export_wide.h: a calibration in models that reach beyond 90 degrees.
 *
 * Each target model is FITTED to eigcal's model over the calibration's valid field: rays
 * with theta from 0 to theta_top = min(the covered theta of the calibration, the end of the
 * model's valid branch), all azimuths. The principal point stays eigcal's (u0, v0) and fx =
 * fy. The fit minimises the pixel distance between the target's projection and eigcal's
 * (eigcal_model_project) of those rays; the error is then measured every 0.05 deg in theta
 * at 24 azimuths and reported per theta band (0-60, 60-90, 90-100, 100-110, ... up to
 * theta_top), with theta_valid, the theta beyond which the export must not be used (the
 * smaller of theta_top and the target model's own limit).
 *
 *   kind                     projection of a unit ray (x, y, z), theta its angle off the axis
 *   EIGCAL_WIDE_OMNIDIR      Mei's unified model as cv::omnidir: m = (x, y) / (z + xi),
 *                            m_d = m (1 + k1 |m|^2 + k2 |m|^4) (p1 = p2 = 0),
 *                            pixel = fx m_d + (cx, cy)
 *   EIGCAL_WIDE_DS           double sphere (Usenko et al. 2018): d1 = |X|,
 *                            d2 = |(x, y, xi d1 + z)|, pixel = fx (x, y) / (alpha d2 +
 *                            (1 - alpha)(xi d1 + z)) + (cx, cy); valid for z > -w2 d1
 *   EIGCAL_WIDE_EUCM         extended unified (Khomutenko et al. 2016): d = sqrt(beta (x^2 +
 *                            y^2) + z^2), pixel = fx (x, y) / (alpha d + (1 - alpha) z) +
 *                            (cx, cy); valid for z > -w d
 *   EIGCAL_WIDE_OCAM         Scaramuzza's OCamCalib: the pixel at distance rho from the centre
 *                            sees the ray (rows, cols, ss(rho)) with ss a polynomial (ss1 = 0),
 *                            and world2cam's inverse polynomial rho(t), t = atan(z' / |xy|) in
 *                            OCamCalib's frame (x' = rows, y' = cols, z' = -z)
 *   EIGCAL_WIDE_MRCAL        mrcal's LENSMODEL_SPLINED_STEREOGRAPHIC_order=3: u = 2 (x, y) /
 *                            (|X| + z), pixel = (u + delta(u)) fx + (cx, cy), delta a cubic
 *                            B-spline surface on an Nx x Ny knot grid
 *
 * The parametric models (omnidir, ds, eucm) are fitted by Levenberg-Marquardt (a radial
 * problem, since the principal point is fixed and the models are rotationally symmetric);
 * OCamCalib's polynomials and mrcal's spline are linear in their coefficients and are fitted
 * by least squares, the degree (knot count) raised until the error is below
 * EIGCAL_WIDE_GOOD_PX or the limit is reached.
 *
 *   struct eigcal_wide_fit *w = malloc(sizeof *w);
 *   if (eigcal_export_fit_wide(&calib, EIGCAL_WIDE_DS, w, err, sizeof err) == 0)
 *       eigcal_export_wide_write("camchain.yaml", &calib, w, EIGCAL_EXPORT_DS_KALIBR, err, ...);
 */
#ifndef EIGCAL_HOST_EXPORT_WIDE_H
#define EIGCAL_HOST_EXPORT_WIDE_H

#include <stddef.h>
#include <stdio.h>
#include "eigcal/model.h"
#include "host/io/calib_io.h"

enum eigcal_wide_kind {
    EIGCAL_WIDE_OMNIDIR = 0,
    EIGCAL_WIDE_DS = 1,
    EIGCAL_WIDE_EUCM = 2,
    EIGCAL_WIDE_OCAM = 3,
    EIGCAL_WIDE_MRCAL = 4
};

#define EIGCAL_WIDE_MAX_BANDS 32   /* 0-60, 60-90, then 10-degree bands to 180 and more */
#define EIGCAL_WIDE_STEP_DEG 0.05  /* theta step of the error measurement */
#define EIGCAL_WIDE_AZIMUTHS 24    /* azimuths of the error measurement */
#define EIGCAL_WIDE_GOOD_PX 0.01   /* the linear fits stop growing below this max error */
#define EIGCAL_OCAM_MAX_POL 24     /* coefficients per polynomial (OCamCalib reads 64) */
#define EIGCAL_MRCAL_MAX_N 40      /* knots per axis */

/* The error in one theta band [lo_deg, hi_deg]. */
struct eigcal_wide_band {
    double lo_deg, hi_deg;
    double max_px, rms_px; /* pixel distance to eigcal's projection */
    int count;             /* rays measured */
};

struct eigcal_wide_fit {
    int kind;                 /* enum eigcal_wide_kind */
    int width, height;        /* image size, px */
    double cx, cy;            /* principal point: eigcal's u0, v0 */
    double fx;                /* fx = fy, px */
    double xi, alpha, beta;   /* omnidir: xi; ds: xi, alpha; eucm: alpha, beta */
    double k1, k2;            /* omnidir radial distortion (p1 = p2 = 0) */
    int n_ss, n_inv;          /* ocam: coefficients of ss (cam2world) and invpol (world2cam) */
    double ss[EIGCAL_OCAM_MAX_POL], inv[EIGCAL_OCAM_MAX_POL];
    double ocam_ss_max_px;    /* ocam: the error of cam2world (ss) as pixels, over the field */
    int nx, ny, fov_x_deg;    /* mrcal: knot grid and its field of view across x */
    double ctrl[2 * EIGCAL_MRCAL_MAX_N * EIGCAL_MRCAL_MAX_N]; /* mrcal: control points, the
                               * order of mrcal's intrinsics after fx fy cx cy */
    double theta_top_deg;     /* the fitted field: min(covered, eigcal's valid branch) */
    int top_from_coverage;    /* 1: theta_top is the calibration's covered theta */
    double theta_model_deg;   /* where the target model stops being valid (searched to 180) */
    double theta_valid_deg;   /* min(theta_top, theta_model): invalid beyond */
    double max_px, rms_px;    /* over the whole field up to theta_valid */
    double theta_accurate_deg; /* the error stays below 0.1 px for every theta up to here */
    int nbands;
    struct eigcal_wide_band band[EIGCAL_WIDE_MAX_BANDS];
};

/* Refuse models no lens has: not finite, f or f0 outside [diagonal / 1000, 1000 diagonal],
 * a principal point more than one image size outside the image, no image size. Returns 0,
 * or -EINVAL with err naming the value and the limit. */
int eigcal_export_check_model(const struct eigcal_calib *c, char *err, size_t errlen);

/* Fit the target model `kind` to calibration c (see the top). Returns 0, or -EINVAL
 * (bad model, no usable field, the fit failed), -EDOM (no valid branch) or -ENOMEM, with err
 * filled. */
int eigcal_export_fit_wide(const struct eigcal_calib *c, int kind, struct eigcal_wide_fit *w,
                           char *err, size_t errlen);

/* The target's projection of direction X (any length > 0) as the client computes it.
 * Returns 0, -EDOM outside the model's domain, or -EINVAL (a NULL argument, a non-finite
 * result). */
int eigcal_wide_project(const struct eigcal_wide_fit *w, const double X[3], double *x,
                        double *y);

/* Name of a kind ("omnidir", "ds", "eucm", "ocamcalib", "mrcal"). */
const char *eigcal_wide_kind_name(int kind);

/* Print the fit report, each line starting with prefix. */
void eigcal_wide_report(FILE *out, const struct eigcal_wide_fit *w, const char *prefix);

/* The file text for format (EIGCAL_EXPORT_OMNIDIR ... EIGCAL_EXPORT_MRCAL of export.h, which
 * must match w->kind), malloc'ed into *text; and the same written atomically to path.
 * Return 0, or -EINVAL, -ENOMEM or the -errno of the write, with err filled (no partial
 * file). */
int eigcal_export_wide_format(const struct eigcal_calib *c, const struct eigcal_wide_fit *w,
                              int format, char **text, char *err, size_t errlen);
int eigcal_export_wide_write(const char *path, const struct eigcal_calib *c,
                             const struct eigcal_wide_fit *w, int format, char *err,
                             size_t errlen);

/* The kind a file format needs (-1 for the Kannala-Brandt formats). */
int eigcal_export_format_kind(int format);

#endif
