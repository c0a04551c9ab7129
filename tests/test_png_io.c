/* Tests of host/png_io: round trips at 8 and 16 bits, grey, RGB(A), palette and low bit
 * depths written by libpng directly, and every kind of bad file. */
#include "host/io/png_io.h"

#include <errno.h>
#include <dirent.h>
#include <math.h>
#include <png.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <setjmp.h>
#include <cmocka.h>

#include "assert_near.h"
#include "tmpdir.h"

static char tmpdir[256];

static int setup_dir(void **state)
{
    (void)state;
    snprintf(tmpdir, sizeof tmpdir, "/tmp/eigcal-test-png-XXXXXX");
    return mkdtemp(tmpdir) != NULL ? 0 : -1;
}

static int teardown_dir(void **state)
{
    DIR *d = opendir(tmpdir);
    struct dirent *e;
    char p[600];

    (void)state;
    if (d != NULL) {
        while ((e = readdir(d)) != NULL) {
            if (e->d_name[0] == '.')
                continue;
            snprintf(p, sizeof p, "%s/%s", tmpdir, e->d_name);
            unlink(p);
        }
        closedir(d);
    }
    return rmdir(tmpdir);
}

static void tpath(char *buf, size_t len, const char *name)
{
    snprintf(buf, len, "%s/%s", tmpdir, name);
}

/* Number of entries in the temporary folder whose name contains ".tmp". */
static int count_tmp_files(void)
{
    DIR *d = opendir(tmpdir);
    struct dirent *e;
    int n = 0;

    assert_non_null(d);
    while ((e = readdir(d)) != NULL)
        n += strstr(e->d_name, ".tmp") != NULL;
    closedir(d);
    return n;
}

/* A PNG written by libpng with the given layout and raw rows (for formats our writers do
 * not produce). */
static void write_raw_png(const char *path, int w, int h, int depth, int ctype, int interlace,
                          const png_color *palette, int npal, unsigned char **rows)
{
    FILE *f = fopen(path, "wb");
    png_structp png;
    png_infop info;

    assert_non_null(f);
    png = png_create_write_struct(PNG_LIBPNG_VER_STRING, NULL, NULL, NULL);
    assert_non_null(png);
    info = png_create_info_struct(png);
    assert_non_null(info);
    if (setjmp(png_jmpbuf(png)))
        fail_msg("libpng failed writing %s", path);
    png_init_io(png, f);
    png_set_IHDR(png, info, (png_uint_32)w, (png_uint_32)h, depth, ctype, interlace,
                 PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    if (palette != NULL) {
        png_byte alpha[256];
        int i;
        png_set_PLTE(png, info, palette, npal);
        for (i = 0; i < npal; i++)
            alpha[i] = (png_byte)(255 - 16 * i); /* tRNS: ignored by the readers */
        png_set_tRNS(png, info, alpha, npal, NULL);
    }
    png_write_info(png, info);
    png_write_image(png, rows);
    png_write_end(png, NULL);
    png_destroy_write_struct(&png, &info);
    assert_int_equal(fclose(f), 0);
}

static void write_test_gray8(const char *path, int w, int h)
{
    struct eigcal_grayf g;
    char err[512];
    int i;

    assert_int_equal(eigcal_grayf_alloc(&g, w, h), 0);
    for (i = 0; i < w * h; i++)
        g.data[i] = (float)((i * 37 % 256) / 255.0);
    assert_int_equal(eigcal_png_write_gray8(path, &g, err, sizeof err), 0);
    eigcal_grayf_free(&g);
}

typedef int (*gray_writer)(const char *path, const struct eigcal_grayf *img, char *err,
                           size_t errlen);

/* g written to the test file name (its path in path, n bytes) with write and read back
 * into r, both asserted to succeed. */
static void write_read(gray_writer write, const struct eigcal_grayf *g, const char *name, char *path,
                       size_t n, struct eigcal_grayf *r)
{
    char err[512];
    tpath(path, n, name);
    assert_int_equal(write(path, g, err, sizeof err), 0);
    assert_int_equal(eigcal_png_read_gray(path, r, err, sizeof err), 0);
}

/* 8-bit grey: every value k/255 reads back exactly, and no temporary file is left. */
static void test_gray8_roundtrip_exact(void **state)
{
    struct eigcal_grayf g, r;
    char path[512];
    int i;

    (void)state;
    assert_int_equal(eigcal_grayf_alloc(&g, 37, 11), 0);
    for (i = 0; i < 37 * 11; i++)
        g.data[i] = (float)((i % 256) / 255.0);
    g.data[0] = -0.5f; /* clamped to 0 */
    g.data[1] = 2.0f;  /* clamped to 1 */
    write_read(eigcal_png_write_gray8, &g, "g8.png", path, sizeof path, &r);
    assert_int_equal(r.width, 37);
    assert_int_equal(r.height, 11);
    assert_near(r.data[0], 0.0, 1e-7);
    assert_near(r.data[1], 1.0, 1e-7);
    for (i = 2; i < 37 * 11; i++)
        assert_near(r.data[i], g.data[i], 1e-7);
    assert_int_equal(count_tmp_files(), 0);
    eigcal_grayf_free(&g);
    eigcal_grayf_free(&r);
    assert_null(r.data);
}

/* 16-bit grey keeps full precision: values k/65535 read back exactly. */
static void test_gray16_roundtrip_full_precision(void **state)
{
    struct eigcal_grayf g, r;
    struct eigcal_img8 m;
    char path[512], err[512];
    int i;

    (void)state;
    assert_int_equal(eigcal_grayf_alloc(&g, 64, 50), 0);
    for (i = 0; i < 64 * 50; i++)
        g.data[i] = (float)(((unsigned)i * 2654435761u % 65536u) / 65535.0);
    write_read(eigcal_png_write_gray16, &g, "g16.png", path, sizeof path, &r);
    for (i = 0; i < 64 * 50; i++)
        assert_near(r.data[i], g.data[i], 1e-7);
    /* not merely 8-bit: some value differs from every 8-bit level */
    assert_true(fabs((double)r.data[5] * 255.0 - floor((double)r.data[5] * 255.0 + 0.5)) > 1e-4 ||
                fabs((double)r.data[7] * 255.0 - floor((double)r.data[7] * 255.0 + 0.5)) > 1e-4);
    /* read8 reduces 16-bit samples by rounding v / 257 */
    assert_int_equal(eigcal_png_read8(path, 0, &m, err, sizeof err), 0);
    assert_int_equal(m.channels, 1);
    for (i = 0; i < 64 * 50; i++) {
        double v = floor((double)g.data[i] * 65535.0 + 0.5);
        assert_int_equal(m.data[i], (int)floor(v / 257.0 + 0.5));
    }
    eigcal_img8_free(&m);
    eigcal_grayf_free(&g);
    eigcal_grayf_free(&r);
}

/* RGB 8-bit: bytes round trip; grey is the Rec. 601 luminance of the stored values. */
static void test_rgb8_roundtrip_and_luma(void **state)
{
    struct eigcal_img8 c, r, g1;
    struct eigcal_grayf g;
    char path[512], err[512];
    int i, x, y;

    (void)state;
    tpath(path, sizeof path, "rgb.png");
    assert_int_equal(eigcal_img8_alloc(&c, 20, 9, 3), 0);
    for (i = 0; i < 20 * 9 * 3; i++)
        c.data[i] = (unsigned char)(i * 91 % 256);
    assert_int_equal(eigcal_png_write8(path, &c, err, sizeof err), 0);
    assert_int_equal(eigcal_png_read8(path, 0, &r, err, sizeof err), 0);
    assert_int_equal(r.channels, 3);
    assert_int_equal(r.stride, 60);
    assert_memory_equal(r.data, c.data, 20 * 9 * 3);
    assert_int_equal(eigcal_png_read_gray(path, &g, err, sizeof err), 0);
    assert_int_equal(eigcal_png_read8(path, 1, &g1, err, sizeof err), 0);
    for (y = 0; y < 9; y++)
        for (x = 0; x < 20; x++) {
            const unsigned char *p = c.data + y * 60 + 3 * x;
            double Y = (0.299 * p[0] + 0.587 * p[1] + 0.114 * p[2]) / 255.0;
            assert_near(g.data[y * 20 + x], Y, 1e-6);
            assert_int_equal(g1.data[y * 20 + x], (int)floor(Y * 255.0 + 0.5));
        }
    eigcal_img8_free(&c);
    eigcal_img8_free(&r);
    eigcal_img8_free(&g1);
    eigcal_grayf_free(&g);
}

/* eigcal_png_read_channel: each channel of an RGB PNG alone, its luma, colour flagged; a
 * grey PNG gives its grey for any channel; a channel outside -1..2 is refused. */
static void test_read_channel_rgb_and_grey(void **state)
{
    struct eigcal_img8 c;
    struct eigcal_grayf g, l;
    char path[512], gpath[512], err[512];
    int colour = -1;

    (void)state;
    tpath(path, sizeof path, "rgb_channel.png");
    tpath(gpath, sizeof gpath, "grey_channel.png");
    assert_int_equal(eigcal_img8_alloc(&c, 7, 5, 3), 0);
    for (int i = 0; i < 7 * 5 * 3; i++)
        c.data[i] = (unsigned char)(i * 37 % 256);
    assert_int_equal(eigcal_png_write8(path, &c, err, sizeof err), 0);
    assert_int_equal(eigcal_png_read_channel(path, EIGCAL_PNG_LUMA, &l, &colour, err, sizeof err),
                     0);
    assert_int_equal(colour, 1);
    for (int ch = 0; ch < 3; ch++) {
        assert_int_equal(eigcal_png_read_channel(path, ch, &g, NULL, err, sizeof err), 0);
        for (int p = 0; p < 7 * 5; p++)
            assert_near(g.data[p], c.data[3 * p + ch] / 255.0, 1e-6);
        eigcal_grayf_free(&g);
    }
    for (int p = 0; p < 7 * 5; p++)
        assert_near(l.data[p], (0.299 * c.data[3 * p] + 0.587 * c.data[3 * p + 1] +
                                0.114 * c.data[3 * p + 2]) / 255.0, 1e-6);
    eigcal_grayf_free(&l);
    eigcal_img8_free(&c);
    assert_int_equal(eigcal_img8_alloc(&c, 7, 5, 1), 0);
    for (int i = 0; i < 7 * 5; i++)
        c.data[i] = (unsigned char)(i * 53 % 256);
    assert_int_equal(eigcal_png_write8(gpath, &c, err, sizeof err), 0);
    assert_int_equal(eigcal_png_read_channel(gpath, 1, &g, &colour, err, sizeof err), 0);
    assert_int_equal(colour, 0);
    for (int p = 0; p < 7 * 5; p++)
        assert_near(g.data[p], c.data[p] / 255.0, 1e-6);
    eigcal_grayf_free(&g);
    assert_int_equal(eigcal_png_read_channel(gpath, 3, &g, NULL, err, sizeof err), -EINVAL);
    assert_null(g.data);
    eigcal_img8_free(&c);
}

/* RGBA: alpha is dropped (channels 0 gives RGB), and grey replicated for channels 3. */
static void test_rgba_read_drops_alpha(void **state)
{
    struct eigcal_img8 c, r, g3;
    char path[512], gpath[512], err[512];
    int i;

    (void)state;
    tpath(path, sizeof path, "rgba.png");
    tpath(gpath, sizeof gpath, "grey_for_rgb.png");
    assert_int_equal(eigcal_img8_alloc(&c, 5, 4, 4), 0);
    for (i = 0; i < 5 * 4 * 4; i++)
        c.data[i] = (unsigned char)(i * 13 + 7);
    assert_int_equal(eigcal_png_write8(path, &c, err, sizeof err), 0);
    assert_int_equal(eigcal_png_read8(path, 0, &r, err, sizeof err), 0);
    assert_int_equal(r.channels, 3);
    for (i = 0; i < 20; i++)
        assert_memory_equal(r.data + 3 * i, c.data + 4 * i, 3);
    eigcal_img8_free(&r);
    write_test_gray8(gpath, 6, 3);
    assert_int_equal(eigcal_png_read8(gpath, 3, &g3, err, sizeof err), 0);
    assert_int_equal(g3.channels, 3);
    for (i = 0; i < 18; i++) {
        assert_int_equal(g3.data[3 * i], i * 37 % 256);
        assert_int_equal(g3.data[3 * i + 1], g3.data[3 * i]);
        assert_int_equal(g3.data[3 * i + 2], g3.data[3 * i]);
    }
    eigcal_img8_free(&g3);
    eigcal_img8_free(&c);
}

/* A 4-bit palette PNG with tRNS, interlaced (Adam7), reads as the luminance of its palette
 * colours. */
static void test_palette_interlaced_read(void **state)
{
    png_color pal[16];
    unsigned char data[7][8], *rows[7];
    struct eigcal_grayf g;
    struct eigcal_img8 c;
    char path[512], err[512];
    int x, y;

    (void)state;
    tpath(path, sizeof path, "pal.png");
    for (x = 0; x < 16; x++) {
        pal[x].red = (png_byte)(x * 16);
        pal[x].green = (png_byte)(255 - x * 10);
        pal[x].blue = (png_byte)(x * 5);
    }
    for (y = 0; y < 7; y++) {
        for (x = 0; x < 8; x++) /* 15 px of 4 bits in 8 bytes: index (x + y) % 16 */
            data[y][x] = (unsigned char)((((2 * x + y) % 16) << 4) | ((2 * x + 1 + y) % 16));
        rows[y] = data[y];
    }
    write_raw_png(path, 15, 7, 4, PNG_COLOR_TYPE_PALETTE, PNG_INTERLACE_ADAM7, pal, 16, rows);
    assert_int_equal(eigcal_png_read_gray(path, &g, err, sizeof err), 0);
    assert_int_equal(eigcal_png_read8(path, 0, &c, err, sizeof err), 0);
    assert_int_equal(g.width, 15);
    assert_int_equal(c.channels, 3);
    for (y = 0; y < 7; y++)
        for (x = 0; x < 15; x++) {
            const png_color *p = &pal[(x + y) % 16];
            double Y = (0.299 * p->red + 0.587 * p->green + 0.114 * p->blue) / 255.0;
            assert_near(g.data[y * 15 + x], Y, 1e-6);
            assert_int_equal(c.data[y * c.stride + 3 * x], p->red);
            assert_int_equal(c.data[y * c.stride + 3 * x + 2], p->blue);
        }
    eigcal_grayf_free(&g);
    eigcal_img8_free(&c);
}

/* 1-bit grey and 16-bit grey+alpha written by libpng read correctly. */
static void test_low_depth_and_gray_alpha16(void **state)
{
    unsigned char bits[3][2], *rows[3], ga[2][2 * 4 * 2], *rows2[2];
    struct eigcal_grayf g;
    char path[512], err[512];
    int x, y;

    (void)state;
    tpath(path, sizeof path, "bits.png");
    for (y = 0; y < 3; y++) {
        bits[y][0] = (unsigned char)(y == 1 ? 0xAA : 0xF0); /* 10101010 / 11110000 */
        bits[y][1] = 0x80;                                  /* 9th pixel set */
        rows[y] = bits[y];
    }
    write_raw_png(path, 9, 3, 1, PNG_COLOR_TYPE_GRAY, PNG_INTERLACE_NONE, NULL, 0, rows);
    assert_int_equal(eigcal_png_read_gray(path, &g, err, sizeof err), 0);
    for (x = 0; x < 8; x++) {
        assert_near(g.data[x], x < 4 ? 1.0 : 0.0, 1e-7);
        assert_near(g.data[9 + x], x % 2 == 0 ? 1.0 : 0.0, 1e-7);
    }
    assert_near(g.data[8], 1.0, 1e-7);
    eigcal_grayf_free(&g);

    tpath(path, sizeof path, "ga16.png");
    for (y = 0; y < 2; y++) {
        for (x = 0; x < 4; x++) {
            unsigned v = (unsigned)(1000 * x + 30001 * y + 1);
            ga[y][4 * x] = (unsigned char)(v >> 8);
            ga[y][4 * x + 1] = (unsigned char)(v & 255);
            ga[y][4 * x + 2] = 0x12; /* alpha, ignored */
            ga[y][4 * x + 3] = 0x34;
        }
        rows2[y] = ga[y];
    }
    write_raw_png(path, 4, 2, 16, PNG_COLOR_TYPE_GRAY_ALPHA, PNG_INTERLACE_NONE, NULL, 0, rows2);
    assert_int_equal(eigcal_png_read_gray(path, &g, err, sizeof err), 0);
    for (y = 0; y < 2; y++)
        for (x = 0; x < 4; x++)
            assert_near(g.data[y * 4 + x], (1000 * x + 30001 * y + 1) / 65535.0, 1e-7);
    eigcal_grayf_free(&g);
}

/* A w x h grey test PNG written as NAME in the folder (its path in path) and read back:
 * the file's bytes (free them), their number in *n. */
static unsigned char *png_bytes(char *path, size_t len, const char *name, int w, int h, size_t *n)
{
    tpath(path, len, name);
    write_test_gray8(path, w, h);
    return (unsigned char *)tu_slurp(path, n);
}

/* eigcal_png_read_gray of path fails (-1) with a message naming the file and holding says
 * (unless NULL); *g is left as the failed read leaves it. */
static void gray_refused(const char *path, int code, const char *says, struct eigcal_grayf *g)
{
    char err[1024];
    err[0] = '\0';
    assert_int_equal(eigcal_png_read_gray(path, g, err, sizeof err), code);
    assert_non_null(strstr(err, path));
    if (says != NULL)
        assert_non_null(strstr(err, says));
}

/* Flipped bytes inside the image data are an error naming the file. */
static void test_corrupt_file_fails(void **state)
{
    struct eigcal_grayf g = {1, 1, NULL};
    char path[512];
    unsigned char *b;
    size_t n, i;

    (void)state;
    b = png_bytes(path, sizeof path, "corrupt.png", 64, 64, &n);
    for (i = n / 2; i < n / 2 + 8; i++)
        b[i] ^= 0x5A;
    tu_write_file(path, b, n);
    free(b);
    gray_refused(path, -EINVAL, NULL, &g);
    assert_null(g.data);
    assert_int_equal(g.width, 0);
}

/* A file cut in half is an error naming the file. */
static void test_truncated_file_fails(void **state)
{
    struct eigcal_grayf g;
    struct eigcal_img8 m;
    char path[512], err[512];
    unsigned char *b;
    size_t n;

    (void)state;
    b = png_bytes(path, sizeof path, "trunc.png", 64, 64, &n);
    tu_write_file(path, b, n / 2);
    gray_refused(path, -EINVAL, NULL, &g);
    err[0] = '\0';
    assert_int_equal(eigcal_png_read8(path, 0, &m, err, sizeof err), -EINVAL);
    assert_non_null(strstr(err, "trunc.png"));
    assert_null(m.data);
    /* cut just after the signature and inside the IHDR */
    tu_write_file(path, b, 20);
    gray_refused(path, -EINVAL, NULL, &g);
    /* cut before IEND: the image is complete but the file is not */
    tu_write_file(path, b, n - 6);
    gray_refused(path, -EINVAL, NULL, &g);
    free(b);
}

/* A text file and an empty file are "not a PNG file", naming the file. */
static void test_non_png_fails(void **state)
{
    struct eigcal_grayf g;
    char path[512];

    (void)state;
    tpath(path, sizeof path, "text.png");
    tu_write_file(path, (const unsigned char *)"hello, this is not a PNG\n", 25);
    gray_refused(path, -EINVAL, "not a PNG", &g);
    tu_write_file(path, (const unsigned char *)"", 0);
    gray_refused(path, -EINVAL, "not a PNG", &g);
}

/* A missing file is an error naming it and the cause. */
static void test_missing_file_fails(void **state)
{
    struct eigcal_grayf g;
    char path[512];

    (void)state;
    tpath(path, sizeof path, "does-not-exist.png");
    gray_refused(path, -ENOENT, "No such file", &g);
}

/* A PNG whose header claims an absurd size is refused before any allocation. */
static void test_absurd_size_refused(void **state)
{
    struct eigcal_grayf g;
    char path[512];
    unsigned char *b;
    size_t n;

    (void)state;
    b = png_bytes(path, sizeof path, "huge.png", 8, 8, &n);
    /* IHDR width at offset 16 (big-endian): 0x7fff0000 */
    b[16] = 0x7f;
    b[17] = 0xff;
    b[18] = 0;
    b[19] = 0;
    tu_write_file(path, b, n);
    free(b);
    gray_refused(path, -EINVAL, NULL, &g);
    assert_null(g.data);
}

/* CRC-32 of PNG chunks (ISO 3309, as in the PNG specification's sample code). */
static uint32_t crc32_png(const unsigned char *p, size_t n)
{
    uint32_t c = 0xffffffffu;
    size_t i;
    int k;

    for (i = 0; i < n; i++) {
        c ^= p[i];
        for (k = 0; k < 8; k++)
            c = (c & 1u) ? 0xedb88320u ^ (c >> 1) : c >> 1;
    }
    return c ^ 0xffffffffu;
}

static void put_chunk(FILE *f, const char *type, const unsigned char *data, size_t n)
{
    unsigned char buf[64];
    uint32_t crc;

    assert_true(n + 4 <= sizeof buf);
    memcpy(buf, type, 4);
    if (n > 0) memcpy(buf + 4, data, n); /* IEND has no data (data may be NULL) */
    crc = crc32_png(buf, n + 4);
    fputc((int)(n >> 24) & 255, f);
    fputc((int)(n >> 16) & 255, f);
    fputc((int)(n >> 8) & 255, f);
    fputc((int)n & 255, f);
    fwrite(buf, 1, n + 4, f);
    fputc((int)(crc >> 24), f);
    fputc((int)(crc >> 16) & 255, f);
    fputc((int)(crc >> 8) & 255, f);
    fputc((int)crc & 255, f);
}

/* The decoded size (width x height x channels x bytes) is checked against
 * EIGCAL_PNG_MAX_BYTES from the header alone: a 70-byte file announcing 8192 x 8192 RGBA of
 * 16 bits (512 MiB decoded, within the pixel limit) is refused by that check, naming the
 * size and the limit, before any pixel memory is allocated (not as a truncated file).
 * Devices are not PNG files. */
static void test_decoded_size_refused_from_header(void **state)
{
    static const unsigned char sig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
    static const unsigned char ihdr[13] = {0, 0, 0x20, 0, 0, 0, 0x20, 0, 16, 6, 0, 0, 0};
    static const unsigned char idat[8] = {0x78, 0x9c, 0x63, 0x60, 0, 0, 0, 2};
    struct eigcal_grayf g;
    struct eigcal_img8 im;
    char path[512], err[512];
    FILE *f;

    (void)state;
    tpath(path, sizeof path, "header-only.png");
    f = fopen(path, "wb");
    assert_non_null(f);
    fwrite(sig, 1, sizeof sig, f);
    put_chunk(f, "IHDR", ihdr, sizeof ihdr); /* 8192 x 8192, 16 bits, RGBA */
    put_chunk(f, "IDAT", idat, sizeof idat); /* png_read_info stops at the first IDAT */
    put_chunk(f, "IEND", NULL, 0);
    assert_int_equal(fclose(f), 0);
    assert_true(8192L * 8192L <= EIGCAL_PNG_MAX_PIXELS);
    assert_int_equal(eigcal_png_read_gray(path, &g, err, sizeof err), -EINVAL);
    assert_non_null(strstr(err, path));
    assert_non_null(strstr(err, "8192x8192 of 4 channels of 16 bits needs 536870912 bytes"));
    assert_non_null(strstr(err, "more than the limit of 268435456 bytes"));
    assert_null(g.data);
    assert_int_equal(eigcal_png_read8(path, 0, &im, err, sizeof err), -EINVAL);
    assert_non_null(strstr(err, "more than the limit"));
    assert_null(im.data);
    assert_int_equal(eigcal_png_read_gray("/dev/zero", &g, err, sizeof err), -EINVAL);
    assert_non_null(strstr(err, "/dev/zero: not a regular file"));
    unlink(path);
}

/* Writing replaces an existing file whole; a write into a missing folder fails cleanly;
 * bad arguments and NaN are refused. */
static void test_write_atomic_and_errors(void **state)
{
    struct eigcal_grayf g, r;
    struct eigcal_img8 m;
    char path[512], err[512];

    (void)state;
    tpath(path, sizeof path, "replace.png");
    write_test_gray8(path, 10, 10);
    assert_int_equal(eigcal_grayf_alloc(&g, 3, 2), 0);
    g.data[4] = 1.0f;
    assert_int_equal(eigcal_png_write_gray8(path, &g, err, sizeof err), 0);
    assert_int_equal(eigcal_png_read_gray(path, &r, err, sizeof err), 0);
    assert_int_equal(r.width, 3);
    assert_near(r.data[4], 1.0, 1e-7);
    eigcal_grayf_free(&r);
    assert_int_equal(count_tmp_files(), 0);

    tpath(path, sizeof path, "no-such-dir/x.png");
    assert_int_equal(eigcal_png_write_gray16(path, &g, err, sizeof err), -ENOENT);
    assert_non_null(strstr(err, path));

    tpath(path, sizeof path, "nan.png");
    g.data[0] = NAN;
    assert_int_equal(eigcal_png_write_gray8(path, &g, err, sizeof err), -EINVAL);
    assert_non_null(strstr(err, "NaN"));
    assert_int_equal(access(path, F_OK), -1);
    assert_int_equal(count_tmp_files(), 0);
    eigcal_grayf_free(&g);

    assert_int_equal(eigcal_img8_alloc(&m, 4, 4, 2), -EINVAL);
    assert_int_equal(eigcal_grayf_alloc(&g, 0, 4), -EINVAL);
    assert_int_equal(eigcal_grayf_alloc(&g, EIGCAL_PNG_MAX_DIM + 1, 1), -EINVAL);
    assert_int_equal(eigcal_grayf_alloc(&g, EIGCAL_PNG_MAX_DIM,
                                        (int)(EIGCAL_PNG_MAX_PIXELS / EIGCAL_PNG_MAX_DIM) + 1),
                     -EINVAL);
    assert_null(g.data);
    tpath(path, sizeof path, "rgb_for_ch.png");
    write_test_gray8(path, 4, 4);
    assert_int_equal(eigcal_png_read8(path, 2, &m, err, sizeof err), -EINVAL);
    assert_non_null(strstr(err, path));
    eigcal_grayf_free(NULL);
    eigcal_img8_free(NULL);
}

/* Three float planes as an RGB PNG: 16 bits keep each plane to 1/65535, 8 bits round to
 * 1/255; each channel reads back its own plane; planes of two sizes, a NaN and a bad depth
 * are refused with no file left. */
static void test_rgbf_planes_roundtrip(void **state)
{
    struct eigcal_grayf p[3], r;
    char path[512], err[512];
    int i, c, bits, colour = 0;

    (void)state;
    for (c = 0; c < 3; c++) {
        assert_int_equal(eigcal_grayf_alloc(&p[c], 23, 17), 0);
        for (i = 0; i < 23 * 17; i++)
            p[c].data[i] = (float)((((unsigned)i + 977u * (unsigned)c) * 2654435761u % 65536u) /
                                   65535.0);
    }
    for (bits = 8; bits <= 16; bits += 8) {
        double maxv = bits == 16 ? 65535.0 : 255.0;
        tpath(path, sizeof path, bits == 16 ? "rgb16.png" : "rgb8.png");
        assert_int_equal(eigcal_png_write_rgbf(path, p, bits, err, sizeof err), 0);
        for (c = 0; c < 3; c++) {
            assert_int_equal(eigcal_png_read_channel(path, c, &r, &colour, err, sizeof err), 0);
            assert_int_equal(colour, 1);
            assert_int_equal(r.width, 23);
            for (i = 0; i < 23 * 17; i++)
                assert_near(r.data[i], floor((double)p[c].data[i] * maxv + 0.5) / maxv, 1e-7);
            eigcal_grayf_free(&r);
        }
    }
    tpath(path, sizeof path, "rgbbad.png");
    assert_int_equal(eigcal_png_write_rgbf(path, p, 12, err, sizeof err), -EINVAL);
    eigcal_grayf_free(&p[2]);
    assert_int_equal(eigcal_grayf_alloc(&p[2], 23, 16), 0);
    assert_int_equal(eigcal_png_write_rgbf(path, p, 8, err, sizeof err), -EINVAL);
    eigcal_grayf_free(&p[2]);
    assert_int_equal(eigcal_grayf_alloc(&p[2], 23, 17), 0);
    p[2].data[40] = NAN;
    assert_int_equal(eigcal_png_write_rgbf(path, p, 16, err, sizeof err), -EINVAL);
    assert_non_null(strstr(err, "NaN"));
    assert_int_equal(access(path, F_OK), -1);
    assert_int_equal(count_tmp_files(), 0);
    for (c = 0; c < 3; c++) eigcal_grayf_free(&p[c]);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_gray8_roundtrip_exact),
        cmocka_unit_test(test_decoded_size_refused_from_header),
        cmocka_unit_test(test_gray16_roundtrip_full_precision),
        cmocka_unit_test(test_rgb8_roundtrip_and_luma),
        cmocka_unit_test(test_rgbf_planes_roundtrip),
        cmocka_unit_test(test_read_channel_rgb_and_grey),
        cmocka_unit_test(test_rgba_read_drops_alpha),
        cmocka_unit_test(test_palette_interlaced_read),
        cmocka_unit_test(test_low_depth_and_gray_alpha16),
        cmocka_unit_test(test_corrupt_file_fails),
        cmocka_unit_test(test_truncated_file_fails),
        cmocka_unit_test(test_non_png_fails),
        cmocka_unit_test(test_missing_file_fails),
        cmocka_unit_test(test_absurd_size_refused),
        cmocka_unit_test(test_write_atomic_and_errors),
    };
    return cmocka_run_group_tests(tests, setup_dir, teardown_dir);
}
