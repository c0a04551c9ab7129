/* host/calib/validate_report.c: JSON, plots and verdicts of eigcal-validate and
 * eigcal-compare (see validate_report.h). */
#include "host/calib/validate_report.h"

#include <cairo.h>
#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "host/calib/plot.h"
#include "host/util/atomic.h"

#define PLOT_FONT "DejaVu Sans"
#define PLOT_W 1000
#define PLOT_H 650

struct eigcal_validate_meta eigcal_validate_meta_default(void)
{
    struct eigcal_validate_meta m;
    m.tool = "";
    m.calib_path = "";
    m.input_path = "";
    m.width = m.height = 0;
    m.max_rms_px = NAN;
    m.max_px = NAN;
    return m;
}

static int given(double t)
{
    return t > 0.0 && isfinite(t);
}

int eigcal_validate_verdict(const struct eigcal_validate_result *v, const struct eigcal_validate_meta *meta,
                            char *why, size_t whylen)
{
    int any = 0, fail = 0;
    char buf[256] = "";
    size_t used = 0;
    if (given(meta->max_rms_px)) {
        any = 1;
        if (v->overall.rms_px > meta->max_rms_px) fail = 1;
        used += (size_t)snprintf(buf + used, sizeof buf - used, "rms %.3f px %s %.3g px", v->overall.rms_px,
                                 v->overall.rms_px > meta->max_rms_px ? ">" : "<=", meta->max_rms_px);
    }
    if (given(meta->max_px) && used < sizeof buf) {
        any = 1;
        if (v->overall.max_px > meta->max_px) fail = 1;
        snprintf(buf + used, sizeof buf - used, "%smax %.3f px %s %.3g px", used ? ", " : "", v->overall.max_px,
                 v->overall.max_px > meta->max_px ? ">" : "<=", meta->max_px);
    }
    if (why && whylen) snprintf(why, whylen, "%s", any ? buf : "no threshold given: --max-rms, --max-px");
    return any ? !fail : -1;
}

int eigcal_compare_verdict(const struct eigcal_compare_result *c, const struct eigcal_validate_meta *meta,
                           char *why, size_t whylen)
{
    if (!given(meta->max_px)) {
        if (why && whylen) snprintf(why, whylen, "no threshold given: --max-px");
        return -1;
    }
    if (why && whylen)
        snprintf(why, whylen, "max %.3f px %s %.3g px", c->overall.max_px,
                 c->overall.max_px > meta->max_px ? ">" : "<=", meta->max_px);
    return c->overall.max_px <= meta->max_px;
}

/* ---- JSON by hand (the calib folder draws with cairo and does not link jansson) ---- */

static void jstr(FILE *f, const char *s)
{
    fputc('"', f);
    for (; s && *s; s++) {
        unsigned char ch = (unsigned char)*s;
        if (ch == '"' || ch == '\\') fprintf(f, "\\%c", ch);
        else if (ch < 0x20) fprintf(f, "\\u%04x", ch);
        else fputc(ch, f);
    }
    fputc('"', f);
}

static void jnum(FILE *f, double x)
{
    if (isfinite(x)) fprintf(f, "%.10g", x);
    else fputs("null", f);
}

/* x, then ', "key": ' and y, both as jnum writes them. */
static void jnum_then(FILE *f, double x, const char *key, double y)
{
    jnum(f, x);
    fprintf(f, ", \"%s\": ", key);
    jnum(f, y);
}

/* The opening of theta band b's entry in "by_theta" (after a comma unless it is the first):
 * its range, then the caller's fields. */
static void band_open(FILE *f, int b, int *first)
{
    double lo, hi;
    eigcal_validate_band_range(b, &lo, &hi);
    fprintf(f, "%s\n    {\"theta_min_deg\": %g, \"theta_max_deg\": %g, ", *first ? "" : ",", lo, hi);
    *first = 0;
}

static void jint_or_null(FILE *f, int v)
{
    if (v >= 0) fprintf(f, "%d", v);
    else fputs("null", f);
}

/* Numbers in JSON with a "." decimal separator whatever the locale: the tools run in "C". */
static FILE *mem_open(struct eigcal_outfile *out, char **buf, size_t *len, char *err, size_t errlen)
{
    FILE *f;
    out->data = NULL;
    out->len = 0;
    *buf = NULL;
    *len = 0;
    f = open_memstream(buf, len);
    if (!f) eigcal_set_err(err, errlen, "out of memory");
    return f;
}

static int mem_close(FILE *f, struct eigcal_outfile *out, char **buf, size_t *len, char *err, size_t errlen)
{
    int bad = ferror(f);
    if (fclose(f) != 0 || bad) {
        free(*buf);
        eigcal_set_err(err, errlen, "out of memory formatting the results");
        return -ENOMEM;
    }
    out->data = (unsigned char *)*buf;
    out->len = *len;
    return 0;
}

static void json_head(FILE *f, const char *format, const struct eigcal_validate_meta *meta, const char *k1,
                      const char *k2)
{
    fprintf(f, "{\n  \"format\": ");
    jstr(f, format);
    fprintf(f, ",\n  \"version\": 1,\n  \"tool\": ");
    jstr(f, meta->tool);
    fprintf(f, ",\n  \"%s\": ", k1);
    jstr(f, meta->calib_path);
    fprintf(f, ",\n  \"%s\": ", k2);
    jstr(f, meta->input_path);
    fprintf(f, ",\n  \"image\": {\"width\": %d, \"height\": %d},\n", meta->width, meta->height);
}

static void json_verdict(FILE *f, int verdict, const char *why, const struct eigcal_validate_meta *meta, int rms)
{
    fprintf(f, "  \"thresholds\": {");
    if (rms) {
        fprintf(f, "\"max_rms_px\": ");
        jnum(f, given(meta->max_rms_px) ? meta->max_rms_px : (double)NAN);
        fprintf(f, ", ");
    }
    fprintf(f, "\"max_px\": ");
    jnum(f, given(meta->max_px) ? meta->max_px : (double)NAN);
    fprintf(f, "},\n  \"verdict\": \"%s\",\n  \"verdict_reason\": ", verdict < 0 ? "none" : verdict ? "pass" : "fail");
    jstr(f, why);
    fprintf(f, "\n}\n");
}

int eigcal_validate_json(const struct eigcal_validate_result *v, const struct eigcal_validate_meta *meta,
                         struct eigcal_outfile *out, char *err, size_t errlen)
{
    char *buf, why[256];
    size_t len;
    int k, b, first, verdict;
    FILE *f = mem_open(out, &buf, &len, err, errlen);
    if (!f) return -ENOMEM;
    verdict = eigcal_validate_verdict(v, meta, why, sizeof why);
    json_head(f, "eigcal-validation", meta, "calibration", "input");
    fprintf(f, "  \"lines_total\": %d,\n  \"lines_valid\": %d,\n  \"points_outside\": %ld,\n", v->nlines,
            v->lines_valid, v->points_outside);
    fprintf(f, "  \"overall\": {\"lines\": %d, \"points\": %ld, \"rms_px\": ", v->overall.nlines, v->overall.npoints);
    jnum_then(f, v->overall.rms_px, "max_px", v->overall.max_px);
    fprintf(f, "},\n  \"by_position\": [");
    for (k = 0; k < v->npositions; k++) {
        const struct eigcal_validate_position *p = &v->positions[k];
        fprintf(f, "%s\n    {\"position\": ", k ? "," : "");
        jint_or_null(f, p->position);
        fprintf(f, ", \"lines\": %d, \"points\": %ld, \"rms_px\": ", p->s.nlines, p->s.npoints);
        jnum_then(f, p->s.rms_px, "max_px", p->s.max_px);
        fputc('}', f);
    }
    fprintf(f, "\n  ],\n  \"by_theta\": [");
    for (b = 0, first = 1; b < EIGCAL_VALIDATE_NBANDS; b++) {
        if (v->bands[b].npoints == 0) continue;
        band_open(f, b, &first);
        fprintf(f, "\"lines\": %d, \"points\": %ld, \"rms_px\": ", v->bands[b].nlines,
                v->bands[b].npoints);
        jnum_then(f, v->bands[b].rms_px, "max_px", v->bands[b].max_px);
        fputc('}', f);
    }
    fprintf(f, "\n  ],\n  \"parallel\": {\"groups\": %d, \"rms_deg\": ", v->groups_valid);
    jnum_then(f, v->groups_valid ? v->parallel_rms_deg : (double)NAN, "max_deg", v->groups_valid ? v->parallel_max_deg : (double)NAN);
    fprintf(f, ", \"by_group\": [");
    for (k = 0, first = 1; k < v->ngroups; k++) {
        const struct eigcal_validate_group *g = &v->groups[k];
        if (!g->valid) continue;
        fprintf(f, "%s\n    {\"group\": %d, \"position\": ", first ? "" : ",", g->id);
        jint_or_null(f, g->position);
        fprintf(f, ", \"lines\": %d, \"rms_deg\": ", g->nlines);
        jnum_then(f, g->rms_deg, "max_deg", g->max_deg);
        fputc('}', f);
        first = 0;
    }
    fprintf(f, "%s]},\n  \"orthogonal\": {\"pairs\": %d, \"rms_deg\": ", first ? "" : "\n  ", v->pairs_valid);
    jnum_then(f, v->pairs_valid ? v->ortho_rms_deg : (double)NAN, "max_deg", v->pairs_valid ? v->ortho_max_deg : (double)NAN);
    fprintf(f, ", \"by_pair\": [");
    for (k = 0, first = 1; k < v->npairs; k++) {
        const struct eigcal_validate_pair *p = &v->pairs[k];
        if (!p->valid) continue;
        fprintf(f, "%s\n    {\"a\": %d, \"b\": %d, \"angle_deg\": ", first ? "" : ",", v->groups[p->a].id,
                v->groups[p->b].id);
        jnum_then(f, p->angle_deg, "error_deg", p->error_deg);
        fputc('}', f);
        first = 0;
    }
    fprintf(f, "%s]},\n  \"lines\": [", first ? "" : "\n  ");
    for (k = 0; k < v->nlines; k++) {
        const struct eigcal_validate_line *L = &v->lines[k];
        fprintf(f, "%s\n    {\"index\": %d, \"group\": ", k ? "," : "", k);
        jint_or_null(f, L->group >= 0 ? v->groups[L->group].id : -1);
        fprintf(f, ", \"position\": ");
        jint_or_null(f, L->position);
        fprintf(f, ", \"valid\": %s, \"points\": %d, \"outside\": %d, \"rms_px\": ", L->valid ? "true" : "false",
                L->npoints, L->noutside);
        jnum_then(f, L->valid ? L->rms_px : (double)NAN, "max_px", L->valid ? L->max_px : (double)NAN);
        fprintf(f, ", \"theta_min_deg\": ");
        jnum_then(f, L->valid ? L->theta_min_deg : (double)NAN, "theta_max_deg", L->valid ? L->theta_max_deg : (double)NAN);
        fprintf(f, ", \"theta_mean_deg\": ");
        jnum(f, L->valid ? L->theta_mean_deg : (double)NAN);
        fputc('}', f);
    }
    fprintf(f, "\n  ],\n");
    json_verdict(f, verdict, why, meta, 1);
    return mem_close(f, out, &buf, &len, err, errlen);
}

int eigcal_compare_json(const struct eigcal_compare_result *c, const struct eigcal_validate_meta *meta,
                        struct eigcal_outfile *out, char *err, size_t errlen)
{
    char *buf, why[256];
    size_t len;
    int b, first, verdict;
    FILE *f = mem_open(out, &buf, &len, err, errlen);
    if (!f) return -ENOMEM;
    verdict = eigcal_compare_verdict(c, meta, why, sizeof why);
    json_head(f, "eigcal-comparison", meta, "a", "b");
    fprintf(f, "  \"principal_point\": {\"du0\": ");
    jnum_then(f, c->du0, "dv0", c->dv0);
    fprintf(f, ", \"distance_px\": ");
    jnum(f, c->dpp);
    fprintf(f, "},\n  \"theta_max_deg\": ");
    jnum(f, c->theta_max_deg);
    fprintf(f, ",\n  \"valid_theta_max_deg\": {\"a\": ");
    jnum_then(f, c->theta_limit_a_deg, "b", c->theta_limit_b_deg);
    fprintf(f, "},\n  \"grid_step_px\": %d,\n  \"grid_points\": %ld,\n  \"outside\": %ld,\n", c->map_step,
            c->grid_points, c->outside);
    fprintf(f, "  \"overall\": {\"samples\": %ld, \"rms_px\": ", c->overall.n);
    jnum_then(f, c->overall.rms_px, "max_px", c->overall.max_px);
    fprintf(f, ", \"max_at\": [");
    jnum(f, c->max_x);
    fprintf(f, ", ");
    jnum(f, c->max_y);
    fprintf(f, "]},\n  \"a_to_b\": {\"samples\": %ld, \"rms_px\": ", c->ab.n);
    jnum_then(f, c->ab.rms_px, "max_px", c->ab.max_px);
    fprintf(f, "},\n  \"b_to_a\": {\"samples\": %ld, \"rms_px\": ", c->ba.n);
    jnum_then(f, c->ba.rms_px, "max_px", c->ba.max_px);
    fprintf(f, "},\n  \"by_theta\": [");
    for (b = 0, first = 1; b < EIGCAL_VALIDATE_NBANDS; b++) {
        if (c->bands[b].n == 0) continue;
        band_open(f, b, &first);
        fprintf(f, "\"samples\": %ld, \"rms_px\": ", c->bands[b].n);
        jnum_then(f, c->bands[b].rms_px, "max_px", c->bands[b].max_px);
        fputc('}', f);
    }
    fprintf(f, "\n  ],\n  \"r_theta_difference\": [");
    for (b = 0; b < c->ncurve; b++) {
        fprintf(f, "%s[", b ? ", " : "");
        jnum(f, c->curve[b][0]);
        fprintf(f, ", ");
        jnum(f, c->curve[b][3]);
        fputc(']', f);
    }
    fprintf(f, "],\n");
    json_verdict(f, verdict, why, meta, 0);
    return mem_close(f, out, &buf, &len, err, errlen);
}

/* ---- plotting ---- */

struct frame {
    double left, right, top, bottom; /* the plot area on the canvas */
    double x0, x1, y0, y1;           /* the data range */
};

static double fx(const struct frame *a, double x) { return a->left + (a->right - a->left) * (x - a->x0) / (a->x1 - a->x0); }
static double fy(const struct frame *a, double y) { return a->bottom - (a->bottom - a->top) * (y - a->y0) / (a->y1 - a->y0); }

/* A tick spacing of 1, 2 or 5 times a power of ten giving about n ticks over span. */
static double tick_step(double span, int n)
{
    double raw = span / (double)n, p = pow(10.0, floor(log10(raw))), m = raw / p;
    return (m < 1.5 ? 1.0 : m < 3.5 ? 2.0 : m < 7.5 ? 5.0 : 10.0) * p;
}

static void put_text(cairo_t *cr, double x, double y, double ax, double ay, double size, int bold, const char *s)
{
    cairo_text_extents_t te;
    cairo_select_font_face(cr, PLOT_FONT, CAIRO_FONT_SLANT_NORMAL, bold ? CAIRO_FONT_WEIGHT_BOLD : CAIRO_FONT_WEIGHT_NORMAL);
    cairo_set_font_size(cr, size);
    cairo_text_extents(cr, s, &te);
    cairo_move_to(cr, x - ax * te.width - te.x_bearing, y - ay * te.height - te.y_bearing);
    cairo_show_text(cr, s);
}

/* Grid, frame, ticks with labels and the axis titles. */
static void draw_frame(cairo_t *cr, const struct frame *a, const char *xlabel, const char *ylabel, int xticks)
{
    double sx = tick_step(a->x1 - a->x0, 10), sy = tick_step(a->y1 - a->y0, 8), v;
    char lab[32];
    cairo_set_line_width(cr, 1.0);
    cairo_set_source_rgb(cr, 0.9, 0.9, 0.9);
    for (v = ceil(a->x0 / sx) * sx; xticks && v <= a->x1 + 1e-9 * sx; v += sx) {
        cairo_move_to(cr, floor(fx(a, v)) + 0.5, a->top);
        cairo_line_to(cr, floor(fx(a, v)) + 0.5, a->bottom);
    }
    for (v = ceil(a->y0 / sy) * sy; v <= a->y1 + 1e-9 * sy; v += sy) {
        cairo_move_to(cr, a->left, floor(fy(a, v)) + 0.5);
        cairo_line_to(cr, a->right, floor(fy(a, v)) + 0.5);
    }
    cairo_stroke(cr);
    cairo_set_source_rgb(cr, 0.2, 0.2, 0.2);
    cairo_rectangle(cr, a->left, a->top, a->right - a->left, a->bottom - a->top);
    cairo_stroke(cr);
    for (v = ceil(a->x0 / sx) * sx; xticks && v <= a->x1 + 1e-9 * sx; v += sx) {
        snprintf(lab, sizeof lab, "%g", fabs(v) < 1e-9 * sx ? 0.0 : v);
        put_text(cr, fx(a, v), a->bottom + 6, 0.5, 0.0, 13, 0, lab);
    }
    for (v = ceil(a->y0 / sy) * sy; v <= a->y1 + 1e-9 * sy; v += sy) {
        snprintf(lab, sizeof lab, "%g", fabs(v) < 1e-9 * sy ? 0.0 : v);
        put_text(cr, a->left - 6, fy(a, v), 1.0, 0.5, 13, 0, lab);
    }
    put_text(cr, 0.5 * (a->left + a->right), a->bottom + 30, 0.5, 0.0, 14, 0, xlabel);
    cairo_save(cr);
    cairo_translate(cr, 22, 0.5 * (a->top + a->bottom));
    cairo_rotate(cr, -(EIGCAL_PI / 2));
    put_text(cr, 0, 0, 0.5, 0.5, 14, 0, ylabel);
    cairo_restore(cr);
}

static void title(cairo_t *cr, const char *t, const char *sub)
{
    cairo_set_source_rgb(cr, 0.1, 0.1, 0.1);
    put_text(cr, 20, 14, 0.0, 0.0, 18, 1, t);
    cairo_set_source_rgb(cr, 0.35, 0.35, 0.35);
    put_text(cr, 20, 40, 0.0, 0.0, 13, 0, sub);
}

/* A colour per index, evenly spaced hues (a few lightness steps after twelve). */
static void hue_color(cairo_t *cr, int i, double alpha)
{
    double h = fmod(0.61803398875 * i, 1.0) * 6.0, v = i % 24 < 12 ? 0.85 : 0.6, s = 0.75;
    double c = v * s, x = c * (1.0 - fabs(fmod(h, 2.0) - 1.0)), m = v - c, r, g, b;
    int k = (int)h;
    r = g = b = 0.0;
    if (k == 0) r = c, g = x;
    else if (k == 1) r = x, g = c;
    else if (k == 2) g = c, b = x;
    else if (k == 3) g = x, b = c;
    else if (k == 4) r = x, b = c;
    else r = c, b = x;
    cairo_set_source_rgba(cr, r + m, g + m, b + m, alpha);
}

static void dashed_hline(cairo_t *cr, const struct frame *a, double y, double r, double g, double b, const char *label)
{
    static const double dash[2] = {8.0, 5.0};
    if (!(y >= a->y0 && y <= a->y1)) return;
    cairo_set_source_rgb(cr, r, g, b);
    cairo_set_line_width(cr, 1.5);
    cairo_set_dash(cr, dash, 2, 0.0);
    cairo_move_to(cr, a->left, fy(a, y));
    cairo_line_to(cr, a->right, fy(a, y));
    cairo_stroke(cr);
    cairo_set_dash(cr, NULL, 0, 0.0);
    put_text(cr, a->right - 4, fy(a, y) - 3, 1.0, 1.0, 12, 0, label);
}

/* The dashed line of a limit the caller gave (option "--max-px" and its value), labelled. */
static void limit_line(cairo_t *cr, const struct frame *a, const char *option, double value, double r,
                       double g, double b)
{
    char lab[64];
    if (!given(value)) return;
    snprintf(lab, sizeof lab, "%s %.3g px", option, value);
    dashed_hline(cr, a, value, r, g, b, lab);
}

/* Finish a drawing into PNG bytes in out; destroys cr and s. */
static int finish(cairo_t *cr, cairo_surface_t *s, struct eigcal_outfile *out, char *err, size_t errlen)
{
    return eigcal_plot_png(cr, s, &out->data, &out->len, err, errlen);
}

static const char *base_name(const char *p)
{
    const char *s = p ? strrchr(p, '/') : NULL;
    if (s && s[1] == '\0') return p;
    return s ? s + 1 : p ? p : "";
}

static int position_index(const struct eigcal_validate_result *v, int position)
{
    int k;
    for (k = 0; k < v->npositions; k++)
        if (v->positions[k].position == position) return k;
    return 0;
}

int eigcal_validate_plot_theta(const struct eigcal_validate_result *v, const struct eigcal_validate_meta *meta,
                               struct eigcal_outfile *out, char *err, size_t errlen)
{
    cairo_surface_t *s;
    cairo_t *cr = eigcal_plot_canvas(PLOT_W, PLOT_H, &s);
    struct frame a = {80, PLOT_W - 170, 70, PLOT_H - 70, 0, 90, 0, 1};
    double tmax = 0.0, ymax = 0.0;
    char sub[512];
    int k, b;
    for (k = 0; k < v->nlines; k++)
        if (v->lines[k].valid) {
            if (v->lines[k].theta_max_deg > tmax) tmax = v->lines[k].theta_max_deg;
            if (v->lines[k].rms_px > ymax) ymax = v->lines[k].rms_px;
        }
    a.x1 = tmax > 85.0 ? 10.0 * ceil(tmax / 10.0 + 0.01) : 90.0;
    if (given(meta->max_rms_px) && meta->max_rms_px > ymax && meta->max_rms_px < 3.0 * ymax + 1e-3)
        ymax = meta->max_rms_px;
    a.y1 = ymax > 0.0 ? 1.12 * ymax : 1.0;
    snprintf(sub, sizeof sub, "%s through %s: %d lines, %ld points, RMS %.3f px, max %.3f px",
             base_name(meta->input_path), base_name(meta->calib_path), v->overall.nlines, v->overall.npoints,
             v->overall.rms_px, v->overall.max_px);
    title(cr, "Straightness per line against theta", sub);
    draw_frame(cr, &a, "theta (deg): incidence of the line's points", "RMS distance from the line's great circle (px)", 1);
    cairo_save(cr);
    cairo_rectangle(cr, a.left, a.top, a.right - a.left, a.bottom - a.top);
    cairo_clip(cr);
    cairo_set_line_width(cr, 2.0);
    for (k = 0; k < v->nlines; k++) {
        const struct eigcal_validate_line *L = &v->lines[k];
        if (!L->valid) continue;
        hue_color(cr, position_index(v, L->position), 0.75);
        cairo_move_to(cr, fx(&a, L->theta_min_deg), fy(&a, L->rms_px));
        cairo_line_to(cr, fx(&a, L->theta_max_deg), fy(&a, L->rms_px));
        cairo_stroke(cr);
        cairo_arc(cr, fx(&a, L->theta_mean_deg), fy(&a, L->rms_px), 3.0, 0, 2 * EIGCAL_PI);
        cairo_fill(cr);
    }
    /* the RMS per band as a step line */
    for (k = 0; k < 2; k++) {
        if (k == 0) cairo_set_source_rgb(cr, 1, 1, 1);
        else cairo_set_source_rgb(cr, 0.05, 0.05, 0.05);
        cairo_set_line_width(cr, k == 0 ? 6.0 : 3.0);
        for (b = 0; b < EIGCAL_VALIDATE_NBANDS; b++) {
            double lo, hi;
            if (v->bands[b].npoints == 0) continue;
            eigcal_validate_band_range(b, &lo, &hi);
            cairo_move_to(cr, fx(&a, lo), fy(&a, v->bands[b].rms_px));
            cairo_line_to(cr, fx(&a, hi), fy(&a, v->bands[b].rms_px));
            cairo_stroke(cr);
        }
    }
    cairo_restore(cr);
    limit_line(cr, &a, "--max-rms", meta->max_rms_px, 0.8, 0.1, 0.1);
    /* legend: positions */
    cairo_set_source_rgb(cr, 0.1, 0.1, 0.1);
    put_text(cr, a.right + 15, a.top, 0.0, 0.0, 13, 1, "position");
    for (k = 0; k < v->npositions && k < 24; k++) {
        char lab[32];
        double y = a.top + 24 + 19 * k;
        if (k == 23 && v->npositions > 24) {
            cairo_set_source_rgb(cr, 0.1, 0.1, 0.1);
            put_text(cr, a.right + 15, y, 0.0, 0.0, 12, 0, "...");
            break;
        }
        hue_color(cr, k, 1.0);
        cairo_rectangle(cr, a.right + 15, y + 2, 18, 8);
        cairo_fill(cr);
        cairo_set_source_rgb(cr, 0.1, 0.1, 0.1);
        if (v->positions[k].position < 0) snprintf(lab, sizeof lab, "none");
        else snprintf(lab, sizeof lab, "%d", v->positions[k].position);
        put_text(cr, a.right + 40, y, 0.0, 0.0, 12, 0, lab);
    }
    put_text(cr, a.right + 15, a.bottom - 34, 0.0, 0.0, 12, 0, "black steps:");
    put_text(cr, a.right + 15, a.bottom - 18, 0.0, 0.0, 12, 0, "RMS per band");
    return finish(cr, s, out, err, errlen);
}

int eigcal_validate_plot_position(const struct eigcal_validate_result *v,
                                  const struct eigcal_validate_meta *meta, struct eigcal_outfile *out,
                                  char *err, size_t errlen)
{
    cairo_surface_t *s;
    cairo_t *cr = eigcal_plot_canvas(PLOT_W, PLOT_H, &s);
    struct frame a = {80, PLOT_W - 40, 70, PLOT_H - 90, -0.5, 0.5, 0, 1};
    double ymax = 0.0, bw;
    char sub[512];
    int k, every;
    for (k = 0; k < v->npositions; k++)
        if (v->positions[k].s.max_px > ymax) ymax = v->positions[k].s.max_px;
    if (given(meta->max_px) && meta->max_px > ymax && meta->max_px < 3.0 * ymax + 1e-3) ymax = meta->max_px;
    if (given(meta->max_rms_px) && meta->max_rms_px > ymax) ymax = meta->max_rms_px;
    a.y1 = ymax > 0.0 ? 1.12 * ymax : 1.0;
    a.x1 = v->npositions - 0.5;
    snprintf(sub, sizeof sub, "%s through %s: bars RMS, diamonds max, per position", base_name(meta->input_path),
             base_name(meta->calib_path));
    title(cr, "Straightness per camera position", sub);
    /* no x ticks: the positions label the bars */
    draw_frame(cr, &a, "camera position", "distance from the line's great circle (px)", 0);
    bw = 0.6 * (fx(&a, 1.0) - fx(&a, 0.0));
    every = v->npositions > 40 ? (v->npositions + 39) / 40 : 1;
    for (k = 0; k < v->npositions; k++) {
        const struct eigcal_validate_position *p = &v->positions[k];
        double x = fx(&a, (double)k), y = fy(&a, p->s.max_px);
        char lab[32];
        hue_color(cr, k, 0.8);
        cairo_rectangle(cr, x - 0.5 * bw, fy(&a, p->s.rms_px), bw, a.bottom - fy(&a, p->s.rms_px));
        cairo_fill(cr);
        cairo_set_source_rgb(cr, 0.1, 0.1, 0.1);
        cairo_move_to(cr, x, y - 6);
        cairo_line_to(cr, x + 6, y);
        cairo_line_to(cr, x, y + 6);
        cairo_line_to(cr, x - 6, y);
        cairo_close_path(cr);
        cairo_fill(cr);
        if (k % every == 0) {
            if (p->position < 0) snprintf(lab, sizeof lab, "none");
            else snprintf(lab, sizeof lab, "%d", p->position);
            put_text(cr, x, a.bottom + 6, 0.5, 0.0, 13, 0, lab);
        }
    }
    limit_line(cr, &a, "--max-rms", meta->max_rms_px, 0.8, 0.1, 0.1);
    limit_line(cr, &a, "--max-px", meta->max_px, 0.9, 0.5, 0.0);
    return finish(cr, s, out, err, errlen);
}

int eigcal_compare_plot_rdiff(const struct eigcal_compare_result *c, const struct eigcal_validate_meta *meta,
                              struct eigcal_outfile *out, char *err, size_t errlen)
{
    cairo_surface_t *s;
    cairo_t *cr = eigcal_plot_canvas(PLOT_W, PLOT_H, &s);
    struct frame a = {80, PLOT_W - 40, 70, PLOT_H - 70, 0, 90, -1, 1};
    double ext = 0.0;
    char sub[512];
    int i, b, started = 0;
    for (i = 0; i < c->ncurve; i++)
        if (isfinite(c->curve[i][3]) && fabs(c->curve[i][3]) > ext) ext = fabs(c->curve[i][3]);
    for (b = 0; b < EIGCAL_VALIDATE_NBANDS; b++)
        if (c->bands[b].n > 0 && c->bands[b].max_px > ext) ext = c->bands[b].max_px;
    if (!(ext > 1e-6)) ext = 0.1;
    a.y0 = -1.1 * ext;
    a.y1 = 1.1 * ext;
    a.x1 = c->theta_max_deg > 1.0 ? c->theta_max_deg : 1.0;
    snprintf(sub, sizeof sub, "A = %s, B = %s; principal point B - A (%.3f, %.3f) px; max %.3f px, RMS %.3f px",
             base_name(meta->calib_path), base_name(meta->input_path), c->du0, c->dv0, c->overall.max_px,
             c->overall.rms_px);
    title(cr, "Difference of two calibrations against theta", sub);
    draw_frame(cr, &a, "theta (deg)", "px", 1);
    cairo_save(cr);
    cairo_rectangle(cr, a.left, a.top, a.right - a.left, a.bottom - a.top);
    cairo_clip(cr);
    cairo_set_source_rgb(cr, 0.3, 0.3, 0.3);
    cairo_set_line_width(cr, 1.0);
    cairo_move_to(cr, a.left, fy(&a, 0.0));
    cairo_line_to(cr, a.right, fy(&a, 0.0));
    cairo_stroke(cr);
    /* image difference per band: RMS filled, max outlined */
    for (b = 0; b < EIGCAL_VALIDATE_NBANDS; b++) {
        double lo, hi;
        if (c->bands[b].n == 0) continue;
        eigcal_validate_band_range(b, &lo, &hi);
        if (hi > a.x1) hi = a.x1;
        cairo_set_source_rgba(cr, 0.95, 0.6, 0.2, 0.35);
        cairo_rectangle(cr, fx(&a, lo), fy(&a, c->bands[b].rms_px), fx(&a, hi) - fx(&a, lo),
                        fy(&a, 0.0) - fy(&a, c->bands[b].rms_px));
        cairo_fill(cr);
        cairo_set_source_rgb(cr, 0.85, 0.4, 0.0);
        cairo_set_line_width(cr, 2.0);
        cairo_move_to(cr, fx(&a, lo), fy(&a, c->bands[b].max_px));
        cairo_line_to(cr, fx(&a, hi), fy(&a, c->bands[b].max_px));
        cairo_stroke(cr);
    }
    cairo_set_source_rgb(cr, 0.1, 0.3, 0.8);
    cairo_set_line_width(cr, 2.5);
    for (i = 0; i < c->ncurve; i++) {
        if (!isfinite(c->curve[i][3])) {
            started = 0;
            continue;
        }
        if (started) cairo_line_to(cr, fx(&a, c->curve[i][0]), fy(&a, c->curve[i][3]));
        else cairo_move_to(cr, fx(&a, c->curve[i][0]), fy(&a, c->curve[i][3]));
        started = 1;
    }
    cairo_stroke(cr);
    cairo_restore(cr);
    limit_line(cr, &a, "--max-px", meta->max_px, 0.8, 0.1, 0.1);
    cairo_set_source_rgb(cr, 0.1, 0.3, 0.8);
    put_text(cr, a.left + 12, a.top + 10, 0.0, 0.0, 13, 0, "blue: r_B(theta) - r_A(theta)");
    cairo_set_source_rgb(cr, 0.85, 0.4, 0.0);
    put_text(cr, a.left + 12, a.top + 28, 0.0, 0.0, 13, 0,
             "orange: image difference per theta band (filled RMS, line max), both passes");
    return finish(cr, s, out, err, errlen);
}

/* A perceptual-looking ramp: dark blue, teal, yellow-green, yellow; t in [0, 1]. */
static void ramp(double t, double rgb[3])
{
    static const double stop[5][3] = {{0.20, 0.05, 0.35}, {0.15, 0.35, 0.55}, {0.10, 0.60, 0.55}, {0.55, 0.80, 0.25},
                                      {0.98, 0.90, 0.15}};
    eigcal_plot_ramp(stop, t, rgb);
}

int eigcal_compare_plot_map(const struct eigcal_compare_result *c, const struct eigcal_validate_meta *meta,
                            struct eigcal_outfile *out, char *err, size_t errlen)
{
    const double scale = 800.0 / (double)(c->width > c->height ? c->width : c->height);
    const double ox = 40.0, oy = 70.0;
    const int W = (int)ceil(ox + scale * c->width + 170.0), H = (int)ceil(oy + scale * c->height + 60.0);
    cairo_surface_t *s;
    cairo_t *cr = eigcal_plot_canvas(W, H > 420 ? H : 420, &s);
    double vmax = c->ab.max_px > 0.0 ? c->ab.max_px : 1.0, cell = scale * c->map_step, rgb[3], v;
    char sub[512], lab[64];
    int gx, gy, i;
    snprintf(sub, sizeof sub, "A = %s to B = %s: |project_B(ray_A(x, y)) - (x, y)|, every %d px; grey: outside the common field",
             base_name(meta->calib_path), base_name(meta->input_path), c->map_step);
    title(cr, "Difference of two calibrations over the image", sub);
    cairo_set_antialias(cr, CAIRO_ANTIALIAS_NONE);
    for (gy = 0; gy < c->map_h; gy++)
        for (gx = 0; gx < c->map_w; gx++) {
            v = c->map[(size_t)gy * (size_t)c->map_w + (size_t)gx];
            if (isnan(v)) cairo_set_source_rgb(cr, 0.85, 0.85, 0.85);
            else {
                ramp(v / vmax, rgb);
                cairo_set_source_rgb(cr, rgb[0], rgb[1], rgb[2]);
            }
            /* grid point (x, y) stands for the cell around it */
            cairo_rectangle(cr, ox + scale * (gx * c->map_step - 0.5 * c->map_step + 0.5),
                            oy + scale * (gy * c->map_step - 0.5 * c->map_step + 0.5), cell + 0.5, cell + 0.5);
            cairo_fill(cr);
        }
    cairo_set_antialias(cr, CAIRO_ANTIALIAS_DEFAULT);
    cairo_set_source_rgb(cr, 1, 1, 1);
    cairo_rectangle(cr, 0, 0, W, oy);
    cairo_fill(cr);
    title(cr, "Difference of two calibrations over the image", sub);
    cairo_set_source_rgb(cr, 0.2, 0.2, 0.2);
    cairo_set_line_width(cr, 1.0);
    cairo_rectangle(cr, ox, oy, scale * c->width, scale * c->height);
    cairo_stroke(cr);
    /* the largest difference */
    cairo_set_source_rgb(cr, 0.9, 0.1, 0.1);
    cairo_set_line_width(cr, 2.0);
    cairo_arc(cr, ox + scale * (c->max_x + 0.5), oy + scale * (c->max_y + 0.5), 7.0, 0, 2 * EIGCAL_PI);
    cairo_stroke(cr);
    /* colour bar */
    for (i = 0; i < 256; i++) {
        double y0 = oy + 300.0 * (1.0 - (i + 1) / 256.0);
        ramp(i / 255.0, rgb);
        cairo_set_source_rgb(cr, rgb[0], rgb[1], rgb[2]);
        cairo_rectangle(cr, ox + scale * c->width + 30, y0, 20, 300.0 / 256.0 + 0.5);
        cairo_fill(cr);
    }
    cairo_set_source_rgb(cr, 0.1, 0.1, 0.1);
    snprintf(lab, sizeof lab, "%.3g px", vmax);
    put_text(cr, ox + scale * c->width + 56, oy, 0.0, 0.0, 12, 0, lab);
    put_text(cr, ox + scale * c->width + 56, oy + 300, 0.0, 1.0, 12, 0, "0 px");
    snprintf(lab, sizeof lab, "max %.3f px (red)", c->ab.max_px);
    put_text(cr, ox + scale * c->width + 30, oy + 320, 0.0, 0.0, 12, 0, lab);
    snprintf(lab, sizeof lab, "RMS %.3f px", c->ab.rms_px);
    put_text(cr, ox + scale * c->width + 30, oy + 338, 0.0, 0.0, 12, 0, lab);
    (void)meta;
    return finish(cr, s, out, err, errlen);
}

/* ---- writing ---- */

int eigcal_outfiles_write(const struct eigcal_outfile *files, int n, char *err, size_t errlen)
{
    char(*tmp)[4096] = calloc((size_t)(n > 0 ? n : 1), sizeof *tmp);
    FILE **f = calloc((size_t)(n > 0 ? n : 1), sizeof *f);
    int i, opened = 0, done = 0, rc = 0;
    if (!tmp || !f) {
        free(tmp);
        free(f);
        eigcal_set_err(err, errlen, "out of memory");
        return -ENOMEM;
    }
    /* Every file to its temporary first, so that a full disk or a bad folder stops the
     * whole set before anything is renamed into place. */
    for (opened = 0; opened < n; opened++) {
        f[opened] = eigcal_atomic_open(files[opened].path, tmp[opened], sizeof tmp[opened]);
        if (!f[opened]) {
            rc = errno != 0 ? -errno : -EIO;
            eigcal_set_err(err, errlen, "cannot create %s: %s", files[opened].path, strerror(-rc));
            goto undo;
        }
        if (fwrite(files[opened].data, 1, files[opened].len, f[opened]) != files[opened].len ||
            fflush(f[opened]) != 0) {
            rc = errno != 0 ? -errno : -EIO;
            eigcal_set_err(err, errlen, "cannot write %s: %s", files[opened].path, strerror(-rc));
            opened++;
            goto undo;
        }
    }
    for (done = 0; done < n; done++) {
        rc = eigcal_atomic_commit(f[done], tmp[done], files[done].path);
        f[done] = NULL;
        if (rc != 0) {
            eigcal_set_err(err, errlen, "cannot write %s: %s", files[done].path, strerror(-rc));
            for (i = 0; i < done; i++) unlink(files[i].path);
            done++;
            goto undo;
        }
    }
    free(tmp);
    free(f);
    return 0;

undo:
    for (i = done; i < opened; i++)
        if (f[i]) eigcal_atomic_abort(f[i], tmp[i]);
    free(tmp);
    free(f);
    return rc;
}

void eigcal_outfiles_free(struct eigcal_outfile *files, int n)
{
    int i;
    for (i = 0; i < n; i++) {
        free(files[i].data);
        files[i].data = NULL;
        files[i].len = 0;
    }
}

/* The folder part of path ("." when none) into buf. */
static void parent_of(const char *path, char *buf, size_t n)
{
    size_t len = strlen(path);
    while (len > 1 && path[len - 1] == '/') len--;
    while (len > 0 && path[len - 1] != '/') len--;
    while (len > 1 && path[len - 1] == '/') len--;
    if (len == 0) snprintf(buf, n, ".");
    else snprintf(buf, n, "%.*s", (int)len, path);
}

int eigcal_outfiles_commit(const struct eigcal_outfile *files, int n, const char *dir,
                           char *err, size_t errlen)
{
    int created = 0, rc;
    if (dir && (rc = eigcal_output_mkdir(dir, &created, err, errlen)) != 0) return rc;
    rc = eigcal_outfiles_write(files, n, err, errlen);
    if (rc != 0 && created) rmdir(dir);
    return rc;
}

int eigcal_output_check(const char *path, int is_dir, char *err, size_t errlen)
{
    struct stat st;
    char parent[4096];
    if (!path || !*path) {
        eigcal_set_err(err, errlen, "an output path is empty");
        return -EINVAL;
    }
    if (strlen(path) > 4000) {
        eigcal_set_err(err, errlen, "output path too long: %.60s...", path);
        return -EINVAL;
    }
    if (stat(path, &st) == 0) {
        if (is_dir && !S_ISDIR(st.st_mode)) {
            eigcal_set_err(err, errlen, "%s exists and is not a folder: give a folder for the report", path);
            return -EINVAL;
        }
        if (!is_dir && S_ISDIR(st.st_mode)) {
            eigcal_set_err(err, errlen, "%s is a folder: give a file name", path);
            return -EINVAL;
        }
        if (is_dir && access(path, W_OK | X_OK) != 0) {
            int e = errno;
            eigcal_set_err(err, errlen, "cannot write into folder %s: %s", path, strerror(e));
            return -e;
        }
    }
    if (is_dir && stat(path, &st) == 0) return 0;
    parent_of(path, parent, sizeof parent);
    if (stat(parent, &st) != 0 || !S_ISDIR(st.st_mode)) {
        eigcal_set_err(err, errlen, "cannot write %s: folder %s does not exist", path, parent);
        return -ENOENT;
    }
    if (access(parent, W_OK | X_OK) != 0) {
        int e = errno;
        eigcal_set_err(err, errlen, "cannot write %s: folder %s: %s", path, parent, strerror(e));
        return -e;
    }
    return 0;
}

int eigcal_output_mkdir(const char *dir, int *created, char *err, size_t errlen)
{
    struct stat st;
    *created = 0;
    if (stat(dir, &st) == 0 && S_ISDIR(st.st_mode)) return 0;
    if (mkdir(dir, 0777) != 0) {
        int e = errno;
        eigcal_set_err(err, errlen, "cannot create folder %s: %s", dir, strerror(e));
        return -e;
    }
    *created = 1;
    return 0;
}
