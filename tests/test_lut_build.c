/*
 * test_lut_build.c: the checked tables of several views (host/calib/lut_build.h).
 */
#include "host/calib/lut_build.h"

#include <errno.h>
#include <string.h>

#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

static struct eigcal_model lens;
static struct eigcal_named_view views[EIGCAL_LUT_MAX_VIEWS];
static struct eigcal_view_bounds bounds;
static struct eigcal_lut_set set;

/* A stereographic 640x480 lens and two 64x48 views, front and left. */
static int two_views(void)
{
    struct eigcal_view_request req;
    char err[256];
    memset(&req, 0, sizeof req);
    req.kind = EIGCAL_VIEW_PERSPECTIVE;
    req.names = "front,left";
    req.width = 64;
    req.height = 48;
    assert_int_equal(eigcal_model_init(&lens, EIGCAL_PROJ_STEREOGRAPHIC, 150.0, 319.5, 239.5,
                                       150.0), EIGCAL_OK);
    assert_int_equal(eigcal_view_bounds_init(&bounds, &lens, 640, 480, 0.0), EIGCAL_OK);
    return eigcal_view_request_build(&req, 640, 480, views, EIGCAL_LUT_MAX_VIEWS, err,
                                     sizeof err);
}

/* Mesh tables with bit masks: every view built, checked within the tolerance, named. */
static void test_lut_build_mesh_bits(void **state)
{
    struct eigcal_lut_build_options o = eigcal_lut_build_options_default();
    char err[1024];
    int n = two_views(), i;
    (void)state;
    assert_int_equal(n, 2);
    assert_int_equal(eigcal_lut_set_build(&set, &o, &lens, 640, 480, views, n, &bounds, err,
                                          sizeof err), 0);
    assert_int_equal(set.n, 2);
    for (i = 0; i < 2; i++) {
        assert_ptr_equal(set.lv[i].table, &set.tables[i]);
        assert_string_equal(set.lv[i].name, views[i].name);
        assert_non_null(set.tables[i].mask);
        assert_true(set.checks[i].before.count > 0);
        assert_true(set.lv[i].error.max_px <= o.max_error);
    }
    eigcal_lut_set_free(&set);
    assert_null(set.maps[0]);
}

/* The budget is checked before anything is allocated. */
static void test_lut_build_budget_first(void **state)
{
    struct eigcal_lut_build_options o = eigcal_lut_build_options_default();
    char err[1024];
    int n = two_views();
    (void)state;
    o.format = EIGCAL_REMAP_FLOAT;
    o.max_bytes = 1000;
    assert_int_equal(eigcal_lut_set_build(&set, &o, &lens, 640, 480, views, n, &bounds, err,
                                          sizeof err), -EINVAL);
    assert_non_null(strstr(err, "--max-bytes"));
    assert_null(set.maps[0]);
    eigcal_lut_set_free(&set);
}

/* Spans replace the bit mask; with no mask a table off by more than the tolerance is
 * refused. */
static void test_lut_build_spans_and_none(void **state)
{
    struct eigcal_lut_build_options o = eigcal_lut_build_options_default();
    char err[1024];
    int n = two_views();
    (void)state;
    assert_int_equal(eigcal_lut_mask_from_name("spans"), EIGCAL_LUT_MASK_SPANS);
    assert_int_equal(eigcal_lut_mask_from_name("nope"), -EINVAL);
    o.mask = EIGCAL_LUT_MASK_SPANS;
    assert_int_equal(eigcal_lut_set_build(&set, &o, &lens, 640, 480, views, n, &bounds, err,
                                          sizeof err), 0);
    assert_null(set.tables[0].mask);
    assert_non_null(set.tables[0].spans);
    eigcal_lut_set_free(&set);
    o.mask = EIGCAL_LUT_MASK_NONE;
    o.mesh_log2 = 7;
    o.max_error = 1e-6;
    assert_int_equal(eigcal_lut_set_build(&set, &o, &lens, 640, 480, views, n, &bounds, err,
                                          sizeof err), -EINVAL);
    assert_non_null(strstr(err, "--mask none"));
    eigcal_lut_set_free(&set);
}

static const struct CMUnitTest tests[] = {
    cmocka_unit_test(test_lut_build_mesh_bits),
    cmocka_unit_test(test_lut_build_budget_first),
    cmocka_unit_test(test_lut_build_spans_and_none),
};

int main(void)
{
    return cmocka_run_group_tests(tests, NULL, NULL);
}
