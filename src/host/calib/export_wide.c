/*
 * Exports valid beyond 90 degrees (see host/calib/export_wide.h): the shared parts (the
 * field, the error measurement, the report and the file writers) and the three parametric
 * models (cv::omnidir, double sphere, extended unified), fitted by Levenberg-Marquardt.
 *
 * The parametric fits are radial: with the principal point fixed at eigcal's and fx = fy,
 * every model here is rotationally symmetric, so the pixel distance between its projection
 * and eigcal's for a ray at (theta, phi) is |r_model(theta) - r_eigcal(theta)| whatever phi
 * is, and a least-squares fit over rays at all azimuths is the same as one over theta
 * alone. theta is sampled evenly (not by solid angle) so that the edge of the field, where
 * these models differ most, counts as much as the centre. The measurement afterwards is
 * done in two dimensions with the client's own projection formula (eigcal_wide_project).
 */
#include "host/calib/export_wide_priv.h"
#include "host/util/errors.h"

#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "eigcal/linalg.h"
#include "host/calib/export.h"
#include "host/calib/export_text.h"
#include "host/util/atomic.h"

#define FIT_SAMPLES 800    /* theta samples of the parametric fits */
#define LM_ITERS 300
#define THETA_CAP_DEG 179.0 /* the stereographic u of mrcal and OCamCalib's t stay finite */

const char *eigcal_wide_kind_name(int kind)
{
    switch (kind) {
    case EIGCAL_WIDE_OMNIDIR: return "omnidir";
    case EIGCAL_WIDE_DS: return "ds";
    case EIGCAL_WIDE_EUCM: return "eucm";
    case EIGCAL_WIDE_OCAM: return "ocamcalib";
    case EIGCAL_WIDE_MRCAL: return "mrcal";
    default: return NULL;
    }
}

int eigcal_export_format_kind(int format)
{
    switch (format) {
    case EIGCAL_EXPORT_OMNIDIR: return EIGCAL_WIDE_OMNIDIR;
    case EIGCAL_EXPORT_DS_KALIBR:
    case EIGCAL_EXPORT_DS_BASALT: return EIGCAL_WIDE_DS;
    case EIGCAL_EXPORT_EUCM_KALIBR:
    case EIGCAL_EXPORT_EUCM_BASALT: return EIGCAL_WIDE_EUCM;
    case EIGCAL_EXPORT_OCAMCALIB: return EIGCAL_WIDE_OCAM;
    case EIGCAL_EXPORT_MRCAL: return EIGCAL_WIDE_MRCAL;
    default: return -1;
    }
}

/* ---- refusing absurd models ---------------------------------------------------------- */

int eigcal_export_check_model(const struct eigcal_calib *c, char *err, size_t errlen)
{
    const struct eigcal_model *m;
    double diag, lo, hi;
    int k;

    if (!c) {
        snprintf(err, errlen, "no calibration");
        return -EINVAL;
    }
    m = &c->model;
    if (c->width <= 0 || c->height <= 0) {
        snprintf(err, errlen, "the image size %dx%d is not positive", c->width, c->height);
        return -EINVAL;
    }
    if (!isfinite(m->f) || !isfinite(m->f0) || !isfinite(m->u0) || !isfinite(m->v0)) {
        snprintf(err, errlen, "the model has a non-finite value (f = %g, f0 = %g, u0 = %g, "
                 "v0 = %g): not a lens", m->f, m->f0, m->u0, m->v0);
        return -EINVAL;
    }
    for (k = 0; k < m->degree && k < EIGCAL_MAX_DEGREE; k++)
        if (!isfinite(m->a[k])) {
            snprintf(err, errlen, "the model's a%d = %g is not finite: not a lens", k + 1,
                     m->a[k]);
            return -EINVAL;
        }
    diag = hypot((double)c->width, (double)c->height);
    lo = diag / 1000.0;
    hi = diag * 1000.0;
    if (!(m->f >= lo && m->f <= hi)) {
        snprintf(err, errlen, "f = %g px is outside [%g, %g] px (1/1000 to 1000 times the "
                 "image diagonal of %dx%d): not a lens", m->f, lo, hi, c->width, c->height);
        return -EINVAL;
    }
    if (!(m->f0 >= lo && m->f0 <= hi)) {
        snprintf(err, errlen, "f0 = %g px is outside [%g, %g] px (1/1000 to 1000 times the "
                 "image diagonal of %dx%d)", m->f0, lo, hi, c->width, c->height);
        return -EINVAL;
    }
    if (!(m->u0 >= -(double)c->width && m->u0 <= 2.0 * c->width)) {
        snprintf(err, errlen, "u0 = %g px lies far outside the image (limit %d to %d px for a "
                 "width of %d): not a lens centre", m->u0, -c->width, 2 * c->width, c->width);
        return -EINVAL;
    }
    if (!(m->v0 >= -(double)c->height && m->v0 <= 2.0 * c->height)) {
        snprintf(err, errlen, "v0 = %g px lies far outside the image (limit %d to %d px for a "
                 "height of %d): not a lens centre", m->v0, -c->height, 2 * c->height,
                 c->height);
        return -EINVAL;
    }
    if (eigcal_model_check(m) != EIGCAL_OK) {
        snprintf(err, errlen, "the model is not valid (projection %d, degree %d)",
                 m->projection, m->degree);
        return -EINVAL;
    }
    return 0;
}

/* ---- small shared numerics ------------------------------------------------------------ */

int ew_truth_radius(const struct ew_truth *t, double theta, double *r)
{
    int rc = eigcal_model_radius_bounded(t->m, theta, t->r_lim, r);
    if (rc != EIGCAL_OK) return rc;
    return isfinite(*r) ? EIGCAL_OK : EIGCAL_ENONFINITE;
}

void ew_ls_init(struct ew_ls *ls, int n)
{
    memset(ls, 0, sizeof *ls);
    ls->n = n;
}

void ew_ls_add(struct ew_ls *ls, const double *a_in, double b)
{
    double a[EW_LS_MAX];
    int i, j, n = ls->n;
    memcpy(a, a_in, (size_t)n * sizeof *a);
    for (i = 0; i < n; i++) {
        double c, s, h, t;
        if (a[i] == 0.0) continue;
        h = hypot(ls->R[i * n + i], a[i]);
        c = ls->R[i * n + i] / h;
        s = a[i] / h;
        for (j = i; j < n; j++) {
            t = ls->R[i * n + j];
            ls->R[i * n + j] = c * t + s * a[j];
            a[j] = -s * t + c * a[j];
        }
        t = ls->z[i];
        ls->z[i] = c * t + s * b;
        b = -s * t + c * b;
    }
}

int ew_ls_solve(const struct ew_ls *ls, double *x)
{
    int i, j, n = ls->n;
    for (i = n - 1; i >= 0; i--) {
        double s = ls->z[i];
        for (j = i + 1; j < n; j++) s -= ls->R[i * n + j] * x[j];
        if (!(fabs(ls->R[i * n + i]) > 0.0)) return EIGCAL_ESINGULAR;
        x[i] = s / ls->R[i * n + i];
    }
    for (i = 0; i < n; i++)
        if (!isfinite(x[i])) return EIGCAL_ENONFINITE;
    return EIGCAL_OK;
}

/* ---- the parametric models ------------------------------------------------------------- */

/* r(theta) in px of a parametric model, or EIGCAL_EDOMAIN where its formula or its own
 * validity test (the condition the client checks) rejects the ray. */
static int param_radius(const struct eigcal_wide_fit *w, double theta, double *r)
{
    double s = sin(theta), z = cos(theta), den;
    switch (w->kind) {
    case EIGCAL_WIDE_OMNIDIR: {
        double m, m2;
        den = z + w->xi;
        if (!(den > 0.0)) return EIGCAL_EDOMAIN;
        m = s / den;
        m2 = m * m;
        *r = w->fx * m * (1.0 + m2 * (w->k1 + m2 * w->k2));
        break;
    }
    case EIGCAL_WIDE_DS: {
        /* Usenko et al. (2018), eqs. 40-47: valid for z > -w2 d1 */
        double a = w->alpha, xi = w->xi, w1, w2, d2, e = xi + z;
        w1 = a <= 0.5 ? a / (1.0 - a) : (1.0 - a) / a;
        w2 = (w1 + xi) / sqrt(2.0 * w1 * xi + xi * xi + 1.0);
        if (!(a >= 0.0 && a < 1.0) || !(z > -w2)) return EIGCAL_EDOMAIN;
        d2 = sqrt(s * s + e * e);
        den = a * d2 + (1.0 - a) * e;
        if (!(den > 0.0)) return EIGCAL_EDOMAIN;
        *r = w->fx * s / den;
        break;
    }
    case EIGCAL_WIDE_EUCM: {
        /* Khomutenko et al. (2016): valid for z > -w d, w as in Basalt's test */
        double a = w->alpha, b = w->beta, d, ww;
        if (!(a >= 0.0 && a < 1.0) || !(b > 0.0)) return EIGCAL_EDOMAIN;
        d = sqrt(b * s * s + z * z);
        ww = a <= 0.5 ? a / (1.0 - a) : (1.0 - a) / a;
        if (!(z > -ww * d)) return EIGCAL_EDOMAIN;
        den = a * d + (1.0 - a) * z;
        if (!(den > 0.0)) return EIGCAL_EDOMAIN;
        *r = w->fx * s / den;
        break;
    }
    default:
        return EIGCAL_EINVAL;
    }
    return isfinite(*r) ? EIGCAL_OK : EIGCAL_ENONFINITE;
}

static int np_of(int kind) { return kind == EIGCAL_WIDE_OMNIDIR ? 4 : 3; }

static void set_p(struct eigcal_wide_fit *w, const double *p, double slope)
{
    w->fx = p[0] * slope;
    if (w->kind == EIGCAL_WIDE_OMNIDIR) {
        w->xi = p[1];
        w->k1 = p[2];
        w->k2 = p[3];
    } else if (w->kind == EIGCAL_WIDE_DS) {
        w->xi = p[1];
        w->alpha = p[2];
    } else {
        w->alpha = p[1];
        w->beta = p[2];
    }
}

/* Residuals r_model - r_eigcal at the fit samples; HUGE_VAL cost when a sample is outside
 * the model's domain or r stops increasing (the client could not invert it there). */
static double param_cost(struct eigcal_wide_fit *w, const double *p, const struct ew_truth *t,
                         const double *theta, const double *target, double *res)
{
    double sum = 0.0, prev = 0.0;
    int i;
    set_p(w, p, t->slope);
    if (!(w->fx > 0.0)) return HUGE_VAL;
    for (i = 0; i < FIT_SAMPLES; i++) {
        double r;
        if (param_radius(w, theta[i], &r) != EIGCAL_OK || !(r > prev)) return HUGE_VAL;
        prev = r;
        res[i] = r - target[i];
        sum += res[i] * res[i];
    }
    return sum;
}

/* Work arrays of one fit (heap: FIT_SAMPLES x 7 doubles). */
struct lm_work {
    double theta[FIT_SAMPLES], target[FIT_SAMPLES];
    double res[FIT_SAMPLES], rp[FIT_SAMPLES], rm[FIT_SAMPLES], J[FIT_SAMPLES * 4];
};

static double lm_fit(struct eigcal_wide_fit *w, double *p, const struct ew_truth *t,
                     struct lm_work *wk)
{
    const double *theta = wk->theta, *target = wk->target;
    double *res = wk->res, *rp = wk->rp, *rm = wk->rm, *J = wk->J;
    int n = np_of(w->kind), it, i, j, k;
    double lambda = 1e-3, cost = param_cost(w, p, t, theta, target, res);
    if (!isfinite(cost)) return HUGE_VAL;
    for (it = 0; it < LM_ITERS && lambda < 1e12; it++) {
        double A[16], g[4], A2[16], d[4], q[4], c2;
        for (j = 0; j < n; j++) {
            double h = 1e-6 * (fabs(p[j]) > 1e-2 ? fabs(p[j]) : 1e-2), save = p[j];
            double cp, cm;
            p[j] = save + h;
            cp = param_cost(w, p, t, theta, target, rp);
            p[j] = save - h;
            cm = param_cost(w, p, t, theta, target, rm);
            p[j] = save;
            if (isfinite(cp) && isfinite(cm)) {
                for (i = 0; i < FIT_SAMPLES; i++) J[i * 4 + j] = (rp[i] - rm[i]) / (2.0 * h);
            } else if (isfinite(cp)) {
                for (i = 0; i < FIT_SAMPLES; i++) J[i * 4 + j] = (rp[i] - res[i]) / h;
            } else if (isfinite(cm)) {
                for (i = 0; i < FIT_SAMPLES; i++) J[i * 4 + j] = (res[i] - rm[i]) / h;
            } else {
                for (i = 0; i < FIT_SAMPLES; i++) J[i * 4 + j] = 0.0;
            }
        }
        param_cost(w, p, t, theta, target, res);
        for (j = 0; j < n; j++) {
            g[j] = 0.0;
            for (k = 0; k < n; k++) A[j * n + k] = 0.0;
        }
        for (i = 0; i < FIT_SAMPLES; i++)
            for (j = 0; j < n; j++) {
                g[j] += J[i * 4 + j] * res[i];
                for (k = 0; k < n; k++) A[j * n + k] += J[i * 4 + j] * J[i * 4 + k];
            }
        for (;;) {
            memcpy(A2, A, sizeof A);
            for (j = 0; j < n; j++) {
                A2[j * n + j] += lambda * (A[j * n + j] > 0.0 ? A[j * n + j] : 1.0);
                d[j] = -g[j];
            }
            if (eigcal_chol_solve(n, A2, d) == EIGCAL_OK) {
                for (j = 0; j < n; j++) q[j] = p[j] + d[j];
                c2 = param_cost(w, q, t, theta, target, rp);
                if (c2 < cost) {
                    double rel = (cost - c2) / (cost > 0.0 ? cost : 1.0);
                    memcpy(p, q, (size_t)n * sizeof *p);
                    memcpy(res, rp, FIT_SAMPLES * sizeof *res);
                    cost = c2;
                    lambda = lambda / 3.0 > 1e-12 ? lambda / 3.0 : 1e-12;
                    if (rel < 1e-14) it = LM_ITERS;
                    break;
                }
            }
            lambda *= 4.0;
            if (lambda > 1e12) break;
        }
    }
    set_p(w, p, t->slope);
    return cost;
}

static int fit_param(const struct ew_truth *t, struct eigcal_wide_fit *w, char *err,
                     size_t errlen)
{
    static const double starts[3][4][4] = {
        /* omnidir: fx/slope, xi, k1, k2 (fx = slope (1 + xi) on the axis) */
        { { 2.0, 1.0, 0, 0 }, { 1.5, 0.5, 0, 0 }, { 3.0, 2.0, 0, 0 }, { 5.0, 4.0, 0, 0 } },
        /* ds: fx/slope, xi, alpha */
        { { 1.0, 0.0, 0.5 }, { 0.8, -0.2, 0.6 }, { 1.5, 0.5, 0.55 }, { 1.2, 0.2, 0.4 } },
        /* eucm: fx/slope, alpha, beta */
        { { 1.0, 0.5, 1.0 }, { 1.0, 0.6, 1.1 }, { 1.0, 0.4, 0.9 }, { 1.0, 0.7, 1.5 } },
    };
    struct lm_work *wk = malloc(sizeof *wk);
    double best = HUGE_VAL, bp[4] = { 0 }, p[4];
    int i, s, n = np_of(w->kind), row = w->kind;
    struct eigcal_wide_fit trial;

    if (!wk) {
        snprintf(err, errlen, "out of memory");
        return -ENOMEM;
    }
    for (i = 0; i < FIT_SAMPLES; i++) {
        wk->theta[i] = t->top * (i + 1) / FIT_SAMPLES;
        if (ew_truth_radius(t, wk->theta[i], &wk->target[i]) != EIGCAL_OK) {
            snprintf(err, errlen, "eigcal's model has no radius at theta %.2f deg",
                     wk->theta[i] / EW_DEG);
            free(wk);
            return -EINVAL;
        }
    }
    for (s = 0; s < 4; s++) {
        double c;
        trial = *w;
        memcpy(p, starts[row][s], (size_t)n * sizeof *p);
        c = lm_fit(&trial, p, t, wk);
        if (c < best) {
            best = c;
            memcpy(bp, p, sizeof bp);
        }
    }
    free(wk);
    if (!isfinite(best)) {
        snprintf(err, errlen, "the %s fit found no parameters valid over theta 0-%.1f deg",
                 eigcal_wide_kind_name(w->kind), t->top / EW_DEG);
        return -EINVAL;
    }
    set_p(w, bp, t->slope);
    /* the model's own end: where its test rejects the ray or r stops increasing */
    {
        double prev = 0.0, th;
        w->theta_model_deg = 180.0;
        for (i = 1; i * EIGCAL_WIDE_STEP_DEG <= 180.0; i++) {
            double r;
            th = i * EIGCAL_WIDE_STEP_DEG;
            if (param_radius(w, th * EW_DEG, &r) != EIGCAL_OK || !(r > prev)) {
                w->theta_model_deg = (i - 1) * EIGCAL_WIDE_STEP_DEG;
                break;
            }
            prev = r;
        }
    }
    return 0;
}

/* ---- projection and measurement --------------------------------------------------------- */

/* The projection with core status codes, as the model routines it calls give them. */
static int wide_project(const struct eigcal_wide_fit *w, const double X[3], double *x,
                        double *y)
{
    double rho, theta, r;
    int rc;
    if (!w || !X || !x || !y) return EIGCAL_EINVAL;
    if (w->kind == EIGCAL_WIDE_OCAM) return ew_project_ocam(w, X, x, y);
    if (w->kind == EIGCAL_WIDE_MRCAL) return ew_project_mrcal(w, X, x, y);
    rho = hypot(X[0], X[1]);
    theta = atan2(rho, X[2]);
    if (!(rho > 0.0)) {
        if (!(X[2] > 0.0)) return EIGCAL_EDOMAIN;
        *x = w->cx;
        *y = w->cy;
        return EIGCAL_OK;
    }
    rc = param_radius(w, theta, &r);
    if (rc != EIGCAL_OK) return rc;
    *x = w->cx + r * X[0] / rho;
    *y = w->cy + r * X[1] / rho;
    return EIGCAL_OK;
}

int eigcal_wide_project(const struct eigcal_wide_fit *w, const double X[3], double *x,
                        double *y)
{
    return eigcal_host_errno(wide_project(w, X, x, y));
}

static void measure(const struct ew_truth *t, struct eigcal_wide_fit *w)
{
    double edges[EIGCAL_WIDE_MAX_BANDS + 1], top = w->theta_top_deg, sum2 = 0.0;
    double sum2b[EIGCAL_WIDE_MAX_BANDS];
    int nb = 0, i, j, b, n, count = 0;

    edges[nb] = 0.0;
    if (top > 60.0) edges[++nb] = 60.0;
    if (top > 90.0) edges[++nb] = 90.0;
    for (;;) {
        double e = edges[nb] < 90.0 ? 90.0 : edges[nb] + 10.0;
        if (e >= top - 1e-9 || nb >= EIGCAL_WIDE_MAX_BANDS - 1) break;
        edges[++nb] = e;
    }
    edges[++nb] = top;
    w->nbands = nb;
    for (b = 0; b < nb; b++) {
        w->band[b].lo_deg = edges[b];
        w->band[b].hi_deg = edges[b + 1];
        w->band[b].max_px = 0.0;
        w->band[b].rms_px = 0.0;
        w->band[b].count = 0;
        sum2b[b] = 0.0;
    }
    w->max_px = 0.0;
    w->theta_accurate_deg = -1.0;
    n = (int)ceil(top / EIGCAL_WIDE_STEP_DEG);
    b = 0;
    for (i = 0; i <= n; i++) {
        double th = i == n ? top : i * EIGCAL_WIDE_STEP_DEG, st, ct, emax = 0.0;
        int ok = 1;
        while (b < nb - 1 && th > edges[b + 1]) b++;
        st = sin(th * EW_DEG);
        ct = cos(th * EW_DEG);
        for (j = 0; j < (i == 0 ? 1 : EIGCAL_WIDE_AZIMUTHS); j++) {
            double phi = 2.0 * EW_PI * j / EIGCAL_WIDE_AZIMUTHS;
            double X[3], xe, ye, xm, ym, e;
            X[0] = st * cos(phi);
            X[1] = st * sin(phi);
            X[2] = ct;
            if (eigcal_model_project_bounded(t->m, X, t->r_lim, &xe, &ye) != EIGCAL_OK) continue;
            if (eigcal_wide_project(w, X, &xm, &ym) != 0) {
                ok = 0;
                continue;
            }
            e = hypot(xm - xe, ym - ye);
            if (!isfinite(e)) {
                ok = 0;
                continue;
            }
            if (e > emax) emax = e;
            if (e > w->band[b].max_px) w->band[b].max_px = e;
            sum2b[b] += e * e;
            w->band[b].count++;
            if (th <= w->theta_valid_deg + 1e-9) {
                if (e > w->max_px) w->max_px = e;
                sum2 += e * e;
                count++;
            }
        }
        if (w->theta_accurate_deg < 0.0 && (!ok || !(emax < 0.1) || th > w->theta_valid_deg))
            w->theta_accurate_deg = i == 0 ? 0.0 : (i - 1) * EIGCAL_WIDE_STEP_DEG;
    }
    if (w->theta_accurate_deg < 0.0) w->theta_accurate_deg = top;
    for (b = 0; b < nb; b++)
        if (w->band[b].count > 0) w->band[b].rms_px = sqrt(sum2b[b] / w->band[b].count);
    w->rms_px = count > 0 ? sqrt(sum2 / count) : 0.0;
}

int eigcal_export_fit_wide(const struct eigcal_calib *c, int kind, struct eigcal_wide_fit *w,
                           char *err, size_t errlen)
{
    struct ew_truth t;
    double theta_lim, r1, covered;
    int rc;

    if (!c || !w || !eigcal_wide_kind_name(kind)) {
        snprintf(err, errlen, "bad arguments");
        return -EINVAL;
    }
    memset(w, 0, sizeof *w);
    rc = eigcal_export_check_model(c, err, errlen);
    if (rc != 0) return rc;
    rc = eigcal_model_limits(&c->model, &theta_lim, &t.r_lim);
    if (rc != EIGCAL_OK) {
        snprintf(err, errlen, "the model has no valid branch (%s)", eigcal_strerror(rc));
        return eigcal_host_errno(rc);
    }
    t.m = &c->model;
    t.top = theta_lim;
    covered = eigcal_export_covered(c);
    w->top_from_coverage = 0;
    if (covered > 0.0 && covered < t.top) {
        t.top = covered;
        w->top_from_coverage = 1;
    }
    if (t.top > THETA_CAP_DEG * EW_DEG) t.top = THETA_CAP_DEG * EW_DEG;
    if (!(t.top >= 1.0 * EW_DEG)) {
        snprintf(err, errlen, "the usable field ends at theta %.2f deg: nothing to fit",
                 t.top / EW_DEG);
        return -EINVAL;
    }
    if (ew_truth_radius(&t, 1e-4, &r1) != EIGCAL_OK || !(r1 > 0.0)) {
        snprintf(err, errlen, "eigcal's model has no radius near the axis");
        return -EINVAL;
    }
    t.slope = r1 / 1e-4;
    w->kind = kind;
    w->width = c->width;
    w->height = c->height;
    w->cx = c->model.u0;
    w->cy = c->model.v0;
    w->theta_top_deg = t.top / EW_DEG;
    if (kind == EIGCAL_WIDE_OCAM) rc = ew_fit_ocam(&t, w, err, errlen);
    else if (kind == EIGCAL_WIDE_MRCAL) rc = ew_fit_mrcal(&t, w, err, errlen);
    else rc = fit_param(&t, w, err, errlen);
    if (rc != 0) return rc;
    w->theta_valid_deg = w->theta_model_deg < w->theta_top_deg ? w->theta_model_deg
                                                               : w->theta_top_deg;
    measure(&t, w);
    if (!isfinite(w->max_px) || !isfinite(w->fx)) {
        snprintf(err, errlen, "the %s fit gave non-finite values", eigcal_wide_kind_name(kind));
        return -EINVAL;
    }
    return 0;
}

/* ---- report ---------------------------------------------------------------------------- */

static const char *long_name(int kind)
{
    static const char *const name[] = {
        "OpenCV omnidir (Mei unified model)",        /* EIGCAL_WIDE_OMNIDIR */
        "double sphere (Usenko et al. 2018)",        /* EIGCAL_WIDE_DS */
        "extended unified (Khomutenko et al. 2016)", /* EIGCAL_WIDE_EUCM */
        "OCamCalib (Scaramuzza)",                    /* EIGCAL_WIDE_OCAM */
    };
    return kind >= 0 && kind < EIGCAL_WIDE_MRCAL ? name[kind] : "mrcal splined stereographic";
}

void eigcal_wide_report(FILE *out, const struct eigcal_wide_fit *w, const char *prefix)
{
    const char *p = prefix ? prefix : "";
    int b, j;
    fprintf(out, "%s%s fitted to eigcal's model over theta 0-%.2f deg (%s), all azimuths; "
            "principal point (%.6f, %.6f) kept\n", p, long_name(w->kind), w->theta_top_deg,
            w->top_from_coverage ? "the calibration's covered field" : "the lens's valid branch",
            w->cx, w->cy);
    switch (w->kind) {
    case EIGCAL_WIDE_OMNIDIR:
        fprintf(out, "%s  fx = fy = %.9g px, xi = %.9g, k1 = %.9g, k2 = %.9g, p1 = p2 = 0\n", p,
                w->fx, w->xi, w->k1, w->k2);
        break;
    case EIGCAL_WIDE_DS:
        fprintf(out, "%s  fx = fy = %.9g px, xi = %.9g, alpha = %.9g\n", p, w->fx, w->xi,
                w->alpha);
        break;
    case EIGCAL_WIDE_EUCM:
        fprintf(out, "%s  fx = fy = %.9g px, alpha = %.9g, beta = %.9g\n", p, w->fx, w->alpha,
                w->beta);
        break;
    case EIGCAL_WIDE_OCAM:
        fprintf(out, "%s  ss: %d coefficients (ss1 = 0), invpol: %d coefficients; cam2world "
                "(ss) max error %.4g px\n", p, w->n_ss, w->n_inv, w->ocam_ss_max_px);
        break;
    default:
        fprintf(out, "%s  fx = fy = %.9g px, %d x %d knots over fov_x %d deg\n", p, w->fx, w->nx,
                w->ny, w->fov_x_deg);
        break;
    }
    fprintf(out, "%s  error against eigcal's projection (every %.2f deg, %d azimuths):\n", p,
            EIGCAL_WIDE_STEP_DEG, EIGCAL_WIDE_AZIMUTHS);
    for (b = 0; b < w->nbands; b++) {
        const struct eigcal_wide_band *bd = &w->band[b];
        if (bd->lo_deg >= w->theta_valid_deg - 1e-9)
            fprintf(out, "%s    band %g-%g deg: NOT VALID (the model stops at %.2f deg)\n", p,
                    bd->lo_deg, bd->hi_deg, w->theta_valid_deg);
        else
            fprintf(out, "%s    band %g-%g deg: max %.4g px, RMS %.4g px\n", p,
                    bd->lo_deg, bd->hi_deg, bd->max_px, bd->rms_px);
    }
    fprintf(out, "%s  overall 0-%.2f deg: max %.4g px, RMS %.4g px\n", p, w->theta_valid_deg,
            w->max_px, w->rms_px);
    fprintf(out, "%s  valid_theta_max_deg: %.2f (invalid beyond: ", p, w->theta_valid_deg);
    if (w->theta_model_deg < w->theta_top_deg)
        fprintf(out, "the %s model itself stops there)\n", eigcal_wide_kind_name(w->kind));
    else
        fprintf(out, "%s; the %s model would reach %.2f deg)\n",
                w->top_from_coverage ? "the calibration data end there"
                                     : "eigcal's model ends there",
                eigcal_wide_kind_name(w->kind), w->theta_model_deg);
    j = 0;
    for (b = 0; b < w->nbands; b++)
        if (w->band[b].lo_deg < w->theta_valid_deg && w->band[b].max_px >= 0.1) j = 1;
    fprintf(out, "%s  accurate_theta_max_deg: %.2f (the error stays below 0.1 px up to there)\n",
            p, w->theta_accurate_deg);
    if (j)
        fprintf(out, "%s  warning: the %s model cannot follow this lens within 0.1 px over the "
                "whole field: below 0.1 px only up to theta %.2f deg\n", p,
                eigcal_wide_kind_name(w->kind), w->theta_accurate_deg);
}

/* ---- writers ----------------------------------------------------------------------------- */

static void put_cvmat(FILE *f, const char *key, int rows, int cols, const double *v)
{
    fprintf(f, "%s: !!opencv-matrix\n   rows: %d\n   cols: %d\n   dt: d\n   data: ", key, rows,
            cols);
    ex_put_list(f, v, rows * cols, "[ ", " ]\n");
}

static void write_omnidir(FILE *f, const struct eigcal_wide_fit *w)
{
    double K[9] = { 0 }, D[4], xi[1];
    K[0] = w->fx; K[2] = w->cx; K[4] = w->fx; K[5] = w->cy; K[8] = 1.0;
    D[0] = w->k1; D[1] = w->k2; D[2] = 0.0; D[3] = 0.0;
    xi[0] = w->xi;
    fputs("%YAML:1.0\n---\n", f);
    fputs("# OpenCV omnidir (Mei unified) camera from an eigcal calibration, as\n"
          "# cv::omnidir::calibrate's sample writes it:\n"
          "#   fs = cv2.FileStorage(\"cam.yaml\", cv2.FILE_STORAGE_READ)\n"
          "#   K = fs.getNode(\"camera_matrix\").mat(); D = fs.getNode(\"distortion_coefficients\").mat()\n"
          "#   xi = fs.getNode(\"xi\").mat()    (D = k1 k2 p1 p2)\n"
          "#   cv2.omnidir.projectPoints(X, rvec, tvec, K, float(xi[0, 0]), D)\n", f);
    eigcal_wide_report(f, w, "# ");
    fprintf(f, "image_width: %d\nimage_height: %d\n", w->width, w->height);
    put_cvmat(f, "camera_matrix", 3, 3, K);
    put_cvmat(f, "distortion_coefficients", 1, 4, D);
    put_cvmat(f, "xi", 1, 1, xi);
    ex_put_labeled(f, "valid_theta_max_deg: ", w->theta_valid_deg);
    ex_put_labeled(f, "\nfit_max_error_px: ", w->max_px);
    ex_put_labeled(f, "\nfit_rms_error_px: ", w->rms_px);
    ex_put_labeled(f, "\naccurate_theta_max_deg: ", w->theta_accurate_deg);
    fputs("\n", f);
}

/* The model's own two parameters, in the order Kalibr and Basalt list them: xi, alpha
 * (double sphere) or alpha, beta (extended unified). */
static void ds_eucm_params(const struct eigcal_wide_fit *w, const char *name[2], double v[2])
{
    int ds = w->kind == EIGCAL_WIDE_DS;
    name[0] = ds ? "xi" : "alpha";
    name[1] = ds ? "alpha" : "beta";
    v[0] = ds ? w->xi : w->alpha;
    v[1] = ds ? w->alpha : w->beta;
}

static void write_kalibr(FILE *f, const struct eigcal_wide_fit *w)
{
    const char *name[2];
    double v[6];
    ds_eucm_params(w, name, v);
    v[2] = w->fx; v[3] = w->fx; v[4] = w->cx; v[5] = w->cy;
    fprintf(f, "# Kalibr camchain (camera_model %s, intrinsics [%s, %s, fu, fv, pu, pv]) from an "
            "eigcal\n# calibration; extrinsics are not part of it.\n",
            eigcal_wide_kind_name(w->kind), name[0], name[1]);
    eigcal_wide_report(f, w, "# ");
    fprintf(f, "cam0:\n  camera_model: %s\n  intrinsics: ", eigcal_wide_kind_name(w->kind));
    ex_put_list(f, v, 6, "[", "]\n");
    fprintf(f, "  distortion_model: none\n  distortion_coeffs: []\n  resolution: [%d, %d]\n"
            "  rostopic: /cam0/image_raw\n", w->width, w->height);
}

/* n JSON members "key": number, each after sep (the first after first). */
static void put_members(FILE *f, const char *first, const char *sep, const char *const *key,
                        const double *v, int n)
{
    int i;
    for (i = 0; i < n; i++) {
        fprintf(f, "%s\"%s\": ", i ? sep : first, key[i]);
        ex_put_num(f, v[i]);
    }
}

static void write_basalt(FILE *f, const struct eigcal_wide_fit *w)
{
    static const char *const fit_key[5] = { "theta_top_deg", "valid_theta_max_deg",
                                            "accurate_theta_max_deg", "max_px", "rms_px" };
    const char *key[6] = { "fx", "fy", "cx", "cy", NULL, NULL };
    double v[6], fv[5];
    int b, first = 1;
    ds_eucm_params(w, key + 4, v + 4);
    v[0] = w->fx; v[1] = w->fx; v[2] = w->cx; v[3] = w->cy;
    fv[0] = w->theta_top_deg; fv[1] = w->theta_valid_deg; fv[2] = w->theta_accurate_deg;
    fv[3] = w->max_px; fv[4] = w->rms_px;
    fputs("{\n  \"value0\": {\n    \"T_imu_cam\": [\n      {\"px\": 0.0, \"py\": 0.0, \"pz\": 0.0, "
          "\"qx\": 0.0, \"qy\": 0.0, \"qz\": 0.0, \"qw\": 1.0}\n    ],\n", f);
    fprintf(f, "    \"intrinsics\": [\n      {\n        \"camera_type\": \"%s\",\n"
            "        \"intrinsics\": {", eigcal_wide_kind_name(w->kind));
    put_members(f, "\n          ", ",\n          ", key, v, 6);
    fprintf(f, "\n        }\n      }\n    ],\n    \"resolution\": [[%d, %d]],\n", w->width,
            w->height);
    fputs("    \"vignette\": [],\n"
          "    \"calib_accel_bias\": [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],\n"
          "    \"calib_gyro_bias\": [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],\n"
          "    \"imu_update_rate\": 200.0,\n"
          "    \"accel_noise_std\": [0.0, 0.0, 0.0],\n"
          "    \"gyro_noise_std\": [0.0, 0.0, 0.0],\n"
          "    \"accel_bias_std\": [0.0, 0.0, 0.0],\n"
          "    \"gyro_bias_std\": [0.0, 0.0, 0.0],\n"
          "    \"cam_time_offset_ns\": 0\n  },\n", f);
    /* after value0: cereal reads the archive's first member and leaves this one alone */
    fprintf(f, "  \"eigcal_fit\": {\n    \"note\": \"%s fitted to eigcal's model; T_imu_cam and "
            "the IMU values are placeholders\"", long_name(w->kind));
    put_members(f, ",\n    ", ",\n    ", fit_key, fv, 5);
    fputs(",\n    \"bands\": [", f);
    for (b = 0; b < w->nbands; b++) {
        const struct eigcal_wide_band *bd = &w->band[b];
        fprintf(f, "%s\n      {\"lo_deg\": ", first ? "" : ",");
        first = 0;
        ex_put_num(f, bd->lo_deg);
        ex_put_labeled(f, ", \"hi_deg\": ", bd->hi_deg);
        if (bd->lo_deg >= w->theta_valid_deg - 1e-9) {
            fputs(", \"valid\": false}", f);
            continue;
        }
        ex_put_labeled(f, ", \"valid\": true, \"max_px\": ", bd->max_px);
        ex_put_labeled(f, ", \"rms_px\": ", bd->rms_px);
        fputs("}", f);
    }
    fputs("\n    ]\n  }\n}\n", f);
}

static void write_ocam(FILE *f, const struct eigcal_wide_fit *w)
{
    int i;
    /* the layout get_ocam_model reads: a header line, a blank line, the values, a blank
     * line, for each of the five sections; the report follows after the last section. */
    fputs("#polynomial coefficients for the DIRECT mapping function (ocam_model.ss in MATLAB). "
          "These are used by cam2world\n\n", f);
    fprintf(f, "%d", w->n_ss);
    for (i = 0; i < w->n_ss; i++) fprintf(f, " %.17g", w->ss[i]);
    fputs(" \n\n#polynomial coefficients for the inverse mapping function (ocam_model.invpol "
          "in MATLAB). These are used by world2cam\n\n", f);
    fprintf(f, "%d", w->n_inv);
    for (i = 0; i < w->n_inv; i++) fprintf(f, " %.17g", w->inv[i]);
    fputs(" \n\n#center: \"row\" and \"column\", starting from 0 (C convention)\n\n", f);
    fprintf(f, "%.17g %.17g\n\n", w->cy, w->cx);
    fputs("#affine parameters \"c\", \"d\", \"e\"\n\n1.0 0.0 0.0\n\n", f);
    fprintf(f, "#image size: \"height\" and \"width\"\n\n%d %d\n\n", w->height, w->width);
    fputs("# Written by eigcal-export from an eigcal calibration (centre = eigcal's (v0, u0),\n"
          "# rows first, 0-based pixel centres as in OpenCV).\n", f);
    eigcal_wide_report(f, w, "# ");
}

static void write_mrcal(FILE *f, const struct eigcal_wide_fit *w)
{
    double core[4];
    int i, n = 2 * w->nx * w->ny;
    core[0] = w->fx; core[1] = w->fx; core[2] = w->cx; core[3] = w->cy;
    fputs("# mrcal camera model from an eigcal calibration: mrcal.cameramodel('cam.cameramodel')\n", f);
    eigcal_wide_report(f, w, "# ");
    fprintf(f, "{\n    'lensmodel':  'LENSMODEL_SPLINED_STEREOGRAPHIC_order=3_Nx=%d_Ny=%d_"
            "fov_x_deg=%d',\n", w->nx, w->ny, w->fov_x_deg);
    fputs("    # intrinsics are fx,fy,cx,cy, then the control points (x, y per knot, rows of y)\n"
          "    'intrinsics': [ ", f);
    ex_put_list(f, core, 4, "", "");
    for (i = 0; i < n; i++) {
        fputs(i % 8 == 0 ? ",\n        " : ", ", f);
        ex_put_num(f, w->ctrl[i]);
    }
    fputs(" ],\n", f);
    fputs("    # extrinsics are rt_fromref: the camera is the reference\n"
          "    'extrinsics': [ 0.0, 0.0, 0.0, 0.0, 0.0, 0.0 ],\n", f);
    fprintf(f, "    'imagersize': [ %d, %d ],\n", w->width, w->height);
    /* mrcal's own way to say where a model holds: the contour of theta = theta_valid,
     * clamped to the imager (a closed polygon, first point repeated) */
    fprintf(f, "    # where the export is valid: theta <= %.2f deg, within the imager\n"
            "    'valid_intrinsics_region': [", w->theta_valid_deg);
    for (i = 0; i <= 360; i++) {
        double phi = 2.0 * EW_PI * (i % 360) / 360.0, X[3], q[2];
        X[0] = sin(w->theta_valid_deg * EW_DEG) * cos(phi);
        X[1] = sin(w->theta_valid_deg * EW_DEG) * sin(phi);
        X[2] = cos(w->theta_valid_deg * EW_DEG);
        if (ew_project_mrcal(w, X, &q[0], &q[1]) != EIGCAL_OK) {
            q[0] = w->cx;
            q[1] = w->cy;
        }
        if (q[0] < 0.0) q[0] = 0.0;
        if (q[0] > w->width - 1.0) q[0] = w->width - 1.0;
        if (q[1] < 0.0) q[1] = 0.0;
        if (q[1] > w->height - 1.0) q[1] = w->height - 1.0;
        fputs(i % 4 == 0 ? "\n        " : " ", f);
        ex_put_list(f, q, 2, "[ ", " ],");
    }
    fputs(" ],\n}\n", f);
}

/* A fit and the file format it is written in (its kind checked by the caller). */
struct wide_text {
    const struct eigcal_wide_fit *w;
    int format;
};

static void write_format(FILE *f, const void *arg)
{
    const struct wide_text *a = arg;
    const struct eigcal_wide_fit *w = a->w;
    switch (a->format) {
    case EIGCAL_EXPORT_OMNIDIR: write_omnidir(f, w); break;
    case EIGCAL_EXPORT_DS_KALIBR:
    case EIGCAL_EXPORT_EUCM_KALIBR: write_kalibr(f, w); break;
    case EIGCAL_EXPORT_DS_BASALT:
    case EIGCAL_EXPORT_EUCM_BASALT: write_basalt(f, w); break;
    case EIGCAL_EXPORT_OCAMCALIB: write_ocam(f, w); break;
    default: write_mrcal(f, w); break;
    }
}

int eigcal_export_wide_format(const struct eigcal_calib *c, const struct eigcal_wide_fit *w,
                              int format, char **text, char *err, size_t errlen)
{
    struct wide_text a;

    if (text) *text = NULL;
    if (!c || !w || !text) {
        snprintf(err, errlen, "missing argument");
        return -EINVAL;
    }
    if (eigcal_export_format_kind(format) != w->kind) {
        snprintf(err, errlen, "format %d does not take a %s fit", format,
                 eigcal_wide_kind_name(w->kind) ? eigcal_wide_kind_name(w->kind) : "?");
        return -EINVAL;
    }
    if (!(w->fx > 0.0) || !isfinite(w->fx) || !isfinite(w->max_px)) {
        snprintf(err, errlen, "the fit is not valid (fx %g)", w->fx);
        return -EINVAL;
    }
    a.w = w;
    a.format = format;
    return ex_text(write_format, &a, text, err, errlen);
}

int eigcal_export_wide_write(const char *path, const struct eigcal_calib *c,
                             const struct eigcal_wide_fit *w, int format, char *err,
                             size_t errlen)
{
    char *text = NULL;
    int rc = eigcal_export_wide_format(c, w, format, &text, err, errlen);

    return ex_write_text(path, rc, text, err, errlen);
}
