#include "host/io/png_io.h"

#include "host/util/atomic.h"

#include <errno.h>
#include <math.h>
#include <png.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

/* libpng reports errors by calling our handler, which must not return: it records the
 * message and longjmps back. Everything that lives across the setjmp (stream, libpng
 * structs, row buffers) is kept in one heap object reached through a pointer that is never
 * modified after setjmp, so no automatic variable is left indeterminate by the longjmp
 * (C99 7.13.2.1) and the cleanup path can free everything. */
struct png_state {
    jmp_buf jb;
    char msg[256];
    FILE *f;
    png_structp png;
    png_infop info;
    png_bytep *rows;
    unsigned char *data; /* decoded or to-be-encoded samples */
    char tmp[4096 + 16]; /* temporary name of an atomic write */
};

/* The pixels of a decoded PNG after expansion: 8 or 16 bits, 1..4 channels. */
struct raw_png {
    int width, height, channels, depth;
    size_t rowbytes;
    unsigned char *data;
};

static void on_png_error(png_structp png, png_const_charp msg)
{
    struct png_state *st = (struct png_state *)png_get_error_ptr(png);

    snprintf(st->msg, sizeof st->msg, "%s", msg != NULL ? msg : "libpng error");
    longjmp(st->jb, 1);
}

static void on_png_warning(png_structp png, png_const_charp msg)
{
    /* Warnings (unknown chunks, odd colour profiles) do not affect the samples we read. */
    (void)png;
    (void)msg;
}

static int size_ok(int width, int height)
{
    return width > 0 && height > 0 && width <= EIGCAL_PNG_MAX_DIM &&
           height <= EIGCAL_PNG_MAX_DIM &&
           (long)width * (long)height <= EIGCAL_PNG_MAX_PIXELS;
}

/* The libpng structs of st for reading (writing 0) or writing, errors through st: 0, or
 * -ENOMEM with err filled. */
static int png_structs(struct png_state *st, int writing, const char *path, char *err,
                       size_t errlen)
{
    st->png = writing
                  ? png_create_write_struct(PNG_LIBPNG_VER_STRING, st, on_png_error, on_png_warning)
                  : png_create_read_struct(PNG_LIBPNG_VER_STRING, st, on_png_error, on_png_warning);
    if (st->png != NULL)
        st->info = png_create_info_struct(st->png);
    if (st->png == NULL || st->info == NULL) {
        eigcal_set_err(err, errlen, "%s: out of memory", path);
        return -ENOMEM;
    }
    return 0;
}

static void read_cleanup(struct png_state *st)
{
    if (st->png != NULL)
        png_destroy_read_struct(&st->png, st->info != NULL ? &st->info : NULL, NULL);
    if (st->f != NULL)
        fclose(st->f);
    free(st->rows);
    free(st->data);
    free(st);
}

/* Decode path to 8/16-bit samples with palettes expanded to RGB and grey below 8 bits
 * scaled to 8, alpha kept (the callers drop it). */
static int png_load(const char *path, struct raw_png *raw, int header_only, char *err,
                    size_t errlen)
{
    struct png_state *st;
    unsigned char sig[8];
    size_t n;
    png_uint_32 w, h;
    int depth, ctype, y;

    memset(raw, 0, sizeof *raw);
    if (path == NULL) {
        eigcal_set_err(err, errlen, "(null): no file name");
        return -EINVAL;
    }
    st = calloc(1, sizeof *st);
    if (st == NULL) {
        eigcal_set_err(err, errlen, "%s: out of memory", path);
        return -ENOMEM;
    }
    st->f = fopen(path, "rb");
    if (st->f == NULL) {
        int e = errno;
        eigcal_set_err(err, errlen, "%s: cannot open: %s", path, strerror(e));
        read_cleanup(st);
        return -e;
    }
    {
        struct stat sb;
        if (fstat(fileno(st->f), &sb) != 0 || !S_ISREG(sb.st_mode)) {
            eigcal_set_err(err, errlen, "%s: not a regular file (a PNG image is expected)", path);
            read_cleanup(st);
            return -EINVAL;
        }
    }
    n = fread(sig, 1, sizeof sig, st->f);
    if (n == 0) {
        eigcal_set_err(err, errlen, "%s: not a PNG file (empty file)", path);
        read_cleanup(st);
        return -EINVAL;
    }
    if (n < sizeof sig || png_sig_cmp(sig, 0, sizeof sig) != 0) {
        eigcal_set_err(err, errlen, "%s: not a PNG file (bad signature)", path);
        read_cleanup(st);
        return -EINVAL;
    }
    if (png_structs(st, 0, path, err, errlen) != 0) {
        read_cleanup(st);
        return -ENOMEM;
    }
    if (setjmp(st->jb)) {
        if (feof(st->f))
            eigcal_set_err(err, errlen, "%s: truncated PNG (the file ends early): %s", path,
                           st->msg);
        else
            eigcal_set_err(err, errlen, "%s: corrupt PNG: %s", path, st->msg);
        read_cleanup(st);
        memset(raw, 0, sizeof *raw);
        return -EINVAL;
    }
    png_set_user_limits(st->png, EIGCAL_PNG_MAX_DIM, EIGCAL_PNG_MAX_DIM);
    png_init_io(st->png, st->f);
    png_set_sig_bytes(st->png, (int)sizeof sig);
    png_read_info(st->png, st->info);
    png_get_IHDR(st->png, st->info, &w, &h, &depth, &ctype, NULL, NULL, NULL);
    if (!size_ok((int)w, (int)h)) {
        eigcal_set_err(err, errlen,
                       "%s: image size %lux%lu is too large (limit %d per side, %ld pixels)", path,
                       (unsigned long)w, (unsigned long)h, EIGCAL_PNG_MAX_DIM,
                       (long)EIGCAL_PNG_MAX_PIXELS);
        read_cleanup(st);
        return -EINVAL;
    }
    if (ctype == PNG_COLOR_TYPE_PALETTE)
        png_set_palette_to_rgb(st->png);
    if (ctype == PNG_COLOR_TYPE_GRAY && depth < 8)
        png_set_expand_gray_1_2_4_to_8(st->png);
    (void)png_set_interlace_handling(st->png);
    png_read_update_info(st->png, st->info);

    raw->width = (int)w;
    raw->height = (int)h;
    raw->channels = png_get_channels(st->png, st->info);
    raw->depth = png_get_bit_depth(st->png, st->info);
    raw->rowbytes = png_get_rowbytes(st->png, st->info);
    if ((raw->depth != 8 && raw->depth != 16) || raw->channels < 1 || raw->channels > 4 ||
        raw->rowbytes != (size_t)w * (size_t)raw->channels * (size_t)(raw->depth / 8)) {
        eigcal_set_err(err, errlen, "%s: unsupported sample layout (%d channels of %d bits)", path,
                       raw->channels, raw->depth);
        read_cleanup(st);
        memset(raw, 0, sizeof *raw);
        return -EINVAL;
    }
    if (header_only) { /* the size and layout alone: nothing decoded */
        read_cleanup(st);
        return 0;
    }
    /* rowbytes <= 32768 * 8 and h <= 32768: the product fits in 2^33, below SIZE_MAX on
     * the 64-bit hosts we build for; checked anyway for 32-bit ones. */
    if (raw->rowbytes > SIZE_MAX / (size_t)h ||
        raw->rowbytes * (size_t)h > (size_t)EIGCAL_PNG_MAX_BYTES) {
        eigcal_set_err(err, errlen,
                       "%s: image %lux%lu of %d channels of %d bits needs %.0f bytes decoded, more "
                       "than the limit of %ld bytes", path, (unsigned long)w, (unsigned long)h,
                       raw->channels, raw->depth, (double)raw->rowbytes * (double)h,
                       (long)EIGCAL_PNG_MAX_BYTES);
        read_cleanup(st);
        memset(raw, 0, sizeof *raw);
        return -EINVAL;
    }
    st->data = malloc(raw->rowbytes * (size_t)h);
    st->rows = malloc(sizeof *st->rows * (size_t)h);
    if (st->data == NULL || st->rows == NULL) {
        eigcal_set_err(err, errlen, "%s: out of memory for %lux%lu pixels", path, (unsigned long)w,
                       (unsigned long)h);
        read_cleanup(st);
        memset(raw, 0, sizeof *raw);
        return -ENOMEM;
    }
    for (y = 0; y < (int)h; y++)
        st->rows[y] = st->data + (size_t)y * raw->rowbytes;
    png_read_image(st->png, st->rows);
    png_read_end(st->png, NULL);

    raw->data = st->data;
    st->data = NULL;
    read_cleanup(st);
    return 0;
}

/* Sample c of pixel x in row p, scaled to 0..1. */
static double raw_sample(const struct raw_png *raw, const unsigned char *p, int x, int c)
{
    size_t i = (size_t)x * (size_t)raw->channels + (size_t)c;

    if (raw->depth == 16)
        return (double)(((unsigned)p[2 * i] << 8) | p[2 * i + 1]) / 65535.0;
    return (double)p[i] / 255.0;
}

/* Rec. 601 luminance of the stored values (alpha ignored). */
static double raw_luma(const struct raw_png *raw, const unsigned char *p, int x)
{
    if (raw->channels <= 2)
        return raw_sample(raw, p, x, 0);
    return 0.299 * raw_sample(raw, p, x, 0) + 0.587 * raw_sample(raw, p, x, 1) +
           0.114 * raw_sample(raw, p, x, 2);
}

int eigcal_grayf_alloc(struct eigcal_grayf *img, int width, int height)
{
    if (img == NULL)
        return -EINVAL;
    img->width = img->height = 0;
    img->data = NULL;
    if (!size_ok(width, height))
        return -EINVAL;
    img->data = calloc((size_t)width * (size_t)height, sizeof *img->data);
    if (img->data == NULL)
        return -ENOMEM;
    img->width = width;
    img->height = height;
    return 0;
}

int eigcal_img8_alloc(struct eigcal_img8 *img, int width, int height, int channels)
{
    if (img == NULL)
        return -EINVAL;
    memset(img, 0, sizeof *img);
    if (!size_ok(width, height) || (channels != 1 && channels != 3 && channels != 4))
        return -EINVAL;
    img->data = calloc((size_t)width * (size_t)height, (size_t)channels);
    if (img->data == NULL)
        return -ENOMEM;
    img->width = width;
    img->height = height;
    img->channels = channels;
    img->stride = (size_t)width * (size_t)channels;
    return 0;
}

void eigcal_grayf_free(struct eigcal_grayf *img)
{
    if (img == NULL)
        return;
    free(img->data);
    img->data = NULL;
    img->width = img->height = 0;
}

void eigcal_img8_free(struct eigcal_img8 *img)
{
    if (img == NULL)
        return;
    free(img->data);
    memset(img, 0, sizeof *img);
}

int eigcal_png_size(const char *path, int *width, int *height, int *colour, char *err,
                    size_t errlen)
{
    struct raw_png raw;
    int rc = png_load(path, &raw, 1, err, errlen);
    if (rc != 0)
        return rc;
    *width = raw.width;
    *height = raw.height;
    if (colour != NULL)
        *colour = raw.channels >= 3;
    return 0;
}

int eigcal_png_read_gray(const char *path, struct eigcal_grayf *img, char *err, size_t errlen)
{
    return eigcal_png_read_channel(path, EIGCAL_PNG_LUMA, img, NULL, err, errlen);
}

int eigcal_png_read_channel(const char *path, int channel, struct eigcal_grayf *img,
                            int *colour, char *err, size_t errlen)
{
    struct raw_png raw;
    int x, y, rc;

    if (img != NULL) {
        img->width = img->height = 0;
        img->data = NULL;
    }
    if (img == NULL || channel < EIGCAL_PNG_LUMA || channel > 2) {
        eigcal_set_err(err, errlen, "%s: no output image or bad channel %d",
                       path != NULL ? path : "(null)", channel);
        return -EINVAL;
    }
    rc = png_load(path, &raw, 0, err, errlen);
    if (rc != 0)
        return rc;
    if (eigcal_grayf_alloc(img, raw.width, raw.height) != 0) {
        eigcal_set_err(err, errlen, "%s: out of memory", path);
        free(raw.data);
        return -ENOMEM;
    }
    if (colour != NULL)
        *colour = raw.channels >= 3;
    for (y = 0; y < raw.height; y++) {
        const unsigned char *p = raw.data + (size_t)y * raw.rowbytes;
        float *q = img->data + (size_t)y * (size_t)raw.width;
        for (x = 0; x < raw.width; x++)
            q[x] = (float)(channel == EIGCAL_PNG_LUMA || raw.channels <= 2
                               ? raw_luma(&raw, p, x)
                               : raw_sample(&raw, p, x, channel));
    }
    free(raw.data);
    return 0;
}

static unsigned char to8(double v)
{
    double s = floor(v * 255.0 + 0.5);

    return (unsigned char)(s < 0.0 ? 0.0 : s > 255.0 ? 255.0 : s);
}

int eigcal_png_read8(const char *path, int channels_wanted, struct eigcal_img8 *img, char *err,
                     size_t errlen)
{
    struct raw_png raw;
    int x, y, c, ch, rc;

    if (img == NULL) {
        eigcal_set_err(err, errlen, "%s: no output image", path != NULL ? path : "(null)");
        return -EINVAL;
    }
    memset(img, 0, sizeof *img);
    if (channels_wanted != 0 && channels_wanted != 1 && channels_wanted != 3) {
        eigcal_set_err(err, errlen, "%s: cannot read as %d channels (0, 1 or 3)",
                       path != NULL ? path : "(null)", channels_wanted);
        return -EINVAL;
    }
    rc = png_load(path, &raw, 0, err, errlen);
    if (rc != 0)
        return rc;
    ch = channels_wanted != 0 ? channels_wanted : (raw.channels <= 2 ? 1 : 3);
    if (eigcal_img8_alloc(img, raw.width, raw.height, ch) != 0) {
        eigcal_set_err(err, errlen, "%s: out of memory", path);
        free(raw.data);
        return -ENOMEM;
    }
    for (y = 0; y < raw.height; y++) {
        const unsigned char *p = raw.data + (size_t)y * raw.rowbytes;
        unsigned char *q = img->data + (size_t)y * img->stride;
        for (x = 0; x < raw.width; x++) {
            if (ch == 1) {
                q[x] = to8(raw_luma(&raw, p, x));
            } else {
                for (c = 0; c < 3; c++)
                    q[3 * x + c] = to8(raw_sample(&raw, p, x, raw.channels <= 2 ? 0 : c));
            }
        }
    }
    free(raw.data);
    return 0;
}

static void write_cleanup(struct png_state *st)
{
    if (st->png != NULL)
        png_destroy_write_struct(&st->png, st->info != NULL ? &st->info : NULL);
    free(st->rows);
    free(st->data);
    free(st);
}

/* Encode rows of data (rowbytes each) and commit atomically to path. Takes ownership of
 * data. */
static int png_store(const char *path, int width, int height, int ctype, int depth,
                     unsigned char *data, size_t rowbytes, char *err, size_t errlen)
{
    struct png_state *st;
    int y, rc;

    st = calloc(1, sizeof *st);
    if (st == NULL) {
        free(data);
        eigcal_set_err(err, errlen, "%s: out of memory", path);
        return -ENOMEM;
    }
    st->data = data;
    st->rows = malloc(sizeof *st->rows * (size_t)height);
    if (st->rows == NULL) {
        eigcal_set_err(err, errlen, "%s: out of memory", path);
        write_cleanup(st);
        return -ENOMEM;
    }
    for (y = 0; y < height; y++)
        st->rows[y] = st->data + (size_t)y * rowbytes;
    st->f = eigcal_atomic_open(path, st->tmp, sizeof st->tmp);
    if (st->f == NULL) {
        int e = errno;
        eigcal_set_err(err, errlen, "%s: cannot create a temporary file beside it: %s", path,
                       strerror(e));
        write_cleanup(st);
        return -e;
    }
    if (png_structs(st, 1, path, err, errlen) != 0) {
        eigcal_atomic_abort(st->f, st->tmp);
        write_cleanup(st);
        return -ENOMEM;
    }
    if (setjmp(st->jb)) {
        eigcal_set_err(err, errlen, "%s: cannot write PNG: %s", path, st->msg);
        eigcal_atomic_abort(st->f, st->tmp);
        write_cleanup(st);
        return -EIO;
    }
    png_init_io(st->png, st->f);
    png_set_IHDR(st->png, st->info, (png_uint_32)width, (png_uint_32)height, depth, ctype,
                 PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    /* Level 3: noisy camera frames hardly compress better at 6, which costs twice the time. */
    png_set_compression_level(st->png, 3);
    png_write_info(st->png, st->info);
    png_write_image(st->png, st->rows);
    png_write_end(st->png, NULL);
    rc = eigcal_atomic_commit(st->f, st->tmp, path);
    if (rc != 0) {
        eigcal_set_err(err, errlen, "%s: cannot write: %s", path, strerror(-rc));
        write_cleanup(st);
        return rc;
    }
    write_cleanup(st);
    return 0;
}

int eigcal_png_write8(const char *path, const struct eigcal_img8 *img, char *err, size_t errlen)
{
    unsigned char *buf;
    size_t rowbytes;
    int y, ctype;

    if (path == NULL || img == NULL || img->data == NULL || !size_ok(img->width, img->height) ||
        (img->channels != 1 && img->channels != 3 && img->channels != 4) ||
        img->stride < (size_t)img->width * (size_t)img->channels) {
        eigcal_set_err(err, errlen, "%s: invalid image to write", path != NULL ? path : "(null)");
        return -EINVAL;
    }
    rowbytes = (size_t)img->width * (size_t)img->channels;
    buf = malloc(rowbytes * (size_t)img->height);
    if (buf == NULL) {
        eigcal_set_err(err, errlen, "%s: out of memory", path);
        return -ENOMEM;
    }
    for (y = 0; y < img->height; y++)
        memcpy(buf + (size_t)y * rowbytes, img->data + (size_t)y * img->stride, rowbytes);
    ctype = img->channels == 1 ? PNG_COLOR_TYPE_GRAY
            : img->channels == 3 ? PNG_COLOR_TYPE_RGB
                                 : PNG_COLOR_TYPE_RGB_ALPHA;
    return png_store(path, img->width, img->height, ctype, 8, buf, rowbytes, err, errlen);
}

/* planes[0..np-1] (np 1 or 3, the same size) interleaved into a grey or RGB PNG of depth
 * 8 or 16: round(clamp(v, 0, 1) * max). */
static int write_planes(const char *path, const struct eigcal_grayf *const *planes, int np,
                        int depth, char *err, size_t errlen)
{
    unsigned char *buf;
    size_t i, n, bps = (size_t)(depth / 8);
    double maxv = depth == 16 ? 65535.0 : 255.0;
    int c, w, h;

    for (c = 0; c < np; c++)
        if (path == NULL || planes[c] == NULL || planes[c]->data == NULL ||
            !size_ok(planes[c]->width, planes[c]->height) ||
            planes[c]->width != planes[0]->width || planes[c]->height != planes[0]->height) {
            eigcal_set_err(err, errlen, "%s: invalid image to write",
                           path != NULL ? path : "(null)");
            return -EINVAL;
        }
    w = planes[0]->width;
    h = planes[0]->height;
    n = (size_t)w * (size_t)h;
    buf = malloc(n * bps * (size_t)np);
    if (buf == NULL) {
        eigcal_set_err(err, errlen, "%s: out of memory", path);
        return -ENOMEM;
    }
    for (i = 0; i < n; i++) {
        for (c = 0; c < np; c++) {
            double v = (double)planes[c]->data[i];
            unsigned q;
            unsigned char *o = buf + (i * (size_t)np + (size_t)c) * bps;
            if (v != v) {
                eigcal_set_err(err, errlen, "%s: pixel (%lu, %lu) is NaN", path,
                               (unsigned long)(i % (size_t)w), (unsigned long)(i / (size_t)w));
                free(buf);
                return -EINVAL;
            }
            v = v < 0.0 ? 0.0 : v > 1.0 ? 1.0 : v;
            q = (unsigned)floor(v * maxv + 0.5);
            if (depth == 16) {
                o[0] = (unsigned char)(q >> 8);
                o[1] = (unsigned char)(q & 0xffu);
            } else {
                o[0] = (unsigned char)q;
            }
        }
    }
    return png_store(path, w, h, np == 3 ? PNG_COLOR_TYPE_RGB : PNG_COLOR_TYPE_GRAY, depth, buf,
                     (size_t)w * bps * (size_t)np, err, errlen);
}

static int write_gray(const char *path, const struct eigcal_grayf *img, int depth, char *err,
                      size_t errlen)
{
    const struct eigcal_grayf *planes[1];
    planes[0] = img;
    if (img == NULL) {
        eigcal_set_err(err, errlen, "%s: invalid image to write", path != NULL ? path : "(null)");
        return -EINVAL;
    }
    return write_planes(path, planes, 1, depth, err, errlen);
}

int eigcal_png_write_rgbf(const char *path, const struct eigcal_grayf rgb[3], int bits,
                          char *err, size_t errlen)
{
    const struct eigcal_grayf *planes[3];
    if (rgb == NULL || (bits != 8 && bits != 16)) {
        eigcal_set_err(err, errlen, "%s: invalid image to write", path != NULL ? path : "(null)");
        return -EINVAL;
    }
    planes[0] = &rgb[0];
    planes[1] = &rgb[1];
    planes[2] = &rgb[2];
    return write_planes(path, planes, 3, bits, err, errlen);
}

int eigcal_png_write_gray16(const char *path, const struct eigcal_grayf *img, char *err,
                            size_t errlen)
{
    return write_gray(path, img, 16, err, errlen);
}

int eigcal_png_write_gray8(const char *path, const struct eigcal_grayf *img, char *err,
                           size_t errlen)
{
    return write_gray(path, img, 8, err, errlen);
}
