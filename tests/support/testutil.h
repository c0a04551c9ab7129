/* Shared helpers for the CMocka suites: known lenses, line sets and error measures. */
#ifndef EIGCAL_TESTUTIL_H
#define EIGCAL_TESTUTIL_H

#include "eigcal/model.h"
#include "eigcal/lm.h"
#include "host/io/lines_io.h"
#include "host/io/calib_io.h"
#include "host/synth/synthlines.h"

/* The three lenses of the acceptance checks, on a w x h image:
 * 0: stereographic with odd deviations (a1, a2 nonzero), 640x480;
 * 1: equidistant 190 degrees, 640x480;
 * 2: equisolid 200 degrees, principal point 20 px off centre, 1024x1024. */
struct tu_lens {
    const char *name;
    struct eigcal_model model;
    int width, height;
    double fov_deg; /* the image circle: data end at fov/2 from the axis */
};
void tu_lens(int which, struct tu_lens *out);

/* Exact (noise = 0) or noisy projected stripe lines, 10 positions x 4 angles. */
int tu_lines(const struct tu_lens *lens, double noise, unsigned long seed, struct eigcal_lineset *ls);

/* What most cases start from: a lens of tu_lens, its lines (free them with
 * eigcal_lineset_free(&d.ls)) and their view. */
struct tu_data {
    struct tu_lens lens;
    struct eigcal_lineset ls;
    struct eigcal_lines L;
};

/* tu_lens(which) and tu_lines(noise, seed) into d, d->L the view of d->ls. Returns what
 * tu_lines returns (0 on success; d->ls holds nothing otherwise). */
int tu_data_make(struct tu_data *d, int which, double noise, unsigned long seed);

/* The options tu_lines uses: eigcal_synthlines_defaults for the lens's image with noise (px),
 * seed and theta_keep_deg half the lens's field; change more before tu_synth. */
struct eigcal_synthlines_options tu_synth_options(const struct tu_lens *lens, double noise,
                                                  unsigned long seed);

/* eigcal_synthlines_make of lens with o into ls. Returns 0, or -1 with the message on
 * stderr. */
int tu_synth(const struct tu_lens *lens, const struct eigcal_synthlines_options *o,
             struct eigcal_lineset *ls);

/* tu_lines of tu_lens(0) (into *lens) with target defects: a common skew of the orthogonal
 * pairs (deg) and a bow of the stripes at one position (px; position -1: none). */
int tu_defect_lines(double noise, unsigned long seed, double skew_deg, int bow_position,
                    double bow, struct tu_lens *lens, struct eigcal_lineset *ls);

/* Max |r_est(theta) - r_true(theta)| over theta in [0, theta_max_deg]. */
double tu_rtheta_error(const struct eigcal_model *est, const struct eigcal_model *truth,
                       double theta_max_deg);

/* Calibrate from the automatic guess: projection of the fit, degree K, default options but
 * for `use`. Returns the status of eigcal_calibrate; *out holds the result. */
int tu_calibrate(const struct eigcal_lineset *ls, int projection, int degree, unsigned use,
                 struct eigcal_model *out, struct eigcal_lm_report *rep);
/* The same, leaving the statistical weights of the final fit in lw (nlines) and ow
 * (northo) for a weighted view. */
int tu_calibrate_weights(const struct eigcal_lineset *ls, int projection, int degree, unsigned use,
                         struct eigcal_model *out, struct eigcal_lm_report *rep, double *lw, double *ow);

/* The largest distance of the n points (px[i], py[i]) from their total-least-squares line
 * (through the centroid, along the larger eigenvector of the scatter); 0 for n < 2. */
double tu_tls_max_offset(const double *px, const double *py, int n);

/* A calibration of a 1280x800 camera (f0 300, principal point (641.5, 398.25)): the base
 * projection and f, deviations a[0..degree). Returns EIGCAL_OK or the model's error. */
int tu_calib_1280(struct eigcal_calib *c, int projection, double f, const double *a, int degree);

/* A stereographic lens with two deviation terms: eigcal_model_init(m, stereographic, f0, u0,
 * v0, f), degree 2, a = (a1, a2). Returns EIGCAL_OK or the model's error. */
int tu_stereo2(struct eigcal_model *m, double f0, double u0, double v0, double f, double a1,
               double a2);

/* A malloc'ed workspace (free it) of the eigcal_cost_work_doubles(nparams, L->nlines)
 * doubles that eigcal_cost_eval needs, its size in *n; NULL when malloc fails. */
double *tu_cost_work(int nparams, const struct eigcal_lines *L, size_t *n);

/* A malloc'ed array of n doubles (at least one; free it); aborts the test program when
 * malloc fails, so it never returns NULL. */
double *tu_doubles(int n);

#endif
