/*
 * Remap tables: the layout of every format (eigcal_remap_layout), building a table from
 * the lens model and a view (eigcal_remap_build, floating point: build on the host),
 * span tables and the measured error. The bit-level formats are in docs/remap-formats.md;
 * the runtime that reads them is remap_run.c.
 */
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "eigcal/remap.h"
#include "core/remap_internal.h"
#include "core/view_internal.h"

static const char *const format_names[EIGCAL_REMAP_FORMAT_COUNT] = {
    "float", "opencv", "mesh", "ti-ldc", "dw100", "mesh-cubic"
};

const char *eigcal_remap_format_name(int format)
{
    return format >= 0 && format < EIGCAL_REMAP_FORMAT_COUNT ? format_names[format] : NULL;
}

#ifndef EIGCAL_SMALL /* a parser for the host tools (see eigcal/eigcal.h) */
int eigcal_remap_format_from_name(const char *name)
{
    int i;
    if (!name) return -1;
    for (i = 0; i < EIGCAL_REMAP_FORMAT_COUNT; i++)
        if (strcmp(name, format_names[i]) == 0) return i;
    return -1;
}
#endif /* !EIGCAL_SMALL */

int eigcal_remap_layout(struct eigcal_remap_table *t, int format, int width, int height,
                        int mesh_log2)
{
    if (!t) return EIGCAL_EINVAL;
    memset(t, 0, sizeof *t);
    if (width <= 0 || height <= 0 || width > 32767 || height > 32767) return EIGCAL_EINVAL;
    t->format = format;
    t->width = width;
    t->height = height;
    t->mask_bytes = EIGCAL_MASK_BYTES(width, height);
    switch (format) {
    case EIGCAL_REMAP_FLOAT:
        t->cols = width;
        t->rows = height;
        t->stride = (size_t)width * 2u * sizeof(float);
        break;
    case EIGCAL_REMAP_OPENCV:
        t->frac_bits = EIGCAL_OPENCV_FRAC_BITS;
        t->cols = width;
        t->rows = height;
        t->stride = (size_t)width * 2u * sizeof(int16_t);
        t->frac_bytes = (size_t)width * (size_t)height * sizeof(uint16_t);
        break;
    case EIGCAL_REMAP_MESH:
    case EIGCAL_REMAP_MESH_CUBIC:
    case EIGCAL_REMAP_TI_LDC: {
        const int ldc = format == EIGCAL_REMAP_TI_LDC;
        if (mesh_log2 < 0 || mesh_log2 > EIGCAL_MESH_MAX_LOG2) return EIGCAL_EINVAL;
        t->mesh_log2 = mesh_log2;
        t->frac_bits = ldc ? EIGCAL_TI_LDC_FRAC_BITS : EIGCAL_MESH_FRAC_BITS;
        t->cols = ldc ? EIGCAL_HW_MESH_COLS(width, mesh_log2) : EIGCAL_MESH_COLS(width, mesh_log2);
        t->rows = ldc ? EIGCAL_HW_MESH_COLS(height, mesh_log2) : EIGCAL_MESH_ROWS(height, mesh_log2);
        /* LDC: 4 bytes per entry, each row padded to the 16-byte alignment it requires */
        t->stride = ldc ? ((size_t)t->cols * 4u + 15u) / 16u * 16u
                        : (size_t)t->cols * 2u * sizeof(int32_t);
        break;
    }
    case EIGCAL_REMAP_DW100:
        t->mesh_log2 = EIGCAL_DW100_LOG2;
        t->frac_bits = EIGCAL_DW100_FRAC_BITS;
        t->cols = EIGCAL_HW_MESH_COLS(width, EIGCAL_DW100_LOG2);
        t->rows = EIGCAL_HW_MESH_COLS(height, EIGCAL_DW100_LOG2);
        t->stride = (size_t)t->cols * sizeof(uint32_t);
        break;
    default:
        memset(t, 0, sizeof *t);
        return EIGCAL_EINVAL;
    }
    t->map_bytes = t->stride * (size_t)t->rows;
    return EIGCAL_OK;
}

static int is_mesh(int format)
{
    return format == EIGCAL_REMAP_MESH || format == EIGCAL_REMAP_TI_LDC
        || format == EIGCAL_REMAP_DW100 || format == EIGCAL_REMAP_MESH_CUBIC;
}

static long lround_clamp(double v, long lo, long hi)
{
    double r = floor(v + 0.5);
    if (!(r >= (double)lo)) return lo; /* also NaN */
    if (r > (double)hi) return hi;
    return (long)r;
}

static void mask_set(uint8_t *mask, int w, int x, int y, int valid)
{
    uint8_t *b = mask + (size_t)y * EIGCAL_MASK_STRIDE(w) + (size_t)x / 8u;
    uint8_t bit = (uint8_t)(1u << (x & 7));
    if (valid) *b = (uint8_t)(*b | bit);
    else *b = (uint8_t)(*b & (uint8_t)~bit);
}

/* Store one mesh node of source point (sx, sy) for node (i, j) at output (px, py). */
static void put_node(struct eigcal_remap_table *t, void *map, int i, int j, int px, int py,
                     double sx, double sy)
{
    uint8_t *row = (uint8_t *)map + (size_t)j * t->stride;
    if (t->format == EIGCAL_REMAP_MESH || t->format == EIGCAL_REMAP_MESH_CUBIC) {
        int32_t *n = (int32_t *)(void *)row + 2 * i;
        n[0] = (int32_t)lround_clamp(sx * 256.0, -MESH_CLAMP, MESH_CLAMP);
        n[1] = (int32_t)lround_clamp(sy * 256.0, -MESH_CLAMP, MESH_CLAMP);
    } else if (t->format == EIGCAL_REMAP_TI_LDC) {
        int16_t *n = (int16_t *)(void *)row + 2 * i;
        n[0] = (int16_t)lround_clamp((sx - (double)px) * 8.0, -32768L, 32767L);
        n[1] = (int16_t)lround_clamp((sy - (double)py) * 8.0, -32768L, 32767L);
    } else {
        uint32_t *n = (uint32_t *)(void *)row + i;
        uint32_t qx = (uint32_t)lround_clamp(sx * 16.0, 0L, 65535L);
        uint32_t qy = (uint32_t)lround_clamp(sy * 16.0, 0L, 65535L);
        *n = (qy << 16) | qx;
    }
}

/* The (extended) map at output point (x, y), for mesh nodes: always some point. */
static void mesh_point(const struct eigcal_model *m, const struct eigcal_view *v,
                       const struct eigcal_view_bounds *b, double x, double y, double *sx,
                       double *sy)
{
    int rc = eigcal_view_source_ext(m, v, b, x, y, sx, sy);
    if (rc != EIGCAL_OK && rc != EIGCAL_EDOMAIN) {
        /* e.g. an equirectangular node past the pole: use the nearest pixel of the view */
        double cx = x < (double)(v->width - 1) ? x : (double)(v->width - 1);
        double cy = y < (double)(v->height - 1) ? y : (double)(v->height - 1);
        rc = eigcal_view_source_ext(m, v, b, cx, cy, sx, sy);
        if (rc != EIGCAL_OK && rc != EIGCAL_EDOMAIN) *sx = *sy = 0.0;
    }
}

/* Bilinear interpolation between exact nodes errs most at the cell centres, all with the
 * sign of the map's curvature (for f = x^2 the centre is h^2/4 too high and the nodes
 * exact). Moving every node by half the mean centre error of its cells spreads that error
 * evenly over nodes and centres, which about halves the largest error for the same memory.
 * Only the project's own MESH does this: the hardware tables keep exact node values. */
static void mesh_correction(const struct eigcal_remap_table *t, const struct eigcal_model *m,
                            const struct eigcal_view *v, const struct eigcal_view_bounds *b,
                            int i, int j, double *cx, double *cy)
{
    int di, dj, n = 0;
    double ex = 0.0, ey = 0.0;
    for (dj = -1; dj <= 0; dj++)
        for (di = -1; di <= 0; di++) {
            int ci = i + di, cj = j + dj, k;
            double x0, x1, y0, y1, sx = 0.0, sy = 0.0, px, py, mx, my;
            if (ci < 0 || cj < 0 || ci >= t->cols - 1 || cj >= t->rows - 1) continue;
            x0 = (double)node_pos(t, ci, t->width);
            x1 = (double)node_pos(t, ci + 1, t->width);
            y0 = (double)node_pos(t, cj, t->height);
            y1 = (double)node_pos(t, cj + 1, t->height);
            for (k = 0; k < 4; k++) { /* the corners (x0, y0), (x1, y0), (x0, y1), (x1, y1) */
                mesh_point(m, v, b, k & 1 ? x1 : x0, k & 2 ? y1 : y0, &px, &py);
                sx += px;
                sy += py;
            }
            mesh_point(m, v, b, 0.5 * (x0 + x1), 0.5 * (y0 + y1), &mx, &my);
            ex += mx - 0.25 * sx;
            ey += my - 0.25 * sy;
            n++;
        }
    *cx = n ? 0.5 * ex / (double)n : 0.0;
    *cy = n ? 0.5 * ey / (double)n : 0.0;
}

int eigcal_remap_build(struct eigcal_remap_table *t, const struct eigcal_model *m,
                       const struct eigcal_view *v, const struct eigcal_view_bounds *b,
                       void *map, uint16_t *frac, uint8_t *mask)
{
    int x, y, rc;
    double sx, sy;
    if (!t || !m || !v || !b || !map) return EIGCAL_EINVAL;
    if (t->width != v->width || t->height != v->height) return EIGCAL_EINVAL;
    if (t->format < 0 || t->format >= EIGCAL_REMAP_FORMAT_COUNT) return EIGCAL_EINVAL;
    if (t->format == EIGCAL_REMAP_OPENCV && !frac) return EIGCAL_EINVAL;
    rc = eigcal_model_check(m);
    if (rc) return rc;
    t->src_width = b->width;
    t->src_height = b->height;
    t->map = map;
    t->frac = t->format == EIGCAL_REMAP_OPENCV ? frac : NULL;
    t->mask = mask;
    t->spans = NULL;
    t->span_runs = 0;
    if (mask) memset(mask, 0, t->mask_bytes);

    if (is_mesh(t->format)) {
        int i, j;
        for (j = 0; j < t->rows; j++) {
            int py = node_pos(t, j, t->height);
            for (i = 0; i < t->cols; i++) {
                int px = node_pos(t, i, t->width);
                mesh_point(m, v, b, (double)px, (double)py, &sx, &sy);
                if (t->format == EIGCAL_REMAP_MESH) {
                    double cx, cy;
                    mesh_correction(t, m, v, b, i, j, &cx, &cy);
                    sx += cx;
                    sy += cy;
                }
                put_node(t, map, i, j, px, py, sx, sy);
            }
        }
        if (mask) {
            for (y = 0; y < t->height; y++)
                for (x = 0; x < t->width; x++) {
                    rc = eigcal_view_source_ext(m, v, b, (double)x, (double)y, &sx, &sy);
                    if (rc == EIGCAL_ENONFINITE) return rc;
                    mask_set(mask, t->width, x, y, rc == EIGCAL_OK);
                }
        }
        return EIGCAL_OK;
    }

    for (y = 0; y < t->height; y++) {
        for (x = 0; x < t->width; x++) {
            size_t k = (size_t)y * (size_t)t->width + (size_t)x;
            int ok;
            rc = eigcal_view_source_ext(m, v, b, (double)x, (double)y, &sx, &sy);
            if (rc == EIGCAL_ENONFINITE) return rc;
            ok = rc == EIGCAL_OK;
            if (t->format == EIGCAL_REMAP_FLOAT) {
                float *f = (float *)map + 2 * k;
                f[0] = ok ? (float)sx : -1.0f;
                f[1] = ok ? (float)sy : -1.0f;
            } else {
                int16_t *xy = (int16_t *)map + 2 * k;
                long qx = lround_clamp(sx * 32.0, -1048576L, 1048575L);
                long qy = lround_clamp(sy * 32.0, -1048576L, 1048575L);
                long ix = (long)floor_div((int32_t)qx, 32), iy = (long)floor_div((int32_t)qy, 32);
                if (ix < -32768L || ix > 32767L || iy < -32768L || iy > 32767L) ok = 0;
                if (ok) {
                    xy[0] = (int16_t)ix;
                    xy[1] = (int16_t)iy;
                    frac[k] = (uint16_t)(((qy - iy * 32) << 5) | (qx - ix * 32));
                } else {
                    xy[0] = -1;
                    xy[1] = -1;
                    frac[k] = 0;
                }
            }
            if (mask) mask_set(mask, t->width, x, y, ok);
        }
    }
    return EIGCAL_OK;
}

int eigcal_remap_build_spans(struct eigcal_remap_table *t, int k, uint16_t *spans)
{
    int x, y, r;
    if (!t || !t->mask || !spans || t->width > 65535 || k < 1 || k > EIGCAL_MAX_SPAN_RUNS)
        return EIGCAL_EINVAL;
    for (y = 0; y < t->height; y++) {
        uint16_t *row = spans + (size_t)2 * (size_t)k * (size_t)y;
        int runs = 0, prev = 0;
        for (r = 0; r < 2 * k; r++) row[r] = 0;
        for (x = 0; x < t->width; x++) {
            int c = EIGCAL_MASK_GET(t->mask, t->width, x, y);
            if (c && !prev) {
                if (runs == k) return EIGCAL_EFORMAT;
                row[2 * runs] = (uint16_t)x;
                runs++;
            }
            if (c) row[2 * runs - 1] = (uint16_t)(x + 1);
            prev = c;
        }
    }
    t->spans = spans;
    t->span_runs = k;
    return EIGCAL_OK;
}

#ifndef EIGCAL_SMALL /* a report for the host tools (see eigcal/eigcal.h) */
int eigcal_remap_measure(const struct eigcal_remap_table *t, const struct eigcal_model *m,
                         const struct eigcal_view *v, const struct eigcal_view_bounds *b,
                         int step, struct eigcal_remap_error *e)
{
    int x, y, rc, valid;
    double sum = 0.0, mx = 0.0, ex, ey, tx, ty;
    long n = 0;
    if (!t || !m || !v || !b || !e) return EIGCAL_EINVAL;
    if (t->width != v->width || t->height != v->height) return EIGCAL_EINVAL;
    if (step < 1) step = 1;
    for (y = 0; y < t->height; y += step)
        for (x = 0; x < t->width; x += step) {
            rc = eigcal_view_source_ext(m, v, b, (double)x, (double)y, &ex, &ey);
            if (rc == EIGCAL_ENONFINITE) return rc;
            if (rc != EIGCAL_OK) continue;
            rc = eigcal_remap_lookup(t, x, y, &tx, &ty, &valid);
            if (rc) return rc;
            if (!valid) continue;
            tx -= ex;
            ty -= ey;
            tx = tx * tx + ty * ty;
            sum += tx;
            if (tx > mx) mx = tx;
            n++;
        }
    e->count = n;
    e->max_px = sqrt(mx);
    e->rms_px = n > 0 ? sqrt(sum / (double)n) : 0.0;
    return EIGCAL_OK;
}
#endif /* !EIGCAL_SMALL */
