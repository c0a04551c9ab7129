/*
 * host/capture/coverage.h: how well the line points found so far cover the image circle, and
 * where to put the screen next (eigcal-capture's feedback after each position).
 *
 *   struct eigcal_capture_coverage cov;
 *   eigcal_capture_coverage_count(&lineset, 180.0, &cov);
 *   if (cov.next_ring >= 0)
 *       printf("toward the %s, about %g degrees off the axis\n",
 *              eigcal_capture_sector_name(cov.next_sector), cov.next_theta);
 *
 * The angles are those of a nominal lens (the calibration is not known yet): a guide only.
 */
#ifndef EIGCAL_HOST_COVERAGE_H
#define EIGCAL_HOST_COVERAGE_H

#include <stddef.h>
#include "eigcal/model.h"
#include "host/io/lines_io.h"

/* The coverage cells: rings of 15 degrees of nominal theta, sectors of 45 degrees. */
#define EIGCAL_CAPTURE_RINGS 7
#define EIGCAL_CAPTURE_SECTORS 8

/* Line points per cell of the image circle, with theta from a nominal equidistant lens
 * centred in the image whose shorter side spans fov degrees (0 right, 90 down in azimuth). */
struct eigcal_capture_coverage {
    int position;        /* after this position */
    int nlines, positions;
    long npoints;
    double fov;
    long count[EIGCAL_CAPTURE_RINGS][EIGCAL_CAPTURE_SECTORS];
    int inside[EIGCAL_CAPTURE_RINGS][EIGCAL_CAPTURE_SECTORS]; /* 1: partly in the frame */
    int next_ring, next_sector; /* the emptiest cell whose centre is in the frame (inner
                                   first); -1: none */
    double next_theta;   /* degrees off the axis of its centre ring */
    struct eigcal_capture_advice *advice; /* the fit's advice (may be NULL: none) */
};

/* Where to put the screen next, ranked by what it adds to the fit (eigcal_capture_advise). */
struct eigcal_capture_advice {
    double theta, azimuth;  /* the screen centre's direction, degrees (azimuth as sectors) */
    int sector;             /* of azimuth; -1 for the axis (theta 0) */
    double x, y;            /* where the screen centre appears with the current fit, px */
    double now_px, next_px; /* the expected image-position error over 0..theta_eval now and
                               after that position (RMS over theta, px; from the covariance) */
    double theta_eval;      /* degrees: the scored range's end (90, or less for a narrower lens) */
    double screen_half;     /* degrees: the screen's half angle the candidates were drawn with */
    int candidates;         /* directions scored (all inside the image and the lens's field) */
};

/* The cell of image point (x, y) of a width x height frame: ring, sector, theta (degrees). */
void eigcal_capture_cell(int width, int height, double fov, double x, double y, double *theta,
                         int *ring, int *sector);

/* Count the points of ls into cov (fov as above) and choose the next cell. */
void eigcal_capture_coverage_count(const struct eigcal_lineset *ls, double fov,
                                   struct eigcal_capture_coverage *cov);

/* Rank the next screen position by the expected reduction of the fit's uncertainty. ls is
 * fitted (eigcal_pipeline_run without the jackknife); each candidate direction (theta every
 * 15 degrees, 8 azimuths) whose screen centre the fit projects inside the image, at most
 * fov/2 and inside the model's valid field, gets the stripe lines a screen of the size the
 * positions so far showed would add there (host/synth/synthlines.h through the fit), and
 * the covariance of the fit on ls plus those lines (eigcal_pipeline_uncertainty, its
 * residual variance kept at the current fit's). The score is the expected RMS image-position
 * error of a ray over theta 0..theta_eval, averaged over azimuth: sqrt(mean over theta of
 * var u0 + var v0 + var r(theta)) px. The lowest score wins. Returns 0, or -ENOMEM or
 * -EINVAL (no fit or covariance yet, e.g. after the first position: then advise by cells)
 * with err filled. */
int eigcal_capture_advise(const struct eigcal_lineset *ls, double fov,
                          struct eigcal_capture_advice *adv, char *err, size_t errlen);

/* Image-position variance sqrt(var u0 + var v0 + var r(theta)) averaged over theta in
 * [0, theta_eval] (degrees, 2.5 degree steps) of model m with covariance cov (P x P). NaN
 * when r(theta) has no std somewhere. */
double eigcal_capture_position_std(const struct eigcal_model *m, const double *cov,
                                   double theta_eval);

/* "right", "lower right", "bottom", ... for sector 0..7. */
const char *eigcal_capture_sector_name(int sector);

/* Write the coverage picture: cells shaded by their count, the points in red. */
int eigcal_capture_coverage_png(const char *path, const struct eigcal_lineset *ls,
                                const struct eigcal_capture_coverage *cov, char *err,
                                size_t errlen);

#endif
