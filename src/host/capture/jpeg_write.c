/*
 * JPEG writing (host/capture/jpeg_write.h). The image is encoded into memory first and
 * written with one atomic write, so an encoder failure (libjpeg's error_exit, which must not
 * return: a longjmp here) leaves no file.
 */
#include "host/capture/jpeg_write.h"

#include "host/util/atomic.h"

#include <errno.h>
#include <setjmp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "host/capture/jpeg_jump.h"

void eigcal_jpeg_jump_fail(j_common_ptr c)
{
    struct eigcal_jpeg_jump *j = (struct eigcal_jpeg_jump *)c->err;
    longjmp(j->env, 1);
}

int eigcal_jpeg_write8(const char *path, const struct eigcal_img8 *img, int quality, char *err,
                       size_t errlen)
{
    struct jpeg_compress_struct c;
    struct eigcal_jpeg_jump jj;
    unsigned char *volatile out = NULL;
    unsigned char *buf = NULL;
    unsigned long len = 0;
    int y, rc;

    if (!path || !img || !img->data || img->width <= 0 || img->height <= 0
        || img->width > JPEG_MAX_DIMENSION || img->height > JPEG_MAX_DIMENSION
        || (img->channels != 1 && img->channels != 3)) {
        eigcal_set_err(err, errlen, "%s: JPEG takes grey or RGB images up to %ld px a side",
                       path ? path : "(null)", (long)JPEG_MAX_DIMENSION);
        return -EINVAL;
    }
    if (quality < 1 || quality > 100) {
        eigcal_set_err(err, errlen, "%s: JPEG quality %d is not in 1..100", path, quality);
        return -EINVAL;
    }
    c.err = jpeg_std_error(&jj.mgr);
    jj.mgr.error_exit = eigcal_jpeg_jump_fail;
    if (setjmp(jj.env) != 0) {
        jpeg_destroy_compress(&c);
        free(out);
        eigcal_set_err(err, errlen, "%s: the JPEG encoder failed", path);
        return -EIO;
    }
    jpeg_create_compress(&c);
    jpeg_mem_dest(&c, &buf, &len);
    c.image_width = (JDIMENSION)img->width;
    c.image_height = (JDIMENSION)img->height;
    c.input_components = img->channels;
    c.in_color_space = img->channels == 1 ? JCS_GRAYSCALE : JCS_RGB;
    jpeg_set_defaults(&c);
    jpeg_set_quality(&c, quality, TRUE);
    if (img->channels == 3 && quality >= 90) {
        c.comp_info[0].h_samp_factor = 1;
        c.comp_info[0].v_samp_factor = 1;
    }
    jpeg_start_compress(&c, TRUE);
    for (y = 0; y < img->height; y++) {
        JSAMPROW row = (JSAMPROW)(img->data + (size_t)y * img->stride);
        jpeg_write_scanlines(&c, &row, 1);
        out = buf; /* the destination may have grown: free the current buffer on failure */
    }
    jpeg_finish_compress(&c);
    out = buf;
    jpeg_destroy_compress(&c);
    rc = eigcal_atomic_write_buffer(path, out, (size_t)len, err, errlen);
    free(out);
    return rc;
}
