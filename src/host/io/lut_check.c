/*
 * eigcal-lut's checks of a table before it is written (host/io/lut_check.h).
 *
 * The table check decodes every output pixel the way the runtime does
 * (eigcal_remap_lookup) and compares it with eigcal_view_source, so it sees what a firmware
 * would draw. It runs in one pass: the error of a pixel does not depend on the mask, so the
 * statistics before and after masking are gathered together.
 */
#include "host/io/lut_check.h"
#include "host/util/atomic.h"
#include "host/util/errors.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

int eigcal_lut_check_table(const struct eigcal_remap_table *t, uint8_t *mask,
                           const struct eigcal_model *m, const struct eigcal_view *v,
                           const struct eigcal_view_bounds *b, double max_error, int clear,
                           struct eigcal_lut_check *out)
{
    double sum0 = 0.0, max0 = 0.0, sum1 = 0.0, max1 = 0.0, tol2;
    long n0 = 0, n1 = 0, over = 0, masked = 0;
    size_t stride;
    int x, y, rc;
    if (!t || !mask || !m || !v || !b || !out || !(max_error >= 0.0) || !isfinite(max_error))
        return -EINVAL;
    if (t->width != v->width || t->height != v->height || !t->map) return -EINVAL;
    stride = EIGCAL_MASK_STRIDE(t->width);
    tol2 = max_error * max_error;
    for (y = 0; y < t->height; y++) {
        uint8_t *row = mask + (size_t)y * stride;
        for (x = 0; x < t->width; x++) {
            double ex, ey, sx, sy, d2;
            if (!((row[x / 8] >> (x & 7)) & 1)) continue;
            rc = eigcal_view_source(m, v, b, (double)x, (double)y, &ex, &ey);
            if (rc == EIGCAL_ENONFINITE) return -EINVAL;
            if (rc != EIGCAL_OK) continue;
            rc = eigcal_remap_lookup(t, x, y, &sx, &sy, NULL);
            if (rc) return eigcal_host_errno(rc);
            sx -= ex;
            sy -= ey;
            d2 = sx * sx + sy * sy;
            if (!isfinite(d2)) return -EINVAL;
            sum0 += d2;
            if (d2 > max0) max0 = d2;
            n0++;
            if (d2 > tol2) {
                over++;
                if (clear) {
                    row[x / 8] = (uint8_t)(row[x / 8] & ~(1u << (x & 7)));
                    masked++;
                    continue;
                }
            }
            sum1 += d2;
            if (d2 > max1) max1 = d2;
            n1++;
        }
    }
    out->max_error = max_error;
    out->before.count = n0;
    out->before.max_px = sqrt(max0);
    out->before.rms_px = n0 > 0 ? sqrt(sum0 / (double)n0) : 0.0;
    out->after.count = n1;
    out->after.max_px = sqrt(max1);
    out->after.rms_px = n1 > 0 ? sqrt(sum1 / (double)n1) : 0.0;
    out->over = over;
    out->masked = masked;
    return 0;
}

/* DW100 limits from the Linux driver (drivers/media/platform/nxp/dw100/dw100.c). */
#define DW100_MIN_W 176
#define DW100_MIN_H 144
#define DW100_MAX_W 4096
#define DW100_MAX_H 3072
#define DW100_ALIGN 8
/* TI LDC register field limits (SPRUJB3, LDC_CORE_MESH_FRSZ, LDC_CORE_MESH_OFST). */
#define TI_LDC_MAX_SIDE 16383
#define TI_LDC_MAX_PITCH 65535u

static int dw100_size(const char *what, int w, int h, char *err, size_t errlen)
{
    if (w < DW100_MIN_W || h < DW100_MIN_H || w > DW100_MAX_W || h > DW100_MAX_H) {
        eigcal_set_err(err, errlen, "the DW100 takes %s images of %dx%d to %dx%d px; this "
                       "one is %dx%d", what, DW100_MIN_W, DW100_MIN_H, DW100_MAX_W,
                       DW100_MAX_H, w, h);
        return -EINVAL;
    }
    if (w % DW100_ALIGN || h % DW100_ALIGN) {
        eigcal_set_err(err, errlen, "the DW100 takes %s widths and heights in steps of %d px; "
                       "%dx%d is not (use e.g. %dx%d)", what, DW100_ALIGN, w, h,
                       w / DW100_ALIGN * DW100_ALIGN, h / DW100_ALIGN * DW100_ALIGN);
        return -EINVAL;
    }
    return 0;
}

int eigcal_lut_check_device(int format, int width, int height, int src_width,
                            int src_height, int mesh_log2, char *err, size_t errlen)
{
    if (format == EIGCAL_REMAP_DW100) {
        if (dw100_size("output", width, height, err, errlen)) return -EINVAL;
        if (dw100_size("source", src_width, src_height, err, errlen)) return -EINVAL;
    } else if (format == EIGCAL_REMAP_TI_LDC) {
        size_t pitch;
        if (width > TI_LDC_MAX_SIDE || height > TI_LDC_MAX_SIDE) {
            eigcal_set_err(err, errlen, "TI LDC output frames are at most %d px a side "
                           "(LDC_CORE_MESH_FRSZ); this one is %dx%d", TI_LDC_MAX_SIDE, width,
                           height);
            return -EINVAL;
        }
        if (src_width > TI_LDC_MAX_SIDE || src_height > TI_LDC_MAX_SIDE) {
            eigcal_set_err(err, errlen, "TI LDC input frames are at most %d px a side; the "
                           "source is %dx%d", TI_LDC_MAX_SIDE, src_width, src_height);
            return -EINVAL;
        }
        if (mesh_log2 < 0 || mesh_log2 > 7) {
            eigcal_set_err(err, errlen, "TI LDC subsamples its mesh by 2^0 to 2^7 "
                           "(LDC_CORE_MESHTABLE_CFG M); --mesh-log2 %d is not", mesh_log2);
            return -EINVAL;
        }
        pitch = ((size_t)EIGCAL_HW_MESH_COLS(width, mesh_log2) * 4u + 15u) / 16u * 16u;
        if (pitch > TI_LDC_MAX_PITCH) {
            eigcal_set_err(err, errlen, "a TI LDC mesh row of %zu bytes exceeds the %u-byte "
                           "pitch LDC_CORE_MESH_OFST can hold; use a larger --mesh-log2",
                           pitch, TI_LDC_MAX_PITCH);
            return -EINVAL;
        }
    }
    return 0;
}

size_t eigcal_lut_table_bytes(int format, int width, int height, int mesh_log2)
{
    struct eigcal_remap_table t;
    if (eigcal_remap_layout(&t, format, width, height, mesh_log2) != EIGCAL_OK) return 0;
    return t.map_bytes + t.frac_bytes + t.mask_bytes
           + EIGCAL_SPANS_BYTES(height, EIGCAL_MAX_SPAN_RUNS);
}

int eigcal_lut_parse_bytes(const char *s, size_t *out)
{
    size_t v = 0, mul = 1;
    const char *p = s;
    if (!s || !out || *s < '0' || *s > '9') return -EINVAL;
    for (; *p >= '0' && *p <= '9'; p++) {
        size_t d = (size_t)(*p - '0');
        if (v > ((size_t)-1 - d) / 10u) return -EINVAL;
        v = v * 10u + d;
    }
    if (*p == 'K' || *p == 'k') mul = (size_t)1 << 10;
    else if (*p == 'M') mul = (size_t)1 << 20;
    else if (*p == 'G') mul = (size_t)1 << 30;
    if (mul > 1) p++;
    if (*p != '\0' || v == 0 || v > (size_t)-1 / mul) return -EINVAL;
    *out = v * mul;
    return 0;
}

int eigcal_lut_check_model(const struct eigcal_model *m, int width, int height, char *err,
                           size_t errlen)
{
    const double side = (double)(width > height ? width : height);
    const double fmax = 100.0 * side;
    int k;
    if (!m || width <= 0 || height <= 0) {
        eigcal_set_err(err, errlen, "no model or image size");
        return -EINVAL;
    }
    if (!isfinite(m->f0) || !(m->f0 > 0.0) || m->f0 > fmax) {
        eigcal_set_err(err, errlen, "f0 = %g px is outside (0, %g] (100 times the image "
                       "side)", m->f0, fmax);
        return -EINVAL;
    }
    if (!isfinite(m->f) || !(m->f > 0.0) || m->f > fmax) {
        eigcal_set_err(err, errlen, "f = %g px is outside (0, %g] (100 times the image side)",
                       m->f, fmax);
        return -EINVAL;
    }
    if (!isfinite(m->u0) || m->u0 < -(double)width || m->u0 > 2.0 * width) {
        eigcal_set_err(err, errlen, "u0 = %g px is outside [%d, %d] (the image width on "
                       "either side of the image)", m->u0, -width, 2 * width);
        return -EINVAL;
    }
    if (!isfinite(m->v0) || m->v0 < -(double)height || m->v0 > 2.0 * height) {
        eigcal_set_err(err, errlen, "v0 = %g px is outside [%d, %d] (the image height on "
                       "either side of the image)", m->v0, -height, 2 * height);
        return -EINVAL;
    }
    for (k = 0; k < m->degree && k < EIGCAL_MAX_DEGREE; k++)
        if (!isfinite(m->a[k]) || fabs(m->a[k]) > 1e6) {
            eigcal_set_err(err, errlen, "a%d = %g is outside [-1e6, 1e6]", k + 1, m->a[k]);
            return -EINVAL;
        }
    return 0;
}

static int name_char(char c)
{
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9')
           || c == '.' || c == '_' || c == '+' || c == '-';
}

void eigcal_lut_sanitize_name(const char *path, char *out, size_t len)
{
    const char *base, *s;
    size_t n = 0;
    if (!out || len == 0) return;
    if (!path) path = "";
    /* the last component; a trailing '/' leaves the one before it */
    base = path;
    for (s = path; *s; s++)
        if (*s == '/' && s[1] != '\0' && s[1] != '/') base = s + 1;
    for (s = base; *s && *s != '/' && n + 1 < len; s++) out[n++] = name_char(*s) ? *s : '_';
    if (n == 0 && len > 1) out[n++] = '?';
    out[n] = '\0';
}

void eigcal_lut_sanitize_command(int argc, char *const *argv, char *out, size_t len)
{
    size_t n = 0;
    int i;
    if (!out || len == 0) return;
    out[0] = '\0';
    for (i = 0; i < argc && argv && argv[i]; i++) {
        const char *a = argv[i], *s, *base = a;
        for (s = a; *s; s++)
            if (*s == '/' && s[1] != '\0') base = s + 1;
        if (i > 0 && n + 1 < len) out[n++] = ' ';
        for (s = base; *s && n + 1 < len; s++) {
            unsigned char c = (unsigned char)*s;
            out[n++] = (c < 0x20 || c > 0x7e || c == '*' || c == '/' || c == '\\') ? '_'
                                                                                  : (char)c;
        }
    }
    out[n] = '\0';
}
