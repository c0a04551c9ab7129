/*
 * test_model.c: the lens model of eigcal/model.h by properties and finite differences.
 *
 * Random but valid lenses (fixed seed) for every base projection and degrees 0..8: f0 = 150,
 * f in [120, 200], (u0, v0) within 5 px of (320, 240), |a_k| <= 0.02 / k^2. Image points are
 * drawn in random directions at r in [0.5, 0.9] r_use, r_use = min(r_max, 400 px) (r_max from
 * eigcal_model_limits, 400 px the half diagonal of a 640x480 frame: far past it a lens with a
 * large positive a_8 has theta within 1e-3 of pi), and at r = 1e-6 px.
 *
 * Analytic derivatives are compared with central differences, divided by the step actually
 * taken. Steps: 1e-6 of u0, v0 and f; for a_k (at most 1e-7) the step that turns theta by
 * 1e-7 rad for the ray and weight, or moves r by 1e-6 r for the radius. A fixed 1e-7 fails
 * both ways: at rho = 2.4, k = 8 it moves s = f0 P(rho) / f by ~1, and near theta = pi it
 * turns theta by < 1e-9, where the rounding of theta (4e-16) alone costs 1e-6. The bound is
 *   ||D_fd - D|| <= 1e-6 ||D||   (Frobenius, over all parameters)
 * and, away from the principal point (r > 1e-3 px), the same within each group
 * (u0 v0 | f | a_1..a_K) against max(||D_group||, 1e-4 ||D||), so that a wrong u0 column
 * cannot hide behind the large a_k columns.
 */
#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <cmocka.h>

#include "eigcal/model.h"
#include "core/model_internal.h"
#include "rng.h"

#define DEG (EIGCAL_PI / 180.0)
#define TEST_DEGREE 8   /* degrees 0..TEST_DEGREE */
#define N_LENSES 20     /* random lenses per projection and degree */
#define N_FAR 40        /* points at r in [0.5, 0.9] r_use per lens */
#define N_TINY 4        /* points at r = 1e-6 px per lens */
#define R_IMAGE 400.0   /* px */
#define TOL_D 1e-6      /* derivatives against finite differences */

/* ---- fixed-seed PRNG (splitmix64, rng.h) ---- */

/* Uniform in [lo, hi). */
static double rng_uniform(struct tu_splitmix *g, double lo, double hi)
{
    return lo + (hi - lo) * ((double)(tu_splitmix_next(g) >> 11) / 9007199254740992.0);
}

/* ---- lenses and points ---- */

static void random_model(struct tu_splitmix *g, int proj, int degree, struct eigcal_model *m)
{
    int k;
    double u0 = rng_uniform(g, 315.0, 325.0), v0 = rng_uniform(g, 235.0, 245.0);
    assert_int_equal(eigcal_model_init(m, proj, 150.0, u0, v0, rng_uniform(g, 120.0, 200.0)),
                     EIGCAL_OK);
    assert_int_equal(eigcal_model_set_degree(m, degree), EIGCAL_OK);
    for (k = 1; k <= degree; k++)
        m->a[k - 1] = 0.02 / (double)(k * k) * rng_uniform(g, -1.0, 1.0);
    assert_int_equal(eigcal_model_check(m), EIGCAL_OK);
}

/* The random lenses of a test: n per projection and degree 0..TEST_DEGREE, projection by
 * projection, drawn from g in turn with what the test draws between them. */
struct lens_iter {
    struct tu_splitmix *g;
    int n;    /* lenses per projection and degree */
    int done; /* lenses drawn so far */
};

/* The next lens into *m (random_model); 0 when every one was drawn. */
static int next_lens(struct lens_iter *it, struct eigcal_model *m)
{
    int per_proj = (TEST_DEGREE + 1) * it->n;
    if (it->done >= EIGCAL_PROJ_COUNT * per_proj)
        return 0;
    random_model(it->g, it->done / per_proj, it->done % per_proj / it->n, m);
    it->done++;
    return 1;
}

/* A lens of degree 0 with f0 = 150 at the centre (320, 240) of a 640x480 image. */
static void centred_lens(struct eigcal_model *m, int proj, double f)
{
    assert_int_equal(eigcal_model_init(m, proj, 150.0, 320.0, 240.0, f), EIGCAL_OK);
}

/* min(r_max, R_IMAGE); r_max, theta_max optional. */
static double usable_radius(const struct eigcal_model *m, double *r_max, double *theta_max)
{
    double t, r;
    assert_int_equal(eigcal_model_limits(m, &t, &r), EIGCAL_OK);
    assert_true(r > 0.0 && t > 0.0);
    if (r_max) *r_max = r;
    if (theta_max) *theta_max = t;
    return r < R_IMAGE ? r : R_IMAGE;
}

/* Point i of a lens: the first N_TINY at r = 1e-6 px, the rest at r in [0.5, 0.9] r_use. */
static void lens_point(struct tu_splitmix *g, const struct eigcal_model *m, double r_use, int i,
                       double *x, double *y)
{
    double r = i < N_TINY ? 1e-6 : rng_uniform(g, 0.5, 0.9) * r_use;
    double phi = rng_uniform(g, -EIGCAL_PI, EIGCAL_PI);
    *x = m->u0 + r * cos(phi);
    *y = m->v0 + r * sin(phi);
}

static void describe_model(const struct eigcal_model *m)
{
    int k;
    print_message("model: %s K=%d f0=%.17g u0=%.17g v0=%.17g f=%.17g a =",
                  eigcal_projection_name(m->projection), m->degree, m->f0, m->u0, m->v0, m->f);
    for (k = 0; k < m->degree; k++) print_message(" %.17g", m->a[k]);
    print_message("\n");
}

/* The model with parameter j moved by delta (through get/set_params); *cj receives the moved
 * value, so that differences divide by the step actually taken. */
static struct eigcal_model perturbed(const struct eigcal_model *m, int j, double delta, double *cj)
{
    struct eigcal_model q = *m;
    double c[EIGCAL_MAX_PARAMS];
    eigcal_model_get_params(m, c);
    c[j] += delta;
    *cj = c[j];
    eigcal_model_set_params(&q, c);
    return q;
}

/* P'(rho) = 1 + sum (2k+1) a_k rho^(2k), written out here to size steps independently. */
static double poly_slope(const struct eigcal_model *m, double rho)
{
    double d = 1.0;
    int k;
    for (k = 1; k <= m->degree; k++)
        d += (double)(2 * k + 1) * m->a[k - 1] * pow(rho, (double)(2 * k));
    return d;
}

/* The finite-difference step of parameter j for the ray and weight at r: 1e-6 of u0, v0, f;
 * for a_k the step that turns theta by 1e-7 rad (d theta / d a_k = f0 rho^(2k+1) / (f h')),
 * at most 1e-7. Near theta = pi a fixed step in a_k turns theta by less than 1e-9 and the
 * rounding of theta (4e-16) alone then spoils the difference quotient at 1e-6. */
static double ray_step(const struct eigcal_model *m, int j, double r)
{
    double rho = r / m->f0, t, h;
    if (j == 0) return 1e-6 * fabs(m->u0);
    if (j == 1) return 1e-6 * fabs(m->v0);
    if (j == 2) return 1e-6 * m->f;
    assert_int_equal(eigcal_model_theta(m, r, &t, NULL), EIGCAL_OK);
    h = 1e-7 * m->f * eigcal_projection_dh(m->projection, t) /
        (m->f0 * pow(rho, (double)(2 * (j - 2) + 1)));
    return h < 1e-7 ? h : 1e-7;
}

/* The step for radius at r: f by 1e-6 of itself, a_k so that r moves by 1e-6 r
 * (d r / d a_k = -f0 rho^(2k+1) / P'), at most 1e-7. */
static double radius_step(const struct eigcal_model *m, int j, double r)
{
    double rho = r / m->f0, h;
    if (j == 2) return 1e-6 * m->f;
    h = 1e-6 * r * poly_slope(m, rho) / (m->f0 * pow(rho, (double)(2 * (j - 2) + 1)));
    return h < 1e-7 ? h : 1e-7;
}

static double radius_of(const struct eigcal_model *m, double x, double y)
{
    return hypot(x - m->u0, y - m->v0);
}

/* ---- derivative comparison ---- */

struct fd_worst {
    double total, group; /* worst relative errors */
    long count;
};

/* an, fd: ncomp values per parameter, P parameters (an[ncomp*j + i]). Returns 1 when within
 * the bounds of the file comment (the group bound only when grouped); folds the errors into *w.
 * Near the principal point the groups are not compared: there the u0, v0 and a_k derivatives
 * vanish and what is left of them is rounding. */
static int compare_derivatives(int ncomp, int P, const double *an, const double *fd,
                               int grouped, struct fd_worst *w)
{
    double n_all = 0.0, e_all = 0.0, n_g[3] = {0, 0, 0}, e_g[3] = {0, 0, 0}, rel, relg = 0.0;
    int i, j, g;
    for (j = 0; j < P; j++) {
        g = j < 2 ? 0 : (j == 2 ? 1 : 2);
        for (i = 0; i < ncomp; i++) {
            double a = an[ncomp * j + i], d = fd[ncomp * j + i] - a;
            n_g[g] += a * a;
            e_g[g] += d * d;
        }
    }
    for (g = 0; g < 3; g++) {
        n_all += n_g[g];
        e_all += e_g[g];
    }
    n_all = sqrt(n_all);
    rel = n_all > 0.0 ? sqrt(e_all) / n_all : sqrt(e_all);
    for (g = 0; g < 3 && grouped; g++) {
        double ref = sqrt(n_g[g]) > 1e-4 * n_all ? sqrt(n_g[g]) : 1e-4 * n_all;
        double r = ref > 0.0 ? sqrt(e_g[g]) / ref : sqrt(e_g[g]);
        if (r > relg) relg = r;
    }
    if (rel > w->total) w->total = rel;
    if (relg > w->group) w->group = relg;
    w->count++;
    if (!(rel <= TOL_D && relg <= TOL_D)) {
        print_message("derivative mismatch: relative %.3g, worst group %.3g\n", rel, relg);
        for (j = 0; j < P; j++) {
            print_message("  c%-2d analytic", j);
            for (i = 0; i < ncomp; i++) print_message(" %.10g", an[ncomp * j + i]);
            print_message("   fd");
            for (i = 0; i < ncomp; i++) print_message(" %.10g", fd[ncomp * j + i]);
            print_message("\n");
        }
        return 0;
    }
    return 1;
}

/* ---- ray and its Jacobian ---- */

/* The ray Jacobian at (x, y) against central differences in every parameter. */
static int check_ray_jacobian(const struct eigcal_model *m, double x, double y, struct fd_worst *w)
{
    double ray[3], jac[3 * EIGCAL_MAX_PARAMS], fd[3 * EIGCAL_MAX_PARAMS];
    double r = radius_of(m, x, y);
    int P = eigcal_model_nparams(m), i, j;
    assert_int_equal(eigcal_model_ray(m, x, y, ray, jac), EIGCAL_OK);
    for (j = 0; j < P; j++) {
        double h = ray_step(m, j, r), rp[3], rm[3], cp, cm;
        struct eigcal_model mp = perturbed(m, j, h, &cp), mm = perturbed(m, j, -h, &cm);
        assert_int_equal(eigcal_model_ray(&mp, x, y, rp, NULL), EIGCAL_OK);
        assert_int_equal(eigcal_model_ray(&mm, x, y, rm, NULL), EIGCAL_OK);
        for (i = 0; i < 3; i++) fd[3 * j + i] = (rp[i] - rm[i]) / (cp - cm);
    }
    return compare_derivatives(3, P, jac, fd, r > 1e-3, w);
}

/* A property of model m at image point (x, y): 1 when it holds; worst deviations into *w. */
typedef int (*point_check)(const struct eigcal_model *m, double x, double y, struct fd_worst *w);

/* check at points 0..npoints-1 (lens_point) of N_LENSES random lenses of every projection and
 * degree 0..TEST_DEGREE, drawn from the seed; a failure describes the model and the point. */
static void check_lens_points(uint64_t seed, int npoints, point_check check, struct fd_worst *w)
{
    struct tu_splitmix g = {seed};
    struct lens_iter it = {&g, N_LENSES, 0};
    struct eigcal_model m;
    int i, ok;
    while (next_lens(&it, &m)) {
        double r_use, x, y;
        r_use = usable_radius(&m, NULL, NULL);
        for (i = 0; i < npoints; i++) {
            lens_point(&g, &m, r_use, i, &x, &y);
            ok = check(&m, x, y, w);
            if (!ok) {
                describe_model(&m);
                print_message("point (%.17g, %.17g), r = %.17g\n", x, y,
                              radius_of(&m, x, y));
            }
            assert_true(ok);
        }
    }
}

/* check_lens_points with a fresh tally, then the worst deviations printed as "what vs central
 * differences" over the count of units checked. */
static void check_lens_points_report(uint64_t seed, int npoints, point_check check,
                                     const char *what, const char *units)
{
    struct fd_worst w = {0, 0, 0};
    check_lens_points(seed, npoints, check, &w);
    print_message("  %s vs central differences, %ld %s: worst %.3g overall, %.3g per group\n",
                  what, w.count, units, w.total, w.group);
}

/* The ray Jacobian equals central differences of the ray, all projections, degrees 0..8. */
static void test_ray_jacobian_matches_finite_differences(void **state)
{
    (void)state;
    check_lens_points_report(11u, N_TINY + N_FAR, check_ray_jacobian, "ray Jacobian", "points");
}

/* dw of eigcal_model_ray_weight at (x, y) against central differences of w. */
static int check_ray_weight(const struct eigcal_model *m, double x, double y, struct fd_worst *wst)
{
    double w, dw[EIGCAL_MAX_PARAMS], fd[EIGCAL_MAX_PARAMS];
    double r = radius_of(m, x, y);
    int P = eigcal_model_nparams(m), j, ok;
    assert_int_equal(eigcal_model_ray_weight(m, x, y, &w, dw), EIGCAL_OK);
    assert_true(w > 0.0 && isfinite(w));
    for (j = 0; j < P; j++) {
        double h = ray_step(m, j, r), wp, wm, cp, cm;
        struct eigcal_model mp = perturbed(m, j, h, &cp), mm = perturbed(m, j, -h, &cm);
        assert_int_equal(eigcal_model_ray_weight(&mp, x, y, &wp, NULL), EIGCAL_OK);
        assert_int_equal(eigcal_model_ray_weight(&mm, x, y, &wm, NULL), EIGCAL_OK);
        fd[j] = (wp - wm) / (cp - cm);
    }
    ok = compare_derivatives(1, P, dw, fd, r > 1e-3, wst);
    if (!ok)
        print_message("w = %.17g\n", w);
    return ok;
}

/* dw of eigcal_model_ray_weight equals central differences of w. */
static void test_ray_weight_derivative_matches_finite_differences(void **state)
{
    (void)state;
    check_lens_points_report(12u, N_TINY + N_FAR, check_ray_weight, "ray weight dw", "points");
}

/* The fit's point record (eigcal_model_ray_fit): its ray and rank-2 Jacobian (column c =
 * alpha_c g + beta_c t) as arrays, and its weight and weight derivatives. */
static void ray_fit_arrays(const struct eigcal_model *m, double x, double y, double ray[3],
                           double *jac, double *w, double *dw)
{
    double rec[EIGCAL_FIT_REC_FIXED + 2 * EIGCAL_MAX_PARAMS];
    int P = eigcal_model_nparams(m), c;
    assert_int_equal(eigcal_model_ray_fit(m, x, y, EIGCAL_FIT_WEIGHT | EIGCAL_FIT_DERIV, rec), EIGCAL_OK);
    ray[0] = rec[0] * rec[2];
    ray[1] = rec[1] * rec[2];
    ray[2] = rec[3];
    for (c = 0; c < P; c++) {
        const double alpha = c == 0 ? -rec[1] : (c == 1 ? rec[0] : 0.0);
        const double beta = rec[EIGCAL_FIT_REC_FIXED + c];
        jac[3 * c + 0] = alpha * rec[4] * rec[1] + beta * rec[0] * rec[3];
        jac[3 * c + 1] = -alpha * rec[4] * rec[0] + beta * rec[1] * rec[3];
        jac[3 * c + 2] = -beta * rec[2];
        dw[c] = rec[EIGCAL_FIT_REC_FIXED + P + c];
    }
    *w = rec[5];
}

/* Worst deviations of the fit's record from the public functions. */
struct fit_worst {
    double ray, jac, w, dw;
};

static double rel_dist(int n, const double *a, const double *b, double floor)
{
    double e = 0.0, q = 0.0;
    int i;
    for (i = 0; i < n; i++) {
        e += (a[i] - b[i]) * (a[i] - b[i]);
        q += b[i] * b[i];
    }
    return sqrt(e) / fmax(sqrt(q), floor);
}

/* eigcal_model_ray_fit at (x, y): its Jacobian and weight derivatives against central
 * differences of its own ray and weight, and all its values against eigcal_model_ray and
 * eigcal_model_ray_weight (within 1e-12: the host's stereographic rays are algebraic, and
 * near theta = pi the libm path loses more to the rounding of theta; worst seen 1.1e-13). */
static int check_ray_fit_at(const struct eigcal_model *m, double x, double y, struct fd_worst *wst,
                            struct fit_worst *fw)
{
    double ray[3], jac[3 * EIGCAL_MAX_PARAMS], w, dw[EIGCAL_MAX_PARAMS];
    double ray0[3], jac0[3 * EIGCAL_MAX_PARAMS], w0, dw0[EIGCAL_MAX_PARAMS];
    double fd[3 * EIGCAL_MAX_PARAMS], fdw[EIGCAL_MAX_PARAMS], e[4];
    double r = radius_of(m, x, y);
    int P = eigcal_model_nparams(m), i, j, ok = 1;
    ray_fit_arrays(m, x, y, ray, jac, &w, dw);
    assert_int_equal(eigcal_model_ray(m, x, y, ray0, jac0), EIGCAL_OK);
    assert_int_equal(eigcal_model_ray_weight(m, x, y, &w0, dw0), EIGCAL_OK);
    if (r > 1e-3) { /* at r = 1e-6 px the steps of ray_step are larger than r */
        for (j = 0; j < P; j++) {
            double h = ray_step(m, j, r), rp[3], rm[3], jt[3 * EIGCAL_MAX_PARAMS], wp, wm, dt[EIGCAL_MAX_PARAMS], cp, cm;
            struct eigcal_model mp = perturbed(m, j, h, &cp), mm = perturbed(m, j, -h, &cm);
            ray_fit_arrays(&mp, x, y, rp, jt, &wp, dt);
            ray_fit_arrays(&mm, x, y, rm, jt, &wm, dt);
            for (i = 0; i < 3; i++) fd[3 * j + i] = (rp[i] - rm[i]) / (cp - cm);
            fdw[j] = (wp - wm) / (cp - cm);
        }
        ok = compare_derivatives(3, P, jac, fd, 1, wst) && compare_derivatives(1, P, dw, fdw, 1, wst);
    }
    e[0] = rel_dist(3, ray, ray0, 1.0);
    e[1] = rel_dist(3 * P, jac, jac0, 0.0);
    e[2] = fabs(w - w0) / w0;
    e[3] = rel_dist(P, dw, dw0, 0.0);
    if (e[0] > fw->ray) fw->ray = e[0];
    if (e[1] > fw->jac) fw->jac = e[1];
    if (e[2] > fw->w) fw->w = e[2];
    /* near the principal point dS/dr = (cos theta' r - sin) / r^2 cancels: an ulp of the sine
     * is 1e-8 of dw at r = 1e-6 px (the tolerance of test_ray_principal_point_limit there) */
    if (r > 1e-3 && e[3] > fw->dw) fw->dw = e[3];
    if (!(e[0] <= 1e-14 && e[1] <= 1e-12 && e[2] <= 1e-12 && e[3] <= (r > 1e-3 ? 1e-12 : 1e-6))) {
        print_message("ray_fit vs ray/ray_weight: ray %.3g jac %.3g w %.3g dw %.3g\n", e[0], e[1], e[2], e[3]);
        ok = 0;
    }
    return ok;
}

static struct fit_worst fit_worst_seen;

static int check_ray_fit(const struct eigcal_model *m, double x, double y, struct fd_worst *wst)
{
    return check_ray_fit_at(m, x, y, wst, &fit_worst_seen) &&
           check_ray_fit_at(m, m->u0, m->v0, wst, &fit_worst_seen);
}

/* The two-step record (EIGCAL_FIT_BASE, then eigcal_fit_factors2 on the point with the
 * principal point, and the point mirrored with itself) against the one-step record of
 * EIGCAL_FIT_DERIV, with and without the pixel weight: the same fixed part bit for bit, and
 * beta and dw from the factors (beta_(2+k) = t2^k B, dw_(2+k) = t2^k ((2k+1) E + F)) within a
 * few ulps of the vector's length (worst seen printed). */
static double factors_worst;

static int check_fit_factors(const struct eigcal_model *m, double x, double y, struct fd_worst *wst)
{
    enum { STRIDE = EIGCAL_FIT_REC_FIXED + 2 * EIGCAL_MAX_PARAMS + EIGCAL_FIT_BASE_DOUBLES };
    const double px[4] = {x, m->u0, 2.0 * m->u0 - x, 2.0 * m->u0 - x};
    const double py[4] = {y, m->v0, 2.0 * m->v0 - y, 2.0 * m->v0 - y};
    const int P = eigcal_model_nparams(m);
    struct eigcal_fit_consts fc;
    int what, i, k, ok = 1;
    (void)wst;
    eigcal_fit_consts(m, &fc);
    for (what = 0; what <= EIGCAL_FIT_WEIGHT; what++) {
        double two[4 * STRIDE], one[EIGCAL_FIT_REC_FIXED + 2 * EIGCAL_MAX_PARAMS];
        double fs[4][EIGCAL_FIT_FACTORS];
        lane2 ff[EIGCAL_FIT_FACTORS];
        for (i = 0; i < 4; i++)
            assert_int_equal(eigcal_model_ray_fit(m, px[i], py[i], what | EIGCAL_FIT_BASE, two + i * STRIDE), EIGCAL_OK);
        for (i = 0; i < 4; i += 2) {
            eigcal_fit_factors2(&fc, two + i * STRIDE, two + (i + 1) * STRIDE, what, ff);
            for (k = 0; k < EIGCAL_FIT_FACTORS; k++) l2_store(ff[k], &fs[i][k], &fs[i + 1][k]);
        }
        for (i = 0; i < 4; i++) {
            const double *f = fs[i];
            double beta[EIGCAL_MAX_PARAMS], dw[EIGCAL_MAX_PARAMS], tk = 1.0, eb, ed;
            assert_int_equal(eigcal_model_ray_fit(m, px[i], py[i], what | EIGCAL_FIT_DERIV, one), EIGCAL_OK);
            if (memcmp(one, two + i * STRIDE, EIGCAL_FIT_REC_FIXED * sizeof one[0]) != 0) {
                print_message("the fixed part differs from the one-step record (what %d, point %d)\n", what, i);
                ok = 0;
            }
            for (k = 0; k < 3; k++) {
                beta[k] = f[EIGCAL_FF_BETA + k];
                dw[k] = f[EIGCAL_FF_DW + k];
            }
            for (k = 1; k < P - 2; k++) {
                tk *= f[EIGCAL_FF_T2];
                beta[2 + k] = tk * f[EIGCAL_FF_B];
                dw[2 + k] = tk * ((double)(2 * k + 1) * f[EIGCAL_FF_E] + f[EIGCAL_FF_F]);
            }
            eb = rel_dist(P, beta, one + EIGCAL_FIT_REC_FIXED, DBL_MIN);
            ed = rel_dist(P, dw, one + EIGCAL_FIT_REC_FIXED + P, DBL_MIN);
            if (eb > factors_worst) factors_worst = eb;
            if (ed > factors_worst) factors_worst = ed;
            if (!(eb <= 1e-13 && ed <= 1e-13)) {
                print_message("factors vs the one-step record (what %d, point %d): beta %.3g dw %.3g\n", what, i, eb, ed);
                ok = 0;
            }
        }
    }
    return ok;
}

/* eigcal_fit_factors2 gives the derivatives of the records of EIGCAL_FIT_DERIV. */
static void test_fit_factors_match_one_step_record(void **state)
{
    struct fd_worst wst = {0, 0, 0};
    (void)state;
    check_lens_points(16u, N_TINY + N_FAR, check_fit_factors, &wst);
    print_message("  fit factors vs the one-step record: worst %.3g of the vector's length\n", factors_worst);
}

/* The fit's point record equals central differences and the public ray and weight. */
static void test_ray_fit_matches_ray_and_finite_differences(void **state)
{
    struct fd_worst wst = {0, 0, 0};
    (void)state;
    check_lens_points(15u, N_TINY + N_FAR, check_ray_fit, &wst);
    print_message("  fit record vs central differences, %ld points: worst %.3g overall, %.3g per "
                  "group; vs eigcal_model_ray/_weight: ray %.3g, Jacobian %.3g, w %.3g, dw %.3g (r > 1e-3 px)\n",
                  wst.count, wst.total, wst.group, fit_worst_seen.ray, fit_worst_seen.jac,
                  fit_worst_seen.w, fit_worst_seen.dw);
}

/* The weight equals 2 / (|dm/dx|^2 + |dm/dy|^2) with dm/dx, dm/dy by differences of the ray. */
static void test_ray_weight_matches_ray_stretch(void **state)
{
    /* central differences of the ray with steps of 1e-4 px */
    struct tu_splitmix g = {13u};
    struct lens_iter it = {&g, 1, 0};
    struct eigcal_model m;
    double worst = 0.0;
    int i, k;
    (void)state;
    while (next_lens(&it, &m)) {
        double r_use, x, y;
        r_use = usable_radius(&m, NULL, NULL);
        for (i = N_TINY; i < N_TINY + N_FAR; i++) {
            const double h = 1e-4;
            double w, q = 0.0, a[3], b[3], rel;
            lens_point(&g, &m, r_use, i, &x, &y);
            assert_int_equal(eigcal_model_ray_weight(&m, x, y, &w, NULL), EIGCAL_OK);
            assert_int_equal(eigcal_model_ray(&m, x + h, y, a, NULL), EIGCAL_OK);
            assert_int_equal(eigcal_model_ray(&m, x - h, y, b, NULL), EIGCAL_OK);
            for (k = 0; k < 3; k++) q += (a[k] - b[k]) * (a[k] - b[k]) / (4.0 * h * h);
            assert_int_equal(eigcal_model_ray(&m, x, y + h, a, NULL), EIGCAL_OK);
            assert_int_equal(eigcal_model_ray(&m, x, y - h, b, NULL), EIGCAL_OK);
            for (k = 0; k < 3; k++) q += (a[k] - b[k]) * (a[k] - b[k]) / (4.0 * h * h);
            rel = fabs(w - 2.0 / q) / w;
            if (rel > worst) worst = rel;
            assert_true(rel <= 1e-6);
        }
    }
    print_message("  ray weight vs 2 / stretch^2 of the ray: worst relative %.3g\n", worst);
}

/* The principal point gives (0, 0, 1), and Jacobian and weight are the limits at r = 1e-7 px. */
static void test_ray_principal_point_limit(void **state)
{
    struct tu_splitmix g = {14u};
    struct lens_iter it = {&g, 2, 0};
    struct eigcal_model m;
    double worst_j = 0.0, worst_w = 0.0;
    int i, j;
    (void)state;
    while (next_lens(&it, &m)) {
        double ray[3], J0[3 * EIGCAL_MAX_PARAMS], J[3 * EIGCAL_MAX_PARAMS];
        double w0, dw0[EIGCAL_MAX_PARAMS], w, dw[EIGCAL_MAX_PARAMS];
        int P;
        P = eigcal_model_nparams(&m);
        assert_int_equal(eigcal_model_ray(&m, m.u0, m.v0, ray, J0), EIGCAL_OK);
        assert_true(ray[0] == 0.0 && ray[1] == 0.0 && ray[2] == 1.0);
        assert_int_equal(eigcal_model_ray_weight(&m, m.u0, m.v0, &w0, dw0), EIGCAL_OK);
        /* w(0) = f^2 since theta'(0) = sin(theta)/r -> 1/f; dw/df = 2 f */
        assert_true(fabs(w0 - m.f * m.f) <= 1e-12 * m.f * m.f);
        assert_true(fabs(dw0[2] - 2.0 * m.f) <= 1e-12 * m.f);
        for (i = 0; i < 8; i++) {
            double phi = 2.0 * EIGCAL_PI * (double)i / 8.0 + 0.1, n = 0.0, e = 0.0, nw = 0.0,
                   ew = 0.0, x = m.u0 + 1e-7 * cos(phi), y = m.v0 + 1e-7 * sin(phi);
            assert_int_equal(eigcal_model_ray(&m, x, y, ray, J), EIGCAL_OK);
            assert_int_equal(eigcal_model_ray_weight(&m, x, y, &w, dw), EIGCAL_OK);
            for (j = 0; j < 3 * P; j++) {
                n += J[j] * J[j];
                e += (J[j] - J0[j]) * (J[j] - J0[j]);
            }
            for (j = 0; j < P; j++) {
                nw += dw[j] * dw[j];
                ew += (dw[j] - dw0[j]) * (dw[j] - dw0[j]);
            }
            e = sqrt(e / n);
            ew = sqrt(ew / nw);
            if (e > worst_j) worst_j = e;
            if (ew > worst_w) worst_w = ew;
            if (!(e <= 1e-6 && ew <= 1e-6)) describe_model(&m);
            assert_true(e <= 1e-6);
            assert_true(ew <= 1e-6);
            assert_true(fabs(w - w0) <= 1e-6 * w0);
        }
    }
    print_message("  principal point vs r = 1e-7 px: Jacobian %.3g, dw %.3g (relative)\n",
                  worst_j, worst_w);
}

/* ---- theta, radius, projection ---- */

/* Unit rays; theta and radius inverse, radius_bounded equal to radius, dtheta_dr by differences. */
static void test_theta_radius_inverse(void **state)
{
    /* bounds: | |ray| - 1 | <= 1e-15, 1e-9 px for the radii, 1e-6 relative for dtheta_dr */
    struct tu_splitmix g = {15u};
    struct lens_iter it = {&g, N_LENSES, 0};
    struct eigcal_model m;
    double worst_u = 0.0, worst_inv = 0.0, worst_b = 0.0, worst_d = 0.0;
    int i;
    (void)state;
    while (next_lens(&it, &m)) {
        double r_max, r_use;
        r_use = usable_radius(&m, &r_max, NULL);
        for (i = 0; i < N_TINY + N_FAR; i++) {
            double x, y, r, ray[3], t, dt, r2, r3, tp, tm, h, e;
            lens_point(&g, &m, r_use, i, &x, &y);
            r = radius_of(&m, x, y);
            assert_int_equal(eigcal_model_ray(&m, x, y, ray, NULL), EIGCAL_OK);
            e = fabs(sqrt(ray[0] * ray[0] + ray[1] * ray[1] + ray[2] * ray[2]) - 1.0);
            if (e > worst_u) worst_u = e;
            assert_true(e <= 1e-15);
            assert_int_equal(eigcal_model_theta(&m, r, &t, &dt), EIGCAL_OK);
            assert_true(fabs(acos(ray[2]) - t) <= 1e-7 || fabs(cos(t) - ray[2]) <= 1e-15);
            assert_int_equal(eigcal_model_radius(&m, t, &r2), EIGCAL_OK);
            assert_int_equal(eigcal_model_radius_bounded(&m, t, r_max, &r3), EIGCAL_OK);
            e = fabs(r2 - r);
            if (e > worst_inv) worst_inv = e;
            if (e > 1e-9) {
                describe_model(&m);
                print_message("r = %.17g theta = %.17g radius = %.17g\n", r, t, r2);
            }
            assert_true(e <= 1e-9);
            e = fabs(r3 - r2);
            if (e > worst_b) worst_b = e;
            assert_true(e <= 1e-9);
            h = r < 1e-3 ? 0.1 * r : 1e-6 * r;
            assert_int_equal(eigcal_model_theta(&m, r + h, &tp, NULL), EIGCAL_OK);
            assert_int_equal(eigcal_model_theta(&m, r - h, &tm, NULL), EIGCAL_OK);
            e = fabs((tp - tm) / (2.0 * h) - dt) / dt;
            if (e > worst_d) worst_d = e;
            assert_true(e <= 1e-6);
        }
    }
    print_message("  | |ray| - 1 | %.3g; |radius(theta(r)) - r| %.3g px; |bounded - radius| "
                  "%.3g px; dtheta_dr %.3g relative\n", worst_u, worst_inv, worst_b, worst_d);
}

/* ray(project(X)) - X/|X| for one direction; also checks project_bounded agrees. */
static double round_trip_error(const struct eigcal_model *m, double r_max, double theta,
                               double phi, double len)
{
    double X[3], x, y, xb, yb, ray[3], e = 0.0;
    int k;
    X[0] = len * sin(theta) * cos(phi);
    X[1] = len * sin(theta) * sin(phi);
    X[2] = len * cos(theta);
    assert_int_equal(eigcal_model_project(m, X, &x, &y), EIGCAL_OK);
    assert_int_equal(eigcal_model_project_bounded(m, X, r_max, &xb, &yb), EIGCAL_OK);
    assert_true(fabs(xb - x) <= 1e-9 && fabs(yb - y) <= 1e-9);
    assert_int_equal(eigcal_model_ray(m, x, y, ray, NULL), EIGCAL_OK);
    for (k = 0; k < 3; k++) {
        double d = fabs(ray[k] - X[k] / len);
        if (d > e) e = d;
    }
    return e;
}

/* ray(project(X)) = X/|X| (1e-12) for random lenses, theta up to that of 0.99 r_use. */
static void test_project_ray_round_trip(void **state)
{
    struct tu_splitmix g = {16u};
    struct lens_iter it = {&g, N_LENSES, 0};
    struct eigcal_model m;
    double worst = 0.0;
    int i;
    (void)state;
    while (next_lens(&it, &m)) {
        double r_max, r_use, t_hi;
        r_use = usable_radius(&m, &r_max, NULL);
        assert_int_equal(eigcal_model_theta(&m, 0.99 * r_use, &t_hi, NULL), EIGCAL_OK);
        for (i = 0; i < 50; i++) {
            double t = i == 0 ? 1e-9 : (i == 1 ? t_hi : rng_uniform(&g, 0.0, t_hi));
            double e = round_trip_error(&m, r_max, t, rng_uniform(&g, -EIGCAL_PI, EIGCAL_PI),
                                        rng_uniform(&g, 0.1, 10.0));
            if (e > worst) worst = e;
            if (e > 1e-12) {
                describe_model(&m);
                print_message("theta = %.17g: error %.3g\n", t, e);
            }
            assert_true(e <= 1e-12);
        }
    }
    print_message("  ray(project(X)) vs X/|X|, random lenses: worst %.3g\n", worst);
}

/* ray(project(X)) = X/|X| past 90 degrees: equidistant 190 and equisolid 200 degree lenses. */
static void test_project_ray_round_trip_beyond_90_degrees(void **state)
{
    /* 95 deg at r = 300 px and 100 deg at r = 480 px; theta to the nominal limit, then on to
     * 0.99 theta_max */
    struct tu_splitmix g = {17u};
    struct eigcal_model m[2];
    const double nominal[2] = {95.0 * DEG, 100.0 * DEG}, r_nominal[2] = {300.0, 480.0};
    double worst = 0.0;
    int l, i;
    (void)state;
    assert_int_equal(eigcal_model_init(&m[0], EIGCAL_PROJ_EQUIDISTANT, 150.0, 318.2, 241.9,
                                       300.0 / (95.0 * DEG)), EIGCAL_OK);
    assert_int_equal(eigcal_model_init(&m[1], EIGCAL_PROJ_EQUISOLID,
                                       eigcal_model_default_f0(1024, 1024), 531.5, 505.5,
                                       480.0 / (2.0 * sin(50.0 * DEG))), EIGCAL_OK);
    for (l = 0; l < 2; l++) {
        double r_max, t_max, r;
        (void)usable_radius(&m[l], &r_max, &t_max);
        assert_true(t_max > nominal[l]);
        assert_int_equal(eigcal_model_radius(&m[l], nominal[l], &r), EIGCAL_OK);
        assert_true(fabs(r - r_nominal[l]) <= 1e-9);
        for (i = 0; i <= 2000; i++) {
            double t = i < 1000 ? nominal[l] * (double)i / 1000.0
                                : nominal[l] + (0.99 * t_max - nominal[l]) *
                                                   (double)(i - 1000) / 1000.0;
            double e = round_trip_error(&m[l], r_max, t, rng_uniform(&g, -EIGCAL_PI, EIGCAL_PI), 2.5);
            if (e > worst) worst = e;
            if (e > 1e-12) print_message("lens %d theta = %.17g deg: error %.3g\n", l, t / DEG, e);
            assert_true(e <= 1e-12);
        }
    }
    print_message("  ray(project(X)) vs X/|X|, 190/200 degree lenses: worst %.3g\n", worst);
}

/* The axis maps to (u0, v0); zero and backward directions and r_max <= 0 are rejected. */
static void test_project_special_directions(void **state)
{
    struct eigcal_model m;
    const double fwd[3] = {0.0, 0.0, 3.0}, zero[3] = {0.0, 0.0, 0.0}, back[3] = {0.0, 0.0, -1.0};
    double x, y;
    (void)state;
    assert_int_equal(eigcal_model_init(&m, EIGCAL_PROJ_EQUIDISTANT, 150.0, 320.5, 240.5, 150.0),
                     EIGCAL_OK);
    assert_int_equal(eigcal_model_project(&m, fwd, &x, &y), EIGCAL_OK);
    assert_true(x == 320.5 && y == 240.5);
    assert_int_equal(eigcal_model_project(&m, zero, &x, &y), EIGCAL_EINVAL);
    assert_int_equal(eigcal_model_project(&m, back, &x, &y), EIGCAL_EDOMAIN);
    assert_int_equal(eigcal_model_project_bounded(&m, fwd, 0.0, &x, &y), EIGCAL_EINVAL);
    assert_int_equal(eigcal_model_project_bounded(&m, fwd, -1.0, &x, &y), EIGCAL_EINVAL);
}

/* ---- limits ---- */

/* Stereographic a1 = -0.05: the branch ends at P' = 1 + 3 a1 rho^2 = 0; beyond is EDOMAIN. */
static void test_limits_stereographic_cubic_branch_end(void **state)
{
    struct eigcal_model m;
    const double rho_end = sqrt(1.0 / 0.15), f = 146.5;
    double t_max, r_max, t_exp, r, ray[3], w, X[3], x, y;
    (void)state;
    centred_lens(&m, EIGCAL_PROJ_STEREOGRAPHIC, f);
    assert_int_equal(eigcal_model_set_degree(&m, 1), EIGCAL_OK);
    m.a[0] = -0.05;
    assert_int_equal(eigcal_model_limits(&m, &t_max, &r_max), EIGCAL_OK);
    print_message("  r_max %.17g (expected %.17g), theta_max %.12g deg\n", r_max, 150.0 * rho_end,
                  t_max / DEG);
    assert_true(fabs(r_max - 150.0 * rho_end) <= 1e-6 * 150.0 * rho_end);
    t_exp = 2.0 * atan(0.5 * 150.0 * (rho_end - 0.05 * rho_end * rho_end * rho_end) / f);
    assert_true(fabs(t_max - t_exp) <= 1e-6 * t_exp);

    /* inside: fine; the last point of the branch maps back near r_max */
    assert_int_equal(eigcal_model_radius(&m, t_max * (1.0 - 1e-6), &r), EIGCAL_OK);
    assert_true(r <= r_max && r > 0.99 * r_max);
    assert_int_equal(eigcal_model_ray(&m, 320.0 + 0.99 * r_max, 240.0, ray, NULL), EIGCAL_OK);

    /* beyond theta_max */
    assert_int_equal(eigcal_model_radius(&m, t_max + 1e-3, &r), EIGCAL_EDOMAIN);
    assert_int_equal(eigcal_model_radius(&m, t_max + 0.3, &r), EIGCAL_EDOMAIN);
    assert_int_equal(eigcal_model_radius(&m, 179.0 * DEG, &r), EIGCAL_EDOMAIN);
    assert_int_equal(eigcal_model_radius_bounded(&m, t_max + 1e-3, r_max, &r), EIGCAL_EDOMAIN);
    assert_int_equal(eigcal_model_radius_jacobian(&m, t_max + 1e-3, ray), EIGCAL_EDOMAIN);
    X[0] = sin(t_max + 1e-3);
    X[1] = 0.0;
    X[2] = cos(t_max + 1e-3);
    assert_int_equal(eigcal_model_project(&m, X, &x, &y), EIGCAL_EDOMAIN);
    assert_int_equal(eigcal_model_project_bounded(&m, X, r_max, &x, &y), EIGCAL_EDOMAIN);

    /* beyond r_max */
    assert_int_equal(eigcal_model_ray(&m, 320.0 + 1.01 * r_max, 240.0, ray, NULL), EIGCAL_EDOMAIN);
    assert_int_equal(eigcal_model_ray(&m, 320.0, 240.0 - 1.5 * r_max, ray, NULL), EIGCAL_EDOMAIN);
    assert_int_equal(eigcal_model_ray_weight(&m, 320.0 + 1.01 * r_max, 240.0, &w, NULL),
                     EIGCAL_EDOMAIN);
    assert_int_equal(eigcal_model_theta(&m, 1.01 * r_max, &r, NULL), EIGCAL_EDOMAIN);

    /* negative arguments */
    assert_int_equal(eigcal_model_radius(&m, -0.1, &r), EIGCAL_EDOMAIN);
    assert_int_equal(eigcal_model_radius_bounded(&m, -0.1, r_max, &r), EIGCAL_EDOMAIN);
    assert_int_equal(eigcal_model_theta(&m, -1.0, &r, NULL), EIGCAL_EDOMAIN);
}

/* Orthographic degree 0: the branch ends at theta = 90 degrees, r = f. */
static void test_limits_orthographic_ninety_degrees(void **state)
{
    struct eigcal_model m;
    double t_max, r_max, r, ray[3];
    (void)state;
    centred_lens(&m, EIGCAL_PROJ_ORTHOGRAPHIC, 170.0);
    assert_int_equal(eigcal_model_limits(&m, &t_max, &r_max), EIGCAL_OK);
    print_message("  orthographic: theta_max = 90 deg %+.3g rad, r_max = f %+.3g px\n",
                  t_max - 0.5 * EIGCAL_PI, r_max - 170.0);
    /* r_max sits 1e-12 (relative) inside the branch end, and theta = asin(s) turns that into
     * pi/2 - sqrt(2e-12) = pi/2 - 1.4e-6 */
    assert_true(fabs(t_max - 0.5 * EIGCAL_PI) <= 1e-5);
    assert_true(t_max < 0.5 * EIGCAL_PI);
    assert_true(fabs(r_max - 170.0) <= 1e-9 * 170.0);
    assert_true(eigcal_projection_theta_limit(EIGCAL_PROJ_ORTHOGRAPHIC) == 0.5 * EIGCAL_PI);
    assert_int_equal(eigcal_model_radius(&m, 89.9 * DEG, &r), EIGCAL_OK);
    assert_true(fabs(r - 170.0 * sin(89.9 * DEG)) <= 1e-9);
    assert_int_equal(eigcal_model_radius(&m, 0.5 * EIGCAL_PI, &r), EIGCAL_EDOMAIN);
    assert_int_equal(eigcal_model_radius(&m, 100.0 * DEG, &r), EIGCAL_EDOMAIN);
    assert_int_equal(eigcal_model_ray(&m, 320.0 + 170.5, 240.0, ray, NULL), EIGCAL_EDOMAIN);
    assert_int_equal(eigcal_model_ray(&m, 320.0 + 169.5, 240.0, ray, NULL), EIGCAL_OK);
}

/* The base projections' own limits: pi, or pi/2 for orthographic and perspective. */
static void test_projection_theta_limit_values(void **state)
{
    (void)state;
    assert_true(eigcal_projection_theta_limit(EIGCAL_PROJ_STEREOGRAPHIC) == EIGCAL_PI);
    assert_true(eigcal_projection_theta_limit(EIGCAL_PROJ_EQUIDISTANT) == EIGCAL_PI);
    assert_true(eigcal_projection_theta_limit(EIGCAL_PROJ_EQUISOLID) == EIGCAL_PI);
    assert_true(eigcal_projection_theta_limit(EIGCAL_PROJ_ORTHOGRAPHIC) == 0.5 * EIGCAL_PI);
    assert_true(eigcal_projection_theta_limit(EIGCAL_PROJ_PERSPECTIVE) == 0.5 * EIGCAL_PI);
}

/* A lens increasing past the 1000 f0 search cap: theta beyond theta_max is EIGCAL_EDOMAIN. */
static void test_radius_beyond_search_cap_degree1(void **state)
{
    struct eigcal_model m;
    double t_max, r_max, t, r, X[3], x, y;
    (void)state;
    centred_lens(&m, EIGCAL_PROJ_STEREOGRAPHIC, 150.0);
    assert_int_equal(eigcal_model_set_degree(&m, 1), EIGCAL_OK);
    m.a[0] = 1e-9;
    assert_int_equal(eigcal_model_limits(&m, &t_max, &r_max), EIGCAL_OK);
    assert_true(fabs(r_max - 150.0 * 1000.0) <= 1e-6 * r_max);
    assert_true(t_max < EIGCAL_PI);
    t = 0.5 * (t_max + EIGCAL_PI);
    assert_int_equal(eigcal_model_radius(&m, t, &r), EIGCAL_EDOMAIN);
    assert_int_equal(eigcal_model_radius_bounded(&m, t, r_max, &r), EIGCAL_EDOMAIN);
    X[0] = sin(t);
    X[1] = 0.0;
    X[2] = cos(t);
    assert_int_equal(eigcal_model_project(&m, X, &x, &y), EIGCAL_EDOMAIN);
    assert_int_equal(eigcal_model_radius_bounded(&m, t_max * (1.0 - 1e-9), r_max, &r), EIGCAL_OK);
    assert_true(r <= r_max && r > 0.99 * r_max);
}

/* At the 1000 f0 search cap radius agrees with limits and radius_bounded (K = 0 and 1). */
static void test_radius_matches_limits_at_search_cap(void **state)
{
    /* Degree 0: theta between theta_max and the projection's limit must fail, as it does for
     * radius_bounded. Degree 1 (a1 = 1e-9, increasing past the cap): theta just inside
     * theta_max must succeed, as it does for radius_bounded. */
    static const int projs[2] = {EIGCAL_PROJ_STEREOGRAPHIC, EIGCAL_PROJ_PERSPECTIVE};
    struct eigcal_model m;
    double t_max, r_max, t, r, rb;
    int i, rc, rcb, bad = 0;
    (void)state;
    for (i = 0; i < 2; i++) {
        assert_int_equal(eigcal_model_init(&m, projs[i], 150.0, 320.0, 240.0, 150.0), EIGCAL_OK);
        assert_int_equal(eigcal_model_limits(&m, &t_max, &r_max), EIGCAL_OK);
        t = 0.5 * (t_max + eigcal_projection_theta_limit(projs[i]));
        assert_true(t > t_max);
        r = rb = -1.0;
        rc = eigcal_model_radius(&m, t, &r);
        rcb = eigcal_model_radius_bounded(&m, t, r_max, &rb);
        if (rc != EIGCAL_EDOMAIN || rcb != EIGCAL_EDOMAIN) {
            print_message("%s K=0: theta_max %.17g, r_max %.17g; theta %.17g: radius rc %d "
                          "(r %.17g), radius_bounded rc %d; expected EIGCAL_EDOMAIN from both\n",
                          eigcal_projection_name(projs[i]), t_max, r_max, t, rc, r, rcb);
            bad++;
        }
    }
    assert_int_equal(eigcal_model_set_degree(&m, 1), EIGCAL_OK);
    m.projection = EIGCAL_PROJ_STEREOGRAPHIC;
    m.a[0] = 1e-9;
    assert_int_equal(eigcal_model_limits(&m, &t_max, &r_max), EIGCAL_OK);
    t = t_max * (1.0 - 1e-9);
    r = rb = -1.0;
    rc = eigcal_model_radius(&m, t, &r);
    rcb = eigcal_model_radius_bounded(&m, t, r_max, &rb);
    if (rc != EIGCAL_OK || rcb != EIGCAL_OK || !(fabs(r - rb) <= 1e-9 * rb)) {
        print_message("stereographic K=1 a1=1e-9: theta_max %.17g, r_max %.17g; theta %.17g: "
                      "radius rc %d (r %.17g), radius_bounded rc %d (r %.17g); expected "
                      "EIGCAL_OK and equal r from both\n", t_max, r_max, t, rc, r, rcb, rb);
        bad++;
    }
    assert_int_equal(bad, 0);
}

/* ---- radius Jacobian ---- */

/* radius_jacobian at the angle of image point (x, y) against differences of radius in f and
 * a_k; zero in u0, v0. */
static int check_radius_jacobian(const struct eigcal_model *m, double x, double y,
                                 struct fd_worst *wst)
{
    double t, r, dr[EIGCAL_MAX_PARAMS], fd[EIGCAL_MAX_PARAMS];
    int P = eigcal_model_nparams(m), j, ok;
    assert_int_equal(eigcal_model_theta(m, radius_of(m, x, y), &t, NULL), EIGCAL_OK);
    assert_int_equal(eigcal_model_radius(m, t, &r), EIGCAL_OK);
    assert_int_equal(eigcal_model_radius_jacobian(m, t, dr), EIGCAL_OK);
    assert_true(dr[0] == 0.0 && dr[1] == 0.0);
    fd[0] = fd[1] = 0.0;
    for (j = 2; j < P; j++) {
        double h = radius_step(m, j, r), rp, rm, cp, cm;
        struct eigcal_model mp = perturbed(m, j, h, &cp), mm = perturbed(m, j, -h, &cm);
        assert_int_equal(eigcal_model_radius(&mp, t, &rp), EIGCAL_OK);
        assert_int_equal(eigcal_model_radius(&mm, t, &rm), EIGCAL_OK);
        fd[j] = (rp - rm) / (cp - cm);
    }
    ok = compare_derivatives(1, P, dr, fd, r > 1e-3, wst);
    if (!ok)
        print_message("theta = %.17g r = %.17g\n", t, r);
    return ok;
}

/* radius_jacobian equals differences of radius in f and a_k, and is zero in u0, v0. */
static void test_radius_jacobian_matches_finite_differences(void **state)
{
    (void)state;
    check_lens_points_report(18u, N_TINY + 8, check_radius_jacobian, "radius Jacobian", "angles");
}

/* h'(theta) of every base projection equals central differences of h. */
static void test_projection_dh_matches_finite_differences(void **state)
{
    int proj, i;
    (void)state;
    for (proj = 0; proj < EIGCAL_PROJ_COUNT; proj++) {
        double lim = eigcal_projection_theta_limit(proj);
        assert_true(eigcal_projection_h(proj, 0.0) == 0.0);
        assert_true(fabs(eigcal_projection_dh(proj, 0.0) - 1.0) <= 1e-15);
        for (i = 1; i < 100; i++) {
            double t = 0.95 * lim * (double)i / 100.0, h = 1e-6;
            double fd = (eigcal_projection_h(proj, t + h) - eigcal_projection_h(proj, t - h)) /
                        (2.0 * h);
            double d = eigcal_projection_dh(proj, t);
            assert_true(fabs(fd - d) <= 1e-6 * fabs(d));
        }
    }
    assert_true(isnan(eigcal_projection_h(EIGCAL_PROJ_COUNT, 0.5)));
    assert_true(isnan(eigcal_projection_dh(-1, 0.5)));
}

/* ---- argument checking ---- */

/* NaN and infinite arguments give EIGCAL_ENONFINITE from every entry point. */
static void test_nonfinite_arguments_rejected(void **state)
{
    struct eigcal_model m, bad;
    const double Xn[3] = {NAN, 0.0, 1.0}, Xi[3] = {0.0, 0.0, INFINITY};
    double ray[3], w, t, r, x, y, dr[EIGCAL_MAX_PARAMS];
    (void)state;
    centred_lens(&m, EIGCAL_PROJ_STEREOGRAPHIC, 150.0);
    assert_int_equal(eigcal_model_ray(&m, NAN, 240.0, ray, NULL), EIGCAL_ENONFINITE);
    assert_int_equal(eigcal_model_ray(&m, 320.0, INFINITY, ray, NULL), EIGCAL_ENONFINITE);
    assert_int_equal(eigcal_model_ray_weight(&m, NAN, 240.0, &w, NULL), EIGCAL_ENONFINITE);
    assert_int_equal(eigcal_model_ray_weight(&m, 320.0, -INFINITY, &w, NULL), EIGCAL_ENONFINITE);
    assert_int_equal(eigcal_model_theta(&m, NAN, &t, NULL), EIGCAL_ENONFINITE);
    assert_int_equal(eigcal_model_theta(&m, INFINITY, &t, NULL), EIGCAL_ENONFINITE);
    assert_int_equal(eigcal_model_radius(&m, NAN, &r), EIGCAL_ENONFINITE);
    assert_int_equal(eigcal_model_radius_bounded(&m, NAN, 300.0, &r), EIGCAL_ENONFINITE);
    assert_int_equal(eigcal_model_radius_jacobian(&m, NAN, dr), EIGCAL_ENONFINITE);
    assert_int_equal(eigcal_model_project(&m, Xn, &x, &y), EIGCAL_ENONFINITE);
    assert_int_equal(eigcal_model_project(&m, Xi, &x, &y), EIGCAL_ENONFINITE);
    assert_int_equal(eigcal_model_project_bounded(&m, Xn, 300.0, &x, &y), EIGCAL_ENONFINITE);
    assert_int_equal(eigcal_model_init(&bad, EIGCAL_PROJ_STEREOGRAPHIC, NAN, 320.0, 240.0, 150.0),
                     EIGCAL_ENONFINITE);
    assert_int_equal(eigcal_model_init(&bad, EIGCAL_PROJ_STEREOGRAPHIC, 150.0, NAN, 240.0, 150.0),
                     EIGCAL_ENONFINITE);
    assert_int_equal(eigcal_model_init(&bad, EIGCAL_PROJ_STEREOGRAPHIC, 150.0, 320.0, 240.0, NAN),
                     EIGCAL_ENONFINITE);
    bad = m;
    bad.v0 = NAN;
    assert_int_equal(eigcal_model_check(&bad), EIGCAL_ENONFINITE);
    assert_int_equal(eigcal_model_limits(&bad, &t, &r), EIGCAL_ENONFINITE);
    assert_int_equal(eigcal_model_ray(&bad, 320.0, 240.0, ray, NULL), EIGCAL_ENONFINITE);
    assert_int_equal(eigcal_model_radius(&bad, 0.5, &r), EIGCAL_ENONFINITE);
    bad = m;
    bad.degree = 2;
    bad.a[1] = INFINITY;
    assert_int_equal(eigcal_model_check(&bad), EIGCAL_ENONFINITE);
    assert_int_equal(eigcal_model_radius(&bad, 0.5, &r), EIGCAL_ENONFINITE);
}

/* A NaN f or a_k gives EIGCAL_ENONFINITE from the functions that do not call check. */
static void test_nonfinite_model_parameters_rejected(void **state)
{
    /* not EIGCAL_EDOMAIN, and never EIGCAL_OK with a made-up result */
    struct eigcal_model m, bad;
    const double X[3] = {0.3, 0.1, 1.0};
    double ray[3], w, t, r = 0.0, x = 0.0, y = 0.0;
    int which, i, rc[2][6];
    (void)state;
    centred_lens(&m, EIGCAL_PROJ_STEREOGRAPHIC, 150.0);
    assert_int_equal(eigcal_model_set_degree(&m, 1), EIGCAL_OK);
    m.a[0] = -0.01;
    for (which = 0; which < 2; which++) {
        bad = m;
        if (which == 0) bad.f = NAN; else bad.a[0] = NAN;
        rc[which][0] = eigcal_model_ray(&bad, 400.0, 300.0, ray, NULL);
        rc[which][1] = eigcal_model_ray_weight(&bad, 400.0, 300.0, &w, NULL);
        rc[which][2] = eigcal_model_theta(&bad, 100.0, &t, NULL);
        rc[which][3] = eigcal_model_radius_bounded(&bad, 0.5, 300.0, &r);
        rc[which][4] = eigcal_model_project_bounded(&bad, X, 300.0, &x, &y);
        rc[which][5] = eigcal_model_radius(&bad, 0.5, &r);
        print_message("  NaN %s: ray %d, ray_weight %d, theta %d, radius_bounded %d (r = %g), "
                      "project_bounded %d (x = %g), radius %d\n", which ? "a1" : "f",
                      rc[which][0], rc[which][1], rc[which][2], rc[which][3], r, rc[which][4], x,
                      rc[which][5]);
    }
    for (which = 0; which < 2; which++)
        for (i = 0; i < 6; i++) assert_int_equal(rc[which][i], EIGCAL_ENONFINITE);
}

/* eigcal_model_init rejects f <= 0, f0 <= 0 and unknown projections, and zeroes the rest. */
static void test_init_invalid_arguments(void **state)
{
    struct eigcal_model m;
    int k;
    (void)state;
    assert_int_equal(eigcal_model_init(&m, EIGCAL_PROJ_EQUISOLID, 150.0, 320.0, 240.0, 0.0),
                     EIGCAL_EINVAL);
    assert_int_equal(eigcal_model_init(&m, EIGCAL_PROJ_EQUISOLID, 150.0, 320.0, 240.0, -150.0),
                     EIGCAL_EINVAL);
    assert_int_equal(eigcal_model_init(&m, EIGCAL_PROJ_EQUISOLID, 0.0, 320.0, 240.0, 150.0),
                     EIGCAL_EINVAL);
    assert_int_equal(eigcal_model_init(&m, EIGCAL_PROJ_EQUISOLID, -1.0, 320.0, 240.0, 150.0),
                     EIGCAL_EINVAL);
    assert_int_equal(eigcal_model_init(&m, -1, 150.0, 320.0, 240.0, 150.0), EIGCAL_EINVAL);
    assert_int_equal(eigcal_model_init(&m, EIGCAL_PROJ_COUNT, 150.0, 320.0, 240.0, 150.0),
                     EIGCAL_EINVAL);
    assert_int_equal(eigcal_model_init(NULL, EIGCAL_PROJ_EQUISOLID, 150.0, 320.0, 240.0, 150.0),
                     EIGCAL_EINVAL);
    memset(&m, 0x5a, sizeof m);
    centred_lens(&m, EIGCAL_PROJ_PERSPECTIVE, 150.0);
    assert_int_equal(m.projection, EIGCAL_PROJ_PERSPECTIVE);
    assert_int_equal(m.degree, 0);
    assert_true(m.f0 == 150.0 && m.u0 == 320.0 && m.v0 == 240.0 && m.f == 150.0);
    for (k = 0; k < EIGCAL_MAX_DEGREE; k++) assert_true(m.a[k] == 0.0);
    assert_int_equal(eigcal_model_nparams(&m), 3);
}

/* eigcal_model_check accepts a valid lens and rejects each bad field. */
static void test_check_fields(void **state)
{
    struct eigcal_model m, bad;
    (void)state;
    centred_lens(&m, EIGCAL_PROJ_EQUIDISTANT, 150.0);
    assert_int_equal(eigcal_model_set_degree(&m, EIGCAL_MAX_DEGREE), EIGCAL_OK);
    assert_int_equal(eigcal_model_check(&m), EIGCAL_OK);
    assert_int_equal(eigcal_model_check(NULL), EIGCAL_EINVAL);
    bad = m; bad.projection = EIGCAL_PROJ_COUNT;
    assert_int_equal(eigcal_model_check(&bad), EIGCAL_EINVAL);
    bad = m; bad.projection = -1;
    assert_int_equal(eigcal_model_check(&bad), EIGCAL_EINVAL);
    bad = m; bad.degree = EIGCAL_MAX_DEGREE + 1;
    assert_int_equal(eigcal_model_check(&bad), EIGCAL_EINVAL);
    bad = m; bad.degree = -1;
    assert_int_equal(eigcal_model_check(&bad), EIGCAL_EINVAL);
    bad = m; bad.f = 0.0;
    assert_int_equal(eigcal_model_check(&bad), EIGCAL_EINVAL);
    bad = m; bad.f0 = -150.0;
    assert_int_equal(eigcal_model_check(&bad), EIGCAL_EINVAL);
    bad = m; bad.f = INFINITY;
    assert_int_equal(eigcal_model_check(&bad), EIGCAL_ENONFINITE);
    bad = m; bad.a[EIGCAL_MAX_DEGREE - 1] = NAN;
    assert_int_equal(eigcal_model_check(&bad), EIGCAL_ENONFINITE);
    /* coefficients past the degree are ignored */
    bad = m; bad.degree = 2; bad.a[5] = NAN;
    assert_int_equal(eigcal_model_check(&bad), EIGCAL_OK);
}

/* Projection names round trip; unknown values and names give NULL and -1. */
static void test_projection_names_round_trip(void **state)
{
    static const char *const bad[] = {"", "stereo", "Stereographic", "stereographicx",
                                      "fisheye", "equidistant ", "perspectiv"};
    int p, i;
    (void)state;
    for (p = 0; p < EIGCAL_PROJ_COUNT; p++) {
        const char *name = eigcal_projection_name(p);
        assert_non_null(name);
        assert_int_equal(eigcal_projection_from_name(name), p);
    }
    assert_string_equal(eigcal_projection_name(EIGCAL_PROJ_STEREOGRAPHIC), "stereographic");
    assert_string_equal(eigcal_projection_name(EIGCAL_PROJ_EQUIDISTANT), "equidistant");
    assert_string_equal(eigcal_projection_name(EIGCAL_PROJ_EQUISOLID), "equisolid");
    assert_string_equal(eigcal_projection_name(EIGCAL_PROJ_ORTHOGRAPHIC), "orthographic");
    assert_string_equal(eigcal_projection_name(EIGCAL_PROJ_PERSPECTIVE), "perspective");
    assert_null(eigcal_projection_name(-1));
    assert_null(eigcal_projection_name(EIGCAL_PROJ_COUNT));
    for (i = 0; i < (int)(sizeof bad / sizeof bad[0]); i++)
        assert_int_equal(eigcal_projection_from_name(bad[i]), -1);
    assert_int_equal(eigcal_projection_from_name(NULL), -1);
}

/* default_f0 is the paper's 150 px for 640x480 and scales with the shorter side. */
static void test_default_f0_paper_value(void **state)
{
    (void)state;
    assert_true(eigcal_model_default_f0(640, 480) == 150.0);
    assert_true(eigcal_model_default_f0(480, 640) == 150.0);
    assert_true(eigcal_model_default_f0(1024, 1024) == 320.0);
    assert_true(eigcal_model_default_f0(0, 480) > 0.0);
}

/* get_params / set_params round trip the vector (u0, v0, f, a1..aK) in that order. */
static void test_params_round_trip(void **state)
{
    struct tu_splitmix g = {19u};
    struct eigcal_model m;
    double c[EIGCAL_MAX_PARAMS], d[EIGCAL_MAX_PARAMS];
    int deg, j;
    (void)state;
    for (deg = 0; deg <= EIGCAL_MAX_DEGREE; deg++) {
        random_model(&g, EIGCAL_PROJ_EQUISOLID, deg > TEST_DEGREE ? 0 : deg, &m);
        assert_int_equal(eigcal_model_set_degree(&m, deg), EIGCAL_OK);
        assert_int_equal(eigcal_model_nparams(&m), deg + 3);
        for (j = 0; j < deg + 3; j++) c[j] = rng_uniform(&g, -1.0, 1.0);
        c[2] = 151.25;
        eigcal_model_set_params(&m, c);
        assert_true(m.u0 == c[0] && m.v0 == c[1] && m.f == c[2]);
        for (j = 0; j < deg; j++) assert_true(m.a[j] == c[3 + j]);
        for (j = deg; j < EIGCAL_MAX_DEGREE; j++) assert_true(m.a[j] == 0.0);
        memset(d, 0, sizeof d);
        eigcal_model_get_params(&m, d);
        for (j = 0; j < deg + 3; j++) assert_true(d[j] == c[j]);
        assert_true(deg + 3 <= EIGCAL_MAX_PARAMS);
    }
}

/* set_degree zeroes the coefficients it adds (and those it drops) and rejects bad degrees. */
static void test_set_degree_zeroes_new_terms(void **state)
{
    struct eigcal_model m;
    int k;
    (void)state;
    centred_lens(&m, EIGCAL_PROJ_STEREOGRAPHIC, 150.0);
    assert_int_equal(eigcal_model_set_degree(&m, 3), EIGCAL_OK);
    for (k = 0; k < 3; k++) assert_true(m.a[k] == 0.0);
    m.a[0] = 0.01;
    m.a[1] = 0.002;
    m.a[2] = 0.0003;
    assert_int_equal(eigcal_model_set_degree(&m, 1), EIGCAL_OK);
    assert_int_equal(m.degree, 1);
    assert_true(m.a[0] == 0.01);
    assert_int_equal(eigcal_model_set_degree(&m, 5), EIGCAL_OK);
    assert_true(m.a[0] == 0.01);
    for (k = 1; k < EIGCAL_MAX_DEGREE; k++) assert_true(m.a[k] == 0.0);
    assert_int_equal(eigcal_model_set_degree(&m, EIGCAL_MAX_DEGREE + 1), EIGCAL_EINVAL);
    assert_int_equal(eigcal_model_set_degree(&m, -1), EIGCAL_EINVAL);
    assert_int_equal(m.degree, 5);
    assert_int_equal(eigcal_model_set_degree(&m, EIGCAL_MAX_DEGREE), EIGCAL_OK);
    assert_int_equal(eigcal_model_nparams(&m), EIGCAL_MAX_PARAMS);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_ray_fit_matches_ray_and_finite_differences),
        cmocka_unit_test(test_fit_factors_match_one_step_record),
        cmocka_unit_test(test_projection_names_round_trip),
        cmocka_unit_test(test_default_f0_paper_value),
        cmocka_unit_test(test_init_invalid_arguments),
        cmocka_unit_test(test_check_fields),
        cmocka_unit_test(test_params_round_trip),
        cmocka_unit_test(test_set_degree_zeroes_new_terms),
        cmocka_unit_test(test_projection_theta_limit_values),
        cmocka_unit_test(test_projection_dh_matches_finite_differences),
        cmocka_unit_test(test_nonfinite_arguments_rejected),
        cmocka_unit_test(test_nonfinite_model_parameters_rejected),
        cmocka_unit_test(test_ray_jacobian_matches_finite_differences),
        cmocka_unit_test(test_ray_weight_derivative_matches_finite_differences),
        cmocka_unit_test(test_ray_weight_matches_ray_stretch),
        cmocka_unit_test(test_ray_principal_point_limit),
        cmocka_unit_test(test_theta_radius_inverse),
        cmocka_unit_test(test_project_ray_round_trip),
        cmocka_unit_test(test_project_ray_round_trip_beyond_90_degrees),
        cmocka_unit_test(test_project_special_directions),
        cmocka_unit_test(test_limits_stereographic_cubic_branch_end),
        cmocka_unit_test(test_limits_orthographic_ninety_degrees),
        cmocka_unit_test(test_radius_beyond_search_cap_degree1),
        cmocka_unit_test(test_radius_matches_limits_at_search_cap),
        cmocka_unit_test(test_radius_jacobian_matches_finite_differences),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
