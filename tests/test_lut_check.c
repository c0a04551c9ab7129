/*
 * test_lut_check.c: eigcal-lut's table checks (host/io/lut_check.h) and what the writers
 * make of them (host/io/lut_io.h).
 *
 * Oracle: the exact map (eigcal_view_source) at every output pixel, compared here in the
 * test's own loop with the decoded table (eigcal_remap_lookup) and with the core's
 * eigcal_remap_measure; the cases are the two that went wrong silently before the check (a
 * mesh next to the lens limit of a 260-degree cylinder, hundreds of px off; a DW100 table
 * whose vertices left of the image were clamped to 0, 3 px off).
 */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include "eigcal/remap.h"
#include "host/io/lut_check.h"
#include "host/io/lut_io.h"
#include "remap_fixture.h"
#include "tmpdir.h"

#define SW 1280
#define SH 800

/* An equidistant lens whose valid branch ends inside the 1280x800 sensor (r(theta) turns
 * back at 90 degrees off the axis, 612 px from the centre: inside the 640 px half-width). */
static void lens_limited(struct eigcal_model *m, struct eigcal_view_bounds *b)
{
    assert_int_equal(eigcal_model_init(m, EIGCAL_PROJ_EQUIDISTANT, 150.0, 640.0, 400.0, 260.0),
                     EIGCAL_OK);
    assert_int_equal(eigcal_model_set_degree(m, 1), EIGCAL_OK);
    m->a[0] = -0.02;
    assert_int_equal(eigcal_view_bounds_init(b, m, SW, SH, 0.0), EIGCAL_OK);
    assert_true(b->r_lens < 640.0);
}

/* A 190-degree-class stereographic lens covering the sensor. */
static void lens_stereo(struct eigcal_model *m, struct eigcal_view_bounds *b)
{
    assert_int_equal(eigcal_model_init(m, EIGCAL_PROJ_STEREOGRAPHIC, 150.0, 640.0, 400.0, 300.0),
                     EIGCAL_OK);
    assert_int_equal(eigcal_view_bounds_init(b, m, SW, SH, 0.0), EIGCAL_OK);
}

/* The test's own oracle: largest |decoded - exact| over the pixels valid in mask and for the
 * model, the number of such pixels, and how many of them are off by more than tol. */
static double oracle_max(const struct eigcal_remap_table *t, const uint8_t *mask,
                         const struct eigcal_model *m, const struct eigcal_view *v,
                         const struct eigcal_view_bounds *b, double tol, long *count,
                         long *over)
{
    double mx = 0.0;
    int x, y;
    *count = 0;
    *over = 0;
    for (y = 0; y < t->height; y++)
        for (x = 0; x < t->width; x++) {
            double ex, ey, sx, sy, d;
            if (!EIGCAL_MASK_GET(mask, t->width, x, y)) continue;
            if (eigcal_view_source(m, v, b, x, y, &ex, &ey) != EIGCAL_OK) continue;
            assert_int_equal(eigcal_remap_lookup(t, x, y, &sx, &sy, NULL), EIGCAL_OK);
            d = hypot(sx - ex, sy - ey);
            if (d > mx) mx = d;
            if (d > tol) (*over)++;
            (*count)++;
        }
    return mx;
}

/* A cylindrical 260-degree view of a lens whose range ends inside the sensor: every table
 * format is hundreds of px off next to the limit before the check; after it no pixel left
 * valid is more than 0.25 px off, and only the pixels that were are masked. */
static void test_check_masks_lens_limit_all_formats(void **state)
{
    static const int formats[4] = { EIGCAL_REMAP_MESH, EIGCAL_REMAP_MESH_CUBIC,
                                    EIGCAL_REMAP_TI_LDC, EIGCAL_REMAP_DW100 };
    struct eigcal_model m;
    struct eigcal_view_bounds b;
    struct eigcal_view v;
    int i;
    (void)state;
    lens_limited(&m, &b);
    assert_int_equal(eigcal_view_init_panorama(&v, EIGCAL_VIEW_CYLINDRICAL, 640, 400, 260.0),
                     EIGCAL_OK);
    for (i = 0; i < 4; i++) {
        struct tu_table bt;
        struct eigcal_lut_check c;
        struct eigcal_remap_error e;
        long n0, over0, n1, over1;
        double before;
        tu_table_build(&bt, formats[i], 4, &m, &v, &b);
        before = oracle_max(&bt.t, bt.mask, &m, &v, &b, 0.25, &n0, &over0);
        assert_true(before > 50.0);             /* the silent wrong answer */
        assert_true(over0 > 0);
        assert_int_equal(eigcal_lut_check_table(&bt.t, bt.mask, &m, &v, &b, 0.25, 1, &c),
                         EIGCAL_OK);
        assert_true(fabs(c.before.max_px - before) < 1e-9);
        assert_int_equal(c.before.count, n0);
        assert_int_equal(c.over, over0);
        assert_int_equal(c.masked, over0);
        assert_int_equal(c.after.count, n0 - over0);
        assert_true(c.after.max_px <= 0.25);
        assert_true(oracle_max(&bt.t, bt.mask, &m, &v, &b, 0.25, &n1, &over1) <= 0.25);
        assert_int_equal(over1, 0);
        assert_int_equal(n1, n0 - over0);     /* nothing within the tolerance was masked */
        assert_int_equal(eigcal_remap_measure(&bt.t, &m, &v, &b, 1, &e), EIGCAL_OK);
        assert_true(e.max_px <= 0.25);
        assert_int_equal(e.count, c.after.count);
        assert_true(fabs(e.rms_px - c.after.rms_px) < 1e-9);
        tu_table_free(&bt);
    }
}

/* DW100 at yaw -60: vertices left of the image clamp to 0 and move valid pixels along the
 * edge by px; masked by the check. MESH on the same view needs no masking. */
static void test_check_dw100_clamped_edge(void **state)
{
    struct eigcal_model m;
    struct eigcal_view_bounds b;
    struct eigcal_view v;
    struct tu_table dw, me;
    struct eigcal_lut_check c;
    long n, over;
    (void)state;
    lens_stereo(&m, &b);
    assert_int_equal(eigcal_view_init_perspective(&v, 640, 400, 100.0), EIGCAL_OK);
    assert_int_equal(eigcal_view_rotate(&v, -60.0, 0.0, 0.0), EIGCAL_OK);
    tu_table_build(&dw, EIGCAL_REMAP_DW100, 4, &m, &v, &b);
    tu_table_build(&me, EIGCAL_REMAP_MESH, 4, &m, &v, &b);
    assert_true(oracle_max(&dw.t, dw.mask, &m, &v, &b, 0.25, &n, &over) > 1.0);
    assert_true(oracle_max(&me.t, me.mask, &m, &v, &b, 0.25, &n, &over) < 0.2);
    assert_int_equal(eigcal_lut_check_table(&me.t, me.mask, &m, &v, &b, 0.25, 1, &c), EIGCAL_OK);
    assert_int_equal(c.masked, 0);
    assert_int_equal(eigcal_lut_check_table(&dw.t, dw.mask, &m, &v, &b, 0.25, 1, &c), EIGCAL_OK);
    assert_true(c.before.max_px > 1.0);
    assert_true(c.masked > 0);
    assert_true(c.masked < c.before.count / 20);   /* a band along the edge, not the view */
    assert_true(oracle_max(&dw.t, dw.mask, &m, &v, &b, 0.25, &n, &over) <= 0.25);
    assert_int_equal(over, 0);
    tu_table_free(&dw);
    tu_table_free(&me);
}

/* clear = 0 counts without touching the mask (what --mask none uses to refuse). */
static void test_check_count_only_leaves_mask(void **state)
{
    struct eigcal_model m;
    struct eigcal_view_bounds b;
    struct eigcal_view v;
    struct tu_table bt;
    struct eigcal_lut_check c;
    uint8_t *copy;
    (void)state;
    lens_limited(&m, &b);
    assert_int_equal(eigcal_view_init_panorama(&v, EIGCAL_VIEW_CYLINDRICAL, 320, 200, 260.0),
                     EIGCAL_OK);
    tu_table_build(&bt, EIGCAL_REMAP_MESH, 4, &m, &v, &b);
    copy = malloc(bt.t.mask_bytes);
    assert_non_null(copy);
    memcpy(copy, bt.mask, bt.t.mask_bytes);
    assert_int_equal(eigcal_lut_check_table(&bt.t, bt.mask, &m, &v, &b, 0.25, 0, &c), EIGCAL_OK);
    assert_memory_equal(copy, bt.mask, bt.t.mask_bytes);
    assert_true(c.over > 0);
    assert_int_equal(c.masked, 0);
    assert_int_equal(c.after.count, c.before.count);
    assert_true(c.after.max_px == c.before.max_px);
    /* a tolerance above the largest error masks nothing */
    assert_int_equal(eigcal_lut_check_table(&bt.t, bt.mask, &m, &v, &b, c.before.max_px + 1.0,
                                            1, &c), EIGCAL_OK);
    assert_int_equal(c.over, 0);
    assert_memory_equal(copy, bt.mask, bt.t.mask_bytes);
    /* bad arguments */
    assert_int_equal(eigcal_lut_check_table(&bt.t, NULL, &m, &v, &b, 0.25, 1, &c), -EINVAL);
    assert_int_equal(eigcal_lut_check_table(&bt.t, bt.mask, &m, &v, &b, -1.0, 1, &c),
                     -EINVAL);
    assert_int_equal(eigcal_lut_check_table(&bt.t, bt.mask, &m, &v, &b, NAN, 1, &c),
                     -EINVAL);
    v.width = 321;
    assert_int_equal(eigcal_lut_check_table(&bt.t, bt.mask, &m, &v, &b, 0.25, 1, &c),
                     -EINVAL);
    free(copy);
    tu_table_free(&bt);
}

/* The device limits: DW100 176x144 .. 4096x3072 in steps of 8 (output and source), TI LDC
 * up to 16383 px a side and 65535-byte rows; the message names the limit broken. */
static void test_device_limits(void **state)
{
    static const struct {
        int format, width, height, src_width, src_height, m_log2, rc;
        const char *says[2]; /* what the message names (NULL: nothing more) */
    } cases[] = {
        {EIGCAL_REMAP_DW100, 1280, 800, 1280, 800, 4, 0, {NULL, NULL}},
        {EIGCAL_REMAP_DW100, 176, 144, 4096, 3072, 4, 0, {NULL, NULL}},
        {EIGCAL_REMAP_DW100, 100, 75, 1280, 800, 4, -EINVAL, {"176x144", "100x75"}},
        {EIGCAL_REMAP_DW100, 4104, 800, 1280, 800, 4, -EINVAL, {"4096x3072", NULL}},
        {EIGCAL_REMAP_DW100, 1284, 800, 1280, 800, 4, -EINVAL, {"steps of 8", NULL}},
        {EIGCAL_REMAP_DW100, 1280, 800, 5000, 800, 4, -EINVAL, {"source", NULL}},
        {EIGCAL_REMAP_TI_LDC, 1280, 800, 1280, 800, 3, 0, {NULL, NULL}},
        {EIGCAL_REMAP_TI_LDC, 16384, 800, 1280, 800, 7, -EINVAL, {"16383", NULL}},
        /* 16383 px at m = 0: 16385 entries of 4 bytes, above the 16-bit pitch */
        {EIGCAL_REMAP_TI_LDC, 16383, 8, 1280, 800, 0, -EINVAL, {"65535", NULL}},
        {EIGCAL_REMAP_MESH, 100, 75, 1280, 800, 4, 0, {NULL, NULL}},
    };
    char err[256];
    size_t i;
    int k;
    (void)state;
    for (i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        assert_int_equal(eigcal_lut_check_device(cases[i].format, cases[i].width,
                                                 cases[i].height, cases[i].src_width,
                                                 cases[i].src_height, cases[i].m_log2, err,
                                                 sizeof err), cases[i].rc);
        for (k = 0; k < 2 && cases[i].says[k] != NULL; k++)
            assert_non_null(strstr(err, cases[i].says[k]));
    }
}

/* Table bytes for the budget: map + frac + mask + the largest span table, as the layout
 * says; the 32767x32767 float map that once was allocated without a limit is 8.6 GB. */
static void test_table_bytes(void **state)
{
    struct eigcal_remap_table t;
    (void)state;
    assert_int_equal(eigcal_remap_layout(&t, EIGCAL_REMAP_OPENCV, 640, 400, 0), EIGCAL_OK);
    assert_true(eigcal_lut_table_bytes(EIGCAL_REMAP_OPENCV, 640, 400, 0)
                == t.map_bytes + t.frac_bytes + t.mask_bytes + EIGCAL_SPANS_BYTES(400, 8));
    assert_true(eigcal_lut_table_bytes(EIGCAL_REMAP_FLOAT, 32767, 32767, 0)
                > (size_t)8 * 32767u * 32767u);
    assert_true(eigcal_lut_table_bytes(EIGCAL_REMAP_FLOAT, 32767, 32767, 0)
                > EIGCAL_LUT_DEFAULT_MAX_BYTES);
    assert_true(eigcal_lut_table_bytes(EIGCAL_REMAP_FLOAT, 32768, 10, 0) == 0);
}

/* Non-finite or absurd models are refused, naming the value and the limit. */
static void test_model_check(void **state)
{
    struct eigcal_model m;
    struct eigcal_view_bounds b;
    char err[256];
    (void)state;
    lens_limited(&m, &b);
    assert_int_equal(eigcal_lut_check_model(&m, SW, SH, err, sizeof err), 0);
    m.u0 = 1e300;
    assert_int_equal(eigcal_lut_check_model(&m, SW, SH, err, sizeof err), -EINVAL);
    assert_non_null(strstr(err, "u0 = 1e+300"));
    assert_non_null(strstr(err, "[-1280, 2560]"));
    m.u0 = 640.0;
    m.v0 = NAN;
    assert_int_equal(eigcal_lut_check_model(&m, SW, SH, err, sizeof err), -EINVAL);
    assert_non_null(strstr(err, "v0"));
    m.v0 = 400.0;
    m.f = 1e300;
    assert_int_equal(eigcal_lut_check_model(&m, SW, SH, err, sizeof err), -EINVAL);
    assert_non_null(strstr(err, "f = 1e+300"));
    assert_non_null(strstr(err, "128000"));
    m.f = 260.0;
    m.a[0] = INFINITY;
    assert_int_equal(eigcal_lut_check_model(&m, SW, SH, err, sizeof err), -EINVAL);
    assert_non_null(strstr(err, "a1"));
}

/* Header comment text: a base name of safe characters, a command without '*' or '/'. */
static void test_sanitize(void **state)
{
    char out[128];
    char *argv[4];
    (void)state;
    eigcal_lut_sanitize_name("/home/user/cal*/b\nx.json", out, sizeof out);
    assert_string_equal(out, "b_x.json");
    eigcal_lut_sanitize_name("dir/", out, sizeof out);
    assert_string_equal(out, "dir");
    eigcal_lut_sanitize_name("", out, sizeof out);
    assert_string_equal(out, "?");
    eigcal_lut_sanitize_name("calib.json", out, 5);
    assert_string_equal(out, "cali");
    argv[0] = (char *)"/usr/bin/eigcal-lut";
    argv[1] = (char *)"/tmp/a*/c.json";
    argv[2] = (char *)"--name";
    argv[3] = (char *)"x*\ny";
    eigcal_lut_sanitize_command(4, argv, out, sizeof out);
    assert_string_equal(out, "eigcal-lut c.json --name x__y");
}

/* --max-bytes values. */
static void test_parse_bytes(void **state)
{
    size_t n;
    (void)state;
    assert_int_equal(eigcal_lut_parse_bytes("1000", &n), 0);
    assert_true(n == 1000u);
    assert_int_equal(eigcal_lut_parse_bytes("64M", &n), 0);
    assert_true(n == (size_t)64 << 20);
    assert_int_equal(eigcal_lut_parse_bytes("2K", &n), 0);
    assert_true(n == 2048u);
    assert_int_equal(eigcal_lut_parse_bytes("0", &n), -EINVAL);
    assert_int_equal(eigcal_lut_parse_bytes("-5", &n), -EINVAL);
    assert_int_equal(eigcal_lut_parse_bytes("5X", &n), -EINVAL);
    assert_int_equal(eigcal_lut_parse_bytes("99999999999999999999999", &n), -EINVAL);
    assert_int_equal(eigcal_lut_parse_bytes(NULL, &n), -EINVAL);
}

static uint8_t *read_file(const char *path, long *size)
{
    FILE *f = fopen(path, "rb");
    uint8_t *buf;
    assert_non_null(f);
    assert_int_equal(fseek(f, 0, SEEK_END), 0);
    *size = ftell(f);
    rewind(f);
    buf = malloc((size_t)*size + 1);
    assert_non_null(buf);
    assert_int_equal(fread(buf, 1, (size_t)*size, f), (size_t)*size);
    buf[*size] = 0;
    fclose(f);
    return buf;
}

static uint32_t rd32(const uint8_t *p)
{
    return (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24;
}

static double rdd(const uint8_t *p)
{
    uint64_t u = (uint64_t)rd32(p) | (uint64_t)rd32(p + 4) << 32;
    double d;
    memcpy(&d, &u, sizeof d);
    return d;
}

/* TI LDC row padding holding garbage (as malloc may leave it) is written as zeros in the
 * pack and the header; the pack record carries the check (tolerance, masked, count, max
 * before) in its spare bytes and still opens as version 1. The header's comment has only
 * the calibration's base name. */
static void test_writers_padding_and_check_fields(void **state)
{
    struct eigcal_model m;
    struct eigcal_view_bounds b;
    struct eigcal_view v, pv;
    struct tu_table bt;
    struct eigcal_lut_check c;
    struct eigcal_lut_view lv;
    struct eigcal_lut_info info;
    struct eigcal_remap_table pt;
    char dir[512], path[600], hpath[600], err[256];
    uint8_t *pack, *rec, *text;
    size_t row;
    long size, k;
    int j, nv;
    (void)state;
    lens_limited(&m, &b);
    assert_int_equal(eigcal_view_init_panorama(&v, EIGCAL_VIEW_CYLINDRICAL, 200, 100, 260.0),
                     EIGCAL_OK);
    tu_table_build(&bt, EIGCAL_REMAP_TI_LDC, 3, &m, &v, &b);
    row = (size_t)bt.t.cols * 4u;
    assert_true(bt.t.stride > row);
    for (j = 0; j < bt.t.rows; j++)
        memset((uint8_t *)bt.map + (size_t)j * bt.t.stride + row, 0xab, bt.t.stride - row);
    assert_int_equal(eigcal_lut_check_table(&bt.t, bt.mask, &m, &v, &b,
                                            EIGCAL_LUT_DEFAULT_MAX_ERROR, 1, &c), EIGCAL_OK);
    assert_true(c.masked > 0);
    lv.name = "front";
    lv.view = &v;
    lv.table = &bt.t;
    lv.error = c.after;
    memset(&info, 0, sizeof info);
    info.calib_path = "/home/someone/x*/cal\nib.json";
    info.calib_hash = 7u;
    info.src_width = SW;
    info.src_height = SH;
    info.prefix = "p";
    info.command = "eigcal-lut a*/b\n";
    tu_make_tmpdir(dir, sizeof dir, "lutcheck");
    snprintf(path, sizeof path, "%s/t.bin", dir);
    snprintf(hpath, sizeof hpath, "%s/t.h", dir);
    assert_int_equal(eigcal_lut_write_binary(path, &info, &lv, &c, 1, err, sizeof err),
                     0);
    assert_int_equal(eigcal_lut_write_header(hpath, &info, &lv, &c, 1, err, sizeof err),
                     0);

    pack = read_file(path, &size);
    assert_int_equal(rd32(pack + 8), 1u);
    rec = pack + EIGCAL_LUT_HEADER_BYTES;
    assert_true(rdd(rec + 232) == 0.25);
    assert_int_equal(rd32(rec + 240), (uint32_t)c.masked);
    assert_int_equal(rd32(rec + 244), (uint32_t)c.after.count);
    assert_true(rdd(rec + 248) == c.before.max_px);
    assert_true(rdd(rec + 176) == c.after.max_px);
    assert_int_equal(eigcal_remap_pack_view(pack, (size_t)size, 0, &pt, &pv, NULL, &nv),
                     EIGCAL_OK);
    for (j = 0; j < pt.rows; j++)
        for (k = (long)row; k < (long)pt.stride; k++)
            assert_int_equal(((const uint8_t *)pt.map)[(size_t)j * pt.stride + (size_t)k], 0);
    /* the masked pixels travel in the pack's mask */
    assert_memory_equal(pt.mask, bt.mask, bt.t.mask_bytes);
    free(pack);

    text = read_file(hpath, &size);
    assert_null(strstr((char *)text, "/home"));
    assert_null(strstr((char *)text, "0xabab"));
    assert_null(strstr((char *)text, "-21589")); /* int16 0xabab */
    assert_non_null(strstr((char *)text, "calibration: cal_ib.json"));
    assert_non_null(strstr((char *)text, "command: eigcal-lut a__b_"));
    assert_non_null(strstr((char *)text, "checked at every valid pixel"));
    assert_non_null(strstr((char *)text, "EIGCAL_LUT_ALIGN16"));
    /* exactly one comment per opener: nothing in the text ended a comment early */
    {
        const char *p = (const char *)text;
        long opens = 0, closes = 0;
        for (; (p = strstr(p, "/*")) != NULL; p += 2) opens++;
        for (p = (const char *)text; (p = strstr(p, "*/")) != NULL; p += 2) closes++;
        assert_int_equal(opens, closes);
    }
    free(text);
    remove(path);
    remove(hpath);
    tu_remove_tmpdir(dir);
    tu_table_free(&bt);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_check_masks_lens_limit_all_formats),
        cmocka_unit_test(test_check_dw100_clamped_edge),
        cmocka_unit_test(test_check_count_only_leaves_mask),
        cmocka_unit_test(test_device_limits),
        cmocka_unit_test(test_table_bytes),
        cmocka_unit_test(test_model_check),
        cmocka_unit_test(test_sanitize),
        cmocka_unit_test(test_parse_bytes),
        cmocka_unit_test(test_writers_padding_and_check_fields),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
