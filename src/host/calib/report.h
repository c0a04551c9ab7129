/*
 * host/calib/report.h: the calibration report of eigcal-calibrate --report DIR: three plots drawn
 * with cairo and a text summary with concrete advice on what data to add.
 *
 * Files written in DIR (created if missing; its parent must exist), each atomically (a
 * temporary name in DIR, then rename), so a failure leaves no partial file:
 *
 *   rtheta.png     r(theta) of every degree given (theta in degrees from 0 to the valid limit
 *                  of the final model, r in px), the final model thicker with its +-2 sigma
 *                  band from the covariance, the theta range the data cover shaded (the
 *                  paper's Fig. 7). 1000 x 700 px.
 *   coverage.png   every line point as the incident direction of the final model on a polar
 *                  plot (radius = theta, angle = azimuth, image orientation: x right, y down),
 *                  coloured by parallel group, rings every 15 degrees, the image outline, and
 *                  the empty azimuth sectors shaded. 860 x 940 px.
 *   residuals.png  the image frame scaled to fit 1000 x 1000 px with every line coloured by its
 *                  RMS residual (colour bar in px; the scale is clipped at 3x the 90th
 *                  percentile when one line would wash it out), the principal point, the image
 *                  centre and the theta = 90 degree circle. Size: with s = min(1000 / width,
 *                  1000 / height), ceil(200 + s width) x max(420, ceil(130 + s height)),
 *                  e.g. 1200 x 880 for 640 x 480.
 *   report.txt     fit summary, parameters with standard deviations, residual statistics,
 *                  coverage (theta range, points per 15 x 30 degree theta x azimuth cell),
 *                  r(theta) table with 2 std, warnings and advice (the caller's, then advice
 *                  derived here from the data: theta coverage, empty azimuth sectors and
 *                  cells, few positions, groups or orthogonal pairs, lines with large
 *                  residuals, a high RMS, a fit that did not converge).
 *
 * The fit's degree is in.model.degree. Residuals in px are those the tool prints: sqrt(w)
 * |n . m| with w the pixel weight of eigcal_model_ray_weight and n the normal of the
 * pixel-weighted plane fit of the line's rays.
 *
 *   struct eigcal_report_input in = eigcal_report_input_default();
 *   in.model = final_model;
 *   in.lines = L;                      (eigcal_lineset_view)
 *   in.width = ls.width; in.height = ls.height;
 *   in.cov = have_cov ? cov : NULL;
 *   in.line_rms_px = lr;               (or NULL: computed here)
 *   ...fit summary fields...
 *   char err[512];
 *   if (eigcal_report_write("out/report", &in, err, sizeof err) != 0)
 *       fprintf(stderr, "eigcal-calibrate: error: %s\n", err);
 *
 * Host only (cairo, stdio).
 */
#ifndef EIGCAL_HOST_REPORT_H
#define EIGCAL_HOST_REPORT_H

#include <stddef.h>
#include "eigcal/cost.h"
#include "eigcal/model.h"

struct eigcal_report_input {
    /* ---- the result ---- */
    struct eigcal_model model;   /* the final model (required) */
    /* Models of the degree ladder for the r(theta) plot (e.g. K = 1..final), nmodels
     * entries; NULL or 0: only the final model is drawn. An entry with the final model's
     * degree is drawn as the final curve (the model above is used for it). */
    const struct eigcal_model *models;
    int nmodels;
    /* Covariance of (u0, v0, f, a1..aK), P x P row-major with P = model.degree + 3, or NULL
     * (no band, no std unless std is given). */
    const double *cov;
    /* Standard deviations of the P parameters, or NULL: taken from the diagonal of cov. */
    const double *std;
    /* Resampled (jackknife) standard deviations of the P parameters, or NULL (NaN: unknown). */
    const double *std_resampled;
    /* r(theta) rows of 5 doubles (theta_deg ascending, r_px, analytic std, resampled std,
     * extrapolated 1/0; NaN: unknown), n_rtheta rows, and band[n_rtheta], the std the band
     * and the table use (the larger, grown past the covered theta: eigcal_diag_band); NULL:
     * the band comes from cov. */
    const double *rtheta;
    const double *band;
    int n_rtheta;
    int disagree;                /* 1: analytic and resampled differ by more than 2x */

    /* ---- the data ---- */
    struct eigcal_lines lines;   /* the lines of the final fit (required, nlines >= 1) */
    const double *line_rms_px;   /* per-line RMS residual, px (nlines), or NULL: computed */
    int width, height;           /* image size, px (required, > 0) */
    /* Incidence range covered by the data, degrees (eigcal_diagnose); theta_max_deg <= 0:
     * computed from the lines through the final model. */
    double theta_min_deg, theta_max_deg;
    int npositions;              /* camera positions of the session, 0: unknown */

    /* ---- the fit summary (printed as given) ---- */
    int iterations;              /* total LM iterations, < 0: unknown */
    const char *stop;            /* stop reason ("converged", ...), or NULL */
    const char *constraints;     /* "c", "cp", "cpo", ..., or NULL */
    const char *input;           /* input name for the title, or NULL */
    double j[3];                 /* final J1, J2, J3; negative: not used */
    /* Point residual statistics, px; negative: computed from the lines here. */
    double rms_px, median_px, max_px;

    /* ---- messages ---- */
    const char *const *warnings; /* nwarnings strings (may be NULL when 0) */
    int nwarnings;
    const char *const *advice;   /* the caller's advice, nadvice strings, listed first */
    int nadvice;
};

/* Everything empty or unknown: models, cov, std, line_rms_px, warnings, advice NULL;
 * j, rms_px, median_px, max_px, iterations, theta_max_deg -1; the model of degree 0. */
struct eigcal_report_input eigcal_report_input_default(void);

/* Write the four files above into dir. Returns 0, or a negative errno with err (errlen
 * bytes, may be NULL) naming the file or folder and the cause: -EINVAL (an invalid model,
 * size or line set, "invalid model: ..."), -EDOM (a model without a valid branch), -ENOTDIR,
 * -ENOMEM ("report/rtheta.png: cairo: out of memory"), the -errno of mkdir or of the write
 * ("cannot create folder x/y: Permission denied"). Files written before a failure stay (each
 * is whole). */
int eigcal_report_write(const char *dir, const struct eigcal_report_input *in, char *err,
                        size_t errlen);

#endif
