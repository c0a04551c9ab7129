/* Tests of the capture modules without devices: V4L2 frame conversion (host/capture/v4l2cap.h),
 * the patterns and their checks (host/synth/pattern.h), framebuffer pixel packing and drawing
 * (host/capture/fbdisplay.h). The devices themselves are faked in tests/e2e/capture.sh. */
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <setjmp.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>

#include <jpeglib.h>
#include <linux/videodev2.h>

#include "host/capture/backends.h"
#include "host/capture/drmdisplay.h"
#include "host/capture/fbdisplay.h"
#include "host/synth/pattern.h"
#include "host/io/png_io.h"
#include "host/io/session.h"
#include "host/capture/v4l2cap.h"

/* Convert one plane of w x h with the given bytes per line. */
static int convert1(uint32_t fcc, int w, int h, const unsigned char *buf, uint32_t bpl,
                    size_t used, struct eigcal_img8 *out)
{
    const unsigned char *planes[1];
    size_t u[1];
    uint32_t b[1];
    planes[0] = buf;
    u[0] = used;
    b[0] = bpl;
    return eigcal_v4l2cap_convert(fcc, w, h, 1, planes, b, u, out);
}

/* GREY rows are read bytesperline apart; the padding never reaches the image. */
static void test_convert_grey_honours_bytesperline(void **state)
{
    unsigned char buf[10 * 4];
    struct eigcal_img8 out;
    int x, y;
    (void)state;
    memset(buf, 0xEE, sizeof buf);
    for (y = 0; y < 4; y++)
        for (x = 0; x < 6; x++)
            buf[y * 10 + x] = (unsigned char)(10 * y + x);
    assert_int_equal(eigcal_img8_alloc(&out, 6, 4, 1), 0);
    assert_int_equal(convert1(V4L2_PIX_FMT_GREY, 6, 4, buf, 10, sizeof buf, &out), 0);
    for (y = 0; y < 4; y++)
        for (x = 0; x < 6; x++)
            assert_int_equal(out.data[(size_t)y * out.stride + (size_t)x], 10 * y + x);
    eigcal_img8_free(&out);
}

/* YUYV and UYVY give their Y samples, Y16 its high byte, NV12 its first plane. */
static void test_convert_packed_formats_pick_luma(void **state)
{
    unsigned char yuyv[2 * 8 * 2], uyvy[2 * 8 * 2], y16[2 * 8 * 2], nv12[8 * 2 * 3 / 2];
    struct eigcal_img8 out;
    int x, y;
    (void)state;
    for (y = 0; y < 2; y++)
        for (x = 0; x < 8; x++) {
            unsigned char v = (unsigned char)(30 * y + 7 * x + 1);
            yuyv[y * 16 + 2 * x] = v;
            yuyv[y * 16 + 2 * x + 1] = 128;
            uyvy[y * 16 + 2 * x] = 128;
            uyvy[y * 16 + 2 * x + 1] = v;
            y16[y * 16 + 2 * x] = 0x5A; /* low byte: dropped */
            y16[y * 16 + 2 * x + 1] = v;
            nv12[y * 8 + x] = v;
        }
    memset(nv12 + 16, 128, 8);
    assert_int_equal(eigcal_img8_alloc(&out, 8, 2, 1), 0);
    assert_int_equal(convert1(V4L2_PIX_FMT_YUYV, 8, 2, yuyv, 16, sizeof yuyv, &out), 0);
    assert_int_equal(out.data[out.stride + 3], 30 + 21 + 1);
    memset(out.data, 0, out.stride * 2);
    assert_int_equal(convert1(V4L2_PIX_FMT_UYVY, 8, 2, uyvy, 16, sizeof uyvy, &out), 0);
    assert_int_equal(out.data[out.stride + 3], 30 + 21 + 1);
    memset(out.data, 0, out.stride * 2);
    assert_int_equal(convert1(V4L2_PIX_FMT_Y16, 8, 2, y16, 16, sizeof y16, &out), 0);
    assert_int_equal(out.data[7], 7 * 7 + 1);
    memset(out.data, 0, out.stride * 2);
    assert_int_equal(convert1(V4L2_PIX_FMT_NV12, 8, 2, nv12, 8, sizeof nv12, &out), 0);
    assert_int_equal(out.data[out.stride + 7], 30 + 49 + 1);
    eigcal_img8_free(&out);
}

/* Bayer frames are binned 2x2 into a half-size grey image (8 and 10 bits). */
static void test_convert_bayer_bins_2x2(void **state)
{
    unsigned char b8[4 * 2] = {10, 20, 90, 90, 30, 40, 90, 90};
    unsigned char b10[8 * 2];
    struct eigcal_img8 out;
    int ow, oh, i;
    static const unsigned s10[8] = {1023, 1023, 0, 0, 1023, 1023, 0, 0};
    (void)state;
    assert_int_equal(eigcal_v4l2cap_supported(V4L2_PIX_FMT_SRGGB8, 4, 2, &ow, &oh), 1);
    assert_int_equal(ow, 2);
    assert_int_equal(oh, 1);
    assert_int_equal(eigcal_img8_alloc(&out, 2, 1, 1), 0);
    assert_int_equal(convert1(V4L2_PIX_FMT_SRGGB8, 4, 2, b8, 4, sizeof b8, &out), 0);
    assert_int_equal(out.data[0], 25);
    assert_int_equal(out.data[1], 90);
    for (i = 0; i < 8; i++) {
        /* Row 0 then row 1; the upper 6 bits carry junk that must be masked. */
        b10[2 * i] = (unsigned char)(s10[i] & 0xff);
        b10[2 * i + 1] = (unsigned char)((s10[i] >> 8) | 0xFC);
    }
    assert_int_equal(convert1(V4L2_PIX_FMT_SBGGR10, 4, 2, b10, 8, sizeof b10, &out), 0);
    assert_int_equal(out.data[0], 255);
    assert_int_equal(out.data[1], 0);
    eigcal_img8_free(&out);
}

/* A frame shorter than its rows need is damaged (-EIO); unknown formats are refused. */
static void test_convert_short_or_unknown_fails(void **state)
{
    unsigned char buf[64];
    struct eigcal_img8 out;
    (void)state;
    memset(buf, 0, sizeof buf);
    assert_int_equal(eigcal_img8_alloc(&out, 8, 8, 1), 0);
    assert_int_equal(convert1(V4L2_PIX_FMT_GREY, 8, 8, buf, 8, 63, &out), -EIO);
    assert_int_equal(convert1(V4L2_PIX_FMT_GREY, 8, 8, buf, 8, 64, &out), 0);
    assert_int_equal(convert1(V4L2_PIX_FMT_RGB24, 8, 8, buf, 8, 64, &out), -EINVAL);
    assert_int_equal(eigcal_v4l2cap_supported(V4L2_PIX_FMT_RGB24, 8, 8, NULL, NULL), 0);
    eigcal_img8_free(&out);
}

/* A grey JPEG made by libjpeg decodes to nearly the same picture; garbage is -EIO. */
static void test_convert_mjpeg_decodes(void **state)
{
    struct jpeg_compress_struct c;
    struct jpeg_error_mgr e;
    unsigned char *jpg = NULL, src[32 * 16], junk[100];
    unsigned long len = 0;
    struct eigcal_img8 out;
    int y, i, maxd = 0;
    (void)state;
    for (i = 0; i < 32 * 16; i++)
        src[i] = (unsigned char)((i % 32) < 16 ? 40 : 210);
    c.err = jpeg_std_error(&e);
    jpeg_create_compress(&c);
    jpeg_mem_dest(&c, &jpg, &len);
    c.image_width = 32;
    c.image_height = 16;
    c.input_components = 1;
    c.in_color_space = JCS_GRAYSCALE;
    jpeg_set_defaults(&c);
    jpeg_set_quality(&c, 95, TRUE);
    jpeg_start_compress(&c, TRUE);
    for (y = 0; y < 16; y++) {
        JSAMPROW row = src + 32 * y;
        jpeg_write_scanlines(&c, &row, 1);
    }
    jpeg_finish_compress(&c);
    jpeg_destroy_compress(&c);
    assert_non_null(jpg);
    assert_int_equal(eigcal_img8_alloc(&out, 32, 16, 1), 0);
    assert_int_equal(convert1(V4L2_PIX_FMT_MJPEG, 32, 16, jpg, 0, len, &out), 0);
    for (i = 0; i < 32 * 16; i++) {
        int d = abs((int)out.data[(size_t)(i / 32) * out.stride + (size_t)(i % 32)] - src[i]);
        maxd = d > maxd ? d : maxd;
    }
    assert_true(maxd < 40);
    memset(junk, 0x42, sizeof junk);
    assert_int_equal(convert1(V4L2_PIX_FMT_MJPEG, 32, 16, junk, 0, sizeof junk, &out), -EIO);
    free(jpg);
    eigcal_img8_free(&out);
}

/* fourcc text round trip; non-printable characters are shown as '?'. */
static void test_fourcc_parse_and_print(void **state)
{
    char b[5];
    (void)state;
    assert_int_equal(eigcal_v4l2cap_fourcc_parse("YUYV"), V4L2_PIX_FMT_YUYV);
    assert_int_equal(eigcal_v4l2cap_fourcc_parse("MJPEG"), 0);
    assert_string_equal(eigcal_v4l2cap_fourcc_str(V4L2_PIX_FMT_NV12, b), "NV12");
    assert_string_equal(eigcal_v4l2cap_fourcc_str(0x01414141u, b), "AAA?");
    /* Room for the 4 buffers asked of the driver and for two-plane NV12M. */
    assert_true(EIGCAL_V4L2CAP_MAX_BUFFERS >= 4);
    assert_true(EIGCAL_V4L2CAP_MAX_PLANES >= 2);
}

/* Angle 0 gives horizontal stripes (constant along x), 90 vertical; half the screen white. */
static void test_pattern_render_orientation(void **state)
{
    struct eigcal_img8 img;
    int x, y;
    long sum = 0;
    (void)state;
    assert_int_equal(eigcal_img8_alloc(&img, 64, 48, 1), 0);
    assert_int_equal(eigcal_pattern_render(&img, EIGCAL_PATTERN_STRIPES, 0.0, 16.0), 0);
    for (y = 0; y < 48; y++)
        for (x = 1; x < 64; x++)
            assert_int_equal(img.data[y * 64 + x], img.data[y * 64]);
    for (y = 0; y < 48; y++)
        sum += img.data[y * 64];
    assert_true(labs(sum - 48 * 255 / 2) < 255);
    assert_int_equal(eigcal_pattern_render(&img, EIGCAL_PATTERN_STRIPES, 90.0, 16.0), 0);
    for (x = 0; x < 64; x++)
        for (y = 1; y < 48; y++)
            assert_int_equal(img.data[y * 64 + x], img.data[x]);
    assert_int_equal(eigcal_pattern_render(&img, EIGCAL_PATTERN_WHITE, 0.0, 0.0), 0);
    assert_int_equal(img.data[47 * 64 + 63], 255);
    assert_int_equal(eigcal_pattern_render(&img, EIGCAL_PATTERN_STRIPES, 0.0, 1.0), -EINVAL);
    eigcal_img8_free(&img);
}

/* The stripes' antialiasing is linear in the light of a display of gamma
 * EIGCAL_PATTERN_GAMMA: a column of horizontal stripes whose edges fall inside pixels emits
 * the light of the ideal stripes (no edge moves towards black or white), which the levels
 * 255 v (linear in the level) would not (each edge 0.19 px towards white). */
static void test_pattern_render_linear_light(void **state)
{
    struct eigcal_img8 img;
    double light = 0.0, ideal = 0.0, old = 0.0, period = 16.5;
    (void)state;
    assert_int_equal(eigcal_img8_alloc(&img, 8, 48, 1), 0);
    assert_int_equal(eigcal_pattern_render(&img, EIGCAL_PATTERN_STRIPES, 0.0, period), 0);
    for (int y = 0; y < 48; y++) {
        int l = img.data[y * img.stride];
        double s = y - 23.5, p = s - period * floor(s / period), h = 0.5 * period;
        double d = p < h ? fmin(p, h - p) : -fmin(p - h, period - p);
        light += pow(l / 255.0, 2.2); /* an sRGB-like display */
        old += fmin(1.0, fmax(0.0, 0.5 + d));
        assert_int_equal(l, eigcal_pattern_edge_level(d, EIGCAL_PATTERN_GAMMA));
    }
    for (int k = 0; k < 48000; k++) {
        double s = -24.0 + (k + 0.5) / 1000.0, p = s - period * floor(s / period);
        ideal += (p < 0.5 * period) / 1000.0;
    }
    assert_true(fabs(light - ideal) < 0.05);
    /* the coverages themselves are the ideal stripes box-filtered over each pixel */
    assert_true(fabs(old - ideal) < 1e-9);
    /* levels 255 v lit at gamma 2.2 fall short by about 0.19 px at each of the 6 edges */
    {
        double short_by = 0.0;
        for (int y = 0; y < 48; y++) {
            double s = y - 23.5, p = s - period * floor(s / period), h = 0.5 * period;
            double d = p < h ? fmin(p, h - p) : -fmin(p - h, period - p);
            short_by += fmin(1.0, fmax(0.0, 0.5 + d)) - pow(eigcal_pattern_edge_level(d, 1.0) / 255.0, 2.2);
        }
        assert_true(short_by > 5 * 0.15);
    }
    assert_int_equal(eigcal_pattern_edge_level(-0.6, EIGCAL_PATTERN_GAMMA), 0);
    assert_int_equal(eigcal_pattern_edge_level(0.5, EIGCAL_PATTERN_GAMMA), 255);
    assert_int_equal(eigcal_pattern_edge_level(0.0, 1.0), 128);
    assert_int_equal(eigcal_pattern_edge_level(0.0, 2.2), 186);
    eigcal_img8_free(&img);
}

/* Fill a 40x30 camera frame: background bg, the screen box [10,30)x[5,25) from fn(x, y). */
static void fill(struct eigcal_img8 *f, int bg, int (*fn)(int, int))
{
    int x, y;
    for (y = 0; y < f->height; y++)
        for (x = 0; x < f->width; x++)
            f->data[(size_t)y * f->stride + (size_t)x] =
                (unsigned char)((x >= 10 && x < 30 && y >= 5 && y < 25) ? fn(x, y) : bg);
}
static int lvl_white(int x, int y) { (void)x; (void)y; return 210; }
static int lvl_dark(int x, int y) { (void)x; (void)y; return 20; }
static int lvl_grey(int x, int y) { (void)x; (void)y; return 115; }
static int lvl_hstripes(int x, int y) { (void)x; return (y / 4) % 2 ? 20 : 210; }
static int lvl_vstripes(int x, int y) { (void)y; return (x / 4) % 2 ? 20 : 210; }

/* The checks tell white, black and stripes apart, and a stale stripe frame from a new one. */
static void test_pattern_check_classifies(void **state)
{
    struct eigcal_pattern_refs r;
    struct eigcal_img8 d, w, f, g;
    (void)state;
    eigcal_pattern_refs_init(&r);
    assert_int_equal(eigcal_img8_alloc(&d, 40, 30, 1), 0);
    assert_int_equal(eigcal_img8_alloc(&w, 40, 30, 1), 0);
    assert_int_equal(eigcal_img8_alloc(&f, 40, 30, 1), 0);
    assert_int_equal(eigcal_img8_alloc(&g, 40, 30, 1), 0);
    fill(&d, 18, lvl_dark);
    fill(&w, 18, lvl_white);
    assert_int_equal(eigcal_pattern_check(&r, &w, EIGCAL_PATTERN_WHITE, NULL), -EINVAL);
    assert_int_equal(eigcal_pattern_refs_set_dark(&r, &d), 0);
    assert_int_equal(eigcal_pattern_check(&r, &w, EIGCAL_PATTERN_WHITE, NULL), 0);
    assert_int_equal(eigcal_pattern_check(&r, &d, EIGCAL_PATTERN_WHITE, NULL), -EAGAIN);
    assert_int_equal(eigcal_pattern_refs_set_white(&r, &w), 0);
    assert_int_equal((int)r.nmask, 20 * 20);
    assert_int_equal(eigcal_pattern_check(&r, &d, EIGCAL_PATTERN_BLACK, NULL), 0);
    assert_int_equal(eigcal_pattern_check(&r, &w, EIGCAL_PATTERN_BLACK, NULL), -EAGAIN);
    fill(&f, 18, lvl_hstripes);
    fill(&g, 18, lvl_grey);
    assert_int_equal(eigcal_pattern_check(&r, &f, EIGCAL_PATTERN_STRIPES, NULL), 0);
    assert_int_equal(eigcal_pattern_check(&r, &g, EIGCAL_PATTERN_STRIPES, NULL), -EAGAIN);
    assert_int_equal(eigcal_pattern_check(&r, &w, EIGCAL_PATTERN_STRIPES, NULL), -EAGAIN);
    assert_int_equal(eigcal_pattern_check(&r, &d, EIGCAL_PATTERN_STRIPES, NULL), -EAGAIN);
    /* The previous angle still on screen is refused; the new one accepted. */
    assert_int_equal(eigcal_pattern_check(&r, &f, EIGCAL_PATTERN_STRIPES, &f), -EAGAIN);
    fill(&g, 18, lvl_vstripes);
    assert_int_equal(eigcal_pattern_check(&r, &g, EIGCAL_PATTERN_STRIPES, &f), 0);
    /* Differences over the mask only: background changes do not count. */
    assert_true(eigcal_pattern_frame_diff(&r, &f, &f) == 0.0);
    fill(&g, 200, lvl_hstripes);
    assert_true(eigcal_pattern_frame_diff(&r, &f, &g) == 0.0);
    assert_true(eigcal_pattern_frame_diff(NULL, &f, &g) > 50.0);
    eigcal_pattern_refs_free(&r);
    eigcal_img8_free(&d);
    eigcal_img8_free(&w);
    eigcal_img8_free(&f);
    eigcal_img8_free(&g);
}

/* A pixel counts as lit only above EIGCAL_PATTERN_MASK_LEVEL; the white check needs
 * EIGCAL_PATTERN_MIN_SCREEN of the frame lit. */
static void test_pattern_lit_fraction_thresholds(void **state)
{
    struct eigcal_pattern_refs r;
    struct eigcal_img8 d, f;
    size_t n = 40 * 30, need = (size_t)(EIGCAL_PATTERN_MIN_SCREEN * (double)n) + 1, i;
    (void)state;
    eigcal_pattern_refs_init(&r);
    assert_int_equal(eigcal_img8_alloc(&d, 40, 30, 1), 0);
    assert_int_equal(eigcal_img8_alloc(&f, 40, 30, 1), 0);
    memset(d.data, 30, n);
    assert_int_equal(eigcal_pattern_refs_set_dark(&r, &d), 0);
    memset(f.data, 30 + EIGCAL_PATTERN_MASK_LEVEL, n);
    assert_true(eigcal_pattern_lit_fraction(&r, &f) == 0.0);
    memset(f.data, 30, n);
    for (i = 0; i < need; i++)
        f.data[i] = 30 + EIGCAL_PATTERN_MASK_LEVEL + 1;
    assert_true(eigcal_pattern_lit_fraction(&r, &f) >= EIGCAL_PATTERN_MIN_SCREEN);
    assert_int_equal(eigcal_pattern_check(&r, &f, EIGCAL_PATTERN_WHITE, NULL), 0);
    for (i = 0; i < 3; i++) /* well under the minimum now */
        f.data[i] = 30;
    assert_int_equal(eigcal_pattern_check(&r, &f, EIGCAL_PATTERN_WHITE, NULL), -EAGAIN);
    eigcal_pattern_refs_free(&r);
    eigcal_img8_free(&d);
    eigcal_img8_free(&f);
}

static void set_fields(struct eigcal_fbdisplay *fb, int bpp, int ro, int rl, int go, int gl,
                       int bo, int bl)
{
    memset(fb, 0, sizeof *fb);
    fb->fd = -1;
    fb->bpp = bpp;
    fb->red_off = ro;
    fb->red_len = rl;
    fb->green_off = go;
    fb->green_len = gl;
    fb->blue_off = bo;
    fb->blue_len = bl;
}

/* Grey levels pack into RGB565 and XRGB8888 through the driver's bit fields. */
static void test_fbdisplay_pack_formats(void **state)
{
    struct eigcal_fbdisplay fb;
    (void)state;
    set_fields(&fb, 16, 11, 5, 5, 6, 0, 5);
    assert_int_equal(eigcal_fbdisplay_pack(&fb, 255), 0xFFFF);
    assert_int_equal(eigcal_fbdisplay_pack(&fb, 0), 0);
    assert_int_equal(eigcal_fbdisplay_pack(&fb, 128), (16u << 11) | (32u << 5) | 16u);
    set_fields(&fb, 32, 16, 8, 8, 8, 0, 8);
    assert_int_equal(eigcal_fbdisplay_pack(&fb, 128), 0x808080);
    set_fields(&fb, 24, 0, 8, 8, 8, 16, 8); /* BGR order */
    assert_int_equal(eigcal_fbdisplay_pack(&fb, 255), 0xFFFFFF);
}

/* Drawing honours line_length and the visible area's offset in the virtual screen. */
static void test_fbdisplay_show_honours_geometry(void **state)
{
    struct eigcal_fbdisplay fb;
    struct eigcal_img8 pic;
    unsigned char *mem;
    size_t ll = 4 * 6 + 8;
    int x, y;
    (void)state;
    set_fields(&fb, 32, 16, 8, 8, 8, 0, 8);
    fb.xres = 4;
    fb.yres = 3;
    fb.xres_virtual = 6;
    fb.yres_virtual = 6;
    fb.xoffset = 1;
    fb.yoffset = 3;
    fb.line_length = ll;
    fb.memlen = ll * 6;
    mem = malloc(fb.memlen);
    assert_non_null(mem);
    memset(mem, 0xAB, fb.memlen);
    fb.mem = mem;
    assert_int_equal(eigcal_img8_alloc(&pic, 4, 3, 1), 0);
    memset(pic.data, 255, pic.stride * 3);
    assert_int_equal(eigcal_fbdisplay_show(&fb, &pic), 0); /* fd -1: the pan just fails */
    for (y = 0; y < 6; y++)
        for (x = 0; x < (int)ll; x++) {
            int inside = y >= 3 && x >= 4 && x < 4 * 5;
            unsigned char v = mem[(size_t)y * ll + (size_t)x];
            if (inside)
                assert_int_equal(v, (x % 4 == 3) ? 0x00 : 0xFF);
            else
                assert_int_equal(v, 0xAB);
        }
    free(mem);
    eigcal_img8_free(&pic);
}

/* --display values: fb:PATH, drm:PATH, drm:PATH:CONNECTOR, none; anything else refused. */
static void test_screen_parse_forms(void **state)
{
    static struct eigcal_capture_screen sc;
    (void)state;
    assert_int_equal(eigcal_capture_screen_parse(&sc, "drm:/dev/dri/card0:HDMI-A-1"), 0);
    assert_int_equal(sc.kind, EIGCAL_SCREEN_DRM);
    assert_string_equal(sc.path, "/dev/dri/card0");
    assert_string_equal(sc.connector, "HDMI-A-1");
    assert_int_equal(sc.drm.fd, -1);
    assert_int_equal(eigcal_capture_screen_parse(&sc, "drm:/dev/dri/card1"), 0);
    assert_int_equal(sc.kind, EIGCAL_SCREEN_DRM);
    assert_string_equal(sc.path, "/dev/dri/card1");
    assert_string_equal(sc.connector, "");
    assert_int_equal(eigcal_capture_screen_parse(&sc, "fb:/dev/fb1"), 0);
    assert_int_equal(sc.kind, EIGCAL_SCREEN_FB);
    assert_string_equal(sc.path, "/dev/fb1");
    assert_int_equal(eigcal_capture_screen_parse(&sc, "none"), 0);
    assert_int_equal(sc.kind, EIGCAL_SCREEN_NONE);
    assert_null(eigcal_capture_screen_hint(&sc));
    assert_int_equal(eigcal_capture_screen_parse(&sc, "drm:"), -EINVAL);
    assert_int_equal(eigcal_capture_screen_parse(&sc, "drm:/dev/dri/card0:"), -EINVAL);
    assert_int_equal(eigcal_capture_screen_parse(&sc, "drm::31"), -EINVAL);
    assert_int_equal(eigcal_capture_screen_parse(&sc, "fb:"), -EINVAL);
    assert_int_equal(eigcal_capture_screen_parse(&sc, "nonesuch"), -EINVAL);
    assert_int_equal(eigcal_capture_screen_parse(&sc, "vga"), -EINVAL);
    /* a lost master is the one hint */
    assert_int_equal(eigcal_capture_screen_parse(&sc, "drm:/dev/dri/card0"), 0);
    sc.drm.lost_master = 1;
    assert_non_null(strstr(eigcal_capture_screen_hint(&sc), "became DRM master"));
}

/* The kernel's connector names (drm_connector_enum_list). */
static void test_drm_connector_type_names(void **state)
{
    (void)state;
    assert_string_equal(eigcal_drmdisplay_type_name(11), "HDMI-A");
    assert_string_equal(eigcal_drmdisplay_type_name(10), "DP");
    assert_string_equal(eigcal_drmdisplay_type_name(14), "eDP");
    assert_string_equal(eigcal_drmdisplay_type_name(16), "DSI");
    assert_string_equal(eigcal_drmdisplay_type_name(1000), "Unknown");
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_convert_grey_honours_bytesperline),
        cmocka_unit_test(test_convert_packed_formats_pick_luma),
        cmocka_unit_test(test_convert_bayer_bins_2x2),
        cmocka_unit_test(test_convert_short_or_unknown_fails),
        cmocka_unit_test(test_convert_mjpeg_decodes),
        cmocka_unit_test(test_fourcc_parse_and_print),
        cmocka_unit_test(test_pattern_render_orientation),
        cmocka_unit_test(test_pattern_render_linear_light),
        cmocka_unit_test(test_pattern_check_classifies),
        cmocka_unit_test(test_pattern_lit_fraction_thresholds),
        cmocka_unit_test(test_fbdisplay_pack_formats),
        cmocka_unit_test(test_fbdisplay_show_honours_geometry),
        cmocka_unit_test(test_screen_parse_forms),
        cmocka_unit_test(test_drm_connector_type_names),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
