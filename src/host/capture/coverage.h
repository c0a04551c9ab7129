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
    int next_ring, next_sector; /* the emptiest cell in the frame (inner first); -1: none */
    double next_theta;   /* degrees off the axis of its centre ring */
};

/* The cell of image point (x, y) of a width x height frame: ring, sector, theta (degrees). */
void eigcal_capture_cell(int width, int height, double fov, double x, double y, double *theta,
                         int *ring, int *sector);

/* Count the points of ls into cov (fov as above) and choose the next cell. */
void eigcal_capture_coverage_count(const struct eigcal_lineset *ls, double fov,
                                   struct eigcal_capture_coverage *cov);

/* "right", "lower right", "bottom", ... for sector 0..7. */
const char *eigcal_capture_sector_name(int sector);

/* Write the coverage picture: cells shaded by their count, the points in red. */
int eigcal_capture_coverage_png(const char *path, const struct eigcal_lineset *ls,
                                const struct eigcal_capture_coverage *cov, char *err,
                                size_t errlen);

#endif
