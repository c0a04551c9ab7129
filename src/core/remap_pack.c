/*
 * The binary pack reader (eigcal_remap_pack_view): a table pointing into an eigcal-lut
 * pack in memory, e.g. in flash.
 */
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "eigcal/remap.h"
#include "core/remap_internal.h"

/* ---- binary packs: little-endian fields read byte by byte ---- */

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

/* Does [off, off + n) lie inside a pack of `bytes` bytes (and start 4-byte aligned)? */
static int in_pack(uint64_t off, uint64_t n, size_t bytes)
{
    return off % 4u == 0 && off <= (uint64_t)bytes && n <= (uint64_t)bytes - off;
}

int eigcal_remap_pack_view(const void *pack, size_t bytes, int index,
                           struct eigcal_remap_table *t, struct eigcal_view *v, char *name,
                           int *nviews)
{
    static const char magic[8] = { 'E', 'I', 'G', 'C', 'A', 'L', 'U', 'T' };
    const uint8_t *p = pack, *rec;
    const uint16_t one = 1;
    uint32_t n, hdr, recsz, format, w, h, mlog2, mask_bytes, span_runs, spans_bytes;
    uint64_t off_map, off_frac, off_mask, off_spans;
    struct eigcal_remap_table lay;
    unsigned char first;
    int i;
    if (!p || !t) return EIGCAL_EINVAL;
    memcpy(&first, &one, 1);
    if (first != 1) return EIGCAL_EFORMAT; /* a big-endian target cannot point into it */
    if (((uintptr_t)(const void *)p & 3u) != 0) return EIGCAL_EINVAL;
    if (bytes < 40 || memcmp(p, magic, 8) != 0 || rd32(p + 8) != 1u) return EIGCAL_EFORMAT;
    n = rd32(p + 12);
    hdr = rd32(p + 32);
    recsz = rd32(p + 36);
    if (hdr != 40u || recsz != 256u || n == 0 || n > 4096u
        || (uint64_t)hdr + (uint64_t)n * recsz > (uint64_t)bytes)
        return EIGCAL_EFORMAT;
    if (nviews) *nviews = (int)n;
    if (index < 0 || (uint32_t)index >= n) return EIGCAL_EINVAL;
    rec = p + hdr + (size_t)index * recsz;
    format = rd32(rec + 32);
    w = rd32(rec + 36);
    h = rd32(rec + 40);
    mlog2 = rd32(rec + 44);
    if (format >= (uint32_t)EIGCAL_REMAP_FORMAT_COUNT || w > 32767u || h > 32767u
        || mlog2 > (uint32_t)EIGCAL_MESH_MAX_LOG2)
        return EIGCAL_EFORMAT;
    if (eigcal_remap_layout(&lay, (int)format, (int)w, (int)h, (int)mlog2) != EIGCAL_OK)
        return EIGCAL_EFORMAT;
    mask_bytes = rd32(rec + 72);
    span_runs = rd32(rec + 224);
    spans_bytes = rd32(rec + 228);
    if ((uint32_t)lay.frac_bits != rd32(rec + 48) || (uint32_t)lay.cols != rd32(rec + 52)
        || (uint32_t)lay.rows != rd32(rec + 56) || lay.stride != (size_t)rd32(rec + 60)
        || lay.map_bytes != (size_t)rd32(rec + 64) || lay.frac_bytes != (size_t)rd32(rec + 68)
        || (mask_bytes != 0 && (size_t)mask_bytes != lay.mask_bytes)
        || span_runs > (uint32_t)EIGCAL_MAX_SPAN_RUNS
        || (size_t)spans_bytes != EIGCAL_SPANS_BYTES(h, span_runs))
        return EIGCAL_EFORMAT;
    off_map = rd64(rec + 192);
    off_frac = rd64(rec + 200);
    off_mask = rd64(rec + 208);
    off_spans = rd64(rec + 216);
    if (!in_pack(off_map, lay.map_bytes, bytes)
        || (lay.frac_bytes && !in_pack(off_frac, lay.frac_bytes, bytes))
        || (mask_bytes && !in_pack(off_mask, mask_bytes, bytes))
        || (spans_bytes && !in_pack(off_spans, spans_bytes, bytes)))
        return EIGCAL_EFORMAT;
    *t = lay;
    t->src_width = (int)rd32(p + 24);
    t->src_height = (int)rd32(p + 28);
    t->map = p + off_map;
    t->frac = lay.frac_bytes ? (const uint16_t *)(const void *)(p + off_frac) : NULL;
    t->mask = mask_bytes ? p + off_mask : NULL;
    t->span_runs = spans_bytes ? (int)span_runs : 0;
    t->spans = spans_bytes ? (const uint16_t *)(const void *)(p + off_spans) : NULL;
    if (v) {
        v->kind = (int)rd32(rec + 76);
        v->width = (int)w;
        v->height = (int)h;
        v->focal = rdd(rec + 80);
        v->cx = rdd(rec + 88);
        v->cy = rdd(rec + 96);
        for (i = 0; i < 9; i++) v->R[i] = rdd(rec + 104 + 8 * i);
    }
    if (name) {
        memcpy(name, rec, EIGCAL_PACK_NAME_LEN);
        name[EIGCAL_PACK_NAME_LEN - 1] = '\0';
    }
    return EIGCAL_OK;
}
