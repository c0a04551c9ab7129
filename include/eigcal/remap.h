/*
 * eigcal/remap.h: remap tables for a view and the integer runtime remap.
 *
 * A remap table stores, for every output pixel of a view (eigcal/view.h), the fisheye image
 * point to sample, in one of six encodings (docs/remap-formats.md has the bit layouts):
 *
 *   EIGCAL_REMAP_FLOAT   float (x, y) pairs, one per output pixel (OpenCV CV_32FC2): exact.
 *   EIGCAL_REMAP_OPENCV  OpenCV's fixed-point layout, usable by cv::remap as it is:
 *                        map   int16 (x, y) pairs per pixel, the integer parts (CV_16SC2),
 *                        frac  uint16 per pixel, (fy << 5) | fx, 5-bit fractions (CV_16UC1,
 *                              INTER_BITS = 5), so source = (x + fx/32, y + fy/32).
 *   EIGCAL_REMAP_MESH    int32 (x, y) node pairs in Q.EIGCAL_MESH_FRAC_BITS, one node every
 *                        2^m output pixels in x and y (node (i, j) at output (i 2^m, j 2^m));
 *                        the runtime interpolates between nodes: the memory saver for ECUs.
 *   EIGCAL_REMAP_TI_LDC  TI LDC mesh: int16 (dx, dy) offsets in S16Q3 (1/8 px) from the
 *                        output pixel to the source point, one entry every 2^m px, rows padded
 *                        to 16 bytes.
 *   EIGCAL_REMAP_DW100   NXP i.MX8MP DW100 vertex map: one uint32 per vertex of 16x16 px
 *                        blocks, x in bits 0-15, y in bits 16-31, each unsigned UQ12.4.
 *   EIGCAL_REMAP_MESH_CUBIC  MESH's layout with exact nodes, interpolated bicubically
 *                        (Catmull-Rom in integers, docs/remap-formats.md): at the same size
 *                        about 50 to 100 times less interpolation error than MESH.
 *
 * Output pixels whose ray is invalid (eigcal_view_source) are flagged in a separate valid
 * mask: one bit per output pixel, bit (x & 7) of byte y * EIGCAL_MASK_STRIDE(width) + x / 8,
 * 1 = valid. The dense formats also store (-1, -1) at invalid pixels, so cv::remap with
 * BORDER_CONSTANT fills them even without the mask. The mesh formats store, at nodes whose
 * ray is invalid, a continuous extension of the map (the ray's theta clipped to the limit),
 * so that interpolation next to the edge stays smooth; their validity is the mask's.
 * Where every row's valid pixels form at most k runs (k = 1 for side views of a fisheye
 * image; up and down views of a sensor that clips the image circle need 2), a span table
 * of 4k bytes per row can replace the bit mask (eigcal_remap_build_spans): 3.2 kB instead
 * of 128 kB for 1280x800 with k = 1.
 *
 * Building: eigcal_remap_layout gives the sizes, the caller provides the buffers,
 * eigcal_remap_build fills them from the model and view; eigcal_remap_lookup decodes one
 * output pixel the way the runtime (or the hardware) does, and eigcal_remap_measure
 * compares a table with the exact map.
 *
 *   struct eigcal_remap_table t;
 *   eigcal_remap_layout(&t, EIGCAL_REMAP_MESH, 1280, 800, 4);        t.map_bytes etc.
 *   static int32_t nodes[EIGCAL_MESH_NODES(1280, 800, 4) * 2];
 *   static uint8_t mask[EIGCAL_MASK_BYTES(1280, 800)];
 *   eigcal_remap_build(&t, &model, &view, &bounds, nodes, NULL, mask);
 *   ...per frame, per tile of 64x16 output pixels at (x0, y0):
 *   struct eigcal_image8 src = { 1280, 800, 1, 1280, frame };
 *   struct eigcal_image8 dst = { 64, 16, 1, 64, tile };
 *   eigcal_remap_u8(&t, &src, &dst, x0, y0, EIGCAL_PLANE_FULL, 0);
 *
 * Tables made by eigcal-lut come as a C header (static const arrays and a ready
 * `struct eigcal_remap_table PREFIX_VIEW_table` when this header is included first) or as
 * a binary pack, opened in place by eigcal_remap_pack_view.
 *
 * The runtime (eigcal_remap_u8) uses integer arithmetic only, so one table and frame give
 * the same bytes on every target and compiler; it works on any rectangle of the output
 * (rows or tiles), giving the same bytes for each pixel whatever the tiling. Building
 * tables uses floating point (libm), so build them once on the host for bit-identical
 * results everywhere. Nothing here allocates or prints; the runtime reads the source
 * plane at random (it should be in addressable RAM), and writes only the dst rectangle.
 */
#ifndef EIGCAL_REMAP_H
#define EIGCAL_REMAP_H

#include <stddef.h>
#include <stdint.h>
#include "eigcal/model.h"
#include "eigcal/status.h"
#include "eigcal/view.h"

#ifdef __cplusplus
extern "C" {
#endif

enum eigcal_remap_format {
    EIGCAL_REMAP_FLOAT = 0,
    EIGCAL_REMAP_OPENCV = 1,
    EIGCAL_REMAP_MESH = 2,
    EIGCAL_REMAP_TI_LDC = 3,
    EIGCAL_REMAP_DW100 = 4,
    EIGCAL_REMAP_MESH_CUBIC = 5,
    EIGCAL_REMAP_FORMAT_COUNT = 6
};

#define EIGCAL_OPENCV_FRAC_BITS 5  /* OpenCV's INTER_BITS */
#define EIGCAL_MESH_FRAC_BITS 8    /* fractional bits of MESH and MESH_CUBIC nodes */
#define EIGCAL_TI_LDC_FRAC_BITS 3  /* S16Q3 */
#define EIGCAL_DW100_FRAC_BITS 4   /* UQ12.4 */
#define EIGCAL_DW100_LOG2 4        /* 16x16 px blocks */
#define EIGCAL_MESH_MAX_LOG2 7     /* largest mesh step 2^m = 128 px */

/* Bytes per row and in total of a valid mask of a w x h view. */
#define EIGCAL_MASK_STRIDE(w) (((size_t)(w) + 7u) / 8u)
#define EIGCAL_MASK_BYTES(w, h) (EIGCAL_MASK_STRIDE(w) * (size_t)(h))
/* Bytes of a span table of a view h rows high with k runs per row: row y holds k pairs
 * (first valid x, one past the last) as uint16 at spans[2k y + 2r], left to right, unused
 * pairs (0, 0). */
#define EIGCAL_MAX_SPAN_RUNS 8
#define EIGCAL_SPANS_BYTES(h, k) ((size_t)(h) * (size_t)(k) * 2u * sizeof(uint16_t))
/* 1 when output pixel (x, y) of a mask of width w is valid. */
#define EIGCAL_MASK_GET(mask, w, x, y) \
    (((mask)[(size_t)(y) * EIGCAL_MASK_STRIDE(w) + (size_t)(x) / 8u] >> ((x) & 7)) & 1)
/* Nodes per row, rows and nodes of a MESH or MESH_CUBIC table with step 2^m over a w x h view:
 * node i at output x = i 2^m, the last one at or past the last pixel w - 1 (at least 2). */
#define EIGCAL_MESH_COLS(w, m) \
    ((w) > 1 ? ((((w) - 1 + (1 << (m)) - 1) >> (m)) + 1) : 2)
#define EIGCAL_MESH_ROWS(h, m) EIGCAL_MESH_COLS(h, m)
#define EIGCAL_MESH_NODES(w, h, m) ((size_t)EIGCAL_MESH_COLS(w, m) * (size_t)EIGCAL_MESH_ROWS(h, m))
/* Entries per row (and rows) of the hardware tables, ceil(w / 2^m) + 1: TI LDC (node i at
 * x = i 2^m) and DW100 with m = 4 (vertex i at x = min(16 i, w), the last block being the
 * remainder, as the i.MX8MP manual and the Linux dw100 driver describe it). */
#define EIGCAL_HW_MESH_COLS(w, m) ((((w) + (1 << (m)) - 1) >> (m)) + 1)

/* A remap table: its descriptor (from eigcal_remap_layout) and the caller's buffers. */
struct eigcal_remap_table {
    int format;          /* enum eigcal_remap_format */
    int width, height;   /* output (view) size, px */
    int mesh_log2;       /* m: node step 2^m px (MESH, MESH_CUBIC, TI_LDC; 4 for DW100; 0 for
                            dense) */
    int frac_bits;       /* fractional bits of the stored coordinates (FLOAT: 0) */
    int cols, rows;      /* entries per table row and table rows */
    size_t stride;       /* bytes from one table row to the next (TI_LDC rows are padded) */
    size_t map_bytes;    /* bytes of map: rows * stride */
    size_t frac_bytes;   /* bytes of frac (OPENCV only, else 0) */
    size_t mask_bytes;   /* bytes of the valid mask: EIGCAL_MASK_BYTES(width, height) */
    int src_width, src_height; /* source image size the table was built for (0 if unknown) */
    const void *map;     /* the coordinates: float, int16, int32 or uint32 per format */
    const uint16_t *frac;/* OPENCV: the interpolation indices, else NULL */
    const uint8_t *mask; /* valid mask or NULL (then spans, or every pixel counts as valid) */
    int span_runs;       /* k: runs per row of spans (set by eigcal_remap_build_spans) */
    const uint16_t *spans; /* valid runs per row, used when mask is NULL; or NULL */
};

/* A non-owning 8-bit image: channels interleaved bytes per pixel, stride bytes per row
 * (may exceed width * channels). */
struct eigcal_image8 {
    int width, height;
    int channels;      /* 1..4 */
    ptrdiff_t stride;
    uint8_t *data;
};

/* Which plane of a frame eigcal_remap_u8 is working on. Chroma of YUV 4:2:2 and 4:2:0 is
 * taken as co-sited with the even luma samples (BT.601 4:2:2; "top-left" 4:2:0 siting):
 * chroma output pixel (xc, yc) uses the table entry of luma pixel (2 xc, yc) (4:2:2) or
 * (2 xc, 2 yc) (4:2:0) and samples the chroma plane at that source point halved. */
enum eigcal_plane_kind {
    EIGCAL_PLANE_FULL = 0,   /* luma, grey, or a plane at the table's resolution */
    EIGCAL_PLANE_422 = 1,    /* chroma halved horizontally */
    EIGCAL_PLANE_420 = 2     /* chroma halved both ways */
};

/* Interpolation error of a table against the exact map, over the valid output pixels. */
struct eigcal_remap_error {
    double max_px;   /* largest distance |decoded - exact|, px */
    double rms_px;   /* root mean square distance, px */
    long count;      /* valid pixels compared */
};

/* "float", "opencv", "mesh", "ti-ldc", "dw100", "mesh-cubic" (the enum order); NULL for an
 * unknown format. */
const char *eigcal_remap_format_name(int format);
/* The enum value for a name above, or -1. Host only: not in the firmware configuration
 * (-DEIGCAL_SMALL, eigcal/eigcal.h). */
int eigcal_remap_format_from_name(const char *name);

/* Fill the descriptor t (all fields; src size 0, pointers NULL) for a table of the format
 * over a width x height view. mesh_log2 is m for MESH, MESH_CUBIC and TI_LDC
 * (0..EIGCAL_MESH_MAX_LOG2) and ignored for the others (DW100 is always m = 4). Returns
 * EIGCAL_EINVAL for an unknown format, a size out of 1..32767 or m out of range. */
int eigcal_remap_layout(struct eigcal_remap_table *t, int format, int width, int height,
                        int mesh_log2);

/* Fill a table laid out by eigcal_remap_layout (t->width, t->height must be v's size) for
 * model m, view v and bounds b (b must not be NULL: its width/height are the source size
 * and are recorded in t). map must hold t->map_bytes (aligned for its element type), frac
 * t->frac_bytes (OPENCV only; NULL otherwise), mask t->mask_bytes or be NULL (no mask).
 * Sets t->map, t->frac, t->mask to the buffers. Dense coordinates beyond the int16 range
 * make the pixel invalid; mesh nodes beyond their encoding's range (MESH +-16384 px, TI
 * offsets +-4096 px, DW100 0..4095.9375) are clamped to it. The MESH nodes are placed to
 * balance the interpolation error (docs/remap-formats.md); the hardware tables hold the
 * exact map at their nodes. Returns EIGCAL_OK, EIGCAL_EINVAL for a mismatch or missing
 * buffer, EIGCAL_ENONFINITE if the model gives NaN. */
int eigcal_remap_build(struct eigcal_remap_table *t, const struct eigcal_model *m,
                       const struct eigcal_view *v, const struct eigcal_view_bounds *b,
                       void *map, uint16_t *frac, uint8_t *mask);

/* Compress the bit mask of table t (t->mask, not NULL) into spans of k runs per row
 * (1 <= k <= EIGCAL_MAX_SPAN_RUNS; spans holds EIGCAL_SPANS_BYTES(t->height, k)). Sets
 * t->spans and t->span_runs; the caller may then set t->mask = NULL (and drop the mask)
 * to save memory: the runtime uses spans when there is no mask. Returns EIGCAL_EFORMAT
 * when some row has more than k runs (use a larger k or keep the mask), EIGCAL_EINVAL
 * without a mask or for k out of range. */
int eigcal_remap_build_spans(struct eigcal_remap_table *t, int k, uint16_t *spans);

/* An eigcal-lut binary pack (docs/remap-formats.md) in memory, e.g. in flash: the number
 * of views, or view `index` as a table pointing into the pack (nothing is copied). pack
 * must be 4-byte aligned and the target little-endian like the pack (else EIGCAL_EFORMAT).
 * t receives the table (map, frac, mask, spans point into pack), v (may be NULL) the view,
 * name (may be NULL; EIGCAL_PACK_NAME_LEN bytes) its NUL-terminated name, nviews (may be
 * NULL) the number of views. Every size and offset is checked against bytes and against
 * eigcal_remap_layout, and every element of the view's tables against what a builder
 * writes (MESH and MESH_CUBIC nodes within +-16384 px, OPENCV fractions below 1024, finite
 * FLOAT values, ordered spans within the width; src/core/remap_pack.c lists the rules), so
 * eigcal_remap_u8 on any table this accepts reads only inside its source and tables. The
 * check reads each element once (about 1 ms for a 1280x800 OPENCV table). Returns
 * EIGCAL_OK, EIGCAL_EFORMAT for a damaged or foreign pack structure (header, sizes,
 * offsets, truncation), EIGCAL_EINVAL for a bad index or argument or for table or view
 * values no builder makes (nviews is set for those). */
#define EIGCAL_PACK_NAME_LEN 32
int eigcal_remap_pack_view(const void *pack, size_t bytes, int index,
                           struct eigcal_remap_table *t, struct eigcal_view *v, char *name,
                           int *nviews);

/* The source point the table encodes for output pixel (x, y), decoded as it is used:
 * the stored value for the dense formats; for MESH, TI_LDC and DW100 the runtime's integer
 * bilinear interpolation of the nodes to 1/256 px, for MESH_CUBIC its integer Catmull-Rom
 * interpolation (both bit-exact with what eigcal_remap_u8 samples; the hardware engines
 * interpolate the same nodes bilinearly, to their own rounding). valid (may be NULL) gets
 * the mask bit (or the spans' verdict; 1 with neither). EIGCAL_EINVAL when (x, y) is
 * outside the view. */
int eigcal_remap_lookup(const struct eigcal_remap_table *t, int x, int y, double *sx,
                        double *sy, int *valid);

/* Compare table t with the exact map of (m, v, b) over the pixels that are valid for both
 * (eigcal_view_source and the mask or spans). step > 1 compares every step-th pixel in x
 * and y only (a quick estimate); step <= 1 compares all. Host only: not in the firmware
 * configuration (-DEIGCAL_SMALL, eigcal/eigcal.h). */
int eigcal_remap_measure(const struct eigcal_remap_table *t, const struct eigcal_model *m,
                         const struct eigcal_view *v, const struct eigcal_view_bounds *b,
                         int step, struct eigcal_remap_error *e);

/* Integer remap of one rectangle of the output. dst is the rectangle: its width
 * and height are the rectangle's size, its data the top-left output pixel (x0, y0) (in
 * output-plane coordinates; for chroma planes in chroma pixels). src is the whole source
 * plane (the table's source size, halved for chroma). Both must have the same channels
 * (interleaved channels share the coordinates). Supported formats: OPENCV (the 5-bit
 * OpenCV kernel: weights (32-fx)(32-fy) ... / 1024), MESH, TI_LDC and DW100 (nodes
 * interpolated bilinearly in integers to 1/256 px), MESH_CUBIC (Catmull-Rom in integers to
 * 1/256 px), then 8-bit bilinear weights / 65536; rounding to nearest.
 * Pixels that are invalid in the mask (or outside their row's span) or whose source point
 * lies outside [0, src.width-1] x [0, src.height-1] get fill. No heap, no floating point.
 * Speed: one-channel full planes of MESH, MESH_CUBIC and OPENCV tables take a fast path
 * that works in chunks of up to 128 pixels of a row and uses about 1.3 KB of stack (MESH_CUBIC
 * about 1 KB more); it is written for a compiler's vectoriser (gcc -O3: src/core/remap_run.c)
 * and gives the same bytes as the general path. On x86-64 CPUs with AVX-512 (F, BW, VBMI;
 * checked at run time) MESH and MESH_CUBIC tables with steps of 8 px and more take an
 * AVX-512 form of it instead, again with the same bytes (built unless
 * -DEIGCAL_NO_HOST_SIMD or -DEIGCAL_SMALL; it needs stride * height below 2^31). Sources
 * with stride * height above 2^32 bytes, or a negative stride, use the general path.
 * Tables from eigcal_remap_build or eigcal_remap_pack_view are safe for any source; a table
 * written by other means must keep MESH and MESH_CUBIC nodes within +-16384 px (the
 * builder's clamp) for the integer arithmetic to hold (src/core/remap_pack.c).
 * Returns EIGCAL_OK, EIGCAL_EFORMAT for FLOAT tables or a plane kind the table cannot
 * serve, EIGCAL_EINVAL for a rectangle outside the output or mismatched images. */
int eigcal_remap_u8(const struct eigcal_remap_table *t, const struct eigcal_image8 *src,
                    struct eigcal_image8 *dst, int x0, int y0, int plane, uint8_t fill);

/* The reference renderer: the exact map of (m, v, b) (eigcal_view_source per pixel, in
 * double) and double-precision bilinear interpolation, rounded to nearest, into dst (the
 * whole view; any channels, same as src). The image bound is src's size (b's width and
 * height are not used). Invalid pixels get fill. This is what eigcal-rectify draws.
 * eigcal_remap_u8 with an OPENCV table stays within 1 grey level of it on natural images;
 * at sharp edges the 1/32 px position rounding (and for meshes their interpolation error)
 * can move a value by a few levels (measured: 1 for OPENCV, 3 for MESH m = 4 on a
 * synthetic image with 50-level steps). */
int eigcal_remap_exact_u8(const struct eigcal_model *m, const struct eigcal_view *v,
                          const struct eigcal_view_bounds *b, const struct eigcal_image8 *src,
                          struct eigcal_image8 *dst, uint8_t fill);

#ifdef __cplusplus
}
#endif
#endif
