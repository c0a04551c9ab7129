/* The calibration report: plots with cairo and a text summary. See host/calib/report.h. */
#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/types.h>

#include <cairo.h>

#include "eigcal/lm.h"
#include "eigcal/model.h"
#include "host/calib/plot.h"
#include "host/util/atomic.h"
#include "host/calib/report.h"
#include "host/calib/residuals.h"

#define RAD2DEG (180.0 / EIGCAL_PI)
#define DEG2RAD (EIGCAL_PI / 180.0)

/* Azimuth sectors of the coverage check: 12 of 30 degrees, counting only points at least
 * SECTOR_THETA_DEG from the axis (near the axis every azimuth is close to every other, so a
 * point there says nothing about the side of the image it belongs to). */
#define NSECT 12
#define SECTOR_THETA_DEG 15.0

#define NBAND 12    /* theta bands of 15 degrees up to 180 */
#define NBORDER (4 * 160)
#define MAX_ADVICE 24
#define ADVICE_LEN 320
#define FONT "DejaVu Sans"

/* Everything derived from the input once, shared by the plots and the text. */
struct rctx {
    const struct eigcal_report_input *in;
    const struct eigcal_lines *L;
    int P, npoints;
    double std[EIGCAL_MAX_PARAMS];
    int has_std;
    double *line_rms;            /* nlines (the caller's, or computed) */
    double *own_rms;             /* computed line RMS (owned) or NULL */
    double *theta, *azim;        /* per point, rad; NaN when off the valid branch */
    double th_min, th_max;       /* data coverage, degrees */
    double tlim, rlim;           /* valid branch of the final model: rad, px */
    double rms, med, mx;         /* point residuals, px (negative: unknown) */
    double line_med;             /* median line RMS, px */
    int sect_count[NSECT];
    int nsect_empty;
    double corner_r;             /* largest distance from the principal point to a corner */
    /* the image border as directions: bt (deg, NaN where the model does not reach it), ba */
    double bt[NBORDER + 1], ba[NBORDER + 1];
    double outline_max;          /* largest theta of the border, deg */
    /* cells of 15 degrees of theta by 30 of azimuth: points in each, and the theta up to
     * which each sector lies inside the image (the border, or the valid limit) */
    int cell[NBAND][NSECT];
    double sect_lim[NSECT];
    int ncell_in, ncell_empty;
    char advice[MAX_ADVICE][ADVICE_LEN];
    int nadvice;
};

struct eigcal_report_input eigcal_report_input_default(void)
{
    struct eigcal_report_input in;
    memset(&in, 0, sizeof in);
    eigcal_model_init(&in.model, EIGCAL_PROJ_STEREOGRAPHIC, 150.0, 0.0, 0.0, 150.0);
    in.theta_min_deg = -1.0;
    in.theta_max_deg = -1.0;
    in.iterations = -1;
    in.j[0] = in.j[1] = in.j[2] = -1.0;
    in.rms_px = in.median_px = in.max_px = -1.0;
    return in;
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static const char *param_name(int i, char *buf, size_t n)
{
    static const char *const base[3] = {"u0", "v0", "f"};
    if (i < 3) return base[i];
    snprintf(buf, n, "a%d", i - 2);
    return buf;
}

/* ---------------------------------------------------------------- derived data */

/* Median of the finite values of v[0..n) (copied), or -1 when there are none. */
static double median_of(const double *v, int n)
{
    double *s = malloc(sizeof(double) * (size_t)(n > 0 ? n : 1)), med = -1.0;
    int i, m = 0;
    if (s == NULL) return -1.0;
    for (i = 0; i < n; i++)
        if (isfinite(v[i])) s[m++] = v[i];
    if (m > 0) {
        qsort(s, (size_t)m, sizeof(double), cmp_double);
        med = (m % 2) ? s[m / 2] : 0.5 * (s[m / 2 - 1] + s[m / 2]);
    }
    free(s);
    return med;
}

static void add_advice(struct rctx *c, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;
static void add_advice(struct rctx *c, const char *fmt, ...)
{
    va_list ap;
    if (c->nadvice >= MAX_ADVICE) return;
    va_start(ap, fmt);
    vsnprintf(c->advice[c->nadvice], ADVICE_LEN, fmt, ap);
    va_end(ap);
    c->nadvice++;
}

/* Sector s covers azimuth [30 s, 30 s + 30) degrees; describe runs of empty sectors as
 * "90-180, 300-330" (runs wrap around 360). */
static void empty_sectors_text(const struct rctx *c, char *out, size_t n)
{
    int s, start = -1, first = 1;
    size_t used = 0;
    out[0] = '\0';
    if (c->nsect_empty == 0 || c->nsect_empty == NSECT) {
        snprintf(out, n, c->nsect_empty ? "all" : "none");
        return;
    }
    /* begin at an occupied sector so that no run is split by the wrap */
    for (s = 0; s < NSECT && c->sect_count[s] == 0; s++) {
    }
    {
        int base = s, t;
        for (t = 1; t <= NSECT; t++) {
            int q = (base + t) % NSECT;
            int empty = c->sect_count[q] == 0 && t < NSECT;
            if (empty && start < 0) start = t;
            if (!empty && start >= 0) {
                int a = ((base + start) % NSECT) * 30, b = ((base + t) % NSECT) * 30;
                if (b == 0) b = 360;
                if (used < n)
                    used += (size_t)snprintf(out + used, n - used, "%s%d-%d", first ? "" : ", ", a, b);
                first = 0;
                start = -1;
            }
        }
    }
}

static void derive_advice(struct rctx *c)
{
    const struct eigcal_report_input *in = c->in;
    const struct eigcal_lines *L = c->L;
    char buf[128];
    int k, nbad = 0, worst = -1;
    double bad_limit;

    if (c->th_max < 80.0)
        add_advice(c, "no lines beyond %.0f degrees of incidence (the model is valid to %.0f): r(theta) past that is "
                      "extrapolated; add positions with the screen near the rim of the image circle",
                   c->th_max, c->tlim * RAD2DEG);
    if (c->th_min > 20.0)
        add_advice(c, "no lines within %.0f degrees of the optical axis: add a position with the screen straight "
                      "in front of the camera", c->th_min);
    if (c->nsect_empty > 0) {
        empty_sectors_text(c, buf, sizeof buf);
        add_advice(c, "%d of %d azimuth sectors have no line points beyond %.0f degrees (azimuth %s, measured "
                      "from +x towards +y): place the screen on those sides of the image too (see coverage.png)",
                   c->nsect_empty, NSECT, SECTOR_THETA_DEG, buf);
    }
    if (in->npositions > 0 && in->npositions < 6)
        add_advice(c, "only %d positions: take 8 or more, spread over the whole image circle", in->npositions);
    if (L->northo == 0)
        add_advice(c, "no orthogonal pairs of parallel groups: show stripe angles 90 degrees apart at each position, "
                      "so that the orthogonality constraint can rule out spurious solutions");
    else if (L->northo < 3)
        add_advice(c, "only %d orthogonal pairs of parallel groups: show stripes at angles 90 degrees apart at more "
                      "positions", L->northo);
    if (L->ngroups == 0)
        add_advice(c, "no parallel groups: show families of parallel stripes (several angles) at every position, so "
                      "that the parallelism and orthogonality constraints can be used");
    else if (L->ngroups < 3)
        add_advice(c, "only %d parallel group%s: the parallelism constraint needs families of parallel stripes at "
                      "several positions", L->ngroups, L->ngroups == 1 ? "" : "s");
    if (L->nlines < 20)
        add_advice(c, "only %d lines: use more stripes per pattern or more positions", L->nlines);

    /* A line far above the typical residual is not straight in the scene or was mis-linked:
     * 4x the median line and at least 0.5 px, the tool's own rejection rule. */
    bad_limit = 4.0 * c->line_med;
    if (bad_limit < 0.5) bad_limit = 0.5;
    for (k = 0; k < L->nlines; k++) {
        if (!isfinite(c->line_rms[k])) continue;
        if (c->line_rms[k] > bad_limit) {
            nbad++;
            if (worst < 0 || c->line_rms[k] > c->line_rms[worst]) worst = k;
        }
    }
    if (nbad > 0)
        add_advice(c, "%d line%s an RMS residual above %.2f px (worst: line %d, %.2f px): inspect %s in "
                      "residuals.png; reflections, a moving screen or mis-linked edges bend lines",
                   nbad, nbad == 1 ? " has" : "s have", bad_limit, worst, c->line_rms[worst], nbad == 1 ? "it" : "them");
    if (c->ncell_in > 0 && c->ncell_empty * 4 > c->ncell_in)
        add_advice(c, "%d of the %d cells of 15 x 30 degrees (theta x azimuth) within the covered %.0f degrees hold "
                      "no line point (red in coverage.png): move the screen over those parts of the view",
                   c->ncell_empty, c->ncell_in, c->th_max);
    if (c->rms > 1.0)
        add_advice(c, "the RMS residual is %.2f px: check focus and exposure, and that the camera and screen did not "
                      "move during a position", c->rms);
    if (in->stop != NULL && strcmp(in->stop, "converged") != 0)
        add_advice(c, "the fit stopped by '%s': rerun with more iterations or a lower degree", in->stop);
}

static void rctx_free(struct rctx *c)
{
    free(c->own_rms);
    free(c->theta);
    free(c->azim);
}

/* The image border sampled 160 times a side and mapped to directions, and the occupancy of
 * the theta x azimuth cells that lie inside the image. */
static void border_and_cells(struct rctx *c)
{
    const struct eigcal_report_input *in = c->in;
    double W = in->width - 0.5, H = in->height - 0.5, lim = c->tlim * RAD2DEG;
    int i, b, s;
    for (s = 0; s < NSECT; s++) c->sect_lim[s] = -1.0;
    c->outline_max = 0.0;
    for (i = 0; i <= NBORDER; i++) {
        int side = (i % NBORDER) / 160;
        double t = (double)((i % NBORDER) % 160) / 160.0, x, y, ray[3];
        x = side == 0 ? -0.5 + t * (W + 0.5) : side == 1 ? W : side == 2 ? W - t * (W + 0.5) : -0.5;
        y = side == 0 ? -0.5 : side == 1 ? -0.5 + t * (H + 0.5) : side == 2 ? H : H - t * (H + 0.5);
        c->bt[i] = NAN;
        c->ba[i] = 0.0;
        if (eigcal_model_ray(&in->model, x, y, ray, NULL) == EIGCAL_OK) {
            double th = acos(ray[2] > 1.0 ? 1.0 : ray[2] < -1.0 ? -1.0 : ray[2]) * RAD2DEG;
            if (th <= lim) {
                double az = atan2(ray[1], ray[0]);
                c->bt[i] = th;
                c->ba[i] = az;
                if (az < 0.0) az += 2.0 * EIGCAL_PI;
                s = (int)(az * RAD2DEG / 30.0) % NSECT;
                if (th > c->sect_lim[s]) c->sect_lim[s] = th;
                if (th > c->outline_max) c->outline_max = th;
            }
        }
    }
    /* where the border lies beyond the valid branch the image circle ends inside the frame */
    for (s = 0; s < NSECT; s++)
        if (c->sect_lim[s] < 0.0) c->sect_lim[s] = lim;
    memset(c->cell, 0, sizeof c->cell);
    for (i = 0; i < c->npoints; i++) {
        if (!isfinite(c->theta[i])) continue;
        b = (int)(c->theta[i] * RAD2DEG / 15.0);
        s = (int)(c->azim[i] * RAD2DEG / 30.0);
        if (b >= NBAND) b = NBAND - 1;
        if (s >= NSECT) s = NSECT - 1;
        c->cell[b][s]++;
    }
    c->ncell_in = c->ncell_empty = 0;
    for (b = 0; b < NBAND; b++)
        for (s = 0; s < NSECT; s++) {
            /* a cell counts when most of it is inside the image and within the theta the
             * data reach (a missing rim has its own advice, and where the frame reaches
             * past the lens's image circle, as with a circular fisheye, nothing can be) */
            if ((b + 0.5) * 15.0 > c->sect_lim[s] || (b + 0.5) * 15.0 > c->th_max) continue;
            c->ncell_in++;
            if (c->cell[b][s] == 0) c->ncell_empty++;
        }
}

static int rctx_init(struct rctx *c, const struct eigcal_report_input *in, char *err, size_t errlen)
{
    const struct eigcal_lines *L = &in->lines;
    const struct eigcal_model *m = &in->model;
    double *pts = NULL;
    int i, k, need_pts;

    memset(c, 0, sizeof *c);
    c->in = in;
    c->L = L;
    c->P = eigcal_model_nparams(m);
    c->npoints = L->line_start[L->nlines];
    c->theta = malloc(sizeof(double) * (size_t)(c->npoints > 0 ? c->npoints : 1));
    c->azim = malloc(sizeof(double) * (size_t)(c->npoints > 0 ? c->npoints : 1));
    if (c->theta == NULL || c->azim == NULL) goto nomem;

    if (in->std != NULL) {
        for (i = 0; i < c->P; i++) c->std[i] = in->std[i];
        c->has_std = 1;
    } else if (in->cov != NULL) {
        for (i = 0; i < c->P; i++) c->std[i] = sqrt(fabs(in->cov[i * c->P + i]));
        c->has_std = 1;
    }
    if (eigcal_model_limits(m, &c->tlim, &c->rlim) != EIGCAL_OK) {
        eigcal_set_err(err, errlen, "the final model has no valid branch");
        return -EDOM;
    }

    c->th_min = 1e300;
    c->th_max = -1.0;
    for (i = 0; i < c->npoints; i++) {
        double r[3];
        if (eigcal_model_ray(m, L->xy[2 * i], L->xy[2 * i + 1], r, NULL) != EIGCAL_OK) {
            c->theta[i] = c->azim[i] = NAN;
            continue;
        }
        c->theta[i] = acos(r[2] > 1.0 ? 1.0 : r[2] < -1.0 ? -1.0 : r[2]);
        c->azim[i] = atan2(r[1], r[0]);
        if (c->azim[i] < 0.0) c->azim[i] += 2.0 * EIGCAL_PI;
        if (c->theta[i] * RAD2DEG < c->th_min) c->th_min = c->theta[i] * RAD2DEG;
        if (c->theta[i] * RAD2DEG > c->th_max) c->th_max = c->theta[i] * RAD2DEG;
    }
    if (c->th_max < 0.0) c->th_min = c->th_max = 0.0;
    if (in->theta_max_deg > 0.0) {
        c->th_max = in->theta_max_deg;
        c->th_min = in->theta_min_deg > 0.0 ? in->theta_min_deg : 0.0;
    }
    for (i = 0; i < c->npoints; i++) {
        int s;
        if (!isfinite(c->theta[i]) || c->theta[i] * RAD2DEG < SECTOR_THETA_DEG) continue;
        s = (int)(c->azim[i] * RAD2DEG / 30.0);
        if (s >= NSECT) s = NSECT - 1;
        c->sect_count[s]++;
    }
    for (k = 0; k < NSECT; k++)
        if (c->sect_count[k] == 0) c->nsect_empty++;

    /* residuals: computed only for what the caller did not give */
    need_pts = in->line_rms_px == NULL || in->rms_px < 0.0 || in->median_px < 0.0 || in->max_px < 0.0;
    c->rms = in->rms_px;
    c->med = in->median_px;
    c->mx = in->max_px;
    c->line_rms = (double *)in->line_rms_px;
    if (need_pts) {
        pts = malloc(sizeof(double) * (size_t)(c->npoints > 0 ? c->npoints : 1));
        c->own_rms = malloc(sizeof(double) * (size_t)L->nlines);
        if (pts == NULL || c->own_rms == NULL) goto nomem;
        (void)eigcal_line_residuals(m, L, c->own_rms, pts); /* NaN marks a line off the model */
        if (c->line_rms == NULL) c->line_rms = c->own_rms;
        if (c->rms < 0.0 || c->mx < 0.0) {
            double s2 = 0.0, mx = 0.0;
            int n = 0;
            for (i = 0; i < c->npoints; i++) {
                if (!isfinite(pts[i])) continue;
                s2 += pts[i] * pts[i];
                if (pts[i] > mx) mx = pts[i];
                n++;
            }
            if (c->rms < 0.0) c->rms = n > 0 ? sqrt(s2 / n) : -1.0;
            if (c->mx < 0.0) c->mx = n > 0 ? mx : -1.0;
        }
        if (c->med < 0.0) c->med = median_of(pts, c->npoints);
        free(pts);
        pts = NULL;
    }
    c->line_med = median_of(c->line_rms, L->nlines);

    {
        const double cx[4] = {-0.5, in->width - 0.5, -0.5, in->width - 0.5};
        const double cy[4] = {-0.5, -0.5, in->height - 0.5, in->height - 0.5};
        for (k = 0; k < 4; k++) {
            double d = hypot(cx[k] - m->u0, cy[k] - m->v0);
            if (d > c->corner_r) c->corner_r = d;
        }
    }
    border_and_cells(c);
    for (k = 0; k < in->nadvice; k++) add_advice(c, "%s", in->advice[k]);
    derive_advice(c);
    return 0;

nomem:
    free(pts);
    rctx_free(c);
    eigcal_set_err(err, errlen, "out of memory for the report");
    return -ENOMEM;
}

/* ---------------------------------------------------------------- drawing helpers */

/* Qualitative palette (Tableau 10): curves by degree, points by group. */
static const double palette[10][3] = {
    {0.122, 0.467, 0.706}, {1.000, 0.498, 0.055}, {0.173, 0.627, 0.173}, {0.839, 0.153, 0.157},
    {0.580, 0.404, 0.741}, {0.549, 0.337, 0.294}, {0.890, 0.467, 0.761}, {0.498, 0.498, 0.498},
    {0.737, 0.741, 0.133}, {0.090, 0.745, 0.812}};

static void rgb(cairo_t *cr, const double *c, double alpha)
{
    cairo_set_source_rgba(cr, c[0], c[1], c[2], alpha);
}

static void font(cairo_t *cr, double size, int bold)
{
    cairo_select_font_face(cr, FONT, CAIRO_FONT_SLANT_NORMAL,
                           bold ? CAIRO_FONT_WEIGHT_BOLD : CAIRO_FONT_WEIGHT_NORMAL);
    cairo_set_font_size(cr, size);
}

/* Text at (x, y) aligned by ax (0 left, 0.5 centre, 1 right) and ay (0 top, 0.5 middle,
 * 1 bottom) of the font's ascent-descent box, so labels of one row share a baseline. */
static void text(cairo_t *cr, double x, double y, double ax, double ay, const char *s)
{
    cairo_text_extents_t te;
    cairo_font_extents_t fe;
    cairo_text_extents(cr, s, &te);
    cairo_font_extents(cr, &fe);
    cairo_move_to(cr, x - ax * te.x_advance, y + fe.ascent - ay * (fe.ascent + fe.descent));
    cairo_show_text(cr, s);
}

static double text_width(cairo_t *cr, const char *s)
{
    cairo_text_extents_t te;
    cairo_text_extents(cr, s, &te);
    return te.x_advance;
}

/* A 1-2-5 step giving about n intervals over range. */
static double nice_step(double range, int n)
{
    double raw = range / (n > 0 ? n : 1), p, f;
    if (!(raw > 0.0)) return 1.0;
    p = pow(10.0, floor(log10(raw)));
    f = raw / p;
    return (f < 1.5 ? 1.0 : f < 3.0 ? 2.0 : f < 7.0 ? 5.0 : 10.0) * p;
}

static void fmt_tick(char *buf, size_t n, double v, double step)
{
    int dec = step >= 1.0 ? 0 : (int)ceil(-log10(step) - 1e-9);
    if (fabs(v) < 1e-12 * step) v = 0.0;
    snprintf(buf, n, "%.*f", dec, v);
}

/* Check the drawing, then write it as PNG to DIR/NAME through a temporary file. Destroys cr
 * and s. */
static int finish_png(cairo_t *cr, cairo_surface_t *s, const char *dir, const char *name, char *err,
                      size_t errlen)
{
    char path[4096], msg[256];
    unsigned char *png;
    size_t len;
    int rc;

    snprintf(path, sizeof path, "%s/%s", dir, name);
    rc = eigcal_plot_png(cr, s, &png, &len, msg, sizeof msg);
    if (rc != 0) {
        eigcal_set_err(err, errlen, "%s: %s", path, msg);
        return rc;
    }
    rc = eigcal_atomic_write_buffer(path, png, len, err, errlen);
    free(png);
    return rc;
}

static void title_block(cairo_t *cr, double x, const char *title, const char *subtitle)
{
    cairo_set_source_rgb(cr, 0.1, 0.1, 0.1);
    font(cr, 20.0, 1);
    text(cr, x, 14.0, 0.0, 0.0, title);
    if (subtitle != NULL && subtitle[0]) {
        cairo_set_source_rgb(cr, 0.35, 0.35, 0.35);
        font(cr, 13.0, 0);
        text(cr, x, 42.0, 0.0, 0.0, subtitle);
    }
}

/* ---------------------------------------------------------------- rtheta.png */

#define RT_W 1000
#define RT_H 700

struct axes {
    double left, right, top, bottom; /* plot rectangle, canvas px */
    double xmax, ymax;               /* data range from 0 */
};

static double ax_x(const struct axes *a, double v) { return a->left + (a->right - a->left) * v / a->xmax; }
static double ax_y(const struct axes *a, double v) { return a->bottom - (a->bottom - a->top) * v / a->ymax; }

/* Sample r(theta) of m over [0, min(its limit, xmax_deg)]: n points into th (deg) and r. */
static int sample_curve(const struct eigcal_model *m, double xmax_deg, double *th, double *r, int n)
{
    double tl, rl, tend;
    int i, got = 0;
    if (eigcal_model_limits(m, &tl, &rl) != EIGCAL_OK) return 0;
    tend = tl * RAD2DEG;
    if (tend > xmax_deg) tend = xmax_deg;
    for (i = 0; i < n; i++) {
        double t = tend * i / (n - 1) * (1.0 - 1e-9);
        if (eigcal_model_radius_bounded(m, t * DEG2RAD, rl, &r[got]) != EIGCAL_OK || !isfinite(r[got])) break;
        th[got++] = t;
    }
    return got;
}

static void subtitle_text(const struct rctx *c, char *buf, size_t n)
{
    const struct eigcal_report_input *in = c->in;
    snprintf(buf, n, "%s%s%s lens, degree K = %d, f = %.2f px, f0 = %.0f px, image %d x %d",
             in->input ? in->input : "", in->input ? ": " : "", eigcal_projection_name(in->model.projection),
             in->model.degree, in->model.f, in->model.f0, in->width, in->height);
}

/* The caller's band at theta (degrees), linear between its rows; NaN outside them. */
static double band_at(const struct eigcal_report_input *in, double t)
{
    int k;
    for (k = 0; k + 1 < in->n_rtheta; k++) {
        double t0 = in->rtheta[5 * k], t1 = in->rtheta[5 * (k + 1)];
        if (t >= t0 && t <= t1) {
            double u = t1 > t0 ? (t - t0) / (t1 - t0) : 0.0;
            return in->band[k] + u * (in->band[k + 1] - in->band[k]);
        }
    }
    return NAN;
}

static int plot_rtheta(const struct rctx *c, const char *dir, char *err, size_t errlen)
{
    enum { NS = 400 };
    const struct eigcal_report_input *in = c->in;
    const struct eigcal_model *fm = &in->model;
    const struct eigcal_model *curves[EIGCAL_MAX_DEGREE + 2];
    double th[NS], r[NS], rs[NS], xstep, ystep, v, ymax_data = 0.0, lx, ly, band_max = 0.0;
    char buf[256];
    int ncurves = 0, i, k, n, fin = 0, has_band = 0;
    struct axes A;
    cairo_surface_t *s;
    cairo_t *cr = eigcal_plot_canvas(RT_W, RT_H, &s);

    /* the ladder sorted by degree, one curve per degree, the final model for its degree */
    for (k = 0; k <= EIGCAL_MAX_DEGREE; k++) {
        const struct eigcal_model *pick = NULL;
        if (k == fm->degree) pick = fm;
        else
            for (i = 0; i < in->nmodels && in->models != NULL; i++)
                if (in->models[i].degree == k && eigcal_model_check(&in->models[i]) == EIGCAL_OK) pick = &in->models[i];
        if (pick != NULL) {
            if (pick == fm) fin = ncurves;
            curves[ncurves++] = pick;
        }
    }

    A.left = 95.0;
    A.right = RT_W - 35.0;
    A.top = 75.0;
    A.bottom = RT_H - 70.0;
    v = c->tlim * RAD2DEG;
    if (v > 180.0) v = 180.0;
    /* a lens valid far past the frame (stereographic: to 180 degrees) would squeeze the
     * curves to the left: end the axis soon after the final r leaves the image */
    n = sample_curve(fm, v, th, r, NS);
    for (i = 0; i < n; i++)
        if (r[i] > 1.3 * c->corner_r) {
            if (th[i] > c->th_max && th[i] < v) v = th[i];
            break;
        }
    xstep = v <= 40.0 ? 5.0 : v <= 100.0 ? 10.0 : 15.0;
    A.xmax = ceil(v / xstep - 1e-9) * xstep;
    if (A.xmax < xstep) A.xmax = xstep;
    for (k = 0; k < ncurves; k++) {
        n = sample_curve(curves[k], A.xmax, th, r, NS);
        for (i = 0; i < n; i++)
            if (r[i] > ymax_data) ymax_data = r[i];
    }
    /* r grows without bound towards the projection's own limit: show at most a little past
     * the image corner, which is all the image can hold */
    if (ymax_data > 1.3 * c->corner_r) ymax_data = 1.3 * c->corner_r;
    if (!(ymax_data > 0.0)) ymax_data = 1.0;
    ystep = nice_step(ymax_data, 8);
    A.ymax = ceil(ymax_data * 1.04 / ystep) * ystep;

    /* coverage band and grid */
    cairo_set_source_rgb(cr, 0.90, 0.95, 0.88);
    cairo_rectangle(cr, ax_x(&A, c->th_min), A.top, ax_x(&A, c->th_max > A.xmax ? A.xmax : c->th_max) - ax_x(&A, c->th_min),
                    A.bottom - A.top);
    cairo_fill(cr);
    cairo_set_line_width(cr, 1.0);
    cairo_set_source_rgb(cr, 0.88, 0.88, 0.88);
    for (v = xstep; v < A.xmax - 1e-9; v += xstep) {
        cairo_move_to(cr, floor(ax_x(&A, v)) + 0.5, A.top);
        cairo_line_to(cr, floor(ax_x(&A, v)) + 0.5, A.bottom);
    }
    for (v = ystep; v < A.ymax - 1e-9; v += ystep) {
        cairo_move_to(cr, A.left, floor(ax_y(&A, v)) + 0.5);
        cairo_line_to(cr, A.right, floor(ax_y(&A, v)) + 0.5);
    }
    cairo_stroke(cr);

    cairo_save(cr);
    cairo_rectangle(cr, A.left, A.top, A.right - A.left, A.bottom - A.top);
    cairo_clip(cr);
    /* image corner and valid limit */
    if (c->corner_r < A.ymax) {
        const double dash[2] = {2.0, 3.0};
        cairo_set_dash(cr, dash, 2, 0.0);
        cairo_set_source_rgb(cr, 0.45, 0.45, 0.45);
        cairo_set_line_width(cr, 1.2);
        cairo_move_to(cr, A.left, ax_y(&A, c->corner_r));
        cairo_line_to(cr, A.right, ax_y(&A, c->corner_r));
        cairo_stroke(cr);
        cairo_set_dash(cr, NULL, 0, 0.0);
        font(cr, 11.0, 0);
        text(cr, A.left + 6.0, ax_y(&A, c->corner_r) - 3.0, 0.0, 1.0, "farthest image corner");
    }
    if (c->tlim * RAD2DEG < A.xmax - 0.05) {
        const double dash[2] = {6.0, 4.0};
        cairo_set_dash(cr, dash, 2, 0.0);
        cairo_set_source_rgb(cr, 0.2, 0.2, 0.2);
        cairo_set_line_width(cr, 1.2);
        cairo_move_to(cr, ax_x(&A, c->tlim * RAD2DEG), A.top);
        cairo_line_to(cr, ax_x(&A, c->tlim * RAD2DEG), A.bottom);
        cairo_stroke(cr);
        cairo_set_dash(cr, NULL, 0, 0.0);
    }
    /* uncertainty band of the final model: the caller's band (the larger of the analytic and
     * the resampled std, grown past the data), else the covariance's */
    {
        const int from_band = in->rtheta != NULL && in->band != NULL && in->n_rtheta > 1;
        n = 0;
        if (from_band || in->cov != NULL) {
            n = sample_curve(fm, A.xmax, th, r, NS);
            for (i = 0; i < n; i++) {
                if (from_band) rs[i] = band_at(in, th[i]);
                else if (eigcal_radius_std(fm, in->cov, th[i] * DEG2RAD, &rs[i]) != EIGCAL_OK) break;
                if (!isfinite(rs[i])) break;
            }
            n = i;
        }
        if (n > 1) {
            has_band = 1;
            for (i = 0; i < n; i++)
                if (th[i] <= c->th_max && 2.0 * rs[i] > band_max) band_max = 2.0 * rs[i];
            for (i = 0; i < n; i++) cairo_line_to(cr, ax_x(&A, th[i]), ax_y(&A, r[i] + 2.0 * rs[i]));
            for (i = n - 1; i >= 0; i--) cairo_line_to(cr, ax_x(&A, th[i]), ax_y(&A, r[i] - 2.0 * rs[i]));
            cairo_close_path(cr);
            rgb(cr, palette[fm->degree % 10], 0.28);
            cairo_fill(cr);
        }
    }
    /* curves: the others first, the final one on top */
    cairo_set_line_join(cr, CAIRO_LINE_JOIN_ROUND);
    for (k = 0; k <= ncurves; k++) {
        const struct eigcal_model *m = k < ncurves ? curves[k] : curves[fin];
        if (k == fin) continue;
        n = sample_curve(m, A.xmax, th, r, NS);
        for (i = 0; i < n; i++) cairo_line_to(cr, ax_x(&A, th[i]), ax_y(&A, r[i]));
        rgb(cr, palette[m->degree % 10], 1.0);
        cairo_set_line_width(cr, k == ncurves ? 3.2 : 1.6);
        cairo_stroke(cr);
    }
    cairo_restore(cr);

    /* axes, ticks, labels */
    cairo_set_source_rgb(cr, 0.15, 0.15, 0.15);
    cairo_set_line_width(cr, 1.2);
    cairo_rectangle(cr, A.left, A.top, A.right - A.left, A.bottom - A.top);
    cairo_stroke(cr);
    font(cr, 13.0, 0);
    for (v = 0.0; v <= A.xmax + 1e-9; v += xstep) {
        cairo_move_to(cr, ax_x(&A, v), A.bottom);
        cairo_line_to(cr, ax_x(&A, v), A.bottom + 5.0);
        cairo_stroke(cr);
        fmt_tick(buf, sizeof buf, v, xstep);
        text(cr, ax_x(&A, v), A.bottom + 8.0, 0.5, 0.0, buf);
    }
    for (v = 0.0; v <= A.ymax + 1e-9; v += ystep) {
        cairo_move_to(cr, A.left - 5.0, ax_y(&A, v));
        cairo_line_to(cr, A.left, ax_y(&A, v));
        cairo_stroke(cr);
        fmt_tick(buf, sizeof buf, v, ystep);
        text(cr, A.left - 8.0, ax_y(&A, v), 1.0, 0.5, buf);
    }
    font(cr, 14.0, 0);
    text(cr, 0.5 * (A.left + A.right), A.bottom + 34.0, 0.5, 0.0, "incidence angle \xce\xb8 (degrees)");
    cairo_save(cr);
    cairo_translate(cr, 22.0, 0.5 * (A.top + A.bottom));
    cairo_rotate(cr, -EIGCAL_PI / 2.0);
    text(cr, 0.0, 0.0, 0.5, 0.5, "image radius r (px)");
    cairo_restore(cr);
    if (c->tlim * RAD2DEG < A.xmax - 0.05) {
        cairo_set_source_rgb(cr, 0.2, 0.2, 0.2);
        font(cr, 11.0, 0);
        snprintf(buf, sizeof buf, "model valid to %.1f\xc2\xb0", c->tlim * RAD2DEG);
        text(cr, ax_x(&A, c->tlim * RAD2DEG) - 4.0, A.top + 4.0, 1.0, 0.0, buf);
    }

    /* legend, top left inside the plot where r(theta) is low */
    {
        const double row = 21.0;
        int rows = ncurves + 1 + has_band;
        double w = 0.0;
        font(cr, 13.0, 0);
        snprintf(buf, sizeof buf, "final \xc2\xb1" "2\xcf\x83%s (at most %.2g px over the data)", in->band ? ", the larger std" : "", band_max);
        if (has_band) w = text_width(cr, buf);
        for (k = 0; k < ncurves; k++) {
            snprintf(buf, sizeof buf, "K = %d%s", curves[k]->degree, k == fin ? " (final)" : "");
            if (text_width(cr, buf) > w) w = text_width(cr, buf);
        }
        snprintf(buf, sizeof buf, "\xce\xb8 covered by data (%.0f\xe2\x80\x93%.0f\xc2\xb0)", c->th_min, c->th_max);
        if (text_width(cr, buf) > w) w = text_width(cr, buf);
        lx = A.left + 16.0;
        ly = A.top + 14.0;
        cairo_set_source_rgba(cr, 1.0, 1.0, 1.0, 0.9);
        cairo_rectangle(cr, lx, ly, w + 62.0, rows * row + 12.0);
        cairo_fill_preserve(cr);
        cairo_set_source_rgb(cr, 0.7, 0.7, 0.7);
        cairo_set_line_width(cr, 1.0);
        cairo_stroke(cr);
        ly += 6.0;
        for (k = 0; k < ncurves; k++, ly += row) {
            rgb(cr, palette[curves[k]->degree % 10], 1.0);
            cairo_set_line_width(cr, k == fin ? 3.2 : 1.6);
            cairo_move_to(cr, lx + 10.0, ly + row / 2);
            cairo_line_to(cr, lx + 42.0, ly + row / 2);
            cairo_stroke(cr);
            cairo_set_source_rgb(cr, 0.1, 0.1, 0.1);
            snprintf(buf, sizeof buf, "K = %d%s", curves[k]->degree, k == fin ? " (final)" : "");
            text(cr, lx + 50.0, ly + row / 2, 0.0, 0.5, buf);
        }
        if (has_band) {
            rgb(cr, palette[fm->degree % 10], 0.28);
            cairo_rectangle(cr, lx + 10.0, ly + 5.0, 32.0, row - 10.0);
            cairo_fill(cr);
            cairo_set_source_rgb(cr, 0.1, 0.1, 0.1);
            snprintf(buf, sizeof buf, "final \xc2\xb1" "2\xcf\x83%s (at most %.2g px over the data)", in->band ? ", the larger std" : "", band_max);
            text(cr, lx + 50.0, ly + row / 2, 0.0, 0.5, buf);
            ly += row;
        }
        cairo_set_source_rgb(cr, 0.90, 0.95, 0.88);
        cairo_rectangle(cr, lx + 10.0, ly + 3.0, 32.0, row - 6.0);
        cairo_fill_preserve(cr);
        cairo_set_source_rgb(cr, 0.6, 0.7, 0.6);
        cairo_stroke(cr);
        cairo_set_source_rgb(cr, 0.1, 0.1, 0.1);
        snprintf(buf, sizeof buf, "\xce\xb8 covered by data (%.0f\xe2\x80\x93%.0f\xc2\xb0)", c->th_min, c->th_max);
        text(cr, lx + 50.0, ly + row / 2, 0.0, 0.5, buf);
    }

    title_block(cr, A.left, "r(\xce\xb8): image radius against incidence angle", NULL);
    subtitle_text(c, buf, sizeof buf);
    if (c->tlim * RAD2DEG >= A.xmax - 0.05) {
        size_t used = strlen(buf);
        snprintf(buf + used, sizeof buf - used, "; valid to %.0f\xc2\xb0", c->tlim * RAD2DEG);
    }
    cairo_set_source_rgb(cr, 0.35, 0.35, 0.35);
    font(cr, 13.0, 0);
    text(cr, A.left, 42.0, 0.0, 0.0, buf);
    return finish_png(cr, s, dir, "rtheta.png", err, errlen);
}

/* ---------------------------------------------------------------- coverage.png */

#define CV_W 860
#define CV_H 940

static int plot_coverage(const struct rctx *c, const char *dir, char *err, size_t errlen)
{
    const struct eigcal_lines *L = c->L;
    const double cx = CV_W / 2.0, cy = 470.0, R = 330.0;
    double outer, v, thr;
    char buf[320];
    int i, k, s;
    cairo_surface_t *surf;
    cairo_t *cr = eigcal_plot_canvas(CV_W, CV_H, &surf);

    static const double dash[2] = {6.0, 4.0};
    v = c->th_max > c->outline_max ? c->th_max : c->outline_max;
    for (i = 0; i < c->npoints; i++)
        if (isfinite(c->theta[i]) && c->theta[i] * RAD2DEG > v) v = c->theta[i] * RAD2DEG;
    outer = ceil(v / 15.0 - 1e-9) * 15.0;
    if (outer < 15.0) outer = 15.0;
    if (outer > 180.0) outer = 180.0;
    thr = SECTOR_THETA_DEG;

    /* disc and the empty sectors */
    cairo_set_source_rgb(cr, 0.975, 0.975, 0.975);
    cairo_arc(cr, cx, cy, R, 0.0, 2.0 * EIGCAL_PI);
    cairo_fill(cr);
    /* cells inside the image with no point */
    for (s = 0; s < NSECT; s++) {
        double a0 = s * 30.0 * DEG2RAD, a1 = (s + 1) * 30.0 * DEG2RAD;
        for (k = 0; k < NBAND && (k + 1) * 15.0 <= outer + 1e-9; k++) {
            double r0 = R * k * 15.0 / outer, r1 = R * (k + 1) * 15.0 / outer;
            if ((k + 0.5) * 15.0 > c->sect_lim[s] || c->cell[k][s] != 0) continue;
            cairo_new_path(cr);
            cairo_arc(cr, cx, cy, r0, a0, a1);
            cairo_arc_negative(cr, cx, cy, r1, a1, a0);
            cairo_close_path(cr);
            cairo_set_source_rgba(cr, 0.86, 0.25, 0.2, 0.16);
            cairo_fill(cr);
        }
    }
    /* rings and spokes */
    cairo_set_line_width(cr, 1.0);
    for (v = 15.0; v <= outer + 1e-9; v += 15.0) {
        cairo_new_sub_path(cr);
        cairo_arc(cr, cx, cy, R * v / outer, 0.0, 2.0 * EIGCAL_PI);
    }
    for (k = 0; k < 12; k++) {
        cairo_move_to(cr, cx, cy);
        cairo_line_to(cr, cx + R * cos(k * 30.0 * DEG2RAD), cy + R * sin(k * 30.0 * DEG2RAD));
    }
    cairo_set_source_rgb(cr, 0.78, 0.78, 0.78);
    cairo_stroke(cr);
    if (c->tlim * RAD2DEG < outer) {
        cairo_set_dash(cr, dash, 2, 0.0);
        cairo_set_source_rgb(cr, 0.75, 0.2, 0.2);
        cairo_set_line_width(cr, 1.4);
        cairo_arc(cr, cx, cy, R * c->tlim * RAD2DEG / outer, 0.0, 2.0 * EIGCAL_PI);
        cairo_stroke(cr);
        cairo_set_dash(cr, NULL, 0, 0.0);
    }
    /* the image border */
    cairo_set_source_rgb(cr, 0.15, 0.25, 0.55);
    cairo_set_line_width(cr, 1.8);
    cairo_set_dash(cr, dash, 2, 0.0);
    cairo_new_path(cr);
    for (i = 0; i <= NBORDER; i++) {
        if (!isfinite(c->bt[i])) {
            cairo_new_sub_path(cr);
            continue;
        }
        cairo_line_to(cr, cx + R * c->bt[i] / outer * cos(c->ba[i]), cy + R * c->bt[i] / outer * sin(c->ba[i]));
    }
    cairo_stroke(cr);
    cairo_set_dash(cr, NULL, 0, 0.0);

    /* the points, coloured by group */
    for (k = 0; k < L->nlines; k++) {
        int g = L->line_group != NULL ? L->line_group[k] : -1;
        if (g >= 0) rgb(cr, palette[g % 10], 0.85);
        else cairo_set_source_rgba(cr, 0.4, 0.4, 0.4, 0.85);
        for (i = L->line_start[k]; i < L->line_start[k + 1]; i++) {
            double rr;
            if (!isfinite(c->theta[i])) continue;
            rr = R * c->theta[i] * RAD2DEG / outer;
            cairo_new_sub_path(cr);
            cairo_arc(cr, cx + rr * cos(c->azim[i]), cy + rr * sin(c->azim[i]), 1.4, 0.0, 2.0 * EIGCAL_PI);
        }
        cairo_fill(cr);
    }

    /* labels: rings on the 45-degree spoke above right, azimuth outside the disc */
    font(cr, 12.0, 0);
    for (v = 15.0; v <= outer + 1e-9; v += 15.0) {
        double x = cx + R * v / outer * cos(-EIGCAL_PI / 4.0), y = cy + R * v / outer * sin(-EIGCAL_PI / 4.0);
        double w;
        snprintf(buf, sizeof buf, "%.0f\xc2\xb0", v);
        w = text_width(cr, buf);
        cairo_set_source_rgba(cr, 1.0, 1.0, 1.0, 0.85);
        cairo_rectangle(cr, x - w / 2 - 2.0, y - 8.0, w + 4.0, 16.0);
        cairo_fill(cr);
        cairo_set_source_rgb(cr, 0.3, 0.3, 0.3);
        text(cr, x, y, 0.5, 0.5, buf);
    }
    cairo_set_source_rgb(cr, 0.2, 0.2, 0.2);
    font(cr, 13.0, 0);
    for (k = 0; k < 12; k++) {
        double a = k * 30.0 * DEG2RAD;
        snprintf(buf, sizeof buf, "%d\xc2\xb0", k * 30);
        text(cr, cx + (R + 20.0) * cos(a), cy + (R + 20.0) * sin(a), 0.5, 0.5, buf);
    }
    cairo_set_line_width(cr, 1.5);
    eigcal_plot_cross(cr, cx, cy, 6.0);

    title_block(cr, 30.0, "Coverage of the image circle", NULL);
    font(cr, 13.0, 0);
    cairo_set_source_rgb(cr, 0.35, 0.35, 0.35);
    snprintf(buf, sizeof buf, "incident direction of every line point: radius = \xce\xb8 (incidence), angle = azimuth "
                              "(0\xc2\xb0 = +x, 90\xc2\xb0 = +y, as in the image)");
    text(cr, 30.0, 42.0, 0.0, 0.0, buf);

    /* notes and legend under the plot */
    {
        double y = cy + R + 48.0, lx = 30.0;
        char sect[160];
        font(cr, 13.0, 0);
        cairo_set_source_rgb(cr, 0.1, 0.1, 0.1);
        snprintf(buf, sizeof buf, "%d lines, %d points, %d parallel groups, %d orthogonal pairs; \xce\xb8 covered "
                                  "%.0f\xe2\x80\x93%.0f\xc2\xb0, model valid to %.1f\xc2\xb0",
                 L->nlines, c->npoints, L->ngroups, L->northo, c->th_min, c->th_max, c->tlim * RAD2DEG);
        text(cr, lx, y, 0.0, 0.0, buf);
        y += 24.0;
        cairo_set_source_rgba(cr, 0.86, 0.25, 0.2, 0.3);
        cairo_rectangle(cr, lx, y + 2.0, 26.0, 13.0);
        cairo_fill(cr);
        cairo_set_source_rgb(cr, 0.1, 0.1, 0.1);
        empty_sectors_text(c, sect, sizeof sect);
        snprintf(buf, sizeof buf, "no points (cells of 15\xc2\xb0 \xc3\x97 30\xc2\xb0 inside the image); "
                                  "%d of %d empty within %.0f\xc2\xb0; empty sectors beyond %.0f\xc2\xb0: %s",
                 c->ncell_empty, c->ncell_in, c->th_max, thr, sect);
        text(cr, lx + 34.0, y, 0.0, 0.0, buf);
        y += 24.0;
        cairo_set_source_rgb(cr, 0.15, 0.25, 0.55);
        cairo_set_line_width(cr, 1.8);
        cairo_set_dash(cr, dash, 2, 0.0);
        cairo_move_to(cr, lx, y + 9.0);
        cairo_line_to(cr, lx + 26.0, y + 9.0);
        cairo_stroke(cr);
        cairo_set_dash(cr, NULL, 0, 0.0);
        cairo_set_source_rgb(cr, 0.1, 0.1, 0.1);
        text(cr, lx + 34.0, y, 0.0, 0.0, "image border");
        lx += 34.0 + text_width(cr, "image border") + 30.0;
        for (k = 0; k < 4; k++) {
            rgb(cr, palette[k], 0.85);
            cairo_arc(cr, lx + 5.0 + 9.0 * k, y + 9.0, 3.0, 0.0, 2.0 * EIGCAL_PI);
            cairo_fill(cr);
        }
        cairo_set_source_rgb(cr, 0.1, 0.1, 0.1);
        text(cr, lx + 44.0, y, 0.0, 0.0, "points, coloured by parallel group (grey: none)");
        if (c->tlim * RAD2DEG < outer) {
            y += 24.0;
            cairo_set_source_rgb(cr, 0.75, 0.2, 0.2);
            cairo_set_line_width(cr, 1.4);
            cairo_set_dash(cr, dash, 2, 0.0);
            cairo_move_to(cr, 30.0, y + 9.0);
            cairo_line_to(cr, 56.0, y + 9.0);
            cairo_stroke(cr);
            cairo_set_dash(cr, NULL, 0, 0.0);
            cairo_set_source_rgb(cr, 0.1, 0.1, 0.1);
            text(cr, 64.0, y, 0.0, 0.0, "end of the model's valid branch");
        }
    }
    return finish_png(cr, surf, dir, "coverage.png", err, errlen);
}

/* ---------------------------------------------------------------- residuals.png */

/* A sequential blue-green-orange-red scale, t in [0, 1]. */
static void heat(double t, double *out)
{
    static const double st[5][3] = {
        {0.19, 0.21, 0.58}, {0.13, 0.57, 0.82}, {0.35, 0.72, 0.35}, {0.97, 0.66, 0.12}, {0.80, 0.08, 0.10}};
    eigcal_plot_ramp(st, t, out);
}

/* Lines in drawing order: lowest residual first, so the worst lines end up on top. */
struct line_key {
    double v;
    int k;
};

static int cmp_key(const void *a, const void *b)
{
    const struct line_key *x = a, *y = b;
    return (x->v > y->v) - (x->v < y->v);
}

static int plot_residuals(const struct rctx *c, const char *dir, char *err, size_t errlen)
{
    const struct eigcal_report_input *in = c->in;
    const struct eigcal_lines *L = c->L;
    double sc = 1000.0 / in->width, vmax = 0.0, p90, step, v, col[3];
    double left = 30.0, top = 80.0, iw, ih, bx, bt, bb, tick_w = 0.0, lab_x = 0.0, lab_y = 0.0;
    int W, H, k, i, clipped = 0, has_lab = 0;
    struct line_key *order;
    char buf[256];
    cairo_surface_t *s;
    cairo_t *cr;

    if (sc > 1000.0 / in->height) sc = 1000.0 / in->height;
    iw = in->width * sc;
    ih = in->height * sc;
    W = (int)ceil(left + iw + 170.0);
    H = (int)ceil(top + ih + 50.0);
    if (H < 420) H = 420;
    order = malloc(sizeof *order * (size_t)L->nlines);
    if (order == NULL) {
        eigcal_set_err(err, errlen, "out of memory for the report");
        return -ENOMEM;
    }
    {
        double *srt = malloc(sizeof(double) * (size_t)L->nlines);
        int n = 0;
        if (srt == NULL) {
            free(order);
            eigcal_set_err(err, errlen, "out of memory for the report");
            return -ENOMEM;
        }
        for (k = 0; k < L->nlines; k++)
            if (isfinite(c->line_rms[k])) srt[n++] = c->line_rms[k];
        qsort(srt, (size_t)n, sizeof(double), cmp_double);
        vmax = n > 0 ? srt[n - 1] : 1.0;
        p90 = n > 0 ? srt[(int)(0.9 * (n - 1))] : 1.0;
        free(srt);
    }
    /* one wild line would wash out the scale: clip it at 3x the 90th percentile */
    if (p90 > 0.0 && vmax > 3.0 * p90) {
        vmax = 3.0 * p90;
        clipped = 1;
    }
    /* below a hundredth of a pixel the differences mean nothing (exact synthetic data) */
    if (!(vmax > 0.01)) {
        vmax = 0.01;
        clipped = 0;
    }
    step = nice_step(vmax, 5);
    if (!clipped) vmax = ceil(vmax / step - 1e-9) * step;

    cr = eigcal_plot_canvas(W, H, &s);
    cairo_set_source_rgb(cr, 0.95, 0.95, 0.95);
    cairo_rectangle(cr, left, top, iw, ih);
    cairo_fill(cr);

    cairo_save(cr);
    cairo_rectangle(cr, left, top, iw, ih);
    cairo_clip(cr);
    /* the horizon (theta = 90 degrees) as a reference circle */
    {
        double r90;
        if (EIGCAL_PI / 2.0 <= c->tlim && eigcal_model_radius(&in->model, EIGCAL_PI / 2.0, &r90) == EIGCAL_OK) {
            const double dash[2] = {5.0, 4.0};
            cairo_set_dash(cr, dash, 2, 0.0);
            cairo_set_source_rgb(cr, 0.6, 0.6, 0.6);
            cairo_set_line_width(cr, 1.0);
            cairo_arc(cr, left + (in->model.u0 + 0.5) * sc, top + (in->model.v0 + 0.5) * sc, r90 * sc, 0.0, 2.0 * EIGCAL_PI);
            cairo_stroke(cr);
            cairo_set_dash(cr, NULL, 0, 0.0);
            /* label it where the circle is inside the frame */
            {
                static const double angs[8] = {-60.0, -120.0, 60.0, 120.0, -30.0, -150.0, 30.0, 150.0};
                font(cr, 11.0, 0);
                for (k = 0; k < 8; k++) {
                    double lxx = in->model.u0 + r90 * cos(angs[k] * DEG2RAD);
                    double lyy = in->model.v0 + r90 * sin(angs[k] * DEG2RAD);
                    if (lxx < 30.0 / sc || lxx > in->width - 30.0 / sc || lyy < 16.0 / sc || lyy > in->height - 16.0 / sc)
                        continue;
                    lab_x = left + (lxx + 0.5) * sc;
                    lab_y = top + (lyy + 0.5) * sc;
                    has_lab = 1;
                    break;
                }
            }
        }
    }
    for (k = 0; k < L->nlines; k++) {
        order[k].k = k;
        order[k].v = isfinite(c->line_rms[k]) ? c->line_rms[k] : -1.0;
    }
    qsort(order, (size_t)L->nlines, sizeof *order, cmp_key);
    cairo_set_line_width(cr, 2.2);
    cairo_set_line_join(cr, CAIRO_LINE_JOIN_ROUND);
    cairo_set_line_cap(cr, CAIRO_LINE_CAP_ROUND);
    for (k = 0; k < L->nlines; k++) {
        int ln = order[k].k;
        for (i = L->line_start[ln]; i < L->line_start[ln + 1]; i++)
            cairo_line_to(cr, left + (L->xy[2 * i] + 0.5) * sc, top + (L->xy[2 * i + 1] + 0.5) * sc);
        if (isfinite(c->line_rms[ln])) {
            heat(c->line_rms[ln] / vmax, col);
            rgb(cr, col, 1.0);
        } else {
            cairo_set_source_rgb(cr, 0.55, 0.55, 0.55);
        }
        cairo_stroke(cr);
    }
    if (has_lab) {
        const char *lab = "\xce\xb8 = 90\xc2\xb0";
        font(cr, 11.0, 0);
        cairo_set_source_rgba(cr, 1.0, 1.0, 1.0, 0.85);
        cairo_rectangle(cr, lab_x - text_width(cr, lab) / 2 - 3.0, lab_y - 8.0, text_width(cr, lab) + 6.0, 16.0);
        cairo_fill(cr);
        cairo_set_source_rgb(cr, 0.3, 0.3, 0.3);
        text(cr, lab_x, lab_y, 0.5, 0.5, lab);
    }
    /* principal point and image centre */
    {
        double px = left + (in->model.u0 + 0.5) * sc, py = top + (in->model.v0 + 0.5) * sc;
        double ccx = left + iw / 2, ccy = top + ih / 2;
        cairo_set_source_rgb(cr, 0.45, 0.45, 0.45);
        cairo_set_line_width(cr, 1.0);
        eigcal_plot_cross(cr, ccx, ccy, 5.0);
        cairo_set_source_rgb(cr, 0.0, 0.0, 0.0);
        cairo_set_line_width(cr, 2.0);
        eigcal_plot_cross(cr, px, py, 11.0);
        cairo_arc(cr, px, py, 6.0, 0.0, 2.0 * EIGCAL_PI);
        cairo_stroke(cr);
        font(cr, 12.0, 1);
        snprintf(buf, sizeof buf, "principal point (%.1f, %.1f)", in->model.u0, in->model.v0);
        cairo_set_source_rgba(cr, 1.0, 1.0, 1.0, 0.8);
        cairo_rectangle(cr, px + 12.0, py + 8.0, text_width(cr, buf) + 6.0, 18.0);
        cairo_fill(cr);
        cairo_set_source_rgb(cr, 0.0, 0.0, 0.0);
        text(cr, px + 15.0, py + 17.0, 0.0, 0.5, buf);
    }
    cairo_restore(cr);
    cairo_set_source_rgb(cr, 0.3, 0.3, 0.3);
    cairo_set_line_width(cr, 1.0);
    cairo_rectangle(cr, left - 0.5, top - 0.5, iw + 1.0, ih + 1.0);
    cairo_stroke(cr);
    font(cr, 11.0, 0);
    snprintf(buf, sizeof buf, "%d x %d px, shown at %.2fx", in->width, in->height, sc);
    text(cr, left + iw, top + ih + 6.0, 1.0, 0.0, buf);

    /* colour bar */
    bx = left + iw + 40.0;
    bt = top + 10.0;
    bb = top + (ih < 500.0 ? ih : 500.0) - 10.0;
    if (bb < bt + 200.0) bb = bt + 200.0;
    {
        cairo_pattern_t *pat = cairo_pattern_create_linear(0.0, bb, 0.0, bt);
        for (k = 0; k <= 16; k++) {
            heat(k / 16.0, col);
            cairo_pattern_add_color_stop_rgb(pat, k / 16.0, col[0], col[1], col[2]);
        }
        cairo_rectangle(cr, bx, bt, 22.0, bb - bt);
        cairo_set_source(cr, pat);
        cairo_fill(cr);
        cairo_pattern_destroy(pat);
    }
    cairo_set_source_rgb(cr, 0.2, 0.2, 0.2);
    cairo_rectangle(cr, bx, bt, 22.0, bb - bt);
    cairo_stroke(cr);
    font(cr, 12.0, 0);
    for (v = 0.0; v <= vmax + 1e-9 * vmax; v += step) {
        double y = bb - (bb - bt) * v / vmax;
        cairo_move_to(cr, bx + 22.0, y);
        cairo_line_to(cr, bx + 27.0, y);
        cairo_stroke(cr);
        fmt_tick(buf, sizeof buf, v, step);
        text(cr, bx + 31.0, y, 0.0, 0.5, buf);
        if (text_width(cr, buf) > tick_w) tick_w = text_width(cr, buf);
    }
    if (clipped) {
        snprintf(buf, sizeof buf, "\xe2\x89\xa5 %.2f", vmax);
        text(cr, bx + 11.0, bt - 4.0, 0.5, 1.0, buf);
    }
    font(cr, 13.0, 0);
    cairo_save(cr);
    cairo_translate(cr, bx + 31.0 + tick_w + 16.0, 0.5 * (bt + bb));
    cairo_rotate(cr, -EIGCAL_PI / 2.0);
    text(cr, 0.0, 0.0, 0.5, 0.5, "line RMS residual (px)");
    cairo_restore(cr);

    title_block(cr, left, "Residual of every line", NULL);
    cairo_set_source_rgb(cr, 0.35, 0.35, 0.35);
    font(cr, 13.0, 0);
    if (c->rms >= 0.0)
        snprintf(buf, sizeof buf, "%d lines; point residual RMS %.3f px, median %.3f px, max %.3f px; median line RMS %.3f px",
                 L->nlines, c->rms, c->med, c->mx, c->line_med);
    else
        snprintf(buf, sizeof buf, "%d lines", L->nlines);
    text(cr, left, 42.0, 0.0, 0.0, buf);
    free(order);
    return finish_png(cr, s, dir, "residuals.png", err, errlen);
}

/* ---------------------------------------------------------------- report.txt */

static void write_text(const struct rctx *c, FILE *f)
{
    const struct eigcal_report_input *in = c->in;
    const struct eigcal_model *m = &in->model;
    const struct eigcal_lines *L = c->L;
    double p[EIGCAL_MAX_PARAMS], t;
    char nb[16], sect[160];
    int k, nbad = 0;

    eigcal_model_get_params(m, p);
    fprintf(f, "eigcal calibration report\n=========================\n\n");
    if (in->input) fprintf(f, "input:        %s\n", in->input);
    fprintf(f, "image:        %d x %d px\n", in->width, in->height);
    fprintf(f, "projection:   %s, degree K = %d, f0 = %g px\n", eigcal_projection_name(m->projection), m->degree, m->f0);
    fprintf(f, "\nFit\n---\n");
    fprintf(f, "constraints:  %s\n", in->constraints ? in->constraints : "(not given)");
    if (in->iterations >= 0) fprintf(f, "iterations:   %d\n", in->iterations);
    fprintf(f, "stop:         %s\n", in->stop ? in->stop : "(not given)");
    for (k = 0; k < 3; k++)
        if (in->j[k] >= 0.0) fprintf(f, "J%d:           %.6e\n", k + 1, in->j[k]);

    fprintf(f, "\nParameters\n----------\n");
    fprintf(f, "  %-4s %16s %12s", "name", "value", "std");
    if (in->std_resampled) fprintf(f, " %14s", "std resampled");
    fprintf(f, "\n");
    for (k = 0; k < c->P; k++) {
        fprintf(f, "  %-4s %16.8g", param_name(k, nb, sizeof nb), p[k]);
        if (c->has_std && isfinite(c->std[k])) fprintf(f, " %12.3g", c->std[k]);
        else fprintf(f, " %12s", "unknown");
        if (in->std_resampled) {
            if (isfinite(in->std_resampled[k])) fprintf(f, " %14.3g", in->std_resampled[k]);
            else fprintf(f, " %14s", "unknown");
        }
        fprintf(f, "%s\n", k < 3 ? " px" : "");
    }
    if (!c->has_std) fprintf(f, "  (std unknown: no covariance was given, or the normal matrix is singular)\n");
    if (in->std_resampled)
        fprintf(f, "  std: from the covariance (pixel noise only); std resampled: jackknife over positions\n"
                   "  (or pairs), which also sees errors that differ from position to position\n");
    if (in->disagree)
        fprintf(f, "  the two estimates disagree by more than 2x: the larger is used in the r(theta) table\n"
                   "  and the band of rtheta.png\n");

    fprintf(f, "\nResiduals\n---------\n");
    if (c->rms >= 0.0)
        fprintf(f, "points:       rms %.4f px, median %.4f px, max %.4f px\n", c->rms, c->med, c->mx);
    {
        double lo = 1e300, hi = -1.0;
        for (k = 0; k < L->nlines; k++) {
            if (!isfinite(c->line_rms[k])) continue;
            if (c->line_rms[k] < lo) lo = c->line_rms[k];
            if (c->line_rms[k] > hi) hi = c->line_rms[k];
            if (c->line_rms[k] > (4.0 * c->line_med > 0.5 ? 4.0 * c->line_med : 0.5)) nbad++;
        }
        if (hi >= 0.0)
            fprintf(f, "line RMS:     min %.4f px, median %.4f px, max %.4f px over %d lines\n", lo, c->line_med, hi,
                    L->nlines);
        fprintf(f, "large:        %d line%s above max(4 x median, 0.5 px)\n", nbad, nbad == 1 ? "" : "s");
    }

    fprintf(f, "\nCoverage\n--------\n");
    fprintf(f, "lines:        %d (%d points), %d parallel groups, %d orthogonal pairs", L->nlines, c->npoints,
            L->ngroups, L->northo);
    if (in->npositions > 0) fprintf(f, ", %d positions", in->npositions);
    fprintf(f, "\ntheta:        %.1f to %.1f degrees covered by the data\n", c->th_min, c->th_max);
    fprintf(f, "valid branch: theta up to %.1f degrees (r up to %.1f px)\n", c->tlim * RAD2DEG, c->rlim);
    empty_sectors_text(c, sect, sizeof sect);
    fprintf(f, "azimuth:      %d of %d sectors of 30 degrees hold points beyond %.0f degrees; empty: %s\n",
            NSECT - c->nsect_empty, NSECT, SECTOR_THETA_DEG, sect);
    fprintf(f, "              points per sector (from azimuth 0, +x towards +y):");
    for (k = 0; k < NSECT; k++) fprintf(f, " %d", c->sect_count[k]);
    fprintf(f, "\n");

    fprintf(f, "\npoints per cell (rows: theta band, columns: azimuth from 0 in steps of 30 degrees;\n"
               "'.' empty inside the image, blank outside it):\n");
    fprintf(f, "  %9s", "theta");
    for (k = 0; k < NSECT; k++) fprintf(f, " %5d", 30 * k);
    fprintf(f, "\n");
    {
        int b, q;
        for (b = 0; b < NBAND; b++) {
            int any = 0;
            for (q = 0; q < NSECT; q++)
                if ((b + 0.5) * 15.0 <= c->sect_lim[q] || c->cell[b][q] > 0) any = 1;
            if (!any) continue;
            fprintf(f, "  %4d-%-4d", 15 * b, 15 * (b + 1));
            for (q = 0; q < NSECT; q++) {
                if (c->cell[b][q] > 0) fprintf(f, " %5d", c->cell[b][q]);
                else fprintf(f, " %5s", (b + 0.5) * 15.0 <= c->sect_lim[q] ? "." : "");
            }
            fprintf(f, "\n");
        }
        fprintf(f, "  %d of %d cells inside the image and within the theta covered hold no point\n",
                c->ncell_empty, c->ncell_in);
    }

    fprintf(f, "\nr(theta)\n--------\n");
    if (in->rtheta != NULL && in->band != NULL) {
        fprintf(f, "  %8s %12s %12s %12s %12s\n", "theta", "r (px)", "2 std used", "2 std", "2 std resamp");
        for (k = 0; k < in->n_rtheta; k++) {
            const double *row = in->rtheta + 5 * k;
            int j;
            if (fmod(row[0], 10.0) != 0.0) continue;
            fprintf(f, "  %8.0f %12.3f", row[0], row[1]);
            for (j = 0; j < 3; j++) {
                double v = j == 0 ? in->band[k] : row[1 + j];
                if (isfinite(v)) fprintf(f, " %12.3f", 2.0 * v);
                else fprintf(f, " %12s", "unknown");
            }
            fprintf(f, "%s\n", row[4] == 1.0 ? "   (extrapolated: outside the data)" : "");
            if (row[1] > 1.3 * c->corner_r) break;
        }
        fprintf(f, "  2 std used: the larger of the two, grown past the theta the data cover\n");
    }
    if (in->rtheta == NULL || in->band == NULL) fprintf(f, "  %8s %12s %12s\n", "theta", "r (px)", "2 std (px)");
    for (t = 0.0; (in->rtheta == NULL || in->band == NULL) && t <= 180.0 + 1e-9; t += 10.0) {
        double r, rs;
        if (t * DEG2RAD > c->tlim) break;
        if (eigcal_model_radius(m, t * DEG2RAD, &r) != EIGCAL_OK) break;
        fprintf(f, "  %8.0f %12.3f", t, r);
        if (in->cov != NULL && eigcal_radius_std(m, in->cov, t * DEG2RAD, &rs) == EIGCAL_OK && isfinite(rs))
            fprintf(f, " %12.3f", 2.0 * rs);
        else
            fprintf(f, " %12s", "unknown");
        fprintf(f, "%s\n", (t < floor(c->th_min) || t > ceil(c->th_max)) ? "   (outside the data)" : "");
        if (r > 1.3 * c->corner_r) break; /* past the frame: the rest is of no use */
    }

    fprintf(f, "\nWarnings\n--------\n");
    if (in->nwarnings == 0) fprintf(f, "none\n");
    for (k = 0; k < in->nwarnings; k++) fprintf(f, "- %s\n", in->warnings[k] ? in->warnings[k] : "");

    fprintf(f, "\nAdvice\n------\n");
    if (c->nadvice == 0) fprintf(f, "none: the data cover the image circle and fit well\n");
    for (k = 0; k < c->nadvice; k++) fprintf(f, "- %s\n", c->advice[k]);
    fprintf(f, "\nPlots: rtheta.png (r(theta) per degree), coverage.png (directions of the data), "
               "residuals.png (residual of each line).\n");
}

static int write_report_txt(const struct rctx *c, const char *dir, char *err, size_t errlen)
{
    char path[4096], *text = NULL;
    size_t len = 0;
    FILE *f = open_memstream(&text, &len);
    int rc, bad;

    snprintf(path, sizeof path, "%s/report.txt", dir);
    if (f == NULL) {
        eigcal_set_err(err, errlen, "%s: out of memory", path);
        return -ENOMEM;
    }
    write_text(c, f);
    bad = ferror(f);
    if (fclose(f) != 0 || bad) {
        free(text);
        eigcal_set_err(err, errlen, "%s: out of memory", path);
        return -ENOMEM;
    }
    rc = eigcal_atomic_write_buffer(path, text, len, err, errlen);
    free(text);
    return rc;
}

/* ---------------------------------------------------------------- entry */

int eigcal_report_write(const char *dir, const struct eigcal_report_input *in, char *err, size_t errlen)
{
    struct rctx c;
    struct stat st;
    int rc;

    if (dir == NULL || dir[0] == '\0' || in == NULL) {
        eigcal_set_err(err, errlen, "no report folder given");
        return -EINVAL;
    }
    if (eigcal_model_check(&in->model) != EIGCAL_OK) {
        eigcal_set_err(err, errlen, "invalid model for the report: %s",
                       eigcal_strerror(eigcal_model_check(&in->model)));
        return -EINVAL;
    }
    if (in->width <= 0 || in->height <= 0) {
        eigcal_set_err(err, errlen, "invalid image size %d x %d for the report", in->width,
                       in->height);
        return -EINVAL;
    }
    if (in->lines.nlines < 1 || in->lines.xy == NULL || in->lines.line_start == NULL ||
        eigcal_lines_check(&in->lines) != EIGCAL_OK) {
        eigcal_set_err(err, errlen, "invalid or empty line set for the report");
        return -EINVAL;
    }
    if (mkdir(dir, 0777) != 0 && errno != EEXIST) {
        rc = -errno;
        eigcal_set_err(err, errlen, "cannot create folder %s: %s", dir, strerror(-rc));
        return rc;
    }
    if (stat(dir, &st) != 0 || !S_ISDIR(st.st_mode)) {
        eigcal_set_err(err, errlen, "%s exists and is not a folder", dir);
        return -ENOTDIR;
    }
    rc = rctx_init(&c, in, err, errlen);
    if (rc != 0) return rc;
    rc = plot_rtheta(&c, dir, err, errlen);
    if (rc == 0) rc = plot_coverage(&c, dir, err, errlen);
    if (rc == 0) rc = plot_residuals(&c, dir, err, errlen);
    if (rc == 0) rc = write_report_txt(&c, dir, err, errlen);
    rctx_free(&c);
    return rc;
}
