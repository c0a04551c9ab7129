/*
 * test_view.c: virtual view geometry (eigcal/view.h).
 *
 * Oracles: rotations checked on the axes they must move; ray <-> pixel round trips; the
 * paper's promise (section 8) that a rectified view shows straight scene lines as straight,
 * with the known answer made directly: 3D lines projected through a known lens with
 * eigcal_model_project, mapped back into the view, and fitted by a line; and the fast
 * inverse of eigcal_view_source against eigcal_model_project.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include "eigcal/view.h"
#include "rng.h"
#include "testutil.h"


/* A 190-degree stereographic lens with mild odd deviation on a 1280x800 sensor. */
static void lens190(struct eigcal_model *m)
{
    assert_int_equal(eigcal_model_init(m, EIGCAL_PROJ_STEREOGRAPHIC,
                                       eigcal_model_default_f0(1280, 800), 641.5, 398.0, 182.0),
                     EIGCAL_OK);
    assert_int_equal(eigcal_model_set_degree(m, 2), EIGCAL_OK);
    m->a[0] = -0.004;
    m->a[1] = 0.0002;
}

/* lens190 with its bounds on the 1280x800 sensor and a w x h perspective view of the
 * given horizontal field of view (degrees). */
static void lens190_view(struct eigcal_model *m, struct eigcal_view_bounds *b,
                         struct eigcal_view *v, int w, int h, double fov)
{
    lens190(m);
    assert_int_equal(eigcal_view_bounds_init(b, m, 1280, 800, 0.0), EIGCAL_OK);
    assert_int_equal(eigcal_view_init_perspective(v, w, h, fov), EIGCAL_OK);
}

/* A lens whose valid branch ends near 81 degrees (strong negative a1), 640x480. */
static void lens_limited(struct eigcal_model *m)
{
    assert_int_equal(eigcal_model_init(m, EIGCAL_PROJ_STEREOGRAPHIC, 150.0, 320.0, 240.0, 150.0),
                     EIGCAL_OK);
    assert_int_equal(eigcal_model_set_degree(m, 1), EIGCAL_OK);
    m->a[0] = -0.05;
}

static uint64_t rng_state = 12345;
static double urand(void)
{
    return (double)((tu_lcg64(&rng_state) >> 11) & 0xFFFFFFFFFFFFFUL) / 4503599627370496.0;
}

/* Named directions rotate the view axis to the expected camera axes. */
static void test_view_direction_axes_named(void **state)
{
    static const double want[EIGCAL_DIR_COUNT][3] = {
        { 0, 0, 1 }, { -1, 0, 0 }, { 1, 0, 0 }, { 0, -1, 0 }, { 0, 1, 0 }
    };
    struct eigcal_view v;
    double ray[3];
    int d, i;
    (void)state;
    assert_int_equal(eigcal_view_init_perspective(&v, 641, 481, 90.0), EIGCAL_OK);
    for (d = 0; d < EIGCAL_DIR_COUNT; d++) {
        assert_int_equal(eigcal_view_set_direction(&v, d), EIGCAL_OK);
        assert_int_equal(eigcal_view_ray(&v, v.cx, v.cy, ray), EIGCAL_OK);
        for (i = 0; i < 3; i++) assert_true(fabs(ray[i] - want[d][i]) < 1e-12);
        assert_int_equal(eigcal_view_dir_from_name(eigcal_view_dir_name(d)), d);
    }
    assert_int_equal(eigcal_view_set_direction(&v, EIGCAL_DIR_COUNT), EIGCAL_EINVAL);
    assert_int_equal(eigcal_view_dir_from_name("sideways"), -1);
}

/* Yaw turns right, pitch up, roll tilts the view's x axis downwards (documented signs). */
static void test_view_rotate_signs_documented(void **state)
{
    struct eigcal_view v;
    double ray[3];
    (void)state;
    assert_int_equal(eigcal_view_init_perspective(&v, 101, 101, 60.0), EIGCAL_OK);
    assert_int_equal(eigcal_view_rotate(&v, 30.0, 0.0, 0.0), EIGCAL_OK);
    assert_int_equal(eigcal_view_ray(&v, 50.0, 50.0, ray), EIGCAL_OK);
    assert_true(fabs(ray[0] - 0.5) < 1e-12 && fabs(ray[2] - sqrt(0.75)) < 1e-12);
    assert_int_equal(eigcal_view_rotate(&v, 0.0, 30.0, 0.0), EIGCAL_OK);
    assert_int_equal(eigcal_view_ray(&v, 50.0, 50.0, ray), EIGCAL_OK);
    assert_true(fabs(ray[1] + 0.5) < 1e-12);
    assert_int_equal(eigcal_view_rotate(&v, 0.0, 0.0, 90.0), EIGCAL_OK);
    /* a point right of centre in the view is below the axis in the camera */
    assert_int_equal(eigcal_view_ray(&v, 100.0, 50.0, ray), EIGCAL_OK);
    assert_true(ray[1] > 0.1 && fabs(ray[0]) < 1e-12);
    assert_int_equal(eigcal_view_rotate(&v, NAN, 0.0, 0.0), EIGCAL_ENONFINITE);
}

/* eigcal_view_pixel inverts eigcal_view_ray for every kind and random rotations. */
static void test_view_ray_pixel_roundtrip_all_kinds(void **state)
{
    struct eigcal_view v;
    int kind, k;
    (void)state;
    for (kind = 0; kind < EIGCAL_VIEW_KIND_COUNT; kind++) {
        if (kind == EIGCAL_VIEW_PERSPECTIVE)
            assert_int_equal(eigcal_view_init_perspective(&v, 800, 600, 120.0), EIGCAL_OK);
        else
            assert_int_equal(eigcal_view_init_panorama(&v, kind, 1200, 400, 240.0), EIGCAL_OK);
        assert_string_equal(eigcal_view_kind_name(kind), eigcal_view_kind_name(
                                eigcal_view_kind_from_name(eigcal_view_kind_name(kind))));
        for (k = 0; k < 200; k++) {
            double x = urand() * (double)(v.width - 1), y = urand() * (double)(v.height - 1);
            double ray[3], px, py;
            if (k % 50 == 0)
                assert_int_equal(eigcal_view_rotate(&v, urand() * 360.0 - 180.0,
                                                    urand() * 180.0 - 90.0,
                                                    urand() * 360.0 - 180.0), EIGCAL_OK);
            assert_int_equal(eigcal_view_ray(&v, x, y, ray), EIGCAL_OK);
            assert_true(fabs(ray[0] * ray[0] + ray[1] * ray[1] + ray[2] * ray[2] - 1.0) < 1e-12);
            assert_int_equal(eigcal_view_pixel(&v, ray, &px, &py), EIGCAL_OK);
            assert_true(fabs(px - x) < 1e-8 && fabs(py - y) < 1e-8);
        }
    }
    assert_int_equal(eigcal_view_kind_from_name("fisheye"), -1);
}

/* Field of view and focal length agree with their definitions; bad arguments refused. */
static void test_view_init_fov_and_rejects_bad_args(void **state)
{
    struct eigcal_view v;
    (void)state;
    assert_int_equal(eigcal_view_init_perspective(&v, 640, 480, 90.0), EIGCAL_OK);
    assert_true(fabs(v.focal - 320.0) < 1e-9);
    assert_true(fabs(v.cx - 319.5) < 1e-12 && fabs(v.cy - 239.5) < 1e-12);
    assert_int_equal(eigcal_view_init_panorama(&v, EIGCAL_VIEW_EQUIRECT, 720, 360, 360.0),
                     EIGCAL_OK);
    assert_true(fabs(v.focal - 720.0 / (2.0 * EIGCAL_PI)) < 1e-9);
    assert_int_equal(eigcal_view_init_perspective(&v, 640, 480, 180.0), EIGCAL_EINVAL);
    assert_int_equal(eigcal_view_init_perspective(&v, 0, 480, 90.0), EIGCAL_EINVAL);
    assert_int_equal(eigcal_view_init_perspective(&v, 640, 480, NAN), EIGCAL_ENONFINITE);
    assert_int_equal(eigcal_view_init(&v, 7, 640, 480, 100.0), EIGCAL_EINVAL);
    assert_int_equal(eigcal_view_init(&v, EIGCAL_VIEW_PERSPECTIVE, 640, 480, -1.0), EIGCAL_EINVAL);
    assert_int_equal(eigcal_view_init_panorama(&v, EIGCAL_VIEW_PERSPECTIVE, 640, 480, 90.0),
                     EIGCAL_EINVAL);
    assert_true(eigcal_view_focal_for_fov(EIGCAL_VIEW_CYLINDRICAL, 100, 400.0) == 0.0);
}

/* The fast inverse in eigcal_view_source agrees with eigcal_model_project. */
static void test_view_source_matches_model_project(void **state)
{
    struct eigcal_model m;
    struct eigcal_view v;
    struct eigcal_view_bounds b;
    int d, k;
    double worst = 0.0;
    (void)state;
    lens190_view(&m, &b, &v, 640, 480, 100.0);
    for (d = 0; d < EIGCAL_DIR_COUNT; d++) {
        assert_int_equal(eigcal_view_set_direction(&v, d), EIGCAL_OK);
        for (k = 0; k < 100; k++) {
            double x = urand() * 639.0, y = urand() * 479.0, ray[3], sx, sy, px, py;
            int rc = eigcal_view_source(&m, &v, &b, x, y, &sx, &sy);
            assert_int_equal(eigcal_view_ray(&v, x, y, ray), EIGCAL_OK);
            assert_int_equal(eigcal_model_project(&m, ray, &px, &py), EIGCAL_OK);
            if (rc == EIGCAL_OK) {
                double e = hypot(sx - px, sy - py);
                if (e > worst) worst = e;
            } else {
                assert_int_equal(rc, EIGCAL_EDOMAIN);
                assert_true(px < 0.0 || px > 1279.0 || py < 0.0 || py > 799.0);
            }
        }
    }
    printf("fast inverse vs eigcal_model_project: max %.3g px\n", worst);
    assert_true(worst < 1e-8);
}

/* A 190-degree lens shows the left, right, up and down views (Fig. 11): their centres are
 * valid source points inside the image. */
static void test_view_source_190_side_views_valid(void **state)
{
    struct eigcal_model m;
    struct eigcal_view v;
    struct eigcal_view_bounds b;
    double sx, sy;
    int d;
    (void)state;
    lens190_view(&m, &b, &v, 320, 240, 60.0);
    for (d = 0; d < EIGCAL_DIR_COUNT; d++) {
        assert_int_equal(eigcal_view_set_direction(&v, d), EIGCAL_OK);
        assert_int_equal(eigcal_view_source(&m, &v, &b, v.cx, v.cy, &sx, &sy), EIGCAL_OK);
        assert_true(sx >= 0.0 && sx <= 1279.0 && sy >= 0.0 && sy <= 799.0);
    }
    /* straight behind is beyond 95 degrees: outside the image */
    assert_int_equal(eigcal_view_rotate(&v, 180.0, 0.0, 0.0), EIGCAL_OK);
    assert_int_equal(eigcal_view_source(&m, &v, &b, v.cx, v.cy, &sx, &sy), EIGCAL_EDOMAIN);
}

/* Straight 3D lines stay straight in rectified perspective views (< 0.01 px). */
static void test_view_lines_straight_in_every_direction(void **state)
{
    struct eigcal_model m;
    struct eigcal_view v;
    struct eigcal_view_bounds b;
    int d, l, k, n_lines = 0;
    double worst = 0.0, worst_fwd = 0.0;
    (void)state;
    lens190_view(&m, &b, &v, 640, 480, 90.0);
    for (d = 0; d < EIGCAL_DIR_COUNT; d++) {
        assert_int_equal(eigcal_view_set_direction(&v, d), EIGCAL_OK);
        for (l = 0; l < 20; l++) {
            /* a 3D line through two points seen by this view, at different depths */
            double A[3], B[3], ra[3], rb[3], da = 2.0 + 8.0 * urand(), db = 2.0 + 8.0 * urand();
            double px[41], py[41], off;
            int n = 0, i;
            assert_int_equal(eigcal_view_ray(&v, 40.0 + 560.0 * urand(), 40.0 + 400.0 * urand(),
                                             ra), EIGCAL_OK);
            assert_int_equal(eigcal_view_ray(&v, 40.0 + 560.0 * urand(), 40.0 + 400.0 * urand(),
                                             rb), EIGCAL_OK);
            for (i = 0; i < 3; i++) {
                A[i] = da * ra[i];
                B[i] = db * rb[i];
            }
            for (k = 0; k <= 40; k++) {
                double s = (double)k / 40.0, P[3], fx, fy, ray[3], qx, qy, bx, by;
                for (i = 0; i < 3; i++) P[i] = A[i] + s * (B[i] - A[i]);
                /* the fisheye image point of the scene point ... */
                if (eigcal_model_project(&m, P, &fx, &fy) != EIGCAL_OK) continue;
                /* ... mapped back through the lens into the view (the inverse map) */
                assert_int_equal(eigcal_model_ray(&m, fx, fy, ray, NULL), EIGCAL_OK);
                if (eigcal_view_pixel(&v, ray, &qx, &qy) != EIGCAL_OK) continue;
                /* the forward map of that view pixel lands on the fisheye point */
                if (eigcal_view_source(&m, &v, &b, qx, qy, &bx, &by) == EIGCAL_OK) {
                    double e = hypot(bx - fx, by - fy);
                    if (e > worst_fwd) worst_fwd = e;
                }
                px[n] = qx;
                py[n] = qy;
                n++;
            }
            if (n < 10) continue;
            off = tu_tls_max_offset(px, py, n);
            if (off > worst) worst = off;
            n_lines++;
        }
    }
    printf("straightness over %d lines in 5 views: max %.3g px; forward map %.3g px\n", n_lines,
           worst, worst_fwd);
    assert_true(n_lines >= 80);
    assert_true(worst < 0.01);
    assert_true(worst_fwd < 1e-6);
}

/* Rays beyond the lens limit, beyond the covered theta, or outside the image are invalid. */
static void test_view_source_marks_invalid_rays(void **state)
{
    struct eigcal_model m;
    struct eigcal_view v;
    struct eigcal_view_bounds b, bc;
    double sx, sy, ray[3];
    int x, y, n_lens = 0, n_cov = 0;
    (void)state;
    lens_limited(&m);
    assert_int_equal(eigcal_view_bounds_init(&b, &m, 0, 0, 0.0), EIGCAL_OK);
    assert_true(b.theta_lens > 70.0 * EIGCAL_PI / 180.0 && b.theta_lens < 90.0 * EIGCAL_PI / 180.0);
    assert_int_equal(eigcal_view_bounds_init(&bc, &m, 0, 0, 60.0 * EIGCAL_PI / 180.0), EIGCAL_OK);
    assert_true(fabs(bc.theta_max - 60.0 * EIGCAL_PI / 180.0) < 1e-15);
    assert_int_equal(eigcal_view_init_perspective(&v, 200, 200, 175.0), EIGCAL_OK);
    for (y = 0; y < 200; y += 7)
        for (x = 0; x < 200; x += 7) {
            int rc = eigcal_view_source(&m, &v, &b, x, y, &sx, &sy);
            int rcc = eigcal_view_source(&m, &v, &bc, x, y, &sx, &sy);
            double theta;
            assert_int_equal(eigcal_view_ray(&v, x, y, ray), EIGCAL_OK);
            theta = acos(ray[2]);
            if (theta > b.theta_lens + 1e-9) {
                assert_int_equal(rc, EIGCAL_EDOMAIN);
                n_lens++;
            } else if (theta < b.theta_lens - 1e-9) {
                assert_int_equal(rc, EIGCAL_OK);
            }
            if (theta > bc.theta_max + 1e-9) {
                assert_int_equal(rcc, EIGCAL_EDOMAIN);
                n_cov++;
            } else if (theta < bc.theta_max - 1e-9) {
                assert_int_equal(rcc, EIGCAL_OK);
            }
        }
    assert_true(n_lens > 10 && n_cov > n_lens);
    /* a view ray beyond the limit without bounds: the slow path agrees */
    assert_int_equal(eigcal_view_source(&m, &v, NULL, 0.0, 0.0, &sx, &sy), EIGCAL_EDOMAIN);
    assert_true(sx == -1.0 && sy == -1.0);
    /* outside the image */
    assert_int_equal(eigcal_view_bounds_init(&b, &m, 640, 480, 0.0), EIGCAL_OK);
    assert_int_equal(eigcal_view_init_perspective(&v, 200, 200, 150.0), EIGCAL_OK);
    assert_int_equal(eigcal_view_source(&m, &v, &b, -50.0, 100.0, &sx, &sy), EIGCAL_EDOMAIN);
    assert_true(sx < 0.0);
    assert_int_equal(eigcal_view_source(&m, &v, &b, 100.0, 100.0, &sx, &sy), EIGCAL_OK);
}

/* Panoramas hold more than 180 degrees of a 190-degree lens. */
static void test_view_panorama_wider_than_180(void **state)
{
    struct eigcal_model m;
    struct eigcal_view v;
    struct eigcal_view_bounds b;
    double sx, sy;
    int kind;
    (void)state;
    lens190(&m);
    assert_int_equal(eigcal_view_bounds_init(&b, &m, 1280, 800, 0.0), EIGCAL_OK);
    for (kind = EIGCAL_VIEW_CYLINDRICAL; kind <= EIGCAL_VIEW_EQUIRECT; kind++) {
        assert_int_equal(eigcal_view_init_panorama(&v, kind, 1900, 400, 190.0), EIGCAL_OK);
        /* 93 degrees left and right of the axis */
        assert_int_equal(eigcal_view_source(&m, &v, &b, v.cx - 93.0 * EIGCAL_PI / 180.0 * v.focal,
                                            v.cy, &sx, &sy), EIGCAL_OK);
        assert_true(sx < m.u0 - 300.0);
        assert_int_equal(eigcal_view_source(&m, &v, &b, v.cx + 93.0 * EIGCAL_PI / 180.0 * v.focal,
                                            v.cy, &sx, &sy), EIGCAL_OK);
        assert_true(sx > m.u0 + 300.0);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_view_direction_axes_named),
        cmocka_unit_test(test_view_rotate_signs_documented),
        cmocka_unit_test(test_view_ray_pixel_roundtrip_all_kinds),
        cmocka_unit_test(test_view_init_fov_and_rejects_bad_args),
        cmocka_unit_test(test_view_source_matches_model_project),
        cmocka_unit_test(test_view_source_190_side_views_valid),
        cmocka_unit_test(test_view_lines_straight_in_every_direction),
        cmocka_unit_test(test_view_source_marks_invalid_rays),
        cmocka_unit_test(test_view_panorama_wider_than_180),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
