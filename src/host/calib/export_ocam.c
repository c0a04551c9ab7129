/*
 * OCamCalib export (Scaramuzza's omnidirectional model, see host/calib/export_wide.h).
 *
 * OCamCalib's camera frame has x' along the image rows (down), y' along the columns (right)
 * and z' = -z (towards the viewer), so the optical axis is -z'. A pixel at distance rho from
 * the centre sees the ray (x', y', ss(rho)) with ss(rho) = ss0 + ss2 rho^2 + ... (ss1 = 0 as
 * the toolbox fixes it), so ss(rho) = -rho / tan(theta). world2cam uses the inverse
 * polynomial rho = invpol(t) of the elevation t = atan(z' / |(x', y')|) = theta - pi/2.
 *
 * Both are linear in their coefficients. invpol is fitted in pixels directly. ss is fitted
 * with the weight that turns an error in ss into pixels: at fixed rho, d theta / d ss =
 * sin^2(theta) / rho, and one radian of theta is dr/dtheta pixels. The degree of each is
 * raised until the largest error over the samples is below EIGCAL_WIDE_GOOD_PX (the
 * toolbox's own fits use 4 and about 10-15 coefficients).
 */
#include "host/calib/export_wide_priv.h"

#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#define OCAM_SAMPLES 2000
#define OCAM_TS (EW_PI / 2.0) /* t scale: |t| <= pi/2 */

static double polyval(const double *c, int n, double x)
{
    double v = 0.0;
    int i;
    for (i = n - 1; i >= 0; i--) v = v * x + c[i];
    return v;
}

int ew_project_ocam(const struct eigcal_wide_fit *w, const double X[3], double *x, double *y)
{
    /* x' = X[1] (rows), y' = X[0] (columns), z' = -X[2]; c = 1, d = e = 0 */
    double norm = hypot(X[0], X[1]), t, rho;
    if (!(norm > 0.0)) {
        if (!(X[2] > 0.0)) return EIGCAL_EDOMAIN;
        *x = w->cx;
        *y = w->cy;
        return EIGCAL_OK;
    }
    t = atan(-X[2] / norm);
    rho = polyval(w->inv, w->n_inv, t);
    if (!isfinite(rho)) return EIGCAL_ENONFINITE;
    *y = X[1] / norm * rho + w->cy; /* row */
    *x = X[0] / norm * rho + w->cx; /* column */
    return EIGCAL_OK;
}

/* Keep the coefficients c[0..n-1] of a fit whose largest error maxe beats *best (into
 * out[], *n_out). Returns 1 when the fit is good enough to stop raising the degree. */
static int keep_best(double maxe, const double *c, int n, double *best, double *out, int *n_out)
{
    if (maxe < *best) {
        *best = maxe;
        *n_out = n;
        memcpy(out, c, (size_t)n * sizeof *c);
    }
    return maxe < EIGCAL_WIDE_GOOD_PX / 2.0;
}

int ew_fit_ocam(const struct ew_truth *t, struct eigcal_wide_fit *w, char *err, size_t errlen)
{
    double *th = malloc(sizeof(double) * 4 * (OCAM_SAMPLES + 1));
    double *rho, *F, *wt, rs, best_inv = HUGE_VAL, best_ss = HUGE_VAL;
    struct ew_ls *ls = malloc(sizeof *ls);
    int i, j, n, rc = -EINVAL;

    if (!th || !ls) {
        free(th);
        free(ls);
        snprintf(err, errlen, "out of memory");
        return -ENOMEM;
    }
    rho = th + OCAM_SAMPLES + 1;
    F = rho + OCAM_SAMPLES + 1;
    wt = F + OCAM_SAMPLES + 1;
    for (i = 0; i <= OCAM_SAMPLES; i++) {
        th[i] = t->top * i / OCAM_SAMPLES;
        if (ew_truth_radius(t, th[i], &rho[i]) != EIGCAL_OK) {
            snprintf(err, errlen, "eigcal's model has no radius at theta %.2f deg",
                     th[i] / EW_DEG);
            goto fail;
        }
    }
    for (i = 1; i <= OCAM_SAMPLES; i++) {
        double h = t->top / OCAM_SAMPLES, r2, r1, drdt;
        int ia = i < OCAM_SAMPLES ? i + 1 : i, ib = i - 1;
        r2 = rho[ia];
        r1 = rho[ib];
        drdt = (r2 - r1) / (h * (ia - ib));
        F[i] = -rho[i] * cos(th[i]) / sin(th[i]);
        wt[i] = sin(th[i]) * sin(th[i]) / rho[i] * drdt;
    }
    rs = rho[OCAM_SAMPLES];

    /* invpol(t), t = theta - pi/2 */
    for (n = 4; n <= EIGCAL_OCAM_MAX_POL; n++) {
        double d[EIGCAL_OCAM_MAX_POL], a[EIGCAL_OCAM_MAX_POL], maxe = 0.0;
        ew_ls_init(ls, n);
        for (i = 0; i <= OCAM_SAMPLES; i++) {
            double s = (th[i] - EW_PI / 2.0) / OCAM_TS, p = 1.0;
            for (j = 0; j < n; j++) {
                a[j] = p;
                p *= s;
            }
            ew_ls_add(ls, a, rho[i]);
        }
        if (ew_ls_solve(ls, d) != EIGCAL_OK) break;
        for (j = 0; j < n; j++) d[j] /= pow(OCAM_TS, j);
        for (i = 0; i <= OCAM_SAMPLES; i++) {
            double e = fabs(polyval(d, n, th[i] - EW_PI / 2.0) - rho[i]);
            if (e > maxe) maxe = e;
        }
        if (keep_best(maxe, d, n, &best_inv, w->inv, &w->n_inv)) break;
    }
    /* ss(rho) = ss0 + sum_{j>=2} ss_j rho^j, weighted into pixels */
    for (n = 3; n <= EIGCAL_OCAM_MAX_POL; n++) {
        double d[EIGCAL_OCAM_MAX_POL], a[EIGCAL_OCAM_MAX_POL], c[EIGCAL_OCAM_MAX_POL];
        double maxe = 0.0;
        ew_ls_init(ls, n - 1);
        for (i = 1; i <= OCAM_SAMPLES; i++) {
            double s = rho[i] / rs, p = s * s;
            a[0] = wt[i];
            for (j = 1; j < n - 1; j++) {
                a[j] = wt[i] * p;
                p *= s;
            }
            ew_ls_add(ls, a, wt[i] * F[i]);
        }
        if (ew_ls_solve(ls, d) != EIGCAL_OK) break;
        c[0] = d[0];
        c[1] = 0.0;
        for (j = 2; j < n; j++) c[j] = d[j - 1] / pow(rs, j);
        for (i = 1; i <= OCAM_SAMPLES; i++) {
            double e = wt[i] * fabs(polyval(c, n, rho[i]) - F[i]);
            if (e > maxe) maxe = e;
        }
        if (keep_best(maxe, c, n, &best_ss, w->ss, &w->n_ss)) break;
    }
    if (!isfinite(best_inv) || !isfinite(best_ss) || w->n_inv == 0 || w->n_ss == 0) {
        snprintf(err, errlen, "the OCamCalib polynomial fits failed");
        goto fail;
    }
    w->ocam_ss_max_px = best_ss;
    w->fx = -w->ss[0]; /* the focal length on the axis, for the report's sanity checks */
    /* valid over the fitted field, while world2cam's rho(t) keeps increasing */
    w->theta_model_deg = t->top / EW_DEG;
    {
        double prev = -1.0;
        for (i = 0; i * EIGCAL_WIDE_STEP_DEG <= t->top / EW_DEG; i++) {
            double r = polyval(w->inv, w->n_inv, i * EIGCAL_WIDE_STEP_DEG * EW_DEG - EW_PI / 2.0);
            if (!(r > prev)) {
                w->theta_model_deg = (i - 1) * EIGCAL_WIDE_STEP_DEG;
                break;
            }
            prev = r;
        }
    }
    rc = 0;
fail:
    free(th);
    free(ls);
    return rc;
}
