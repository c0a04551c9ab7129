/* Tests of host/export: the Kannala-Brandt fit against known lenses and the YAML files. */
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

#include "testutil.h"

#include "eigcal/model.h"
#include "host/io/calib_io.h"
#include "host/calib/export.h"

#define DEG (3.14159265358979323846 / 180.0)

static struct eigcal_calib calib;

static void make_calib(int projection, double f, const double *a, int degree)
{
    assert_int_equal(tu_calib_1280(&calib, projection, f, a, degree), EIGCAL_OK);
}

/* The numbers of the flow list "[ a, b, ... ]" that follows `key` (and then "data:" when
 * the key opens a matrix block) in text; returns how many were read. */
static int yaml_list(const char *text, const char *key, int block, double *v, int max)
{
    const char *p = strstr(text, key);
    int n = 0;
    if (!p) return -1;
    if (block) {
        p = strstr(p, "data:");
        if (!p) return -1;
    }
    p = strchr(p, '[');
    if (!p) return -1;
    p++;
    while (n < max) {
        char *end;
        double x = strtod(p, &end);
        if (end == p) break;
        v[n++] = x;
        p = end;
        while (*p == ' ' || *p == ',') p++;
        if (*p == ']') break;
    }
    return n;
}

/* An equidistant lens without correction terms is Kannala-Brandt with k = 0 exactly. */
static void test_fit_kb_equidistant_exact(void **state)
{
    struct eigcal_kb_fit fit;
    int j;
    (void)state;
    make_calib(EIGCAL_PROJ_EQUIDISTANT, 410.0, NULL, 0);
    assert_int_equal(eigcal_export_fit_kb(&calib.model, 0.0, &fit, NULL, 0), 0);
    assert_true(fabs(fit.fx - 410.0) < 1e-9);
    assert_true(fit.fy == fit.fx);
    assert_true(fit.cx == 641.5 && fit.cy == 398.25);
    for (j = 0; j < 4; j++) assert_true(fabs(fit.k[j]) < 1e-10);
    assert_true(fit.max_px < 1e-8);
    assert_true(fit.theta_fit_deg == EIGCAL_KB_THETA_MAX_DEG);
    for (j = 0; j < EIGCAL_KB_NRANGES - 1; j++) {
        assert_true(fit.range[j].count > 0);
        assert_true(fit.range[j].max_px < 1e-8);
    }
    assert_true(fit.theta_monotone_deg >= 180.0);
}

/* A stereographic lens is fitted closely below 60 degrees; the extrapolation past 90 fails. */
static void test_fit_kb_stereographic_small_below_60(void **state)
{
    struct eigcal_kb_fit fit;
    double r, th = 45.0 * DEG;
    (void)state;
    make_calib(EIGCAL_PROJ_STEREOGRAPHIC, 330.0, NULL, 0);
    assert_int_equal(eigcal_export_fit_kb(&calib.model, 0.0, &fit, NULL, 0), 0);
    assert_true(fit.range[0].count > 0 && fit.range[1].count > 0);
    assert_true(fit.range[0].max_px < 0.01);
    assert_true(fit.range[1].max_px < 0.01);
    assert_true(fit.range[2].max_px < 0.05);
    /* the true stereographic curve r = 2 f tan(theta / 2), by hand */
    r = 2.0 * 330.0 * tan(th / 2.0);
    assert_true(fabs(eigcal_kb_radius(&fit, th) - r) < 0.01);
    /* k1 of the series 2 tan(t/2) = t (1 + t^2/12 + ...) */
    assert_true(fabs(fit.k[0] - 1.0 / 12.0) < 0.01);
    assert_true(fit.range[3].count > 0);
    assert_true(fit.range[3].max_px > 1.0);
}

/* A lens with correction terms and coverage of 50 degrees: only that range is fitted. */
static void test_fit_kb_covered_range_limits_fit(void **state)
{
    const double a[2] = { -0.018, 0.0093 };
    struct eigcal_kb_fit fit;
    (void)state;
    make_calib(EIGCAL_PROJ_STEREOGRAPHIC, 320.0, a, 2);
    calib.has_coverage = 1;
    calib.coverage.theta_max_deg = 50.0;
    assert_true(fabs(eigcal_export_covered(&calib) - 50.0 * DEG) < 1e-15);
    assert_int_equal(
        eigcal_export_fit_kb(&calib.model, eigcal_export_covered(&calib), &fit, NULL, 0), 0);
    assert_true(fabs(fit.theta_fit_deg - 50.0) < 1e-9);
    assert_true(fit.range[0].count > 0);
    assert_true(fabs(fit.range[1].hi_deg - 50.0) < 1e-9);
    assert_int_equal(fit.range[2].count, 0);
    assert_int_equal(fit.range[3].count, 0);
    assert_true(fit.max_px < 0.05);
}

/* Bad models and a range under one degree are refused. */
static void test_fit_kb_bad_input_refused(void **state)
{
    struct eigcal_kb_fit fit;
    char err[256];
    (void)state;
    make_calib(EIGCAL_PROJ_EQUIDISTANT, 300.0, NULL, 0);
    assert_int_equal(eigcal_export_fit_kb(&calib.model, 0.5 * DEG, &fit, err, sizeof err),
                     -ENODATA);
    assert_non_null(strstr(err, "the Kannala-Brandt fit failed"));
    calib.model.f = -1.0;
    assert_int_equal(eigcal_export_fit_kb(&calib.model, 0.0, &fit, err, sizeof err), -EINVAL);
    calib.model.f = NAN;
    assert_int_equal(eigcal_export_fit_kb(&calib.model, 0.0, &fit, err, sizeof err), -EINVAL);
}

/* The export text (free it) of a calibration of make_calib's camera with the given base
 * projection and f, no deviations, in format (camera name as eigcal_export_format takes it);
 * the fit it holds in *fit. */
static char *fit_and_format(int projection, double f, int format, const char *name,
                            struct eigcal_kb_fit *fit)
{
    char *text = NULL, err[256];
    make_calib(projection, f, NULL, 0);
    assert_int_equal(eigcal_export_fit_kb(&calib.model, 0.0, fit, NULL, 0), 0);
    assert_int_equal(eigcal_export_format(&calib, fit, format, name, &text, err, sizeof err), 0);
    assert_non_null(text);
    return text;
}

/* The OpenCV YAML has the FileStorage header and matrices whose numbers read back exactly. */
static void test_format_opencv_numbers_read_back(void **state)
{
    struct eigcal_kb_fit fit;
    double v[16];
    char *text = NULL, err[256];
    int j;
    (void)state;
    text = fit_and_format(EIGCAL_PROJ_STEREOGRAPHIC, 330.0, EIGCAL_EXPORT_OPENCV, NULL, &fit);
    assert_non_null(text);
    assert_memory_equal(text, "%YAML:1.0\n---\n", 14);
    assert_non_null(strstr(text, "\nimage_width: 1280\n"));
    assert_non_null(strstr(text, "\nimage_height: 800\n"));
    assert_non_null(strstr(text, "\ncamera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n"
                                 "   dt: d\n"));
    assert_non_null(strstr(text, "\ndistortion_coefficients: !!opencv-matrix\n   rows: 4\n"
                                 "   cols: 1\n   dt: d\n"));
    assert_int_equal(yaml_list(text, "\ncamera_matrix:", 1, v, 16), 9);
    assert_true(v[0] == fit.fx && v[4] == fit.fy && v[2] == fit.cx && v[5] == fit.cy);
    assert_true(v[1] == 0.0 && v[3] == 0.0 && v[6] == 0.0 && v[7] == 0.0 && v[8] == 1.0);
    assert_int_equal(yaml_list(text, "\ndistortion_coefficients:", 1, v, 16), 4);
    for (j = 0; j < 4; j++) assert_true(v[j] == fit.k[j]);
    assert_non_null(strstr(text, "cannot be projected"));
    assert_non_null(strstr(text, "30-60 deg: max"));
    snprintf(err, sizeof err, "(%d samples;", EIGCAL_KB_SAMPLES);
    assert_non_null(strstr(text, err));
    free(text);
}

/* The ROS YAML says equidistant and carries D, K, P whose numbers read back exactly. */
static void test_format_ros_numbers_read_back(void **state)
{
    struct eigcal_kb_fit fit;
    double v[16];
    char *text;
    int j;
    (void)state;
    text = fit_and_format(EIGCAL_PROJ_EQUISOLID, 350.0, EIGCAL_EXPORT_ROS, "front_cam", &fit);
    assert_non_null(strstr(text, "\ndistortion_model: equidistant\n"));
    assert_non_null(strstr(text, "\ncamera_name: front_cam\n"));
    assert_null(strstr(text, "%YAML"));
    assert_int_equal(yaml_list(text, "\nD:", 0, v, 16), 4);
    for (j = 0; j < 4; j++) assert_true(v[j] == fit.k[j]);
    assert_int_equal(yaml_list(text, "\ndistortion_coefficients:", 1, v, 16), 4);
    for (j = 0; j < 4; j++) assert_true(v[j] == fit.k[j]);
    assert_int_equal(yaml_list(text, "\nK:", 0, v, 16), 9);
    assert_true(v[0] == fit.fx && v[2] == fit.cx && v[4] == fit.fy && v[5] == fit.cy);
    assert_int_equal(yaml_list(text, "\nP:", 0, v, 16), 12);
    assert_true(v[0] == fit.fx && v[2] == fit.cx && v[10] == 1.0 && v[3] == 0.0);
    assert_int_equal(yaml_list(text, "\nR:", 0, v, 16), 9);
    assert_true(v[0] == 1.0 && v[4] == 1.0 && v[8] == 1.0 && v[1] == 0.0);
    free(text);
}

/* An equidistant lens is Kannala-Brandt with k = 0, so an edge midpoint p undistorts to
 * (p - c) / f * tan(t) / t, t = |p - c| / f: with P at balance 1 all four such points land
 * inside the image and one on its edge, at balance 0 none inside and one on its edge. */
static void test_ros_projection_balance_edges(void **state)
{
    static const double bal[2] = { 0.0, 1.0 };
    struct eigcal_kb_fit fit;
    const double w = 1280.0, h = 800.0;
    const double mid[4][2] = { { 640, 0 }, { 1280, 400 }, { 640, 800 }, { 0, 400 } };
    char err[256];
    int b, i;
    (void)state;
    make_calib(EIGCAL_PROJ_EQUIDISTANT, 500.0, NULL, 0); /* edges at 73.5 deg at most */
    assert_int_equal(eigcal_export_fit_kb(&calib.model, 0.0, &fit, NULL, 0), 0);
    for (b = 0; b < 2; b++) {
        double on_edge = 1e9;
        int inside = 0;
        assert_int_equal(eigcal_export_ros_projection(&calib, &fit, bal[b], 0.0, err,
                                                      sizeof err), 0);
        assert_true(fit.P[0] > 0.0 && fit.P[0] == fit.P[5] && fit.P[10] == 1.0 && fit.P[3] == 0.0);
        for (i = 0; i < 4; i++) {
            double x = (mid[i][0] - fit.cx) / fit.fx, y = (mid[i][1] - fit.cy) / fit.fx;
            double t = hypot(x, y), s = t > 0.0 ? tan(t) / t : 1.0;
            double u = fit.P[0] * x * s + fit.P[2], v = fit.P[5] * y * s + fit.P[6];
            double d = i == 0 ? v : i == 1 ? w - u : i == 2 ? h - v : u; /* inward distance */
            if (d > -1e-6) inside++;
            if (fabs(d) < on_edge) on_edge = fabs(d);
        }
        assert_true(on_edge < 1e-6);
        if (b == 1) assert_int_equal(inside, 4);
        else assert_int_equal(inside, 1);
    }
}

/* --view-fov gives the perspective focal length and the centred principal point; a bad
 * balance or field of view is refused, and an equisolid lens whose edges lie past 90 deg
 * (theta_d clamped to pi/2 reaches 90 deg) is refused for --balance. */
static void test_ros_projection_fov_and_refusals(void **state)
{
    struct eigcal_kb_fit fit;
    char err[256];
    (void)state;
    make_calib(EIGCAL_PROJ_EQUIDISTANT, 400.0, NULL, 0);
    assert_int_equal(eigcal_export_fit_kb(&calib.model, 0.0, &fit, NULL, 0), 0);
    assert_int_equal(eigcal_export_ros_projection(&calib, &fit, 0.0, 90.0, err, sizeof err), 0);
    assert_true(fabs(fit.P[0] - 640.0) < 1e-9 && fit.P[2] == 639.5 && fit.P[6] == 399.5);
    assert_int_equal(eigcal_export_ros_projection(&calib, &fit, 1.5, 0.0, err, sizeof err),
                     -EINVAL);
    assert_int_equal(eigcal_export_ros_projection(&calib, &fit, 0.0, 180.0, err, sizeof err),
                     -EINVAL);
    make_calib(EIGCAL_PROJ_EQUISOLID, 300.0, NULL, 0);
    assert_int_equal(eigcal_export_fit_kb(&calib.model, 0.0, &fit, NULL, 0), 0);
    assert_int_equal(eigcal_export_ros_projection(&calib, &fit, 0.5, 0.0, err, sizeof err),
                     -EINVAL);
    assert_non_null(strstr(err, "--view-fov"));
}

/* A camera name YAML would misread is refused. */
static void test_format_bad_camera_name_refused(void **state)
{
    struct eigcal_kb_fit fit;
    char *text = NULL, err[256];
    (void)state;
    make_calib(EIGCAL_PROJ_EQUIDISTANT, 300.0, NULL, 0);
    assert_int_equal(eigcal_export_fit_kb(&calib.model, 0.0, &fit, NULL, 0), 0);
    assert_int_equal(eigcal_export_format(&calib, &fit, EIGCAL_EXPORT_ROS, "a: b", &text, err,
                                          sizeof err), -EINVAL);
    assert_null(text);
    assert_int_equal(eigcal_export_format(&calib, &fit, 7, NULL, &text, err, sizeof err), -EINVAL);
}

/* Writing gives the formatted text; a failed write leaves nothing behind. */
static void test_write_file_atomic(void **state)
{
    struct eigcal_kb_fit fit;
    char dir[] = "/tmp/eigcal-test-export.XXXXXX", path[256], bad[300], err[512];
    char *text = NULL, buf[8192];
    FILE *f;
    size_t n;
    (void)state;
    assert_non_null(mkdtemp(dir));
    snprintf(path, sizeof path, "%s/cam.yaml", dir);
    snprintf(bad, sizeof bad, "%s/missing/cam.yaml", dir);
    make_calib(EIGCAL_PROJ_STEREOGRAPHIC, 330.0, NULL, 0);
    assert_int_equal(eigcal_export_fit_kb(&calib.model, 0.0, &fit, NULL, 0), 0);
    assert_int_equal(eigcal_export_write(path, &calib, &fit, EIGCAL_EXPORT_OPENCV, NULL, err,
                                         sizeof err), 0);
    assert_int_equal(eigcal_export_format(&calib, &fit, EIGCAL_EXPORT_OPENCV, NULL, &text, err,
                                          sizeof err), 0);
    f = fopen(path, "rb");
    assert_non_null(f);
    n = fread(buf, 1, sizeof buf - 1, f);
    fclose(f);
    buf[n] = '\0';
    assert_string_equal(buf, text);
    free(text);
    assert_int_equal(eigcal_export_write(bad, &calib, &fit, EIGCAL_EXPORT_ROS, NULL, err,
                                         sizeof err), -ENOENT);
    assert_non_null(strstr(err, "missing"));
    assert_int_equal(unlink(path), 0);
    assert_int_equal(rmdir(dir), 0); /* fails if a temporary file was left */
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_fit_kb_equidistant_exact),
        cmocka_unit_test(test_fit_kb_stereographic_small_below_60),
        cmocka_unit_test(test_fit_kb_covered_range_limits_fit),
        cmocka_unit_test(test_fit_kb_bad_input_refused),
        cmocka_unit_test(test_format_opencv_numbers_read_back),
        cmocka_unit_test(test_format_ros_numbers_read_back),
        cmocka_unit_test(test_format_bad_camera_name_refused),
        cmocka_unit_test(test_ros_projection_balance_edges),
        cmocka_unit_test(test_ros_projection_fov_and_refusals),
        cmocka_unit_test(test_write_file_atomic),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
