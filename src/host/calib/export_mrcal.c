/*
 * mrcal export: LENSMODEL_SPLINED_STEREOGRAPHIC_order=3 (see host/calib/export_wide.h).
 *
 * mrcal projects a ray p to u = 2 (x, y) / (|p| + z) (the stereographic projection), looks up
 * a correction delta(u) on two cubic B-spline surfaces with knots evenly spaced in u, and
 * returns q = (u + delta(u)) f + c. The knot spacing comes from fov_x_deg: the x range
 * |u_x| <= 2 tan(fov_x / 4) spans Nx - 3 segments; a point beyond the grid uses the edge
 * segment's polynomial (mrcal clamps the segment index), which is no longer meaningful, so
 * the model is valid for theta <= fov_x / 2 (with Ny = Nx the y range is the same).
 *
 * With f = fy = eigcal's focal length on the axis and c = (u0, v0), delta(u) = (q - c) / f
 * - u is known at every u, and delta is linear in the control points: a linear least
 * squares problem. The x and y surfaces share one design matrix (the grid weights of a
 * point), so one factorisation serves both. Samples lie on a regular u grid three per knot
 * interval inside the field's disc, plus a dense ring on its edge; a tiny ridge term pins
 * control points no sample reaches (outside the disc) at zero, i.e. at the pure
 * stereographic projection. The B-spline basis is well conditioned, so normal equations
 * (one band Cholesky of at most 1600 unknowns) lose nothing measurable here.
 */
#include "host/calib/export_wide_priv.h"

#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#define RING 1440    /* samples on the edge of the field */
#define PER_KNOT 3   /* grid samples per knot interval and axis */
#define N_MIN 8
#define N_MAX 40
#define N_STEP 4

static double segments_per_u(int nx, int fov_x_deg)
{
    double u_edge = 2.0 * tan(fov_x_deg / 2.0 * EW_DEG / 2.0);
    return (nx - 1 - 2) / (2.0 * u_edge);
}

/* The cubic B-spline weights of a segment at x in [0, 1] (mrcal's get_sample_coeffs). */
static void bweights(double x, double wgt[4])
{
    double x2 = x * x, x3 = x2 * x;
    wgt[0] = (-x3 + 3.0 * x2 - 3.0 * x + 1.0) / 6.0;
    wgt[1] = (1.5 * x3 - 3.0 * x2 + 2.0) / 3.0;
    wgt[2] = (-3.0 * x3 + 3.0 * x2 + 3.0 * x + 1.0) / 6.0;
    wgt[3] = x3 / 6.0;
}

/* The first knot (ix0 - 1, iy0 - 1) and the 4 x 4 weights of point u, as mrcal does it. */
static void locate(int nx, int ny, double spu, double ux, double uy, int *kx, int *ky,
                   double wx[4], double wy[4])
{
    double fx = ux * spu + (nx - 1) / 2.0, fy = uy * spu + (ny - 1) / 2.0;
    int ix0 = (int)fx, iy0 = (int)fy;
    if (ix0 < 1) ix0 = 1;
    else if (ix0 > nx - 3) ix0 = nx - 3;
    if (iy0 < 1) iy0 = 1;
    else if (iy0 > ny - 3) iy0 = ny - 3;
    bweights(fx - ix0, wx);
    bweights(fy - iy0, wy);
    *kx = ix0 - 1;
    *ky = iy0 - 1;
}

int ew_project_mrcal(const struct eigcal_wide_fit *w, const double X[3], double *x, double *y)
{
    double mag = sqrt(X[0] * X[0] + X[1] * X[1] + X[2] * X[2]), s, ux, uy, wx[4], wy[4];
    double d[2] = { 0.0, 0.0 }, spu = segments_per_u(w->nx, w->fov_x_deg);
    int kx, ky, i, j, k;
    if (!(mag + X[2] > 0.0)) return EIGCAL_EDOMAIN;
    s = 2.0 / (mag + X[2]);
    ux = X[0] * s;
    uy = X[1] * s;
    locate(w->nx, w->ny, spu, ux, uy, &kx, &ky, wx, wy);
    for (j = 0; j < 4; j++)
        for (i = 0; i < 4; i++)
            for (k = 0; k < 2; k++)
                d[k] += wy[j] * wx[i] * w->ctrl[2 * ((ky + j) * w->nx + kx + i) + k];
    *x = (ux + d[0]) * w->fx + w->cx;
    *y = (uy + d[1]) * w->fx + w->cy;
    return isfinite(*x) && isfinite(*y) ? EIGCAL_OK : EIGCAL_ENONFINITE;
}

/* In-place Cholesky of the n x n SPD band matrix A (lower triangle; entries more than bw
 * below the diagonal are zero, and so are those of the factor) and solve for two
 * right-hand sides b[2n] (x parts then y parts). A point touches 4 x 4 neighbouring knots,
 * so with the knots numbered row by row the band is 3 nx + 3 wide. */
static int chol2(int n, int bw, double *A, double *b)
{
    int i, j, k, r;
    for (j = 0; j < n; j++) {
        int k0 = j - bw > 0 ? j - bw : 0, i1 = j + bw < n - 1 ? j + bw : n - 1;
        double s = A[(size_t)j * n + j];
        for (k = k0; k < j; k++) s -= A[(size_t)j * n + k] * A[(size_t)j * n + k];
        if (!(s > 0.0)) return EIGCAL_ESINGULAR;
        s = sqrt(s);
        A[(size_t)j * n + j] = s;
        for (i = j + 1; i <= i1; i++) {
            int kk = i - bw > k0 ? i - bw : k0;
            double t = A[(size_t)i * n + j];
            for (k = kk; k < j; k++) t -= A[(size_t)i * n + k] * A[(size_t)j * n + k];
            A[(size_t)i * n + j] = t / s;
        }
    }
    for (r = 0; r < 2; r++) {
        double *v = b + (size_t)r * n;
        for (i = 0; i < n; i++) {
            double t = v[i];
            for (k = i - bw > 0 ? i - bw : 0; k < i; k++) t -= A[(size_t)i * n + k] * v[k];
            v[i] = t / A[(size_t)i * n + i];
        }
        for (i = n - 1; i >= 0; i--) {
            double t = v[i];
            int k1 = i + bw < n - 1 ? i + bw : n - 1;
            for (k = i + 1; k <= k1; k++) t -= A[(size_t)k * n + i] * v[k];
            v[i] = t / A[(size_t)i * n + i];
        }
    }
    return EIGCAL_OK;
}

/* One sample: add point u with target delta (dx, dy) to the normal equations. */
static void add_sample(int nx, int ny, double spu, int N, double *A, double *b, double ux,
                       double uy, double dx, double dy)
{
    double wx[4], wy[4], wv[16];
    int idx[16], kx, ky, i, j;
    locate(nx, ny, spu, ux, uy, &kx, &ky, wx, wy);
    for (j = 0; j < 4; j++)
        for (i = 0; i < 4; i++) {
            idx[j * 4 + i] = (ky + j) * nx + kx + i;
            wv[j * 4 + i] = wy[j] * wx[i];
        }
    for (i = 0; i < 16; i++) {
        for (j = 0; j < 16; j++) A[(size_t)idx[i] * N + idx[j]] += wv[i] * wv[j];
        b[idx[i]] += wv[i] * dx;
        b[N + idx[i]] += wv[i] * dy;
    }
}

/* delta(u) eigcal's model needs at u (stereographic coordinates). */
static int target(const struct ew_truth *t, double fx, double ux, double uy, double *dx,
                  double *dy)
{
    double un = hypot(ux, uy), th, r;
    if (!(un > 0.0)) {
        *dx = *dy = 0.0;
        return EIGCAL_OK;
    }
    th = 2.0 * atan(un / 2.0);
    if (ew_truth_radius(t, th, &r) != EIGCAL_OK) return EIGCAL_EDOMAIN;
    *dx = (r / fx - un) * ux / un;
    *dy = (r / fx - un) * uy / un;
    return EIGCAL_OK;
}

static int fit_grid(const struct ew_truth *t, struct eigcal_wide_fit *w, int nx, double *maxe)
{
    int N = nx * nx, i, j, k, ng;
    double *A = calloc((size_t)N * N + 2 * (size_t)N, sizeof *A), *b, spu, u_top, h, trace = 0;
    double *ctrl = w->ctrl;
    if (!A) return EIGCAL_ENOMEM;
    b = A + (size_t)N * N;
    w->nx = w->ny = nx;
    w->fov_x_deg = (int)ceil(2.0 * t->top / EW_DEG + 1.0);
    spu = segments_per_u(nx, w->fov_x_deg);
    u_top = 2.0 * tan(t->top / 2.0);
    h = 1.0 / spu / PER_KNOT;
    ng = (int)ceil(u_top / h);
    for (j = -ng; j <= ng; j++)
        for (i = -ng; i <= ng; i++) {
            double ux = i * h, uy = j * h, dx, dy;
            if (hypot(ux, uy) > u_top) continue;
            if (target(t, w->fx, ux, uy, &dx, &dy) != EIGCAL_OK) continue;
            add_sample(nx, nx, spu, N, A, b, ux, uy, dx, dy);
        }
    for (k = 0; k < RING; k++) {
        double phi = 2.0 * EW_PI * k / RING, ux = u_top * cos(phi), uy = u_top * sin(phi);
        double dx, dy;
        if (target(t, w->fx, ux, uy, &dx, &dy) != EIGCAL_OK) continue;
        add_sample(nx, nx, spu, N, A, b, ux, uy, dx, dy);
    }
    for (i = 0; i < N; i++) trace += A[(size_t)i * N + i];
    for (i = 0; i < N; i++) A[(size_t)i * N + i] += 1e-9 * trace / N;
    if (chol2(N, 3 * nx + 3, A, b) != EIGCAL_OK) {
        free(A);
        return EIGCAL_ESINGULAR;
    }
    for (i = 0; i < N; i++) {
        ctrl[2 * i] = b[i];
        ctrl[2 * i + 1] = b[N + i];
    }
    free(A);
    /* the largest error on a coarse theta x azimuth grid, to choose the knot count */
    *maxe = 0.0;
    for (i = 1; i <= 400; i++) {
        double th = t->top * i / 400.0, r;
        if (ew_truth_radius(t, th, &r) != EIGCAL_OK) continue;
        for (k = 0; k < 48; k++) {
            double phi = 2.0 * EW_PI * k / 48.0, X[3], x, y, e;
            X[0] = sin(th) * cos(phi);
            X[1] = sin(th) * sin(phi);
            X[2] = cos(th);
            if (ew_project_mrcal(w, X, &x, &y) != EIGCAL_OK) return EIGCAL_ENONFINITE;
            e = hypot(x - (w->cx + r * cos(phi)), y - (w->cy + r * sin(phi)));
            if (e > *maxe) *maxe = e;
        }
    }
    return EIGCAL_OK;
}

int ew_fit_mrcal(const struct ew_truth *t, struct eigcal_wide_fit *w, char *err, size_t errlen)
{
    double best = HUGE_VAL, e;
    int n, best_n = 0, rc;
    w->fx = t->slope;
    for (n = N_MIN; n <= N_MAX; n += N_STEP) {
        rc = fit_grid(t, w, n, &e);
        if (rc != EIGCAL_OK) continue;
        if (e < best) {
            best = e;
            best_n = n;
        }
        if (e < EIGCAL_WIDE_GOOD_PX) break;
    }
    if (best_n == 0) {
        snprintf(err, errlen, "the mrcal spline fit failed");
        return -EINVAL;
    }
    if (best_n != w->nx && fit_grid(t, w, best_n, &e) != EIGCAL_OK) {
        snprintf(err, errlen, "the mrcal spline fit failed");
        return -EINVAL;
    }
    w->theta_model_deg = w->fov_x_deg / 2.0;
    if (w->theta_model_deg > 180.0) w->theta_model_deg = 180.0;
    return 0;
}
