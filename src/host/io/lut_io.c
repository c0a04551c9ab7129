/*
 * Writers of eigcal-lut's outputs: a C header of static const tables and a little-endian
 * binary pack (layouts in docs/remap-formats.md). Values are written element by element in
 * a fixed byte order, so a pack made on any host reads the same everywhere.
 */
#include "host/io/lut_io.h"
#include "host/util/atomic.h"
#include "host/util/errors.h"
#include "core/pack_layout.h"

#include <errno.h>
#include <inttypes.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

/* the writer's constants (lut_io.h) are the shared pack layout's */
PACK_ASSERT(lut_io_sizes, EIGCAL_LUT_HEADER_BYTES == PACK_HEADER_BYTES
                          && EIGCAL_LUT_RECORD_BYTES == PACK_RECORD_BYTES
                          && EIGCAL_LUT_VERSION == PACK_VERSION
                          && EIGCAL_LUT_NAME_LEN == PACK_R_NAME_SIZE);

int eigcal_lut_is_identifier(const char *s)
{
    const char *p;
    if (!s || !*s || (*s >= '0' && *s <= '9')) return 0;
    for (p = s; *p; p++) {
        char c = *p;
        if (!((c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9')
              || c == '_'))
            return 0;
    }
    return 1;
}

int eigcal_view_request_build(const struct eigcal_view_request *r, int src_width,
                              int src_height, struct eigcal_named_view *out, int max,
                              char *err, size_t errlen)
{
    int w, h, n = 0, rc;
    double focal;
    if (!r || !out || max < 1) {
        eigcal_set_err(err, errlen, "no room for views");
        return -EINVAL;
    }
    w = r->width > 0 ? r->width : src_width;
    h = r->height > 0 ? r->height : src_height;
    if (w <= 0 || h <= 0 || w > 32767 || h > 32767) {
        eigcal_set_err(err, errlen, "view size %dx%d out of range (1..32767)", w, h);
        return -EINVAL;
    }
    if (r->focal > 0.0) {
        focal = r->focal;
    } else {
        double fov = r->fov_deg > 0.0 ? r->fov_deg
                   : (r->kind == EIGCAL_VIEW_PERSPECTIVE ? EIGCAL_LUT_DEFAULT_FOV
                                                         : EIGCAL_LUT_DEFAULT_PANO_FOV);
        focal = eigcal_view_focal_for_fov(r->kind, w, fov);
        if (!(focal > 0.0)) {
            eigcal_set_err(err, errlen, "field of view %g degrees is out of range for a %s view "
                           "(perspective: below 180, panoramas: up to 360)", fov,
                           eigcal_view_kind_name(r->kind) ? eigcal_view_kind_name(r->kind) : "?");
            return -EINVAL;
        }
    }
    if (r->has_rotation) {
        if (r->names) {
            eigcal_set_err(err, errlen, "give either named views or yaw/pitch/roll, not both");
            return -EINVAL;
        }
        rc = eigcal_view_init(&out[0].view, r->kind, w, h, focal);
        if (!rc) rc = eigcal_view_rotate(&out[0].view, r->yaw, r->pitch, r->roll);
        if (rc) {
            eigcal_set_err(err, errlen, "bad view: %s", eigcal_strerror(rc));
            return eigcal_host_errno(rc);
        }
        snprintf(out[0].name, sizeof out[0].name, "rotated");
        return 1;
    }
    {
        const char *p = r->names ? r->names : "front";
        while (*p) {
            char name[EIGCAL_LUT_NAME_LEN];
            size_t len = strcspn(p, ",");
            int dir, k;
            if (len == 0 || len >= sizeof name) {
                eigcal_set_err(err, errlen,
                               "bad view list '%s' (use e.g. front,left,right,up,down)", r->names);
                return -EINVAL;
            }
            memcpy(name, p, len);
            name[len] = '\0';
            dir = eigcal_view_dir_from_name(name);
            if (dir < 0) {
                eigcal_set_err(err, errlen,
                               "unknown view '%s' (known: front, left, right, up, down)", name);
                return -EINVAL;
            }
            for (k = 0; k < n; k++)
                if (strcmp(out[k].name, name) == 0) {
                    eigcal_set_err(err, errlen, "view '%s' given twice", name);
                    return -EINVAL;
                }
            if (n >= max) {
                eigcal_set_err(err, errlen, "too many views (at most %d)", max);
                return -EINVAL;
            }
            rc = eigcal_view_init(&out[n].view, r->kind, w, h, focal);
            if (!rc) rc = eigcal_view_set_direction(&out[n].view, dir);
            if (rc) {
                eigcal_set_err(err, errlen, "bad view: %s", eigcal_strerror(rc));
                return eigcal_host_errno(rc);
            }
            snprintf(out[n].name, sizeof out[n].name, "%s", name);
            n++;
            p += len;
            if (*p == ',') {
                p++;
                if (!*p) {
                    eigcal_set_err(err, errlen, "bad view list '%s' (trailing comma)", r->names);
                    return -EINVAL;
                }
            }
        }
    }
    return n;
}

static int check_views(const struct eigcal_lut_info *info, const struct eigcal_lut_view *views,
                       int nviews, const char *path, char *err, size_t errlen)
{
    int i, j;
    if (!info || !views || nviews <= 0) {
        eigcal_set_err(err, errlen, "%s: no views to write", path);
        return -EINVAL;
    }
    for (i = 0; i < nviews; i++) {
        const struct eigcal_remap_table *t = views[i].table;
        if (!eigcal_lut_is_identifier(views[i].name)
            || strlen(views[i].name) >= EIGCAL_LUT_NAME_LEN) {
            eigcal_set_err(err, errlen, "%s: view name '%s' is not a C identifier of < %d bytes",
                           path, views[i].name ? views[i].name : "", EIGCAL_LUT_NAME_LEN);
            return -EINVAL;
        }
        if (!t || !t->map || !views[i].view || (t->format == EIGCAL_REMAP_OPENCV && !t->frac)) {
            eigcal_set_err(err, errlen, "%s: view '%s' has no table", path, views[i].name);
            return -EINVAL;
        }
        for (j = 0; j < i; j++)
            if (strcmp(views[i].name, views[j].name) == 0) {
                eigcal_set_err(err, errlen, "%s: view name '%s' used twice", path, views[i].name);
                return -EINVAL;
            }
    }
    return 0;
}

/* ---- C header ---- */

static const char *elem_type(int format)
{
    switch (format) {
    case EIGCAL_REMAP_FLOAT: return "float";
    case EIGCAL_REMAP_OPENCV: return "int16_t";
    case EIGCAL_REMAP_MESH:
    case EIGCAL_REMAP_MESH_CUBIC: return "int32_t";
    case EIGCAL_REMAP_TI_LDC: return "int16_t";
    default: return "uint32_t";
    }
}

static size_t elem_size(int format)
{
    return format == EIGCAL_REMAP_OPENCV || format == EIGCAL_REMAP_TI_LDC ? 2u : 4u;
}

static void put_elem(FILE *f, int format, const void *map, size_t k)
{
    char buf[64];
    switch (format) {
    case EIGCAL_REMAP_FLOAT:
        snprintf(buf, sizeof buf, "%.9g", (double)((const float *)map)[k]);
        fprintf(f, "%s%s", buf, strpbrk(buf, ".eEn") ? "f" : ".0f");
        break;
    case EIGCAL_REMAP_OPENCV:
    case EIGCAL_REMAP_TI_LDC:
        fprintf(f, "%d", (int)((const int16_t *)map)[k]);
        break;
    case EIGCAL_REMAP_MESH:
    case EIGCAL_REMAP_MESH_CUBIC:
        fprintf(f, "%ld", (long)((const int32_t *)map)[k]);
        break;
    default:
        fprintf(f, "0x%08lxu", (unsigned long)((const uint32_t *)map)[k]);
        break;
    }
}

/* The alignment every table array gets (16 bytes: TI LDC needs it for its mesh base, and
 * it is harmless elsewhere), defined once per translation unit. A compiler with neither
 * gcc's attribute nor C11's _Alignas gets a union with the widest scalar types instead
 * (16 bytes where long double is, e.g. x86-64; define EIGCAL_LUT_ALIGN16 before including
 * the header on others). */
static void put_align_macros(FILE *f)
{
    fprintf(f,
            "#ifndef EIGCAL_LUT_ALIGN16\n"
            "#  if (defined(__GNUC__) || defined(__clang__)) && !defined(EIGCAL_LUT_NO_ATTRIBUTE)\n"
            "#    define EIGCAL_LUT_ALIGN16 __attribute__((aligned(16)))\n"
            "#  elif defined(__STDC_VERSION__) && __STDC_VERSION__ >= 201112L\n"
            "#    define EIGCAL_LUT_ALIGN16 _Alignas(16)\n"
            "#  else\n"
            "#    define EIGCAL_LUT_ALIGN16\n"
            "#    define EIGCAL_LUT_ALIGN_MEMBERS long double eigcal_align_ld_; void *eigcal_align_p_; "
            "uint64_t eigcal_align_u_;\n"
            "#  endif\n"
            "#endif\n"
            "#ifndef EIGCAL_LUT_ALIGN_MEMBERS\n"
            "#  define EIGCAL_LUT_ALIGN_MEMBERS\n"
            "#endif\n\n");
}

/* A table array PREFIX_NAME_SUFFIX of count elements of type, 16-byte aligned: a union
 * object PREFIX_NAME_SUFFIX_u and a macro naming its array. */
static void open_array(FILE *f, const char *type, const char *p, const char *n,
                       const char *suffix, size_t count)
{
    fprintf(f, "static EIGCAL_LUT_ALIGN16 const union { %s v[%zu]; EIGCAL_LUT_ALIGN_MEMBERS } "
               "%s_%s_%s_u = { {", type, count, p, n, suffix);
}

static void close_array(FILE *f, const char *p, const char *n, const char *suffix)
{
    fprintf(f, "\n} };\n#define %s_%s_%s (%s_%s_%s_u.v)\n", p, n, suffix, p, n, suffix);
}

/* 1 when element k of table t is TI LDC row padding (written as 0). */
static int is_padding(const struct eigcal_remap_table *t, size_t k)
{
    size_t per_row;
    if (t->format != EIGCAL_REMAP_TI_LDC || t->stride == 0) return 0;
    per_row = t->stride / 2u;
    return k % per_row >= (size_t)t->cols * 2u;
}

/* Comment text: printable ASCII, no '*' or '/' (so nothing can end or open a comment). */
static void put_comment_text(FILE *f, const char *s)
{
    for (; *s; s++) {
        unsigned char c = (unsigned char)*s;
        fputc(c < 0x20 || c > 0x7e || c == '*' || c == '/' ? '_' : c, f);
    }
}

static void put_desc_type(FILE *f)
{
    fprintf(f,
            "#ifndef EIGCAL_LUT_DESC_DEFINED\n"
            "#define EIGCAL_LUT_DESC_DEFINED\n"
            "/* One remap table of an eigcal-lut pack (docs/remap-formats.md). */\n"
            "struct eigcal_lut_desc {\n"
            "    const char *name;          /* the view */\n"
            "    int format;                /* 0 float, 1 opencv, 2 mesh, 3 ti-ldc, 4 dw100, 5 mesh-cubic */\n"
            "    int width, height;         /* output size, px */\n"
            "    int src_width, src_height; /* fisheye image size, px */\n"
            "    int mesh_log2;             /* node step 2^m px (meshes), 0 for dense */\n"
            "    int frac_bits;             /* fractional bits of the coordinates */\n"
            "    int cols, rows;            /* table entries per row, rows */\n"
            "    uint32_t stride;           /* bytes per table row */\n"
            "    uint32_t map_bytes, frac_bytes, mask_bytes; /* mask_bytes 0: no mask */\n"
            "    int view_kind;             /* 0 perspective, 1 cylindrical, 2 equirect */\n"
            "    double focal, cx, cy;      /* px (px per radian for panoramas) */\n"
            "    double R[9];               /* view -> camera rotation, row-major */\n"
            "    uint64_t calib_hash;       /* FNV-1a 64 of the calibration file */\n"
            "    double err_max_px, err_rms_px; /* interpolation error vs the exact map */\n"
            "    const void *map;           /* the coordinates (type per format) */\n"
            "    const uint16_t *frac;      /* opencv: (fy << 5) | fx per pixel, else 0 */\n"
            "    const uint8_t *mask;       /* valid bit per output pixel, LSB first, or 0 */\n"
            "    int span_runs;             /* runs per row of spans (0: no spans) */\n"
            "    uint32_t spans_bytes;\n"
            "    const uint16_t *spans;     /* per row span_runs (begin, end) pairs, or 0 */\n"
            "};\n"
            "#endif\n\n");
}

/* The validity data a table carries: the mask if any, else the spans, else nothing. */
static size_t mask_bytes_of(const struct eigcal_remap_table *t)
{
    return t->mask ? t->mask_bytes : 0u;
}

static size_t spans_bytes_of(const struct eigcal_remap_table *t)
{
    return !t->mask && t->spans ? EIGCAL_SPANS_BYTES(t->height, t->span_runs) : 0u;
}

/* "PREFIX_NAME_SUFFIX" or "0" into buf. */
static const char *sym(char *buf, size_t len, int present, const char *p, const char *n,
                       const char *suffix)
{
    if (present) snprintf(buf, len, "%s_%s_%s", p, n, suffix);
    else snprintf(buf, len, "0");
    return buf;
}

static void put_view(FILE *f, const struct eigcal_lut_info *info, const struct eigcal_lut_view *lv,
                     const struct eigcal_lut_check *ck)
{
    const struct eigcal_remap_table *t = lv->table;
    const struct eigcal_view *v = lv->view;
    const char *p = info->prefix, *n = lv->name;
    const size_t mb = mask_bytes_of(t), sb = spans_bytes_of(t);
    size_t k, count = t->map_bytes / elem_size(t->format);
    char sfrac[128], smask[128], sspans[128];
    int i;

    sym(sfrac, sizeof sfrac, t->format == EIGCAL_REMAP_OPENCV, p, n, "frac");
    sym(smask, sizeof smask, mb > 0, p, n, "mask");
    sym(sspans, sizeof sspans, sb > 0, p, n, "spans");
    fprintf(f,
            "/* view %s: %s %dx%d, focal %.6g, format %s", n,
            eigcal_view_kind_name(v->kind) ? eigcal_view_kind_name(v->kind) : "?", v->width,
            v->height, v->focal, eigcal_remap_format_name(t->format));
    if (t->format >= EIGCAL_REMAP_MESH) fprintf(f, ", node step %d px", 1 << t->mesh_log2);
    fprintf(f,
            "\n * interpolation error against the exact map: max %.4g px, RMS %.4g px over %ld"
            " valid px\n * memory: map %zu + frac %zu + mask %zu + spans %zu = %zu bytes */\n",
            lv->error.max_px, lv->error.rms_px, lv->error.count, t->map_bytes, t->frac_bytes,
            mb, sb, t->map_bytes + t->frac_bytes + mb + sb);
    if (ck)
        fprintf(f,
                "/* view %s: checked at every valid pixel against the exact model: max %.4g px"
                " before masking;\n * %ld px over --max-error %.4g px, %ld of them masked;"
                " after: max %.4g px, RMS %.4g px over %ld px */\n",
                n, ck->before.max_px, ck->over, ck->max_error, ck->masked, ck->after.max_px,
                ck->after.rms_px, ck->after.count);

    open_array(f, elem_type(t->format), p, n, "map", count);
    for (k = 0; k < count; k++) {
        fputs(k % 12 == 0 ? "\n    " : " ", f);
        if (is_padding(t, k)) fputc('0', f);
        else put_elem(f, t->format, t->map, k);
        fputc(',', f);
    }
    close_array(f, p, n, "map");
    if (t->format == EIGCAL_REMAP_OPENCV) {
        size_t nf = t->frac_bytes / 2u;
        open_array(f, "uint16_t", p, n, "frac", nf);
        for (k = 0; k < nf; k++) fprintf(f, "%s%u,", k % 16 == 0 ? "\n    " : " ", t->frac[k]);
        close_array(f, p, n, "frac");
    }
    if (mb) {
        open_array(f, "uint8_t", p, n, "mask", mb);
        for (k = 0; k < mb; k++)
            fprintf(f, "%s0x%02x,", k % 16 == 0 ? "\n    " : " ", (unsigned)t->mask[k]);
        close_array(f, p, n, "mask");
    }
    if (sb) {
        open_array(f, "uint16_t", p, n, "spans", sb / 2u);
        for (k = 0; k < sb / 2u; k++)
            fprintf(f, "%s%u,", k % 16 == 0 ? "\n    " : " ", (unsigned)t->spans[k]);
        close_array(f, p, n, "spans");
    }

    fprintf(f, "static const struct eigcal_lut_desc %s_%s = {\n", p, n);
    fprintf(f, "    \"%s\", %d, %d, %d, %d, %d, %d, %d, %d, %d,\n", n, t->format, t->width,
            t->height, info->src_width, info->src_height, t->mesh_log2, t->frac_bits, t->cols,
            t->rows);
    fprintf(f, "    %zuu, %zuu, %zuu, %zuu,\n", t->stride, t->map_bytes, t->frac_bytes, mb);
    fprintf(f, "    %d, %.17g, %.17g, %.17g,\n    {", v->kind, v->focal, v->cx, v->cy);
    for (i = 0; i < 9; i++) fprintf(f, "%s%.17g", i ? ", " : " ", v->R[i]);
    fprintf(f, " },\n    UINT64_C(0x%016" PRIx64 "), %.6g, %.6g,\n", info->calib_hash,
            lv->error.max_px, lv->error.rms_px);
    fprintf(f, "    %s_%s_map, %s, %s,\n    %d, %zuu, %s\n};\n", p, n, sfrac, smask,
            sb ? t->span_runs : 0, sb, sspans);
    fprintf(f,
            "#ifdef EIGCAL_REMAP_H\n"
            "static const struct eigcal_remap_table %s_%s_table = {\n"
            "    .format = %d, .width = %d, .height = %d, .mesh_log2 = %d, .frac_bits = %d,\n"
            "    .cols = %d, .rows = %d, .stride = %zu, .map_bytes = %zu, .frac_bytes = %zu,\n"
            "    .mask_bytes = %zu, .src_width = %d, .src_height = %d,\n"
            "    .map = %s_%s_map, .frac = %s, .mask = %s,\n"
            "    .span_runs = %d, .spans = %s\n"
            "};\n#endif\n\n",
            p, n, t->format, t->width, t->height, t->mesh_log2, t->frac_bits, t->cols, t->rows,
            t->stride, t->map_bytes, t->frac_bytes, mb, info->src_width, info->src_height, p, n,
            sfrac, smask, sb ? t->span_runs : 0, sspans);
}

/* The end of both writers: commit the temporary file, or remove it when a write failed
 * (bad, or an error on the stream). 0, or -errno (-EIO when none is known) with err filled. */
static int finish_write(FILE *f, const char *tmp, const char *path, int bad, char *err,
                        size_t errlen)
{
    int rc;
    if (bad || ferror(f)) {
        int e = errno ? errno : EIO;
        eigcal_atomic_abort(f, tmp);
        eigcal_set_err(err, errlen, "%s: %s", path, strerror(e));
        return -e;
    }
    rc = eigcal_atomic_commit(f, tmp, path);
    if (rc) {
        eigcal_set_err(err, errlen, "%s: %s", path, strerror(-rc));
        return rc;
    }
    return 0;
}

int eigcal_lut_write_header(const char *path, const struct eigcal_lut_info *info,
                            const struct eigcal_lut_view *views,
                            const struct eigcal_lut_check *checks, int nviews, char *err,
                            size_t errlen)
{
    char tmp[4200], base[256];
    FILE *f;
    int i;
    if (check_views(info, views, nviews, path, err, errlen)) return -EINVAL;
    if (!eigcal_lut_is_identifier(info->prefix)) {
        eigcal_set_err(err, errlen, "%s: prefix '%s' is not a C identifier", path,
                       info->prefix ? info->prefix : "");
        return -EINVAL;
    }
    f = eigcal_atomic_open(path, tmp, sizeof tmp);
    if (!f) {
        int e = errno;
        eigcal_set_err(err, errlen, "%s: %s", path, strerror(e));
        return -e;
    }
    eigcal_lut_sanitize_name(info->calib_path, base, sizeof base);
    fprintf(f, "/*\n * Remap tables generated by eigcal-lut: do not edit.\n");
    fprintf(f, " * calibration: %s (FNV-1a 64: 0x%016" PRIx64 "), source %dx%d\n", base,
            info->calib_hash, info->src_width, info->src_height);
    if (info->command) {
        fputs(" * command: ", f);
        put_comment_text(f, info->command);
        fputc('\n', f);
    }
    fprintf(f, " * layouts: docs/remap-formats.md. Include eigcal/remap.h first to get\n"
               " * ready struct eigcal_remap_table values (%s_<view>_table).\n */\n",
            info->prefix);
    fprintf(f, "#ifndef %s_H\n#define %s_H\n\n#include <stdint.h>\n\n", info->prefix,
            info->prefix);
    put_desc_type(f);
    put_align_macros(f);
    for (i = 0; i < nviews; i++)
        put_view(f, info, &views[i], checks ? &checks[i] : NULL);
    fprintf(f, "#define %s_NVIEWS %d\n", info->prefix, nviews);
    fprintf(f, "static const struct eigcal_lut_desc *const %s_views[%d] = {", info->prefix,
            nviews);
    for (i = 0; i < nviews; i++) fprintf(f, "%s&%s_%s", i ? ", " : " ", info->prefix, views[i].name);
    fprintf(f, " };\n\n#endif\n");
    return finish_write(f, tmp, path, 0, err, errlen);
}

/* ---- binary pack ---- */

static void le16(uint8_t *b, uint32_t v)
{
    b[0] = (uint8_t)(v & 0xffu);
    b[1] = (uint8_t)((v >> 8) & 0xffu);
}

static void le32(uint8_t *b, uint32_t v)
{
    le16(b, v & 0xffffu);
    le16(b + 2, v >> 16);
}

static void le64(uint8_t *b, uint64_t v)
{
    le32(b, (uint32_t)(v & 0xffffffffu));
    le32(b + 4, (uint32_t)(v >> 32));
}

static void led(uint8_t *b, double d)
{
    uint64_t u;
    memcpy(&u, &d, sizeof u);
    le64(b, u);
}

static size_t align16(size_t n)
{
    return (n + PACK_TABLE_ALIGN - 1u) / PACK_TABLE_ALIGN * PACK_TABLE_ALIGN;
}

/* Write n bytes of elements of size es from p in little-endian order. */
static int put_le(FILE *f, const void *p, size_t n, size_t es)
{
    const uint8_t *s = p;
    uint8_t buf[4096];
    size_t k = 0, used = 0;
    while (k < n) {
        if (es == 2) {
            uint16_t v;
            memcpy(&v, s + k, 2);
            le16(buf + used, v);
        } else if (es == 4) {
            uint32_t v;
            memcpy(&v, s + k, 4);
            le32(buf + used, v);
        } else {
            buf[used] = s[k];
        }
        k += es;
        used += es;
        if (used == sizeof buf || k >= n) {
            if (fwrite(buf, 1, used, f) != used) return -EIO;
            used = 0;
        }
    }
    return 0;
}

static int put_zeros(FILE *f, size_t n)
{
    static const uint8_t z[16];
    while (n > 0) {
        size_t m = n < sizeof z ? n : sizeof z;
        if (fwrite(z, 1, m, f) != m) return -EIO;
        n -= m;
    }
    return 0;
}

/* The map of t, with TI LDC row padding written as 0 whatever the buffer holds. */
static int put_map(FILE *f, const struct eigcal_remap_table *t)
{
    size_t es = elem_size(t->format), row = (size_t)t->cols * 4u;
    int j;
    if (t->format != EIGCAL_REMAP_TI_LDC || t->stride <= row)
        return put_le(f, t->map, t->map_bytes, es);
    for (j = 0; j < t->rows; j++) {
        if (put_le(f, (const uint8_t *)t->map + (size_t)j * t->stride, row, es)) return -EIO;
        if (put_zeros(f, t->stride - row)) return -EIO;
    }
    return 0;
}

int eigcal_lut_write_binary(const char *path, const struct eigcal_lut_info *info,
                            const struct eigcal_lut_view *views,
                            const struct eigcal_lut_check *checks, int nviews, char *err,
                            size_t errlen)
{
    char tmp[4200];
    uint8_t head[EIGCAL_LUT_HEADER_BYTES], rec[EIGCAL_LUT_RECORD_BYTES];
    size_t off, pos;
    FILE *f;
    int i, j, bad = 0;
    if (check_views(info, views, nviews, path, err, errlen)) return -EINVAL;
    f = eigcal_atomic_open(path, tmp, sizeof tmp);
    if (!f) {
        int e = errno;
        eigcal_set_err(err, errlen, "%s: %s", path, strerror(e));
        return -e;
    }
    memset(head, 0, sizeof head);
    memcpy(head + PACK_H_MAGIC, EIGCAL_LUT_MAGIC, PACK_MAGIC_SIZE);
    le32(head + PACK_H_VERSION, EIGCAL_LUT_VERSION);
    le32(head + PACK_H_NVIEWS, (uint32_t)nviews);
    le64(head + PACK_H_CALIB_HASH, info->calib_hash);
    le32(head + PACK_H_SRC_WIDTH, (uint32_t)info->src_width);
    le32(head + PACK_H_SRC_HEIGHT, (uint32_t)info->src_height);
    le32(head + PACK_H_HEADER_SIZE, EIGCAL_LUT_HEADER_BYTES);
    le32(head + PACK_H_RECORD_SIZE, EIGCAL_LUT_RECORD_BYTES);
    bad |= fwrite(head, 1, sizeof head, f) != sizeof head;

    off = align16(EIGCAL_LUT_HEADER_BYTES + (size_t)nviews * EIGCAL_LUT_RECORD_BYTES);
    for (i = 0; i < nviews; i++) {
        const struct eigcal_remap_table *t = views[i].table;
        const struct eigcal_view *v = views[i].view;
        memset(rec, 0, sizeof rec);
        memcpy(rec + PACK_R_NAME, views[i].name, strlen(views[i].name));
        le32(rec + PACK_R_FORMAT, (uint32_t)t->format);
        le32(rec + PACK_R_WIDTH, (uint32_t)t->width);
        le32(rec + PACK_R_HEIGHT, (uint32_t)t->height);
        le32(rec + PACK_R_MESH_LOG2, (uint32_t)t->mesh_log2);
        le32(rec + PACK_R_FRAC_BITS, (uint32_t)t->frac_bits);
        le32(rec + PACK_R_COLS, (uint32_t)t->cols);
        le32(rec + PACK_R_ROWS, (uint32_t)t->rows);
        le32(rec + PACK_R_STRIDE, (uint32_t)t->stride);
        le32(rec + PACK_R_MAP_BYTES, (uint32_t)t->map_bytes);
        le32(rec + PACK_R_FRAC_BYTES, (uint32_t)t->frac_bytes);
        le32(rec + PACK_R_MASK_BYTES, (uint32_t)mask_bytes_of(t));
        le32(rec + PACK_R_VIEW_KIND, (uint32_t)v->kind);
        led(rec + PACK_R_FOCAL, v->focal);
        led(rec + PACK_R_CX, v->cx);
        led(rec + PACK_R_CY, v->cy);
        for (j = 0; j < 9; j++) led(rec + PACK_R_ROT + 8 * j, v->R[j]);
        led(rec + PACK_R_ERR_MAX, views[i].error.max_px);
        led(rec + PACK_R_ERR_RMS, views[i].error.rms_px);
        le64(rec + PACK_R_OFF_MAP, (uint64_t)off);
        off = align16(off + t->map_bytes);
        le64(rec + PACK_R_OFF_FRAC, t->frac_bytes ? (uint64_t)off : 0u);
        off = align16(off + t->frac_bytes);
        le64(rec + PACK_R_OFF_MASK, mask_bytes_of(t) ? (uint64_t)off : 0u);
        off = align16(off + mask_bytes_of(t));
        le64(rec + PACK_R_OFF_SPANS, spans_bytes_of(t) ? (uint64_t)off : 0u);
        le32(rec + PACK_R_SPAN_RUNS, spans_bytes_of(t) ? (uint32_t)t->span_runs : 0u);
        le32(rec + PACK_R_SPANS_BYTES, (uint32_t)spans_bytes_of(t));
        off = align16(off + spans_bytes_of(t));
        if (checks) {
            const struct eigcal_lut_check *ck = &checks[i];
            led(rec + PACK_R_CHECK_TOL, ck->max_error);
            le32(rec + PACK_R_CHECK_MASKED, (uint32_t)ck->masked);
            le32(rec + PACK_R_CHECK_VALID, (uint32_t)ck->after.count);
            led(rec + PACK_R_CHECK_BEFORE, ck->before.max_px);
        }
        bad |= fwrite(rec, 1, sizeof rec, f) != sizeof rec;
    }
    pos = EIGCAL_LUT_HEADER_BYTES + (size_t)nviews * EIGCAL_LUT_RECORD_BYTES;
    bad |= put_zeros(f, align16(pos) - pos) != 0;
    pos = align16(pos);
    for (i = 0; i < nviews && !bad; i++) {
        const struct eigcal_remap_table *t = views[i].table;
        bad |= put_map(f, t) != 0;
        pos += t->map_bytes;
        bad |= put_zeros(f, align16(pos) - pos) != 0;
        pos = align16(pos);
        if (t->frac_bytes) {
            bad |= put_le(f, t->frac, t->frac_bytes, 2u);
            pos += t->frac_bytes;
            bad |= put_zeros(f, align16(pos) - pos) != 0;
            pos = align16(pos);
        }
        if (mask_bytes_of(t)) {
            bad |= put_le(f, t->mask, t->mask_bytes, 1u);
            pos += t->mask_bytes;
            bad |= put_zeros(f, align16(pos) - pos) != 0;
            pos = align16(pos);
        }
        if (spans_bytes_of(t)) {
            bad |= put_le(f, t->spans, spans_bytes_of(t), 2u);
            pos += spans_bytes_of(t);
            bad |= put_zeros(f, align16(pos) - pos) != 0;
            pos = align16(pos);
        }
    }
    return finish_write(f, tmp, path, bad, err, errlen);
}
