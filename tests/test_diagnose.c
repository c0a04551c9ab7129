/* Tests of the calibration diagnostics (src/host/calib/diagnose.c): the jackknife against
 * exact answers and the analytic covariance, the consistency ratios on clean and skewed
 * lines, the skew estimate and the down-weighted fit, the bow detector, and the real
 * checkerboard set tests/data/fisheye1.lines. */
#include <errno.h>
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
#include "host/calib/diagnose.h"
#include "host/synth/synthlines.h"
#include "assert_near.h"
#include "testutil.h"

#define USE_STD (EIGCAL_USE_ALL | EIGCAL_USE_PIXEL_WEIGHTS)

/* The refit of one jackknife replicate: drop the groups left with < 2 lines, then the
 * statistically weighted fits at the start's degree (no ladder). */
static int refit(void *user, struct eigcal_lineset *sub, const struct eigcal_model *start,
                 struct eigcal_model *out)
{
    struct eigcal_lm_options o = eigcal_lm_options_default();
    struct eigcal_lm_report rep;
    struct eigcal_lines L;
    size_t n;
    double *work;
    int rc;
    (void)user;
    if (eigcal_lineset_prune_groups(sub, 2) < 0) return -1;
    L = eigcal_lineset_view(sub);
    n = eigcal_lm_work_doubles(start->degree + 3, L.nlines);
    work = malloc(n * sizeof *work);
    if (!work) return -1;
    *out = *start;
    o.stat_only = 1;
    rc = eigcal_calibrate(out, &L, start->degree, &o, &rep, work, n);
    free(work);
    return rc == EIGCAL_OK || rc == EIGCAL_ENOCONV ? 0 : -1;
}

/* The same with the default robust treatment of the pairs after the fit. */
static int refit_robust(void *user, struct eigcal_lineset *sub, const struct eigcal_model *start,
                        struct eigcal_model *out)
{
    struct eigcal_lm_options o = eigcal_lm_options_default();
    struct eigcal_consistency cs;
    struct eigcal_ortho_result res;
    struct eigcal_lines L;
    int rc = refit(user, sub, start, out);
    if (rc) return rc;
    L = eigcal_lineset_view(sub);
    rc = eigcal_diag_consistency(out, &L, USE_STD, 0.0, &cs);
    if (rc && rc != -ERANGE) return -1; /* -ERANGE: a singular Hessian, the ratios filled */
    return eigcal_diag_robust_ortho(out, &L, &o, &cs, &res) == 0 ? 0 : -1;
}

/* Synthetic lines of lens 0 with noise, skew and bow. */
static void make_lines(double noise, unsigned long seed, double skew_deg, int bow_position, double bow,
                       struct eigcal_lineset *ls, struct tu_lens *lens)
{
    assert_int_equal(tu_defect_lines(noise, seed, skew_deg, bow_position, bow, lens, ls), 0);
}

/* A fit of degree 3 of the set, started from the truth (the diagnostics, not the start, are
 * under test). */
static void fit_from(const struct eigcal_lineset *ls, const struct eigcal_model *truth, unsigned use,
                     struct eigcal_model *m, struct eigcal_lm_report *rep)
{
    struct eigcal_lines L = eigcal_lineset_view(ls);
    struct eigcal_lm_options o = eigcal_lm_options_default();
    size_t n = eigcal_lm_work_doubles(truth->degree + 3, L.nlines);
    double *work = malloc(n * sizeof *work);
    int rc;
    assert_non_null(work);
    *m = *truth;
    o.use = use;
    o.stat_only = 1;
    rc = eigcal_calibrate(m, &L, truth->degree, &o, rep, work, n);
    free(work);
    assert_true(rc == EIGCAL_OK || rc == EIGCAL_ENOCONV);
}

/* make_lines, then fit_from with USE_STD into m and rep: returns the view of ls. */
static struct eigcal_lines fitted_lines(double noise, unsigned long seed, double skew_deg,
                                        int bow_position, double bow, struct eigcal_lineset *ls,
                                        struct tu_lens *lens, struct eigcal_model *m,
                                        struct eigcal_lm_report *rep)
{
    make_lines(noise, seed, skew_deg, bow_position, bow, ls, lens);
    fit_from(ls, &lens->model, USE_STD, m, rep);
    return eigcal_lineset_view(ls);
}

/* The jackknife of a mean is exact: its std equals the standard error s / sqrt(n). */
static void test_jackknife_std_of_mean_is_exact(void **state)
{
    const double y[7] = {1.0, 4.0, 2.5, -3.0, 7.0, 0.5, 2.0};
    double rep[7], mean = 0.0, s2 = 0.0;
    int i, j;
    (void)state;
    for (i = 0; i < 7; i++) mean += y[i] / 7.0;
    for (i = 0; i < 7; i++) s2 += (y[i] - mean) * (y[i] - mean) / 6.0;
    for (i = 0; i < 7; i++) {
        rep[i] = 0.0;
        for (j = 0; j < 7; j++)
            if (j != i) rep[i] += y[j] / 6.0;
    }
    assert_near(eigcal_diag_jackknife_std(rep, 7), sqrt(s2 / 7.0), 1e-12);
    assert_true(isnan(eigcal_diag_jackknife_std(rep, 1)));
}

/* A "fit" that returns u0 = the mean of each group's first x: the jackknife over positions
 * must give the standard error of that mean, through the subset and unit machinery. */
static int fit_mean(void *user, struct eigcal_lineset *sub, const struct eigcal_model *start,
                    struct eigcal_model *out)
{
    int g, k, n = 0;
    double s = 0.0;
    (void)user;
    *out = *start;
    for (g = 0; g < sub->ngroups; g++)
        for (k = 0; k < sub->nlines; k++)
            if (sub->line_group[k] == g) {
                s += sub->xy[2 * sub->line_start[k]];
                n++;
                break;
            }
    if (n == 0) return -1;
    out->u0 = s / n;
    return 0;
}

static void test_jackknife_units_and_subsets(void **state)
{
    const double xs[6] = {10.0, 13.0, 11.5, 20.0, 9.0, 12.0};
    struct eigcal_lineset ls;
    struct eigcal_model m;
    struct eigcal_jackknife jk;
    double mean = 0.0, s2 = 0.0, th = 0.3, rstd, rsh;
    char err[256];
    int p, i;
    (void)state;
    eigcal_lineset_init(&ls, 640, 480);
    for (p = 0; p < 6; p++) {
        char attrs[64];
        double xy[6] = {xs[p], 1.0, xs[p] + 1.0, 2.0, xs[p] + 2.0, 3.0};
        int ga, gb;
        snprintf(attrs, sizeof attrs, "position=%d angle=0", 5 - p);
        ga = eigcal_lineset_add_group(&ls, 2 * p, attrs);
        snprintf(attrs, sizeof attrs, "position=%d angle=90", 5 - p);
        gb = eigcal_lineset_add_group(&ls, 2 * p + 1, attrs);
        assert_true(ga >= 0 && gb >= 0);
        assert_int_equal(eigcal_lineset_add_ortho(&ls, ga, gb), 0);
        assert_true(eigcal_lineset_add_line(&ls, ga, 3, xy) >= 0);
        xy[0] += 100.0; /* the second group's first x must not disturb the mean below */
        assert_true(eigcal_lineset_add_line(&ls, gb, 3, xy) >= 0);
        assert_true(eigcal_lineset_add_line(&ls, -1, 3, xy) >= 0);
    }
    eigcal_model_init(&m, EIGCAL_PROJ_STEREOGRAPHIC, 150.0, 0.0, 240.0, 150.0);
    /* u0 of the full "fit": mean over all 12 groups; replicate i drops position i's two */
    for (p = 0; p < 6; p++) mean += (2.0 * xs[p] + 100.0) / 12.0;
    m.u0 = mean;
    {
        /* the replicate values are means of the 10 remaining groups: per position pair
         * mean (2 x + 100) / 2 = x + 50, so the jackknife std is the SE of x over 6 */
        double mx = 0.0;
        for (p = 0; p < 6; p++) mx += xs[p] / 6.0;
        for (p = 0; p < 6; p++) s2 += (xs[p] - mx) * (xs[p] - mx) / 5.0;
    }
    assert_int_equal(eigcal_diag_jackknife(&ls, &m, EIGCAL_JK_AUTO, fit_mean, NULL, &th, 1, &jk, &rstd, &rsh,
                                           err, sizeof err),
                     0);
    assert_int_equal(jk.unit, EIGCAL_JK_POSITION);
    assert_int_equal(jk.nunits, 6);
    assert_int_equal(jk.nused, 6);
    assert_near(jk.std_resampled[0], sqrt(s2 / 6.0), 1e-9);
    assert_near(jk.std_resampled[1], 0.0, 1e-12); /* v0 never moves */
    assert_near(rstd, 0.0, 1e-12);                 /* nor r(theta): u0 does not enter it */
    /* by pairs: the same units here (one pair per position) */
    assert_int_equal(eigcal_diag_jackknife(&ls, &m, EIGCAL_JK_PAIR, fit_mean, NULL, NULL, 0, &jk, NULL, NULL,
                                           err, sizeof err),
                     0);
    assert_int_equal(jk.nunits, 6);
    assert_near(jk.std_resampled[0], sqrt(s2 / 6.0), 1e-9);
    /* a subset leaves out exactly one position's groups and keeps the ungrouped lines */
    {
        int uog[12];
        struct eigcal_lineset sub;
        assert_int_equal(eigcal_diag_units(&ls, EIGCAL_JK_POSITION, uog), 6);
        assert_int_equal(uog[0], 5); /* group 0 has position=5: the 6th in ascending order */
        assert_int_equal(eigcal_diag_subset(&ls, uog, 5, &sub), 0);
        assert_int_equal(sub.ngroups, 10);
        assert_int_equal(sub.northo, 5);
        assert_int_equal(sub.nlines, 16);
        for (i = 0; i < sub.ngroups; i++) assert_true(eigcal_lineset_group_position(&sub, i) != 5);
        eigcal_lineset_free(&sub);
    }
    /* fewer than three units is refused with a message */
    {
        struct eigcal_lineset two;
        int uog[12] = {0};
        (void)uog;
        eigcal_lineset_init(&two, 640, 480);
        for (p = 0; p < 2; p++) {
            char attrs[32];
            double xy[6] = {1, 1, 2, 2, 3, 3};
            snprintf(attrs, sizeof attrs, "position=%d", p);
            assert_true(eigcal_lineset_add_group(&two, p, attrs) >= 0);
            assert_true(eigcal_lineset_add_line(&two, p, 3, xy) >= 0);
            assert_true(eigcal_lineset_add_line(&two, p, 3, xy) >= 0);
        }
        assert_int_equal(eigcal_diag_jackknife(&two, &m, EIGCAL_JK_POSITION, fit_mean, NULL, NULL, 0, &jk,
                                               NULL, NULL, err, sizeof err),
                         -EINVAL);
        assert_non_null(strstr(err, "at least 3"));
        eigcal_lineset_free(&two);
    }
    eigcal_lineset_free(&ls);
}

/* Over 8 noisy trials of lens 0 (pixel noise only, where the analytic covariance is right:
 * test_lm.c checks it against 50 trials) the mean jackknife std of u0, f and r(60 deg) is
 * within 25% of the mean analytic std, and within a factor 2 of the observed spread of the
 * 8 estimates (itself uncertain by about 25%). Measured over 16 trials: spread / analytic /
 * jackknife u0 0.124 / 0.144 / 0.157 px, f 0.076 / 0.069 / 0.069, r(60) 0.079 / 0.073 / 0.074. */
static void test_jackknife_matches_spread_over_trials(void **state)
{
    const int NT = 8;
    const double th = 60.0 * EIGCAL_PI / 180.0;
    double su[3] = {0, 0, 0}, suu[3] = {0, 0, 0}, jk[3] = {0, 0, 0}, an[3] = {0, 0, 0};
    int t, k;
    (void)state;
    if (getenv("EIGCAL_QUICK")) skip(); /* 96 fits */
    for (t = 0; t < NT; t++) {
        struct tu_lens lens;
        struct eigcal_lineset ls;
        struct eigcal_model m;
        struct eigcal_lm_report rep;
        struct eigcal_jackknife J;
        double r, rj;
        char err[256];
        struct eigcal_lines L;
        struct eigcal_lm_options o = eigcal_lm_options_default();
        size_t n;
        double *work, *lw, *ow, cov[EIGCAL_MAX_PARAMS * EIGCAL_MAX_PARAMS], sd[EIGCAL_MAX_PARAMS], ra;
        make_lines(0.3, 100u + (unsigned long)t, 0.0, -1, 0.0, &ls, &lens);
        L = eigcal_lineset_view(&ls);
        n = eigcal_lm_work_doubles(lens.model.degree + 3, L.nlines);
        work = malloc(n * sizeof *work);
        lw = tu_doubles(L.nlines);
        ow = tu_doubles(L.northo);
        assert_non_null(work);
        m = lens.model;
        o.stat_only = 1;
        o.line_weight_out = lw;
        o.ortho_weight_out = ow;
        assert_int_equal(eigcal_calibrate(&m, &L, m.degree, &o, &rep, work, n), EIGCAL_OK);
        L.line_weight = lw;
        L.ortho_weight = ow;
        assert_int_equal(eigcal_uncertainty(&m, &L, &o, &rep, cov, sd, work, n), EIGCAL_OK);
        assert_int_equal(eigcal_radius_std(&m, cov, th, &ra), EIGCAL_OK);
        assert_int_equal(eigcal_model_radius(&m, th, &r), EIGCAL_OK);
        assert_int_equal(eigcal_diag_jackknife(&ls, &m, EIGCAL_JK_AUTO, refit, NULL, &th, 1, &J, &rj, NULL, err,
                                               sizeof err),
                         0);
        {
            const double v[3] = {m.u0, m.f, r}, j[3] = {J.std_resampled[0], J.std_resampled[2], rj};
            const double a[3] = {sd[0], sd[2], ra};
            for (k = 0; k < 3; k++) {
                su[k] += v[k];
                suu[k] += v[k] * v[k];
                jk[k] += j[k] / NT;
                an[k] += a[k] / NT;
            }
        }
        free(work);
        free(lw);
        free(ow);
        eigcal_lineset_free(&ls);
    }
    for (k = 0; k < 3; k++) {
        const double mean = su[k] / NT, sd = sqrt((suu[k] - NT * mean * mean) / (NT - 1));
        print_message("quantity %d: spread %.4f, mean analytic %.4f, mean jackknife %.4f\n", k, sd, an[k], jk[k]);
        assert_true(jk[k] > 0.75 * an[k] && jk[k] < 1.25 * an[k]);
        assert_true(jk[k] > 0.5 * sd && jk[k] < 2.0 * sd);
    }
}

/* The covered theta range: synthetic lines kept within 95 degrees of the axis. */
static void test_coverage_of_the_data(void **state)
{
    struct tu_lens lens;
    struct eigcal_lineset ls;
    struct eigcal_lines L;
    double lo, hi;
    (void)state;
    make_lines(0.0, 3, 0.0, -1, 0.0, &ls, &lens);
    L = eigcal_lineset_view(&ls);
    assert_int_equal(eigcal_diag_coverage(&lens.model, &L, &lo, &hi), 0);
    print_message("coverage %.3f..%.3f deg\n", lo * 180.0 / EIGCAL_PI, hi * 180.0 / EIGCAL_PI);
    assert_true(hi <= 95.0 * EIGCAL_PI / 180.0 + 1e-9 && hi > 90.0 * EIGCAL_PI / 180.0);
    assert_true(lo >= 0.0 && lo < 5.0 * EIGCAL_PI / 180.0);
    eigcal_lineset_free(&ls);
}

/* The host convention (host/util/errors.h): negative errno values, never core codes. */
static void test_errno_codes(void **state)
{
    struct tu_lens lens;
    struct eigcal_lineset ls;
    struct eigcal_model m, t;
    struct eigcal_lm_report rep;
    struct eigcal_lm_options o = eigcal_lm_options_default();
    struct eigcal_consistency cs;
    struct eigcal_ortho_result res;
    struct eigcal_skew sk;
    struct eigcal_lines L, none;
    double lo, hi;
    (void)state;
    L = fitted_lines(0.3, 12, 0.0, -1, 0.0, &ls, &lens, &m, &rep);
    none = L;
    none.nlines = 0;
    assert_int_equal(eigcal_diag_coverage(&m, &none, &lo, &hi), -EINVAL);
    assert_int_equal(eigcal_diag_consistency(NULL, &L, USE_STD, 0.0, &cs), -EINVAL);
    assert_int_equal(eigcal_diag_consistency(&m, &L, USE_STD & ~EIGCAL_USE_COLLINEAR, 0.0, &cs), -ENODATA);
    assert_int_equal(eigcal_diag_consistency(&m, &L, USE_STD, 0.0, &cs), 0);
    t = m;
    assert_int_equal(eigcal_diag_fit_downweighted(&t, &L, &o, 0.0, 2.0, NULL), -EINVAL);
    assert_int_equal(eigcal_diag_fit_downweighted(&t, &L, &o, cs.sigma, 0.5, NULL), -EINVAL);
    o.use = USE_STD & ~EIGCAL_USE_ORTHO;
    assert_int_equal(eigcal_diag_fit_skew(&t, &L, &o, cs.sigma, NULL, NULL), -EINVAL);
    o = eigcal_lm_options_default();
    assert_int_equal(eigcal_diag_bow(NULL, &L, &ls, USE_STD, 0.0, NULL), -EINVAL);
    /* without pairs: no skew to measure (-ENODATA), and the robust treatment keeps the fit */
    L.northo = 0;
    assert_int_equal(eigcal_diag_skew(&m, &L, USE_STD, &sk, NULL), -ENODATA);
    assert_int_equal(eigcal_diag_robust_ortho(&t, &L, &o, &cs, &res), 0);
    assert_int_equal(res.method, EIGCAL_ORTHO_PLAIN);
    assert_memory_equal(&t, &m, sizeof t);
    eigcal_lineset_free(&ls);
}

/* Combination and band: the larger std, the 2x flag, the growth beyond the coverage. */
static void test_combine_and_band(void **state)
{
    int dis;
    const double th[5] = {0.1, 0.5, 1.0, 1.1, 1.3};
    const double an[5] = {0.02, 0.05, 0.10, 0.05, 0.04};
    const double rs[5] = {0.03, 0.20, 0.12, 0.06, 0.03};
    double band[5];
    int ex[5], dg[5];
    (void)state;
    assert_near(eigcal_diag_combine(0.1, 0.3, &dis), 0.3, 0.0);
    assert_int_equal(dis, 1);
    assert_near(eigcal_diag_combine(0.1, 0.19, &dis), 0.19, 0.0);
    assert_int_equal(dis, 0);
    assert_near(eigcal_diag_combine((double)NAN, 0.19, &dis), 0.19, 0.0);
    assert_int_equal(dis, 0);
    assert_true(isnan(eigcal_diag_combine(-1.0, (double)NAN, NULL)));
    eigcal_diag_band(th, 5, 0.05, 1.0, an, rs, band, ex, dg);
    assert_near(band[0], 0.03, 0.0);
    assert_near(band[1], 0.20, 0.0);
    assert_int_equal(dg[1], 1);
    assert_near(band[2], 0.12, 0.0);
    assert_int_equal(ex[2], 0);
    assert_int_equal(ex[3], 1);
    /* beyond 1.0 rad the band may not shrink below the grown floor */
    {
        double q3 = 0.1 / EIGCAL_DIAG_EXTRAP_SCALE, q4 = 0.3 / EIGCAL_DIAG_EXTRAP_SCALE;
        assert_near(band[3], 0.12 * (1.0 + q3 * q3), 1e-12);
        assert_near(band[4], 0.12 * (1.0 + q4 * q4), 1e-12);
        assert_true(band[4] > band[3] && band[3] > band[2]);
    }
}

/* Gaussian noise of known sigma: every ratio near 1, sigma recovered; the jackknife over
 * positions agrees with the analytic std within the 2x flag. */
static void test_consistency_clean_near_one(void **state)
{
    struct tu_lens lens;
    struct eigcal_lineset ls;
    struct eigcal_model m;
    struct eigcal_lm_report rep;
    struct eigcal_consistency cs, ce;
    struct eigcal_lines L;
    (void)state;
    L = fitted_lines(0.3, 11, 0.0, -1, 0.0, &ls, &lens, &m, &rep);
    assert_int_equal(eigcal_diag_consistency(&m, &L, USE_STD, 0.3, &cs), 0);
    assert_int_equal(cs.sigma_estimated, 0);
    print_message("clean: ratio J1 %.3f J2 %.3f J3 %.3f (dof %.0f %.0f %.0f, leverage %.2f %.2f %.2f)\n",
                  cs.ratio[0], cs.ratio[1], cs.ratio[2], cs.dof[0], cs.dof[1], cs.dof[2], cs.leverage[0],
                  cs.leverage[1], cs.leverage[2]);
    /* J1: dof about 10^4, chi-square sd about 1.4% */
    assert_near(cs.ratio[0], 1.0, 0.06);
    /* J2: dof about 280 (sd 8.5%) */
    assert_near(cs.ratio[1], 1.0, 0.3);
    /* J3: 20 pairs (sd about 0.32) */
    assert_true(cs.ratio[2] > 0.2 && cs.ratio[2] < 2.5);
    assert_near(cs.leverage[0] + cs.leverage[1] + cs.leverage[2], 6.0, 1e-6); /* P = 6 */
    {
        /* no warnings on clean data; with too small a sigma every term is named */
        struct eigcal_consistency cl;
        char msg[256];
        int i;
        for (i = 0; i < 3; i++) assert_int_equal(eigcal_diag_consistency_sentence(&cs, i, msg, sizeof msg), 0);
        assert_int_equal(eigcal_diag_consistency(&m, &L, USE_STD, 0.1, &cl), 0);
        assert_near(cl.ratio[0], 9.0 * cs.ratio[0], 0.05 * cs.ratio[0]);
        assert_int_equal(eigcal_diag_consistency_sentence(&cl, 0, msg, sizeof msg), 1);
        assert_non_null(strstr(msg, "the lines are not straight: J1 is 9"));
        assert_int_equal(eigcal_diag_consistency_sentence(&cl, 1, msg, sizeof msg), 1);
        assert_non_null(strstr(msg, "the parallel families are not parallel: J2 is"));
    }
    assert_int_equal(eigcal_diag_consistency(&m, &L, USE_STD, 0.0, &ce), 0);
    assert_int_equal(ce.sigma_estimated, 1);
    assert_near(ce.sigma, 0.3, 0.015);
    assert_near(ce.ratio[0], 1.0, 1e-9);
    {
        /* analytic and resampled std of u0, v0, f and r(60 deg) within a factor 2 */
        struct eigcal_lm_options o = eigcal_lm_options_default();
        size_t n = eigcal_lm_work_doubles(m.degree + 3, L.nlines);
        double *work = malloc(n * sizeof *work), *lw = malloc(sizeof(double) * (size_t)L.nlines);
        double *ow = malloc(sizeof(double) * (size_t)L.northo);
        double cov[EIGCAL_MAX_PARAMS * EIGCAL_MAX_PARAMS], sd[EIGCAL_MAX_PARAMS], th = 60.0 * EIGCAL_PI / 180.0;
        double rstd, ran;
        struct eigcal_jackknife jk;
        struct eigcal_model m2 = m;
        struct eigcal_lines W = L;
        char err[256];
        int c, dis;
        assert_non_null(work);
        o.line_weight_out = lw;
        o.ortho_weight_out = ow;
        o.stat_only = 1;
        assert_int_equal(eigcal_calibrate(&m2, &L, m.degree, &o, &rep, work, n), EIGCAL_OK);
        W.line_weight = lw;
        W.ortho_weight = ow;
        assert_int_equal(eigcal_uncertainty(&m2, &W, &o, &rep, cov, sd, work, n), EIGCAL_OK);
        assert_int_equal(eigcal_radius_std(&m2, cov, th, &ran), EIGCAL_OK);
        assert_int_equal(eigcal_diag_jackknife(&ls, &m2, EIGCAL_JK_AUTO, refit, NULL, &th, 1, &jk, &rstd, NULL,
                                               err, sizeof err),
                         0);
        assert_int_equal(jk.unit, EIGCAL_JK_POSITION);
        assert_int_equal(jk.nused, 10);
        for (c = 0; c < 3; c++) {
            print_message("param %d: analytic %.4f jackknife %.4f\n", c, sd[c], jk.std_resampled[c]);
            eigcal_diag_combine(sd[c], jk.std_resampled[c], &dis);
            assert_int_equal(dis, 0);
        }
        print_message("r(60): analytic %.4f jackknife %.4f\n", ran, rstd);
        eigcal_diag_combine(ran, rstd, &dis);
        assert_int_equal(dis, 0);
        free(work);
        free(lw);
        free(ow);
    }
    eigcal_lineset_free(&ls);
}

/* Pairs rendered at 90.2 degrees: J3's ratio is large, the skew is recovered with its sign,
 * the sentence names it, and the down-weighted fit pulls the centre less than the plain one. */
static void test_skew_detected_and_downweighted(void **state)
{
    struct tu_lens lens;
    struct eigcal_lineset ls;
    struct eigcal_model m, mr;
    struct eigcal_lm_report rep;
    struct eigcal_consistency cs;
    struct eigcal_skew sk;
    struct eigcal_lines L;
    double pair[64];
    char msg[256];
    int p;
    (void)state;
    L = fitted_lines(0.3, 12, 0.2, -1, 0.0, &ls, &lens, &m, &rep);
    assert_int_equal(eigcal_diag_consistency(&m, &L, USE_STD, 0.0, &cs), 0);
    assert_true(cs.ratio[2] > 10.0);
    assert_true(cs.ratio[1] < 2.0); /* the parallel families are intact */
    assert_int_equal(eigcal_diag_skew(&m, &L, USE_STD, &sk, pair), 0);
    print_message("skew: ratio3 %.1f skew %.4f +- %.4f deg, %d of %d same sign\n", sk.ratio3, sk.skew_deg,
                  sk.se_deg, sk.nsame_sign, sk.npairs);
    assert_int_equal(sk.npairs, 20);
    /* the plain fit hides part of the skew in the lens */
    assert_true(sk.skew_deg > 0.12 && sk.skew_deg < 0.2);
    assert_true(sk.nsame_sign >= 18);
    for (p = 0; p < L.northo; p++) assert_false(isnan(pair[p]));
    assert_int_equal(eigcal_diag_skew_sentence(&sk, msg, sizeof msg), 1);
    assert_non_null(strstr(msg, "the orthogonal pairs are not orthogonal: about 0."));
    /* the two robust refits, on lines of little noise (0.05 px) so that the pull of the skew,
     * not the noise, decides: the centre and r(theta) are pulled less */
    eigcal_lineset_free(&ls);
    L = fitted_lines(0.05, 12, 0.2, -1, 0.0, &ls, &lens, &m, &rep);
    assert_int_equal(eigcal_diag_consistency(&m, &L, USE_STD, 0.0, &cs), 0);
    {
        struct eigcal_lm_options o = eigcal_lm_options_default();
        struct eigcal_model ms = m;
        double dp, dr, ds, ep, er, es, skew;
        mr = m;
        assert_int_equal(eigcal_diag_fit_downweighted(&mr, &L, &o, cs.sigma, cs.ratio[2], NULL), 0);
        assert_int_equal(eigcal_diag_fit_skew(&ms, &L, &o, cs.sigma, &skew, NULL), 0);
        dp = hypot(m.u0 - lens.model.u0, m.v0 - lens.model.v0);
        dr = hypot(mr.u0 - lens.model.u0, mr.v0 - lens.model.v0);
        ds = hypot(ms.u0 - lens.model.u0, ms.v0 - lens.model.v0);
        ep = tu_rtheta_error(&m, &lens.model, 80.0);
        er = tu_rtheta_error(&mr, &lens.model, 80.0);
        es = tu_rtheta_error(&ms, &lens.model, 80.0);
        print_message("J3 ratio %.0f; centre error: plain %.3f px, down-weighted %.3f px, common skew %.3f px "
                      "(skew %.4f deg)\n", cs.ratio[2], dp, dr, ds, skew);
        print_message("max r error to 80 deg: plain %.3f, down-weighted %.3f, common skew %.3f px\n", ep, er, es);
        assert_true(dr < dp);
        assert_true(ds < 0.5 * dp);
        assert_true(es < 0.5 * ep);
        assert_near(skew, 0.2, 0.01);
        assert_int_equal(eigcal_diag_skew(&ms, &L, USE_STD, &sk, NULL), 0);
        assert_near(sk.skew_deg, skew, 0.01);
        assert_int_equal(eigcal_diag_skew_sentence(&sk, msg, sizeof msg), 1);
        assert_non_null(strstr(msg, "the orthogonal pairs are not orthogonal: about 0.2 degrees of skew"));
    }
    /* clean data: the skew is within its error and no sentence */
    eigcal_lineset_free(&ls);
    L = fitted_lines(0.3, 12, 0.0, -1, 0.0, &ls, &lens, &m, &rep);
    assert_int_equal(eigcal_diag_skew(&m, &L, USE_STD, &sk, NULL), 0);
    assert_true(fabs(sk.skew_deg) < 0.02);
    assert_int_equal(eigcal_diag_skew_sentence(&sk, msg, sizeof msg), 0);
    assert_string_equal(msg, "");
    eigcal_lineset_free(&ls);
}

/* The same set with the lines of the families at 90 and 135 degrees reversed in the odd
 * positions: the scene is the same, but the oriented angle reads 90 - skew there. */
static void reverse_some(const struct eigcal_lineset *in, struct eigcal_lineset *out)
{
    int g, k, p;
    eigcal_lineset_init(out, in->width, in->height);
    for (g = 0; g < in->ngroups; g++) assert_int_equal(eigcal_lineset_add_group(out, in->group_id[g], in->group_attrs[g]), g);
    for (p = 0; p < in->northo; p++) assert_int_equal(eigcal_lineset_add_ortho(out, in->ortho[2 * p], in->ortho[2 * p + 1]), 0);
    for (k = 0; k < in->nlines; k++) {
        const int i0 = in->line_start[k], n = in->line_start[k + 1] - i0;
        double *xy = malloc(sizeof(double) * 2 * (size_t)n);
        int i;
        g = in->line_group[k];
        const int pos = eigcal_lineset_group_position(in, g), ang = in->group_id[g] % 1000;
        const int rev = (pos % 2 == 1) && ang >= 90;
        assert_non_null(xy);
        for (i = 0; i < n; i++) {
            const int j = rev ? n - 1 - i : i;
            xy[2 * i] = in->xy[2 * (i0 + j)];
            xy[2 * i + 1] = in->xy[2 * (i0 + j) + 1];
        }
        assert_true(eigcal_lineset_add_line(out, g, n, xy) >= 0);
        free(xy);
    }
}

/* The default robust treatment: a common skew when the pairs share one, down-weighting when
 * their signs disagree, nothing on clean data. */
static void test_robust_ortho_default(void **state)
{
    struct tu_lens lens;
    struct eigcal_lineset ls, mixed;
    struct eigcal_model m, t;
    struct eigcal_lm_report rep;
    struct eigcal_consistency cs;
    struct eigcal_ortho_result res;
    struct eigcal_lines L;
    struct eigcal_lm_options o = eigcal_lm_options_default();
    (void)state;
    L = fitted_lines(0.05, 12, 0.2, -1, 0.0, &ls, &lens, &m, &rep);
    assert_int_equal(eigcal_diag_consistency(&m, &L, USE_STD, 0.0, &cs), 0);
    t = m;
    assert_int_equal(eigcal_diag_robust_ortho(&t, &L, &o, &cs, &res), 0);
    print_message("common: method %d, skew %.4f, ratio3 %.1f -> %.2f\n", res.method, res.skew_deg, res.ratio3,
                  res.ratio3_skew);
    assert_int_equal(res.method, EIGCAL_ORTHO_SKEW);
    assert_near(res.skew_deg, 0.2, 0.01);
    assert_true(hypot(t.u0 - lens.model.u0, t.v0 - lens.model.v0) < 0.1);

    reverse_some(&ls, &mixed);
    L = eigcal_lineset_view(&mixed);
    fit_from(&mixed, &lens.model, USE_STD, &m, &rep);
    assert_int_equal(eigcal_diag_consistency(&m, &L, USE_STD, 0.0, &cs), 0);
    t = m;
    assert_int_equal(eigcal_diag_robust_ortho(&t, &L, &o, &cs, &res), 0);
    print_message("mixed signs: method %d, skew %.4f +- %.4f\n", res.method, res.skew_deg, res.se_deg);
    assert_int_equal(res.method, EIGCAL_ORTHO_DOWNWEIGHT);
    assert_true(hypot(t.u0 - lens.model.u0, t.v0 - lens.model.v0) < hypot(m.u0 - lens.model.u0, m.v0 - lens.model.v0));
    eigcal_lineset_free(&mixed);
    eigcal_lineset_free(&ls);

    L = fitted_lines(0.3, 12, 0.0, -1, 0.0, &ls, &lens, &m, &rep);
    assert_int_equal(eigcal_diag_consistency(&m, &L, USE_STD, 0.0, &cs), 0);
    t = m;
    assert_int_equal(eigcal_diag_robust_ortho(&t, &L, &o, &cs, &res), 0);
    assert_int_equal(res.method, EIGCAL_ORTHO_PLAIN);
    assert_memory_equal(&t, &m, sizeof t);
    eigcal_lineset_free(&ls);
}

/* The curved-screen sentence: at most bowing positions one direction straight and the other
 * bowing names it; every direction bowing alike (a lens error) or too few positions does not. */
static void test_curved_screen_named(void **state)
{
    struct eigcal_lineset ls;
    struct eigcal_bow_unit pos[3], grp[6];
    struct eigcal_bow b;
    char msg[512], attrs[64];
    int p, k;
    (void)state;
    eigcal_lineset_init(&ls, 640, 480);
    memset(pos, 0, sizeof pos);
    memset(grp, 0, sizeof grp);
    for (p = 0; p < 3; p++) {
        pos[p].id = p;
        pos[p].nlines = 20;
        pos[p].bow_px = pos[p].rms_px = 0.6;
        pos[p].z = 40.0;
        for (k = 0; k < 2; k++) {
            struct eigcal_bow_unit *g = &grp[2 * p + k];
            snprintf(attrs, sizeof attrs, "position=%d angle=%d", p, 90 * k);
            assert_int_equal(eigcal_lineset_add_group(&ls, 2 * p + k, attrs), 2 * p + k);
            g->id = 2 * p + k;
            g->nlines = 10;
            g->bow_px = g->rms_px = k == 0 ? 1.0 : 0.05; /* along the axis: straight */
            g->z = k == 0 ? 60.0 : 0.5;
        }
    }
    memset(&b, 0, sizeof b);
    b.npositions = 3;
    b.positions = pos;
    b.ngroups = 6;
    b.groups = grp;
    b.worst_position = 0;
    assert_int_equal(eigcal_diag_curved_sentence(&b, &ls, 0.1, msg, sizeof msg), 1);
    assert_non_null(strstr(msg, "the screen looks curved (a curved monitor?): at 3 of 3 positions"));
    /* both directions bow alike: not a cylinder */
    for (p = 0; p < 3; p++) {
        grp[2 * p + 1].bow_px = grp[2 * p + 1].rms_px = 0.8;
        grp[2 * p + 1].z = 50.0;
    }
    assert_int_equal(eigcal_diag_curved_sentence(&b, &ls, 0.1, msg, sizeof msg), 0);
    assert_string_equal(msg, "");
    /* one cylinder-like position of three is not enough */
    grp[1].bow_px = grp[1].rms_px = 0.05;
    grp[1].z = 0.5;
    assert_int_equal(eigcal_diag_curved_sentence(&b, &ls, 0.1, msg, sizeof msg), 0);
    eigcal_lineset_free(&ls);
}

/* A bow of about 0.3 px in position 3 is found there, with its size; clean lines give none. */
static void test_bow_found_in_one_position(void **state)
{
    struct tu_lens lens;
    struct eigcal_lineset ls;
    struct eigcal_model m;
    struct eigcal_lm_report rep;
    struct eigcal_bow bow, exact;
    struct eigcal_lines L;
    char msg[256];
    const struct eigcal_bow_unit *w;
    (void)state;
    /* exact lines first: the size of the rendered bow without noise is the reference */
    make_lines(0.0, 13, 0.0, 3, 0.0034, &ls, &lens);
    L = eigcal_lineset_view(&ls);
    assert_int_equal(eigcal_diag_bow(&lens.model, &L, &ls, USE_STD, 0.3, &exact), 0);
    assert_true(exact.worst_position >= 0);
    assert_int_equal(exact.positions[exact.worst_position].id, 3);
    {
        /* every other position is exactly straight */
        int k;
        for (k = 0; k < exact.npositions; k++)
            if (exact.positions[k].id != 3) assert_true(exact.positions[k].rms_px < 1e-6);
    }
    print_message("exact bow: %.4f px (rms %.4f)\n", exact.positions[exact.worst_position].bow_px,
                  exact.positions[exact.worst_position].rms_px);
    eigcal_lineset_free(&ls);

    L = fitted_lines(0.3, 13, 0.0, 3, 0.0034, &ls, &lens, &m, &rep);
    assert_int_equal(eigcal_diag_bow(&m, &L, &ls, USE_STD, 0.0, &bow), 0);
    assert_int_equal(bow.npositions, 10);
    w = &bow.positions[bow.worst_position];
    print_message("noisy bow: position %d, %.4f +- %.4f px, rms %.4f, z %.1f\n", w->id, w->bow_px, w->se_px,
                  w->rms_px, w->z);
    assert_int_equal(w->id, 3);
    assert_true(w->z > EIGCAL_DIAG_BOW_Z);
    assert_near(fabs(exact.positions[exact.worst_position].bow_px), 0.3, 0.08);
    assert_near(w->bow_px, exact.positions[exact.worst_position].bow_px, 0.05);
    assert_int_equal(eigcal_diag_bow_sentence(&bow, &ls, msg, sizeof msg), 1);
    assert_non_null(strstr(msg, "the lines of position 3 bow by about 0.3"));
    assert_non_null(strstr(msg, "px: the target is not flat"));
    eigcal_diag_bow_free(&bow);
    /* without positions the worst group is named, and it is one of position 3's */
    assert_int_equal(eigcal_diag_bow(&m, &L, NULL, USE_STD, 0.0, &bow), 0);
    assert_int_equal(bow.npositions, 0);
    assert_int_equal(eigcal_diag_bow_sentence(&bow, &ls, msg, sizeof msg), 1);
    {
        int id = -1, g;
        assert_int_equal(sscanf(msg, "the lines of group %d bow", &id), 1);
        g = eigcal_lineset_group_index(&ls, id);
        assert_true(g >= 0);
        assert_int_equal(eigcal_lineset_group_position(&ls, g), 3);
    }
    eigcal_diag_bow_free(&bow);
    eigcal_diag_bow_free(&exact);
    eigcal_lineset_free(&ls);

    L = fitted_lines(0.3, 13, 0.0, -1, 0.0, &ls, &lens, &m, &rep);
    assert_int_equal(eigcal_diag_bow(&m, &L, &ls, USE_STD, 0.0, &bow), 0);
    w = &bow.positions[bow.worst_position];
    print_message("clean: worst position %d z %.2f\n", w->id, w->z);
    assert_true(w->z < EIGCAL_DIAG_BOW_Z);
    assert_int_equal(eigcal_diag_bow_sentence(&bow, &ls, msg, sizeof msg), 0);
    eigcal_diag_bow_free(&bow);
    eigcal_lineset_free(&ls);
}

/* The real checkerboard set: J3 far above its expectation, a skew of about 0.17 degrees
 * with one sign over the images, and the leave-one-image-out spread at 55 degrees. */
static void test_fisheye1_real_board(void **state)
{
    struct eigcal_lineset ls;
    struct eigcal_model m;
    struct eigcal_lm_report rep;
    struct eigcal_consistency cs;
    struct eigcal_skew sk;
    struct eigcal_lines L;
    char err[512], msg[256];
    size_t n;
    double *work;
    (void)state;
    assert_int_equal(eigcal_lineset_read("tests/data/fisheye1.lines", &ls, err, sizeof err), 0);
    L = eigcal_lineset_view(&ls);
    {
        /* the tool's defaults: equisolid, guess scan, degree 6 */
        struct eigcal_lm_options o = eigcal_lm_options_default();
        n = eigcal_lm_work_doubles(9, L.nlines);
        work = malloc(n * sizeof *work);
        assert_non_null(work);
        assert_int_equal(eigcal_guess(&m, EIGCAL_PROJ_EQUISOLID, ls.width, ls.height, &L, NULL, 0.0), EIGCAL_OK);
        assert_int_equal(eigcal_guess_scan(&m, &L, work, n), EIGCAL_OK);
        assert_int_equal(eigcal_calibrate(&m, &L, 6, &o, &rep, work, n), EIGCAL_OK);
        free(work);
        print_message("fisheye1: u0 %.3f v0 %.3f f %.3f\n", m.u0, m.v0, m.f);
        assert_near(m.u0, 543.0, 1.0);
        assert_near(m.v0, 377.5, 1.0);
    }
    assert_int_equal(eigcal_diag_consistency(&m, &L, USE_STD, 0.0, &cs), 0);
    print_message("fisheye1: sigma %.4f px; ratio J1 %.2f J2 %.2f J3 %.1f (expected %.1f %.1f %.1f)\n", cs.sigma,
                  cs.ratio[0], cs.ratio[1], cs.ratio[2], cs.expected[0], cs.expected[1], cs.expected[2]);
    assert_true(cs.ratio[2] > 50.0);
    assert_true(cs.ratio[1] < EIGCAL_DIAG_RATIO_WARN);
    assert_int_equal(eigcal_diag_consistency_sentence(&cs, 2, msg, sizeof msg), 1);
    print_message("fisheye1: %s\n", msg);
    assert_int_equal(eigcal_diag_skew(&m, &L, USE_STD, &sk, NULL), 0);
    print_message("fisheye1: skew %.4f +- %.4f deg, %d of %d pairs same sign\n", sk.skew_deg, sk.se_deg,
                  sk.nsame_sign, sk.npairs);
    assert_near(fabs(sk.skew_deg), 0.17, 0.04);
    assert_true(sk.nsame_sign >= 13);
    assert_int_equal(eigcal_diag_skew_sentence(&sk, msg, sizeof msg), 1);
    print_message("fisheye1: %s\n", msg);
    {
        /* down-weighting J3: the centre moves towards the free-board re-adjustment */
        struct eigcal_model mr = m;
        struct eigcal_lm_options o = eigcal_lm_options_default();
        assert_int_equal(eigcal_diag_fit_downweighted(&mr, &L, &o, cs.sigma, cs.ratio[2], NULL), 0);
        print_message("fisheye1: down-weighted centre %.3f %.3f (moved %.3f px)\n", mr.u0, mr.v0,
                      hypot(mr.u0 - m.u0, mr.v0 - m.v0));
        assert_true(hypot(mr.u0 - m.u0, mr.v0 - m.v0) > 0.2);
        assert_int_equal(eigcal_diag_skew(&mr, &L, USE_STD, &sk, NULL), 0);
        print_message("fisheye1: skew at the down-weighted fit %.4f +- %.4f deg\n", sk.skew_deg, sk.se_deg);
        {
            struct eigcal_ortho_result res;
            struct eigcal_model md = m;
            assert_int_equal(eigcal_diag_robust_ortho(&md, &L, &o, &cs, &res), 0);
            print_message("fisheye1: default robust method %d: centre %.3f %.3f, skew %.4f +- %.4f deg, "
                          "J3 ratio %.1f -> %.2f\n", res.method, md.u0, md.v0, res.skew_deg, res.se_deg,
                          res.ratio3, res.ratio3_skew);
            assert_int_equal(res.method, EIGCAL_ORTHO_SKEW);
            /* the free-board re-adjustment of the data set's README: (543.578, 377.879) */
            assert_true(hypot(md.u0 - 543.578, md.v0 - 377.879) < 0.2);
            assert_true(hypot(m.u0 - 543.578, m.v0 - 377.879) > 0.5);
            assert_near(res.skew_deg, 0.17, 0.04);
        }
        mr = m;
        {
            double skew;
            int it;
            assert_int_equal(eigcal_diag_fit_skew(&mr, &L, &o, cs.sigma, &skew, &it), 0);
            print_message("fisheye1: common-skew fit: centre %.3f %.3f (moved %.3f px), skew %.4f deg, %d steps\n",
                          mr.u0, mr.v0, hypot(mr.u0 - m.u0, mr.v0 - m.v0), skew, it);
        }
    }
    if (!getenv("EIGCAL_QUICK")) {
        double th = 55.0 * EIGCAL_PI / 180.0, rstd, rsh;
        struct eigcal_jackknife jk;
        assert_int_equal(eigcal_diag_jackknife(&ls, &m, EIGCAL_JK_AUTO, refit, NULL, &th, 1, &jk, &rstd, &rsh, err,
                                               sizeof err),
                         0);
        print_message("fisheye1: jackknife over %d images: std u0 %.3f v0 %.3f f %.3f; r(55) std %.3f, "
                      "largest shift %.3f px\n",
                      jk.nused, jk.std_resampled[0], jk.std_resampled[1], jk.std_resampled[2], rstd, rsh);
        assert_int_equal(jk.unit, EIGCAL_JK_POSITION);
        assert_int_equal(jk.nused, 15);
        assert_true(rstd > 0.5); /* well above the analytic 0.13 px */
        {
            /* with the common skew taken out the images agree far better */
            struct eigcal_model mr = m;
            struct eigcal_lm_options o = eigcal_lm_options_default();
            struct eigcal_ortho_result res;
            double rstd2, rsh2;
            assert_int_equal(eigcal_diag_robust_ortho(&mr, &L, &o, &cs, &res), 0);
            assert_int_equal(eigcal_diag_jackknife(&ls, &mr, EIGCAL_JK_AUTO, refit_robust, NULL, &th, 1, &jk, &rstd2,
                                                   &rsh2, err, sizeof err),
                             0);
            print_message("fisheye1: robust jackknife: std u0 %.3f v0 %.3f f %.3f; r(55) std %.3f, largest shift "
                          "%.3f px\n",
                          jk.std_resampled[0], jk.std_resampled[1], jk.std_resampled[2], rstd2, rsh2);
            assert_int_equal(jk.nused, 15);
            assert_true(rstd2 < 0.5 * rstd);
        }
    }
    {
        struct eigcal_bow bow;
        assert_int_equal(eigcal_diag_bow(&m, &L, &ls, USE_STD, cs.sigma, &bow), 0);
        if (bow.worst_position >= 0) {
            const struct eigcal_bow_unit *w = &bow.positions[bow.worst_position];
            print_message("fisheye1: worst bow position %d: %.3f +- %.3f px, rms %.3f, z %.1f\n", w->id, w->bow_px,
                          w->se_px, w->rms_px, w->z);
        }
        if (eigcal_diag_bow_sentence(&bow, &ls, msg, sizeof msg)) print_message("fisheye1: %s\n", msg);
        assert_int_equal(bow.npositions, 15);
        eigcal_diag_bow_free(&bow);
    }
    eigcal_lineset_free(&ls);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_jackknife_std_of_mean_is_exact),
        cmocka_unit_test(test_jackknife_units_and_subsets),
        cmocka_unit_test(test_jackknife_matches_spread_over_trials),
        cmocka_unit_test(test_coverage_of_the_data),
        cmocka_unit_test(test_errno_codes),
        cmocka_unit_test(test_combine_and_band),
        cmocka_unit_test(test_consistency_clean_near_one),
        cmocka_unit_test(test_skew_detected_and_downweighted),
        cmocka_unit_test(test_robust_ortho_default),
        cmocka_unit_test(test_bow_found_in_one_position),
        cmocka_unit_test(test_curved_screen_named),
        cmocka_unit_test(test_fisheye1_real_board),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
