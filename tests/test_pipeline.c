/* Tests of host/calib/pipeline: the calibration policy (base, degree, rejection, weights and
 * uncertainty, refusals) and the shared pixel residual. */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <setjmp.h>
#include <cmocka.h>

#include "assert_near.h"
#include "tmpdir.h"

#include "eigcal/lm.h"
#include "host/calib/pipeline.h"
#include "host/calib/residuals.h"
#include "host/io/lines_io.h"
#include "host/synth/synthlines.h"
#include "testutil.h"


/* Lines of tu_lens(which) with Gaussian noise (px). */
static void lens_lines(int which, double noise, struct tu_lens *lens, struct eigcal_lineset *ls)
{
    tu_lens(which, lens);
    assert_int_equal(tu_lines(lens, noise, 7, ls), 0);
}

/* What most cases work on: a lens, its lines, the options (set to the defaults first) and
 * the result. */
struct pcase {
    struct tu_lens lens;
    struct eigcal_lineset ls;
    struct eigcal_pipeline_options o;
    struct eigcal_pipeline_result r;
};

/* The common fit: tu_lens 0 with 0.3 px noise, stereographic base at the given degree. */
static void stereo_fit(struct pcase *pc, int degree)
{
    pc->o = eigcal_pipeline_options_default();
    lens_lines(0, 0.3, &pc->lens, &pc->ls);
    pc->o.projection = EIGCAL_PROJ_STEREOGRAPHIC;
    pc->o.degree = degree;
    assert_int_equal(eigcal_pipeline_run(&pc->ls, &pc->o, &pc->r), 0);
}

/* Whether r holds a warning of this code. */
static int has_warning(const struct eigcal_pipeline_result *r, int code)
{
    int i;
    for (i = 0; i < r->nwarnings; i++)
        if (r->warnings[i].code == code) return 1;
    return 0;
}

struct counts {
    int iterations, messages;
};
static void count_iter(void *user, const struct eigcal_lm_iter *it)
{
    (void)it;
    ((struct counts *)user)->iterations++;
}
static void count_message(void *user, int level, const char *text)
{
    (void)level;
    assert_true(strlen(text) > 0);
    ((struct counts *)user)->messages++;
}

/* Exact lines through the true lens have no residual; a point moved off its line shows up
 * in its line's RMS, and a point off the model's branch makes the line NaN. */
static void test_residuals_exact_and_marked(void **state)
{
    struct tu_lens lens;
    struct eigcal_lineset ls;
    struct eigcal_lines L;
    double *lr, *pt, save;
    int k, i0;
    (void)state;
    lens_lines(0, 0.0, &lens, &ls);
    L = eigcal_lineset_view(&ls);
    lr = tu_doubles(ls.nlines);
    pt = tu_doubles(ls.npoints);
    assert_int_equal(eigcal_line_residuals(&lens.model, &L, lr, pt), 0);
    for (k = 0; k < ls.nlines; k++) assert_true(lr[k] < 1e-6);
    /* move the middle point of line 3 by 2 px across the line (the line is short enough to
     * be near straight there): its residual is about 2 px, spread by the refit plane */
    i0 = ls.line_start[3] + (ls.line_start[4] - ls.line_start[3]) / 2;
    {
        double dx = ls.xy[2 * i0 + 2] - ls.xy[2 * i0 - 2], dy = ls.xy[2 * i0 + 3] - ls.xy[2 * i0 - 1];
        double n = hypot(dx, dy);
        ls.xy[2 * i0] += 2.0 * -dy / n;
        ls.xy[2 * i0 + 1] += 2.0 * dx / n;
    }
    assert_int_equal(eigcal_line_residuals(&lens.model, &L, lr, NULL), 0);
    assert_true(lr[3] > 0.1 && lr[3] < 2.0);
    assert_true(lr[2] < 1e-6);
    /* a point far outside the image circle of a lens whose branch ends: NaN, counted */
    save = ls.xy[2 * ls.line_start[5]];
    ls.xy[2 * ls.line_start[5]] = 1e9;
    assert_int_equal(eigcal_line_residuals(&lens.model, &L, lr, pt), 1);
    assert_true(isnan(lr[5]));
    assert_true(isnan(pt[ls.line_start[5]]));
    ls.xy[2 * ls.line_start[5]] = save;
    free(lr);
    free(pt);
    eigcal_lineset_free(&ls);
}

/* An equidistant lens picks the equidistant base, an equisolid one the equisolid base, and
 * the result is close to the truth. */
static void test_base_choice_known_base(void **state)
{
    static const int which[2] = {1, 2};
    static const int want[2] = {EIGCAL_PROJ_EQUIDISTANT, EIGCAL_PROJ_EQUISOLID};
    int c;
    (void)state;
    for (c = 0; c < 2; c++) {
        struct tu_lens lens;
        struct eigcal_lineset ls;
        struct eigcal_pipeline_options o = eigcal_pipeline_options_default();
        struct eigcal_pipeline_result r;
        lens_lines(which[c], 0.1, &lens, &ls);
        o.degree = 2;
        assert_int_equal(eigcal_pipeline_run(&ls, &o, &r), 0);
        assert_int_equal(r.failure, EIGCAL_PIPELINE_OK);
        assert_int_equal(r.projection, want[c]);
        assert_int_equal(r.model.projection, want[c]);
        /* the winning base has the smallest K = 2 residual of the three */
        assert_true(r.base_residual[want[c] == EIGCAL_PROJ_EQUIDISTANT ? 1 : 2] <= r.base_residual[0]);
        assert_true(tu_rtheta_error(&r.model, &lens.model, 0.5 * lens.fov_deg - 2.0) < 0.5);
        eigcal_pipeline_result_free(&r);
        eigcal_lineset_free(&ls);
    }
}

/* The automatic degree: a lens of degree 0 on its own base needs no terms (K = 1, the
 * smallest tried), the stereographic lens with three odd terms needs at least 3; both stop
 * the search early and keep every successful fit of the ladder. */
static void test_degree_choice(void **state)
{
    struct pcase pc;
    struct counts n = {0, 0};
    (void)state;
    pc.o = eigcal_pipeline_options_default();
    lens_lines(1, 0.3, &pc.lens, &pc.ls);
    pc.o.projection = EIGCAL_PROJ_EQUIDISTANT;
    pc.o.progress = count_iter;
    pc.o.message = count_message;
    pc.o.user = &n;
    assert_int_equal(eigcal_pipeline_run(&pc.ls, &pc.o, &pc.r), 0);
    assert_true(pc.r.degree_chosen);
    assert_int_equal(pc.r.model.degree, 1);
    assert_true(pc.r.nladder >= 3 && pc.r.nladder < 8); /* stopped two degrees after no gain */
    assert_true(isnan(pc.r.degree_residual[pc.r.nladder + 1]));
    assert_true(n.iterations > 0 && n.messages > 0);
    assert_true(tu_rtheta_error(&pc.r.model, &pc.lens.model, 90.0) < 0.3);
    eigcal_pipeline_result_free(&pc.r);
    eigcal_lineset_free(&pc.ls);

    lens_lines(0, 0.3, &pc.lens, &pc.ls);
    pc.o = eigcal_pipeline_options_default();
    pc.o.projection = EIGCAL_PROJ_STEREOGRAPHIC;
    assert_int_equal(eigcal_pipeline_run(&pc.ls, &pc.o, &pc.r), 0);
    assert_true(pc.r.model.degree >= 3);
    assert_true(pc.r.degree_residual[3] < 0.95 * pc.r.degree_residual[1]);
    assert_true(tu_rtheta_error(&pc.r.model, &pc.lens.model, 90.0) < 0.3);
    eigcal_pipeline_result_free(&pc.r);
    eigcal_lineset_free(&pc.ls);
}

/* A line whose points zig-zag by +-1.5 px (a mis-linked chain) is rejected (warned, dropped from the result's lines) and the
 * refit is as good as a fit without it; --no-reject keeps it. */
static void test_reject_outlier_line_and_refit(void **state)
{
    struct pcase pc;
    struct eigcal_pipeline_result keep;
    int i, i0, i1, bad = 17;
    (void)state;
    pc.o = eigcal_pipeline_options_default();
    lens_lines(0, 0.2, &pc.lens, &pc.ls);
    i0 = pc.ls.line_start[bad];
    i1 = pc.ls.line_start[bad + 1];
    {
        double dx = pc.ls.xy[2 * (i1 - 1)] - pc.ls.xy[2 * i0], dy = pc.ls.xy[2 * (i1 - 1) + 1] - pc.ls.xy[2 * i0 + 1];
        double n = hypot(dx, dy);
        for (i = i0; i < i1; i++) {
            pc.ls.xy[2 * i] += ((i % 2) ? 1.5 : -1.5) * -dy / n;
            pc.ls.xy[2 * i + 1] += ((i % 2) ? 1.5 : -1.5) * dx / n;
        }
    }
    pc.o.projection = EIGCAL_PROJ_STEREOGRAPHIC;
    pc.o.degree = 3;
    pc.o.fov_deg = 190.0;
    assert_int_equal(eigcal_pipeline_run(&pc.ls, &pc.o, &pc.r), 0);
    assert_int_equal(pc.r.rejected_lines, 1);
    assert_int_equal(pc.r.lines.nlines, pc.ls.nlines - 1);
    assert_int_equal(pc.r.lines.npoints, pc.ls.npoints - (i1 - i0));
    assert_true(has_warning(&pc.r, EIGCAL_PIPELINE_W_REJECTED));
    assert_non_null(strstr(pc.r.warnings[0].text, "line 17 "));
    assert_true(pc.r.max_px < 1.0);

    pc.o.reject = 0;
    assert_int_equal(eigcal_pipeline_run(&pc.ls, &pc.o, &keep), 0);
    assert_int_equal(keep.rejected_lines, -1);
    assert_int_equal(keep.lines.nlines, pc.ls.nlines);
    assert_false(has_warning(&keep, EIGCAL_PIPELINE_W_REJECTED));
    assert_true(keep.max_px > 1.2);
    assert_true(keep.line_rms[bad] > 4.0 * keep.median_px);
    /* the refit is not worse than the fit that kept the bent line */
    assert_true(tu_rtheta_error(&pc.r.model, &pc.lens.model, 90.0) <=
                tu_rtheta_error(&keep.model, &pc.lens.model, 90.0) + 0.02);
    eigcal_pipeline_result_free(&pc.r);
    eigcal_pipeline_result_free(&keep);
    eigcal_lineset_free(&pc.ls);
}

/* The uncertainty comes from the fit result and its own weights: recomputing it from
 * r.fit gives r.std and the r_theta column; the weights are the statistical ones (and
 * matter: the unweighted view gives another answer); with the paper's weighting there are
 * none. The calibration sections carry the same numbers. */
static void test_uncertainty_from_fit(void **state)
{
    struct pcase pc;
    struct eigcal_pipeline_fit bare;
    static struct eigcal_calib cal;
    double cov[EIGCAL_MAX_PARAMS * EIGCAL_MAX_PARAMS], sd[EIGCAL_MAX_PARAMS], rs;
    int k, P;
    (void)state;
    stereo_fit(&pc, 3);
    P = pc.r.model.degree + 3;
    assert_true(pc.r.has_cov);
    assert_non_null(pc.r.fit.line_weight);
    assert_non_null(pc.r.fit.ortho_weight);
    assert_int_equal(eigcal_pipeline_uncertainty(&pc.r.lines, &pc.r.fit, &pc.o, cov, sd), 0);
    for (k = 0; k < P; k++) {
        assert_near(sd[k], pc.r.std[k], 1e-12 * fabs(pc.r.std[k]));
        assert_true(sd[k] > 0.0);
    }
    for (k = 0; k < pc.r.n_r_theta; k += 10) {
        assert_int_equal(eigcal_radius_std(&pc.r.model, pc.r.cov,
                                           pc.r.r_theta[k][0] * EIGCAL_PI / 180.0, &rs), EIGCAL_OK);
        assert_near(pc.r.r_theta[k][2], rs, 1e-12 + 1e-12 * rs);
    }
    /* the noise was 0.3 px: the fit's f is within a few of its stated deviations */
    assert_true(fabs(pc.r.model.f - pc.lens.model.f) < 5.0 * pc.r.std[2] + 0.05);
    bare = pc.r.fit;
    bare.line_weight = bare.ortho_weight = NULL;
    k = eigcal_pipeline_uncertainty(&pc.r.lines, &bare, &pc.o, cov, sd);
    assert_true(k != 0 || fabs(sd[2] - pc.r.std[2]) > 1e-6 * pc.r.std[2]);

    /* a refit of the result on its own lines stays there and brings its own weights */
    {
        struct eigcal_pipeline_fit again;
        assert_int_equal(eigcal_pipeline_refit(&pc.r.lines, &pc.r.model, pc.r.model.degree, &pc.o, &again), 0);
        assert_near(again.model.f, pc.r.model.f, 1e-3);
        assert_near(again.model.u0, pc.r.model.u0, 1e-3);
        assert_non_null(again.line_weight);
        eigcal_pipeline_fit_free(&again);
    }

    eigcal_pipeline_calib(&pc.r, &pc.o, &cal);
    assert_true(cal.has_std && cal.has_fit && cal.has_coverage && cal.has_residuals);
    assert_near(cal.std.f, pc.r.std[2], 0.0);
    assert_int_equal(cal.n_r_theta, pc.r.n_r_theta);
    assert_string_equal(cal.fit.constraints, "cpo");
    assert_string_equal(cal.fit.weighting, "statistical+pixel-j1");
    assert_int_equal(cal.fit.rejected_lines, pc.r.rejected_lines);
    assert_int_equal(cal.nwarnings, pc.r.nwarnings);
    eigcal_pipeline_result_free(&pc.r);

    pc.o.weighting = EIGCAL_WEIGHT_INITIAL;
    pc.o.degree = 2;
    assert_int_equal(eigcal_pipeline_run(&pc.ls, &pc.o, &pc.r), 0);
    assert_null(pc.r.fit.line_weight);
    assert_true(pc.r.has_cov);
    eigcal_pipeline_result_free(&pc.r);
    eigcal_lineset_free(&pc.ls);
}

/* Error returns: too few lines, options out of range, a fit that cannot converge, a
 * missing input; each with a failure code and a message, and the result freeable. */
static void test_errors(void **state)
{
    struct tu_lens lens;
    struct eigcal_lineset ls, two;
    struct eigcal_pipeline_options o = eigcal_pipeline_options_default();
    struct eigcal_pipeline_result r;
    char err[512];
    (void)state;
    lens_lines(0, 0.3, &lens, &ls);

    eigcal_lineset_init(&two, 640, 480);
    assert_true(eigcal_lineset_add_line(&two, -1, ls.line_start[1], ls.xy) >= 0);
    assert_true(eigcal_lineset_add_line(&two, -1, ls.line_start[2] - ls.line_start[1], ls.xy + 2 * ls.line_start[1]) >= 0);
    assert_int_equal(eigcal_pipeline_run(&two, &o, &r), -EINVAL);
    assert_int_equal(r.failure, EIGCAL_PIPELINE_EINVAL);
    assert_non_null(strstr(r.error, "only 2 lines"));
    eigcal_pipeline_result_free(&r);
    eigcal_lineset_free(&two);

    o.degree = EIGCAL_MAX_DEGREE + 1;
    assert_int_equal(eigcal_pipeline_run(&ls, &o, &r), -EINVAL);
    assert_int_equal(r.failure, EIGCAL_PIPELINE_EINVAL);
    assert_non_null(strstr(r.error, "out of range (degree"));
    eigcal_pipeline_result_free(&r);

    o = eigcal_pipeline_options_default();
    o.projection = EIGCAL_PROJ_STEREOGRAPHIC;
    o.degree = 3;
    o.max_iter = 1;
    assert_int_equal(eigcal_pipeline_run(&ls, &o, &r), -EINVAL);
    assert_int_equal(r.failure, EIGCAL_PIPELINE_EFIT);
    assert_non_null(strstr(r.error, "--max-iter"));
    eigcal_pipeline_result_free(&r);

    err[0] = '\0';
    assert_int_equal(eigcal_pipeline_load("/nonexistent/eigcal.lines", &o, &two, err, sizeof err), -ENOENT);
    assert_non_null(strstr(err, "/nonexistent/eigcal.lines"));
    eigcal_lineset_free(&two);
    eigcal_lineset_free(&ls);
}

/* The real checkerboard lines (tests/data/fisheye1.lines). */
static void fisheye1(struct eigcal_lineset *ls)
{
    char path[512], err[512];
    tu_data_path(path, sizeof path, "fisheye1.lines");
    if (eigcal_lineset_read(path, ls, err, sizeof err) != 0) fail_msg("%s", err);
    assert_true(eigcal_lineset_prune_groups(ls, 2) >= 0);
}

/* A line of 4 identical points (and one spanning 0.05 px) has no extent: refused before
 * any fit, naming the line. */
static void test_refuse_line_without_extent(void **state)
{
    struct pcase pc;
    const double same[8] = {100.25, 200.5, 100.25, 200.5, 100.25, 200.5, 100.25, 200.5};
    const double tiny[8] = {300.0, 100.0, 300.02, 100.02, 300.03, 100.03, 300.035, 100.035};
    (void)state;
    pc.o = eigcal_pipeline_options_default();
    lens_lines(0, 0.3, &pc.lens, &pc.ls);
    assert_true(eigcal_lineset_add_line(&pc.ls, -1, 4, same) >= 0);
    assert_int_equal(eigcal_pipeline_run(&pc.ls, &pc.o, &pc.r), -EINVAL);
    assert_int_equal(pc.r.failure, EIGCAL_PIPELINE_ENOEXTENT);
    assert_non_null(strstr(pc.r.error, "no extent"));
    assert_non_null(strstr(pc.r.error, "4 points"));
    eigcal_pipeline_result_free(&pc.r);
    eigcal_lineset_free(&pc.ls);

    lens_lines(0, 0.3, &pc.lens, &pc.ls);
    assert_true(eigcal_lineset_add_line(&pc.ls, -1, 4, tiny) >= 0);
    pc.o.allow_degenerate = 1; /* input errors are never allowed */
    assert_int_equal(eigcal_pipeline_run(&pc.ls, &pc.o, &pc.r), -EINVAL);
    assert_int_equal(pc.r.failure, EIGCAL_PIPELINE_ENOEXTENT);
    eigcal_pipeline_result_free(&pc.r);
    eigcal_lineset_free(&pc.ls);
}

/* On real checkerboard lines: collinearity alone runs f away (3276 px for about 335),
 * collinearity and parallelism leave the normal matrix singular, the perspective base puts
 * every point at the end of its branch; each is refused with its reason, and cpo is not. */
static void test_refuse_undetermined_real_lines(void **state)
{
    /* the constraints or the base (0, -1: the default), the degeneracy and its message */
    static const struct {
        unsigned use;
        int projection, flag;
        const char *why;
    } bad[3] = {
        {EIGCAL_USE_COLLINEAR, -1, EIGCAL_PIPELINE_D_RUNAWAY, "ran away"},
        {EIGCAL_USE_COLLINEAR | EIGCAL_USE_PARALLEL, -1, EIGCAL_PIPELINE_D_SINGULAR,
         "do not determine every parameter"},
        {0, EIGCAL_PROJ_PERSPECTIVE, EIGCAL_PIPELINE_D_BRANCH, "no valid branch"},
    };
    int k;
    struct eigcal_lineset ls;
    struct eigcal_pipeline_options o;
    struct eigcal_pipeline_result r;
    (void)state;
    fisheye1(&ls);
    for (k = 0; k < 3; k++) {
        o = eigcal_pipeline_options_default();
        if (bad[k].use) o.use = bad[k].use;
        if (bad[k].projection >= 0) o.projection = bad[k].projection;
        assert_int_equal(eigcal_pipeline_run(&ls, &o, &r), -EINVAL);
        assert_int_equal(r.failure, EIGCAL_PIPELINE_EDEGENERATE);
        assert_true(r.degeneracy & bad[k].flag);
        assert_non_null(strstr(r.error, bad[k].why));
        eigcal_pipeline_result_free(&r);
    }

    o = eigcal_pipeline_options_default();
    assert_int_equal(eigcal_pipeline_run(&ls, &o, &r), 0);
    assert_int_equal(r.degeneracy, 0);
    assert_true(r.stretch_std < EIGCAL_PIPELINE_MAX_STRETCH_STD);
    assert_true(r.has_cov);
    eigcal_pipeline_result_free(&r);
    eigcal_lineset_free(&ls);
}

/* The stretch of section 7.4 alone: the demo lens seen from 4 positions, collinearity and
 * parallelism at K = 4 reach f = 410 for 150 (within four times the start, and the normal
 * matrix is regular), but the data fix k = tan(theta') / tan(theta) only to +-0.007: refused
 * as STRETCH only. With orthogonality the same lines calibrate. */
static void test_refuse_stretch_without_ortho(void **state)
{
    struct eigcal_model lens;
    struct eigcal_lineset ls;
    struct eigcal_synthlines_options so = eigcal_synthlines_defaults(640, 480);
    struct eigcal_pipeline_options o = eigcal_pipeline_options_default();
    struct eigcal_pipeline_result r;
    char err[256];
    (void)state;
    assert_int_equal(tu_stereo2(&lens, 150.0, 321.3, 238.2, 150.0, -0.01, 0.002), EIGCAL_OK);
    so.noise = 0.1;
    so.seed = 3;
    so.positions = 4;
    assert_int_equal(eigcal_synthlines_make(&lens, &so, &ls, err, sizeof err), 0);
    o.use = EIGCAL_USE_COLLINEAR | EIGCAL_USE_PARALLEL;
    o.degree = 4;
    o.projection = EIGCAL_PROJ_STEREOGRAPHIC;
    o.have_center = 1;
    o.center[0] = 319.5;
    o.center[1] = 239.5;
    o.max_iter = 300;
    assert_int_equal(eigcal_pipeline_run(&ls, &o, &r), -EINVAL);
    assert_int_equal(r.failure, EIGCAL_PIPELINE_EDEGENERATE);
    assert_int_equal(r.degeneracy, EIGCAL_PIPELINE_D_STRETCH);
    assert_true(r.fit.model.f > 300.0); /* the drift it caught */
    assert_true(r.stretch_std > EIGCAL_PIPELINE_MAX_STRETCH_STD);
    assert_non_null(strstr(r.error, "stretch tan(theta') = k tan(theta)"));
    eigcal_pipeline_result_free(&r);

    o.use = EIGCAL_USE_COLLINEAR | EIGCAL_USE_PARALLEL | EIGCAL_USE_ORTHO;
    assert_int_equal(eigcal_pipeline_run(&ls, &o, &r), 0);
    assert_int_equal(r.degeneracy, 0);
    assert_true(r.stretch_std < 0.1 * EIGCAL_PIPELINE_MAX_STRETCH_STD);
    assert_true(tu_rtheta_error(&r.model, &lens, 90.0) < 0.1);
    eigcal_pipeline_result_free(&r);
    eigcal_lineset_free(&ls);
}

/* allow_degenerate keeps the singular cp fit, marked: degenerate with its reason in the
 * result, the warnings and the calibration's fit section; the unknown deviations are NaN
 * (null in the file), never 0. */
static void test_allow_degenerate_marks_and_nulls(void **state)
{
    struct eigcal_lineset ls;
    struct eigcal_pipeline_options o = eigcal_pipeline_options_default();
    struct eigcal_pipeline_result r;
    static struct eigcal_calib cal, back;
    char *text = NULL, err[512];
    int k;
    (void)state;
    fisheye1(&ls);
    o.use = EIGCAL_USE_COLLINEAR | EIGCAL_USE_PARALLEL;
    o.allow_degenerate = 1;
    assert_int_equal(eigcal_pipeline_run(&ls, &o, &r), 0);
    assert_true(r.degenerate);
    assert_true(r.degeneracy & EIGCAL_PIPELINE_D_SINGULAR);
    assert_false(r.has_cov);
    assert_true(has_warning(&r, EIGCAL_PIPELINE_W_DEGENERATE));
    assert_true(has_warning(&r, EIGCAL_PIPELINE_W_SINGULAR));
    for (k = 0; k < r.model.degree + 3; k++) assert_true(isnan(r.std[k]));
    assert_true(r.n_r_theta > 10);
    for (k = 0; k < r.n_r_theta; k++) assert_true(isnan(r.r_theta[k][2]));

    eigcal_pipeline_calib(&r, &o, &cal);
    assert_true(cal.fit.degenerate);
    assert_non_null(strstr(cal.fit.degenerate_reason, "do not determine"));
    assert_int_equal(eigcal_calib_format(&cal, &text, err, sizeof err), 0);
    assert_non_null(strstr(text, "\"degenerate\": true"));
    assert_non_null(strstr(text, "\"f\": null"));
    assert_null(strstr(text, ", 0.0]")); /* no r_theta std of 0 */
    assert_int_equal(eigcal_calib_parse(text, strlen(text), "mem", &back, err, sizeof err), 0);
    assert_true(back.fit.degenerate);
    assert_true(back.has_std && isnan(back.std.f));
    assert_true(isnan(back.r_theta[5][2]));
    free(text);
    eigcal_pipeline_result_free(&r);
    eigcal_lineset_free(&ls);
}

/* Outputs are checked before any work: a folder where the file goes, a missing folder, a
 * file where the report folder goes, the same name for both. */
static void test_check_outputs(void **state)
{
    char dir[512], p[600], q[600], err[512];
    FILE *f;
    (void)state;
    tu_make_tmpdir(dir, sizeof dir, "pipeline");
    snprintf(p, sizeof p, "%s/c.json", dir);
    snprintf(q, sizeof q, "%s/report", dir);
    assert_int_equal(eigcal_pipeline_check_outputs(p, q, err, sizeof err), 0);
    assert_int_equal(eigcal_pipeline_check_outputs(dir, NULL, err, sizeof err), -EISDIR);
    assert_non_null(strstr(err, "a folder"));
    snprintf(p, sizeof p, "%s/missing/c.json", dir);
    assert_int_equal(eigcal_pipeline_check_outputs(p, NULL, err, sizeof err), -ENOENT);
    assert_non_null(strstr(err, "missing"));
    snprintf(p, sizeof p, "%s/afile", dir);
    f = fopen(p, "w");
    assert_non_null(f);
    fclose(f);
    snprintf(q, sizeof q, "%s/c.json", dir);
    assert_int_equal(eigcal_pipeline_check_outputs(q, p, err, sizeof err), -ENOTDIR);
    assert_non_null(strstr(err, "not a folder"));
    assert_int_equal(eigcal_pipeline_check_outputs(q, q, err, sizeof err), -EINVAL);
    snprintf(q, sizeof q, "%s/afile/sub", dir);
    assert_int_equal(eigcal_pipeline_check_outputs(NULL, q, err, sizeof err), -ENOTDIR);
    unlink(p);
    tu_remove_tmpdir(dir);
}

/* A report that fails while being written leaves no calibration file either. */
static void test_write_all_or_nothing(void **state)
{
    struct pcase pc;
    static struct eigcal_calib cal;
    char dir[512], p[600], q[600], err[4400];
    FILE *f;
    (void)state;
    stereo_fit(&pc, 2);
    eigcal_pipeline_calib(&pc.r, &pc.o, &cal);
    tu_make_tmpdir(dir, sizeof dir, "pipeline");
    snprintf(p, sizeof p, "%s/afile", dir);
    f = fopen(p, "w");
    assert_non_null(f);
    fclose(f);
    snprintf(p, sizeof p, "%s/c.json", dir);
    snprintf(q, sizeof q, "%s/afile/report", dir);
    assert_int_equal(eigcal_pipeline_write(p, &cal, q, &pc.r, &pc.o, NULL, err, sizeof err), -ENOTDIR);
    assert_non_null(strstr(err, "the report could not be written"));
    assert_int_equal(tu_count_entries(dir), 1); /* only afile: no c.json, no temporary */
    snprintf(q, sizeof q, "%s/report", dir);
    assert_int_equal(eigcal_pipeline_write(p, &cal, q, &pc.r, &pc.o, NULL, err, sizeof err), 0);
    assert_int_equal(tu_count_entries(dir), 3);
    assert_int_equal(tu_count_entries(q), 4);
    tu_remove_tmpdir(q);
    tu_remove_tmpdir(dir);
    eigcal_pipeline_result_free(&pc.r);
    eigcal_lineset_free(&pc.ls);
}

/* ---- the diagnostics wired into the pipeline (issue 9 section 2) ---- */

/* Rendered lines of tu_lens(0) with noise and the given target defects. */
static void defect_lines(double noise, double skew_deg, int bow_position, double bow, struct tu_lens *lens,
                         struct eigcal_lineset *ls)
{
    assert_int_equal(tu_defect_lines(noise, 12, skew_deg, bow_position, bow, lens, ls), 0);
}

static int warning_has(const struct eigcal_pipeline_result *r, int code, const char *text)
{
    int i;
    for (i = 0; i < r->nwarnings; i++)
        if (r->warnings[i].code == code && strstr(r->warnings[i].text, text)) return 1;
    return 0;
}

/* Clean data: every cost consistent, the plain fit kept, the jackknife run over positions
 * with std_resampled >= 0, the rows flagged extrapolated exactly outside the covered theta,
 * the band the larger std and growing past the data; the JSON carries it all and reads
 * back. */
static void test_diagnostics_clean(void **state)
{
    struct pcase pc;
    static struct eigcal_calib c, back;
    char err[512], *text;
    int k, last_in = -1;
    (void)state;
    pc.o = eigcal_pipeline_options_default();
    defect_lines(0.05, 0.0, -1, 0.0, &pc.lens, &pc.ls);
    pc.o.degree = 3;
    pc.o.projection = pc.lens.model.projection;
    assert_int_equal(eigcal_pipeline_run(&pc.ls, &pc.o, &pc.r), 0);
    assert_true(pc.r.has_consistency);
    for (k = 0; k < 3; k++) {
        assert_true(pc.r.consistency.used[k]);
        assert_true(pc.r.consistency.ratio[k] > 0.3 && pc.r.consistency.ratio[k] < EIGCAL_DIAG_RATIO_WARN);
    }
    assert_int_equal(pc.r.ortho_method, EIGCAL_ORTHO_PLAIN);
    assert_true(pc.r.model.u0 == pc.r.plain_model.u0 && pc.r.model.f == pc.r.plain_model.f);
    assert_false(has_warning(&pc.r, EIGCAL_PIPELINE_W_SKEW));
    assert_false(has_warning(&pc.r, EIGCAL_PIPELINE_W_BOW));
    assert_false(has_warning(&pc.r, EIGCAL_PIPELINE_W_INCONSISTENT));
    assert_false(has_warning(&pc.r, EIGCAL_PIPELINE_W_DISAGREE));
    assert_true(pc.r.has_resampled);
    assert_int_equal(pc.r.jk.unit, EIGCAL_JK_POSITION);
    assert_int_equal(pc.r.jk.nused, 10);
    for (k = 0; k < pc.r.model.degree + 3; k++) {
        assert_true(isfinite(pc.r.jk.std_resampled[k]) && pc.r.jk.std_resampled[k] >= 0.0);
        /* pixel noise only: the two estimates agree within 2x */
        assert_true(pc.r.jk.std_resampled[k] < 2.0 * pc.r.std[k] && pc.r.std[k] < 2.0 * pc.r.jk.std_resampled[k]);
    }
    for (k = 0; k < pc.r.n_r_theta; k++) {
        double t = pc.r.r_theta[k][0] * EIGCAL_PI / 180.0;
        int outside = t < pc.r.diag.theta_min || t > pc.r.diag.theta_max;
        assert_true(isnan(pc.r.r_theta[k][3]) || pc.r.r_theta[k][3] >= 0.0);
        assert_true(pc.r.r_theta[k][4] == (outside ? 1.0 : 0.0));
        if (!outside) {
            last_in = k;
            if (isfinite(pc.r.r_theta[k][3]))
                assert_near(pc.r.r_band[k], fmax(pc.r.r_theta[k][2], pc.r.r_theta[k][3]), 1e-12);
        }
    }
    assert_true(last_in > 0 && last_in + 5 < pc.r.n_r_theta);
    /* past the data the band grows faster than either estimate */
    assert_true(pc.r.r_band[last_in + 5] > pc.r.r_band[last_in]);
    assert_true(pc.r.r_band[last_in + 5] >= fmax(pc.r.r_theta[last_in + 5][2], pc.r.r_theta[last_in + 5][3]));

    eigcal_pipeline_calib(&pc.r, &pc.o, &c);
    assert_int_equal(eigcal_calib_format(&c, &text, err, sizeof err), 0);
    assert_non_null(strstr(text, "\"consistency\""));
    assert_non_null(strstr(text, "\"std_resampled\""));
    assert_non_null(strstr(text, "\"resampled\""));
    assert_non_null(strstr(text, "\"bow\""));
    assert_non_null(strstr(text, "\"ortho\": \"plain\""));
    assert_int_equal(eigcal_calib_parse(text, strlen(text), "t", &back, err, sizeof err), 0);
    free(text);
    assert_true(back.has_consistency && back.consistency.used[2]);
    assert_near(back.consistency.ratio[2], pc.r.consistency.ratio[2], 1e-12);
    assert_true(back.has_std_resampled);
    assert_near(back.std_resampled.u0, pc.r.jk.std_resampled[0], 1e-12);
    assert_string_equal(back.resampled.unit, "position");
    assert_int_equal(back.resampled.n, 10);
    assert_int_equal(back.nbow, 10);
    assert_int_equal(back.r_theta_columns, 5);
    assert_true(back.r_theta[0][4] == pc.r.r_theta[0][4] && back.r_theta[last_in][4] == 0.0);
    assert_true(back.r_theta[pc.r.n_r_theta - 1][4] == 1.0);
    eigcal_pipeline_result_free(&pc.r);

    /* --no-resample: std_resampled absent, the column null, the band the analytic std */
    pc.o.resample = 0;
    assert_int_equal(eigcal_pipeline_run(&pc.ls, &pc.o, &pc.r), 0);
    assert_false(pc.r.has_resampled);
    for (k = 0; k < pc.r.n_r_theta; k++) assert_true(isnan(pc.r.r_theta[k][3]));
    eigcal_pipeline_calib(&pc.r, &pc.o, &c);
    assert_false(c.has_std_resampled);
    assert_string_equal(c.resampled.unit, "skipped");
    eigcal_pipeline_result_free(&pc.r);

    /* a large input: skipped with a note */
    pc.o.resample = 1;
    pc.o.resample_max_points = 1000;
    assert_int_equal(eigcal_pipeline_run(&pc.ls, &pc.o, &pc.r), 0);
    assert_false(pc.r.has_resampled);
    assert_true(warning_has(&pc.r, EIGCAL_PIPELINE_W_RESAMPLE, "skipped"));
    eigcal_pipeline_result_free(&pc.r);
    eigcal_lineset_free(&pc.ls);
}

/* A board printed 0.2 degrees skewed: J3 inconsistent, the common skew chosen and named at
 * about 0.2 degrees, the centre nearer the truth than the plain fit's; plain keeps the fit
 * but still names the skew. */
static void test_diagnostics_skew(void **state)
{
    struct pcase pc;
    double e_plain, e_robust;
    (void)state;
    pc.o = eigcal_pipeline_options_default();
    defect_lines(0.05, 0.2, -1, 0.0, &pc.lens, &pc.ls);
    pc.o.degree = 3;
    pc.o.projection = pc.lens.model.projection;
    pc.o.resample = 0;
    assert_int_equal(eigcal_pipeline_run(&pc.ls, &pc.o, &pc.r), 0);
    assert_true(pc.r.consistency.ratio[2] > EIGCAL_DIAG_RATIO_WARN);
    assert_int_equal(pc.r.ortho_method, EIGCAL_ORTHO_SKEW);
    assert_near(pc.r.skew_deg, 0.2, 0.03);
    assert_true(warning_has(&pc.r, EIGCAL_PIPELINE_W_SKEW, "degrees of skew"));
    e_plain = hypot(pc.r.plain_model.u0 - pc.lens.model.u0, pc.r.plain_model.v0 - pc.lens.model.v0);
    e_robust = hypot(pc.r.model.u0 - pc.lens.model.u0, pc.r.model.v0 - pc.lens.model.v0);
    print_message("skew 0.2 deg: centre error plain %.3f px, robust %.3f px; skew %.3f deg\n", e_plain, e_robust,
                  pc.r.skew_deg);
    assert_true(e_robust < 0.5 * e_plain);
    eigcal_pipeline_result_free(&pc.r);
    pc.o.robust_ortho = EIGCAL_PIPELINE_ORTHO_PLAIN;
    assert_int_equal(eigcal_pipeline_run(&pc.ls, &pc.o, &pc.r), 0);
    assert_int_equal(pc.r.ortho_method, EIGCAL_ORTHO_PLAIN);
    assert_true(pc.r.model.u0 == pc.r.plain_model.u0);
    assert_true(warning_has(&pc.r, EIGCAL_PIPELINE_W_SKEW, "degrees of skew"));
    eigcal_pipeline_result_free(&pc.r);
    eigcal_lineset_free(&pc.ls);
}

/* The lines of position 3 bowed: named in the warnings, and the JSON's largest z is
 * position 3's. */
static void test_diagnostics_bow(void **state)
{
    struct pcase pc;
    int k, worst = -1;
    (void)state;
    pc.o = eigcal_pipeline_options_default();
    defect_lines(0.05, 0.0, 3, 0.0034, &pc.lens, &pc.ls);
    pc.o.degree = 3;
    pc.o.projection = pc.lens.model.projection;
    pc.o.resample = 0;
    assert_int_equal(eigcal_pipeline_run(&pc.ls, &pc.o, &pc.r), 0);
    assert_true(pc.r.has_bow);
    assert_true(warning_has(&pc.r, EIGCAL_PIPELINE_W_BOW, "position 3 bow"));
    for (k = 0; k < pc.r.bow.npositions; k++)
        if (worst < 0 || pc.r.bow.positions[k].z > pc.r.bow.positions[worst].z) worst = k;
    assert_int_equal(pc.r.bow.positions[worst].id, 3);
    eigcal_pipeline_result_free(&pc.r);
    eigcal_lineset_free(&pc.ls);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_residuals_exact_and_marked),
        cmocka_unit_test(test_base_choice_known_base),
        cmocka_unit_test(test_degree_choice),
        cmocka_unit_test(test_reject_outlier_line_and_refit),
        cmocka_unit_test(test_uncertainty_from_fit),
        cmocka_unit_test(test_errors),
        cmocka_unit_test(test_refuse_line_without_extent),
        cmocka_unit_test(test_refuse_undetermined_real_lines),
        cmocka_unit_test(test_refuse_stretch_without_ortho),
        cmocka_unit_test(test_allow_degenerate_marks_and_nulls),
        cmocka_unit_test(test_check_outputs),
        cmocka_unit_test(test_write_all_or_nothing),
        cmocka_unit_test(test_diagnostics_clean),
        cmocka_unit_test(test_diagnostics_skew),
        cmocka_unit_test(test_diagnostics_bow),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
