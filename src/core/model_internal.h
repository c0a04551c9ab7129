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
 * EIGCAL_FIT_BASE_DOUBLES values the derivatives are made of (so that a record then needs
 * 6 + max(2P, EIGCAL_FIT_BASE_DOUBLES) doubles); eigcal_model_fit_factors turns n such
 * records, stride doubles apart, in place into the factors of the Jacobian's beta and the
 * weight's derivatives dw (what: EIGCAL_FIT_WEIGHT as given to eigcal_model_ray_fit; dw = 0
 * without it): after the 6 fixed doubles, beta_c and dw_c for c = 0, 1, 2 at EIGCAL_FF_BETA
 * and EIGCAL_FF_DW, and for c = 2 + k, k = 1..K,
 *     beta_c = t2^k B,   dw_c = t2^k ((2k+1) E + F),   t2 = rho^2,
 * with B, E, F and t2 at EIGCAL_FF_B, _E, _F and _T2: the values of EIGCAL_FIT_DERIV to a few
 * ulps (test_model), in the form the cost's derivative pass sums per power of rho^2 (cost.c).
 * The cost's moment pass thus stays the plain evaluation's, and the derivatives are formed
 * in one loop over the line's points, whose iterations are independent. */
#define EIGCAL_FIT_BASE 4
#define EIGCAL_FIT_BASE_DOUBLES 13
#define EIGCAL_FF_BETA 0
#define EIGCAL_FF_B 3
#define EIGCAL_FF_T2 4
#define EIGCAL_FF_DW 5
#define EIGCAL_FF_E 8
#define EIGCAL_FF_F 9
#ifndef EIGCAL_SMALL
void eigcal_model_fit_factors(const struct eigcal_model *m, int n, double *rec, size_t stride, int what);
#endif

#endif
