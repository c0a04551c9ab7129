/*
 * The integer runtime remap (eigcal_remap_u8) and the decoding it shares with
 * eigcal_remap_lookup.
 *
 * Every format is reduced, per output pixel, to one source coordinate in Q.8 (1/256 px):
 * the OpenCV layout exactly (its 1/32 px values shifted left by 3), the meshes by integer
 * bilinear (MESH_CUBIC: Catmull-Rom) interpolation of their nodes. One sampler then applies
 * 8-bit bilinear weights (sum 65536) and rounds to nearest. For the OpenCV layout this equals OpenCV's own 5-bit
 * kernel, (sum (32-fx)(32-fy) p + 512) >> 10, since every weight is 64 times OpenCV's.
 *
 * Integers only, and no right shift of a negative value (implementation-defined in C99):
 * floor division is spelled out, so the bytes are the same on every compiler and target.
 * Each output pixel is computed from its own coordinates alone, so any split into rows or
 * tiles gives the same bytes.
 *
 * Mesh interpolation is separable: first along y between the node rows (rounded to Q.8),
 * then along x; the products (differences up to 2^24 times steps up to 2^7) are formed in
 * 64 bits.
 *
 * What the arithmetic relies on (no overflow, no read outside the tables or the source),
 * for every table eigcal_remap_build makes and eigcal_remap_pack_view accepts (it checks
 * each element: remap_pack.c):
 *   - sizes: view and source 1..32767 px, cols/rows/stride/map_bytes from
 *     eigcal_remap_layout (cols, rows >= 2), so every node index formed (cells clamped to
 *     cols - 2, rows - 2) lies in the map, and (width + 2^7) * 2^8 < 2^24;
 *   - MESH, MESH_CUBIC nodes within +-MESH_CLAMP = +-2^22: node differences below 2^23,
 *     cubic column values below 1.6 * 2^22 (line plus 0.075 of two second differences)
 *     and border extensions clamped to +-2^22, so every Q.8 coordinate is below 2^24 in
 *     magnitude and every int32 sum or difference fits; 64-bit products stay below 2^40;
 *   - TI_LDC (int16 offsets) and DW100 (uint16 pairs), OPENCV (int16 integer parts, 5-bit
 *     fractions): any value gives a Q.8 coordinate below 2^24 in magnitude;
 *   - every coordinate is tested against the source actually given ([0, (w-1) 2^8] x
 *     [0, (h-1) 2^8]) before it is sampled; the fast paths test a whole cell or chunk at
 *     once, by bounds that hold because of the ranges above.
 *
 * Speed: the one-channel fast paths (remap_mesh_u8, remap_cubic_u8, remap_dense_u8) queue
 * the pixels whose 2x2 neighbourhood is known to lie inside the source in chunks and run
 * them in passes written for a vectoriser; everything else is tested pixel by pixel. On an
 * x86-64 host with AVX-512 the mesh paths sample those segments 16 pixels at a time in
 * registers instead (x86_mesh_segment, x86_cubic_segment; chosen at run time, the chunk
 * passes being the portable form). All give the bytes of the general path, which
 * tests/test_remap.c checks for each (test_remap_portable builds without the AVX-512 path).
 * Where the time went in the chunk passes (perf, bench_remap's 1280x800 front view, m = 4):
 * MESH 26% the gather of the 2x2 neighbourhoods, 22% their bilinear sums, 23% the
 * coordinates, 17% the per-cell set-up; MESH_CUBIC 20% gather, 16% sums, 28% the cubic
 * along x, 8% the column values, 20% per-cell set-up and tests. The AVX-512 path keeps
 * the coordinates and sums in registers and takes the neighbourhoods from rows loaded once
 * per 16 pixels where it can (the gather instruction is slow): 1.6x (MESH) and 1.5x
 * (MESH_CUBIC) faster there.
 */
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "eigcal/remap.h"
#include "core/remap_internal.h"

/* The x86-64 host fast path (AVX-512, chosen at run time): see remap_x86_ok. */
#if !defined(EIGCAL_SMALL) && !defined(EIGCAL_NO_HOST_SIMD) && defined(__x86_64__) \
    && defined(__GNUC__)
#define REMAP_X86 1
#include <immintrin.h>
#endif

/* floor(n / 2^k) for 0 <= k <= 40 and |n| < 2^40 (a result that fits 32 bits), without a
 * signed shift. */
static int32_t floor_shift(int64_t n, int k)
{
    const int64_t bias = (int64_t)1 << 40;
    return (int32_t)((int64_t)((uint64_t)(n + bias) >> k) - (bias >> k));
}

/* round(n / d) for d > 0, halves upwards (|n| < 2^38). The steps d are powers of two except
 * the last DW100 block; those take shifts. */
static int32_t round_div(int64_t n, int32_t d)
{
    int64_t q, num = 2 * n + d, den = 2 * (int64_t)d;
    if ((d & (d - 1)) == 0) {
        int k = 1;
        while ((1 << (k - 1)) < d) k++;
        return floor_shift(num, k);
    }
    q = num / den;
    if (num % den != 0 && num < 0) q--;
    return (int32_t)q;
}

/* a + round((b - a) s / d), a where d = 0 (a cell of zero width: the last DW100 block). */
static int32_t lerp_round(int32_t a, int32_t b, int s, int d)
{
    return d ? a + round_div((int64_t)(b - a) * s, d) : a;
}

/* Node (i, j) in Q.8. */
static void get_node(const struct eigcal_remap_table *t, int i, int j, int32_t *qx, int32_t *qy)
{
    const uint8_t *row = (const uint8_t *)t->map + (size_t)j * t->stride;
    if (t->format == EIGCAL_REMAP_MESH || t->format == EIGCAL_REMAP_MESH_CUBIC) {
        const int32_t *n = (const int32_t *)(const void *)row + 2 * i;
        *qx = n[0];
        *qy = n[1];
    } else if (t->format == EIGCAL_REMAP_TI_LDC) {
        const int16_t *n = (const int16_t *)(const void *)row + 2 * i;
        /* (position * 8 + offset) in Q.3, times 32 for Q.8 */
        *qx = ((int32_t)(i << t->mesh_log2) * 8 + n[0]) * 32;
        *qy = ((int32_t)(j << t->mesh_log2) * 8 + n[1]) * 32;
    } else {
        const uint32_t v = *((const uint32_t *)(const void *)row + i);
        *qx = (int32_t)(v & 0xffffu) * 16;
        *qy = (int32_t)(v >> 16) * 16;
    }
}

/* The vertical interpolation of one mesh cell at one output row: what every pixel of
 * that cell and row shares (the runtime computes it once per cell and row). */
struct cell_row {
    int i, y;           /* cell column and output row it is for; i = -1: empty */
    int x0, x1;         /* output x of the cell's left and right nodes */
    int32_t q[4];       /* left node x, y and right node x, y at row y */
};

static void cell_row_fill(const struct eigcal_remap_table *t, int i, int y, struct cell_row *c)
{
    int j = y >> t->mesh_log2, y0, y1, k;
    if (j > t->rows - 2) j = t->rows - 2;
    if (j < 0) j = 0;
    c->i = i;
    c->y = y;
    c->x0 = node_pos(t, i, t->width);
    c->x1 = node_pos(t, i + 1, t->width);
    y0 = node_pos(t, j, t->height);
    y1 = node_pos(t, j + 1, t->height);
    for (k = 0; k < 2; k++) { /* the left and the right node column */
        int32_t a[2], b[2];
        get_node(t, i + k, j, &a[0], &a[1]);
        get_node(t, i + k, j + 1, &b[0], &b[1]);
        c->q[2 * k] = lerp_round(a[0], b[0], y - y0, y1 - y0);
        c->q[2 * k + 1] = lerp_round(a[1], b[1], y - y0, y1 - y0);
    }
}

/* MESH_CUBIC: Catmull-Rom interpolation in integers. Between p1 (at s = 0) and p2 (at
 * s = T = 2^m) with the outer nodes p0 and p3, the Catmull-Rom cubic is the straight line
 * plus two second differences, p1 + t (p2 - p1) + w0(t) (p0 - 2 p1 + p2) + w3(t) (p1 - 2 p2
 * + p3) with t = s / T, w0 = -t (1-t)^2 / 2 and w3 = -t^2 (1-t) / 2. In Q.14:
 *   lin(s) = s 2^(14-m),  w0(s) = floor((-s (T-s)^2 2^14 + T^3) / (2 T^3)),
 *   w3(s) = floor((-s^2 (T-s) 2^14 + T^3) / (2 T^3)),
 *   q = p1 + floor((lin (p2-p1) + w0 (p0 - 2 p1 + p2) + w3 (p1 - 2 p2 + p3) + 2^13) / 2^14),
 * which keeps constant and linear maps exact whatever the rounding, and needs two
 * multiplies per pixel besides the running sum of the line. The map is interpolated along
 * y first, at every node column, then along x between those values; past the first and
 * the last node row or column the missing node is extended through the nearest three
 * (cubic_extend). The error falls as T^4 instead of bilinear's T^2: 0.0001 to 0.004 px
 * before rounding at T = 16 on 100 to 150 degree views of a 190-degree lens where MESH errs
 * 0.016 to 0.16 px; with the Q.8 rounding about 0.0075 px. */
#define CUBIC_ONE 16384
#define MESH_STEP_MAX (1 << EIGCAL_MESH_MAX_LOG2)

struct cubic_w {
    int32_t lin;
    int16_t w0, w3;
};

static struct cubic_w cubic_weight(int m, int s)
{
    /* s (T - s)^2 and s^2 (T - s) are below 2^21 (T <= 2^7): int32, then 64-bit for 2^14 */
    const int32_t T = (int32_t)1 << m, u = s * (T - s);
    const int64_t T3 = (int64_t)1 << (3 * m);
    struct cubic_w w;
    w.lin = s * (CUBIC_ONE >> m);
    w.w0 = (int16_t)floor_shift(T3 - (int64_t)(u * (T - s)) * CUBIC_ONE, 3 * m + 1);
    w.w3 = (int16_t)floor_shift(T3 - (int64_t)(u * s) * CUBIC_ONE, 3 * m + 1);
    return w;
}

/* p1 + the rounded cubic term (column or node values within 2^23). */
static int32_t cubic_1d(struct cubic_w w, int32_t p0, int32_t p1, int32_t p2, int32_t p3)
{
    /* the differences in 32 bits (below 2^26 for values within 2^23, which the node range
     * gives: see the top of the file; wrapping, not undefined, for any other table) */
    const int32_t d = (int32_t)((uint32_t)p2 - (uint32_t)p1);
    const int32_t s1 = (int32_t)((uint32_t)p0 - 2u * (uint32_t)p1 + (uint32_t)p2);
    const int32_t s2 = (int32_t)((uint32_t)p1 - 2u * (uint32_t)p2 + (uint32_t)p3);
    const int64_t e = (int64_t)w.lin * d + (int64_t)w.w0 * s1 + (int64_t)w.w3 * s2;
    /* floor((e + 2^13) / 2^14) for |e| < 2^61, without a signed shift or a division */
    const uint64_t bias = (uint64_t)1 << 61;
    return (int32_t)(p1 + ((int64_t)(((uint64_t)e + CUBIC_ONE / 2 + bias) >> 14)
                           - (int64_t)(bias >> 14)));
}

/* The missing outer nodes of a border cell p[0..3] (p[1], p[2] always present; n nodes
 * along the axis): quadratic extension through three nodes where there are three
 * (p(-1) = 3 p(0) - 3 p(1) + p(2)), which keeps the cubic's accuracy at the border, and
 * linear with only two; clamped to the Q.8 node range. */
static int32_t cubic_extend_one(int64_t a, int64_t b, int64_t c, int three)
{
    const int64_t e = three ? 3 * a - 3 * b + c : 2 * a - b;
    return (int32_t)(e < -MESH_CLAMP ? -MESH_CLAMP : e > MESH_CLAMP ? MESH_CLAMP : e);
}

static void cubic_extend(int32_t p[4], int first, int last, int n)
{
    if (first) p[0] = cubic_extend_one(p[1], p[2], p[3], n > 2 && !last);
    if (last) p[3] = cubic_extend_one(p[2], p[1], p[0], n > 2 && !first);
}

/* The node rows j-1 .. j+2 of a MESH_CUBIC table, NULL where a row is missing (extended). */
static void cubic_rows(const struct eigcal_remap_table *t, int j, const int32_t *r[4])
{
    int k;
    for (k = 0; k < 4; k++)
        r[k] = j - 1 + k >= 0 && j - 1 + k < t->rows
                   ? (const int32_t *)(const void *)((const uint8_t *)t->map
                                                     + (size_t)(j - 1 + k) * t->stride)
                   : NULL;
}

/* The cubic through p[0..3] at weights w, the missing first or last of n nodes extended. */
static int32_t cubic_seg(struct cubic_w w, int32_t p[4], int first, int last, int n)
{
    cubic_extend(p, first, last, n);
    return cubic_1d(w, p[0], p[1], p[2], p[3]);
}

/* Node column i interpolated along y (weights w) from the node rows r[0..3] of cubic_rows:
 * a missing first or last row extended (cubic_extend). */
static void cubic_column_rows(const int32_t *const r[4], int rows, struct cubic_w w, int i,
                              int32_t *vx, int32_t *vy)
{
    int32_t p[4];
    int a, k;
    for (a = 0; a < 2; a++) { /* x, then y */
        for (k = 0; k < 4; k++) p[k] = r[k] ? r[k][2 * i + a] : 0;
        *(a ? vy : vx) = cubic_seg(w, p, !r[0], !r[3], rows);
    }
}

/* The cell (i, j) and offsets (sx, sy) of output pixel (x, y): the cell index clamped so
 * that the last pixel falls on its far node (s = 2^m). */
static void cubic_cell(const struct eigcal_remap_table *t, int x, int y, int *i, int *j, int *sx,
                       int *sy)
{
    *i = x >> t->mesh_log2;
    *j = y >> t->mesh_log2;
    if (*i > t->cols - 2) *i = t->cols - 2;
    if (*j > t->rows - 2) *j = t->rows - 2;
    *sx = x - (*i << t->mesh_log2);
    *sy = y - (*j << t->mesh_log2);
}

/* The four column values around cell i at the pixel's row (missing columns extended at the
 * ends), then the cubic between them along x. */
static void cubic_coord(const struct eigcal_remap_table *t, int x, int y, int32_t *qx, int32_t *qy)
{
    const int32_t *rp[4];
    int32_t v[2][4] = { { 0, 0, 0, 0 }, { 0, 0, 0, 0 } };
    int i, j, sx, sy, k;
    struct cubic_w w;
    cubic_cell(t, x, y, &i, &j, &sx, &sy);
    w = cubic_weight(t->mesh_log2, sy);
    cubic_rows(t, j, rp);
    for (k = 0; k < 4; k++) {
        const int c = i - 1 + k;
        if (c >= 0 && c < t->cols) cubic_column_rows(rp, t->rows, w, c, &v[0][k], &v[1][k]);
    }
    w = cubic_weight(t->mesh_log2, sx);
    *qx = cubic_seg(w, v[0], i == 0, i + 2 >= t->cols, t->cols);
    *qy = cubic_seg(w, v[1], i == 0, i + 2 >= t->cols, t->cols);
}

/* The Q.8 source coordinate of output pixel (x, y) (inside the view). cache may be NULL;
 * it only saves work, the result is the same. */
static void coord_q8(const struct eigcal_remap_table *t, int x, int y, int32_t *qx, int32_t *qy,
                     struct cell_row *cache)
{
    if (t->format == EIGCAL_REMAP_OPENCV) {
        const int16_t *xy = (const int16_t *)t->map + 2 * ((size_t)y * (size_t)t->width + (size_t)x);
        const uint16_t f = t->frac[(size_t)y * (size_t)t->width + (size_t)x];
        *qx = ((int32_t)xy[0] * 32 + (int32_t)(f & 31u)) * 8;
        *qy = ((int32_t)xy[1] * 32 + (int32_t)((f >> 5) & 31u)) * 8;
    } else if (t->format == EIGCAL_REMAP_MESH_CUBIC) {
        cubic_coord(t, x, y, qx, qy);
    } else {
        struct cell_row local, *c = cache ? cache : &local;
        int i = x >> t->mesh_log2;
        if (i > t->cols - 2) i = t->cols - 2;
        if (i < 0) i = 0;
        if (!cache || c->i != i || c->y != y) cell_row_fill(t, i, y, c);
        *qx = lerp_round(c->q[0], c->q[2], x - c->x0, c->x1 - c->x0);
        *qy = lerp_round(c->q[1], c->q[3], x - c->x0, c->x1 - c->x0);
    }
}

/* The validity of output pixel (x, y) by the mask, else the spans, else 1. */
static int pixel_valid(const struct eigcal_remap_table *t, int x, int y)
{
    if (t->mask) return EIGCAL_MASK_GET(t->mask, t->width, x, y);
    if (t->spans) {
        const uint16_t *row = t->spans + (size_t)2 * (size_t)t->span_runs * (size_t)y;
        int r;
        for (r = 0; r < t->span_runs; r++)
            if (x >= row[2 * r] && x < row[2 * r + 1]) return 1;
        return 0;
    }
    return 1;
}

int eigcal_remap_lookup(const struct eigcal_remap_table *t, int x, int y, double *sx,
                        double *sy, int *valid)
{
    if (!t || !t->map || !sx || !sy) return EIGCAL_EINVAL;
    if (x < 0 || y < 0 || x >= t->width || y >= t->height) return EIGCAL_EINVAL;
    if (t->format == EIGCAL_REMAP_FLOAT) {
        const float *f = (const float *)t->map + 2 * ((size_t)y * (size_t)t->width + (size_t)x);
        *sx = (double)f[0];
        *sy = (double)f[1];
    } else {
        int32_t qx, qy;
        if (t->format == EIGCAL_REMAP_OPENCV && !t->frac) return EIGCAL_EINVAL;
        coord_q8(t, x, y, &qx, &qy, NULL);
        *sx = (double)qx / 256.0;
        *sy = (double)qy / 256.0;
    }
    if (valid) *valid = pixel_valid(t, x, y);
    return EIGCAL_OK;
}

/* The output size of a plane kind for a table of w x h. */
static void plane_size(int plane, int w, int h, int *pw, int *ph, int *lx, int *ly)
{
    *lx = plane == EIGCAL_PLANE_FULL ? 0 : 1;
    *ly = plane == EIGCAL_PLANE_420 ? 1 : 0;
    *pw = (w + (1 << *lx) - 1) >> *lx;
    *ph = (h + (1 << *ly) - 1) >> *ly;
}

/* The one-channel fast paths below are built on the host only: with EIGCAL_SMALL (the
 * firmware configuration, `make cross`) every table goes through the general per-pixel loop
 * of eigcal_remap_u8, which gives the same bytes (tests/test_remap.c compares the two on the
 * host with EIGCAL_SMALL set) in 5 KB less code. */
#ifndef EIGCAL_SMALL
/* Whether the mask bits of pixels [x, xe) of row y are all set. */
static int mask_run_set(const uint8_t *mask, int w, int x, int xe, int y)
{
    const size_t row = (size_t)y * (size_t)((w + 7) / 8);
    for (; x < xe && (x & 7); x++)
        if (!EIGCAL_MASK_GET(mask, w, x, y)) return 0;
    for (; x + 8 <= xe; x += 8)
        if (mask[row + (size_t)(x >> 3)] != 0xffu) return 0;
    for (; x < xe; x++)
        if (!EIGCAL_MASK_GET(mask, w, x, y)) return 0;
    return 1;
}

/* Clip [*x, *xe) to run r of output row y of t's span table. */
static void span_clip(const struct eigcal_remap_table *t, int y, int r, int *x, int *xe)
{
    const uint16_t *sp = t->spans + (size_t)2 * (size_t)t->span_runs * (size_t)y + 2 * r;
    if (sp[0] > *x) *x = sp[0];
    if (sp[1] < *xe) *xe = sp[1];
}

/* The sampler: bilinear with 8-bit weights at Q.8 point (qx, qy) inside the source,
 * neighbours clamped to the last row and column. */
static uint8_t sample_q8(const struct eigcal_image8 *src, int32_t qx, int32_t qy)
{
    const int ix = (int)(qx >> Q8), iy = (int)(qy >> Q8);
    const uint32_t fx = (uint32_t)(qx & 255), fy = (uint32_t)(qy & 255);
    const int ix1 = ix + 1 < src->width ? ix + 1 : ix;
    const uint8_t *r0 = src->data + (ptrdiff_t)iy * src->stride;
    const uint8_t *r1 = iy + 1 < src->height ? r0 + src->stride : r0;
    const uint32_t top = (256u - fx) * r0[ix] + fx * r0[ix1];
    const uint32_t bot = (256u - fx) * r1[ix] + fx * r1[ix1];
    return (uint8_t)(((256u - fy) * top + fy * bot + 32768u) >> 16);
}

/* Interior pixels are processed in chunks of up to MESH_CHUNK consecutive pixels of a row,
 * in three passes over small arrays (1.3 KB of stack): the coordinates (as the offset of the
 * 2x2 neighbourhood and two 8-bit fractions), then the neighbourhoods gathered, then the
 * bilinear sums. The first and the last pass have
 * no data-dependent access and no branch, so a compiler can vectorise them; only the
 * gather stays scalar. */
#define MESH_CHUNK 128

struct mesh_chunk {
    int n;                 /* pixels queued */
    int x;                 /* output x of the first */
    /* source offset of each 2x2 neighbourhood: needs stride * height <= 2^32 */
    uint32_t off[MESH_CHUNK];
    uint8_t fx[MESH_CHUNK], fy[MESH_CHUNK];
    uint16_t ab[MESH_CHUNK], cd[MESH_CHUNK];
};

/* Whether the chunked passes can take src: a positive stride, and every offset in 32 bits. */
static int chunk_stride_ok(const struct eigcal_image8 *src)
{
    return src->stride > 0 && (uint64_t)src->stride * (uint64_t)src->height <= UINT32_MAX;
}

/* Pixel j of a chunk at the Q.8 point (px, py): the offset of its 2x2 neighbourhood and
 * its two fractions (inlined into the vectorised loops). */
static inline void chunk_put(uint32_t *restrict off, uint8_t *restrict fx, uint8_t *restrict fy,
                             int j, uint32_t px, uint32_t py, uint32_t stride)
{
    off[j] = (py >> Q8) * stride + (px >> Q8);
    fx[j] = (uint8_t)px;
    fy[j] = (uint8_t)py;
}

/* Queue one mesh segment of n pixels whose every 2x2 neighbourhood lies inside the
 * source. Its running sums Q = q * 2^k + (d * tx + half) are then non-negative and below
 * 2^31 (q < 2^23, k <= 8), so 32-bit unsigned arithmetic gives them exactly and q = Q >> k
 * needs no bias. The sums are kept as running sums, not j * s: without a 32-bit vector
 * multiply (SSE2) that was 1.3x slower. */
static void mesh_chunk_add(struct mesh_chunk *c, int n, int k, uint32_t qx, uint32_t qy,
                           uint32_t sx, uint32_t sy, uint32_t stride)
{
    uint32_t *restrict const off = c->off + c->n;
    uint8_t *restrict const fx = c->fx + c->n;
    uint8_t *restrict const fy = c->fy + c->n;
    int j;
    for (j = 0; j < n; j++) {
        chunk_put(off, fx, fy, j, qx >> k, qy >> k, stride);
        qx += sx;
        qy += sy;
    }
    c->n += n;
}

/* Sample the queued pixels into out[c->x ...]. Each 2x2 neighbourhood is gathered as two
 * byte pairs; the bilinear sum is then formed as (256 - fy) ((256 - fx) a + fx b) +
 * fy ((256 - fx) c + fx d), whose row sums are at most 255 * 256 and fit 16 bits, and the
 * whole is the same integer as the sampler's (bit-identical output). */
static void mesh_chunk_flush(struct mesh_chunk *c, const struct eigcal_image8 *src,
                             uint8_t *out)
{
    const uint8_t *const sdata = src->data;
    const ptrdiff_t stride = src->stride;
    const int n = c->n;
    uint8_t *const o = out + c->x;
    int j;
    for (j = 0; j < n; j++) {
        const uint8_t *p = sdata + c->off[j], *q = p + stride;
        c->ab[j] = (uint16_t)(p[0] | p[1] << 8);
        c->cd[j] = (uint16_t)(q[0] | q[1] << 8);
    }
    for (j = 0; j < n; j++) {
        const uint16_t wx = c->fx[j], wy = c->fy[j], ab = c->ab[j], cd = c->cd[j];
        const uint16_t top = (uint16_t)((256 - wx) * (ab & 255) + wx * (ab >> 8));
        const uint16_t bot = (uint16_t)((256 - wx) * (cd & 255) + wx * (cd >> 8));
        /* as 16 x 16 -> 32-bit products, which SSE2 forms with pmullw/pmulhuw (it has no
         * 32-bit vector multiply): 14% off the mesh remap */
        const uint16_t wy0 = (uint16_t)(256 - wy);
        o[j] = (uint8_t)(((uint32_t)wy0 * (uint32_t)top + (uint32_t)wy * (uint32_t)bot + 32768u) >> 16);
    }
    c->n = 0;
}

#ifdef REMAP_X86
/* The AVX-512 path: one segment (a cell's pixels of one row, all sampling inside the source)
 * 16 pixels at a time, coordinates, gather and bilinear sum in registers, with no queue.
 * Same integers as the chunk passes (so the same bytes): the running sums become
 * q0 + j step (mod 2^32, as the sums are), the 2x2 neighbourhood is two 32-bit gathers,
 * row iy at off (bytes 0, 1; bytes 2, 3 lie before row iy + 1 ends, which exists) and row
 * iy + 1 at off + stride - 2 (bytes 2, 3; byte 0 lies at or after row iy's start,
 * stride >= 2), and the sum is (256 - fy) top + fy bot = 256 top + fy (bot - top). Gather
 * indices are signed, so this path needs stride * height < 2^31 (remap_x86_ok). */
#define X86_TARGET __attribute__((target("avx512f,avx512bw,avx512vbmi")))

/* Whether the AVX-512 path can take src on this CPU. */
static int remap_x86_ok(const struct eigcal_image8 *src)
{
    return src->stride >= 2 && (uint64_t)src->stride * (uint64_t)src->height < ((uint64_t)1 << 31)
           && __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw")
           && __builtin_cpu_supports("avx512vbmi");
}

/* Sample the 16 Q.8 points (px, py) (lanes in km) into o[0..15]. Their integer parts lie
 * in [ixlo, ixhi] x [iylo, iyhi] (inside the source with the 2x2 neighbourhood): when that
 * box is at most 62 px wide and 2 rows high, its rows are loaded once (64 bytes each,
 * masked to the box) and the neighbourhoods picked from them by byte permutes (VBMI),
 * else each is gathered from memory. */
X86_TARGET static inline void x86_sample16(const struct eigcal_image8 *src, __m512i px,
                                           __m512i py, __mmask16 km, uint8_t *o, int ixlo,
                                           int ixhi, int iylo, int iyhi)
{
    const __m512i b255 = _mm512_set1_epi32(255), zero = _mm512_setzero_si512();
    const __m512i ix = _mm512_srli_epi32(px, 8), iy = _mm512_srli_epi32(py, 8);
    const __m512i fx = _mm512_and_si512(px, b255), fy = _mm512_and_si512(py, b255);
    /* (256 - fx, fx) as 16-bit pairs: madd gives (256 - fx) a + fx b */
    const __m512i wx = _mm512_add_epi32(_mm512_set1_epi32(256),
                                        _mm512_sub_epi32(_mm512_slli_epi32(fx, 16), fx));
    __m512i ab, cd, top, bot, r;
    if (ixhi - ixlo <= 61 && iyhi - iylo <= 1) {
        /* the box's rows iylo .. iyhi + 1, bytes ixlo .. ixhi + 1; per lane the byte
         * indices (a, b) at bytes 0 and 2, into rows (0, 1) for the top, (1, 2) below */
        const uint8_t *p = src->data + (ptrdiff_t)iylo * src->stride + ixlo;
        const __mmask64 len = ((__mmask64)1 << (ixhi - ixlo + 2)) - 1;
        const __mmask64 even = (__mmask64)0x5555555555555555ull;
        const __m512i r0 = _mm512_maskz_loadu_epi8(len, p);
        const __m512i r1 = _mm512_maskz_loadu_epi8(len, p + src->stride);
        const __m512i r2 = iyhi > iylo ? _mm512_maskz_loadu_epi8(len, p + 2 * src->stride) : zero;
        const __m512i rel = _mm512_add_epi32(
            _mm512_slli_epi32(_mm512_sub_epi32(iy, _mm512_set1_epi32(iylo)), 6),
            _mm512_sub_epi32(ix, _mm512_set1_epi32(ixlo)));
        const __m512i idx = _mm512_add_epi32(_mm512_or_si512(rel, _mm512_slli_epi32(rel, 16)),
                                             _mm512_set1_epi32(1 << 16));
        ab = _mm512_maskz_permutex2var_epi8(even, r0, idx, r1);
        cd = _mm512_maskz_permutex2var_epi8(even, r1, idx, r2);
    } else {
        /* per 32-bit lane: bytes 0, 1 (a, b) or 2, 3 (c, d) widened to 16 bits */
        const __m512i lo = _mm512_broadcast_i32x4(_mm_setr_epi8(
            0, -128, 1, -128, 4, -128, 5, -128, 8, -128, 9, -128, 12, -128, 13, -128));
        const __m512i hi = _mm512_broadcast_i32x4(_mm_setr_epi8(
            2, -128, 3, -128, 6, -128, 7, -128, 10, -128, 11, -128, 14, -128, 15, -128));
        const uint32_t stride = (uint32_t)src->stride;
        const __m512i off = _mm512_add_epi32(
            _mm512_mullo_epi32(iy, _mm512_set1_epi32((int)stride)), ix);
        const __m512i g0 = _mm512_mask_i32gather_epi32(zero, km, off, src->data, 1);
        const __m512i g1 = _mm512_mask_i32gather_epi32(
            zero, km, _mm512_add_epi32(off, _mm512_set1_epi32((int)stride - 2)), src->data, 1);
        ab = _mm512_shuffle_epi8(g0, lo);
        cd = _mm512_shuffle_epi8(g1, hi);
    }
    top = _mm512_madd_epi16(ab, wx);
    bot = _mm512_madd_epi16(cd, wx);
    r = _mm512_add_epi32(_mm512_slli_epi32(top, 8),
                         _mm512_mullo_epi32(fy, _mm512_sub_epi32(bot, top)));
    r = _mm512_srli_epi32(_mm512_add_epi32(r, _mm512_set1_epi32(32768)), 16);
    _mm512_mask_cvtepi32_storeu_epi8(o, km, r);
}

/* The lanes of the first n (>= 1) of 16 pixels. */
static __mmask16 x86_lanes(int n)
{
    return n >= 16 ? (__mmask16)0xffffu : (__mmask16)((1u << n) - 1u);
}

/* mesh_chunk_add's segment sampled into o[0..n-1]. */
X86_TARGET static void x86_mesh_segment(const struct eigcal_image8 *src, uint8_t *o, int n,
                                        int k, uint32_t qx, uint32_t qy, uint32_t sx, uint32_t sy)
{
    const __m512i iota = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
    const __m128i shift = _mm_cvtsi32_si128(k);
    const __m512i stepx = _mm512_set1_epi32((int)(sx * 16u)), stepy = _mm512_set1_epi32((int)(sy * 16u));
    __m512i ax = _mm512_add_epi32(_mm512_set1_epi32((int)qx),
                                  _mm512_mullo_epi32(iota, _mm512_set1_epi32((int)sx)));
    __m512i ay = _mm512_add_epi32(_mm512_set1_epi32((int)qy),
                                  _mm512_mullo_epi32(iota, _mm512_set1_epi32((int)sy)));
    int j;
    for (j = 0; j < n; j += 16) {
        /* the coordinates are monotone along the segment: its block's end pixels bound it */
        const uint32_t jl = (uint32_t)(n - j > 16 ? j + 15 : n - 1);
        const int xa = (int)(((qx + (uint32_t)j * sx) >> k) >> 8), xb = (int)(((qx + jl * sx) >> k) >> 8);
        const int ya = (int)(((qy + (uint32_t)j * sy) >> k) >> 8), yb = (int)(((qy + jl * sy) >> k) >> 8);
        x86_sample16(src, _mm512_srl_epi32(ax, shift), _mm512_srl_epi32(ay, shift),
                     x86_lanes(n - j), o + j, xa < xb ? xa : xb, xa < xb ? xb : xa,
                     ya < yb ? ya : yb, ya < yb ? yb : ya);
        ax = _mm512_add_epi32(ax, stepx);
        ay = _mm512_add_epi32(ay, stepy);
    }
}

/* cubic_chunk_add's segment sampled into o[0..n-1]; wp[j] = (w0, w3) of pixel j as 16-bit
 * pairs, so one madd forms w0 a + w3 b; box (Q.8 x and y ranges, cubic_inside) bounds the
 * segment's coordinates. */
X86_TARGET static void x86_cubic_segment(const struct eigcal_image8 *src, uint8_t *o, int n,
                                         const int32_t *wp, uint32_t px1, uint32_t lx,
                                         uint32_t dlx, int16_t ax, int16_t bx, uint32_t py1,
                                         uint32_t ly, uint32_t dly, int16_t ay, int16_t by,
                                         const int32_t box[4])
{
    const __m512i iota = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
    const __m512i abx = _mm512_set1_epi32((int)((uint32_t)(uint16_t)ax | (uint32_t)(uint16_t)bx << 16));
    const __m512i aby = _mm512_set1_epi32((int)((uint32_t)(uint16_t)ay | (uint32_t)(uint16_t)by << 16));
    const uint32_t bias = (1u << 13) + (1u << 31);
    const __m512i ox = _mm512_set1_epi32((int)(px1 - (1u << 17)));
    const __m512i oy = _mm512_set1_epi32((int)(py1 - (1u << 17)));
    const __m512i stepx = _mm512_set1_epi32((int)(dlx * 16u)), stepy = _mm512_set1_epi32((int)(dly * 16u));
    __m512i lxv = _mm512_add_epi32(_mm512_set1_epi32((int)(lx + bias)),
                                   _mm512_mullo_epi32(iota, _mm512_set1_epi32((int)dlx)));
    __m512i lyv = _mm512_add_epi32(_mm512_set1_epi32((int)(ly + bias)),
                                   _mm512_mullo_epi32(iota, _mm512_set1_epi32((int)dly)));
    int j;
    for (j = 0; j < n; j += 16) {
        const __mmask16 km = x86_lanes(n - j);
        const __m512i w = _mm512_maskz_loadu_epi32(km, wp + j);
        const __m512i ex = _mm512_add_epi32(lxv, _mm512_madd_epi16(w, abx));
        const __m512i ey = _mm512_add_epi32(lyv, _mm512_madd_epi16(w, aby));
        x86_sample16(src, _mm512_add_epi32(ox, _mm512_srli_epi32(ex, 14)),
                     _mm512_add_epi32(oy, _mm512_srli_epi32(ey, 14)), km, o + j, box[0] >> 8,
                     box[1] >> 8, box[2] >> 8, box[3] >> 8);
        lxv = _mm512_add_epi32(lxv, stepx);
        lyv = _mm512_add_epi32(lyv, stepy);
    }
}
#endif /* REMAP_X86 */

/* One mesh segment near the source border or under a bit mask: every pixel tested. */
static void mesh_segment_edge(const struct eigcal_remap_table *t, const struct eigcal_image8 *src,
                              uint8_t *out, int x, int xend, int yo, int k, int32_t lx,
                              int32_t ly, int64_t dx, int64_t dy, int64_t tx0, int half)
{
    const int64_t bias = (int64_t)1 << 40, bk = bias >> k;
    uint64_t accx = (uint64_t)(dx * tx0 + half + bias), accy = (uint64_t)(dy * tx0 + half + bias);
    const uint64_t stepx = (uint64_t)dx, stepy = (uint64_t)dy;
    const uint8_t *const mask = t->mask;
    const int tw = t->width;
    const int32_t xmax = (int32_t)(src->width - 1) * 256, ymax = (int32_t)(src->height - 1) * 256;
    for (; x < xend; x++, accx += stepx, accy += stepy) {
        const int32_t qx = lx + (int32_t)((int64_t)(accx >> k) - bk);
        const int32_t qy = ly + (int32_t)((int64_t)(accy >> k) - bk);
        if (mask && !EIGCAL_MASK_GET(mask, tw, x, yo)) continue;
        if (qx < 0 || qy < 0 || qx > xmax || qy > ymax) continue;
        out[x] = sample_q8(src, qx, qy);
    }
}

/* Node n of the current output row: the node rows a and c interpolated at ty (Q.8). */
static void mesh_row_node(const int32_t *a, const int32_t *c, int i, int64_t ty, int m,
                          int32_t *qx, int32_t *qy)
{
    const int half = 1 << m;
    *qx = a[2 * i] + floor_shift(2 * (int64_t)(c[2 * i] - a[2 * i]) * ty + half, m + 1);
    *qy = a[2 * i + 1] + floor_shift(2 * (int64_t)(c[2 * i + 1] - a[2 * i + 1]) * ty + half, m + 1);
}

/* eigcal_remap_u8 for MESH tables on a full-resolution plane with one channel: the same
 * arithmetic as coord_q8 and the sampler below (bit-identical output), with the cell set-up
 * hoisted out of the pixel loop, shifts for the power-of-two steps (round_div(n, 2^m) =
 * floor((2n + 2^m) / 2^(m+1))), the cells that sample inside the source done in chunks
 * without per-pixel tests and, with spans, only the valid runs visited.
 *
 * Along a cell row, q(tx) = l + floor((2 (r - l) tx + 2^m) / 2^(m+1)) is monotone in tx and
 * equals l at tx = 0 and r at tx = 2^m, so the cell's two nodes bound every coordinate in
 * it: a cell whose nodes both lie at least one pixel inside the last row and column needs
 * no per-pixel test. */
static void remap_mesh_u8(const struct eigcal_remap_table *t, const struct eigcal_image8 *src,
                          struct eigcal_image8 *dst, int x0, int y0, uint8_t fill)
{
    const int m = t->mesh_log2, cols = t->cols, half = 1 << m, k = m + 1;
    const int32_t xmax = (int32_t)(src->width - 1) * 256, ymax = (int32_t)(src->height - 1) * 256;
    const int use_spans = !t->mask && t->spans;
    const int chunked = chunk_stride_ok(src);
#ifdef REMAP_X86
    const int x86 = m >= 3 && remap_x86_ok(src); /* cells of 8 px and more: whole vectors */
#endif
    struct mesh_chunk ch;
    int y;
    ch.n = 0;
    ch.x = 0;
    for (y = 0; y < dst->height; y++) {
        const int yo = y0 + y;
        uint8_t *out = dst->data + (ptrdiff_t)y * dst->stride - x0;
        const int32_t *a, *c;
        int j = yo >> m, r, nruns = use_spans ? t->span_runs : 1;
        int64_t ty;
        if (j > t->rows - 2) j = t->rows - 2;
        ty = yo - (j << m);
        a = (const int32_t *)(const void *)((const uint8_t *)t->map + (size_t)j * t->stride);
        c = (const int32_t *)(const void *)((const uint8_t *)t->map + (size_t)(j + 1) * t->stride);
        memset(out + x0, fill, (size_t)dst->width);
        for (r = 0; r < nruns; r++) {
            int x = x0, xe = x0 + dst->width, i, inode = -1;
            int32_t lx = 0, ly = 0, rx = 0, ry = 0;
            if (use_spans) span_clip(t, yo, r, &x, &xe);
            while (x < xe) {
                int xend, n;
                int64_t dx, dy, tx0;
                i = x >> m;
                if (i > cols - 2) i = cols - 2;
                xend = i == cols - 2 || ((i + 1) << m) > xe ? xe : (i + 1) << m;
                n = xend - x;
                if (inode == i) {           /* the last cell's right node is this one's left */
                    lx = rx;
                    ly = ry;
                } else {
                    mesh_row_node(a, c, i, ty, m, &lx, &ly);
                }
                mesh_row_node(a, c, i + 1, ty, m, &rx, &ry);
                inode = i + 1;
                dx = 2 * (int64_t)(rx - lx);
                dy = 2 * (int64_t)(ry - ly);
                tx0 = x - (i << m);
                if (chunked && n <= MESH_CHUNK && lx >= 0 && rx >= 0 && ly >= 0 && ry >= 0
                    && lx < xmax && rx < xmax && ly < ymax && ry < ymax
                    && (!t->mask || mask_run_set(t->mask, t->width, x, xend, yo))) {
                    const uint32_t qx = (uint32_t)((int64_t)lx * half * 2 + dx * tx0 + half);
                    const uint32_t qy = (uint32_t)((int64_t)ly * half * 2 + dy * tx0 + half);
#ifdef REMAP_X86
                    if (x86) {
                        x86_mesh_segment(src, out + x, n, k, qx, qy, (uint32_t)(uint64_t)dx,
                                         (uint32_t)(uint64_t)dy);
                        x = xend;
                        continue;
                    }
#endif
                    if (ch.n + n > MESH_CHUNK) mesh_chunk_flush(&ch, src, out);
                    if (!ch.n) ch.x = x;
                    mesh_chunk_add(&ch, n, k, qx, qy, (uint32_t)(uint64_t)dx,
                                   (uint32_t)(uint64_t)dy, (uint32_t)src->stride);
                } else {
                    if (ch.n) mesh_chunk_flush(&ch, src, out);
                    mesh_segment_edge(t, src, out, x, xend, yo, k, lx, ly, dx, dy, tx0, half);
                }
                x = xend;
            }
            if (ch.n) mesh_chunk_flush(&ch, src, out);
        }
    }
}

/* Column values c0..c1 of one output row where all four node rows exist (no extension):
 * cubic_1d's arithmetic without the checks. */
#define CUBIC_BLOCK 64
static void cubic_columns_fast(const int32_t *const r[4], struct cubic_w w, int c0, int c1,
                               int32_t *vx, int32_t *vy)
{
    const int32_t *const a = r[0], *const b = r[1], *const c = r[2], *const d = r[3];
    int k;
    for (k = 2 * c0; k <= 2 * c1 + 1; k++) {
        const int32_t v = cubic_1d(w, a[k], b[k], c[k], d[k]);
        if (k & 1) vy[(k >> 1) - c0] = v;
        else vx[(k >> 1) - c0] = v;
    }
}

/* MESH_CUBIC segments: the chunk queue's first pass with the cubic along x instead of
 * the bilinear running sums: the line's term lin (p2 - p1) as a running sum (l, step dl)
 * and the two second differences (16 bits) times the weights, so each product fits 31 bits
 * and a compiler can take them 8 at a time (pmullw/pmulhw); the sum and its floor are
 * formed in unsigned arithmetic on e + 2^13 + 2^31, which is positive. */
static void cubic_chunk_add(struct mesh_chunk *c, int n, const int16_t *restrict w0,
                            const int16_t *restrict w3, uint32_t px1, uint32_t lx, uint32_t dlx,
                            int16_t ax, int16_t bx, uint32_t py1, uint32_t ly, uint32_t dly,
                            int16_t ay, int16_t by, uint32_t stride)
{
    uint32_t *restrict const off = c->off + c->n;
    uint8_t *restrict const fx = c->fx + c->n;
    uint8_t *restrict const fy = c->fy + c->n;
    const uint32_t bias = (1u << 13) + (1u << 31);
    const uint32_t ox = px1 - (1u << 17), oy = py1 - (1u << 17);
    int j;
    for (j = 0; j < n; j++) {
        const uint32_t ex = lx + (uint32_t)(w0[j] * ax + w3[j] * bx) + bias;
        const uint32_t ey = ly + (uint32_t)(w0[j] * ay + w3[j] * by) + bias;
        chunk_put(off, fx, fy, j, ox + (ex >> 14), oy + (ey >> 14), stride);
        lx += dlx;
        ly += dly;
    }
    c->n += n;
}

/* Whether a cubic segment through column values p[4] (p[1] at s = 0) stays in [0, qmax)
 * and fits cubic_chunk_add: |p2 - p1| below 2^16 and the second differences in 16 bits.
 * |w0|, |w3| <= 0.075 and the line lies between p1 and p2, so the coordinate lies within
 * (|second differences|) / 8 + 2 of [min(p1, p2), max(p1, p2)], the range returned. Column
 * values lie within
 * +-2^24 (nodes within +-2^22, overshoot below 1.2x), so everything fits 32 bits. */
static inline int cubic_inside(const int32_t p[4], int32_t qmax, int32_t *d, int16_t *a, int16_t *b,
                        int32_t range[2])
{
    const int32_t d2 = p[2] - p[1], s1 = p[0] - 2 * p[1] + p[2], s2 = p[1] - 2 * p[2] + p[3];
    const int32_t a1 = s1 < 0 ? -s1 : s1, a2 = s2 < 0 ? -s2 : s2;
    const int32_t margin = (a1 + a2) / 8 + 2;
    if (d2 > 65535 || d2 < -65535 || a1 > 32767 || a2 > 32767) return 0;
    if (p[1] + (d2 < 0 ? d2 : 0) - margin < 0) return 0;
    if (p[1] + (d2 > 0 ? d2 : 0) + margin >= qmax) return 0;
    *d = d2;
    *a = (int16_t)s1;
    *b = (int16_t)s2;
    range[0] = p[1] + (d2 < 0 ? d2 : 0) - margin;
    range[1] = p[1] + (d2 > 0 ? d2 : 0) + margin;
    return 1;
}

/* eigcal_remap_u8 for MESH_CUBIC tables on a full-resolution plane with one channel:
 * cubic_coord's arithmetic and the sampler (bit-identical output), with the column values
 * of each output row computed once per node column, the weights once per call, the cells
 * that sample well inside the source done in chunks and, with spans, only the valid runs
 * visited. */
static void remap_cubic_u8(const struct eigcal_remap_table *t, const struct eigcal_image8 *src,
                           struct eigcal_image8 *dst, int x0, int y0, uint8_t fill)
{
    const int m = t->mesh_log2, cols = t->cols, T = 1 << m;
    const int32_t xmax = (int32_t)(src->width - 1) * 256, ymax = (int32_t)(src->height - 1) * 256;
    const int use_spans = !t->mask && t->spans;
    const int chunked = chunk_stride_ok(src);
    int16_t w0[MESH_STEP_MAX + 1], w3[MESH_STEP_MAX + 1];
    int32_t colx[CUBIC_BLOCK + 4], coly[CUBIC_BLOCK + 4];
    struct mesh_chunk ch;
    int y, s;
#ifdef REMAP_X86
    const int x86 = m >= 3 && remap_x86_ok(src); /* cells of 8 px and more: whole vectors */
    int32_t wp[MESH_STEP_MAX + 1];               /* (w0, w3) as 16-bit pairs */
#endif
    for (s = 0; s <= T; s++) {
        const struct cubic_w w = cubic_weight(m, s);
        w0[s] = w.w0;
        w3[s] = w.w3;
#ifdef REMAP_X86
        wp[s] = (int32_t)((uint32_t)(uint16_t)w.w0 | (uint32_t)(uint16_t)w.w3 << 16);
#endif
    }
    ch.n = 0;
    ch.x = 0;
    for (y = 0; y < dst->height; y++) {
        const int yo = y0 + y;
        uint8_t *out = dst->data + (ptrdiff_t)y * dst->stride - x0;
        int i, j, sx, sy, r, nruns = use_spans ? t->span_runs : 1;
        struct cubic_w wy;
        const int32_t *rp[4];
        int k;
        cubic_cell(t, x0, yo, &i, &j, &sx, &sy);
        wy = cubic_weight(m, sy);
        cubic_rows(t, j, rp);
        memset(out + x0, fill, (size_t)dst->width);
        for (r = 0; r < nruns; r++) {
            int x = x0, xe = x0 + dst->width;
            if (use_spans) span_clip(t, yo, r, &x, &xe);
            while (x < xe) {
                /* a block of up to CUBIC_BLOCK cells: their column values first */
                const int ib = (x >> m) > cols - 2 ? cols - 2 : x >> m;
                int ie = ((xe - 1) >> m) > cols - 2 ? cols - 2 : (xe - 1) >> m, c;
                /* colx[c - (ib - 1)] is column c; columns -1 and cols are extended later */
                const int c0 = ib - 1 < 0 ? 0 : ib - 1, base = ib - 1;
                int c1;
                if (ie > ib + CUBIC_BLOCK - 1) ie = ib + CUBIC_BLOCK - 1;
                c1 = ie + 2 > cols - 1 ? cols - 1 : ie + 2;
                colx[0] = coly[0] = colx[c1 - base + 1] = coly[c1 - base + 1] = 0;
                if (rp[0] && rp[3]) {
                    cubic_columns_fast(rp, wy, c0, c1, colx + (c0 - base), coly + (c0 - base));
                } else {
                    for (c = c0; c <= c1; c++)
                        cubic_column_rows(rp, t->rows, wy, c, &colx[c - base], &coly[c - base]);
                }
                for (i = ib; i <= ie && x < xe; i++) {
                    const int xend = i == cols - 2 || ((i + 1) << m) > xe ? xe : (i + 1) << m;
                    const int n = xend - x;
                    int32_t px[4], py[4], dx, dy, box[4];
                    int16_t ax, bx, ay, by;
                    for (k = 0; k < 4; k++) {
                        px[k] = colx[i - 1 + k - base];
                        py[k] = coly[i - 1 + k - base];
                    }
                    if (i == 0 || i + 2 >= cols) {
                        cubic_extend(px, i == 0, i + 2 >= cols, cols);
                        cubic_extend(py, i == 0, i + 2 >= cols, cols);
                    }
                    sx = x - (i << m);
                    if (chunked && n <= MESH_CHUNK && cubic_inside(px, xmax, &dx, &ax, &bx, box)
                        && cubic_inside(py, ymax, &dy, &ay, &by, box + 2)
                        && (!t->mask || mask_run_set(t->mask, t->width, x, xend, yo))) {
                        const uint32_t q = (uint32_t)(CUBIC_ONE >> m);
#ifdef REMAP_X86
                        if (x86) {
                            x86_cubic_segment(src, out + x, n, wp + sx, (uint32_t)px[1],
                                              (uint32_t)sx * q * (uint32_t)dx, q * (uint32_t)dx,
                                              ax, bx, (uint32_t)py[1],
                                              (uint32_t)sx * q * (uint32_t)dy, q * (uint32_t)dy,
                                              ay, by, box);
                            x = xend;
                            continue;
                        }
#endif
                        if (ch.n + n > MESH_CHUNK) mesh_chunk_flush(&ch, src, out);
                        if (!ch.n) ch.x = x;
                        cubic_chunk_add(&ch, n, w0 + sx, w3 + sx, (uint32_t)px[1],
                                        (uint32_t)sx * q * (uint32_t)dx, q * (uint32_t)dx, ax, bx,
                                        (uint32_t)py[1], (uint32_t)sx * q * (uint32_t)dy,
                                        q * (uint32_t)dy, ay, by, (uint32_t)src->stride);
                    } else {
                        if (ch.n) mesh_chunk_flush(&ch, src, out);
                        for (; x < xend; x++, sx++) {
                            const struct cubic_w wx = cubic_weight(m, sx);
                            const int32_t qx = cubic_1d(wx, px[0], px[1], px[2], px[3]);
                            const int32_t qy = cubic_1d(wx, py[0], py[1], py[2], py[3]);
                            if (t->mask && !EIGCAL_MASK_GET(t->mask, t->width, x, yo)) continue;
                            if (qx < 0 || qy < 0 || qx > xmax || qy > ymax) continue;
                            out[x] = sample_q8(src, qx, qy);
                        }
                    }
                    x = xend;
                }
            }
            if (ch.n) mesh_chunk_flush(&ch, src, out);
        }
    }
}

/* One pixel of an OPENCV table, tested: the sampler with the fill for invalid pixels. */
static void dense_pixel(const struct eigcal_remap_table *t, const struct eigcal_image8 *src,
                        uint8_t *out, size_t i, int x, int y, uint8_t fill)
{
    const int32_t xmax = (int32_t)(src->width - 1) * 256, ymax = (int32_t)(src->height - 1) * 256;
    const int16_t *xy = (const int16_t *)t->map + 2 * i;
    const uint16_t f = t->frac[i];
    const int32_t qx = ((int32_t)xy[0] * 32 + (int32_t)(f & 31u)) * 8;
    const int32_t qy = ((int32_t)xy[1] * 32 + (int32_t)((f >> 5) & 31u)) * 8;
    if ((t->mask && !EIGCAL_MASK_GET(t->mask, t->width, x, y))
        || (!t->mask && t->spans && !pixel_valid(t, x, y))
        || qx < 0 || qy < 0 || qx > xmax || qy > ymax) {
        *out = fill;
        return;
    }
    *out = sample_q8(src, qx, qy);
}

/* Queue n pixels of an OPENCV table starting at table index i; returns 0 when every one
 * samples inside the source (its 2x2 neighbourhood within it), else nonzero and queues
 * nothing usable. The test is an OR over the chunk, so the loop has no branch. */
static uint32_t dense_chunk_add(struct mesh_chunk *c, const struct eigcal_remap_table *t,
                                size_t i, int n, uint32_t xmax, uint32_t ymax, uint32_t stride)
{
    const int16_t *restrict const xy = (const int16_t *)t->map + 2 * i;
    const uint16_t *restrict const fr = t->frac + i;
    uint32_t *restrict const off = c->off;
    uint8_t *restrict const fx = c->fx;
    uint8_t *restrict const fy = c->fy;
    uint32_t bad = 0;
    int j;
    for (j = 0; j < n; j++) {
        const uint32_t qx = (uint32_t)(((int32_t)xy[2 * j] * 32 + (int32_t)(fr[j] & 31u)) * 8);
        const uint32_t qy =
            (uint32_t)(((int32_t)xy[2 * j + 1] * 32 + (int32_t)((fr[j] >> 5) & 31u)) * 8);
        bad |= (uint32_t)(qx >= xmax) | (uint32_t)(qy >= ymax);
        chunk_put(off, fx, fy, j, qx, qy, stride);
    }
    c->n = n;
    return bad;
}

/* eigcal_remap_u8 for OPENCV tables on a full-resolution plane with one channel: coord_q8's
 * decoding and the sampler (bit-identical output), in chunks where every pixel samples
 * inside the source and one by one elsewhere; with spans only the valid runs are visited. */
static void remap_dense_u8(const struct eigcal_remap_table *t, const struct eigcal_image8 *src,
                           struct eigcal_image8 *dst, int x0, int y0, uint8_t fill)
{
    const uint32_t xmax = (uint32_t)(src->width - 1) * 256u, ymax = (uint32_t)(src->height - 1) * 256u;
    const int use_spans = !t->mask && t->spans;
    const int chunked = chunk_stride_ok(src);
    struct mesh_chunk ch;
    int y;
    ch.n = 0;
    for (y = 0; y < dst->height; y++) {
        const int yo = y0 + y, nruns = use_spans ? t->span_runs : 1;
        const size_t base = (size_t)yo * (size_t)t->width;
        uint8_t *out = dst->data + (ptrdiff_t)y * dst->stride - x0;
        int r;
        if (use_spans) memset(out + x0, fill, (size_t)dst->width);
        for (r = 0; r < nruns; r++) {
            int x = x0, xe = x0 + dst->width;
            if (use_spans) span_clip(t, yo, r, &x, &xe);
            while (x < xe) {
                const int n = xe - x < MESH_CHUNK ? xe - x : MESH_CHUNK;
                if (chunked && (!t->mask || mask_run_set(t->mask, t->width, x, x + n, yo))
                    && !dense_chunk_add(&ch, t, base + (size_t)x, n, xmax, ymax,
                                        (uint32_t)src->stride)) {
                    ch.x = x;
                    mesh_chunk_flush(&ch, src, out);
                } else {
                    int xx;
                    for (xx = x; xx < x + n; xx++)
                        dense_pixel(t, src, out + xx, base + (size_t)xx, xx, yo, fill);
                }
                x += n;
            }
        }
    }
}

#endif /* !EIGCAL_SMALL */

int eigcal_remap_u8(const struct eigcal_remap_table *t, const struct eigcal_image8 *src,
                    struct eigcal_image8 *dst, int x0, int y0, int plane, uint8_t fill)
{
    int pw, ph, lx, ly, x, y, c, ch;
    int32_t xmax, ymax;
    if (!t || !src || !dst || !t->map || !src->data || !dst->data) return EIGCAL_EINVAL;
    if (t->format == EIGCAL_REMAP_FLOAT || t->format < 0
        || t->format >= EIGCAL_REMAP_FORMAT_COUNT)
        return EIGCAL_EFORMAT;
    if (t->format == EIGCAL_REMAP_OPENCV && !t->frac) return EIGCAL_EINVAL;
    if (plane != EIGCAL_PLANE_FULL && plane != EIGCAL_PLANE_422 && plane != EIGCAL_PLANE_420)
        return EIGCAL_EFORMAT;
    ch = src->channels;
    if (ch < 1 || ch > 4 || dst->channels != ch) return EIGCAL_EINVAL;
    if (src->width <= 0 || src->height <= 0 || src->width > 32767 || src->height > 32767)
        return EIGCAL_EINVAL;
    if (dst->width < 0 || dst->height < 0) return EIGCAL_EINVAL;
    plane_size(plane, t->width, t->height, &pw, &ph, &lx, &ly);
    if (x0 < 0 || y0 < 0 || x0 > pw - dst->width || y0 > ph - dst->height) return EIGCAL_EINVAL;
    xmax = (int32_t)(src->width - 1) * 256;
    ymax = (int32_t)(src->height - 1) * 256;
#ifndef EIGCAL_SMALL
    if (t->format == EIGCAL_REMAP_MESH && plane == EIGCAL_PLANE_FULL && ch == 1) {
        remap_mesh_u8(t, src, dst, x0, y0, fill);
        return EIGCAL_OK;
    }
    if (t->format == EIGCAL_REMAP_OPENCV && plane == EIGCAL_PLANE_FULL && ch == 1) {
        remap_dense_u8(t, src, dst, x0, y0, fill);
        return EIGCAL_OK;
    }
    if (t->format == EIGCAL_REMAP_MESH_CUBIC && plane == EIGCAL_PLANE_FULL && ch == 1) {
        remap_cubic_u8(t, src, dst, x0, y0, fill);
        return EIGCAL_OK;
    }
#endif

    for (y = 0; y < dst->height; y++) {
        uint8_t *out = dst->data + (ptrdiff_t)y * dst->stride;
        const int yl = (y0 + y) << ly;
        struct cell_row cache;
        cache.i = -1;
        cache.y = -1;
        for (x = 0; x < dst->width; x++) {
            const int xl = (x0 + x) << lx;
            int32_t qx, qy;
            uint8_t *o = out + (ptrdiff_t)x * ch;
            if (!pixel_valid(t, xl, yl)) {
                for (c = 0; c < ch; c++) o[c] = fill;
                continue;
            }
            coord_q8(t, xl, yl, &qx, &qy, &cache);
            /* co-sited chroma: the chroma plane coordinate is half the luma one */
            if (lx) qx = floor_div(qx + 1, 2);
            if (ly) qy = floor_div(qy + 1, 2);
            if (qx < 0 || qy < 0 || qx > xmax || qy > ymax) {
                for (c = 0; c < ch; c++) o[c] = fill;
                continue;
            }
            {
                const int ix = (int)(qx >> Q8), iy = (int)(qy >> Q8);
                const uint32_t fx = (uint32_t)(qx & 255), fy = (uint32_t)(qy & 255);
                const int ix1 = ix + 1 < src->width ? ix + 1 : ix;
                const int iy1 = iy + 1 < src->height ? iy + 1 : iy;
                const uint8_t *r0 = src->data + (ptrdiff_t)iy * src->stride;
                const uint8_t *r1 = src->data + (ptrdiff_t)iy1 * src->stride;
                const uint32_t w00 = (256u - fx) * (256u - fy), w10 = fx * (256u - fy);
                const uint32_t w01 = (256u - fx) * fy, w11 = fx * fy;
                for (c = 0; c < ch; c++) {
                    uint32_t acc = w00 * r0[ix * ch + c] + w10 * r0[ix1 * ch + c]
                                 + w01 * r1[ix * ch + c] + w11 * r1[ix1 * ch + c];
                    o[c] = (uint8_t)((acc + 32768u) >> 16);
                }
            }
        }
    }
    return EIGCAL_OK;
}
