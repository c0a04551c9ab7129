/*
 * test_remap.c: remap tables and the integer runtime remap (eigcal/remap.h).
 *
 * Oracles: the exact map (eigcal_view_source) for every table format, each within its
 * quantisation; a double-precision bilinear reference for the integer runtime; the runtime
 * against itself under different tilings (bit-identical); linear images, which bilinear
 * interpolation reproduces exactly, for the chroma planes.
 */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include "eigcal/remap.h"
#include "core/pack_layout.h"
#include "host/io/lut_io.h"
#include "rng.h"
#include "remap_fixture.h"
#include "testutil.h"
#include "tmpdir.h"

#define SW 1280
#define SH 800

/* A stereographic lens of degree 2 (principal point (cx, cy), f px, deviations a1, a2) on a
 * w x h sensor at its default f0, its bounds in b. */
static void stereo_lens(struct eigcal_model *m, struct eigcal_view_bounds *b, int w, int h,
                        double cx, double cy, double f, double a1, double a2)
{
    assert_int_equal(tu_stereo2(m, eigcal_model_default_f0(w, h), cx, cy, f, a1, a2),
                     EIGCAL_OK);
    assert_int_equal(eigcal_view_bounds_init(b, m, w, h, 0.0), EIGCAL_OK);
}

/* 1 in test_remap_small (this file linked against the firmware configuration of the runtime;
 * set in main). The table-accuracy cases go through remap_build.c and eigcal_remap_lookup,
 * the same source in both binaries: under EIGCAL_QUICK only test_remap runs them. */
static int small_runtime;
static void skip_quick_small(void)
{
    if (small_runtime && getenv("EIGCAL_QUICK") != NULL) skip();
}

/* A 190-degree stereographic lens with odd deviations on a 1280x800 sensor. */
static void lens190(struct eigcal_model *m, struct eigcal_view_bounds *b)
{
    stereo_lens(m, b, SW, SH, 641.5, 398.0, 182.0, -0.004, 0.0002);
}

static uint64_t rng_state = 987654321UL;
static unsigned urand8(void)
{
    return (unsigned)(tu_lcg64(&rng_state) >> 56);
}

/* A textured test frame: smooth shading, sharp squares and a little noise. */
static uint8_t *make_frame(int w, int h, int ch)
{
    uint8_t *f = malloc((size_t)w * (size_t)h * (size_t)ch);
    int x, y, c;
    assert_non_null(f);
    for (y = 0; y < h; y++)
        for (x = 0; x < w; x++)
            for (c = 0; c < ch; c++) {
                double v = 128.0 + 60.0 * sin(0.05 * x + c) * cos(0.07 * y);
                if (((x / 40) + (y / 40)) % 2) v += 50.0;
                v += (double)(urand8() % 9) - 4.0;
                f[((size_t)y * (size_t)w + (size_t)x) * (size_t)ch + (size_t)c] =
                    (uint8_t)(v < 0 ? 0 : v > 255 ? 255 : v);
            }
    return f;
}

/* Sizes, strides and padding of every format, as the header and the macros say. */
static void test_remap_layout_sizes_per_format(void **state)
{
    struct eigcal_remap_table t;
    (void)state;
    assert_int_equal(eigcal_remap_layout(&t, EIGCAL_REMAP_FLOAT, 1280, 800, 0), EIGCAL_OK);
    assert_true(t.map_bytes == 1280u * 800u * 8u && t.frac_bytes == 0);
    assert_true(t.mask_bytes == EIGCAL_MASK_BYTES(1280, 800) && t.mask_bytes == 160u * 800u);
    assert_int_equal(eigcal_remap_layout(&t, EIGCAL_REMAP_OPENCV, 1281, 800, 0), EIGCAL_OK);
    assert_true(t.map_bytes == 1281u * 800u * 4u && t.frac_bytes == 1281u * 800u * 2u);
    assert_int_equal(t.frac_bits, EIGCAL_OPENCV_FRAC_BITS);
    assert_true(EIGCAL_MASK_STRIDE(1281) == 161u);
    assert_int_equal(eigcal_remap_layout(&t, EIGCAL_REMAP_MESH, 1280, 800, 4), EIGCAL_OK);
    assert_int_equal(t.cols, 81);
    assert_int_equal(t.rows, 51);
    assert_true(t.map_bytes == EIGCAL_MESH_NODES(1280, 800, 4) * 8u);
    assert_int_equal(EIGCAL_MESH_COLS(1281, 4), 81); /* last node at 1280 = last pixel */
    assert_int_equal(EIGCAL_MESH_ROWS(802, 4), 52);
    assert_int_equal(eigcal_remap_layout(&t, EIGCAL_REMAP_MESH, 1, 1, 4), EIGCAL_OK);
    assert_true(t.cols == 2 && t.rows == 2 && EIGCAL_MESH_COLS(1, 4) == 2); /* a cell at least */
    assert_int_equal(t.frac_bits, EIGCAL_MESH_FRAC_BITS);
    assert_int_equal(eigcal_remap_layout(&t, EIGCAL_REMAP_TI_LDC, 1280, 800, 3), EIGCAL_OK);
    assert_int_equal(t.cols, EIGCAL_HW_MESH_COLS(1280, 3));
    assert_int_equal(t.cols, 161);
    assert_true(t.stride == 656u && t.stride % 16u == 0); /* 161 * 4 = 644, padded */
    assert_int_equal(t.frac_bits, EIGCAL_TI_LDC_FRAC_BITS);
    assert_int_equal(eigcal_remap_layout(&t, EIGCAL_REMAP_DW100, 1281, 801, 0), EIGCAL_OK);
    assert_int_equal(t.cols, 82);
    assert_int_equal(t.rows, 52);
    assert_int_equal(t.mesh_log2, EIGCAL_DW100_LOG2);
    assert_int_equal(t.frac_bits, EIGCAL_DW100_FRAC_BITS);
    assert_true(t.stride == 82u * 4u);
    assert_int_equal(eigcal_remap_layout(&t, EIGCAL_REMAP_MESH, 640, 480,
                                         EIGCAL_MESH_MAX_LOG2 + 1), EIGCAL_EINVAL);
    assert_int_equal(eigcal_remap_layout(&t, 9, 640, 480, 0), EIGCAL_EINVAL);
    assert_int_equal(eigcal_remap_layout(&t, EIGCAL_REMAP_OPENCV, 40000, 480, 0), EIGCAL_EINVAL);
    assert_int_equal(eigcal_remap_format_from_name("ti-ldc"), EIGCAL_REMAP_TI_LDC);
    assert_string_equal(eigcal_remap_format_name(EIGCAL_REMAP_DW100), "dw100");
    assert_int_equal(eigcal_remap_format_from_name("jpeg"), -1);
}

/* The float map is the exact map to float precision. */
static void test_remap_float_exact(void **state)
{
    struct eigcal_model m;
    struct eigcal_view_bounds b;
    struct eigcal_view v;
    struct tu_table bt;
    struct eigcal_remap_error e;
    (void)state;
    lens190(&m, &b);
    assert_int_equal(eigcal_view_init_perspective(&v, 640, 400, 110.0), EIGCAL_OK);
    tu_table_build(&bt, EIGCAL_REMAP_FLOAT, 0, &m, &v, &b);
    assert_int_equal(eigcal_remap_measure(&bt.t, &m, &v, &b, 1, &e), EIGCAL_OK);
    printf("float: max %.3g px, rms %.3g px over %ld px\n", e.max_px, e.rms_px, e.count);
    assert_true(e.count > 200000 && e.max_px < 1e-3);
    tu_table_free(&bt);
}

/* OpenCV-layout fields decode back to the exact map within 1/32 px (1/64 by rounding). */
static void test_remap_opencv_decodes_within_1_32(void **state)
{
    struct eigcal_model m;
    struct eigcal_view_bounds b;
    struct eigcal_view v;
    struct tu_table bt, bf;
    struct eigcal_remap_error e;
    int x, y, n_invalid = 0;
    (void)state;
    lens190(&m, &b);
    assert_int_equal(eigcal_view_init_perspective(&v, 640, 400, 150.0), EIGCAL_OK);
    assert_int_equal(eigcal_view_set_direction(&v, EIGCAL_DIR_LEFT), EIGCAL_OK);
    tu_table_build(&bt, EIGCAL_REMAP_OPENCV, 0, &m, &v, &b);
    tu_table_build(&bf, EIGCAL_REMAP_FLOAT, 0, &m, &v, &b);
    for (y = 0; y < v.height; y++)
        for (x = 0; x < v.width; x++) {
            size_t k = (size_t)y * (size_t)v.width + (size_t)x;
            const int16_t *xy = (const int16_t *)bt.map + 2 * k;
            const float *f = (const float *)bf.map + 2 * k;
            uint16_t fr = bt.frac[k];
            if (!EIGCAL_MASK_GET(bt.mask, v.width, x, y)) {
                /* invalid pixels carry (-1, -1), which cv::remap treats as outside */
                assert_true(xy[0] == -1 && xy[1] == -1 && fr == 0);
                n_invalid++;
                continue;
            }
            /* decode by the documented layout: index = (fy << 5) | fx */
            assert_true(fabs((double)xy[0] + (double)(fr & 31) / 32.0 - (double)f[0])
                        <= 1.0 / 64.0 + 1e-4);
            assert_true(fabs((double)xy[1] + (double)(fr >> 5) / 32.0 - (double)f[1])
                        <= 1.0 / 64.0 + 1e-4);
        }
    assert_int_equal(eigcal_remap_measure(&bt.t, &m, &v, &b, 1, &e), EIGCAL_OK);
    printf("opencv: max %.4f px, rms %.4f px; %d invalid px\n", e.max_px, e.rms_px, n_invalid);
    assert_true(e.max_px <= sqrt(2.0) / 64.0 + 1e-9);
    assert_true(n_invalid > 0);
    tu_table_free(&bt);
    tu_table_free(&bf);
}

/* The mesh with m = 4 on a 1280x800 view stays within 0.1 px of the exact map. */
static void test_remap_mesh_error_m4_1280x800(void **state)
{
    struct eigcal_model m;
    struct eigcal_view_bounds b;
    struct eigcal_view v;
    struct tu_table bt;
    struct eigcal_remap_error e;
    int d, ml;
    (void)state;
    skip_quick_small();
    lens190(&m, &b);
    assert_int_equal(eigcal_view_init_perspective(&v, 1280, 800, 100.0), EIGCAL_OK);
    for (d = 0; d < EIGCAL_DIR_COUNT; d += 2) {
        assert_int_equal(eigcal_view_set_direction(&v, d), EIGCAL_OK);
        tu_table_build(&bt, EIGCAL_REMAP_MESH, 4, &m, &v, &b);
        assert_int_equal(eigcal_remap_measure(&bt.t, &m, &v, &b, 1, &e), EIGCAL_OK);
        printf("mesh m=4 %s 1280x800 (100 deg): max %.4f px, rms %.4f px, %zu bytes\n",
               eigcal_view_dir_name(d), e.max_px, e.rms_px, bt.t.map_bytes);
        assert_true(e.count > 100000);
        assert_true(e.max_px <= 0.1);
        tu_table_free(&bt);
    }
    /* coarser meshes are worse: the error grows with the step */
    {
        double last = 0.0;
        assert_int_equal(eigcal_view_set_direction(&v, EIGCAL_DIR_FRONT), EIGCAL_OK);
        for (ml = 3; ml <= 6; ml++) {
            tu_table_build(&bt, EIGCAL_REMAP_MESH, ml, &m, &v, &b);
            assert_int_equal(eigcal_remap_measure(&bt.t, &m, &v, &b, 3, &e), EIGCAL_OK);
            printf("mesh m=%d front: max %.4f px, rms %.4f px, %zu bytes\n", ml, e.max_px,
                   e.rms_px, bt.t.map_bytes);
            assert_true(e.max_px >= last * 0.9);
            last = e.max_px;
            tu_table_free(&bt);
        }
    }
}

/* The bicubic mesh, on the same nodes as MESH: on the 100-degree views of the 190-degree
 * lens its error is at most 0.011 px (about the Q.8 rounding: bilinear 0.014 to 0.07 px),
 * on the 150-degree views a tenth of the bilinear error or that; with a step twice as long
 * (a quarter of the memory) it still beats MESH. (The exact map at every pixel is nearly
 * all of the time: EIGCAL_QUICK compares every second pixel in x and y, 256000 of the
 * 1024000, which still holds the worst cells' centres; make test-long compares all.) */
static void test_remap_mesh_cubic_error(void **state)
{
    static const double fovs[] = { 100.0, 150.0 };
    struct eigcal_model m;
    struct eigcal_view_bounds b;
    struct eigcal_view v;
    struct tu_table lin, cub, cub5;
    struct eigcal_remap_error el, ec, ec5;
    int d, fi;
    /* EIGCAL_QUICK: front, left and down (right and up nearly mirror them: the lens is
     * symmetric and its centre near the middle) */
    const int quick = getenv("EIGCAL_QUICK") != NULL, step = quick ? 2 : 1;
    (void)state;
    skip_quick_small();
    lens190(&m, &b);
    for (fi = 0; fi < 2; fi++)
        for (d = 0; d < EIGCAL_DIR_COUNT; d++) {
            if (quick && (d == EIGCAL_DIR_RIGHT || d == EIGCAL_DIR_UP))
                continue;
            assert_int_equal(eigcal_view_init_perspective(&v, 1280, 800, fovs[fi]), EIGCAL_OK);
            assert_int_equal(eigcal_view_set_direction(&v, d), EIGCAL_OK);
            tu_table_build(&lin, EIGCAL_REMAP_MESH, 4, &m, &v, &b);
            tu_table_build(&cub, EIGCAL_REMAP_MESH_CUBIC, 4, &m, &v, &b);
            tu_table_build(&cub5, EIGCAL_REMAP_MESH_CUBIC, 5, &m, &v, &b);
            assert_int_equal(cub.t.map_bytes, lin.t.map_bytes);
            assert_int_equal(eigcal_remap_measure(&lin.t, &m, &v, &b, step, &el), EIGCAL_OK);
            assert_int_equal(eigcal_remap_measure(&cub.t, &m, &v, &b, step, &ec), EIGCAL_OK);
            assert_int_equal(eigcal_remap_measure(&cub5.t, &m, &v, &b, step, &ec5), EIGCAL_OK);
            printf("%s %.0f deg: mesh m=4 max %.4f px; mesh-cubic m=4 max %.4f rms %.4f px, "
                   "m=5 max %.4f px\n", eigcal_view_dir_name(d), fovs[fi], el.max_px, ec.max_px,
                   ec.rms_px, ec5.max_px);
            assert_true(ec.count > 100000 && ec.count == el.count);
            /* at most about the Q.8 rounding, or a tenth of the bilinear error where the
             * view reaches far past 90 degrees (150-degree side views: 0.66 px bilinear) */
            assert_true(ec.max_px <= el.max_px);
            assert_true(ec.max_px <= 0.011 || ec.max_px <= 0.1 * el.max_px);
            if (fi == 0) assert_true(ec.max_px <= 0.011);
            assert_true(ec5.max_px < el.max_px);
            tu_table_free(&lin);
            tu_table_free(&cub);
            tu_table_free(&cub5);
        }
}

/* Catmull-Rom reproduces quadratics, and the edge extension through three nodes keeps
 * that at the borders: nodes sampled from a map quadratic in x and in y give, at every
 * pixel (border cells and the clamped last row and column included), the map within the
 * Q.8 rounding; the bilinear mesh on the same nodes errs by the curvature, h^2/8 f''. */
static void test_remap_mesh_cubic_reproduces_quadratics(void **state)
{
    const int W = 301, H = 133; /* the last nodes fall past the last pixel */
    struct eigcal_remap_table t;
    int32_t *map;
    int x, y, i, j;
    double worst = 0.0, worst_lin = 0.0;
    (void)state;
    assert_int_equal(eigcal_remap_layout(&t, EIGCAL_REMAP_MESH_CUBIC, W, H, 4), EIGCAL_OK);
    map = malloc(t.map_bytes);
    assert_non_null(map);
    for (j = 0; j < t.rows; j++)
        for (i = 0; i < t.cols; i++) {
            const double px = 16.0 * i, py = 16.0 * j;
            const double fx = 5.0 + 0.6 * px + 0.0007 * px * px + 0.0002 * px * py;
            const double fy = 3.0 + 0.5 * py - 0.0009 * py * py + 0.0003 * px * py;
            map[2 * ((size_t)j * (size_t)t.cols + (size_t)i)] = (int32_t)lround(256.0 * fx);
            map[2 * ((size_t)j * (size_t)t.cols + (size_t)i) + 1] = (int32_t)lround(256.0 * fy);
        }
    t.map = map;
    for (i = 0; i < 2; i++) {
        t.format = i ? EIGCAL_REMAP_MESH : EIGCAL_REMAP_MESH_CUBIC;
        for (y = 0; y < H; y++)
            for (x = 0; x < W; x++) {
                double sx, sy, e;
                const double fx = 5.0 + 0.6 * x + 0.0007 * x * x + 0.0002 * x * y;
                const double fy = 3.0 + 0.5 * y - 0.0009 * y * y + 0.0003 * x * y;
                assert_int_equal(eigcal_remap_lookup(&t, x, y, &sx, &sy, NULL), EIGCAL_OK);
                e = hypot(sx - fx, sy - fy);
                if (i) worst_lin = e > worst_lin ? e : worst_lin;
                else worst = e > worst ? e : worst;
            }
    }
    printf("quadratic map: mesh-cubic max error %.5f px, bilinear mesh on the same nodes %.4f px\n",
           worst, worst_lin);
    assert_true(worst <= 0.012);
    assert_true(worst_lin > 0.02);
    free(map);
}

/* TI LDC S16Q3 offsets decode at the nodes within 1/16 px, DW100 UQ12.4 within 1/32. */
static void test_remap_hw_tables_decode_within_quantisation(void **state)
{
    struct eigcal_model m;
    struct eigcal_view_bounds b;
    struct eigcal_view v;
    struct tu_table bt;
    struct eigcal_remap_error e;
    int i, j, n = 0;
    (void)state;
    lens190(&m, &b);
    assert_int_equal(eigcal_view_init_perspective(&v, 1280, 800, 100.0), EIGCAL_OK);
    tu_table_build(&bt, EIGCAL_REMAP_TI_LDC, 3, &m, &v, &b);
    for (j = 0; j < bt.t.rows; j++)
        for (i = 0; i < bt.t.cols; i++) {
            int px = i << 3, py = j << 3;
            const int16_t *e16 = (const int16_t *)(const void *)((const uint8_t *)bt.map
                                  + (size_t)j * bt.t.stride) + 2 * i;
            double sx, sy;
            if (px >= v.width || py >= v.height) continue;
            if (eigcal_view_source(&m, &v, &b, px, py, &sx, &sy) != EIGCAL_OK) continue;
            assert_true(fabs((double)px + (double)e16[0] / 8.0 - sx) <= 1.0 / 16.0 + 1e-9);
            assert_true(fabs((double)py + (double)e16[1] / 8.0 - sy) <= 1.0 / 16.0 + 1e-9);
            n++;
        }
    assert_true(n > 1000);
    assert_int_equal(eigcal_remap_measure(&bt.t, &m, &v, &b, 1, &e), EIGCAL_OK);
    printf("ti-ldc m=3: max %.4f px, rms %.4f px, %zu bytes\n", e.max_px, e.rms_px,
           bt.t.map_bytes);
    assert_true(e.max_px < 0.2);
    tu_table_free(&bt);

    n = 0;
    tu_table_build(&bt, EIGCAL_REMAP_DW100, 0, &m, &v, &b);
    for (j = 0; j < bt.t.rows; j++)
        for (i = 0; i < bt.t.cols; i++) {
            int px = i * 16 < v.width ? i * 16 : v.width, py = j * 16 < v.height ? j * 16 : v.height;
            uint32_t w = ((const uint32_t *)bt.map)[(size_t)j * (size_t)bt.t.cols + (size_t)i];
            double sx, sy;
            if (px >= v.width || py >= v.height) continue;
            if (eigcal_view_source(&m, &v, &b, px, py, &sx, &sy) != EIGCAL_OK) continue;
            assert_true(fabs((double)(w & 0xffffu) / 16.0 - sx) <= 1.0 / 32.0 + 1e-9);
            assert_true(fabs((double)(w >> 16) / 16.0 - sy) <= 1.0 / 32.0 + 1e-9);
            n++;
        }
    assert_true(n > 1000);
    assert_int_equal(eigcal_remap_measure(&bt.t, &m, &v, &b, 1, &e), EIGCAL_OK);
    printf("dw100: max %.4f px, rms %.4f px, %zu bytes\n", e.max_px, e.rms_px, bt.t.map_bytes);
    assert_true(e.max_px < 0.2);
    tu_table_free(&bt);
}

/* Double bilinear of src at (sx, sy), rounded: the reference for the runtime. */
static int ref_bilinear(const uint8_t *src, int w, int ch, int c, double sx, double sy)
{
    int ix = (int)floor(sx), iy = (int)floor(sy);
    double fx = sx - ix, fy = sy - iy, v;
    int ix1 = ix + 1 < w ? ix + 1 : ix, iy1 = iy + 1 < SH ? iy + 1 : iy;
    v = (1 - fx) * (1 - fy) * src[((size_t)iy * w + ix) * ch + c]
      + fx * (1 - fy) * src[((size_t)iy * w + ix1) * ch + c]
      + (1 - fx) * fy * src[((size_t)iy1 * w + ix) * ch + c]
      + fx * fy * src[((size_t)iy1 * w + ix1) * ch + c];
    return (int)floor(v + 0.5);
}

/* The integer runtime equals double bilinear at the decoded coordinates within 1 level. */
static void test_remap_u8_matches_double_reference(void **state)
{
    static const int formats[] = { EIGCAL_REMAP_OPENCV, EIGCAL_REMAP_MESH, EIGCAL_REMAP_TI_LDC,
                                   EIGCAL_REMAP_DW100, EIGCAL_REMAP_MESH_CUBIC };
    struct eigcal_model m;
    struct eigcal_view_bounds b;
    struct eigcal_view v;
    uint8_t *frame = make_frame(SW, SH, 1), *out;
    int fi, x, y;
    (void)state;
    lens190(&m, &b);
    assert_int_equal(eigcal_view_init_perspective(&v, 640, 400, 120.0), EIGCAL_OK);
    assert_int_equal(eigcal_view_rotate(&v, 20.0, -10.0, 5.0), EIGCAL_OK);
    out = malloc(640 * 400);
    assert_non_null(out);
    for (fi = 0; fi < 5; fi++) {
        struct tu_table bt;
        struct eigcal_image8 src = { SW, SH, 1, SW, frame };
        struct eigcal_image8 dst = { 640, 400, 1, 640, out };
        int worst = 0, n_fill = 0;
        tu_table_build(&bt, formats[fi], 4, &m, &v, &b);
        assert_int_equal(eigcal_remap_u8(&bt.t, &src, &dst, 0, 0, EIGCAL_PLANE_FULL, 7), EIGCAL_OK);
        for (y = 0; y < 400; y++)
            for (x = 0; x < 640; x++) {
                double sx, sy;
                int valid, r, o = out[y * 640 + x];
                assert_int_equal(eigcal_remap_lookup(&bt.t, x, y, &sx, &sy, &valid), EIGCAL_OK);
                if (!valid || sx < 0 || sy < 0 || sx > SW - 1 || sy > SH - 1) {
                    assert_int_equal(o, 7);
                    n_fill++;
                    continue;
                }
                r = ref_bilinear(frame, SW, 1, 0, sx, sy);
                if (abs(r - o) > worst) worst = abs(r - o);
            }
        printf("%s runtime vs double bilinear: max %d grey levels, %d filled px\n",
               eigcal_remap_format_name(formats[fi]), worst, n_fill);
        assert_true(worst <= 1);
        tu_table_free(&bt);
    }
    free(out);
    free(frame);
}

/* Row-by-row and tiled calls give the same bytes as one whole-frame call (colour too). */
static void test_remap_u8_tiles_bit_identical(void **state)
{
    static const int formats[] = { EIGCAL_REMAP_OPENCV, EIGCAL_REMAP_MESH };
    struct eigcal_model m;
    struct eigcal_view_bounds b;
    struct eigcal_view v;
    uint8_t *frame = make_frame(SW, SH, 3);
    const int W = 333, H = 211;
    uint8_t *whole = malloc((size_t)W * H * 3), *pieces = malloc((size_t)W * H * 3);
    int fi, x0, y0;
    (void)state;
    assert_non_null(whole);
    assert_non_null(pieces);
    lens190(&m, &b);
    assert_int_equal(eigcal_view_init_perspective(&v, W, H, 140.0), EIGCAL_OK);
    for (fi = 0; fi < 2; fi++) {
        struct tu_table bt;
        struct eigcal_image8 src = { SW, SH, 3, SW * 3, frame };
        struct eigcal_image8 dst = { W, H, 3, W * 3, whole };
        uint8_t tile[37 * 13 * 3];
        tu_table_build(&bt, formats[fi], 3, &m, &v, &b);
        assert_int_equal(eigcal_remap_u8(&bt.t, &src, &dst, 0, 0, EIGCAL_PLANE_FULL, 0), EIGCAL_OK);
        memset(pieces, 0xAA, (size_t)W * H * 3);
        for (y0 = 0; y0 < H; y0++) {
            struct eigcal_image8 row = { W, 1, 3, W * 3, pieces + (size_t)y0 * W * 3 };
            assert_int_equal(eigcal_remap_u8(&bt.t, &src, &row, 0, y0, EIGCAL_PLANE_FULL, 0),
                             EIGCAL_OK);
        }
        assert_memory_equal(whole, pieces, (size_t)W * H * 3);
        memset(pieces, 0x55, (size_t)W * H * 3);
        for (y0 = 0; y0 < H; y0 += 13)
            for (x0 = 0; x0 < W; x0 += 37) {
                int tw = W - x0 < 37 ? W - x0 : 37, th = H - y0 < 13 ? H - y0 : 13, r;
                struct eigcal_image8 td = { tw, th, 3, 37 * 3, tile };
                assert_int_equal(eigcal_remap_u8(&bt.t, &src, &td, x0, y0, EIGCAL_PLANE_FULL, 0),
                                 EIGCAL_OK);
                for (r = 0; r < th; r++)
                    memcpy(pieces + ((size_t)(y0 + r) * W + x0) * 3, tile + (size_t)r * 37 * 3,
                           (size_t)tw * 3);
            }
        assert_memory_equal(whole, pieces, (size_t)W * H * 3);
        /* a rectangle outside the output is refused */
        {
            struct eigcal_image8 td = { 37, 13, 3, 37 * 3, tile };
            assert_int_equal(eigcal_remap_u8(&bt.t, &src, &td, W - 10, 0, EIGCAL_PLANE_FULL, 0),
                             EIGCAL_EINVAL);
        }
        tu_table_free(&bt);
    }
    free(whole);
    free(pieces);
    free(frame);
}

/* The one-channel fast paths (chunked, with every tested pixel one by one at the borders)
 * give the same bytes as the general sampler, which a three-channel frame with equal
 * channels runs through: mesh steps 1 to 128 px and the OpenCV layout; with a bit mask,
 * with spans and with neither; a padded source stride; a source cropped so that cells
 * cross its right and lower borders; and tiles of 37 x 13 equal to one whole call. (The
 * full and the cropped source share the wide view: its nine tables are built once.) */
static void test_remap_u8_fast_paths_match_general(void **state)
{
    static const int cases[][2] = { { EIGCAL_REMAP_MESH, 0 }, { EIGCAL_REMAP_MESH, 2 },
                                    { EIGCAL_REMAP_MESH, 4 }, { EIGCAL_REMAP_MESH, 7 },
                                    { EIGCAL_REMAP_OPENCV, 0 }, { EIGCAL_REMAP_MESH_CUBIC, 0 },
                                    { EIGCAL_REMAP_MESH_CUBIC, 1 }, { EIGCAL_REMAP_MESH_CUBIC, 4 },
                                    { EIGCAL_REMAP_MESH_CUBIC, 7 } };
    static const int crops[][2] = { { SW, SH }, { 700, 450 }, { SW, SH } };
    const int W = 480, H = 300, PAD = 13;
    struct eigcal_model m;
    struct eigcal_view_bounds b;
    struct eigcal_view v;
    uint8_t *frame = make_frame(SW + PAD, SH, 1);
    uint8_t *frame3 = malloc((size_t)SW * SH * 3), *o1 = malloc((size_t)W * H),
            *o3 = malloc((size_t)W * H * 3), *ot = malloc((size_t)W * H);
    const size_t span_n = EIGCAL_SPANS_BYTES(H, EIGCAL_MAX_SPAN_RUNS) / sizeof(uint16_t);
    uint16_t *spans_all = malloc(9 * span_n * sizeof(uint16_t));
    struct tu_table bts[9];
    int ks[9];
    size_t i;
    int ci, cr, mode, x, y, n_checked = 0;
    (void)state;
    assert_true(frame3 && o1 && o3 && ot && spans_all);
    lens190(&m, &b);
    for (cr = 0; cr < 3; cr++) {
        const int cw = crops[cr][0], chh = crops[cr][1];
        /* a wide view reaching past the lens and the sensor (crops 0 and 1); then a front
         * view, nearly all of it in the chunked path */
        if (cr != 1) {
            if (cr == 2)
                for (ci = 0; ci < 9; ci++) tu_table_free(&bts[ci]);
            assert_int_equal(eigcal_view_init_perspective(&v, W, H, cr < 2 ? 170.0 : 100.0),
                             EIGCAL_OK);
            if (cr < 2) assert_int_equal(eigcal_view_rotate(&v, 60.0, 10.0, -5.0), EIGCAL_OK);
            for (ci = 0; ci < 9; ci++) {
                int k;
                tu_table_build(&bts[ci], cases[ci][0], cases[ci][1], &m, &v, &b);
                for (k = 1; k <= EIGCAL_MAX_SPAN_RUNS; k++)
                    if (eigcal_remap_build_spans(&bts[ci].t, k, spans_all + ci * span_n)
                        == EIGCAL_OK)
                        break;
                assert_true(k <= EIGCAL_MAX_SPAN_RUNS);
                ks[ci] = k;
            }
        }
        for (y = 0; y < chh; y++)
            for (x = 0; x < cw; x++)
                for (i = 0; i < 3; i++)
                    frame3[((size_t)y * cw + x) * 3 + i] = frame[(size_t)y * (SW + PAD) + x];
        for (ci = 0; ci < 9; ci++) {
            struct tu_table bt = bts[ci];
            const uint8_t *mask = bt.t.mask;
            const uint16_t *spans = spans_all + ci * span_n;
            const int k = ks[ci];
            for (mode = 0; mode < 3; mode++) { /* mask, spans, neither */
                struct eigcal_image8 s1 = { cw, chh, 1, SW + PAD, frame };
                struct eigcal_image8 s3 = { cw, chh, 3, (ptrdiff_t)cw * 3, frame3 };
                struct eigcal_image8 d1 = { W, H, 1, W, o1 }, d3 = { W, H, 3, W * 3, o3 };
                int x0, y0, diff = 0, nfill = 0;
                bt.t.mask = mode == 0 ? mask : NULL;
                bt.t.spans = mode == 1 ? spans : NULL;
                bt.t.span_runs = mode == 1 ? k : 0;
                memset(o1, 0x5a, (size_t)W * H);
                assert_int_equal(eigcal_remap_u8(&bt.t, &s1, &d1, 0, 0, EIGCAL_PLANE_FULL, 3),
                                 EIGCAL_OK);
                assert_int_equal(eigcal_remap_u8(&bt.t, &s3, &d3, 0, 0, EIGCAL_PLANE_FULL, 3),
                                 EIGCAL_OK);
                for (i = 0; i < (size_t)W * H; i++) {
                    if (o1[i] != o3[3 * i]) diff++;
                    if (o1[i] == 3) nfill++;
                }
                assert_int_equal(diff, 0);
                /* pixels beyond the lens or the source: the tested paths ran too */
                if (cr < 2) assert_true(nfill > W * H / 4 && nfill < W * H * 3 / 4);
                else assert_true(nfill < W * H / 20);
                memset(ot, 0xa5, (size_t)W * H);
                for (y0 = 0; y0 < H; y0 += 13)
                    for (x0 = 0; x0 < W; x0 += 37) {
                        struct eigcal_image8 td = { W - x0 < 37 ? W - x0 : 37,
                                                    H - y0 < 13 ? H - y0 : 13, 1, W,
                                                    ot + (size_t)y0 * W + x0 };
                        assert_int_equal(eigcal_remap_u8(&bt.t, &s1, &td, x0, y0,
                                                         EIGCAL_PLANE_FULL, 3), EIGCAL_OK);
                    }
                assert_memory_equal(o1, ot, (size_t)W * H);
                n_checked++;
            }
        }
    }
    assert_int_equal(n_checked, 81);
    for (ci = 0; ci < 9; ci++) tu_table_free(&bts[ci]);
    free(frame);
    free(frame3);
    free(o1);
    free(o3);
    free(ot);
    free(spans_all);
}

/* Hand-made identity tables (mesh nodes and OpenCV entries at the pixel centres) give back
 * the source byte for byte, the last row and column included, where the 2x2 neighbourhood
 * leaves the source with a zero weight (under `make sanitize` a read past the buffer would
 * stop the test); shifted one pixel right, the last column is filled. */
static void test_remap_u8_identity_tables_reproduce_source(void **state)
{
    const int W = 193, H = 65; /* the last mesh nodes fall on the last column and row */
    uint8_t *src = make_frame(W, H, 1), *out = malloc((size_t)W * H);
    int shift, fi, x, y;
    (void)state;
    assert_non_null(out);
    for (shift = 0; shift < 2; shift++)
        for (fi = 0; fi < 3; fi++) {
            struct eigcal_remap_table t;
            void *map;
            uint16_t *frac = NULL;
            struct eigcal_image8 s8 = { W, H, 1, W, src }, d8 = { W, H, 1, W, out };
            const int format = fi == 1 ? EIGCAL_REMAP_OPENCV
                             : fi == 2 ? EIGCAL_REMAP_MESH_CUBIC : EIGCAL_REMAP_MESH;
            assert_int_equal(eigcal_remap_layout(&t, format, W, H, 4), EIGCAL_OK);
            map = malloc(t.map_bytes);
            assert_non_null(map);
            if (fi == 1) {
                int16_t *xy = map;
                frac = calloc((size_t)W * H, sizeof *frac);
                assert_non_null(frac);
                for (y = 0; y < H; y++)
                    for (x = 0; x < W; x++) {
                        xy[2 * ((size_t)y * W + x)] = (int16_t)(x + shift);
                        xy[2 * ((size_t)y * W + x) + 1] = (int16_t)y;
                    }
                t.frac = frac;
            } else {
                for (y = 0; y < t.rows; y++)
                    for (x = 0; x < t.cols; x++) {
                        int32_t *n = (int32_t *)(void *)((uint8_t *)map + (size_t)y * t.stride);
                        n[2 * x] = ((x << 4) + shift) * 256;
                        n[2 * x + 1] = (y << 4) * 256;
                    }
            }
            t.map = map;
            memset(out, 0x11, (size_t)W * H);
            assert_int_equal(eigcal_remap_u8(&t, &s8, &d8, 0, 0, EIGCAL_PLANE_FULL, 1), EIGCAL_OK);
            for (y = 0; y < H; y++)
                for (x = 0; x < W; x++) {
                    const int want = x + shift < W ? src[(size_t)y * W + x + shift] : 1;
                    if (out[(size_t)y * W + x] != want)
                        fail_msg("%s shift %d: (%d, %d) is %d, not %d", eigcal_remap_format_name(format),
                                 shift, x, y, out[(size_t)y * W + x], want);
                }
            free(map);
            free(frac);
        }
    free(src);
    free(out);
}

/* Chroma planes of 4:2:0 and 4:2:2: a linear image is remapped consistently with luma. */
static void test_remap_u8_yuv_chroma_planes(void **state)
{
    struct eigcal_model m;
    struct eigcal_view_bounds b;
    struct eigcal_view v;
    struct tu_table bt;
    const int W = 320, H = 200;
    uint8_t *Y = malloc(SW * SH), *C = malloc(SW * SH), *oy = malloc(W * H), *oc = malloc(W * H);
    int x, y, plane, worst = 0, n = 0;
    (void)state;
    assert_true(Y && C && oy && oc);
    lens190(&m, &b);
    for (y = 0; y < SH; y++)
        for (x = 0; x < SW; x++) Y[y * SW + x] = (uint8_t)(10.5 + 0.1 * x + 0.12 * y);
    assert_int_equal(eigcal_view_init_perspective(&v, W, H, 120.0), EIGCAL_OK);
    tu_table_build(&bt, EIGCAL_REMAP_MESH, 3, &m, &v, &b);
    {
        struct eigcal_image8 src = { SW, SH, 1, SW, Y };
        struct eigcal_image8 dst = { W, H, 1, W, oy };
        assert_int_equal(eigcal_remap_u8(&bt.t, &src, &dst, 0, 0, EIGCAL_PLANE_FULL, 0), EIGCAL_OK);
    }
    for (plane = EIGCAL_PLANE_422; plane <= EIGCAL_PLANE_420; plane++) {
        int sy = plane == EIGCAL_PLANE_420 ? 2 : 1, cw = SW / 2, chh = SH / sy;
        int ow = W / 2, oh = H / sy;
        struct eigcal_image8 src = { cw, chh, 1, cw, C };
        struct eigcal_image8 dst = { ow, oh, 1, ow, oc };
        /* co-sited chroma: chroma sample (xc, yc) sits on luma (2 xc, sy yc) */
        for (y = 0; y < chh; y++)
            for (x = 0; x < cw; x++) C[y * cw + x] = Y[(y * sy) * SW + 2 * x];
        assert_int_equal(eigcal_remap_u8(&bt.t, &src, &dst, 0, 0, plane, 0), EIGCAL_OK);
        for (y = 0; y < oh; y++)
            for (x = 0; x < ow; x++) {
                int a = oc[y * ow + x], l = oy[(y * sy) * W + 2 * x], d = abs(a - l);
                if (!EIGCAL_MASK_GET(bt.mask, W, 2 * x, y * sy)) continue;
                if (l == 0 || a == 0) continue; /* fill near the border */
                if (d > worst) worst = d;
                n++;
            }
    }
    printf("chroma vs luma on a linear image: max %d levels over %d px\n", worst, n);
    assert_true(n > 10000);
    assert_true(worst <= 2); /* the image is linear up to its 8-bit rounding */
    tu_table_free(&bt);
    free(Y);
    free(C);
    free(oy);
    free(oc);
}

/* The valid mask marks rays beyond the lens limit, and the runtime fills them. */
static void test_remap_mask_marks_beyond_lens_limit(void **state)
{
    struct eigcal_model m;
    struct eigcal_view_bounds b;
    struct eigcal_view v;
    struct tu_table bt;
    uint8_t *frame = make_frame(640, 480, 1), out[160 * 160];
    int x, y, n_beyond = 0, fi;
    (void)state;
    assert_int_equal(eigcal_model_init(&m, EIGCAL_PROJ_STEREOGRAPHIC, 80.0, 320.0, 240.0, 100.0),
                     EIGCAL_OK);
    assert_int_equal(eigcal_model_set_degree(&m, 1), EIGCAL_OK);
    m.a[0] = -0.05; /* the branch ends near 69 degrees, r 207 px: inside the frame */
    assert_int_equal(eigcal_view_bounds_init(&b, &m, 640, 480, 0.0), EIGCAL_OK);
    assert_true(b.r_lens < 230.0);
    assert_int_equal(eigcal_view_init_perspective(&v, 160, 160, 170.0), EIGCAL_OK);
    for (fi = EIGCAL_REMAP_OPENCV; fi <= EIGCAL_REMAP_MESH; fi++) {
        struct eigcal_image8 src = { 640, 480, 1, 640, frame };
        struct eigcal_image8 dst = { 160, 160, 1, 160, out };
        tu_table_build(&bt, fi, 2, &m, &v, &b);
        assert_int_equal(eigcal_remap_u8(&bt.t, &src, &dst, 0, 0, EIGCAL_PLANE_FULL, 3), EIGCAL_OK);
        n_beyond = 0;
        for (y = 0; y < 160; y++)
            for (x = 0; x < 160; x++) {
                double ray[3];
                assert_int_equal(eigcal_view_ray(&v, x, y, ray), EIGCAL_OK);
                if (acos(ray[2]) > b.theta_lens + 1e-9) {
                    assert_int_equal(EIGCAL_MASK_GET(bt.mask, 160, x, y), 0);
                    assert_int_equal(out[y * 160 + x], 3);
                    n_beyond++;
                } else if (acos(ray[2]) < b.theta_lens - 0.01) {
                    assert_int_equal(EIGCAL_MASK_GET(bt.mask, 160, x, y), 1);
                }
            }
        assert_true(n_beyond > 1000);
        tu_table_free(&bt);
    }
    free(frame);
}

/* A span table replaces the mask with the same output; two runs in a row are refused. */
static void test_remap_spans_replace_mask(void **state)
{
    struct eigcal_model m;
    struct eigcal_view_bounds b;
    struct eigcal_view v;
    struct tu_table bt;
    uint8_t *frame = make_frame(SW, SH, 1), *o1 = malloc(640 * 400), *o2 = malloc(640 * 400);
    uint16_t spans[2 * 2 * 400];
    int d, x, y;
    (void)state;
    assert_true(o1 && o2);
    lens190(&m, &b);
    assert_int_equal(eigcal_view_init_perspective(&v, 640, 400, 150.0), EIGCAL_OK);
    for (d = EIGCAL_DIR_LEFT; d <= EIGCAL_DIR_DOWN; d++) {
        struct eigcal_image8 src = { SW, SH, 1, SW, frame };
        struct eigcal_image8 d1 = { 640, 400, 1, 640, o1 }, d2 = { 640, 400, 1, 640, o2 };
        const uint8_t *mask;
        assert_int_equal(eigcal_view_set_direction(&v, d), EIGCAL_OK);
        tu_table_build(&bt, EIGCAL_REMAP_MESH, 4, &m, &v, &b);
        assert_true(sizeof spans == EIGCAL_SPANS_BYTES(400, 2));
        assert_int_equal(eigcal_remap_u8(&bt.t, &src, &d1, 0, 0, EIGCAL_PLANE_FULL, 9), EIGCAL_OK);
        /* side views: one run per row; up and down: the sensor clips the circle, two runs */
        if (d == EIGCAL_DIR_UP || d == EIGCAL_DIR_DOWN) {
            assert_int_equal(eigcal_remap_build_spans(&bt.t, 1, spans), EIGCAL_EFORMAT);
            assert_int_equal(eigcal_remap_build_spans(&bt.t, 2, spans), EIGCAL_OK);
        } else {
            assert_int_equal(eigcal_remap_build_spans(&bt.t, 1, spans), EIGCAL_OK);
        }
        mask = bt.t.mask;
        bt.t.mask = NULL;
        for (y = 0; y < 400; y++)
            for (x = 0; x < 640; x++) {
                int valid;
                double sx, sy;
                assert_int_equal(eigcal_remap_lookup(&bt.t, x, y, &sx, &sy, &valid), EIGCAL_OK);
                assert_int_equal(valid, EIGCAL_MASK_GET(mask, 640, x, y));
            }
        assert_int_equal(eigcal_remap_u8(&bt.t, &src, &d2, 0, 0, EIGCAL_PLANE_FULL, 9), EIGCAL_OK);
        assert_memory_equal(o1, o2, 640 * 400);
        tu_table_free(&bt);
    }
    {
        struct eigcal_remap_table t;
        uint8_t mk[2] = { 0x66, 0x00 }; /* row 0: x = 1, 2 and 5, 6 */
        uint16_t sp[2 * 2 * 2];
        assert_int_equal(eigcal_remap_layout(&t, EIGCAL_REMAP_MESH, 8, 2, 1), EIGCAL_OK);
        t.mask = mk;
        assert_int_equal(eigcal_remap_build_spans(&t, 1, sp), EIGCAL_EFORMAT);
        assert_int_equal(eigcal_remap_build_spans(&t, 2, sp), EIGCAL_OK);
        assert_true(sp[0] == 1 && sp[1] == 3 && sp[2] == 5 && sp[3] == 7);
        mk[0] = 0x3c; /* x = 2..5 */
        assert_int_equal(eigcal_remap_build_spans(&t, 1, sp), EIGCAL_OK);
        assert_true(sp[0] == 2 && sp[1] == 6 && sp[2] == 0 && sp[3] == 0);
        assert_int_equal(eigcal_remap_build_spans(&t, EIGCAL_MAX_SPAN_RUNS + 1, sp), EIGCAL_EINVAL);
        t.mask = NULL;
        assert_int_equal(eigcal_remap_build_spans(&t, 1, sp), EIGCAL_EINVAL);
    }
    free(frame);
    free(o1);
    free(o2);
}

/* A binary pack written by eigcal-lut's writer reads back into the same tables. */
static void test_remap_pack_roundtrip(void **state)
{
    struct eigcal_model m;
    struct eigcal_view_bounds b;
    struct eigcal_view v[3];
    struct tu_table bt[3];
    struct eigcal_lut_view lv[3];
    struct eigcal_lut_info info = { "test.json", 0x0123456789abcdefULL, SW, SH, "t", NULL };
    static const int formats[3] = { EIGCAL_REMAP_OPENCV, EIGCAL_REMAP_MESH, EIGCAL_REMAP_DW100 };
    static const char *const names[3] = { "front", "left", "down" };
    uint16_t spans[2 * 2 * 200];
    char path[] = "/tmp/eigcal-test-pack-XXXXXX", err[256], name[EIGCAL_PACK_NAME_LEN];
    uint8_t *frame = make_frame(SW, SH, 1), *o1 = malloc(320 * 200), *o2 = malloc(320 * 200);
    uint8_t *pack;
    long size;
    FILE *f;
    int i, n, fd;
    (void)state;
    lens190(&m, &b);
    for (i = 0; i < 3; i++) {
        assert_int_equal(eigcal_view_init_perspective(&v[i], 320, 200, 120.0), EIGCAL_OK);
        assert_int_equal(eigcal_view_set_direction(&v[i], eigcal_view_dir_from_name(names[i])),
                         EIGCAL_OK);
        tu_table_build(&bt[i], formats[i], 4, &m, &v[i], &b);
        lv[i].name = names[i];
        lv[i].view = &v[i];
        lv[i].table = &bt[i].t;
        lv[i].error.max_px = 0.5 * i;
        lv[i].error.rms_px = 0.25;
        lv[i].error.count = 1;
    }
    /* the middle view carries spans instead of its mask */
    assert_int_equal(eigcal_remap_build_spans(&bt[1].t, 2, spans), EIGCAL_OK);
    bt[1].t.mask = NULL;
    fd = mkstemp(path);
    assert_true(fd >= 0);
    close(fd);
    assert_int_equal(eigcal_lut_write_binary(path, &info, lv, NULL, 3, err, sizeof err), 0);
    f = fopen(path, "rb");
    assert_non_null(f);
    fseek(f, 0, SEEK_END);
    size = ftell(f);
    rewind(f);
    pack = malloc((size_t)size);
    assert_non_null(pack);
    assert_int_equal(fread(pack, 1, (size_t)size, f), (size_t)size);
    fclose(f);
    remove(path);
    for (i = 0; i < 3; i++) {
        struct eigcal_remap_table t;
        struct eigcal_view pv;
        struct eigcal_image8 src = { SW, SH, 1, SW, frame };
        struct eigcal_image8 d1 = { 320, 200, 1, 320, o1 }, d2 = { 320, 200, 1, 320, o2 };
        int k;
        assert_int_equal(eigcal_remap_pack_view(pack, (size_t)size, i, &t, &pv, name, &n),
                         EIGCAL_OK);
        assert_int_equal(n, 3);
        assert_string_equal(name, names[i]);
        assert_int_equal(t.format, formats[i]);
        assert_int_equal(t.src_width, SW);
        assert_memory_equal(t.map, bt[i].t.map, bt[i].t.map_bytes);
        assert_true((t.mask != NULL) == (i != 1) && (t.spans != NULL) == (i == 1));
        for (k = 0; k < 9; k++) assert_true(pv.R[k] == v[i].R[k]);
        assert_true(pv.focal == v[i].focal && pv.kind == v[i].kind);
        assert_int_equal(eigcal_remap_u8(&t, &src, &d1, 0, 0, EIGCAL_PLANE_FULL, 5), EIGCAL_OK);
        assert_int_equal(eigcal_remap_u8(&bt[i].t, &src, &d2, 0, 0, EIGCAL_PLANE_FULL, 5),
                         EIGCAL_OK);
        assert_memory_equal(o1, o2, 320 * 200);
    }
    {
        struct eigcal_remap_table t;
        assert_int_equal(eigcal_remap_pack_view(pack, (size_t)size, 3, &t, NULL, NULL, NULL),
                         EIGCAL_EINVAL);
        assert_int_equal(eigcal_remap_pack_view(pack, (size_t)size - 100, 2, &t, NULL, NULL,
                                                NULL), EIGCAL_EFORMAT); /* truncated */
        pack[40 + 256 + 32] ^= 0x40; /* the second record's format */
        assert_int_equal(eigcal_remap_pack_view(pack, (size_t)size, 1, &t, NULL, NULL, NULL),
                         EIGCAL_EFORMAT);
        pack[0] = 'X';
        assert_int_equal(eigcal_remap_pack_view(pack, (size_t)size, 0, &t, NULL, NULL, NULL),
                         EIGCAL_EFORMAT);
    }
    for (i = 0; i < 3; i++) tu_table_free(&bt[i]);
    free(pack);
    free(frame);
    free(o1);
    free(o2);
}

/* A rendered straight edge comes out straight in rectified views (image-level check). */
static void test_remap_rendered_edge_straight(void **state)
{
    struct eigcal_model m;
    struct eigcal_view_bounds b;
    struct eigcal_view v;
    uint8_t *img = malloc(SW * SH), *out = malloc(400 * 400);
    int x, y, d, k;
    double worst = 0.0;
    (void)state;
    assert_true(img && out);
    lens190(&m, &b);
    for (d = EIGCAL_DIR_FRONT; d <= EIGCAL_DIR_RIGHT; d++)
        for (k = 0; k < 2; k++) {
            /* the scene: two half-spaces split by a plane through the camera centre, whose
             * image in any perspective view is a straight line; the fisheye frame is
             * rendered from each pixel's ray with a smooth 0..255 step across the plane */
            struct eigcal_image8 src = { SW, SH, 1, SW, img }, dst = { 400, 400, 1, 400, out };
            double n[3], axis[3], nn, px[400], py[400], e;
            int cnt = 0, i;
            assert_int_equal(eigcal_view_init_perspective(&v, 400, 400, 90.0), EIGCAL_OK);
            assert_int_equal(eigcal_view_set_direction(&v, d), EIGCAL_OK);
            assert_int_equal(eigcal_view_ray(&v, v.cx, v.cy, axis), EIGCAL_OK);
            /* a plane containing the view axis, tilted 20 or 35 degrees from vertical */
            {
                double up[3] = { 0, -1, 0 }, side[3], t = (k ? 35.0 : 20.0) * EIGCAL_PI / 180.0, dir[3];
                side[0] = up[1] * axis[2] - up[2] * axis[1];
                side[1] = up[2] * axis[0] - up[0] * axis[2];
                side[2] = up[0] * axis[1] - up[1] * axis[0];
                for (i = 0; i < 3; i++) dir[i] = cos(t) * up[i] + sin(t) * side[i];
                n[0] = dir[1] * axis[2] - dir[2] * axis[1];
                n[1] = dir[2] * axis[0] - dir[0] * axis[2];
                n[2] = dir[0] * axis[1] - dir[1] * axis[0];
                nn = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
                for (i = 0; i < 3; i++) n[i] /= nn;
            }
            for (y = 0; y < SH; y++)
                for (x = 0; x < SW; x++) {
                    double ray[3], s;
                    if (eigcal_model_ray(&m, x, y, ray, NULL) != EIGCAL_OK) {
                        img[y * SW + x] = 0;
                        continue;
                    }
                    s = (n[0] * ray[0] + n[1] * ray[1] + n[2] * ray[2]) / 0.01;
                    img[y * SW + x] = (uint8_t)floor(127.5 + 127.5 * tanh(s) + 0.5);
                }
            assert_int_equal(eigcal_remap_exact_u8(&m, &v, &b, &src, &dst, 0), EIGCAL_OK);
            /* the 127.5 crossing along each row, to subpixel by linear interpolation */
            for (y = 20; y < 380; y++)
                for (x = 20; x < 379; x++) {
                    double a = out[y * 400 + x] - 127.5, c = out[y * 400 + x + 1] - 127.5;
                    double sx, sy;
                    if ((a < 0) == (c < 0)) continue;
                    /* only where both samples come from inside the image */
                    if (eigcal_view_source(&m, &v, &b, x, y, &sx, &sy) != EIGCAL_OK
                        || eigcal_view_source(&m, &v, &b, x + 1, y, &sx, &sy) != EIGCAL_OK)
                        continue;
                    {
                        px[cnt] = x + a / (a - c);
                        py[cnt] = y;
                        cnt++;
                        break;
                    }
                }
            assert_true(cnt > 300);
            e = tu_tls_max_offset(px, py, cnt);
            if (e > worst) worst = e;
        }
    printf("rendered straight edge in rectified views: max deviation %.4f px\n", worst);
    assert_true(worst < 0.05);
    free(img);
    free(out);
}

/* The tools' view requests: names, rotation, defaults and refusals (host/io/lut_io.h). */
static void test_remap_view_request_build(void **state)
{
    struct eigcal_view_request r;
    struct eigcal_named_view out[EIGCAL_LUT_MAX_VIEWS];
    char err[256];
    (void)state;
    memset(&r, 0, sizeof r);
    r.kind = EIGCAL_VIEW_PERSPECTIVE;
    assert_int_equal(eigcal_view_request_build(&r, 640, 480, out, EIGCAL_LUT_MAX_VIEWS, err,
                                               sizeof err), 1);
    assert_string_equal(out[0].name, "front");
    assert_true(out[0].view.width == 640 && fabs(out[0].view.focal - eigcal_view_focal_for_fov(
                    EIGCAL_VIEW_PERSPECTIVE, 640, EIGCAL_LUT_DEFAULT_FOV)) < 1e-12);
    r.names = "left,up,down";
    r.width = 320;
    r.height = 200;
    assert_int_equal(eigcal_view_request_build(&r, 640, 480, out, EIGCAL_LUT_MAX_VIEWS, err,
                                               sizeof err), 3);
    assert_string_equal(out[2].name, "down");
    assert_true(out[1].view.height == 200 && fabs(out[1].view.R[5] + 1.0) < 1e-12);
    r.names = "left,sideways";
    assert_int_equal(eigcal_view_request_build(&r, 640, 480, out, EIGCAL_LUT_MAX_VIEWS, err,
                                               sizeof err), -EINVAL);
    assert_non_null(strstr(err, "sideways"));
    r.names = "left,left";
    assert_int_equal(eigcal_view_request_build(&r, 640, 480, out, 4, err, sizeof err), -EINVAL);
    r.names = "left,";
    assert_int_equal(eigcal_view_request_build(&r, 640, 480, out, 4, err, sizeof err), -EINVAL);
    r.names = "front,left";
    assert_int_equal(eigcal_view_request_build(&r, 640, 480, out, 1, err, sizeof err), -EINVAL);
    r.names = NULL;
    r.has_rotation = 1;
    r.yaw = 90.0;
    r.kind = EIGCAL_VIEW_CYLINDRICAL;
    assert_int_equal(eigcal_view_request_build(&r, 640, 480, out, 4, err, sizeof err), 1);
    assert_string_equal(out[0].name, "rotated");
    assert_true(fabs(out[0].view.focal - 320.0 / (EIGCAL_LUT_DEFAULT_PANO_FOV * EIGCAL_PI / 180.0))
                < 1e-9);
    r.kind = EIGCAL_VIEW_PERSPECTIVE;
    r.fov_deg = 200.0;
    assert_int_equal(eigcal_view_request_build(&r, 640, 480, out, 4, err, sizeof err), -EINVAL);
    assert_true(eigcal_lut_is_identifier("cam_0") && !eigcal_lut_is_identifier("0cam")
                && !eigcal_lut_is_identifier("a-b"));
}

/* A pack of one view (name, v, table t; error fields zero) written to a fresh file made from
 * the mkstemp template path; lv keeps the view record. */
static void write_pack1(char *path, const struct eigcal_lut_info *info, struct eigcal_lut_view *lv,
                        const char *name, const struct eigcal_view *v,
                        const struct eigcal_remap_table *t)
{
    char err[256];
    int fd;
    lv->name = name;
    lv->view = v;
    lv->table = t;
    lv->error.max_px = lv->error.rms_px = 0.0;
    lv->error.count = 0;
    fd = mkstemp(path);
    assert_true(fd >= 0);
    close(fd);
    assert_int_equal(eigcal_lut_write_binary(path, info, lv, NULL, 1, err, sizeof err), 0);
}

/* The binary pack's file header carries the documented magic, version and sizes. */
static void test_remap_pack_header_fields(void **state)
{
    struct eigcal_model m;
    struct eigcal_view_bounds b;
    struct eigcal_view v;
    struct tu_table bt;
    struct eigcal_lut_view lv;
    struct eigcal_lut_info info = { "c.json", 42u, SW, SH, "p", "eigcal-lut c.json" };
    char path[] = "/tmp/eigcal-test-pack-XXXXXX", hpath[64], err[256];
    unsigned char head[EIGCAL_LUT_HEADER_BYTES];
    FILE *f;
    (void)state;
    lens190(&m, &b);
    assert_int_equal(eigcal_view_init_perspective(&v, 64, 40, 90.0), EIGCAL_OK);
    tu_table_build(&bt, EIGCAL_REMAP_MESH, 3, &m, &v, &b);
    write_pack1(path, &info, &lv, "front", &v, &bt.t);
    f = fopen(path, "rb");
    assert_non_null(f);
    assert_int_equal(fread(head, 1, sizeof head, f), sizeof head);
    fclose(f);
    remove(path);
    assert_memory_equal(head, EIGCAL_LUT_MAGIC, 8);
    assert_int_equal(head[8], EIGCAL_LUT_VERSION);
    assert_int_equal(head[12], 1);
    assert_int_equal(head[16], 42);
    assert_int_equal(head[32], EIGCAL_LUT_HEADER_BYTES);
    assert_int_equal(head[36] | head[37] << 8, EIGCAL_LUT_RECORD_BYTES);
    /* a bad view name is refused and nothing is written */
    snprintf(hpath, sizeof hpath, "%s.h", path);
    lv.name = "no good";
    assert_int_equal(eigcal_lut_write_header(hpath, &info, &lv, NULL, 1, err, sizeof err), -EINVAL);
    assert_non_null(strstr(err, "identifier"));
    assert_int_equal(access(hpath, F_OK), -1);
    assert_true(EIGCAL_LUT_NAME_LEN == EIGCAL_PACK_NAME_LEN);
    tu_table_free(&bt);
}

/* eigcal-rectify's renderer and the integer runtime agree within 1 level on smooth images. */
static void test_remap_exact_vs_runtime_within_1(void **state)
{
    struct eigcal_model m;
    struct eigcal_view_bounds b;
    struct eigcal_view v;
    uint8_t *smooth = malloc(SW * SH), *tex = make_frame(SW, SH, 1);
    uint8_t *o1 = malloc(640 * 400), *o2 = malloc(640 * 400);
    int x, y, fi, k;
    (void)state;
    assert_true(smooth && o1 && o2);
    for (y = 0; y < SH; y++)
        for (x = 0; x < SW; x++)
            smooth[y * SW + x] = (uint8_t)(128.0 + 100.0 * sin(0.01 * x) * cos(0.013 * y));
    lens190(&m, &b);
    assert_int_equal(eigcal_view_init_perspective(&v, 640, 400, 110.0), EIGCAL_OK);
    for (k = 0; k < 2; k++) {
        uint8_t *img = k == 0 ? smooth : tex;
        struct eigcal_image8 src = { SW, SH, 1, SW, img };
        struct eigcal_image8 d1 = { 640, 400, 1, 640, o1 }, d2 = { 640, 400, 1, 640, o2 };
        assert_int_equal(eigcal_remap_exact_u8(&m, &v, &b, &src, &d1, 0), EIGCAL_OK);
        for (fi = EIGCAL_REMAP_OPENCV; fi <= EIGCAL_REMAP_MESH_CUBIC; fi++) {
            struct tu_table bt;
            int worst = 0;
            long diff = 0;
            if (fi == EIGCAL_REMAP_TI_LDC || fi == EIGCAL_REMAP_DW100) continue;
            tu_table_build(&bt, fi, 4, &m, &v, &b);
            assert_int_equal(eigcal_remap_u8(&bt.t, &src, &d2, 0, 0, EIGCAL_PLANE_FULL, 0),
                             EIGCAL_OK);
            for (x = 0; x < 640 * 400; x++) {
                int d = abs((int)o1[x] - (int)o2[x]);
                if (d > worst) worst = d;
                if (d) diff++;
            }
            printf("%s image, %s runtime vs exact renderer: max %d levels, %ld px differ\n",
                   k == 0 ? "smooth" : "textured", eigcal_remap_format_name(fi), worst, diff);
            /* the bilinear mesh's 0.01-0.07 px move sharp edges by a few levels */
            if (k == 0 || fi != EIGCAL_REMAP_MESH) assert_true(worst <= 1);
            else assert_true(worst <= 8);
            tu_table_free(&bt);
        }
    }
    {
        struct eigcal_remap_table t;
        struct eigcal_image8 src = { SW, SH, 1, SW, smooth }, d1 = { 640, 400, 1, 640, o1 };
        float dummy[2];
        assert_int_equal(eigcal_remap_layout(&t, EIGCAL_REMAP_FLOAT, 1, 1, 0), EIGCAL_OK);
        t.map = dummy;
        assert_int_equal(eigcal_remap_u8(&t, &src, &d1, 0, 0, EIGCAL_PLANE_FULL, 0),
                         EIGCAL_EFORMAT);
    }
    free(smooth);
    free(tex);
    free(o1);
    free(o2);
}

/* ---- damaged and hostile packs: the reader refuses what the runtime cannot run ---- */

#define PW 80 /* a small lens, quick to build: an 80x50 sensor */
#define PH 50
#define NODE_MAX (16384 * 256) /* the Q.8 node range of MESH (docs/remap-formats.md) */

static void small_lens(struct eigcal_model *m, struct eigcal_view_bounds *b)
{
    stereo_lens(m, b, PW, PH, 40.16, 24.81, 21.0, -0.012, 0.0021);
}

/* A pack of one 150-degree 64x48 view of the small lens (it sees past the sensor's edge)
 * in the format, with a bit mask (masking 0), spans (1) or neither (2); *size its bytes.
 * The buffer is malloc'ed (aligned for the reader). */
static uint8_t *small_pack(int format, int masking, size_t *size)
{
    struct eigcal_model m;
    struct eigcal_view_bounds b;
    struct eigcal_view v;
    struct tu_table bt;
    struct eigcal_lut_view lv;
    struct eigcal_lut_info info = { "s.json", 7u, PW, PH, "s", NULL };
    char path[] = "/tmp/eigcal-test-pack-XXXXXX";
    uint16_t spans[2 * EIGCAL_MAX_SPAN_RUNS * 48];
    uint8_t *pack;
    int k;
    small_lens(&m, &b);
    assert_int_equal(eigcal_view_init_perspective(&v, 64, 48, 150.0), EIGCAL_OK);
    tu_table_build(&bt, format, 3, &m, &v, &b);
    if (masking == 1) {
        for (k = 1; k <= EIGCAL_MAX_SPAN_RUNS; k++)
            if (eigcal_remap_build_spans(&bt.t, k, spans) == EIGCAL_OK) break;
        assert_true(k <= EIGCAL_MAX_SPAN_RUNS);
        bt.t.mask = NULL;
    } else if (masking == 2) {
        bt.t.mask = NULL;
    }
    write_pack1(path, &info, &lv, "v", &v, &bt.t);
    pack = (uint8_t *)tu_slurp(path, size);
    remove(path);
    tu_table_free(&bt);
    return pack;
}

static void put32(uint8_t *b, uint32_t v)
{
    b[0] = (uint8_t)v;
    b[1] = (uint8_t)(v >> 8);
    b[2] = (uint8_t)(v >> 16);
    b[3] = (uint8_t)(v >> 24);
}

static void put64(uint8_t *b, uint64_t v)
{
    put32(b, (uint32_t)v);
    put32(b + 4, (uint32_t)(v >> 32));
}

static uint64_t get64(const uint8_t *b)
{
    uint64_t v = 0;
    int i;
    for (i = 7; i >= 0; i--) v = v << 8 | b[i];
    return v;
}

/* The reader's verdict on a copy of pack with the 4 (or 8) bytes at off replaced. */
static int pack_with(const uint8_t *pack, size_t size, size_t off, uint64_t value, int wide)
{
    struct eigcal_remap_table t;
    uint8_t *c = malloc(size);
    int rc;
    assert_non_null(c);
    memcpy(c, pack, size);
    if (wide) put64(c + off, value);
    else put32(c + off, (uint32_t)value);
    rc = eigcal_remap_pack_view(c, size, 0, &t, NULL, NULL, NULL);
    free(c);
    return rc;
}

/* Damaged structure (counts, sizes, offsets, truncation) of every format: EIGCAL_EFORMAT,
 * and a damaged view: EIGCAL_EINVAL; the undamaged pack reads. */
static void test_remap_pack_refuses_damaged_structure(void **state)
{
    int format, masking;
    (void)state;
    for (format = 0; format < EIGCAL_REMAP_FORMAT_COUNT; format++)
        for (masking = 0; masking < 3; masking++) {
            const size_t R = PACK_HEADER_BYTES;
            struct eigcal_remap_table t;
            size_t size, len, end;
            uint8_t *pack = small_pack(format, masking, &size);
            const uint64_t off_map = get64(pack + R + PACK_R_OFF_MAP);
            const uint64_t sizes[4] = { get64(pack + R + PACK_R_MAP_BYTES) & 0xffffffffu,
                                        get64(pack + R + PACK_R_FRAC_BYTES) & 0xffffffffu,
                                        get64(pack + R + PACK_R_MASK_BYTES) & 0xffffffffu,
                                        get64(pack + R + PACK_R_SPANS_BYTES) & 0xffffffffu };
            uint64_t tail = 0;
            int k;
            assert_int_equal(eigcal_remap_pack_view(pack, size, 0, &t, NULL, NULL, NULL),
                             EIGCAL_OK);
            /* counts */
            assert_int_equal(pack_with(pack, size, PACK_H_NVIEWS, 0xffffffffu, 0), EIGCAL_EFORMAT);
            assert_int_equal(pack_with(pack, size, PACK_H_NVIEWS, 0, 0), EIGCAL_EFORMAT);
            assert_int_equal(pack_with(pack, size, PACK_H_NVIEWS, 2, 0), EIGCAL_EFORMAT);
            assert_int_equal(pack_with(pack, size, R + PACK_R_SPAN_RUNS, 9, 0), EIGCAL_EFORMAT);
            /* sizes */
            assert_int_equal(pack_with(pack, size, PACK_H_SRC_WIDTH, 0, 0), EIGCAL_EFORMAT);
            assert_int_equal(pack_with(pack, size, PACK_H_SRC_HEIGHT, 40000, 0), EIGCAL_EFORMAT);
            assert_int_equal(pack_with(pack, size, PACK_H_SRC_WIDTH, 0x80000000u, 0),
                             EIGCAL_EFORMAT);
            assert_int_equal(pack_with(pack, size, R + PACK_R_WIDTH, 1000, 0), EIGCAL_EFORMAT);
            assert_int_equal(pack_with(pack, size, R + PACK_R_HEIGHT, 0, 0), EIGCAL_EFORMAT);
            assert_int_equal(pack_with(pack, size, R + PACK_R_COLS, 0x7fffffffu, 0),
                             EIGCAL_EFORMAT);
            assert_int_equal(pack_with(pack, size, R + PACK_R_MAP_BYTES, 0xfffffff0u, 0),
                             EIGCAL_EFORMAT);
            assert_int_equal(pack_with(pack, size, R + PACK_R_MASK_BYTES, 1, 0), EIGCAL_EFORMAT);
            assert_int_equal(pack_with(pack, size, R + PACK_R_SPANS_BYTES, 0x7ffffff0u, 0),
                             EIGCAL_EFORMAT);
            /* offsets: past the end, wrapping, misaligned, into the records, absent tables */
            assert_int_equal(pack_with(pack, size, R + PACK_R_OFF_MAP, size, 1), EIGCAL_EFORMAT);
            assert_int_equal(pack_with(pack, size, R + PACK_R_OFF_MAP, ~(uint64_t)7, 1),
                             EIGCAL_EFORMAT);
            assert_int_equal(pack_with(pack, size, R + PACK_R_OFF_MAP, off_map + 2, 1),
                             EIGCAL_EFORMAT);
            assert_int_equal(pack_with(pack, size, R + PACK_R_OFF_MAP, 0, 1), EIGCAL_EFORMAT);
            assert_int_equal(pack_with(pack, size, R + PACK_R_OFF_MASK, masking ? 16 : size, 1),
                             EIGCAL_EFORMAT);
            assert_int_equal(pack_with(pack, size, R + PACK_R_OFF_SPANS,
                                       masking == 1 ? (uint64_t)size - 4 : off_map, 1),
                             EIGCAL_EFORMAT);
            if (format != EIGCAL_REMAP_OPENCV)
                assert_int_equal(pack_with(pack, size, R + PACK_R_OFF_FRAC, off_map, 1),
                                 EIGCAL_EFORMAT);
            /* the view */
            assert_int_equal(pack_with(pack, size, R + PACK_R_VIEW_KIND, 3, 0), EIGCAL_EINVAL);
            assert_int_equal(pack_with(pack, size, R + PACK_R_FOCAL, 0x7ff8000000000000ULL, 1),
                             EIGCAL_EINVAL);
            assert_int_equal(pack_with(pack, size, R + PACK_R_ROT + 32, 0x7ff0000000000000ULL, 1),
                             EIGCAL_EINVAL);
            /* every truncation through the records, and of the tables by 1 to 16 bytes */
            for (len = 0; len < R + PACK_RECORD_BYTES + 16 && len < size; len++)
                assert_int_not_equal(eigcal_remap_pack_view(pack, len, 0, &t, NULL, NULL, NULL),
                                     EIGCAL_OK);
            for (k = 0; k < 4; k++) /* the end of the last table (padding follows it) */
                if (get64(pack + R + PACK_R_OFF_MAP + 8 * k)
                    && get64(pack + R + PACK_R_OFF_MAP + 8 * k) + sizes[k] > tail)
                    tail = get64(pack + R + PACK_R_OFF_MAP + 8 * k) + sizes[k];
            assert_true(tail > R + PACK_RECORD_BYTES && tail <= size);
            for (end = 1; end <= 16; end++)
                assert_int_equal(eigcal_remap_pack_view(pack, (size_t)tail - end, 0, &t, NULL,
                                                        NULL, NULL), EIGCAL_EFORMAT);
            free(pack);
        }
}

/* Values no builder writes: MESH and MESH_CUBIC nodes beyond +-16384 px (among them the
 * wrapped values that once read megabytes past the source), OPENCV fractions of 1024 and
 * more, non-finite FLOAT values, disordered spans: EIGCAL_EINVAL; the limits themselves read. */
static void test_remap_pack_refuses_bad_values(void **state)
{
    static const int meshes[2] = { EIGCAL_REMAP_MESH, EIGCAL_REMAP_MESH_CUBIC };
    const size_t R = PACK_HEADER_BYTES;
    size_t size, om, of, os;
    uint8_t *pack;
    int k;
    (void)state;
    for (k = 0; k < 2; k++) {
        const size_t node = 8 * 7 + 4; /* y of node 7 of row 0 */
        pack = small_pack(meshes[k], 0, &size);
        om = (size_t)get64(pack + R + PACK_R_OFF_MAP);
        assert_int_equal(pack_with(pack, size, om, 0x7fffff00u, 0), EIGCAL_EINVAL);
        assert_int_equal(pack_with(pack, size, om + node, 0x80000100u, 0), EIGCAL_EINVAL);
        assert_int_equal(pack_with(pack, size, om + node, NODE_MAX + 1, 0), EIGCAL_EINVAL);
        assert_int_equal(pack_with(pack, size, om + node, (uint32_t)-(NODE_MAX + 1), 0),
                         EIGCAL_EINVAL);
        assert_int_equal(pack_with(pack, size, om + (EIGCAL_MESH_NODES(64, 48, 3) - 1) * 8,
                                   0x40000000u, 0), EIGCAL_EINVAL); /* the last node */
        assert_int_equal(pack_with(pack, size, om + node, NODE_MAX, 0), EIGCAL_OK);
        assert_int_equal(pack_with(pack, size, om + node, (uint32_t)-NODE_MAX, 0), EIGCAL_OK);
        free(pack);
    }
    pack = small_pack(EIGCAL_REMAP_OPENCV, 0, &size);
    of = (size_t)get64(pack + R + PACK_R_OFF_FRAC);
    assert_int_equal(pack_with(pack, size, of + 100, 1024u | (1023u << 16), 0), EIGCAL_EINVAL);
    assert_int_equal(pack_with(pack, size, of + 100, 1023u | (0x8000u << 16), 0), EIGCAL_EINVAL);
    assert_int_equal(pack_with(pack, size, of + 100, 1023u | (1023u << 16), 0), EIGCAL_OK);
    free(pack);
    pack = small_pack(EIGCAL_REMAP_FLOAT, 0, &size);
    om = (size_t)get64(pack + R + PACK_R_OFF_MAP);
    assert_int_equal(pack_with(pack, size, om + 40, 0x7fc00000u, 0), EIGCAL_EINVAL); /* NaN */
    assert_int_equal(pack_with(pack, size, om + 44, 0xff800000u, 0), EIGCAL_EINVAL); /* -inf */
    assert_int_equal(pack_with(pack, size, om + 44, 0x7f7fffffu, 0), EIGCAL_OK);     /* FLT_MAX */
    free(pack);
    pack = small_pack(EIGCAL_REMAP_MESH, 1, &size);
    os = (size_t)get64(pack + R + PACK_R_OFF_SPANS);
    k = (int)(get64(pack + R + PACK_R_SPAN_RUNS) & 0xffffffffu);
    /* row 20: one run (the view sees the middle of the sensor there) */
    assert_int_equal(pack_with(pack, size, os + (size_t)(4 * k * 20), 5u | 65u << 16, 0),
                     EIGCAL_EINVAL); /* past the width */
    assert_int_equal(pack_with(pack, size, os + (size_t)(4 * k * 20), 9u | 9u << 16, 0),
                     EIGCAL_EINVAL); /* empty */
    assert_int_equal(pack_with(pack, size, os + (size_t)(4 * k * 20), 9u | 4u << 16, 0),
                     EIGCAL_EINVAL); /* reversed */
    assert_int_equal(pack_with(pack, size, os + (size_t)(4 * k * 20), 0u | 64u << 16, 0),
                     EIGCAL_OK);     /* the whole row */
    if (k >= 2) {
        uint8_t *c = malloc(size);
        struct eigcal_remap_table t;
        assert_non_null(c);
        memcpy(c, pack, size);
        put32(c + os + (size_t)(4 * k * 20), 0);           /* (0, 0), then a used run */
        put32(c + os + (size_t)(4 * k * 20) + 4, 3u | 8u << 16);
        assert_int_equal(eigcal_remap_pack_view(c, size, 0, &t, NULL, NULL, NULL), EIGCAL_EINVAL);
        put32(c + os + (size_t)(4 * k * 20), 2u | 6u << 16); /* overlapping runs */
        assert_int_equal(eigcal_remap_pack_view(c, size, 0, &t, NULL, NULL, NULL), EIGCAL_EINVAL);
        put32(c + os + (size_t)(4 * k * 20), 0u | 3u << 16); /* touching: accepted */
        assert_int_equal(eigcal_remap_pack_view(c, size, 0, &t, NULL, NULL, NULL), EIGCAL_OK);
        free(c);
    }
    free(pack);
}

/* A random value in [lo, hi] (hi - lo < 2^32). */
static int64_t rand_in(struct tu_xoshiro *g, int64_t lo, int64_t hi)
{
    return lo + (int64_t)(tu_xoshiro_next(g) % (uint64_t)(hi - lo + 1));
}

/* A Q.8 source coordinate along an axis of n pixels that the runtime's border tests must
 * get right: on, just inside or just outside the first and last pixel, anywhere near the
 * sensor, or at the limits of the node range. */
static int64_t hostile_q8(struct tu_xoshiro *g, int n)
{
    const int64_t last = (int64_t)(n - 1) * 256;
    switch (tu_xoshiro_next(g) % 8) {
    case 0: return rand_in(g, -2, 2);
    case 1: return last + rand_in(g, -2, 2);
    case 2: return last - 256 + rand_in(g, -2, 2);
    case 3: return rand_in(g, 0, 1) ? NODE_MAX : -NODE_MAX;
    default: return rand_in(g, -3 * 256, last + 3 * 256);
    }
}

/* Overwrite the map (and frac) of a one-view pack with hostile values the reader must
 * accept: every element in range for its format, most near the source border. */
static void fill_hostile(uint8_t *pack, struct tu_xoshiro *g)
{
    const size_t R = PACK_HEADER_BYTES;
    const uint32_t format = (uint32_t)get64(pack + R + PACK_R_FORMAT);
    const uint32_t cols = (uint32_t)get64(pack + R + PACK_R_COLS);
    const uint32_t rows = (uint32_t)get64(pack + R + PACK_R_ROWS);
    const uint32_t stride = (uint32_t)get64(pack + R + PACK_R_STRIDE);
    const uint32_t w = (uint32_t)get64(pack + R + PACK_R_WIDTH);
    const uint32_t h = (uint32_t)get64(pack + R + PACK_R_HEIGHT);
    const uint32_t m = (uint32_t)get64(pack + R + PACK_R_MESH_LOG2);
    uint8_t *map = pack + get64(pack + R + PACK_R_OFF_MAP);
    uint32_t i, j;
    for (j = 0; j < rows; j++)
        for (i = 0; i < cols; i++) {
            const int64_t qx = hostile_q8(g, PW), qy = hostile_q8(g, PH);
            uint8_t *row = map + (size_t)j * stride;
            if (format == EIGCAL_REMAP_MESH || format == EIGCAL_REMAP_MESH_CUBIC) {
                put32(row + 8 * i, (uint32_t)qx);
                put32(row + 8 * i + 4, (uint32_t)qy);
            } else if (format == EIGCAL_REMAP_TI_LDC) {
                int64_t dx = qx / 32 - (int64_t)(i << m) * 8, dy = qy / 32 - (int64_t)(j << m) * 8;
                if (tu_xoshiro_next(g) % 16 == 0) dx = rand_in(g, 0, 1) ? 32767 : -32768;
                dx = dx < -32768 ? -32768 : dx > 32767 ? 32767 : dx;
                dy = dy < -32768 ? -32768 : dy > 32767 ? 32767 : dy;
                put32(row + 4 * i, (uint32_t)(uint16_t)dx | (uint32_t)(uint16_t)dy << 16);
            } else if (format == EIGCAL_REMAP_DW100) {
                int64_t ux = qx / 16, uy = qy / 16;
                ux = ux < 0 ? 0 : ux > 65535 ? 65535 : ux;
                uy = uy < 0 ? 0 : uy > 65535 ? 65535 : uy;
                if (tu_xoshiro_next(g) % 16 == 0) ux = 65535;
                put32(row + 4 * i, (uint32_t)ux | (uint32_t)uy << 16);
            }
        }
    if (format == EIGCAL_REMAP_OPENCV) {
        uint8_t *frac = pack + get64(pack + R + PACK_R_OFF_FRAC);
        size_t k;
        for (k = 0; k < (size_t)w * h; k++) {
            const int64_t qx = hostile_q8(g, PW) / 8, qy = hostile_q8(g, PH) / 8;
            int64_t ix = qx >= 0 ? qx / 32 : -((-qx + 31) / 32);
            int64_t iy = qy >= 0 ? qy / 32 : -((-qy + 31) / 32);
            const uint32_t f = (uint32_t)(qx - ix * 32) | (uint32_t)(qy - iy * 32) << 5;
            if (tu_xoshiro_next(g) % 16 == 0) ix = rand_in(g, 0, 1) ? 32767 : -32768;
            ix = ix < -32768 ? -32768 : ix > 32767 ? 32767 : ix;
            iy = iy < -32768 ? -32768 : iy > 32767 ? 32767 : iy;
            put32(map + 4 * k, (uint32_t)(uint16_t)ix | (uint32_t)(uint16_t)iy << 16);
            frac[2 * k] = (uint8_t)f;
            frac[2 * k + 1] = (uint8_t)(f >> 8);
        }
    }
}

/* The runtime on hostile tables the reader accepts (nodes on, beside and far past the
 * source border, at the limits of every encoding): every output pixel of the full plane,
 * for one and two channels, is the fill or the bilinear sample at eigcal_remap_lookup's
 * point, and the chroma planes run; the source is allocated to the byte, so a read past
 * it shows under ASan (build this suite with -fsanitize=address,undefined). */
static void test_remap_pack_hostile_values_remap_inside(void **state)
{
    static const int formats[5] = { EIGCAL_REMAP_OPENCV, EIGCAL_REMAP_MESH,
                                    EIGCAL_REMAP_MESH_CUBIC, EIGCAL_REMAP_TI_LDC,
                                    EIGCAL_REMAP_DW100 };
    struct tu_xoshiro g;
    int f, masking, rep, ch, plane;
    (void)state;
    tu_xoshiro_seed(&g, 909);
    for (f = 0; f < 5; f++)
        for (masking = 0; masking < 3; masking++)
            for (rep = 0; rep < 4; rep++) {
                struct eigcal_remap_table t;
                size_t size;
                uint8_t *pack = small_pack(formats[f], masking, &size);
                fill_hostile(pack, &g);
                assert_int_equal(eigcal_remap_pack_view(pack, size, 0, &t, NULL, NULL, NULL),
                                 EIGCAL_OK);
                for (ch = 1; ch <= 2; ch++) {
                    uint8_t *pix = make_frame(PW, PH, ch);
                    uint8_t *out = malloc((size_t)64 * 48 * (size_t)ch);
                    struct eigcal_image8 src = { PW, PH, ch, PW * ch, pix };
                    struct eigcal_image8 dst = { 64, 48, ch, 64 * ch, out };
                    int x, y, c;
                    assert_non_null(out);
                    assert_int_equal(eigcal_remap_u8(&t, &src, &dst, 0, 0, EIGCAL_PLANE_FULL, 3),
                                     EIGCAL_OK);
                    for (y = 0; y < 48; y++)
                        for (x = 0; x < 64; x++) {
                            double sx, sy;
                            int valid;
                            int32_t qx, qy;
                            assert_int_equal(eigcal_remap_lookup(&t, x, y, &sx, &sy, &valid),
                                             EIGCAL_OK);
                            qx = (int32_t)(sx * 256.0);
                            qy = (int32_t)(sy * 256.0);
                            for (c = 0; c < ch; c++) {
                                unsigned want = 3;
                                if (valid && qx >= 0 && qy >= 0 && qx <= (PW - 1) * 256
                                    && qy <= (PH - 1) * 256) {
                                    const int ix = qx >> 8, iy = qy >> 8;
                                    const int ix1 = ix + 1 < PW ? ix + 1 : ix;
                                    const int iy1 = iy + 1 < PH ? iy + 1 : iy;
                                    const unsigned fx = (unsigned)qx & 255u;
                                    const unsigned fy = (unsigned)qy & 255u;
                                    const uint8_t *r0 = pix + (size_t)iy * PW * ch;
                                    const uint8_t *r1 = pix + (size_t)iy1 * PW * ch;
                                    want = ((256u - fx) * (256u - fy) * r0[ix * ch + c]
                                            + fx * (256u - fy) * r0[ix1 * ch + c]
                                            + (256u - fx) * fy * r1[ix * ch + c]
                                            + fx * fy * r1[ix1 * ch + c] + 32768u) >> 16;
                                }
                                assert_int_equal(out[(size_t)(y * 64 + x) * ch + c], want);
                            }
                        }
                    for (plane = EIGCAL_PLANE_422; plane <= EIGCAL_PLANE_420; plane++) {
                        struct eigcal_image8 cd = { 32, plane == EIGCAL_PLANE_420 ? 24 : 48, ch,
                                                    32 * ch, out };
                        assert_int_equal(eigcal_remap_u8(&t, &src, &cd, 0, 0, plane, 3),
                                         EIGCAL_OK);
                    }
                    free(out);
                    free(pix);
                }
                free(pack);
            }
}

/* The fuzzer's findings (tests/fuzz/corpus/fuzz_pack: MESH_CUBIC packs with nodes wrapped past
 * 2^31, which once read past the source) are refused as damaged values. */
static void test_remap_pack_corpus_refused(void **state)
{
    static const char *const files[2] = { "tests/fuzz/corpus/fuzz_pack/segv-mesh-cubic-wrapped-nodes",
                                          "tests/fuzz/corpus/fuzz_pack/ubsan-mesh-cubic-overflow" };
    int i;
    (void)state;
    for (i = 0; i < 2; i++) {
        struct eigcal_remap_table t;
        size_t size;
        uint8_t *pack = (uint8_t *)tu_slurp(files[i], &size);
        int n = 0;
        assert_int_equal(eigcal_remap_pack_view(pack, size, 0, &t, NULL, NULL, &n), EIGCAL_EINVAL);
        assert_int_equal(n, 1);
        free(pack);
    }
}

int main(int argc, char **argv)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_remap_layout_sizes_per_format),
        cmocka_unit_test(test_remap_float_exact),
        cmocka_unit_test(test_remap_opencv_decodes_within_1_32),
        cmocka_unit_test(test_remap_mesh_error_m4_1280x800),
        cmocka_unit_test(test_remap_mesh_cubic_error),
        cmocka_unit_test(test_remap_mesh_cubic_reproduces_quadratics),
        cmocka_unit_test(test_remap_hw_tables_decode_within_quantisation),
        cmocka_unit_test(test_remap_u8_matches_double_reference),
        cmocka_unit_test(test_remap_u8_tiles_bit_identical),
        cmocka_unit_test(test_remap_u8_fast_paths_match_general),
        cmocka_unit_test(test_remap_u8_identity_tables_reproduce_source),
        cmocka_unit_test(test_remap_u8_yuv_chroma_planes),
        cmocka_unit_test(test_remap_mask_marks_beyond_lens_limit),
        cmocka_unit_test(test_remap_spans_replace_mask),
        cmocka_unit_test(test_remap_pack_roundtrip),
        cmocka_unit_test(test_remap_view_request_build),
        cmocka_unit_test(test_remap_pack_header_fields),
        cmocka_unit_test(test_remap_rendered_edge_straight),
        cmocka_unit_test(test_remap_exact_vs_runtime_within_1),
        cmocka_unit_test(test_remap_pack_refuses_damaged_structure),
        cmocka_unit_test(test_remap_pack_refuses_bad_values),
        cmocka_unit_test(test_remap_pack_hostile_values_remap_inside),
        cmocka_unit_test(test_remap_pack_corpus_refused),
    };
#ifdef TEST_REMAP_FILTER
    /* a variant build of the runtime (Makefile: test_remap_portable) runs its own tests only */
    cmocka_set_test_filter(TEST_REMAP_FILTER);
#endif
    small_runtime = argc > 0 && strstr(argv[0], "test_remap_small") != NULL;
    return cmocka_run_group_tests(tests, NULL, NULL);
}
