/*
 * host/io/lut_io.h: remap tables (eigcal/remap.h) written as a C header or a binary pack, the
 * output of eigcal-lut. docs/remap-formats.md describes both layouts.
 *
 *   struct eigcal_lut_view v[2] = { { "front", &view0, &table0, err0 }, ... };
 *   struct eigcal_lut_info info = { "calib.json", hash, 1280, 800, "eigcal_lut", "..." };
 *   char err[512];
 *   if (eigcal_lut_write_header("lut.h", &info, v, NULL, 2, err, sizeof err) != 0) ... print err
 *
 * The C header holds, per view, `static const` arrays PREFIX_NAME_map (element type per
 * format), PREFIX_NAME_frac (opencv), PREFIX_NAME_mask (when the table has a mask) or
 * PREFIX_NAME_spans (when it has spans instead), a `static const struct
 * eigcal_lut_desc PREFIX_NAME` descriptor, PREFIX_views[] (every descriptor) and
 * PREFIX_NVIEWS; when eigcal/remap.h was included first, also a ready
 * `struct eigcal_remap_table PREFIX_NAME_table` for eigcal_remap_u8. The measured error is
 * a comment above each view. The header needs only <stdint.h>.
 *
 * The binary pack is little-endian: a 40-byte file header, one 256-byte record per view,
 * then the tables, each starting on a 16-byte boundary (offsets in the records).
 * A table's validity is written as its mask if t->mask is set, else as its spans if
 * t->spans is set, else not at all (sizes 0).
 *
 * Only the last path component of calib_path goes into a header, reduced to "._+-",
 * letters and digits; '*', '/' and control characters of the command become '_', so no
 * path or text can end the comment. Every array is 16-byte aligned (the TI LDC engine
 * needs it for its mesh): gcc/clang `aligned`, else C11 `_Alignas`, else a union with the
 * widest scalar types, and PREFIX_NAME_map etc. are macros naming the union's array (the
 * same array expression, sizeof works). TI LDC row padding is written as 0 whatever the
 * buffer holds there.
 *
 * Both writers are atomic (temporary file + rename): failure leaves no partial file.
 * Return 0, or -EINVAL (bad views or prefix), -EIO or the -errno of the write, with err
 * filled ("lut.h: No space left on device").
 */
#ifndef EIGCAL_HOST_LUT_IO_H
#define EIGCAL_HOST_LUT_IO_H

#include <stddef.h>
#include <stdint.h>
#include "eigcal/remap.h"
#include "eigcal/view.h"
#include "host/io/lut_check.h"

#define EIGCAL_LUT_MAGIC "EIGCALUT"  /* first 8 bytes of a binary pack */
#define EIGCAL_LUT_VERSION 1
#define EIGCAL_LUT_NAME_LEN 32       /* view name bytes in a binary record, NUL included */
#define EIGCAL_LUT_HEADER_BYTES 40
#define EIGCAL_LUT_RECORD_BYTES 256

/* One view of a pack. */
struct eigcal_lut_view {
    const char *name;                        /* C identifier characters, < 32 bytes */
    const struct eigcal_view *view;
    const struct eigcal_remap_table *table;  /* built (map, frac, mask set) */
    struct eigcal_remap_error error;         /* measured against the exact map */
};

/* What the pack was made from. */
struct eigcal_lut_info {
    const char *calib_path;  /* for the comment */
    uint64_t calib_hash;     /* eigcal_calib_hash_file of it */
    int src_width, src_height;
    const char *prefix;      /* C identifier prefix of the header's symbols */
    const char *command;     /* the command line, for the comment (may be NULL) */
};

/* The views a command line asks for (eigcal-rectify, eigcal-lut): named directions, or
 * one explicit rotation, all of one kind and size. */
struct eigcal_view_request {
    int kind;             /* enum eigcal_view_kind */
    int width, height;    /* output size; 0: the source size */
    double fov_deg;       /* horizontal field of view; 0: focal, or the default */
    double focal;         /* px (px per radian for panoramas); 0: from fov_deg */
    const char *names;    /* "front,left,..." or NULL */
    int has_rotation;     /* 1: one view from yaw, pitch, roll (then names must be NULL) */
    double yaw, pitch, roll; /* degrees */
};

/* A view with the name that labels it in files and symbols. */
struct eigcal_named_view {
    char name[EIGCAL_LUT_NAME_LEN];
    struct eigcal_view view;
};

#define EIGCAL_LUT_MAX_VIEWS 16
/* Default horizontal field of view: 90 degrees for perspective views, 180 for panoramas. */
#define EIGCAL_LUT_DEFAULT_FOV 90.0
#define EIGCAL_LUT_DEFAULT_PANO_FOV 180.0

/* Turn a request into views over a src_width x src_height source. Without names and
 * rotation: one "front" view; with a rotation: one view named "rotated". Returns the
 * number of views (1..max), or -EINVAL with err filled (unknown name, too many, bad size or
 * fov). */
int eigcal_view_request_build(const struct eigcal_view_request *r, int src_width,
                              int src_height, struct eigcal_named_view *out, int max,
                              char *err, size_t errlen);

/* 1 when s is a C identifier (letters, digits, '_', not starting with a digit). */
int eigcal_lut_is_identifier(const char *s);

/* Write views[0..nviews-1] as a C header or a binary pack (docs/remap-formats.md), with
 * the table check of each view (checks[nviews], eigcal_lut_check_table's results; NULL: not
 * checked): the header gets a comment per view with it, the pack's records its fields
 * (record bytes 232-255). Returns 0 or a negative errno with err filled. */
int eigcal_lut_write_header(const char *path, const struct eigcal_lut_info *info,
                            const struct eigcal_lut_view *views,
                            const struct eigcal_lut_check *checks, int nviews, char *err,
                            size_t errlen);
int eigcal_lut_write_binary(const char *path, const struct eigcal_lut_info *info,
                            const struct eigcal_lut_view *views,
                            const struct eigcal_lut_check *checks, int nviews, char *err,
                            size_t errlen);

#endif
