/*
 * host/capture/jpeg_write.h: an 8-bit image as a baseline JPEG file (libjpeg-turbo, the
 * dependency this folder already has for Motion-JPEG cameras), for eigcal-rectify's .jpg
 * and .jpeg outputs.
 *
 *   char err[512];
 *   if (eigcal_jpeg_write8("view.jpg", &img, 90, err, sizeof err) != 0) ... print err
 *
 * Grey (1 channel) and RGB (3 channels) images; quality 1..100 (libjpeg's scale, 4:2:0
 * chroma below 90, 4:4:4 from 90). The file is written atomically (host/util/atomic.h).
 * Returns 0, or -EINVAL (channels, size or quality), -ENOMEM, -EIO (the encoder failed) or
 * the write's -errno, with err filled.
 */
#ifndef EIGCAL_HOST_JPEG_WRITE_H
#define EIGCAL_HOST_JPEG_WRITE_H

#include <stddef.h>
#include "host/io/png_io.h"

#define EIGCAL_JPEG_DEFAULT_QUALITY 90

int eigcal_jpeg_write8(const char *path, const struct eigcal_img8 *img, int quality, char *err,
                       size_t errlen);

#endif
