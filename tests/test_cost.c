/* Tests of the three eigenvalue costs (src/core/cost.c): gradients and Hessians against
 * finite differences, workspace handling and input checks. */
#include <math.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <setjmp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>

#include "eigcal/cost.h"
#include "eigcal/eig3.h"
#include "eigcal/lm.h"
#include "host/synth/synthlines.h"
#include "testutil.h"

#define MAXP EIGCAL_MAX_PARAMS

static const unsigned subsets[3] = {EIGCAL_USE_COLLINEAR, EIGCAL_USE_COLLINEAR | EIGCAL_USE_PARALLEL,
                                    EIGCAL_USE_ALL};

/* FD steps per parameter, scaled to its typical size. */
static void steps(const struct eigcal_model *m, double *h)
{
    int k;
    h[0] = h[1] = 1e-4;
    h[2] = 1e-4;
    for (k = 0; k < m->degree; k++) h[3 + k] = 1e-7;
}

static double eval_total(const struct eigcal_model *m, const struct eigcal_lines *L, unsigned use,
                         const double *gamma, double *work, size_t n)
{
    double t = NAN;
    int rc = eigcal_cost_eval(m, L, use, gamma, NULL, &t, NULL, NULL, work, n);
    if (rc)
        print_message("eval: proj %d u0 %.17g v0 %.17g f %.17g a %.17g %.17g %.17g: %s\n", m->projection, m->u0, m->v0, m->f, m->a[0], m->a[1], m->a[2],
                      eigcal_strerror(rc));
    assert_int_equal(rc, EIGCAL_OK);
    return t;
}

/* Worst scaled relative error of the analytic gradient against central differences. */
static double grad_error(const struct eigcal_model *m0, const struct eigcal_lines *L, unsigned use,
                         const double *gamma)
{
    const int P = m0->degree + 3;
    size_t n;
    double *work = tu_cost_work(P, L, &n), g[MAXP], h[MAXP], c[MAXP], worst = 0.0, gnorm = 0.0;
    int j;
    assert_non_null(work);
    assert_int_equal(eigcal_cost_eval(m0, L, use, gamma, NULL, NULL, g, NULL, work, n), EIGCAL_OK);
    steps(m0, h);
    for (j = 0; j < P; j++) gnorm = fmax(gnorm, fabs(g[j]) * h[j]);
    for (j = 0; j < P; j++) {
        struct eigcal_model mp = *m0, mm = *m0;
        double fd;
        eigcal_model_get_params(m0, c);
        c[j] += h[j];
        eigcal_model_set_params(&mp, c);
        c[j] -= 2.0 * h[j];
        eigcal_model_set_params(&mm, c);
        fd = (eval_total(&mp, L, use, gamma, work, n) - eval_total(&mm, L, use, gamma, work, n)) / (2.0 * h[j]);
        worst = fmax(worst, fabs(fd - g[j]) * h[j] / gnorm);
    }
    free(work);
    return worst;
}

/* Worst scaled relative error of the analytic Hessian against differences of the gradient. */
static double hess_error(const struct eigcal_model *m0, const struct eigcal_lines *L, unsigned use,
                         const double *gamma)
{
    const int P = m0->degree + 3;
    size_t n;
    double *work = tu_cost_work(P, L, &n), H[MAXP * MAXP], gp[MAXP], gm[MAXP], h[MAXP], c[MAXP];
    double worst = 0.0, hnorm = 0.0;
    int i, j;
    assert_non_null(work);
    {
        int rc = eigcal_cost_eval(m0, L, use, gamma, NULL, NULL, gp, H, work, n);
        if (rc) print_message("hess_error: use %u: %s\n", use, eigcal_strerror(rc));
        assert_int_equal(rc, EIGCAL_OK);
    }
    steps(m0, h);
    for (i = 0; i < P; i++)
        for (j = 0; j < P; j++) hnorm = fmax(hnorm, fabs(H[i * P + j]) * h[i] * h[j]);
    for (j = 0; j < P; j++) {
        struct eigcal_model mp = *m0, mm = *m0;
        eigcal_model_get_params(m0, c);
        c[j] += h[j];
        eigcal_model_set_params(&mp, c);
        c[j] -= 2.0 * h[j];
        eigcal_model_set_params(&mm, c);
        assert_int_equal(eigcal_cost_eval(&mp, L, use, gamma, NULL, NULL, gp, NULL, work, n), EIGCAL_OK);
        assert_int_equal(eigcal_cost_eval(&mm, L, use, gamma, NULL, NULL, gm, NULL, work, n), EIGCAL_OK);
        for (i = 0; i < P; i++) {
            double fd = (gp[i] - gm[i]) / (2.0 * h[j]);
            worst = fmax(worst, fabs(fd - H[i * P + j]) * h[i] * h[j] / hnorm);
        }
    }
    free(work);
    return worst;
}

static void perturb(struct eigcal_model *m, unsigned long long *rng)
{
    int k;
    m->u0 += 4.0 * (eigcal_rand_uniform(rng) - 0.5);
    m->v0 += 4.0 * (eigcal_rand_uniform(rng) - 0.5);
    m->f *= 1.0 + 0.02 * eigcal_rand_uniform(rng);
    for (k = 0; k < m->degree; k++) m->a[k] += 0.0005 / (double)(k + 1) * (eigcal_rand_uniform(rng) - 0.5);
}

/* Gradients of every constraint subset, plain and pixel-weighted, at random parameters. */
static void test_gradient_matches_finite_differences(void **state)
{
    unsigned long long rng = 42;
    const double gamma[3] = {1.0, 1e-3, 1e-4};
    int which, trial, s;
    (void)state;
    for (which = 0; which < 3; which++) {
        struct tu_lens lens;
        struct eigcal_lineset ls;
        struct eigcal_lines L;
        tu_lens(which, &lens);
        assert_int_equal(tu_lines(&lens, 0.2, 3, &ls), 0);
        L = eigcal_lineset_view(&ls);
        for (trial = 0; trial < 3; trial++) {
            struct eigcal_model m;
            double one[3] = {1, 1, 1}, tt;
            size_t nw;
            double *wk = tu_cost_work(6, &L, &nw);
            int tries = 0;
            /* draw until every point is on the perturbed model's valid branch */
            do {
                m = lens.model;
                eigcal_model_set_degree(&m, 3);
                perturb(&m, &rng);
                assert_true(++tries < 50);
            } while (eigcal_cost_eval(&m, &L, EIGCAL_USE_COLLINEAR, one, NULL, &tt, NULL, NULL, wk, nw) ==
                     EIGCAL_EDOMAIN);
            free(wk);
            for (s = 0; s < 3; s++) {
                double e1 = grad_error(&m, &L, subsets[s], gamma);
                double e2 = grad_error(&m, &L, subsets[s] | EIGCAL_USE_PIXEL_WEIGHTS, gamma);
                if (e1 > 1e-6 || e2 > 1e-6 || trial == 0)
                    print_message("lens %d trial %d use %u: grad error %.2e / weighted %.2e\n", which, trial,
                                  subsets[s], e1, e2);
                assert_true(e1 <= 1e-6);
                assert_true(e2 <= 1e-6);
            }
        }
        eigcal_lineset_free(&ls);
    }
}

/* At a noise-free solution the paper's Hessians (eqs. 32, 37, 42) are exact. */
static void test_hessian_exact_at_noise_free_solution(void **state)
{
    const double gamma[3] = {1.0, 1e-3, 1e-4};
    int which, s;
    (void)state;
    for (which = 0; which < 3; which++) {
        struct tu_lens lens;
        struct eigcal_lineset ls;
        struct eigcal_lines L;
        double worst = 0.0;
        tu_lens(which, &lens);
        assert_int_equal(tu_lines(&lens, 0.0, 3, &ls), 0);
        L = eigcal_lineset_view(&ls);
        for (s = 0; s < 3; s++) {
            struct eigcal_model m = lens.model;
            double e;
            if (m.degree < 2) eigcal_model_set_degree(&m, 2);
            e = hess_error(&m, &L, subsets[s], gamma);
            worst = fmax(worst, e);
            if (e > 1e-4) print_message("%s use %u: Hessian error %.2e\n", lens.name, subsets[s], e);
            assert_true(e <= 1e-4);
            e = hess_error(&m, &L, subsets[s] | EIGCAL_USE_PIXEL_WEIGHTS, gamma);
            worst = fmax(worst, e);
            assert_true(e <= 1e-4);
        }
        print_message("%s: worst Hessian error %.2e\n", lens.name, worst);
        eigcal_lineset_free(&ls);
    }
}

/* Lines longer than the derivative pass's point cache (their last points evaluated again)
 * and of odd lengths (the Gauss-Newton terms go two points at a time): the gradient against
 * central differences at perturbed parameters and the Hessian at the noise-free solution,
 * plain and pixel-weighted. */
static void test_long_lines_derivatives_match_finite_differences(void **state)
{
    const double gamma[3] = {1.0, 1e-3, 1e-4};
    struct tu_lens lens;
    struct eigcal_synthlines_options o;
    struct eigcal_lineset ls;
    struct eigcal_lines L;
    unsigned long long rng = 7;
    int k, longest = 0, odd = 0, s;
    (void)state;
    tu_lens(0, &lens);
    o = tu_synth_options(&lens, 0.0, 5);
    o.spacing = 0.5;
    assert_int_equal(tu_synth(&lens, &o, &ls), 0);
    L = eigcal_lineset_view(&ls);
    for (k = 0; k < L.nlines; k++) {
        const int n = L.line_start[k + 1] - L.line_start[k];
        if (n > longest) longest = n;
        odd += n % 2;
    }
    /* the cache holds 6144 / (6 + 2 P) points: 341 at P = 6 */
    assert_true(longest > 400);
    assert_true(odd > 0);
    for (s = 0; s < 3; s++) {
        struct eigcal_model m = lens.model;
        double e;
        eigcal_model_set_degree(&m, 3);
        e = fmax(hess_error(&m, &L, subsets[s], gamma), hess_error(&m, &L, subsets[s] | EIGCAL_USE_PIXEL_WEIGHTS, gamma));
        print_message("longest line %d points, use %u: Hessian error %.2e\n", longest, subsets[s], e);
        assert_true(e <= 1e-4);
        perturb(&m, &rng);
        e = fmax(grad_error(&m, &L, subsets[s], gamma), grad_error(&m, &L, subsets[s] | EIGCAL_USE_PIXEL_WEIGHTS, gamma));
        print_message("  perturbed: gradient error %.2e\n", e);
        assert_true(e <= 1e-6);
    }
    eigcal_lineset_free(&ls);
}

/* Lines of tu_lens(0) (noise px, seed) with their view and cost work (free it) of *n doubles. */
static double *lens_lines_work(double noise, unsigned long seed, struct tu_lens *lens,
                               struct eigcal_lineset *ls, struct eigcal_lines *L, size_t *n)
{
    double *work;
    tu_lens(0, lens);
    assert_int_equal(tu_lines(lens, noise, seed, ls), 0);
    *L = eigcal_lineset_view(ls);
    work = tu_cost_work(lens->model.degree + 3, L, n);
    assert_non_null(work);
    return work;
}

/* Noise-free data through the true lens give costs at rounding level. */
static void test_costs_vanish_at_truth(void **state)
{
    struct tu_lens lens;
    struct eigcal_lineset ls;
    struct eigcal_lines L;
    double j[3], one[3] = {1, 1, 1}, *work;
    size_t n;
    (void)state;
    work = lens_lines_work(0.0, 1, &lens, &ls, &L, &n);
    assert_int_equal(eigcal_cost_eval(&lens.model, &L, EIGCAL_USE_ALL, one, j, NULL, NULL, NULL, work, n), EIGCAL_OK);
    assert_true(j[0] < 1e-9 && j[1] < 1e-12 && j[2] < 1e-12);
    lens.model.f *= 1.01;
    assert_int_equal(eigcal_cost_eval(&lens.model, &L, EIGCAL_USE_ALL, one, j, NULL, NULL, NULL, work, n), EIGCAL_OK);
    assert_true(j[0] > 1e-7 && j[2] > 1e-9);
    free(work);
    eigcal_lineset_free(&ls);
}

/* The line moment matrix: the sum of m m^T over the line's rays computed here by hand, its
 * smallest eigenvalues summing to J1 (plain and pixel-weighted), and a point beyond r_max
 * refused. */
static void test_line_moment_matches_j1(void **state)
{
    struct tu_lens lens;
    struct eigcal_lineset ls;
    struct eigcal_lines L;
    double j[3], one[3] = {1, 1, 1}, *work, S[9], w[3], V[9], sum[2] = {0, 0};
    size_t n;
    int k, pix, i, a, b;
    (void)state;
    work = lens_lines_work(0.3, 7, &lens, &ls, &L, &n);
    for (k = 0; k < L.nlines; k++) {
        double H[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0};
        for (i = L.line_start[k]; i < L.line_start[k + 1]; i++) {
            double m[3];
            assert_int_equal(eigcal_model_ray(&lens.model, L.xy[2 * i], L.xy[2 * i + 1], m, NULL), EIGCAL_OK);
            for (a = 0; a < 3; a++)
                for (b = 0; b < 3; b++) H[3 * a + b] += m[a] * m[b];
        }
        for (pix = 0; pix < 2; pix++) {
            assert_int_equal(eigcal_cost_line_moment(&lens.model, &L, k, pix, INFINITY, S), EIGCAL_OK);
            if (!pix)
                for (a = 0; a < 9; a++) assert_true(fabs(S[a] - H[a]) <= 1e-12 * (1.0 + fabs(H[a])));
            assert_true(S[1] == S[3] && S[2] == S[6] && S[5] == S[7]);
            assert_int_equal(eigcal_eig3_sym(S, w, V), EIGCAL_OK);
            sum[pix] += w[0] > 0.0 ? w[0] : 0.0;
        }
    }
    assert_int_equal(eigcal_cost_eval(&lens.model, &L, EIGCAL_USE_COLLINEAR, one, j, NULL, NULL, NULL, work, n),
                     EIGCAL_OK);
    assert_true(fabs(sum[0] - j[0]) <= 1e-12 * j[0]);
    assert_int_equal(eigcal_cost_eval(&lens.model, &L, EIGCAL_USE_COLLINEAR | EIGCAL_USE_PIXEL_WEIGHTS, one, j,
                                      NULL, NULL, NULL, work, n), EIGCAL_OK);
    assert_true(fabs(sum[1] - j[0]) <= 1e-12 * j[0]);
    assert_true(fabs(sum[1] - sum[0]) > 1e-6 * sum[0]); /* the weights matter */
    assert_int_equal(eigcal_cost_line_moment(&lens.model, &L, 0, 0, 1.0, S), EIGCAL_EDOMAIN);
    free(work);
    eigcal_lineset_free(&ls);
}

/* The workspace macro sizes a static array; a smaller one is refused. */
static void test_workspace_macro_and_too_small(void **state)
{
    static double work[EIGCAL_COST_WORK_DOUBLES(6, 400)];
    struct tu_data d;
    double one[3] = {1, 1, 1}, t, g[6], H[36];
    (void)state;
    assert_int_equal(tu_data_make(&d, 0, 0.1, 2), 0);
    assert_true(d.L.nlines <= 400);
    assert_int_equal(eigcal_cost_work_doubles(6, 400), sizeof work / sizeof work[0]);
    assert_int_equal(eigcal_cost_eval(&d.lens.model, &d.L, EIGCAL_USE_ALL, one, NULL, &t, g, H, work,
                                      sizeof work / sizeof work[0]), EIGCAL_OK);
    assert_int_equal(eigcal_cost_eval(&d.lens.model, &d.L, EIGCAL_USE_ALL, one, NULL, &t, g, H, work,
                                      eigcal_cost_work_doubles(6, d.L.nlines) - 1), EIGCAL_ENOMEM);
    eigcal_lineset_free(&d.ls);
}

/* Points beyond the lens's valid branch and NaN coordinates are reported, not propagated. */
static void test_bad_points_reported(void **state)
{
    double xy[10] = {100, 100, 110, 105, 120, 110, 130, 115, 140, 120};
    int start[4] = {0, 3, 5, 5}, grp[3] = {-1, -1, -1};
    struct eigcal_lines L = {xy, start, grp, NULL, 1, 0, 0, NULL, NULL};
    struct eigcal_model m;
    double one[3] = {1, 1, 1}, t, work[256];
    (void)state;
    eigcal_model_init(&m, EIGCAL_PROJ_ORTHOGRAPHIC, 150, 320, 240, 100); /* r < 100 px only */
    assert_int_equal(eigcal_cost_eval(&m, &L, EIGCAL_USE_COLLINEAR, one, NULL, &t, NULL, NULL, work, 256),
                     EIGCAL_EDOMAIN);
    m.f = 400;
    assert_int_equal(eigcal_cost_eval(&m, &L, EIGCAL_USE_COLLINEAR, one, NULL, &t, NULL, NULL, work, 256),
                     EIGCAL_OK);
    xy[2] = NAN;
    assert_int_equal(eigcal_cost_eval(&m, &L, EIGCAL_USE_COLLINEAR, one, NULL, &t, NULL, NULL, work, 256),
                     EIGCAL_ENONFINITE);
    xy[2] = 110;
    L.nlines = 2; /* second line has 2 points: too few */
    assert_int_equal(eigcal_lines_check(&L), EIGCAL_EINVAL);
    L.nlines = 1;
    grp[0] = 3; /* group index out of range */
    L.ngroups = 1;
    assert_int_equal(eigcal_lines_check(&L), EIGCAL_EINVAL);
}

/* A group with a single line has no direction: it is left out, not an error. */
static void test_single_line_group_left_out(void **state)
{
    struct tu_lens lens;
    struct eigcal_lineset ls;
    struct eigcal_lines L;
    int *grp, k, first = -1;
    double one[3] = {1, 1, 1}, j[3], *work;
    size_t n;
    (void)state;
    tu_lens(0, &lens);
    assert_int_equal(tu_lines(&lens, 0.0, 5, &ls), 0);
    L = eigcal_lineset_view(&ls);
    grp = malloc(sizeof(int) * (size_t)L.nlines);
    memcpy(grp, L.line_group, sizeof(int) * (size_t)L.nlines);
    for (k = 0; k < L.nlines; k++)
        if (grp[k] == 0) {
            if (first < 0) first = k; else grp[k] = -1; /* group 0 keeps one line */
        }
    L.line_group = grp;
    work = tu_cost_work(lens.model.degree + 3, &L, &n);
    assert_non_null(work);
    assert_int_equal(eigcal_cost_eval(&lens.model, &L, EIGCAL_USE_ALL, one, j, NULL, NULL, NULL, work, n), EIGCAL_OK);
    assert_true(j[1] < 1e-12);
    free(work);
    free(grp);
    eigcal_lineset_free(&ls);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_gradient_matches_finite_differences),
        cmocka_unit_test(test_hessian_exact_at_noise_free_solution),
        cmocka_unit_test(test_long_lines_derivatives_match_finite_differences),
        cmocka_unit_test(test_costs_vanish_at_truth),
        cmocka_unit_test(test_line_moment_matches_j1),
        cmocka_unit_test(test_workspace_macro_and_too_small),
        cmocka_unit_test(test_bad_points_reported),
        cmocka_unit_test(test_single_line_group_left_out),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
