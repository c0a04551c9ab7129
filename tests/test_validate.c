/* Tests of host/calib/validate: straightness and angle errors of lines through a
 * calibration, and the difference of two calibrations, against known answers. */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <jansson.h>
#include <unistd.h>

#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <setjmp.h>
#include <cmocka.h>

#include "assert_near.h"
#include "tmpdir.h"
#include "testutil.h"
#include "host/calib/validate.h"
#include "host/calib/validate_report.h"
#include "host/io/lines_io.h"
#include "host/synth/synthlines.h"


/* Band edges: [0,30) [30,60) [60,90) then ten degrees; out-of-range angles clamp. */
static void test_band_of_edges(void **state)
{
    static const double th[] = {-5.0, 0.0, 29.999, 30.0, 59.9, 60.0, 89.999, 90.0, 99.9, 100.0, 170.0, 180.0, 250.0};
    static const int want[] = {0, 0, 0, 1, 1, 2, 2, 3, 3, 4, 11, 11, 11};
    size_t i;
    double lo, hi;
    (void)state;
    for (i = 0; i < sizeof th / sizeof th[0]; i++) assert_int_equal(eigcal_validate_band_of(th[i]), want[i]);
    assert_int_equal(eigcal_validate_band_of(NAN), 0);
    for (i = 0; i < EIGCAL_VALIDATE_NBANDS; i++) {
        eigcal_validate_band_range((int)i, &lo, &hi);
        assert_int_equal(eigcal_validate_band_of(lo), (int)i);
        assert_int_equal(eigcal_validate_band_of(0.5 * (lo + hi)), (int)i);
    }
    eigcal_validate_band_range(EIGCAL_VALIDATE_NBANDS - 1, &lo, &hi);
    assert_near(hi, 180.0, 0.0);
}

/* The straightness RMS expected for isotropic noise sigma: two parameters per great circle. */
static double expected_rms(const struct eigcal_validate_result *v, double sigma)
{
    double n = (double)v->overall.npoints, l = (double)v->lines_valid;
    return sigma * sqrt((n - 2.0 * l) / n);
}

/* The true lens on its own noisy lines: the straightness is the injected noise, per
 * position too; without noise it is ~0. */
static void test_truth_gives_noise(void **state)
{
    struct tu_lens lens;
    struct eigcal_lineset ls;
    struct eigcal_validate_result v;
    char err[512];
    int w, k;
    long pts = 0;
    (void)state;
    for (w = 0; w < 3; w++) {
        tu_lens(w, &lens);
        assert_int_equal(tu_lines(&lens, 0.0, 3, &ls), 0);
        assert_int_equal(eigcal_validate_lines(&lens.model, &ls, &v, err, sizeof err), 0);
        assert_int_equal(v.lines_valid, ls.nlines);
        assert_true(v.overall.max_px < 1e-6);
        assert_true(v.parallel_max_deg < 1e-6);
        assert_true(v.pairs_valid > 0 && v.ortho_max_deg < 1e-6);
        eigcal_validate_result_free(&v);
        eigcal_lineset_free(&ls);

        assert_int_equal(tu_lines(&lens, 0.3, 11 + (unsigned long)w, &ls), 0);
        assert_int_equal(eigcal_validate_lines(&lens.model, &ls, &v, err, sizeof err), 0);
        print_message("lens %d: straightness %.4f px, expected %.4f\n", w, v.overall.rms_px, expected_rms(&v, 0.3));
        assert_near(v.overall.rms_px, expected_rms(&v, 0.3), 0.02 * 0.3);
        assert_true(v.overall.max_px > 2.0 * v.overall.rms_px && v.overall.max_px < 7.0 * 0.3);
        assert_int_equal(v.npositions, 10);
        for (k = 0, pts = 0; k < v.npositions; k++) {
            assert_int_equal(v.positions[k].position, k);
            assert_near(v.positions[k].s.rms_px, 0.3, 0.1 * 0.3);
            pts += v.positions[k].s.npoints;
        }
        assert_int_equal(pts, v.overall.npoints);
        /* Noise moves the planes a little: angle errors small but not zero. */
        assert_true(v.parallel_rms_deg > 0.0 && v.parallel_rms_deg < 0.2);
        eigcal_validate_result_free(&v);
        eigcal_lineset_free(&ls);
    }
}

/* The pixel distance from (x, y) to the image of the great circle with normal n, by brute
 * force: the arc within 0.02 rad of the point's own ray sampled every 1e-5 rad, projected,
 * nearest segment. An oracle that shares nothing with the module's construction (foot of
 * the perpendicular and the image tangent there). */
static double oracle_distance(const struct eigcal_model *m, const double n[3], double x, double y)
{
    double u[3], w[3], ray[3], best = HUGE_VAL, r_max, th_max, px = 0, py = 0, a0;
    double t[3] = {1, 0, 0}, len;
    int i, have = 0;
    const int N = 4000;
    eigcal_model_limits(m, &th_max, &r_max);
    if (fabs(n[0]) > 0.9) t[0] = 0, t[1] = 1;
    /* u, w: an orthonormal basis of the plane */
    u[0] = t[1] * n[2] - t[2] * n[1];
    u[1] = t[2] * n[0] - t[0] * n[2];
    u[2] = t[0] * n[1] - t[1] * n[0];
    len = sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2]);
    for (i = 0; i < 3; i++) u[i] /= len;
    w[0] = n[1] * u[2] - n[2] * u[1];
    w[1] = n[2] * u[0] - n[0] * u[2];
    w[2] = n[0] * u[1] - n[1] * u[0];
    if (eigcal_model_ray(m, x, y, ray, NULL) != EIGCAL_OK) return HUGE_VAL;
    a0 = atan2(ray[0] * w[0] + ray[1] * w[1] + ray[2] * w[2], ray[0] * u[0] + ray[1] * u[1] + ray[2] * u[2]);
    for (i = 0; i <= N; i++) {
        double a = a0 - 0.02 + 0.04 * i / N, X[3], qx, qy;
        int k;
        for (k = 0; k < 3; k++) X[k] = cos(a) * u[k] + sin(a) * w[k];
        if (eigcal_model_project_bounded(m, X, r_max, &qx, &qy) != EIGCAL_OK) {
            have = 0;
            continue;
        }
        if (have) {
            double ex = qx - px, ey = qy - py, l2 = ex * ex + ey * ey, s = 0.0, d;
            if (l2 > 0) s = ((x - px) * ex + (y - py) * ey) / l2;
            if (s < 0) s = 0;
            if (s > 1) s = 1;
            d = hypot(px + s * ex - x, py + s * ey - y);
            if (d < best) best = d;
        }
        px = qx;
        py = qy;
        have = 1;
    }
    return best;
}

/* f off by 1 % bends exact lines: the per-line RMS agrees with the brute-force distance to
 * the line's great circle, and doubling the error doubles the straightness. */
static void test_perturbed_f(void **state)
{
    struct tu_lens lens;
    struct eigcal_lineset ls;
    struct eigcal_validate_result v1, v2;
    struct eigcal_model m1, m2;
    char err[512];
    /* the brute-force oracle (4001 projections per point) is nearly all of the time:
     * EIGCAL_QUICK checks every sixth line against it, make test-long every third */
    const int every = getenv("EIGCAL_QUICK") != NULL ? 6 : 3;
    int k, checked = 0;
    (void)state;
    tu_lens(0, &lens);
    assert_int_equal(tu_lines(&lens, 0.0, 5, &ls), 0);
    m1 = m2 = lens.model;
    m1.f *= 1.01;
    m2.f *= 1.02;
    assert_int_equal(eigcal_validate_lines(&m1, &ls, &v1, err, sizeof err), 0);
    assert_int_equal(eigcal_validate_lines(&m2, &ls, &v2, err, sizeof err), 0);
    assert_true(v1.overall.rms_px > 0.05);
    assert_near(v2.overall.rms_px / v1.overall.rms_px, 2.0, 0.1);
    /* the outer bands bend more than the centre */
    assert_true(v1.bands[2].rms_px > v1.bands[0].rms_px);
    for (k = 0; k < ls.nlines; k += every) {
        const struct eigcal_validate_line *L = &v1.lines[k];
        double ss = 0.0, d, M[9] = {0};
        int i, a, b;
        if (!L->valid) continue;
        for (i = ls.line_start[k]; i < ls.line_start[k + 1]; i++) {
            double r[3];
            assert_int_equal(eigcal_model_ray(&m1, ls.xy[2 * i], ls.xy[2 * i + 1], r, NULL), EIGCAL_OK);
            for (a = 0; a < 3; a++)
                for (b = 0; b < 3; b++) M[3 * a + b] += r[a] * r[b];
            d = oracle_distance(&m1, L->normal, ls.xy[2 * i], ls.xy[2 * i + 1]);
            ss += d * d;
        }
        /* the normal is the smallest eigenvector: M n = lambda n with lambda tiny */
        {
            double mn[3], lam = 0.0, tr = M[0] + M[4] + M[8];
            for (a = 0; a < 3; a++) {
                mn[a] = M[3 * a] * L->normal[0] + M[3 * a + 1] * L->normal[1] + M[3 * a + 2] * L->normal[2];
                lam += mn[a] * L->normal[a];
            }
            assert_true(lam < 1e-4 * tr);
            for (a = 0; a < 3; a++) assert_true(fabs(mn[a] - lam * L->normal[a]) < 1e-10 * tr);
        }
        d = sqrt(ss / (double)L->npoints);
        assert_near(L->rms_px, d, 0.02 * d + 2e-4);
        checked++;
    }
    printf("perturbed f: %d lines checked against the oracle (every %d)\n", checked, every);
    assert_true(checked > 20);
    eigcal_validate_result_free(&v1);
    eigcal_validate_result_free(&v2);
    eigcal_lineset_free(&ls);
}

/* Radial lines through the principal point of an equidistant lens (straight through any
 * radial lens) with points at chosen theta: the bands count exactly those points, the
 * positions come from the group attributes, and every residual is ~0. */
static void test_band_counts(void **state)
{
    static const double th[3][5] = {{10, 20, 25, 31, 40}, {35, 50, 65, 95, 101}, {85, 92, 115, 125, 135}};
    static const char *const attrs[3] = {"position=4 angle=0", "angle=7 position=2", "position=x"};
    struct eigcal_model m;
    struct eigcal_lineset ls;
    struct eigcal_validate_result v;
    long want[EIGCAL_VALIDATE_NBANDS] = {0};
    int wantl[EIGCAL_VALIDATE_NBANDS] = {0};
    char err[512];
    int k, i, b;
    (void)state;
    assert_int_equal(eigcal_model_init(&m, EIGCAL_PROJ_EQUIDISTANT, 150.0, 400.0, 300.0, 100.0), EIGCAL_OK);
    eigcal_lineset_init(&ls, 800, 600);
    for (k = 0; k < 3; k++) {
        double xy[10], az = 0.3 + 1.1 * k;
        int last = -1;
        assert_int_equal(eigcal_lineset_add_group(&ls, 10 + k, attrs[k]), k);
        for (i = 0; i < 5; i++) {
            double r = 100.0 * th[k][i] * EIGCAL_PI / 180.0;
            xy[2 * i] = 400.0 + r * cos(az);
            xy[2 * i + 1] = 300.0 + r * sin(az);
            b = eigcal_validate_band_of(th[k][i]);
            want[b]++;
            if (b != last) wantl[b]++;
            last = b;
        }
        assert_int_equal(eigcal_lineset_add_line(&ls, k, 5, xy), k);
    }
    assert_int_equal(eigcal_lineset_group_position(&ls, 0), 4);
    assert_int_equal(eigcal_lineset_group_position(&ls, 1), 2);
    assert_int_equal(eigcal_lineset_group_position(&ls, 2), -1);
    assert_int_equal(eigcal_lineset_group_position(&ls, -1), -1);
    assert_int_equal(eigcal_validate_lines(&m, &ls, &v, err, sizeof err), 0);
    assert_int_equal(v.overall.npoints, 15);
    assert_int_equal(v.overall.nlines, 3);
    for (b = 0; b < EIGCAL_VALIDATE_NBANDS; b++) {
        assert_int_equal(v.bands[b].npoints, want[b]);
        assert_int_equal(v.bands[b].nlines, wantl[b]);
    }
    assert_int_equal(want[0], 3);
    assert_int_equal(want[3], 2);
    assert_true(v.overall.max_px < 1e-9);
    assert_int_equal(v.npositions, 3);
    assert_int_equal(v.positions[0].position, -1);
    assert_int_equal(v.positions[1].position, 2);
    assert_int_equal(v.positions[2].position, 4);
    assert_int_equal(v.positions[2].s.npoints, 5);
    assert_near(v.lines[0].theta_min_deg, 10.0, 1e-9);
    assert_near(v.lines[2].theta_max_deg, 135.0, 1e-9);
    assert_near(v.lines[1].theta_mean_deg, (35 + 50 + 65 + 95 + 101) / 5.0, 1e-9);
    eigcal_validate_result_free(&v);
    eigcal_lineset_free(&ls);
}

/* Two families of exact 3-D lines whose directions meet at 90 + 2 degrees, through a
 * fisheye: parallelism holds (0), and the pair's error is the 2 degree skew. */
static void test_ortho_skew_known(void **state)
{
    struct tu_lens lens;
    struct eigcal_lineset ls;
    struct eigcal_validate_result v;
    char err[512];
    const double skew = 2.0 * EIGCAL_PI / 180.0;
    const double dir[2][3] = {{1, 0, 0}, {cos(EIGCAL_PI / 2 + skew), sin(EIGCAL_PI / 2 + skew), 0}};
    int g, j, i;
    (void)state;
    tu_lens(0, &lens);
    eigcal_lineset_init(&ls, lens.width, lens.height);
    for (g = 0; g < 2; g++) assert_int_equal(eigcal_lineset_add_group(&ls, g, "position=0"), g);
    assert_int_equal(eigcal_lineset_add_ortho(&ls, 0, 1), 0);
    for (g = 0; g < 2; g++)
        for (j = 0; j < 5; j++) {
            double xy[2 * 41];
            /* a point off the line's direction, at depth 1 */
            double P[3] = {g ? 0.3 * (j - 2) : 0.1, g ? 0.1 : 0.3 * (j - 2), 1.0};
            for (i = 0; i < 41; i++) {
                double t = -1.5 + 3.0 * i / 40.0, X[3];
                X[0] = P[0] + t * dir[g][0];
                X[1] = P[1] + t * dir[g][1];
                X[2] = P[2] + t * dir[g][2];
                assert_int_equal(eigcal_model_project(&lens.model, X, &xy[2 * i], &xy[2 * i + 1]), EIGCAL_OK);
            }
            assert_true(eigcal_lineset_add_line(&ls, g, 41, xy) >= 0);
        }
    assert_int_equal(eigcal_validate_lines(&lens.model, &ls, &v, err, sizeof err), 0);
    assert_int_equal(v.groups_valid, 2);
    assert_true(v.parallel_max_deg < 1e-6);
    assert_int_equal(v.pairs_valid, 1);
    assert_near(v.pairs[0].error_deg, 2.0, 1e-6);
    assert_near(v.ortho_max_deg, 2.0, 1e-6);
    assert_near(fabs(v.groups[0].direction[0]), 1.0, 1e-9);
    eigcal_validate_result_free(&v);
    eigcal_lineset_free(&ls);
}

/* Lines wholly outside the valid field: an error that says so, nothing to free. */
static void test_no_line_in_field(void **state)
{
    struct tu_lens lens;
    struct eigcal_lineset ls;
    struct eigcal_validate_result v;
    const double xy[6] = {1e6, 1e6, 1.1e6, 1e6, 1.2e6, 1e6};
    char err[512];
    (void)state;
    tu_lens(0, &lens);
    eigcal_lineset_init(&ls, lens.width, lens.height);
    assert_int_equal(eigcal_lineset_add_line(&ls, -1, 3, xy), 0);
    assert_int_equal(eigcal_validate_lines(&lens.model, &ls, &v, err, sizeof err), -EINVAL);
    assert_non_null(strstr(err, "valid field"));
    assert_null(v.lines);
    eigcal_validate_result_free(&v);
    eigcal_validate_result_free(NULL);
    eigcal_lineset_free(&ls);
}

/* A model against itself differs by 0 everywhere. */
static void test_compare_self(void **state)
{
    struct tu_lens lens;
    struct eigcal_compare_result c;
    char err[512];
    int w, i;
    (void)state;
    for (w = 0; w < 3; w++) {
        tu_lens(w, &lens);
        assert_int_equal(eigcal_compare_models(&lens.model, &lens.model, lens.width, lens.height, NULL, &c, err, sizeof err), 0);
        assert_true(c.overall.n > 1000);
        assert_true(c.overall.max_px < 1e-6);
        assert_near(c.dpp, 0.0, 0.0);
        assert_true(c.ncurve >= 2 && c.ncurve <= EIGCAL_COMPARE_CURVE);
        for (i = 0; i < c.ncurve; i++) assert_true(fabs(c.curve[i][3]) < 1e-9);
        eigcal_compare_result_free(&c);
    }
}

/* u0 shifted by 0.5 px: 0.5 px at every grid point and in every band; f scaled by 1.01 on
 * an equidistant lens: 0.01 r at every grid point. */
static void test_compare_known_shifts(void **state)
{
    struct tu_lens lens;
    struct eigcal_compare_result c;
    struct eigcal_compare_options o = eigcal_compare_options_default();
    struct eigcal_model b;
    char err[512];
    int i, gx, gy, bands = 0;
    (void)state;
    tu_lens(0, &lens);
    b = lens.model;
    b.u0 += 0.5;
    assert_int_equal(eigcal_compare_models(&lens.model, &b, lens.width, lens.height, NULL, &c, err, sizeof err), 0);
    assert_near(c.du0, 0.5, 1e-12);
    assert_near(c.dpp, 0.5, 1e-12);
    assert_near(c.overall.rms_px, 0.5, 1e-6);
    assert_near(c.overall.max_px, 0.5, 1e-6);
    assert_int_equal(c.map_step, 4);
    for (i = 0; i < EIGCAL_VALIDATE_NBANDS; i++)
        if (c.bands[i].n > 0) {
            assert_near(c.bands[i].rms_px, 0.5, 1e-6);
            bands++;
        }
    assert_true(bands >= 3);
    assert_int_equal(c.ab.n + c.ba.n, c.overall.n);
    assert_int_equal(2 * c.grid_points, c.overall.n + c.outside);
    eigcal_compare_result_free(&c);

    tu_lens(1, &lens);
    b = lens.model;
    b.f *= 1.01;
    o.step = 5;
    o.theta_max_deg = 80.0;
    assert_int_equal(eigcal_compare_models(&lens.model, &b, lens.width, lens.height, &o, &c, err, sizeof err), 0);
    assert_int_equal(c.map_w, (lens.width - 1) / 5 + 1);
    /* the largest theta the grid meets below the cap */
    assert_true(c.theta_max_deg <= 80.0 && c.theta_max_deg > 79.0);
    for (i = 0; i < EIGCAL_VALIDATE_NBANDS; i++) {
        double lo;
        eigcal_validate_band_range(i, &lo, NULL);
        if (lo >= 80.0) assert_int_equal(c.bands[i].n, 0);
    }
    for (gy = 0; gy < c.map_h; gy++)
        for (gx = 0; gx < c.map_w; gx++) {
            double v = c.map[gy * c.map_w + gx];
            double r = hypot(gx * 5.0 - lens.model.u0, gy * 5.0 - lens.model.v0);
            if (isnan(v)) continue;
            assert_near(v, 0.01 * r, 1e-5);
        }
    /* r(theta) difference: 0.01 f theta */
    i = c.ncurve - 1;
    assert_near(c.curve[i][0], c.theta_max_deg, 1e-9);
    assert_near(c.curve[i][3], 0.01 * lens.model.f * c.theta_max_deg * EIGCAL_PI / 180.0, 1e-6);
    assert_near(c.overall.max_px, 0.01 * c.curve[i][1], 0.05);
    eigcal_compare_result_free(&c);
}

/* Models with no field in common on the image: an error. */
static void test_compare_disjoint(void **state)
{
    struct tu_lens lens;
    struct eigcal_compare_result c;
    struct eigcal_model b;
    char err[512];
    (void)state;
    tu_lens(0, &lens);
    b = lens.model;
    b.u0 += 1e5;
    assert_int_equal(eigcal_compare_models(&lens.model, &b, lens.width, lens.height, NULL, &c, err, sizeof err), -EINVAL);
    assert_non_null(strstr(err, "no valid field"));
    assert_null(c.map);
    b = lens.model;
    b.f = -1.0;
    assert_int_equal(eigcal_compare_models(&lens.model, &b, lens.width, lens.height, NULL, &c, err, sizeof err), -EINVAL);
}

/* The verdict: none without thresholds, pass at or under them, fail over either. */
static void test_verdict(void **state)
{
    struct eigcal_validate_result v;
    struct eigcal_compare_result c;
    struct eigcal_validate_meta m = eigcal_validate_meta_default();
    char why[256];
    (void)state;
    memset(&v, 0, sizeof v);
    memset(&c, 0, sizeof c);
    v.overall.rms_px = 0.3;
    v.overall.max_px = 1.2;
    c.overall.max_px = 0.7;
    assert_int_equal(eigcal_validate_verdict(&v, &m, why, sizeof why), -1);
    assert_int_equal(eigcal_compare_verdict(&c, &m, why, sizeof why), -1);
    m.max_rms_px = 0.3;
    assert_int_equal(eigcal_validate_verdict(&v, &m, why, sizeof why), 1);
    m.max_px = 1.0;
    assert_int_equal(eigcal_validate_verdict(&v, &m, why, sizeof why), 0);
    assert_non_null(strstr(why, "max 1.200 px > 1 px"));
    m.max_px = 2.0;
    m.max_rms_px = 0.29;
    assert_int_equal(eigcal_validate_verdict(&v, &m, why, sizeof why), 0);
    assert_non_null(strstr(why, "rms 0.300 px > 0.29 px"));
    assert_int_equal(eigcal_compare_verdict(&c, &m, why, sizeof why), 1);
    m.max_px = 0.5;
    assert_int_equal(eigcal_compare_verdict(&c, &m, why, sizeof why), 0);
}

/* The JSON holds the result's numbers (read back with jansson), the plots are PNGs, and a
 * set of files whose last cannot be written leaves none of them. */
static void test_outputs(void **state)
{
    struct tu_lens lens;
    struct eigcal_lineset ls;
    struct eigcal_validate_result v;
    struct eigcal_compare_result c;
    struct eigcal_validate_meta m = eigcal_validate_meta_default();
    struct eigcal_outfile out[4];
    struct eigcal_model b;
    json_t *root, *o;
    json_error_t je;
    char err[512], dir[512], p0[600], p1[600], p2[600];
    int i;
    (void)state;
    tu_lens(0, &lens);
    assert_int_equal(tu_lines(&lens, 0.2, 7, &ls), 0);
    assert_int_equal(eigcal_validate_lines(&lens.model, &ls, &v, err, sizeof err), 0);
    b = lens.model;
    b.v0 -= 0.25;
    assert_int_equal(eigcal_compare_models(&lens.model, &b, lens.width, lens.height, NULL, &c, err, sizeof err), 0);
    m.calib_path = "dir/a \"quoted\".json";
    m.input_path = "lines.txt";
    m.max_rms_px = 0.5;
    memset(out, 0, sizeof out);
    assert_int_equal(eigcal_validate_json(&v, &m, &out[0], err, sizeof err), 0);
    root = json_loadb((const char *)out[0].data, out[0].len, 0, &je);
    assert_non_null(root);
    assert_string_equal(json_string_value(json_object_get(root, "format")), "eigcal-validation");
    assert_string_equal(json_string_value(json_object_get(root, "calibration")), m.calib_path);
    assert_string_equal(json_string_value(json_object_get(root, "verdict")), "pass");
    o = json_object_get(root, "overall");
    assert_near(json_number_value(json_object_get(o, "rms_px")), v.overall.rms_px, 1e-9 * v.overall.rms_px);
    assert_int_equal(json_integer_value(json_object_get(o, "points")), v.overall.npoints);
    assert_int_equal((int)json_array_size(json_object_get(root, "lines")), ls.nlines);
    assert_int_equal((int)json_array_size(json_object_get(root, "by_position")), v.npositions);
    assert_true(json_is_null(json_object_get(json_object_get(root, "thresholds"), "max_px")));
    json_decref(root);
    assert_int_equal(eigcal_compare_json(&c, &m, &out[1], err, sizeof err), 0);
    root = json_loadb((const char *)out[1].data, out[1].len, 0, &je);
    assert_non_null(root);
    assert_near(json_number_value(json_object_get(json_object_get(root, "overall"), "max_px")), 0.25, 1e-6);
    assert_string_equal(json_string_value(json_object_get(root, "verdict")), "none");
    json_decref(root);
    assert_int_equal(eigcal_validate_plot_theta(&v, &m, &out[2], err, sizeof err), 0);
    assert_int_equal(eigcal_compare_plot_map(&c, &m, &out[3], err, sizeof err), 0);
    for (i = 2; i < 4; i++) {
        assert_true(out[i].len > 1000);
        assert_memory_equal(out[i].data, "\x89PNG\r\n\x1a\n", 8);
    }

    tu_make_tmpdir(dir, sizeof dir, "validate");
    snprintf(p0, sizeof p0, "%s/v.json", dir);
    snprintf(p1, sizeof p1, "%s/theta.png", dir);
    snprintf(p2, sizeof p2, "%s/missing/map.png", dir);
    out[0].path = p0;
    out[1].path = p1;
    out[2].path = p2;
    assert_int_equal(eigcal_output_check(p0, 0, err, sizeof err), 0);
    assert_int_equal(eigcal_output_check(p2, 0, err, sizeof err), -ENOENT);
    assert_non_null(strstr(err, "does not exist"));
    assert_int_equal(eigcal_output_check(dir, 0, err, sizeof err), -EINVAL);
    assert_int_equal(eigcal_outfiles_write(out, 3, err, sizeof err), -ENOENT);
    assert_non_null(strstr(err, "missing/map.png"));
    assert_int_equal(tu_count_entries(dir), 0);
    assert_int_equal(eigcal_outfiles_write(out, 2, err, sizeof err), 0);
    assert_int_equal(tu_count_entries(dir), 2);
    assert_int_equal(access(p1, R_OK), 0);
    tu_remove_tmpdir(dir);
    eigcal_outfiles_free(out, 4);
    eigcal_compare_result_free(&c);
    eigcal_validate_result_free(&v);
    eigcal_lineset_free(&ls);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_band_of_edges),
        cmocka_unit_test(test_truth_gives_noise),
        cmocka_unit_test(test_perturbed_f),
        cmocka_unit_test(test_band_counts),
        cmocka_unit_test(test_ortho_skew_known),
        cmocka_unit_test(test_no_line_in_field),
        cmocka_unit_test(test_compare_self),
        cmocka_unit_test(test_compare_known_shifts),
        cmocka_unit_test(test_compare_disjoint),
        cmocka_unit_test(test_verdict),
        cmocka_unit_test(test_outputs),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
