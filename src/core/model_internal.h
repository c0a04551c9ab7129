/*
 * core/model_internal.h: lens-model numerics shared inside the core (not installed), so
 * that the views and tables (view.c) use the very arithmetic of the model (model.c).
 */
#ifndef EIGCAL_CORE_MODEL_INTERNAL_H
#define EIGCAL_CORE_MODEL_INTERNAL_H

#include "eigcal/model.h"

/* r(theta) of model m (checked by the caller) where r(theta) is known to lie in
 * [0, r_hi] with the lens polynomial P increasing on [0, r_hi / f0] (e.g. r_hi the lens
 * limit of eigcal_model_limits): bracketed Newton on P(rho) = f h(theta) / f0. No checks,
 * no branch scan: for per-pixel maps. */
double eigcal_model_radius_in(const struct eigcal_model *m, double theta, double r_hi);

/* One point of the fit in the form the cost uses (cost.c): rec[0..1] = e = (ex, ey) the unit
 * direction from the principal point, rec[2..3] = sin and cos of theta, rec[4] = sin(theta)/r,
 * rec[5] = the pixel weight (1 without EIGCAL_FIT_WEIGHT); the ray is
 * m = (ex sin, ey sin, cos). With EIGCAL_FIT_DERIV, rec[6..6+P) = beta and
 * rec[6+P..6+2P) = the weight's derivatives (0 without EIGCAL_FIT_WEIGHT): the Jacobian (7)
 * has rank 2, its column c being alpha_c g + beta_c t with t = dm/dtheta =
 * (ex cos, ey cos, -sin), g = (sin/r) (ey, -ex, 0), alpha = (-ey, ex, 0, ..., 0). The values
 * are those of eigcal_model_ray and eigcal_model_ray_weight to a few ulps (host builds take
 * the stereographic sine and cosine algebraically, without libm; EIGCAL_SMALL builds the
 * same bits as those two for the ray and the weight). Returns their codes. */
#define EIGCAL_FIT_REC_FIXED 6
#define EIGCAL_FIT_WEIGHT 1
#define EIGCAL_FIT_DERIV 2
int eigcal_model_ray_fit(const struct eigcal_model *m, double x, double y, int what, double *rec);

/* The derivative part of the record in two steps (host builds): eigcal_model_ray_fit with
 * EIGCAL_FIT_BASE instead of EIGCAL_FIT_DERIV stores, after the 6 fixed doubles, the
 * EIGCAL_FIT_BASE_DOUBLES values the derivatives are made of (EIGCAL_FB_*; so that a record
 * then needs 6 + max(2P, EIGCAL_FIT_BASE_DOUBLES) doubles); eigcal_fit_factors2 turns two such
 * records into the factors of the Jacobian's beta and the weight's derivatives dw (weight:
 * EIGCAL_FIT_WEIGHT was given to eigcal_model_ray_fit; dw = 0 without it), lane by lane:
 * beta_c and dw_c for c = 0, 1, 2 at EIGCAL_FF_BETA and EIGCAL_FF_DW, and for c = 2 + k,
 * k = 1..K,
 *     beta_c = t2^k B,   dw_c = t2^k ((2k+1) E + F),   t2 = rho^2,
 * with B, E, F and t2 at EIGCAL_FF_B, _E, _F and _T2: the values of EIGCAL_FIT_DERIV to a few
 * ulps (test_model), in the form the cost's derivative pass sums per power of rho^2
 * (cost.c). The cost's moment pass thus stays the plain evaluation's, and the derivatives
 * are formed in one loop over the line's points, two at a time, whose iterations are
 * independent. */
#define EIGCAL_FIT_BASE 4
#define EIGCAL_FIT_BASE_DOUBLES 13
enum {
    EIGCAL_FB_R, EIGCAL_FB_RHO, EIGCAL_FB_S, EIGCAL_FB_IR, EIGCAL_FB_IFH, EIGCAL_FB_IFF, EIGCAL_FB_DP,
    EIGCAL_FB_H2, EIGCAL_FB_IH1, EIGCAL_FB_DX, EIGCAL_FB_DY, EIGCAL_FB_TP, EIGCAL_FB_SR
}; /* r, rho, s, 1/r, 1/(f h'), 1/f, P', h'', 1/h', x - u0, y - v0, theta'(r), sin(theta)/r */
#define EIGCAL_FF_BETA 0
#define EIGCAL_FF_B 3
#define EIGCAL_FF_T2 4
#define EIGCAL_FF_DW 5
#define EIGCAL_FF_E 8
#define EIGCAL_FF_F 9
#define EIGCAL_FIT_FACTORS 10
#ifndef EIGCAL_SMALL
#include "core/lane2.h"

/* What eigcal_fit_factors2 takes from the model, set by eigcal_fit_consts. */
struct eigcal_fit_consts {
    double f0, near12, near9;     /* f0, 1e-12 f0 and 1e-9 f0 */
    double c2[EIGCAL_MAX_DEGREE]; /* (2k+1)(2k) a_k: P''(rho) / rho in powers of rho^2 */
    int degree;
};

static inline void eigcal_fit_consts(const struct eigcal_model *m, struct eigcal_fit_consts *c)
{
    int k;
    c->f0 = m->f0;
    c->near12 = 1e-12 * m->f0;
    c->near9 = 1e-9 * m->f0;
    c->degree = m->degree;
    for (k = 1; k <= m->degree; k++) c->c2[k - 1] = (double)((2 * k + 1) * (2 * k)) * m->a[k - 1];
}

/* The factors ff[EIGCAL_FIT_FACTORS] of the records p (lane 0) and q (lane 1) of
 * EIGCAL_FIT_BASE: beta_from and weight_deriv of model.c (the same expressions in the same
 * order, lane by lane), regrouped per power of rho^2. */
static inline void eigcal_fit_factors2(const struct eigcal_fit_consts *c, const double *p, const double *q,
                                       int weight, lane2 *ff)
{
    const double *const o = p + 6, *const u = q + 6;
#define EIGCAL_FB_(i) l2_load(o + (i), u + (i))
    const lane2 rho = EIGCAL_FB_(EIGCAL_FB_RHO), s = EIGCAL_FB_(EIGCAL_FB_S), ifh = EIGCAL_FB_(EIGCAL_FB_IFH);
    const lane2 B = l2_mul(l2_mul(ifh, l2_set(c->f0)), rho), dt_dr = l2_mul(ifh, EIGCAL_FB_(EIGCAL_FB_DP));
    const lane2 t2 = l2_mul(rho, rho);
    ff[EIGCAL_FF_BETA + 0] = l2_mul(l2_neg(dt_dr), l2_load(p, q));
    ff[EIGCAL_FF_BETA + 1] = l2_mul(l2_neg(dt_dr), l2_load(p + 1, q + 1));
    ff[EIGCAL_FF_BETA + 2] = l2_mul(l2_neg(ifh), s);
    ff[EIGCAL_FF_B] = B;
    ff[EIGCAL_FF_T2] = t2;
    if (weight) {
        /* weight_deriv: dw_(2+k) = rho^(2k) (cw tp ifh (2k+1) + cw (tS ct - tp g2) B) */
        const lane2 r = EIGCAL_FB_(EIGCAL_FB_R), ir = EIGCAL_FB_(EIGCAL_FB_IR), iff = EIGCAL_FB_(EIGCAL_FB_IFF);
        const lane2 tp = EIGCAL_FB_(EIGCAL_FB_TP), S = EIGCAL_FB_(EIGCAL_FB_SR), w = l2_load(p + 5, q + 5);
        const lane2 st = l2_load(p + 2, q + 2), ct = l2_load(p + 3, q + 3), zero = l2_zero();
        const lane2 g2 = l2_mul(l2_mul(tp, EIGCAL_FB_(EIGCAL_FB_H2)), EIGCAL_FB_(EIGCAL_FB_IH1));
        const lane2 cw = l2_mul(l2_neg(w), w);
        const lane2 tS = l2_gt_sel(r, c->near12, l2_mul(S, ir), zero);
        const lane2 dt_f = l2_mul(l2_neg(s), ifh);
        lane2 d2p = zero, dtp_r, dtp_f, dS_r, dS_f, dwr;
        int k;
        for (k = c->degree; k >= 1; k--) d2p = l2_add(l2_mul(d2p, t2), l2_set(c->c2[k - 1]));
        d2p = l2_mul(d2p, rho);
        dtp_r = l2_sub(l2_div(l2_mul(d2p, ifh), l2_set(c->f0)), l2_mul(g2, tp));
        dtp_f = l2_sub(l2_mul(l2_neg(tp), iff), l2_mul(g2, dt_f));
        dS_r = l2_gt_sel(r, c->near9, l2_mul(l2_sub(l2_mul(l2_mul(ct, tp), r), st), l2_mul(ir, ir)), zero);
        dS_f = l2_gt_sel(r, c->near12, l2_mul(l2_mul(ct, dt_f), ir), l2_mul(l2_neg(tp), iff));
        dwr = l2_gt_sel(r, c->near12, l2_mul(l2_mul(cw, l2_add(l2_mul(tp, dtp_r), l2_mul(S, dS_r))), ir), zero);
        ff[EIGCAL_FF_DW + 0] = l2_mul(l2_neg(dwr), EIGCAL_FB_(EIGCAL_FB_DX));
        ff[EIGCAL_FF_DW + 1] = l2_mul(l2_neg(dwr), EIGCAL_FB_(EIGCAL_FB_DY));
        ff[EIGCAL_FF_DW + 2] = l2_mul(cw, l2_add(l2_mul(tp, dtp_f), l2_mul(S, dS_f)));
        ff[EIGCAL_FF_E] = l2_mul(l2_mul(cw, tp), ifh);
        ff[EIGCAL_FF_F] = l2_mul(l2_mul(cw, l2_sub(l2_mul(tS, ct), l2_mul(tp, g2))), B);
    } else
        ff[EIGCAL_FF_DW] = ff[EIGCAL_FF_DW + 1] = ff[EIGCAL_FF_DW + 2] = ff[EIGCAL_FF_E] = ff[EIGCAL_FF_F] = l2_zero();
#undef EIGCAL_FB_
}
#endif

#endif
