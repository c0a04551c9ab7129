/* Tests of host/calib/export_wide: fits to lenses each model represents exactly, the
 * projection formulas against the papers' vector forms, mrcal's spline layout, the bands,
 * and the refusal of absurd models. (The files are read back by their clients in
 * tests/e2e/export_wide.sh.) */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <setjmp.h>
#include <cmocka.h>

#include "testutil.h"

#include "support/assert_near.h"
#include "eigcal/model.h"
#include "host/io/calib_io.h"
#include "host/calib/export.h"
#include "host/calib/export_wide.h"

#define DEG (EIGCAL_PI / 180.0)

static struct eigcal_calib calib;
static struct eigcal_wide_fit fit;
static char err[512];

static void make_calib(int projection, double f, const double *a, int degree, double covered)
{
    assert_int_equal(tu_calib_1280(&calib, projection, f, a, degree), EIGCAL_OK);
    if (covered > 0.0) {
        calib.has_coverage = 1;
        calib.coverage.theta_min_deg = 1.0;
        calib.coverage.theta_max_deg = covered;
    }
}

static void unit_ray(double theta, double phi, double X[3])
{
    X[0] = sin(theta) * cos(phi);
    X[1] = sin(theta) * sin(phi);
    X[2] = cos(theta);
}

/* A stereographic lens is Mei's model with xi = 1, the double sphere with xi = 0 and
 * alpha = 1/2, EUCM with alpha = 1/2 and beta = 1, and mrcal's spline at zero. */
static void test_wide_stereographic_exact(void **state)
{
    int i;
    (void)state;
    make_calib(EIGCAL_PROJ_STEREOGRAPHIC, 330.0, NULL, 0, 112.0);
    assert_int_equal(eigcal_export_fit_wide(&calib, EIGCAL_WIDE_OMNIDIR, &fit, err, sizeof err), 0);
    assert_near(fit.xi, 1.0, 1e-6);
    assert_near(fit.fx, 660.0, 1e-4);
    assert_near(fit.k1, 0.0, 1e-6);
    assert_near(fit.k2, 0.0, 1e-6);
    assert_true(fit.max_px < 1e-6);
    assert_near(fit.theta_top_deg, 112.0, 1e-12);
    assert_near(fit.theta_valid_deg, 112.0, 1e-12);
    assert_true(fit.cx == 641.5 && fit.cy == 398.25);

    assert_int_equal(eigcal_export_fit_wide(&calib, EIGCAL_WIDE_DS, &fit, err, sizeof err), 0);
    assert_near(fit.xi, 0.0, 1e-6);
    assert_near(fit.alpha, 0.5, 1e-6);
    assert_near(fit.fx, 330.0, 1e-4);
    assert_true(fit.max_px < 1e-6);

    assert_int_equal(eigcal_export_fit_wide(&calib, EIGCAL_WIDE_EUCM, &fit, err, sizeof err), 0);
    assert_near(fit.alpha, 0.5, 1e-6);
    assert_near(fit.beta, 1.0, 1e-6);
    assert_near(fit.fx, 330.0, 1e-4);
    assert_true(fit.max_px < 1e-6);

    assert_int_equal(eigcal_export_fit_wide(&calib, EIGCAL_WIDE_MRCAL, &fit, err, sizeof err), 0);
    assert_near(fit.fx, 330.0, 1e-4);
    for (i = 0; i < 2 * fit.nx * fit.ny; i++) assert_near(fit.ctrl[i], 0.0, 1e-7);
    assert_true(fit.max_px < 1e-6);
    assert_true(fit.fov_x_deg >= 224 && fit.theta_model_deg >= 112.0);
}

/* An equidistant lens r = f theta is OCamCalib's invpol rho(t) = f (t + pi/2) exactly. */
static void test_wide_ocam_equidistant(void **state)
{
    int i;
    (void)state;
    make_calib(EIGCAL_PROJ_EQUIDISTANT, 300.0, NULL, 0, 100.0);
    assert_int_equal(eigcal_export_fit_wide(&calib, EIGCAL_WIDE_OCAM, &fit, err, sizeof err), 0);
    assert_int_equal(fit.n_inv, 4);
    assert_near(fit.inv[0], 300.0 * EIGCAL_PI / 2.0, 1e-6);
    assert_near(fit.inv[1], 300.0, 1e-6);
    for (i = 2; i < fit.n_inv; i++) assert_near(fit.inv[i], 0.0, 1e-6);
    assert_true(fit.max_px < 1e-6);
    /* ss(0) = -f (the focal length on the axis; its weight in pixels vanishes at the centre,
     * so it is pinned loosely), ss1 = 0, the error as pixels is small */
    assert_near(fit.ss[0], -300.0, 0.05);
    assert_true(fit.ss[1] == 0.0);
    assert_true(fit.ocam_ss_max_px < EIGCAL_WIDE_GOOD_PX);
}

/* The projections against the vector forms of the papers, at rays of any length. */
static void test_wide_project_formulas(void **state)
{
    struct eigcal_wide_fit w;
    double X[3], x, y, th, phi = 0.7, len = 3.5;
    int i;
    (void)state;
    memset(&w, 0, sizeof w);
    w.cx = 600.0;
    w.cy = 400.0;
    w.fx = 300.0;
    for (i = 1; i <= 11; i++) {
        double d1, d2, k, den, m[2], mm, r2, xe, ye;
        th = i * 10.0 * DEG;
        unit_ray(th, phi, X);
        X[0] *= len; X[1] *= len; X[2] *= len;
        d1 = len;
        /* Mei: m = X / (z + xi |X|) */
        w.kind = EIGCAL_WIDE_OMNIDIR;
        w.xi = 1.3; w.k1 = 0.05; w.k2 = -0.004;
        m[0] = X[0] / (X[2] + w.xi * d1);
        m[1] = X[1] / (X[2] + w.xi * d1);
        r2 = m[0] * m[0] + m[1] * m[1];
        mm = 1.0 + w.k1 * r2 + w.k2 * r2 * r2;
        assert_int_equal(eigcal_wide_project(&w, X, &x, &y), 0);
        assert_near(x, w.fx * m[0] * mm + w.cx, 1e-9);
        assert_near(y, w.fx * m[1] * mm + w.cy, 1e-9);
        /* double sphere */
        w.kind = EIGCAL_WIDE_DS;
        w.xi = -0.2; w.alpha = 0.6;
        k = w.xi * d1 + X[2];
        d2 = sqrt(X[0] * X[0] + X[1] * X[1] + k * k);
        den = w.alpha * d2 + (1.0 - w.alpha) * k;
        assert_int_equal(eigcal_wide_project(&w, X, &x, &y), 0);
        assert_near(x, w.fx * X[0] / den + w.cx, 1e-9);
        assert_near(y, w.fx * X[1] / den + w.cy, 1e-9);
        /* EUCM */
        w.kind = EIGCAL_WIDE_EUCM;
        w.alpha = 0.62; w.beta = 1.1;
        d2 = sqrt(w.beta * (X[0] * X[0] + X[1] * X[1]) + X[2] * X[2]);
        den = w.alpha * d2 + (1.0 - w.alpha) * X[2];
        assert_int_equal(eigcal_wide_project(&w, X, &x, &y), 0);
        xe = w.fx * X[0] / den + w.cx;
        ye = w.fx * X[1] / den + w.cy;
        assert_near(x, xe, 1e-9);
        assert_near(y, ye, 1e-9);
    }
    /* the double sphere's validity: z > -w2 |X| with w1 = (1 - alpha) / alpha = 2/3,
     * w2 = (w1 + xi) / sqrt(2 w1 xi + xi^2 + 1): about 122.1 degrees here */
    w.kind = EIGCAL_WIDE_DS;
    w.xi = -0.2; w.alpha = 0.6;
    {
        double w1 = 0.4 / 0.6, w2 = (w1 - 0.2) / sqrt(2.0 * w1 * -0.2 + 0.04 + 1.0);
        double lim = acos(-w2);
        unit_ray(lim - 0.01, phi, X);
        assert_int_equal(eigcal_wide_project(&w, X, &x, &y), 0);
        unit_ray(lim + 0.01, phi, X);
        assert_int_equal(eigcal_wide_project(&w, X, &x, &y), -EDOM);
    }
    /* OCamCalib: invpol in t = atan(-z / |xy|), the centre (row, col) = (cy, cx) */
    w.kind = EIGCAL_WIDE_OCAM;
    w.n_inv = 3;
    w.inv[0] = 400.0; w.inv[1] = 250.0; w.inv[2] = -10.0;
    unit_ray(100.0 * DEG, phi, X);
    assert_int_equal(eigcal_wide_project(&w, X, &x, &y), 0);
    {
        double t = 10.0 * DEG, rho = 400.0 + 250.0 * t - 10.0 * t * t;
        assert_near(x, w.cx + rho * cos(phi), 1e-9);
        assert_near(y, w.cy + rho * sin(phi), 1e-9);
    }
}

/* mrcal's spline: constant control points shift every point by that constant (the cubic
 * B-spline weights sum to 1), and control points set to a linear function of the knot
 * position (mrcal's knot layout, knots_for_splined_models) give that function back. */
static void test_wide_mrcal_spline_layout(void **state)
{
    struct eigcal_wide_fit w;
    double X[3], x, y, spu, u_edge;
    int i, j, k;
    (void)state;
    memset(&w, 0, sizeof w);
    w.kind = EIGCAL_WIDE_MRCAL;
    w.nx = w.ny = 10;
    w.fov_x_deg = 200;
    w.fx = 250.0;
    w.cx = 640.0;
    w.cy = 400.0;
    for (i = 0; i < w.nx * w.ny; i++) {
        w.ctrl[2 * i] = 0.01;
        w.ctrl[2 * i + 1] = -0.02;
    }
    for (k = 0; k < 20; k++) {
        double th = (5.0 + 4.5 * k) * DEG, phi = 0.3 * k, u;
        unit_ray(th, phi, X);
        u = 2.0 * tan(th / 2.0);
        assert_int_equal(eigcal_wide_project(&w, X, &x, &y), 0);
        assert_near(x, (u * cos(phi) + 0.01) * w.fx + w.cx, 1e-9);
        assert_near(y, (u * sin(phi) - 0.02) * w.fx + w.cy, 1e-9);
    }
    u_edge = 2.0 * tan(100.0 / 2.0 * DEG);
    spu = (w.nx - 3) / (2.0 * u_edge);
    for (j = 0; j < w.ny; j++)
        for (i = 0; i < w.nx; i++) {
            double ux = (i - (w.nx - 1) / 2.0) / spu, uy = (j - (w.ny - 1) / 2.0) / spu;
            w.ctrl[2 * (j * w.nx + i)] = 0.1 * ux - 0.03 * uy;
            w.ctrl[2 * (j * w.nx + i) + 1] = 0.02 * uy;
        }
    for (k = 0; k < 20; k++) {
        double th = (5.0 + 4.7 * k) * DEG, phi = 0.37 * k, ux, uy;
        unit_ray(th, phi, X);
        ux = 2.0 * tan(th / 2.0) * cos(phi);
        uy = 2.0 * tan(th / 2.0) * sin(phi);
        if (fabs(ux) > u_edge || fabs(uy) > u_edge) continue;
        assert_int_equal(eigcal_wide_project(&w, X, &x, &y), 0);
        assert_near(x, (ux + 0.1 * ux - 0.03 * uy) * w.fx + w.cx, 1e-9);
        assert_near(y, (uy + 0.02 * uy) * w.fx + w.cy, 1e-9);
    }
}

/* Bands: 0-60, 60-90, then 10-degree bands cut at the covered theta; a lens with
 * distortion terms is followed by the linear models within 0.1 px; the parametric ones
 * report what they cannot follow. */
static void test_wide_bands_and_demo_lens(void **state)
{
    static const double a[2] = { -0.01, 0.002 };
    static const double want[5] = { 0.0, 60.0, 90.0, 100.0, 108.0 };
    int b, kind;
    (void)state;
    eigcal_calib_init(&calib);
    calib.width = 640;
    calib.height = 480;
    assert_int_equal(eigcal_model_init(&calib.model, EIGCAL_PROJ_STEREOGRAPHIC, 150.0, 321.3,
                                       238.2, 150.0), EIGCAL_OK);
    assert_int_equal(eigcal_model_set_degree(&calib.model, 2), EIGCAL_OK);
    calib.model.a[0] = a[0];
    calib.model.a[1] = a[1];
    calib.has_coverage = 1;
    calib.coverage.theta_max_deg = 108.0;
    for (kind = EIGCAL_WIDE_OMNIDIR; kind <= EIGCAL_WIDE_MRCAL; kind++) {
        double mx = 0.0;
        assert_int_equal(eigcal_export_fit_wide(&calib, kind, &fit, err, sizeof err), 0);
        assert_int_equal(fit.nbands, 4);
        for (b = 0; b < 4; b++) {
            assert_near(fit.band[b].lo_deg, want[b], 1e-12);
            assert_near(fit.band[b].hi_deg, want[b + 1], 1e-12);
            assert_true(fit.band[b].count > 0);
            assert_true(fit.band[b].rms_px <= fit.band[b].max_px);
            if (fit.band[b].max_px > mx) mx = fit.band[b].max_px;
        }
        assert_near(fit.max_px, mx, 1e-12);
        assert_near(fit.theta_valid_deg, 108.0, 1e-12);
        assert_true(fit.theta_accurate_deg <= fit.theta_valid_deg);
        if (kind == EIGCAL_WIDE_OCAM || kind == EIGCAL_WIDE_MRCAL) {
            assert_true(fit.max_px < 0.01);
            assert_near(fit.theta_accurate_deg, 108.0, 1e-12);
        } else {
            assert_true(fit.max_px < 10.0);
        }
    }
    /* below 60 degrees there is one band */
    calib.coverage.theta_max_deg = 45.0;
    assert_int_equal(eigcal_export_fit_wide(&calib, EIGCAL_WIDE_EUCM, &fit, err, sizeof err), 0);
    assert_int_equal(fit.nbands, 1);
    assert_near(fit.band[0].hi_deg, 45.0, 1e-12);
    /* without coverage, the lens's own branch end (here beyond 179 deg: capped) */
    calib.has_coverage = 0;
    calib.model.degree = 0;
    assert_int_equal(eigcal_export_fit_wide(&calib, EIGCAL_WIDE_OCAM, &fit, err, sizeof err), 0);
    assert_near(fit.theta_top_deg, 179.0, 1e-9);
    assert_int_equal(fit.top_from_coverage, 0);
}

/* f = 1e300, a centre far outside, non-finite values and an empty image are refused with
 * the value and the limit; the fit refuses them too. */
static void test_check_model_refuses_absurd(void **state)
{
    (void)state;
    make_calib(EIGCAL_PROJ_STEREOGRAPHIC, 330.0, NULL, 0, 100.0);
    assert_int_equal(eigcal_export_check_model(&calib, err, sizeof err), 0);
    calib.model.f = 1e300;
    assert_int_equal(eigcal_export_check_model(&calib, err, sizeof err), -EINVAL);
    assert_non_null(strstr(err, "f = 1e+300 px"));
    assert_non_null(strstr(err, "1.50944e+06"));
    assert_int_equal(eigcal_export_fit_wide(&calib, EIGCAL_WIDE_DS, &fit, err, sizeof err), -EINVAL);
    calib.model.f = NAN;
    assert_int_equal(eigcal_export_check_model(&calib, err, sizeof err), -EINVAL);
    assert_non_null(strstr(err, "non-finite"));
    calib.model.f = 330.0;
    calib.model.u0 = 1e300;
    assert_int_equal(eigcal_export_check_model(&calib, err, sizeof err), -EINVAL);
    assert_non_null(strstr(err, "u0 = 1e+300"));
    calib.model.u0 = 641.5;
    calib.model.v0 = -900.0;
    assert_int_equal(eigcal_export_check_model(&calib, err, sizeof err), -EINVAL);
    assert_non_null(strstr(err, "v0 = -900"));
    calib.model.v0 = 398.25;
    assert_int_equal(eigcal_model_set_degree(&calib.model, 1), EIGCAL_OK);
    calib.model.a[0] = INFINITY;
    assert_int_equal(eigcal_export_check_model(&calib, err, sizeof err), -EINVAL);
    assert_non_null(strstr(err, "a1"));
    calib.model.a[0] = 0.0;
    calib.width = 0;
    assert_int_equal(eigcal_export_check_model(&calib, err, sizeof err), -EINVAL);
}

/* A fit goes only into the formats of its model; the files carry the parameters. */
static void test_wide_format_kinds(void **state)
{
    char *text = NULL;
    (void)state;
    make_calib(EIGCAL_PROJ_STEREOGRAPHIC, 330.0, NULL, 0, 100.0);
    assert_int_equal(eigcal_export_fit_wide(&calib, EIGCAL_WIDE_DS, &fit, err, sizeof err), 0);
    assert_int_equal(eigcal_export_wide_format(&calib, &fit, EIGCAL_EXPORT_EUCM_KALIBR, &text,
                                               err, sizeof err), -EINVAL);
    assert_null(text);
    assert_int_equal(eigcal_export_wide_format(&calib, &fit, EIGCAL_EXPORT_DS_KALIBR, &text,
                                               err, sizeof err), 0);
    assert_non_null(strstr(text, "camera_model: ds\n"));
    assert_non_null(strstr(text, "distortion_model: none\n"));
    assert_non_null(strstr(text, "resolution: [1280, 800]\n"));
    assert_non_null(strstr(text, "valid_theta_max_deg: 100.00"));
    free(text);
    assert_int_equal(eigcal_export_wide_format(&calib, &fit, EIGCAL_EXPORT_DS_BASALT, &text,
                                               err, sizeof err), 0);
    assert_non_null(strstr(text, "\"camera_type\": \"ds\""));
    assert_true(strncmp(text, "{\n  \"value0\"", 12) == 0);
    free(text);
    assert_int_equal(eigcal_export_format_kind(EIGCAL_EXPORT_OPENCV), -1);
    assert_int_equal(eigcal_export_format_kind(EIGCAL_EXPORT_MRCAL), EIGCAL_WIDE_MRCAL);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_wide_stereographic_exact),
        cmocka_unit_test(test_wide_ocam_equidistant),
        cmocka_unit_test(test_wide_project_formulas),
        cmocka_unit_test(test_wide_mrcal_spline_layout),
        cmocka_unit_test(test_wide_bands_and_demo_lens),
        cmocka_unit_test(test_check_model_refuses_absurd),
        cmocka_unit_test(test_wide_format_kinds),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
