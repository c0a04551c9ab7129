/* host/io/lut_build.c: the checked tables of several views (host/calib/lut_build.h). */
#include "host/calib/lut_build.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

struct eigcal_lut_build_options eigcal_lut_build_options_default(void)
{
    struct eigcal_lut_build_options o;
    o.format = EIGCAL_REMAP_MESH;
    o.mesh_log2 = 4;
    o.mask = EIGCAL_LUT_MASK_BITS;
    o.max_error = EIGCAL_LUT_DEFAULT_MAX_ERROR;
    o.max_bytes = EIGCAL_LUT_DEFAULT_MAX_BYTES;
    return o;
}

int eigcal_lut_mask_from_name(const char *name)
{
    static const char *const names[] = {"bits", "spans", "none"};
    int k;
    for (k = 0; name != NULL && k < 3; k++)
        if (strcmp(name, names[k]) == 0)
            return k;
    return -EINVAL;
}

/* Every size, against the device and the budget, before anything is allocated: 0 or -EINVAL. */
static int check_sizes(struct eigcal_lut_set *s, const struct eigcal_lut_build_options *o,
                       int src_w, int src_h, const struct eigcal_named_view *views, int n,
                       char *err, size_t errlen)
{
    const char *fmt = eigcal_remap_format_name(o->format);
    size_t need = 0;
    char why[512];
    int i;
    for (i = 0; i < n; i++) {
        const struct eigcal_view *v = &views[i].view;
        size_t bytes;
        if (eigcal_remap_layout(&s->tables[i], o->format, v->width, v->height, o->mesh_log2)) {
            snprintf(err, errlen, "a %s table cannot hold a %dx%d view", fmt, v->width,
                     v->height);
            return -EINVAL;
        }
        if (eigcal_lut_check_device(o->format, v->width, v->height, src_w, src_h, o->mesh_log2,
                                    why, sizeof why)) {
            snprintf(err, errlen, "view %s: %s", views[i].name, why);
            return -EINVAL;
        }
        bytes = eigcal_lut_table_bytes(o->format, v->width, v->height, o->mesh_log2);
        need = bytes == 0 || need > (size_t)-1 - bytes ? (size_t)-1 : need + bytes;
    }
    if (need > o->max_bytes) {
        snprintf(err, errlen, "%d %s table%s of %dx%d take %zu bytes to build, more than the "
                              "memory budget of %zu bytes (--max-bytes); use a smaller --size, "
                              "a mesh format, fewer views, or raise --max-bytes", n, fmt,
                 n > 1 ? "s" : "", views[0].view.width, views[0].view.height, need,
                 o->max_bytes);
        return -EINVAL;
    }
    return 0;
}

/* Table i built, checked and given its mask kind: 0, -ENOMEM, -EINVAL, or the check's
 * -errno. */
static int build_one(struct eigcal_lut_set *s, int i, const struct eigcal_lut_build_options *o,
                     const struct eigcal_model *m, const struct eigcal_named_view *nv,
                     const struct eigcal_view_bounds *bounds, char *err, size_t errlen)
{
    struct eigcal_remap_table *t = &s->tables[i];
    const struct eigcal_view *v = &nv->view;
    struct eigcal_lut_check *c = &s->checks[i];
    int rc, k;
    /* zeroed: the TI LDC row padding the build does not write stays 0 */
    s->maps[i] = calloc(1, t->map_bytes);
    s->fracs[i] = t->frac_bytes ? calloc(1, t->frac_bytes) : NULL;
    s->masks[i] = calloc(1, t->mask_bytes);
    if (!s->maps[i] || !s->masks[i] || (t->frac_bytes && !s->fracs[i])) {
        snprintf(err, errlen, "no memory for the %s view's table", nv->name);
        return -ENOMEM;
    }
    rc = eigcal_remap_build(t, m, v, bounds, s->maps[i], s->fracs[i], s->masks[i]);
    if (rc) {
        snprintf(err, errlen, "view %s: %s", nv->name, eigcal_strerror(rc));
        return -EINVAL;
    }
    rc = eigcal_lut_check_table(t, s->masks[i], m, v, bounds, o->max_error,
                                o->mask != EIGCAL_LUT_MASK_NONE, c);
    if (rc) {
        snprintf(err, errlen, "view %s: cannot check the table against the model: %s", nv->name,
                 rc == -EINVAL ? "a NaN in the model or the table" : strerror(-rc));
        return rc < 0 ? rc : -EINVAL;
    }
    if (o->mask == EIGCAL_LUT_MASK_NONE && c->over > 0) {
        snprintf(err, errlen, "view %s: %ld valid px of the %s table are more than --max-error "
                              "%g px from the exact model (max %.4g px), and --mask none cannot "
                              "mark them invalid; use --mask bits or spans, a smaller "
                              "--mesh-log2 or view, or a larger --max-error", nv->name, c->over,
                 eigcal_remap_format_name(o->format), o->max_error, c->before.max_px);
        return -EINVAL;
    }
    s->lv[i].error = c->after;
    if (o->mask == EIGCAL_LUT_MASK_SPANS) {
        rc = EIGCAL_EFORMAT;
        s->spans[i] = malloc(EIGCAL_SPANS_BYTES(v->height, EIGCAL_MAX_SPAN_RUNS));
        if (!s->spans[i]) {
            snprintf(err, errlen, "no memory for the %s view's spans", nv->name);
            return -ENOMEM;
        }
        for (k = 1; k <= EIGCAL_MAX_SPAN_RUNS && rc == EIGCAL_EFORMAT; k++)
            rc = eigcal_remap_build_spans(t, k, s->spans[i]);
        if (rc) {
            snprintf(err, errlen, "view %s: some row has more than %d valid runs; use --mask "
                                  "bits", nv->name, EIGCAL_MAX_SPAN_RUNS);
            return -EINVAL;
        }
    }
    if (o->mask != EIGCAL_LUT_MASK_BITS)
        t->mask = NULL;
    s->lv[i].name = nv->name;
    s->lv[i].view = v;
    s->lv[i].table = t;
    return 0;
}

int eigcal_lut_set_build(struct eigcal_lut_set *s, const struct eigcal_lut_build_options *o,
                         const struct eigcal_model *m, int src_w, int src_h,
                         const struct eigcal_named_view *views, int n,
                         const struct eigcal_view_bounds *bounds, char *err, size_t errlen)
{
    int i, rc;
    memset(s, 0, sizeof *s);
    if (n < 1 || n > EIGCAL_LUT_MAX_VIEWS) {
        snprintf(err, errlen, "%d views: 1..%d can be built", n, EIGCAL_LUT_MAX_VIEWS);
        return -EINVAL;
    }
    s->n = n;
    if ((rc = check_sizes(s, o, src_w, src_h, views, n, err, errlen)) != 0)
        return rc;
    for (i = 0; i < n; i++)
        if ((rc = build_one(s, i, o, m, &views[i], bounds, err, errlen)) != 0)
            return rc;
    return 0;
}

void eigcal_lut_set_free(struct eigcal_lut_set *s)
{
    int i;
    for (i = 0; i < EIGCAL_LUT_MAX_VIEWS; i++) {
        free(s->maps[i]);
        free(s->fracs[i]);
        free(s->masks[i]);
        free(s->spans[i]);
        s->maps[i] = NULL;
        s->fracs[i] = NULL;
        s->masks[i] = NULL;
        s->spans[i] = NULL;
    }
    s->n = 0;
}
