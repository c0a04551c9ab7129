/* Tests of the skewed orthogonality cost (src/core/cost_skew.c): against eq. (39) of cost.c at
 * a zero target, its analytic gradient against central finite differences (fixed and
 * profiled target, with line and pair weights), and the rendered skew recovered from exact
 * lines through the true lens. */
#include <math.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <setjmp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>

#include "eigcal/cost_skew.h"
#include "host/synth/synthlines.h"
#include "assert_near.h"
#include "testutil.h"

#define PIX EIGCAL_USE_PIXEL_WEIGHTS

static void skewed_lines(double skew_deg, double noise, struct eigcal_lineset *ls, struct tu_lens *lens)
{
    struct eigcal_synthlines_options o;
    tu_lens(0, lens);
    o = tu_synth_options(lens, noise, 5);
    o.skew_deg = skew_deg;
    o.spacing = 8.0;
    assert_int_equal(tu_synth(lens, &o, ls), 0);
}

/* With target 0 the cost, gradient and Hessian are eq. (39)'s, whatever the orientation. */
static void test_zero_target_is_eq39(void **state)
{
    static double work[EIGCAL_COST_SKEW_WORK_DOUBLES(6, 400)];
    struct tu_lens lens;
    struct eigcal_lineset ls;
    struct eigcal_lines L;
    struct eigcal_model m;
    const double gamma[3] = {1.0, 1.0, 0.5};
    double j[3], g0[6], h0[36], j3, g[6], h[36], dbar, *cw;
    size_t n;
    int c;
    (void)state;
    skewed_lines(0.3, 0.2, &ls, &lens);
    L = eigcal_lineset_view(&ls);
    assert_true(L.nlines <= 400);
    m = lens.model;
    m.u0 += 1.5;
    m.f *= 1.01;
    cw = tu_cost_work(6, &L, &n);
    assert_non_null(cw);
    assert_int_equal(eigcal_cost_eval(&m, &L, EIGCAL_USE_ORTHO | PIX, gamma, j, NULL, g0, h0, cw, n), EIGCAL_OK);
    assert_int_equal(eigcal_cost_skew_eval(&m, &L, PIX, 0.5, 0, 0.0, &j3, &dbar, g, h, work,
                                           sizeof work / sizeof work[0]),
                     EIGCAL_OK);
    assert_near(j3, j[2], 1e-12 * (1.0 + j[2]));
    for (c = 0; c < 6; c++) assert_near(g[c], g0[c], 1e-7 * (1.0 + fabs(g0[c])));
    for (c = 0; c < 36; c++) assert_near(h[c], h0[c], 1e-7 * (1.0 + fabs(h0[c])));
    /* too little work */
    assert_int_equal(eigcal_cost_skew_eval(&m, &L, PIX, 1.0, 0, 0.0, &j3, NULL, NULL, NULL, work, 10),
                     EIGCAL_ENOMEM);
    assert_int_equal(eigcal_cost_skew_eval(&m, &L, PIX, 1.0, 0, 1.5, &j3, NULL, NULL, NULL, work,
                                           sizeof work / sizeof work[0]),
                     EIGCAL_EINVAL);
    free(cw);
    eigcal_lineset_free(&ls);
}

/* Analytic gradient against central differences, fixed and profiled targets, weighted. */
static void test_gradient_matches_finite_differences(void **state)
{
    static double work[EIGCAL_COST_SKEW_WORK_DOUBLES(6, 400)];
    const size_t nw = sizeof work / sizeof work[0];
    struct tu_lens lens;
    struct eigcal_lineset ls;
    struct eigcal_lines L;
    struct eigcal_model m;
    double *lw, *ow;
    int profile, c, k;
    (void)state;
    skewed_lines(0.3, 0.2, &ls, &lens);
    L = eigcal_lineset_view(&ls);
    lw = tu_doubles(L.nlines);
    ow = tu_doubles(L.northo);
    for (k = 0; k < L.nlines; k++) lw[k] = 0.5 + (double)(k % 7) / 7.0;
    for (k = 0; k < L.northo; k++) ow[k] = 1e4 * (1.0 + (double)(k % 3));
    L.line_weight = lw;
    L.ortho_weight = ow;
    m = lens.model;
    m.u0 -= 0.8;
    m.v0 += 0.6;
    m.a[0] += 0.002;
    for (profile = 0; profile < 2; profile++) {
        const double t = -sin(0.25 * EIGCAL_PI / 180.0);
        double g[6], c0[6], j3;
        assert_int_equal(eigcal_cost_skew_eval(&m, &L, PIX, 2.0, profile, t, &j3, NULL, g, NULL, work, nw), EIGCAL_OK);
        assert_true(j3 > 0.0);
        eigcal_model_get_params(&m, c0);
        for (c = 0; c < 6; c++) {
            const double h = c < 3 ? 1e-4 : 1e-7;
            struct eigcal_model mp = m, mm = m;
            double cp[6], cm[6], jp, jm, fd;
            memcpy(cp, c0, sizeof cp);
            memcpy(cm, c0, sizeof cm);
            cp[c] += h;
            cm[c] -= h;
            eigcal_model_set_params(&mp, cp);
            eigcal_model_set_params(&mm, cm);
            assert_int_equal(eigcal_cost_skew_eval(&mp, &L, PIX, 2.0, profile, t, &jp, NULL, NULL, NULL, work, nw),
                             EIGCAL_OK);
            assert_int_equal(eigcal_cost_skew_eval(&mm, &L, PIX, 2.0, profile, t, &jm, NULL, NULL, NULL, work, nw),
                             EIGCAL_OK);
            fd = (jp - jm) / (2.0 * h) / 2.0;
            assert_near(g[c], fd, 1e-5 * (fabs(fd) + fabs(g[c])) + 1e-9);
        }
    }
    free(lw);
    free(ow);
    eigcal_lineset_free(&ls);
}

/* Exact lines drawn at 90.3 degrees through the true lens: the mean oriented cosine is
 * cos(90.3 deg), and the profiled cost is zero. */
static void test_recovers_rendered_skew(void **state)
{
    static double work[EIGCAL_COST_SKEW_WORK_DOUBLES(6, 400)];
    struct tu_lens lens;
    struct eigcal_lineset ls;
    struct eigcal_lines L;
    double j3, dbar, jfix;
    (void)state;
    skewed_lines(0.3, 0.0, &ls, &lens);
    L = eigcal_lineset_view(&ls);
    assert_int_equal(eigcal_cost_skew_eval(&lens.model, &L, PIX, 1.0, 1, 0.0, &j3, &dbar, NULL, NULL, work,
                                           sizeof work / sizeof work[0]),
                     EIGCAL_OK);
    assert_near(acos(dbar) * 180.0 / EIGCAL_PI, 90.3, 1e-6);
    assert_near(j3, 0.0, 1e-14);
    assert_int_equal(eigcal_cost_skew_eval(&lens.model, &L, PIX, 1.0, 0, dbar, &jfix, NULL, NULL, NULL, work,
                                           sizeof work / sizeof work[0]),
                     EIGCAL_OK);
    assert_near(jfix, 0.0, 1e-14);
    eigcal_lineset_free(&ls);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_zero_target_is_eq39),
        cmocka_unit_test(test_gradient_matches_finite_differences),
        cmocka_unit_test(test_recovers_rendered_skew),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
