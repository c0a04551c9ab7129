/*
 * host/io/lut_check.h: the checks eigcal-lut makes before it writes a table: every valid
 * output pixel against the exact model (masking those beyond a tolerance), the limits of the
 * hardware the format is for, a memory budget, and a sane lens model. Sanitising of text
 * that goes into a generated header's comments is here too.
 *
 *   struct eigcal_lut_check c;
 *   eigcal_remap_build(&t, &model, &view, &bounds, map, frac, mask);
 *   if (eigcal_lut_check_table(&t, mask, &model, &view, &bounds, 0.25, 1, &c) != EIGCAL_OK) ...
 *   printf("max %.3g px, %ld px masked\n", c.after.max_px, c.masked);
 *
 * Why a full check: near the lens limit a mesh interpolates between nodes that hold the
 * continuous extension of the map (docs/remap-formats.md), and its pixels there can be
 * hundreds of pixels off while the mask still says valid; the DW100 encoding is unsigned, so
 * a vertex left of or above the source image is clamped to 0 and the valid pixels beside it
 * move. A sample of pixels misses such thin bands; every pixel is compared.
 */
#ifndef EIGCAL_HOST_LUT_CHECK_H
#define EIGCAL_HOST_LUT_CHECK_H

#include <stddef.h>
#include <stdint.h>
#include "eigcal/remap.h"
#include "eigcal/view.h"

#define EIGCAL_LUT_DEFAULT_MAX_ERROR 0.25                 /* px */
#define EIGCAL_LUT_DEFAULT_MAX_BYTES ((size_t)512 << 20)  /* 512 MiB */

/* The result of eigcal_lut_check_table. */
struct eigcal_lut_check {
    double max_error;               /* the tolerance used, px */
    struct eigcal_remap_error before; /* over the pixels the build marked valid */
    struct eigcal_remap_error after;  /* over the pixels still valid after masking */
    long over;                      /* pixels whose error exceeded max_error */
    long masked;                    /* of those, the pixels whose mask bit was cleared */
};

/* Compare table t with the exact map of (m, v, b) at every output pixel that is valid both
 * for the model (eigcal_view_source) and in mask (the table's bit mask, EIGCAL_MASK_BYTES of
 * t's size; required, even when the table will be written without one). A pixel whose
 * decoded source point (eigcal_remap_lookup) is more than max_error px from the exact one
 * counts in `over`; with clear = 1 its bit in mask is cleared (so t, if t->mask == mask,
 * stops using it) and it counts in `masked`. out->after is then measured over the pixels
 * left valid (with clear = 0 it equals out->before). Returns 0, or -EINVAL for bad arguments,
 * a size mismatch, or a NaN from the model or the table (host/util/errors.h). */
int eigcal_lut_check_table(const struct eigcal_remap_table *t, uint8_t *mask,
                           const struct eigcal_model *m, const struct eigcal_view *v,
                           const struct eigcal_view_bounds *b, double max_error, int clear,
                           struct eigcal_lut_check *out);

/* The limits of the device a format is for (FLOAT, OPENCV, MESH, MESH_CUBIC: none beyond
 * eigcal_remap_layout's):
 *   DW100 (Linux dw100 driver, i.MX8MP): output and source 176x144 .. 4096x3072, widths and
 *         heights multiples of 8 (DW100_MIN_W/H, DW100_MAX_W/H, DW100_ALIGN_W/H = 3).
 *   TI_LDC (TI SPRUJB3 LDC registers): output and source at most 16383 px a side
 *         (LDC_CORE_MESH_FRSZ, 14-bit fields), row pitch at most 65535 bytes
 *         (LDC_CORE_MESH_OFST, 16 bits), mesh_log2 0..7 (LDC_CORE_MESHTABLE_CFG M, 3 bits).
 * Returns 0, or -EINVAL with err naming the device, the value and the limit it broke. */
int eigcal_lut_check_device(int format, int width, int height, int src_width,
                            int src_height, int mesh_log2, char *err, size_t errlen);

/* Bytes a table of the format over a width x height view takes on the host while
 * eigcal-lut builds it: map + frac + bit mask + a span table of EIGCAL_MAX_SPAN_RUNS runs
 * (the most --mask spans may need). 0 when eigcal_remap_layout refuses the size. */
size_t eigcal_lut_table_bytes(int format, int width, int height, int mesh_log2);

/* A byte count for --max-bytes: a positive integer, optionally followed by K, M or G
 * (KiB, MiB, GiB). Returns 0, or -EINVAL when s is not one or it overflows size_t. */
int eigcal_lut_parse_bytes(const char *s, size_t *out);

/* The lens model of a calibration of a width x height image is one eigcal-lut can use:
 * every number finite, f0 and f in (0, 100 max(width, height)], the principal point within
 * one image size of the image ([-width, 2 width] x [-height, 2 height]), |a_k| <= 1e6.
 * Returns 0, or -EINVAL with err naming the value and its limit. */
int eigcal_lut_check_model(const struct eigcal_model *m, int width, int height, char *err,
                           size_t errlen);

/* Copy the last path component of path into out (len bytes), keeping only letters, digits
 * and "._+-" (others become '_'), so it can stand in a C comment or string: no "*" + "/",
 * no newline, no absolute path. "" becomes "?". */
void eigcal_lut_sanitize_name(const char *path, char *out, size_t len);

/* The command line argv[0..argc-1] for a header comment: each argument reduced to its last
 * path component and to printable ASCII without '*' or '/' (those become '_'), joined by
 * spaces, cut to fit len. */
void eigcal_lut_sanitize_command(int argc, char *const *argv, char *out, size_t len);

#endif
