/*
 * host/calib/validate.h: check a calibration on data it never saw (eigcal-validate), and
 * measure how far two calibrations of one camera differ (eigcal-compare). Computation only:
 * the functions fill structs and print nothing (host/calib/validate_report.h writes them).
 *
 * Straightness (eigcal_validate_lines). For each line of a lines set, the rays m_a of its
 * points through the model, their moment matrix M = sum m_a m_a^T, and the plane through
 * the lens centre whose normal n is the eigenvector of M's smallest eigenvalue (the great
 * circle of best fit, eigcal/eig3.h). Each ray's closest point of that great circle,
 * p = (m - (n . m) n) / |...|, is projected back with the model; the pixel distance from
 * the measured point to it is the point's straightness residual. A straight scene line
 * seen through the right lens gives residuals of the size of the point noise: for isotropic
 * noise of sigma px per coordinate, the RMS over N points of L lines is about
 * sigma sqrt((N - 2 L) / N) (two degrees of freedom per great circle). A wrong lens bends
 * the lines and the residuals grow, most at large theta.
 *
 * The residuals are aggregated per line, per camera position (the "position=P" attribute
 * of the line's group; -1 for lines with none), per theta band of the points' incidence
 * (0-30, 30-60, 60-90, then 90-100, 100-110, ... 170-180 degrees) and overall, as RMS and
 * max px.
 *
 * Angles. For each parallel group of at least 2 valid lines, the common vanishing direction
 * l (the smallest eigenvector of sum n_k n_k^T over its lines' normals) and, for each line,
 * the angle of its plane to l: asin |n_k . l| (0 for lines truly parallel in the scene).
 * For each orthogonal pair of such groups, the angle between their directions and its error
 * from 90 degrees.
 *
 * Compare (eigcal_compare_models). On a grid over the image (every `step` px, pixel centres
 * from 0), each grid point valid in A (inside A's monotone branch and theta limit) is
 * unprojected with A and projected with B; the pixel distance between the two is the
 * difference there, counted when the ray is also inside B's valid range and B's image point
 * lies in the image. The same with A and B swapped (the symmetric pass). Both passes are
 * aggregated per theta band (of the ray) and overall. Also: the principal points'
 * difference and r_B(theta) - r_A(theta) sampled up to the largest theta compared (near
 * the end of a branch r(theta) runs away, so a range the image does not reach would
 * dominate a plot with differences no pixel shows).
 *
 *   struct eigcal_validate_result v;
 *   char err[512];
 *   if (eigcal_validate_lines(&calib.model, &ls, &v, err, sizeof err) != 0) { error }
 *   printf("%.3f px RMS\n", v.overall.rms_px);
 *   eigcal_validate_result_free(&v);
 *
 *   struct eigcal_compare_options o = eigcal_compare_options_default();
 *   struct eigcal_compare_result c;
 *   if (eigcal_compare_models(&a.model, &b.model, a.width, a.height, &o, &c, err, sizeof err))
 *       ...
 *   eigcal_compare_result_free(&c);
 *
 * Functions returning int (but the verdict-like values documented as such) give 0, or a
 * negative errno (host/util/errors.h: -EINVAL for an invalid model, no lines or no shared
 * field, -ENOMEM) with a message in err (errlen bytes; err may be NULL). On failure the result holds nothing to free.
 */
#ifndef EIGCAL_HOST_VALIDATE_H
#define EIGCAL_HOST_VALIDATE_H

#include <stddef.h>
#include "eigcal/model.h"
#include "host/io/lines_io.h"

/* Theta bands: 0-30, 30-60, 60-90, then ten degrees each to 180. */
#define EIGCAL_VALIDATE_NBANDS 12

/* The band of an incidence angle theta (degrees; 0..180, clamped), 0..NBANDS-1. */
int eigcal_validate_band_of(double theta_deg);
/* The band's range in degrees [lo, hi). */
void eigcal_validate_band_range(int band, double *lo_deg, double *hi_deg);

/* Residuals of a set of points: count, RMS and max (0 and 0 when n is 0). */
struct eigcal_validate_stat {
    long npoints;
    int nlines;      /* lines with at least one point in it (for bands: lines touching it) */
    double rms_px, max_px;
};

struct eigcal_validate_line {
    int group;          /* group index of the lineset, or -1 */
    int position;       /* its "position=" attribute, or -1 */
    int valid;          /* 1: at least 3 points inside the model's valid field, a plane */
    int npoints;        /* points used */
    int noutside;       /* points beyond the model's valid branch (not used) */
    double rms_px, max_px;
    double theta_min_deg, theta_max_deg, theta_mean_deg; /* incidence of the points used */
    double normal[3];   /* unit normal of the great circle of best fit */
};

struct eigcal_validate_position {
    int position;                 /* -1: lines without a position */
    struct eigcal_validate_stat s;
};

struct eigcal_validate_group {
    int group;          /* group index of the lineset */
    int id;             /* the file's group ID */
    int position;       /* or -1 */
    int nlines;         /* valid lines in it */
    int valid;          /* 1: at least 2 valid lines, a direction */
    double direction[3];
    double rms_deg, max_deg; /* angles of the lines' planes to the direction */
};

struct eigcal_validate_pair {
    int a, b;           /* group indices */
    int valid;          /* 1: both groups have a direction */
    double angle_deg;   /* between the directions, 0..90 */
    double error_deg;   /* |90 - angle| */
};

struct eigcal_validate_result {
    int nlines;                          /* = the lineset's */
    struct eigcal_validate_line *lines;  /* nlines, owned */
    int lines_valid;
    long points_outside;                 /* points beyond the valid branch, all lines */
    int npositions;
    struct eigcal_validate_position *positions; /* ascending position, -1 first; owned */
    struct eigcal_validate_stat bands[EIGCAL_VALIDATE_NBANDS];
    struct eigcal_validate_stat overall;
    int ngroups;
    struct eigcal_validate_group *groups; /* ngroups, owned */
    int groups_valid;
    double parallel_rms_deg, parallel_max_deg; /* over the lines of valid groups */
    int npairs;
    struct eigcal_validate_pair *pairs;  /* npairs, owned */
    int pairs_valid;
    double ortho_rms_deg, ortho_max_deg; /* over valid pairs */
};

/* Validate model m on the lines of ls (see above). Errors: an invalid model, no line with
 * 3 points inside the model's valid field, no memory. Lines partly or wholly outside the
 * field are kept with valid = 0 or fewer points (counted in points_outside). */
int eigcal_validate_lines(const struct eigcal_model *m, const struct eigcal_lineset *ls,
                          struct eigcal_validate_result *res, char *err, size_t errlen);

/* Release the arrays and zero the result. NULL is fine. */
void eigcal_validate_result_free(struct eigcal_validate_result *res);

/* ---- Comparing two models ---- */

#define EIGCAL_COMPARE_CURVE 361 /* samples of the r(theta) difference, at most */

struct eigcal_compare_options {
    int step;            /* grid spacing, px (0: automatic, about 160 samples across) */
    double theta_max_deg; /* compare only rays up to this incidence (<= 0: no limit) */
};
struct eigcal_compare_options eigcal_compare_options_default(void);

struct eigcal_compare_stat {
    long n;
    double rms_px, max_px;
};

struct eigcal_compare_result {
    int width, height;
    double du0, dv0, dpp;        /* B minus A principal point, and its length, px */
    double theta_max_deg;        /* the largest theta of a sample compared (the common valid
                                    field within the image): the r(theta) curve ends there */
    double theta_limit_a_deg, theta_limit_b_deg; /* each model's valid range */
    struct eigcal_compare_stat ab, ba; /* the two passes */
    struct eigcal_compare_stat bands[EIGCAL_VALIDATE_NBANDS]; /* both passes */
    struct eigcal_compare_stat overall;                       /* both passes */
    double max_x, max_y;         /* grid point of the largest A->B difference */
    long grid_points;            /* grid points of one pass */
    long outside;                /* grid points outside the common field, both passes */
    int ncurve;                  /* r(theta) samples: theta_deg, r_a, r_b, r_b - r_a */
    double curve[EIGCAL_COMPARE_CURVE][4];
    int map_w, map_h, map_step;  /* the A->B difference on the grid, row-major, */
    float *map;                  /* NaN outside the common field; owned */
};

/* Compare a and b on a width x height image (see above). Errors: an invalid model or
 * options, no grid point in the common field, no memory. */
int eigcal_compare_models(const struct eigcal_model *a, const struct eigcal_model *b, int width,
                          int height, const struct eigcal_compare_options *o,
                          struct eigcal_compare_result *res, char *err, size_t errlen);

/* Release the map and zero the result. NULL is fine. */
void eigcal_compare_result_free(struct eigcal_compare_result *res);

#endif
