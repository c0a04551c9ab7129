/*
 * host/synth/synthlines.h: exact projections of straight scene lines through a known lens, for
 * tests, benchmarks and example data. A planar "screen" is placed at several positions
 * around the camera; each shows stripe families at the given angles (each family a
 * parallel group, families 90 degrees apart orthogonal pairs), and every stripe edge is
 * sampled and projected with eigcal_model_project. Optional Gaussian noise on every point.
 */
#ifndef EIGCAL_HOST_SYNTHLINES_H
#define EIGCAL_HOST_SYNTHLINES_H

#include "eigcal/model.h"
#include "host/io/lines_io.h"

struct eigcal_synthlines_options {
    int width, height;      /* image size */
    int positions;          /* screen positions (default 10) */
    int nangles;            /* stripe angles per position (default 4: 0, 45, 90, 135) */
    double angles[8];       /* degrees */
    int lines_per_family;   /* stripe edges per family (default 9) */
    double screen_half_deg; /* half angle the screen subtends from the camera (default 32) */
    double theta_center_max_deg; /* farthest screen centre from the axis (default: lens limit - 20, at most 85) */
    double spacing;         /* approximate point spacing along a line, px (default 4) */
    double noise;           /* Gaussian sigma on x and y, px (default 0) */
    double theta_keep_deg;  /* drop points beyond this incidence (default: 0.98 of the lens limit) */
    unsigned long seed;     /* PRNG seed for noise and placement jitter */
    const double *centers;  /* NULL (default): the placement below; else 2 x positions
                               degrees, (theta, azimuth) of each screen centre (azimuth 0
                               toward +x, 90 toward +y: right and down in the image) */
    /* Target defects, for the diagnostics' tests (both 0 by default: a perfect target). */
    double skew_deg;        /* families at nominal angles in [90, 180) are drawn this much
                               further round (the pairs then meet at 90 + skew_deg degrees) */
    int bow_position;       /* the position whose lines bow (-1: none, the default) */
    double bow;             /* their bow: each scene line's middle is displaced by this (in
                               units of the screen distance) within the screen, towards the
                               family's +90 degree side, as a parabola vanishing at its ends */
};
struct eigcal_synthlines_options eigcal_synthlines_defaults(int width, int height);

/* Fill ls (initialised here; free with eigcal_lineset_free) with the projected lines.
 * Returns 0, or -EINVAL (or -ENOMEM) with err filled (invalid lens, no line survived). */
int eigcal_synthlines_make(const struct eigcal_model *lens, const struct eigcal_synthlines_options *o,
                           struct eigcal_lineset *ls, char *err, size_t errlen);

/* A small seeded PRNG (xorshift64*) and a standard normal deviate, shared by test code. */
double eigcal_rand_uniform(unsigned long long *state);
double eigcal_rand_normal(unsigned long long *state);

#endif
