/*
 * The reference renderer (eigcal_remap_exact_u8): the exact map per pixel, in double.
 */
#include <math.h>
#include <stddef.h>
#include <stdint.h>

#include "eigcal/remap.h"
#include "core/view_internal.h"

int eigcal_remap_exact_u8(const struct eigcal_model *m, const struct eigcal_view *v,
                          const struct eigcal_view_bounds *b, const struct eigcal_image8 *src,
                          struct eigcal_image8 *dst, uint8_t fill)
{
    struct eigcal_view_bounds bb;
    int x, y, c, ch, rc;
    if (!m || !v || !b || !src || !dst || !src->data || !dst->data) return EIGCAL_EINVAL;
    ch = src->channels;
    if (ch < 1 || ch > 4 || dst->channels != ch) return EIGCAL_EINVAL;
    if (dst->width != v->width || dst->height != v->height) return EIGCAL_EINVAL;
    /* the image bound is the source actually given */
    bb = *b;
    bb.width = src->width;
    bb.height = src->height;
    for (y = 0; y < v->height; y++) {
        uint8_t *out = dst->data + (ptrdiff_t)y * dst->stride;
        for (x = 0; x < v->width; x++) {
            double sx, sy;
            uint8_t *o = out + (ptrdiff_t)x * ch;
            rc = eigcal_view_source_ext(m, v, &bb, (double)x, (double)y, &sx, &sy);
            if (rc == EIGCAL_ENONFINITE) return rc;
            if (rc != EIGCAL_OK) {
                for (c = 0; c < ch; c++) o[c] = fill;
                continue;
            }
            {
                const int ix = (int)floor(sx), iy = (int)floor(sy);
                const double fx = sx - (double)ix, fy = sy - (double)iy;
                const int ix1 = ix + 1 < src->width ? ix + 1 : ix;
                const int iy1 = iy + 1 < src->height ? iy + 1 : iy;
                const uint8_t *r0 = src->data + (ptrdiff_t)iy * src->stride;
                const uint8_t *r1 = src->data + (ptrdiff_t)iy1 * src->stride;
                for (c = 0; c < ch; c++) {
                    double val = (1.0 - fx) * (1.0 - fy) * (double)r0[ix * ch + c]
                               + fx * (1.0 - fy) * (double)r0[ix1 * ch + c]
                               + (1.0 - fx) * fy * (double)r1[ix * ch + c]
                               + fx * fy * (double)r1[ix1 * ch + c];
                    val = floor(val + 0.5);
                    o[c] = (uint8_t)(val < 0.0 ? 0.0 : (val > 255.0 ? 255.0 : val));
                }
            }
        }
    }
    return EIGCAL_OK;
}
