/* Tests of the calibration engine (src/core/lm.c): known lenses recovered from exact and
 * noisy projected lines, the reported uncertainty against the observed spread, workspace
 * handling, and the guess. */
#include <math.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <setjmp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>

#include "eigcal/lm.h"
#include "host/synth/synthlines.h"
#include "testutil.h"

/* The fit's eigensolver, with optional noise: the real one compiled in under another name,
 * and eigcal_eig3_sym (which the cost calls; the archive's is then not linked) adding to each
 * eigenvalue a pseudo-random offset of up to eig3_noise |A| (a function of the matrix's bits
 * and eig3_noise_seed, as another solver's or another libm's last bits would be). */
#define eigcal_eig3_sym eig3_exact
#include "core/eig3.c"
#undef eigcal_eig3_sym
int eigcal_eig3_sym(const double A[9], double w[3], double V[9]);

static double eig3_noise;
static uint64_t eig3_noise_seed;

int eigcal_eig3_sym(const double A[9], double w[3], double V[9])
{
    int rc = eig3_exact(A, w, V), i;
    if (rc == EIGCAL_OK && eig3_noise > 0.0) {
        uint64_t h = eig3_noise_seed * 0x9e3779b97f4a7c15u, bits;
        const double norm = fabs(w[0]) > fabs(w[2]) ? fabs(w[0]) : fabs(w[2]);
        for (i = 0; i < 9; i++) {
            memcpy(&bits, &A[i], sizeof bits);
            h = (h ^ bits) * 0xff51afd7ed558ccdu;
            h ^= h >> 33;
        }
        for (i = 0; i < 3; i++) {
            h = (h ^ (uint64_t)i) * 0xc4ceb9fe1a85ec53u;
            h ^= h >> 29;
            w[i] += eig3_noise * norm * ((double)(h >> 11) * (2.0 / 9007199254740992.0) - 1.0);
        }
    }
    return rc;
}


static int lines_dense(const struct tu_lens *lens, double noise, unsigned long seed, double spacing,
                       struct eigcal_lineset *ls)
{
    struct eigcal_synthlines_options o = tu_synth_options(lens, noise, seed);
    o.spacing = spacing;
    return tu_synth(lens, &o, ls);
}

/* Calibrate ls with all terms and the pixel weights (base projection, degree), asserting
 * success; the r(theta) error to 90 degrees and the principal point error against the lens
 * in *e and *pp. Returns the iterations of the fit. */
static int fit_errors(const struct eigcal_lineset *ls, const struct tu_lens *lens, int projection,
                      int degree, double *e, double *pp)
{
    struct eigcal_model m;
    struct eigcal_lm_report rep;
    assert_int_equal(tu_calibrate(ls, projection, degree, EIGCAL_USE_ALL | EIGCAL_USE_PIXEL_WEIGHTS, &m, &rep), EIGCAL_OK);
    *e = tu_rtheta_error(&m, &lens->model, 90.0);
    *pp = hypot(m.u0 - lens->model.u0, m.v0 - lens->model.v0);
    return rep.total_iterations;
}

/* fit_errors, printed with what, and asserted within max_e and max_pp (px). */
static void fit_within(const struct eigcal_lineset *ls, const struct tu_lens *lens, int projection,
                       int degree, const char *what, double max_e, double max_pp)
{
    double e, pp;
    int iterations = fit_errors(ls, lens, projection, degree, &e, &pp);
    print_message("%s (%s, K=%d), %d points: r err %.2e px, pp err %.2e px, %d iterations\n",
                  lens->name, what, degree, ls->npoints, e, pp, iterations);
    assert_true(e < max_e);
    assert_true(pp < max_pp);
}

/* Exact lines through the three acceptance lenses: r(theta) and the principal point within
 * 0.01 px, fitted with the lens's own base projection and with the stereographic default. */
static void test_exact_lines_recover_lens(void **state)
{
    int which;
    (void)state;
    for (which = 0; which < 3; which++) {
        struct tu_lens lens;
        struct eigcal_lineset ls;
        tu_lens(which, &lens);
        assert_int_equal(tu_lines(&lens, 0.0, 1, &ls), 0);
        fit_within(&ls, &lens, lens.model.projection, 4, "own projection", 0.01, 0.01);
        /* the stereographic base with correction terms stands in for the others */
        if (which != 2) fit_within(&ls, &lens, EIGCAL_PROJ_STEREOGRAPHIC, 6, "stereographic base", 0.01, 0.01);
        eigcal_lineset_free(&ls);
    }
}

/* Degree 8 at the default f0: the normal matrix's diagonal spans 1e15, which the damped
 * step must survive (it is solved in diagonally scaled form). */
static void test_high_degree_converges(void **state)
{
    struct tu_lens lens;
    struct eigcal_lineset ls;
    struct eigcal_model m;
    struct eigcal_lm_report rep;
    double e;
    (void)state;
    tu_lens(0, &lens);
    assert_int_equal(tu_lines(&lens, 0.0, 4, &ls), 0);
    assert_int_equal(tu_calibrate(&ls, EIGCAL_PROJ_STEREOGRAPHIC, 8, EIGCAL_USE_ALL | EIGCAL_USE_PIXEL_WEIGHTS, &m, &rep), EIGCAL_OK);
    e = tu_rtheta_error(&m, &lens.model, 90.0);
    print_message("K=8: stop %s after %d iterations, r err %.2e px\n", eigcal_stop_name(rep.stop), rep.total_iterations, e);
    assert_int_equal(m.degree, 8);
    assert_int_equal(rep.stop, EIGCAL_STOP_CONVERGED);
    assert_true(e < 1e-3);
    eigcal_lineset_free(&ls);
}

/* 0.3 px of noise on every point of dense lines (every 1.25 px): r(theta) within 0.1 px.
 * With the variance weighting (gamma_i = J_i / dof_i) this was 0.20 / 0.27 / 0.40 px, a
 * bias that did not shrink with more points: the 20 orthogonal pairs gave a poor estimate
 * of gamma_3. The statistical weights propagated from the point noise fix it. */
static void test_noisy_lines_recover_lens(void **state)
{
    struct tu_lens lens;
    struct eigcal_lineset ls;
    int which;
    (void)state;
    for (which = 0; which < 3; which++) {
        tu_lens(which, &lens);
        assert_int_equal(lines_dense(&lens, 0.3, 77, 1.25, &ls), 0);
        fit_within(&ls, &lens, lens.model.projection, 3, "0.3 px noise", 0.1, 0.15);
        eigcal_lineset_free(&ls);
    }
}

/* The paper's plain J1 is biased under noise; the pixel-weighted J1 is not (f over 8 trials). */
static void test_pixel_weights_remove_bias_of_f(void **state)
{
    struct tu_lens lens;
    double bias_plain = 0.0, bias_px = 0.0;
    int t;
    (void)state;
    tu_lens(0, &lens);
    for (t = 0; t < 8; t++) {
        struct eigcal_lineset ls;
        struct eigcal_model m;
        struct eigcal_lm_report rep;
        assert_int_equal(tu_lines(&lens, 0.3, 500 + (unsigned long)t, &ls), 0);
        assert_int_equal(tu_calibrate(&ls, 0, 3, EIGCAL_USE_ALL, &m, &rep), EIGCAL_OK);
        bias_plain += (m.f - lens.model.f) / 8.0;
        assert_int_equal(tu_calibrate(&ls, 0, 3, EIGCAL_USE_ALL | EIGCAL_USE_PIXEL_WEIGHTS, &m, &rep), EIGCAL_OK);
        bias_px += (m.f - lens.model.f) / 8.0;
        eigcal_lineset_free(&ls);
    }
    print_message("mean error of f over 8 trials: plain J1 %+.3f px, pixel-weighted J1 %+.3f px\n", bias_plain, bias_px);
    assert_true(bias_plain > 0.25);
    assert_true(fabs(bias_px) < 0.5 * bias_plain);
}

/* Over 50 noisy trials the observed spread of f and u0 is within 30% of the reported std. */
static void test_uncertainty_matches_spread(void **state)
{
    const int trials = 50;
    struct tu_lens lens;
    double sf = 0, sf2 = 0, su = 0, su2 = 0, rep_f = 0, rep_u = 0, sdf, sdu;
    int t;
    (void)state;
    if (getenv("EIGCAL_QUICK")) skip(); /* 50 fits: numerics are checked in the plain run */
    tu_lens(2, &lens);
    for (t = 0; t < trials; t++) {
        struct eigcal_lineset ls;
        struct eigcal_model m;
        struct eigcal_lm_report rep;
        struct eigcal_lm_options o = eigcal_lm_options_default();
        struct eigcal_lines L;
        double cov[EIGCAL_MAX_PARAMS * EIGCAL_MAX_PARAMS], sd[EIGCAL_MAX_PARAMS], *work;
        size_t n;
        double *lw, *ow;
        assert_int_equal(tu_lines(&lens, 0.3, 1000 + (unsigned long)t, &ls), 0);
        lw = malloc(sizeof(double) * (size_t)ls.nlines);
        ow = malloc(sizeof(double) * (size_t)(ls.northo + 1));
        assert_int_equal(tu_calibrate_weights(&ls, lens.model.projection, 2, o.use, &m, &rep, lw, ow), EIGCAL_OK);
        L = eigcal_lineset_view(&ls);
        L.line_weight = lw;
        L.ortho_weight = ow;
        n = eigcal_lm_work_doubles(m.degree + 3, L.nlines);
        work = malloc(n * sizeof *work);
        assert_int_equal(eigcal_uncertainty(&m, &L, &o, &rep, cov, sd, work, n), EIGCAL_OK);
        sf += m.f;
        sf2 += m.f * m.f;
        su += m.u0;
        su2 += m.u0 * m.u0;
        rep_f += sd[2] / trials;
        rep_u += sd[0] / trials;
        free(work);
        free(lw);
        free(ow);
        eigcal_lineset_free(&ls);
    }
    sdf = sqrt((sf2 - sf * sf / trials) / (trials - 1));
    sdu = sqrt((su2 - su * su / trials) / (trials - 1));
    print_message("f: observed sd %.4f, reported %.4f; u0: observed %.4f, reported %.4f\n", sdf, rep_f, sdu, rep_u);
    assert_true(fabs(sdf / rep_f - 1.0) <= 0.3);
    assert_true(fabs(sdu / rep_u - 1.0) <= 0.3);
}

/* A static workspace sized by the macro works; one double less is refused. */
static void test_workspace_macro(void **state)
{
    static double work[EIGCAL_LM_WORK_DOUBLES(6, 400)];
    struct tu_data d;
    struct eigcal_model m;
    struct eigcal_lm_options o = eigcal_lm_options_default();
    struct eigcal_lm_report rep;
    (void)state;
    assert_int_equal(tu_data_make(&d, 0, 0.1, 3), 0);
    assert_true(d.L.nlines <= 400);
    assert_int_equal(eigcal_guess(&m, 0, 640, 480, &d.L, NULL, 0.0), EIGCAL_OK);
    assert_int_equal(eigcal_calibrate(&m, &d.L, 3, &o, &rep, work, eigcal_lm_work_doubles(6, d.L.nlines) - 1), EIGCAL_ENOMEM);
    assert_int_equal(eigcal_calibrate(&m, &d.L, 3, &o, &rep, work, sizeof work / sizeof work[0]), EIGCAL_OK);
    assert_int_equal(rep.stop, EIGCAL_STOP_CONVERGED);
    assert_string_equal(eigcal_stop_name(rep.stop), "converged");
    eigcal_lineset_free(&d.ls);
}

/* The guess puts the farthest point at half the field of view. */
static void test_guess_from_extent(void **state)
{
    double xy[6] = {320, 240, 420, 240, 520, 240};
    int start[2] = {0, 3};
    struct eigcal_lines L = {xy, start, NULL, NULL, 1, 0, 0, NULL, NULL};
    struct eigcal_model m;
    (void)state;
    assert_int_equal(eigcal_guess(&m, EIGCAL_PROJ_EQUIDISTANT, 641, 481, &L, NULL, 180.0), EIGCAL_OK);
    assert_true(fabs(m.u0 - 320.0) < 1e-12 && fabs(m.v0 - 240.0) < 1e-12);
    assert_true(fabs(m.f - 200.0 / (EIGCAL_PI / 2)) < 1e-9);
    assert_int_equal(eigcal_guess(&m, EIGCAL_PROJ_EQUIDISTANT, 0, 480, &L, NULL, 180.0), EIGCAL_EINVAL);
}

/* A full-frame fisheye that sees 170 degrees off the axis: the guess (farthest point at 95
 * degrees) starts f 1.8 times too large; the search brings it within 2^(1/8) of the truth,
 * and the fit from there recovers the lens. Bad arguments are refused. */
static void test_guess_scan_full_frame(void **state)
{
    struct eigcal_model lens, m;
    struct eigcal_lineset ls;
    struct eigcal_lines L;
    struct eigcal_synthlines_options o = eigcal_synthlines_defaults(1280, 800);
    struct eigcal_lm_options lo = eigcal_lm_options_default();
    struct eigcal_lm_report rep;
    char err[256];
    double *work, f_guess;
    size_t n;
    (void)state;
    assert_int_equal(eigcal_model_init(&lens, EIGCAL_PROJ_EQUIDISTANT,
                                       eigcal_model_default_f0(1280, 800), 639.5, 399.5, 150.0),
                     EIGCAL_OK);
    o.theta_center_max_deg = 140.0;
    o.theta_keep_deg = 170.0;
    assert_int_equal(eigcal_synthlines_make(&lens, &o, &ls, err, sizeof err), 0);
    L = eigcal_lineset_view(&ls);
    n = eigcal_lm_work_doubles(5, L.nlines);
    work = malloc(n * sizeof *work);
    assert_non_null(work);
    assert_int_equal(eigcal_guess(&m, EIGCAL_PROJ_EQUIDISTANT, 1280, 800, &L, NULL, 0.0), EIGCAL_OK);
    f_guess = m.f;
    assert_true(f_guess > 1.6 * 150.0);
    assert_int_equal(eigcal_guess_scan(&m, &L, work, eigcal_cost_work_doubles(3, L.nlines) - 1),
                     EIGCAL_ENOMEM);
    assert_int_equal(eigcal_guess_scan(NULL, &L, work, n), EIGCAL_EINVAL);
    assert_true(m.f == f_guess);
    assert_int_equal(eigcal_guess_scan(&m, &L, work, n), EIGCAL_OK);
    print_message("full-frame 170 deg: guess f %.1f, after the search %.1f (true 150)\n", f_guess, m.f);
    assert_true(m.f > 150.0 / 1.0905 && m.f < 150.0 * 1.0905);
    lo.use = EIGCAL_USE_ALL | EIGCAL_USE_PIXEL_WEIGHTS;
    assert_int_equal(eigcal_calibrate(&m, &L, 2, &lo, &rep, work, n), EIGCAL_OK);
    print_message("  fitted from there: r error %.2e px\n", tu_rtheta_error(&m, &lens, 90.0));
    assert_true(tu_rtheta_error(&m, &lens, 90.0) < 0.01);
    free(work);
    eigcal_lineset_free(&ls);
}

/* Diagnostics: lines through the principal point and a missing orthogonal pair are seen. */
/* The result does not hang on the cost's last bits: eigenvalues moved by up to 1e-15 |A|
 * (two seeds; a different libm moves them by as much) move the K = 5 calibrations of noisy
 * lines through the three lenses by less than 1e-9 px over the lens's field, principal
 * point included. With the test Jn <= J alone, a coin toss at convergence (the difference
 * below the cost's rounding), they moved by 3e-7..2e-5 px. */
static void test_result_robust_to_cost_rounding(void **state)
{
    const unsigned use = EIGCAL_USE_ALL | EIGCAL_USE_PIXEL_WEIGHTS;
    double worst = 0.0;
    int which, seed;
    (void)state;
    for (which = 0; which < 3; which++) {
        struct tu_lens lens;
        struct eigcal_lineset ls;
        struct eigcal_model m0, m;
        struct eigcal_lm_report rep;
        tu_lens(which, &lens);
        assert_int_equal(tu_lines(&lens, 0.3, 91, &ls), 0);
        eig3_noise = 0.0;
        assert_int_equal(tu_calibrate(&ls, lens.model.projection, 5, use, &m0, &rep), EIGCAL_OK);
        for (seed = 1; seed <= 2; seed++) {
            double d;
            eig3_noise = 1e-15;
            eig3_noise_seed = (uint64_t)seed;
            assert_int_equal(tu_calibrate(&ls, lens.model.projection, 5, use, &m, &rep), EIGCAL_OK);
            d = tu_rtheta_error(&m, &m0, 0.5 * lens.fov_deg);
            if (hypot(m.u0 - m0.u0, m.v0 - m0.v0) > d) d = hypot(m.u0 - m0.u0, m.v0 - m0.v0);
            print_message("%s seed %d: %.2e px\n", lens.name, seed, d);
            if (d > worst) worst = d;
        }
        eig3_noise = 0.0;
        eigcal_lineset_free(&ls);
    }
    print_message("largest difference with eigenvalues moved by 1e-15 |A|: %.2e px\n", worst);
    assert_true(worst < 1e-9);
}

static void test_diagnostics_flag_weak_data(void **state)
{
    struct tu_lens lens;
    struct eigcal_lineset ls;
    struct eigcal_lines L;
    struct eigcal_model m;
    struct eigcal_lm_report rep;
    struct eigcal_lm_options o = eigcal_lm_options_default();
    struct eigcal_diag d;
    double *work;
    size_t n;
    (void)state;
    tu_lens(0, &lens);
    assert_int_equal(tu_lines(&lens, 0.1, 9, &ls), 0);
    assert_int_equal(tu_calibrate(&ls, 0, 3, o.use, &m, &rep), EIGCAL_OK);
    L = eigcal_lineset_view(&ls);
    n = eigcal_lm_work_doubles(6, L.nlines);
    work = malloc(n * sizeof *work);
    assert_int_equal(eigcal_diagnose(&m, &L, &o, &rep, 0.0, 0.0, &d, work, n), EIGCAL_OK);
    print_message("cond %.2e, near-axis %d, short %d, theta %.1f..%.1f deg, advised K <= %d\n", d.cond, d.n_near_axis,
                  d.n_short, d.theta_min * 180 / EIGCAL_PI, d.theta_max * 180 / EIGCAL_PI, d.max_degree_advised);
    assert_true(d.n_near_axis > 0); /* the screen on the axis has lines through the centre */
    assert_true(d.theta_max * 180 / EIGCAL_PI > 90.0);
    assert_int_equal(d.n_ortho, 20);
    assert_true(d.cond >= 1.0 && isfinite(d.cond));
    free(work);
    eigcal_lineset_free(&ls);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_exact_lines_recover_lens),
        cmocka_unit_test(test_high_degree_converges),
        cmocka_unit_test(test_noisy_lines_recover_lens),
        cmocka_unit_test(test_pixel_weights_remove_bias_of_f),
        cmocka_unit_test(test_uncertainty_matches_spread),
        cmocka_unit_test(test_workspace_macro),
        cmocka_unit_test(test_guess_from_extent),
        cmocka_unit_test(test_guess_scan_full_frame),
        cmocka_unit_test(test_diagnostics_flag_weak_data),
        cmocka_unit_test(test_result_robust_to_cost_rounding),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
