/*
 * host/calib/lut_build.h: the remap tables of eigcal-lut, built and checked for several views:
 * every size checked against the device and a memory budget before anything is allocated,
 * each table built (eigcal_remap_build), compared with the exact map at every valid pixel
 * (eigcal_lut_check_table, which masks what is off by more than the tolerance), and its
 * invalid pixels kept as a bit mask, as spans or not at all. The set is what
 * eigcal_lut_write_header and eigcal_lut_write_binary write.
 *
 *   static struct eigcal_lut_set set;
 *   struct eigcal_lut_build_options o = eigcal_lut_build_options_default();
 *   o.format = EIGCAL_REMAP_MESH;
 *   if (eigcal_lut_set_build(&set, &o, &calib.model, calib.width, calib.height, views, n,
 *                            &bounds, err, sizeof err) != 0) ... print err
 *   ... set.lv[i], set.checks[i] ...
 *   eigcal_lut_set_free(&set);
 */
#ifndef EIGCAL_HOST_LUT_BUILD_H
#define EIGCAL_HOST_LUT_BUILD_H

#include <stddef.h>
#include <stdint.h>

#include "eigcal/remap.h"
#include "eigcal/view.h"
#include "host/io/lut_check.h"
#include "host/io/lut_io.h"

enum { EIGCAL_LUT_MASK_BITS, EIGCAL_LUT_MASK_SPANS, EIGCAL_LUT_MASK_NONE };

struct eigcal_lut_build_options {
    int format;        /* EIGCAL_REMAP_*; default EIGCAL_REMAP_MESH */
    int mesh_log2;     /* node step 2^m px of the mesh and TI LDC formats; default 4 */
    int mask;          /* EIGCAL_LUT_MASK_*; default bits */
    double max_error;  /* px; default EIGCAL_LUT_DEFAULT_MAX_ERROR */
    size_t max_bytes;  /* budget of all tables; default EIGCAL_LUT_DEFAULT_MAX_BYTES */
};

struct eigcal_lut_build_options eigcal_lut_build_options_default(void);

/* The tables of n views and the memory they own. */
struct eigcal_lut_set {
    int n;
    struct eigcal_remap_table tables[EIGCAL_LUT_MAX_VIEWS];
    struct eigcal_lut_view lv[EIGCAL_LUT_MAX_VIEWS];     /* name, view, table, error */
    struct eigcal_lut_check checks[EIGCAL_LUT_MAX_VIEWS];
    void *maps[EIGCAL_LUT_MAX_VIEWS];
    uint16_t *fracs[EIGCAL_LUT_MAX_VIEWS];
    uint8_t *masks[EIGCAL_LUT_MAX_VIEWS];
    uint16_t *spans[EIGCAL_LUT_MAX_VIEWS];
};

/* The "%s" names of the mask kinds ("bits", "spans", "none"): the kind, or -EINVAL. */
int eigcal_lut_mask_from_name(const char *name);

/* Build the tables of views[0..n-1] (1..EIGCAL_LUT_MAX_VIEWS; kept by pointer in s->lv) of
 * model m over a src_w x src_h image into s. Returns 0; or -ENOMEM (no memory) or -EINVAL
 * (a view too large for the format or device, the budget, a table off by more than
 * max_error with mask none, more span runs than EIGCAL_MAX_SPAN_RUNS) with err saying what
 * to change. s is to be freed either way. */
int eigcal_lut_set_build(struct eigcal_lut_set *s, const struct eigcal_lut_build_options *o,
                         const struct eigcal_model *m, int src_w, int src_h,
                         const struct eigcal_named_view *views, int n,
                         const struct eigcal_view_bounds *bounds, char *err, size_t errlen);

void eigcal_lut_set_free(struct eigcal_lut_set *s);

#endif
