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

/* eigcal_model_ray and, when w is not NULL, eigcal_model_ray_weight at one pixel from one
 * evaluation of the values they share: the same bits as the two calls, in about half the
 * time. jac and dw may be NULL (as for the two functions); returns their codes. */
int eigcal_model_ray_all(const struct eigcal_model *m, double x, double y, double ray[3],
                         double *jac, double *w, double *dw);

#endif
