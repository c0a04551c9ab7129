/*
 * libFuzzer harness for the binary pack reader and the integer runtime it feeds (the
 * firmware path): every view of the input that eigcal_remap_pack_view accepts is decoded
 * (eigcal_remap_lookup) and remapped (eigcal_remap_u8) from a source of exactly its pixels
 * (heap-allocated to the byte, so ASan sees any read past it), for each plane kind, with
 * one and two channels, over a corner window and the opposite corner's. A crash, an ASan
 * report or a UBSan report is a finding.
 *
 *   clang -g -O1 -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined \
 *     -Iinclude -Isrc tests/fuzz/fuzz_pack.c src/core/[a-z]*.c -lm -o fuzz_pack
 *   ./fuzz_pack -max_len=200000 tests/fuzz/corpus/fuzz_pack SEEDS
 *
 * Inputs that once failed are kept in tests/fuzz/corpus/fuzz_pack/ (see its README).
 */
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "eigcal/remap.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

#define SRC_MAX 256  /* source side limit (the pack's source size, capped) */
#define WIN 40       /* window side */

static void run_window(const struct eigcal_remap_table *t, const struct eigcal_image8 *src,
                       int plane, int corner)
{
    const int lx = plane == EIGCAL_PLANE_FULL ? 0 : 1, ly = plane == EIGCAL_PLANE_420 ? 1 : 0;
    const int pw = (t->width + (1 << lx) - 1) >> lx, ph = (t->height + (1 << ly) - 1) >> ly;
    const int w = pw < WIN ? pw : WIN, h = ph < WIN ? ph : WIN;
    const int x0 = corner ? pw - w : 0, y0 = corner ? ph - h : 0;
    uint8_t *out = malloc((size_t)w * (size_t)h * (size_t)src->channels + 1);
    struct eigcal_image8 dst;
    if (!out) return;
    dst.width = w;
    dst.height = h;
    dst.channels = src->channels;
    dst.stride = (ptrdiff_t)w * src->channels;
    dst.data = out;
    (void)eigcal_remap_u8(t, src, &dst, x0, y0, plane, 7);
    free(out);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    /* the reader wants a 4-byte aligned pack: malloc's is */
    uint8_t *pack = malloc(size ? size : 1);
    int index, nviews = 0;
    if (!pack) return 0;
    if (size) memcpy(pack, data, size);
    for (index = 0; index < 8 && (index == 0 || index < nviews); index++) {
        struct eigcal_remap_table t;
        struct eigcal_view v;
        char name[EIGCAL_PACK_NAME_LEN];
        int ch, plane, corner, k;
        if (eigcal_remap_pack_view(pack, size, index, &t, &v, name, &nviews) != EIGCAL_OK)
            continue;
        for (k = 0; k < 16; k++) {
            double sx, sy;
            int valid;
            const int x = k & 1 ? t.width - 1 - k / 2 : k / 2, y = k & 2 ? t.height - 1 : k;
            if (x >= 0 && y >= 0 && x < t.width && y < t.height)
                (void)eigcal_remap_lookup(&t, x, y, &sx, &sy, &valid);
        }
        for (ch = 1; ch <= 2; ch++) {
            const int sw = t.src_width < SRC_MAX ? t.src_width : SRC_MAX;
            const int sh = t.src_height < SRC_MAX ? t.src_height : SRC_MAX;
            const size_t n = (size_t)sw * (size_t)sh * (size_t)ch;
            uint8_t *pix = malloc(n);
            struct eigcal_image8 src;
            size_t i;
            if (!pix) continue;
            for (i = 0; i < n; i++) pix[i] = (uint8_t)(i * 37u + (i >> 7));
            src.width = sw;
            src.height = sh;
            src.channels = ch;
            src.stride = (ptrdiff_t)sw * ch;
            src.data = pix;
            for (plane = EIGCAL_PLANE_FULL; plane <= EIGCAL_PLANE_420; plane++)
                for (corner = 0; corner < 2; corner++) run_window(&t, &src, plane, corner);
            free(pix);
        }
    }
    free(pack);
    return 0;
}
