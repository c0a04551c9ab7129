/*
 * host/io/png_io.h: PNG reading and writing through libpng (host only).
 *
 *   struct eigcal_grayf g;
 *   char err[512];
 *   if (eigcal_png_read_gray("frame.png", &g, err, sizeof err) != 0) {
 *       fprintf(stderr, "eigcal-extract: error: %s\n", err);
 *       return 1;
 *   }
 *   float v = g.data[(size_t)y * (size_t)g.width + (size_t)x];   (0..1)
 *   eigcal_grayf_free(&g);
 *
 * Images here are OWNED buffers (allocated by the reader, released with the _free
 * functions); a struct that was freed or never filled has data == NULL and may be freed
 * again. Pixel (x, y) is column x, row y, row 0 at the top (the project's pixel convention).
 *
 * Every function returns 0 on success and a negative errno on failure (host/util/errors.h):
 * -EINVAL for a file that is not a usable PNG (not a regular file, bad signature, corrupt or
 * truncated data, an unsupported layout, too large) or a bad argument, -ENOMEM, the -errno
 * of open or of the atomic write (-ENOENT for a missing file), -EIO when libpng fails to
 * write. On failure err (if not NULL and
 * errlen > 0) receives a NUL-terminated English message that names the file and the cause,
 * e.g. "frame.png: not a PNG file" or "frame.png: IDAT: CRC error", and the output image is
 * left empty (data == NULL): nothing leaks. Images wider or taller than
 * EIGCAL_PNG_MAX_DIM, larger than EIGCAL_PNG_MAX_PIXELS pixels, or whose decoded samples
 * (width x height x channels x bytes per sample) exceed EIGCAL_PNG_MAX_BYTES are refused
 * from the header, before any pixel is decoded or any image memory is allocated (a PNG of
 * a few hundred bytes can announce gigapixels). The file must be a regular file.
 *
 * Writers are atomic: the image goes to a temporary file in the same directory, is
 * fsync'ed and renamed over PATH, so a failure never leaves a partial PATH behind.
 */
#ifndef EIGCAL_HOST_PNG_IO_H
#define EIGCAL_HOST_PNG_IO_H

#include <stddef.h>

#include "eigcal/remap.h"

#define EIGCAL_PNG_MAX_DIM 32768                  /* largest width or height accepted */
#define EIGCAL_PNG_MAX_PIXELS (64L * 1024 * 1024)  /* largest width * height accepted */
/* Largest decoded image read, in bytes: 256 MiB, a 64-megapixel RGB image of 8-bit samples
 * or 8 Mpx of 16-bit RGBA; the grey float image made from it adds 4 bytes a pixel. */
#define EIGCAL_PNG_MAX_BYTES (256L * 1024 * 1024)

/* A grey image of floats, row-major with stride = width, values 0..1 (0 black, 1 the
 * largest value the file's bit depth can store). */
struct eigcal_grayf {
    int width, height;
    float *data; /* width * height floats, owned */
};

/* An 8-bit image: channels 1 (grey), 3 (RGB) or 4 (RGBA), interleaved; row y starts at
 * data + y * stride (stride >= width * channels bytes). */
struct eigcal_img8 {
    int width, height, channels;
    size_t stride;       /* bytes per row */
    unsigned char *data; /* height * stride bytes, owned */
};

/* The core's non-owning view of im (eigcal/remap.h), for the remap functions: the one place
 * the owning host image becomes a struct eigcal_image8. */
static inline struct eigcal_image8 eigcal_img8_view(const struct eigcal_img8 *im)
{
    struct eigcal_image8 v;
    v.width = im->width;
    v.height = im->height;
    v.channels = im->channels;
    v.stride = (ptrdiff_t)im->stride;
    v.data = im->data;
    return v;
}

/* The size of a PNG (and *colour, may be NULL: 1 for RGB, RGBA or palette) from its header
 * alone, nothing decoded: what a tool checks before it allocates for the image. The same
 * errors as the readers for a file that is not a PNG or too large; a PNG damaged after its
 * header passes here and fails the read. */
int eigcal_png_size(const char *path, int *width, int *height, int *colour, char *err,
                    size_t errlen);

/* Read any PNG (bit depth 1, 2, 4, 8 or 16; grey, grey+alpha, RGB, RGBA or palette;
 * interlaced or not) as luminance: Y = 0.299 R + 0.587 G + 0.114 B of the stored values,
 * scaled to 0..1 by the bit depth (low bit depths are scaled so their maximum is 1). No
 * gamma or colour-profile conversion is applied; alpha and tRNS are ignored; 16-bit
 * samples keep their full precision. img is overwritten (not freed first). */
int eigcal_png_read_gray(const char *path, struct eigcal_grayf *img, char *err, size_t errlen);

/* The same with a choice of what a colour PNG gives: channel EIGCAL_PNG_LUMA (-1) the
 * luminance above, 0, 1 or 2 its red, green or blue samples alone (a grey PNG gives its grey
 * whatever the channel). *colour (may be NULL) is set to 1 when the PNG holds colour (RGB,
 * RGBA or palette), else 0. -EINVAL also for a channel outside -1..2. */
#define EIGCAL_PNG_LUMA (-1)
int eigcal_png_read_channel(const char *path, int channel, struct eigcal_grayf *img,
                            int *colour, char *err, size_t errlen);

/* Read any PNG as 8-bit samples (16-bit samples are reduced by rounding v / 257).
 * channels_wanted: 0 = as stored without alpha (1 for grey, 3 for RGB and palette),
 * 1 = grey (the luminance above, rounded), 3 = RGB (grey replicated). Alpha is dropped.
 * The result has stride = width * channels. Any other channels_wanted is an error. */
int eigcal_png_read8(const char *path, int channels_wanted, struct eigcal_img8 *img, char *err,
                     size_t errlen);

/* Write an 8-bit image (channels 1, 3 or 4 -> grey, RGB, RGBA PNG), atomically. */
int eigcal_png_write8(const char *path, const struct eigcal_img8 *img, char *err, size_t errlen);

/* Write a grey float image as a 16-bit grey PNG, value round(clamp(v, 0, 1) * 65535),
 * atomically. NaN is an error. */
int eigcal_png_write_gray16(const char *path, const struct eigcal_grayf *img, char *err,
                            size_t errlen);

/* Write a grey float image as an 8-bit grey PNG, value round(clamp(v, 0, 1) * 255),
 * atomically. NaN is an error. */
int eigcal_png_write_gray8(const char *path, const struct eigcal_grayf *img, char *err,
                           size_t errlen);

/* Write three float planes (red, green, blue; the same size) as an RGB PNG of 8 or 16 bits
 * per sample, each round(clamp(v, 0, 1) * max), atomically. NaN is an error. */
int eigcal_png_write_rgbf(const char *path, const struct eigcal_grayf rgb[3], int bits,
                          char *err, size_t errlen);

/* Allocate a zeroed width x height grey image. 0, -EINVAL for bad sizes, or -ENOMEM. */
int eigcal_grayf_alloc(struct eigcal_grayf *img, int width, int height);
/* Allocate a zeroed image with stride = width * channels (channels 1, 3 or 4). 0, -EINVAL or
 * -ENOMEM. */
int eigcal_img8_alloc(struct eigcal_img8 *img, int width, int height, int channels);

/* Release the pixels and reset the struct to empty. NULL and empty images are fine. */
void eigcal_grayf_free(struct eigcal_grayf *img);
void eigcal_img8_free(struct eigcal_img8 *img);

#endif
