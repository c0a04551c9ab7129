/*
 * The binary pack reader (eigcal_remap_pack_view): a table pointing into an eigcal-lut
 * pack in memory, e.g. in flash. The layout is core/pack_layout.h, shared with the writer.
 *
 * A pack is untrusted input (a damaged flash page, a hostile file), and the runtime
 * (remap_run.c) is written for the tables eigcal_remap_build makes. So the reader accepts
 * a table only when it has the properties the runtime's arithmetic and addressing rely on,
 * checked field by field and then over every element of every table:
 *
 * Structure (EIGCAL_EFORMAT, "not a pack this reader can use"):
 *   - magic, version, header and record sizes as written; 1 <= views <= PACK_MAX_VIEWS and
 *     the records inside `bytes`;
 *   - source size 1..32767 (the runtime's own source limit);
 *   - format known, width and height 1..32767, m <= EIGCAL_MESH_MAX_LOG2, and frac_bits,
 *     cols, rows, stride, map and frac bytes exactly eigcal_remap_layout's (so the node grid
 *     covers the view and no row or node index the runtime forms leaves the map);
 *   - mask bytes 0 or the layout's; span runs <= EIGCAL_MAX_SPAN_RUNS and span bytes
 *     EIGCAL_SPANS_BYTES(height, runs);
 *   - each present table 4-byte aligned, after the records and inside `bytes` (64-bit sums,
 *     no wrap); each absent table with offset 0 (as written).
 * Contents (EIGCAL_EINVAL, "a pack whose values no builder makes"):
 *   - view kind known and focal, cx, cy, R finite;
 *   - MESH, MESH_CUBIC: every node coordinate within +-MESH_CLAMP (+-2^22 in Q.8, +-16384
 *     px: the builder's clamp). This is the bound the runtime needs, not the source size:
 *     nodes beyond the lens limit legitimately hold the continuous extension of the map,
 *     far outside the source, and the runtime tests every coordinate against the source
 *     it is given. What the bound buys (remap_run.c relies on it): node differences fit 24
 *     bits, so no int32 difference or sum overflows (the damaged packs that wrapped past
 *     2^31 made the fast paths' inside tests pass and read megabytes past the source); the
 *     cubic's column values stay within 1.6 * 2^22 (the line between two nodes plus at most
 *     0.075 of the two second differences, each below 4 * 2^22), and its extension of a
 *     missing border node is clamped to the same +-2^22, so the pixel coordinates stay
 *     below 2^24 and every 64-bit product below 2^40;
 *   - OPENCV: every frac value below 1024 (only the two 5-bit fractions are defined); any
 *     int16 integer part is safe (|coordinate| < 2^23 in Q.8);
 *   - FLOAT: every value finite (the runtime does not run FLOAT tables; lookup returns them);
 *   - span table: in each row the used runs first, each 0 <= first < end <= width and
 *     starting at or after the previous run's end, then only (0, 0) pairs;
 *   - TI_LDC (any S16Q3 offset: position plus offset stays below 2^24 in Q.8) and DW100 (any
 *     UQ12.4 pair: below 2^20 in Q.8) need no element check; the bit mask neither.
 * The check reads each element once: about 1 ms for a 1280x800 OPENCV table.
 */
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "eigcal/remap.h"
#include "core/pack_layout.h"
#include "core/remap_internal.h"

PACK_ASSERT(name_len, EIGCAL_PACK_NAME_LEN == PACK_R_NAME_SIZE);

/* ---- little-endian fields read byte by byte ---- */

static uint32_t rd32(const uint8_t *b)
{
    return (uint32_t)b[0] | (uint32_t)b[1] << 8 | (uint32_t)b[2] << 16 | (uint32_t)b[3] << 24;
}

static uint64_t rd64(const uint8_t *b)
{
    return (uint64_t)rd32(b) | (uint64_t)rd32(b + 4) << 32;
}

static double rdd(const uint8_t *b)
{
    uint64_t u = rd64(b);
    double d;
    memcpy(&d, &u, sizeof d);
    return d;
}

/* Finite by the bits (an exponent of all ones is inf or NaN): no floating-point compare,
 * so a signalling NaN in a damaged pack raises nothing. */
static int finite64(const uint8_t *b)
{
    return (rd64(b) >> 52 & 0x7ffu) != 0x7ffu;
}

static int finite32(const uint8_t *b)
{
    return (rd32(b) >> 23 & 0xffu) != 0xffu;
}

/* Does a present table [off, off + n) lie after the records (from `start`), inside a
 * pack of `bytes` bytes, and start 4-byte aligned? */
static int in_pack(uint64_t off, uint64_t n, uint64_t start, size_t bytes)
{
    return off % 4u == 0 && off >= start && off <= (uint64_t)bytes
        && n <= (uint64_t)bytes - off;
}

/* A u32 read as a signed 32-bit value without an implementation-defined conversion. */
static int64_t as_int32(uint32_t u)
{
    return u < 0x80000000u ? (int64_t)u : (int64_t)u - 4294967296LL;
}

/* The element checks of the contents (see the top of the file). */
static int table_values_ok(const struct eigcal_remap_table *t, const uint8_t *map,
                           const uint8_t *frac)
{
    size_t k, n;
    int i, j;
    switch (t->format) {
    case EIGCAL_REMAP_MESH:
    case EIGCAL_REMAP_MESH_CUBIC:
        for (j = 0; j < t->rows; j++) {
            const uint8_t *row = map + (size_t)j * t->stride;
            for (i = 0; i < 2 * t->cols; i++) {
                const int64_t v = as_int32(rd32(row + 4 * (size_t)i));
                if (v < -MESH_CLAMP || v > MESH_CLAMP) return 0;
            }
        }
        return 1;
    case EIGCAL_REMAP_OPENCV:
        n = t->frac_bytes / 2u;
        for (k = 0; k < n; k++)
            if ((frac[2 * k + 1] & 0xfcu) != 0) return 0; /* value >= 1024 */
        return 1;
    case EIGCAL_REMAP_FLOAT:
        n = t->map_bytes / 4u;
        for (k = 0; k < n; k++)
            if (!finite32(map + 4 * k)) return 0;
        return 1;
    default:
        return 1; /* TI_LDC, DW100: every encoding is a safe coordinate */
    }
}

static int spans_ok(const uint8_t *spans, int height, int width, int k)
{
    int y, r;
    for (y = 0; y < height; y++) {
        const uint8_t *row = spans + (size_t)4 * (size_t)k * (size_t)y;
        uint32_t prev_end = 0;
        int unused = 0;
        for (r = 0; r < k; r++) {
            const uint32_t a = (uint32_t)row[4 * r] | (uint32_t)row[4 * r + 1] << 8;
            const uint32_t b = (uint32_t)row[4 * r + 2] | (uint32_t)row[4 * r + 3] << 8;
            if (a == 0 && b == 0) {
                unused = 1;
                continue;
            }
            if (unused || a < prev_end || a >= b || b > (uint32_t)width) return 0;
            prev_end = b;
        }
    }
    return 1;
}

int eigcal_remap_pack_view(const void *pack, size_t bytes, int index,
                           struct eigcal_remap_table *t, struct eigcal_view *v, char *name,
                           int *nviews)
{
    const uint8_t *p = pack, *rec;
    const uint16_t one = 1;
    uint32_t n, hdr, recsz, format, w, h, mlog2, mask_bytes, span_runs, spans_bytes, kind;
    uint32_t sw, sh;
    uint64_t off[4], size[4], start; /* map, frac, mask, spans (the record's order) */
    struct eigcal_remap_table lay;
    unsigned char first;
    int i;
    if (!p || !t) return EIGCAL_EINVAL;
    memcpy(&first, &one, 1);
    if (first != 1) return EIGCAL_EFORMAT; /* a big-endian target cannot point into it */
    if (((uintptr_t)(const void *)p & 3u) != 0) return EIGCAL_EINVAL;
    if (bytes < PACK_HEADER_BYTES || memcmp(p + PACK_H_MAGIC, PACK_MAGIC, PACK_MAGIC_SIZE) != 0
        || rd32(p + PACK_H_VERSION) != PACK_VERSION)
        return EIGCAL_EFORMAT;
    n = rd32(p + PACK_H_NVIEWS);
    hdr = rd32(p + PACK_H_HEADER_SIZE);
    recsz = rd32(p + PACK_H_RECORD_SIZE);
    sw = rd32(p + PACK_H_SRC_WIDTH);
    sh = rd32(p + PACK_H_SRC_HEIGHT);
    start = (uint64_t)hdr + (uint64_t)n * recsz;
    if (hdr != PACK_HEADER_BYTES || recsz != PACK_RECORD_BYTES || n == 0 || n > PACK_MAX_VIEWS
        || start > (uint64_t)bytes)
        return EIGCAL_EFORMAT;
    if (nviews) *nviews = (int)n;
    if (index < 0 || (uint32_t)index >= n) return EIGCAL_EINVAL;
    if (sw < 1u || sw > 32767u || sh < 1u || sh > 32767u) return EIGCAL_EFORMAT;
    rec = p + hdr + (size_t)index * recsz;
    format = rd32(rec + PACK_R_FORMAT);
    w = rd32(rec + PACK_R_WIDTH);
    h = rd32(rec + PACK_R_HEIGHT);
    mlog2 = rd32(rec + PACK_R_MESH_LOG2);
    if (format >= (uint32_t)EIGCAL_REMAP_FORMAT_COUNT || w > 32767u || h > 32767u
        || mlog2 > (uint32_t)EIGCAL_MESH_MAX_LOG2)
        return EIGCAL_EFORMAT;
    if (eigcal_remap_layout(&lay, (int)format, (int)w, (int)h, (int)mlog2) != EIGCAL_OK)
        return EIGCAL_EFORMAT;
    mask_bytes = rd32(rec + PACK_R_MASK_BYTES);
    span_runs = rd32(rec + PACK_R_SPAN_RUNS);
    spans_bytes = rd32(rec + PACK_R_SPANS_BYTES);
    {
        /* frac bits, cols, rows, stride, map and frac bytes: consecutive u32 fields */
        const uint64_t want[6] = { (uint32_t)lay.frac_bits, (uint32_t)lay.cols,
                                   (uint32_t)lay.rows, lay.stride, lay.map_bytes,
                                   lay.frac_bytes };
        for (i = 0; i < 6; i++)
            if ((uint64_t)rd32(rec + PACK_R_FRAC_BITS + 4 * i) != want[i]) return EIGCAL_EFORMAT;
    }
    if ((mask_bytes != 0 && (size_t)mask_bytes != lay.mask_bytes)
        || span_runs > (uint32_t)EIGCAL_MAX_SPAN_RUNS
        || (size_t)spans_bytes != EIGCAL_SPANS_BYTES(h, span_runs))
        return EIGCAL_EFORMAT;
    size[0] = lay.map_bytes;
    size[1] = lay.frac_bytes;
    size[2] = mask_bytes;
    size[3] = spans_bytes;
    for (i = 0; i < 4; i++) { /* the map always present, the others where their size is not 0 */
        off[i] = rd64(rec + PACK_R_OFF_MAP + 8 * i);
        if (i == 0 || size[i] ? !in_pack(off[i], size[i], start, bytes) : off[i] != 0)
            return EIGCAL_EFORMAT;
    }

    kind = rd32(rec + PACK_R_VIEW_KIND);
    if (kind > (uint32_t)EIGCAL_VIEW_EQUIRECT) return EIGCAL_EINVAL;
    for (i = 0; i < 12; i++) /* focal, cx, cy and R: consecutive f64 fields */
        if (!finite64(rec + PACK_R_FOCAL + 8 * i)) return EIGCAL_EINVAL;
    if (!table_values_ok(&lay, p + off[0], lay.frac_bytes ? p + off[1] : NULL)
        || (spans_bytes && !spans_ok(p + off[3], (int)h, (int)w, (int)span_runs)))
        return EIGCAL_EINVAL;

    *t = lay;
    t->src_width = (int)sw;
    t->src_height = (int)sh;
    t->map = p + off[0];
    t->frac = lay.frac_bytes ? (const uint16_t *)(const void *)(p + off[1]) : NULL;
    t->mask = mask_bytes ? p + off[2] : NULL;
    t->span_runs = spans_bytes ? (int)span_runs : 0;
    t->spans = spans_bytes ? (const uint16_t *)(const void *)(p + off[3]) : NULL;
    if (v) {
        v->kind = (int)kind;
        v->width = (int)w;
        v->height = (int)h;
        v->focal = rdd(rec + PACK_R_FOCAL);
        v->cx = rdd(rec + PACK_R_CX);
        v->cy = rdd(rec + PACK_R_CY);
        for (i = 0; i < 9; i++) v->R[i] = rdd(rec + PACK_R_ROT + 8 * i);
    }
    if (name) {
        memcpy(name, rec + PACK_R_NAME, EIGCAL_PACK_NAME_LEN);
        name[EIGCAL_PACK_NAME_LEN - 1] = '\0';
    }
    return EIGCAL_OK;
}
