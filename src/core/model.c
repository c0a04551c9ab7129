/*
 * The lens model of eigcal/model.h: eq. (2) of Kanatani (2013) over a base projection.
 *
 * Write P(rho) = rho + a1 rho^3 + ... + aK rho^(2K+1), rho = r / f0, and s = f0 P(rho) / f,
 * so that (2) reads h(theta) = s and theta = h^-1(s) (eq. 3 for the stereographic h).
 * Every derivative of theta follows from d theta = ds / h'(theta):
 *   ds/dr   = P'(rho) / f              P'(rho) = 1 + sum (2k+1) a_k rho^(2k)   (eq. 8 corrected)
 *   ds/df   = -s / f                   (eq. 9: -sin(theta)/f for the stereographic h)
 *   ds/da_k = f0 rho^(2k+1) / f        (eq. 11)
 * and d r / d u0 = -(x - u0) / r, d r / d v0 = -(y - v0) / r (eq. 5).
 */
#include <math.h>
#include <stddef.h>
#include "eigcal/model.h"
#include "core/model_internal.h"


static const char *const proj_names[EIGCAL_PROJ_COUNT] = {
    "stereographic", "equidistant", "equisolid", "orthographic", "perspective"};

const char *eigcal_projection_name(int projection)
{
    if (projection < 0 || projection >= EIGCAL_PROJ_COUNT) return NULL;
    return proj_names[projection];
}

static int str_eq(const char *a, const char *b)
{
    while (*a && *a == *b) { a++; b++; }
    return *a == *b;
}

int eigcal_projection_from_name(const char *name)
{
    int i;
    if (!name) return -1;
    for (i = 0; i < EIGCAL_PROJ_COUNT; i++)
        if (str_eq(name, proj_names[i])) return i;
    return -1;
}

double eigcal_projection_h(int projection, double t)
{
    switch (projection) {
    case EIGCAL_PROJ_STEREOGRAPHIC: return 2.0 * tan(0.5 * t);
    case EIGCAL_PROJ_EQUIDISTANT: return t;
    case EIGCAL_PROJ_EQUISOLID: return 2.0 * sin(0.5 * t);
    case EIGCAL_PROJ_ORTHOGRAPHIC: return sin(t);
    case EIGCAL_PROJ_PERSPECTIVE: return tan(t);
    default: return NAN;
    }
}

/* h'(theta) and h''(theta) of the base projection (the second for the derivative of the
 * pixel weight); h2 may be NULL. Each is the expression eigcal_projection_dh uses, the
 * stereographic cosine computed once for both. */
static double projection_dh2(int projection, double t, double *h2)
{
    double c;
    switch (projection) {
    case EIGCAL_PROJ_STEREOGRAPHIC:
        c = cos(0.5 * t);
        if (h2) *h2 = tan(0.5 * t) / (c * c);
        return 1.0 / (c * c);
    case EIGCAL_PROJ_EQUIDISTANT:
        if (h2) *h2 = 0.0;
        return 1.0;
    case EIGCAL_PROJ_EQUISOLID:
        if (h2) *h2 = -0.5 * sin(0.5 * t);
        return cos(0.5 * t);
    case EIGCAL_PROJ_ORTHOGRAPHIC:
        if (h2) *h2 = -sin(t);
        return cos(t);
    case EIGCAL_PROJ_PERSPECTIVE:
        c = cos(t);
        if (h2) *h2 = 2.0 * tan(t) / (c * c);
        return 1.0 / (c * c);
    default:
        if (h2) *h2 = NAN;
        return NAN;
    }
}

double eigcal_projection_dh(int projection, double t)
{
    return projection_dh2(projection, t, NULL);
}

double eigcal_projection_theta_limit(int projection)
{
    switch (projection) {
    case EIGCAL_PROJ_ORTHOGRAPHIC:
    case EIGCAL_PROJ_PERSPECTIVE: return 0.5 * EIGCAL_PI;
    default: return EIGCAL_PI;
    }
}

/* theta = h^-1(s) on the increasing branch, or -1 when s is outside it. The end points
 * (theta = pi, or pi/2 for orthographic and perspective) are excluded: there the azimuth or
 * the derivative degenerates. */
static double h_inverse(int projection, double s)
{
    double t;
    if (!(s >= 0.0)) return -1.0;
    switch (projection) {
    case EIGCAL_PROJ_STEREOGRAPHIC: t = 2.0 * atan(0.5 * s); break;
    case EIGCAL_PROJ_EQUIDISTANT: t = s; break;
    case EIGCAL_PROJ_EQUISOLID: if (s >= 2.0) return -1.0; t = 2.0 * asin(0.5 * s); break;
    case EIGCAL_PROJ_ORTHOGRAPHIC: if (s >= 1.0) return -1.0; t = asin(s); break;
    case EIGCAL_PROJ_PERSPECTIVE: t = atan(s); break;
    default: return -1.0;
    }
    if (t >= eigcal_projection_theta_limit(projection)) return -1.0;
    return t;
}

/* P(rho) and P'(rho) by Horner's rule in rho^2. */
static double poly(const struct eigcal_model *m, double rho, double *dp)
{
    double t = rho * rho, p = 0.0, d = 0.0;
    int k;
    for (k = m->degree; k >= 1; k--) {
        p = p * t + m->a[k - 1];
        d = d * t + (double)(2 * k + 1) * m->a[k - 1];
    }
    p = p * t + 1.0;
    d = d * t + 1.0;
    if (dp) *dp = d;
    return rho * p;
}

int eigcal_model_init(struct eigcal_model *m, int projection, double f0, double u0, double v0,
                      double f)
{
    int k;
    if (!m) return EIGCAL_EINVAL;
    if (!isfinite(f0) || !isfinite(u0) || !isfinite(v0) || !isfinite(f)) return EIGCAL_ENONFINITE;
    if (projection < 0 || projection >= EIGCAL_PROJ_COUNT || !(f0 > 0.0) || !(f > 0.0))
        return EIGCAL_EINVAL;
    m->projection = projection;
    m->degree = 0;
    m->f0 = f0;
    m->u0 = u0;
    m->v0 = v0;
    m->f = f;
    for (k = 0; k < EIGCAL_MAX_DEGREE; k++) m->a[k] = 0.0;
    return EIGCAL_OK;
}

int eigcal_model_check(const struct eigcal_model *m)
{
    int k;
    if (!m) return EIGCAL_EINVAL;
    if (m->projection < 0 || m->projection >= EIGCAL_PROJ_COUNT) return EIGCAL_EINVAL;
    if (m->degree < 0 || m->degree > EIGCAL_MAX_DEGREE) return EIGCAL_EINVAL;
    if (!isfinite(m->f0) || !isfinite(m->u0) || !isfinite(m->v0) || !isfinite(m->f))
        return EIGCAL_ENONFINITE;
    for (k = 0; k < m->degree; k++)
        if (!isfinite(m->a[k])) return EIGCAL_ENONFINITE;
    if (!(m->f0 > 0.0) || !(m->f > 0.0)) return EIGCAL_EINVAL;
    return EIGCAL_OK;
}

int eigcal_model_nparams(const struct eigcal_model *m) { return m->degree + 3; }

void eigcal_model_get_params(const struct eigcal_model *m, double *c)
{
    int k;
    c[0] = m->u0;
    c[1] = m->v0;
    c[2] = m->f;
    for (k = 0; k < m->degree; k++) c[3 + k] = m->a[k];
}

void eigcal_model_set_params(struct eigcal_model *m, const double *c)
{
    int k;
    m->u0 = c[0];
    m->v0 = c[1];
    m->f = c[2];
    for (k = 0; k < m->degree; k++) m->a[k] = c[3 + k];
}

int eigcal_model_set_degree(struct eigcal_model *m, int degree)
{
    int k;
    if (!m || degree < 0 || degree > EIGCAL_MAX_DEGREE) return EIGCAL_EINVAL;
    for (k = degree; k < EIGCAL_MAX_DEGREE; k++) m->a[k] = 0.0;
    m->degree = degree;
    return EIGCAL_OK;
}

double eigcal_model_default_f0(int width, int height)
{
    int s = width < height ? width : height;
    if (s <= 0) return 150.0;
    return 0.3125 * (double)s;
}

int eigcal_model_theta(const struct eigcal_model *m, double r, double *theta, double *dtheta_dr)
{
    double rho, p, dp, t;
    if (!isfinite(r)) return EIGCAL_ENONFINITE;
    if (r < 0.0) return EIGCAL_EDOMAIN;
    rho = r / m->f0;
    p = poly(m, rho, &dp);
    if (!isfinite(p) || !isfinite(dp) || !isfinite(m->f)) return EIGCAL_ENONFINITE;
    if (!(dp > 0.0)) return EIGCAL_EDOMAIN;
    t = h_inverse(m->projection, m->f0 * p / m->f);
    if (t < 0.0) return EIGCAL_EDOMAIN;
    if (theta) *theta = t;
    if (dtheta_dr) *dtheta_dr = dp / (m->f * eigcal_projection_dh(m->projection, t));
    return EIGCAL_OK;
}

/* Is rho on the valid branch locally: P' > 0 and h^-1 defined? */
static int rho_ok(const struct eigcal_model *m, double rho)
{
    double dp, p = poly(m, rho, &dp);
    return dp > 0.0 && h_inverse(m->projection, m->f0 * p / m->f) >= 0.0;
}

/* The scan along the branch, shared by the limit and the inverse: rho from 0 over a grid
 * (steps of 0.005 up to rho = 10, then 1 %) up to cap, until the branch ends (returns 1:
 * the end lies in (*lo, *hi]) or, when has_q, until P(rho) >= q (returns 0: *hi is that
 * rho, *lo the grid point before). Returns -1 when the whole grid up to cap is valid and
 * below q (*lo = cap). */
static int branch_scan(const struct eigcal_model *m, int has_q, double q, double cap,
                       double *lo, double *hi)
{
    double rho = 0.0;
    *lo = 0.0;
    while (rho < cap) {
        rho = rho < 10.0 ? rho + 0.005 : rho * 1.01;
        if (rho > cap) rho = cap;
        if (!rho_ok(m, rho)) { *hi = rho; return 1; }
        if (has_q && poly(m, rho, NULL) >= q) { *hi = rho; return 0; }
        *lo = rho;
    }
    return -1;
}

/* The end of the branch inside (lo, hi] (lo valid, hi not) by bisection: the last valid rho. */
static double branch_bisect(const struct eigcal_model *m, double lo, double hi)
{
    int i;
    for (i = 0; i < 80 && hi - lo > 1e-15 * hi; i++) {
        double mid = 0.5 * (lo + hi);
        if (rho_ok(m, mid)) lo = mid; else hi = mid;
    }
    return lo;
}

/* The largest rho of the valid branch [0, rho_max] (see eigcal_model_limits): the grid scan
 * (fine near the image, coarser far out) finds the first invalid rho, then bisection. */
static double branch_end(const struct eigcal_model *m)
{
    const double rho_cap = 1000.0;
    double lo, hi;
    if (branch_scan(m, 0, 0.0, rho_cap, &lo, &hi) < 0) return rho_cap;
    /* Step back a little, so that r = rho f0 and its round trip r / f0 stay on the branch. */
    return branch_bisect(m, lo, hi) * (1.0 - 1e-12);
}

int eigcal_model_limits(const struct eigcal_model *m, double *theta_max, double *r_max)
{
    double rho, t;
    int rc = eigcal_model_check(m);
    if (rc) return rc;
    rho = branch_end(m);
    rc = eigcal_model_theta(m, rho * m->f0, &t, NULL);
    if (rc) return rc;
    if (theta_max) *theta_max = t;
    if (r_max) *r_max = rho * m->f0;
    return EIGCAL_OK;
}

/* Solve P(rho) = q on [0, rho_hi] where P is increasing: Newton steps kept inside a
 * shrinking bracket, bisection when a step leaves it. */
static double solve_rho(const struct eigcal_model *m, double q, double rho_hi)
{
    double lo = 0.0, hi = rho_hi, rho = q < rho_hi ? q : 0.5 * rho_hi;
    int i;
    for (i = 0; i < 100; i++) {
        double dp, p = poly(m, rho, &dp) - q, next;
        if (p == 0.0) return rho;
        if (p < 0.0) lo = rho; else hi = rho;
        next = dp > 0.0 ? rho - p / dp : -1.0;
        if (!(next > lo && next < hi)) next = 0.5 * (lo + hi);
        if (fabs(next - rho) <= 1e-16 * (1.0 + rho)) return next;
        rho = next;
    }
    return rho;
}

int eigcal_model_radius_bounded(const struct eigcal_model *m, double theta, double r_max, double *r)
{
    double q, rho_hi = r_max / m->f0, phi;
    if (!isfinite(theta)) return EIGCAL_ENONFINITE;
    if (theta < 0.0 || !(r_max > 0.0)) return EIGCAL_EDOMAIN;
    q = m->f * eigcal_projection_h(m->projection, theta) / m->f0;
    if (!isfinite(q) || !isfinite(poly(m, rho_hi, NULL))) return EIGCAL_ENONFINITE;
    if (!(q >= 0.0)) return EIGCAL_EDOMAIN;
    if (poly(m, rho_hi, NULL) < q) {
        /* beyond the end of the branch, unless rounding put theta a hair past it */
        if (!(theta <= eigcal_projection_theta_limit(m->projection)) ||
            poly(m, rho_hi, NULL) < q * (1.0 - 1e-12))
            return EIGCAL_EDOMAIN;
        *r = r_max;
        return EIGCAL_OK;
    }
    phi = solve_rho(m, q, rho_hi);
    *r = m->f0 * phi;
    return EIGCAL_OK;
}

int eigcal_model_radius(const struct eigcal_model *m, double theta, double *r)
{
    double q, lo, hi;
    int rc = eigcal_model_check(m);
    if (rc) return rc;
    if (!isfinite(theta)) return EIGCAL_ENONFINITE;
    if (theta < 0.0) return EIGCAL_EDOMAIN;
    if (theta >= eigcal_projection_theta_limit(m->projection)) return EIGCAL_EDOMAIN;
    q = m->f * eigcal_projection_h(m->projection, theta) / m->f0;
    if (m->degree == 0) {
        /* P(rho) = rho: the base projection alone, within the search cap of branch_end */
        if (q > 1000.0 * (1.0 - 1e-12)) return EIGCAL_EDOMAIN;
        *r = m->f0 * q;
        return EIGCAL_OK;
    }
    /* March along the branch (the grid of branch_end) until P passes q: only the part of
     * the branch below the answer is checked, so near radii are cheap. */
    switch (branch_scan(m, 1, q, 1000.0 * (1.0 - 1e-12), &lo, &hi)) {
    case 0:
        *r = m->f0 * solve_rho(m, q, hi);
        return EIGCAL_OK;
    case 1:
        /* the branch ends inside (lo, hi): the answer must lie before its end */
        lo = branch_bisect(m, lo, hi);
        if (poly(m, lo, NULL) < q) return EIGCAL_EDOMAIN;
        *r = m->f0 * solve_rho(m, q, lo);
        return EIGCAL_OK;
    default:
        return EIGCAL_EDOMAIN;
    }
}

double eigcal_model_radius_in(const struct eigcal_model *m, double theta, double r_hi)
{
    const double q = m->f * eigcal_projection_h(m->projection, theta) / m->f0;
    return m->f0 * solve_rho(m, q, r_hi / m->f0);
}

/* What the ray, its Jacobian, the pixel weight and its derivatives share at one pixel: one
 * polynomial, one inverse projection, one sine and cosine, and h', h'' when h1 >= 0 (the
 * fit's fast path sets them). eigcal_model_ray and eigcal_model_ray_weight take them from
 * here; the cost (cost.c) calls eigcal_model_ray_fit once per point instead. */
struct ray_base {
    double dx, dy, r, rho, p, dp, s, t, st, ct, h1, h2;
    double ir, ifh, ih1, iff; /* 1/r, 1/(f h'), 1/h', 1/f: see recips */
    double tp, S;             /* theta'(r) and sin(theta)/r, set by weight_from */
    int fast;
};

/* The reciprocals of b (h1 set) that the Jacobian and the weight use, from one division
 * unless the fast path of ray_base set them. */
static void recips(const struct eigcal_model *m, struct ray_base *b)
{
#ifndef EIGCAL_SMALL
    if (b->ifh == 0.0)
#endif
    {
        b->ifh = 1.0 / (m->f * b->h1);
        b->ih1 = m->f * b->ifh;
    }
    b->iff = b->h1 * b->ifh;
}

static int ray_base(const struct eigcal_model *m, double x, double y, int fast, struct ray_base *b)
{
    b->dx = x - m->u0;
    b->dy = y - m->v0;
    b->r = sqrt(b->dx * b->dx + b->dy * b->dy);
    if (!isfinite(b->dx) || !isfinite(b->dy)) return EIGCAL_ENONFINITE;
    b->h1 = -1.0;
    b->h2 = 0.0;
#ifndef EIGCAL_SMALL
    b->ifh = 0.0;
    b->fast = 0;
    fast = fast && m->projection == EIGCAL_PROJ_STEREOGRAPHIC;
    if (fast) {
        /* the fit's: the divisions by the model's constants out of the point's chain */
        b->rho = b->r * (1.0 / m->f0);
        b->p = poly(m, b->rho, &b->dp);
        b->s = b->p * (m->f0 / m->f);
    } else
#endif
    {
        b->rho = b->r / m->f0;
        b->p = poly(m, b->rho, &b->dp);
        b->s = m->f0 * b->p / m->f;
    }
    if (!isfinite(b->s) || !isfinite(b->dp)) return EIGCAL_ENONFINITE;
    if (!(b->dp > 0.0)) return EIGCAL_EDOMAIN;
#ifndef EIGCAL_SMALL
    /* The fit's stereographic rays without libm: with u = tan(theta/2) = s/2,
     * sin(theta) = 2u/(1+u^2), cos(theta) = (1-u)(1+u)/(1+u^2), h' = 1/cos^2(theta/2) = 1+u^2
     * and h'' = tan(theta/2)/cos^2(theta/2) = u (1+u^2): the same values as the libm path to
     * a few ulps (test_model). Beyond u = 1e8 (theta within 2e-8 of pi) the libm path
     * decides the end of the branch as everywhere else. */
    if (fast && b->s <= 2e8) {
        const double u = 0.5 * b->s, q = 1.0 + u * u;
        b->t = 0.0; /* not used by the fit */
        b->h1 = q;
        b->h2 = u * q;
        b->ifh = 1.0 / (m->f * q);
        b->ih1 = m->f * b->ifh;
        b->st = 2.0 * u * b->ih1;
        b->ct = (1.0 - u) * (1.0 + u) * b->ih1;
        b->fast = 1;
        return EIGCAL_OK;
    }
#else
    (void)fast;
#endif
    b->t = h_inverse(m->projection, b->s);
    if (b->t < 0.0) return EIGCAL_EDOMAIN;
    b->st = sin(b->t);
    b->ct = cos(b->t);
    return EIGCAL_OK;
}

static inline void weight_deriv(const struct eigcal_model *m, const struct ray_base *b, double w, double *dw);

/* The pixel weight and, when dw is not NULL, its derivatives from the shared values (h1,
 * h2 = h'' read only with dw, and the reciprocals set). */
static void weight_from(const struct eigcal_model *m, struct ray_base *b, double *w, double *dw)
{
    /* Q = theta'(r)^2 + (sin(theta)/r)^2 is the sum of the squared lengths of dm/dx and
     * dm/dy (radial and tangential stretch of the ray per pixel); w = 2 / Q. */
    const double r = b->r, ir = b->ir, ifh = b->ifh, st = b->st, dp = b->dp;
    const int away = r > 1e-12 * m->f0;
    double tp, S, Q;

    b->tp = tp = dp * ifh;                               /* theta'(r) */
    b->S = S = away ? st * ir : tp;              /* sin(theta)/r -> theta'(0) */
    Q = tp * tp + S * S;
    *w = 2.0 / Q;
    if (dw) weight_deriv(m, b, *w, dw);
}

/* The pixel weight's derivatives dw from the shared values and the weight w of weight_from
 * (h2 = h'' set, and the reciprocals). */
static inline void weight_deriv(const struct eigcal_model *m, const struct ray_base *b, double w, double *dw)
{
    const double r = b->r, rho = b->rho, s = b->s, ir = b->ir, ifh = b->ifh, iff = b->iff;
    const double st = b->st, ct = b->ct;
    const int away = r > 1e-12 * m->f0;
    const double tp = b->tp, S = b->S;
    double d2p = 0.0, rk, t2, g2, cw, tS;
    double dt_f, dtp_r, dtp_f, dS_r, dS_f;
    int k;

    /* dw = -(w/Q) dQ = -(w^2/2) dQ */
    g2 = tp * b->h2 * b->ih1;                    /* theta' h'' / h' */
    cw = -w * w;                                 /* -(w^2/2) times the 2 of dQ */
    tS = away ? S * ir : 0.0;
    t2 = rho * rho;
    for (k = m->degree; k >= 1; k--) d2p = d2p * t2 + (double)((2 * k + 1) * (2 * k)) * m->a[k - 1];
    d2p *= rho; /* P'' = sum (2k+1)(2k) a_k rho^(2k-1) */
    dt_f = -s * ifh;
    dtp_r = d2p * ifh / m->f0 - g2 * tp;
    dtp_f = -tp * iff - g2 * dt_f;
    dS_r = r > 1e-9 * m->f0 ? (ct * tp * r - st) * (ir * ir) : 0.0;
    /* at the principal point S = theta'(0) = 1/f, so dS/df = -1/f^2 = -theta'/f */
    dS_f = away ? ct * dt_f * ir : -tp * iff;
    /* u0, v0 act through r: d/du0 = -(dx/r) d/dr */
    {
        const double dwr = away ? cw * (tp * dtp_r + S * dS_r) * ir : 0.0;
        dw[0] = -dwr * b->dx;
        dw[1] = -dwr * b->dy;
    }
    dw[2] = cw * (tp * dtp_f + S * dS_f);
    rk = 1.0; /* rho^(2k) */
    for (k = 1; k <= m->degree; k++) {
        double dt_a;
        rk *= t2;
        dt_a = m->f0 * rk * rho * ifh;
        /* tp dtp_a + S dS_a with dtp_a = (2k+1) rho^(2k) ifh - g2 dt_a, dS_a = ct dt_a / r */
        dw[2 + k] = cw * (tp * ((double)(2 * k + 1) * rk * ifh - g2 * dt_a) + tS * ct * dt_a);
    }
}

/* beta of the record rec (its e = rec[0..1] set) from the shared values. */
static void beta_from(const struct eigcal_model *m, const struct ray_base *b, const double *rec, double *beta)
{
    /* d m/dc = alpha_c g + beta_c t: t = d m/d theta = (ex cos, ey cos, -sin) times
     * d theta/dc = (ds/dc) / h' (the header of this file); the unit vector e = (ex, ey)
     * turns with the principal point, d e/d u0 = -ey (ey, -ex) / r and
     * d e/d v0 = ex (ey, -ex) / r (the two terms of eq. 7 combined), times sin(theta). */
    const double dt_df = b->ifh, dt_dr = dt_df * b->dp;
    double rk = b->rho;
    int k;
    beta[0] = -dt_dr * rec[0];
    beta[1] = -dt_dr * rec[1];
    beta[2] = -dt_df * b->s;
    for (k = 1; k <= m->degree; k++) {
        rk *= b->rho * b->rho;
        beta[2 + k] = dt_df * m->f0 * rk;
    }
}

#ifndef EIGCAL_SMALL
/* The values of b the derivatives are made of (EIGCAL_FIT_BASE, in the order of EIGCAL_FB_*)
 * to o. */
static void base_copy(const struct ray_base *b, double *o)
{
    static const size_t off[EIGCAL_FIT_BASE_DOUBLES] = {
        [EIGCAL_FB_R] = offsetof(struct ray_base, r),     [EIGCAL_FB_RHO] = offsetof(struct ray_base, rho),
        [EIGCAL_FB_S] = offsetof(struct ray_base, s),     [EIGCAL_FB_IR] = offsetof(struct ray_base, ir),
        [EIGCAL_FB_IFH] = offsetof(struct ray_base, ifh), [EIGCAL_FB_IFF] = offsetof(struct ray_base, iff),
        [EIGCAL_FB_DP] = offsetof(struct ray_base, dp),   [EIGCAL_FB_H2] = offsetof(struct ray_base, h2),
        [EIGCAL_FB_IH1] = offsetof(struct ray_base, ih1), [EIGCAL_FB_DX] = offsetof(struct ray_base, dx),
        [EIGCAL_FB_DY] = offsetof(struct ray_base, dy),   [EIGCAL_FB_TP] = offsetof(struct ray_base, tp),
        [EIGCAL_FB_SR] = offsetof(struct ray_base, S)};
    int i;
    for (i = 0; i < EIGCAL_FIT_BASE_DOUBLES; i++) o[i] = *(const double *)(const void *)((const char *)b + off[i]);
}
#endif

/* The point record of eigcal_model_ray_fit from the shared values (b->h1 set when what has
 * EIGCAL_FIT_DERIV): the ray (6), the factors of its Jacobian (7) and the weight. */
static void fit_rec(const struct eigcal_model *m, struct ray_base *b, int what, double *rec)
{
    const int P = m->degree + 3;
    double *const beta = rec + EIGCAL_FIT_REC_FIXED, *const dw = beta + P;
    int k;
    rec[5] = 1.0;
    b->ir = 1.0 / b->r; /* read only away from the principal point */
    if (what) recips(m, b);
    if (what & EIGCAL_FIT_WEIGHT)
        weight_from(m, b, rec + 5, what & EIGCAL_FIT_DERIV ? dw : NULL);
    else if (what & EIGCAL_FIT_DERIV)
        for (k = 0; k < P; k++) dw[k] = 0.0;
    if (b->r < 1e-12 * m->f0) {
        /* The principal point: the limit of (6) is (0, 0, 1) and sin(theta)/r tends to
         * theta'(0) = 1/f (h'(0) = 1 for every base projection); with e = (1, 0) the
         * Jacobian below is d m/d u0 = (-1/f, 0, 0), d m/d v0 = (0, -1/f, 0) (P'(0) = 1),
         * the f and a_k columns vanishing with theta. */
        rec[0] = 1.0;
        rec[1] = 0.0;
        rec[2] = 0.0;
        rec[3] = 1.0;
        rec[4] = 1.0 / m->f;
    } else {
#ifndef EIGCAL_SMALL
        if (b->fast) { /* the fit's reciprocal */
            rec[0] = b->dx * b->ir;
            rec[1] = b->dy * b->ir;
        } else
#endif
        { /* the division of eigcal_model_ray's bits */
            rec[0] = b->dx / b->r;
            rec[1] = b->dy / b->r;
        }
        rec[2] = b->st;
        rec[3] = b->ct;
        rec[4] = b->st * b->ir;
    }
    if (what & EIGCAL_FIT_DERIV) beta_from(m, b, rec, beta);
#ifndef EIGCAL_SMALL
    if (what & EIGCAL_FIT_BASE) base_copy(b, rec + EIGCAL_FIT_REC_FIXED); /* for eigcal_fit_factors2 */
#endif
}

/* The point record at (x, y) (eigcal_model_ray_fit; fast: the fit's forms). */
static int point_rec(const struct eigcal_model *m, double x, double y, int fast, int what, double *rec)
{
    struct ray_base b;
    int rc = ray_base(m, x, y, fast, &b);
    if (rc) return rc;
    if (b.h1 < 0.0 && what)
        b.h1 = projection_dh2(m->projection, b.t, (what & EIGCAL_FIT_WEIGHT) && what > EIGCAL_FIT_WEIGHT ? &b.h2 : NULL);
    fit_rec(m, &b, what, rec);
    return EIGCAL_OK;
}

int eigcal_model_ray(const struct eigcal_model *m, double x, double y, double ray[3], double *jac)
{
    double rec[EIGCAL_FIT_REC_FIXED + 2 * EIGCAL_MAX_PARAMS];
    int c, P = m->degree + 3, rc = point_rec(m, x, y, 0, jac ? EIGCAL_FIT_DERIV : 0, rec);
    if (rc) return rc;
    ray[0] = rec[0] * rec[2];
    ray[1] = rec[1] * rec[2];
    ray[2] = rec[3];
    if (jac)
        for (c = 0; c < P; c++) {
            const double ga = c == 0 ? -rec[1] * rec[4] : (c == 1 ? rec[0] * rec[4] : 0.0);
            const double be = rec[EIGCAL_FIT_REC_FIXED + c];
            jac[3 * c + 0] = ga * rec[1] + be * rec[0] * rec[3];
            jac[3 * c + 1] = -ga * rec[0] + be * rec[1] * rec[3];
            jac[3 * c + 2] = -be * rec[2];
        }
    return EIGCAL_OK;
}

int eigcal_model_ray_weight(const struct eigcal_model *m, double x, double y, double *w, double *dw)
{
    double rec[EIGCAL_FIT_REC_FIXED + 2 * EIGCAL_MAX_PARAMS];
    int k, P = m->degree + 3;
    int rc = point_rec(m, x, y, 0, EIGCAL_FIT_WEIGHT | (dw ? EIGCAL_FIT_DERIV : 0), rec);
    if (rc) return rc;
    *w = rec[5];
    for (k = 0; dw && k < P; k++) dw[k] = rec[EIGCAL_FIT_REC_FIXED + P + k];
    return EIGCAL_OK;
}

int eigcal_model_ray_fit(const struct eigcal_model *m, double x, double y, int what, double *rec)
{
    return point_rec(m, x, y, 1, what, rec);
}

/* Shared by the two projections: r_max < 0 means "no bound known, search". */
static int project(const struct eigcal_model *m, const double X[3], double r_max, double *x, double *y)
{
    const double q = sqrt(X[0] * X[0] + X[1] * X[1]);
    double theta, r;
    int rc;
    if (!isfinite(X[0]) || !isfinite(X[1]) || !isfinite(X[2])) return EIGCAL_ENONFINITE;
    if (q == 0.0) {
        if (!(X[2] > 0.0)) return X[2] < 0.0 ? EIGCAL_EDOMAIN : EIGCAL_EINVAL;
        *x = m->u0;
        *y = m->v0;
        return EIGCAL_OK;
    }
    theta = atan2(q, X[2]);
    rc = r_max < 0.0 ? eigcal_model_radius(m, theta, &r) : eigcal_model_radius_bounded(m, theta, r_max, &r);
    if (rc) return rc;
    *x = m->u0 + r * X[0] / q;
    *y = m->v0 + r * X[1] / q;
    return EIGCAL_OK;
}

int eigcal_model_project(const struct eigcal_model *m, const double X[3], double *x, double *y)
{
    return project(m, X, -1.0, x, y);
}

int eigcal_model_project_bounded(const struct eigcal_model *m, const double X[3], double r_max,
                                 double *x, double *y)
{
    if (!(r_max > 0.0)) return EIGCAL_EINVAL;
    return project(m, X, r_max, x, y);
}

#ifndef EIGCAL_SMALL /* for the uncertainty reports of the host tools (see eigcal/eigcal.h) */
int eigcal_model_radius_jacobian(const struct eigcal_model *m, double theta, double *dr_dc)
{
    /* At fixed theta, P(rho) = f h(theta) / f0: P'(rho) d rho = h / f0 df - sum rho^(2k+1) da_k. */
    double r, dp, rho, rk;
    int k, rc = eigcal_model_radius(m, theta, &r);
    if (rc) return rc;
    rho = r / m->f0;
    (void)poly(m, rho, &dp);
    if (!(dp > 0.0)) return EIGCAL_EDOMAIN;
    dr_dc[0] = 0.0;
    dr_dc[1] = 0.0;
    dr_dc[2] = eigcal_projection_h(m->projection, theta) / dp;
    rk = rho;
    for (k = 1; k <= m->degree; k++) {
        rk *= rho * rho;
        dr_dc[2 + k] = -m->f0 * rk / dp;
    }
    return EIGCAL_OK;
}
#endif /* !EIGCAL_SMALL */
