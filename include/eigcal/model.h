/*
 * eigcal/model.h: the fisheye lens model (Kanatani 2013, eq. 2, generalised).
 *
 *     rho + a1 rho^3 + ... + aK rho^(2K+1) = g(theta) / f0,      rho = r / f0,
 *
 * where r is the distance in pixels of an image point from the principal point (u0, v0),
 * theta the angle of its incident ray from the optical axis, and g(theta) = f h(theta) one
 * of the base projections:
 *
 *     stereographic  h = 2 tan(theta/2)      (the paper's; the default)
 *     equidistant    h = theta
 *     equisolid      h = 2 sin(theta/2)
 *     orthographic   h = sin(theta)
 *     perspective    h = tan(theta)
 *
 * The parameter vector is c = (u0, v0, f, a1, ..., aK): P = K + 3 entries, in that order,
 * in every Jacobian, gradient and covariance of the library. f0 is a fixed scale chosen for
 * conditioning (eigcal_model_default_f0) and recorded with the model.
 *
 * Pixel convention: x right, y down, origin at the centre of the top-left pixel. The
 * camera frame has X along x, Y along y, Z along the optical axis (into the scene).
 *
 *   struct eigcal_model m;
 *   eigcal_model_init(&m, EIGCAL_PROJ_STEREOGRAPHIC, 150.0, 320.0, 240.0, 146.5);
 *   double ray[3], jac[3 * EIGCAL_MAX_PARAMS];
 *   if (eigcal_model_ray(&m, 400.0, 300.0, ray, jac) == EIGCAL_OK) ...
 *
 * All functions are pure: no heap, no stdio, no globals.
 */
#ifndef EIGCAL_MODEL_H
#define EIGCAL_MODEL_H

#include "eigcal/status.h"

#ifdef __cplusplus
extern "C" {
#endif

#define EIGCAL_MAX_DEGREE 13                   /* largest K */
#define EIGCAL_MAX_PARAMS (EIGCAL_MAX_DEGREE + 3) /* largest P = K + 3 */
#define EIGCAL_PI 3.14159265358979323846     /* pi, for angles in degrees <-> radians */

enum eigcal_projection {
    EIGCAL_PROJ_STEREOGRAPHIC = 0,
    EIGCAL_PROJ_EQUIDISTANT = 1,
    EIGCAL_PROJ_EQUISOLID = 2,
    EIGCAL_PROJ_ORTHOGRAPHIC = 3,
    EIGCAL_PROJ_PERSPECTIVE = 4,
    EIGCAL_PROJ_COUNT = 5
};

/* A lens: plain value, copy freely. a[k-1] is the paper's a_k; entries past degree are
 * ignored (keep them zero). */
struct eigcal_model {
    int projection; /* enum eigcal_projection */
    int degree;     /* K, 0..EIGCAL_MAX_DEGREE */
    double f0;      /* scale constant, px (> 0) */
    double u0, v0;  /* principal point, px */
    double f;       /* focal length, px (> 0) */
    double a[EIGCAL_MAX_DEGREE];
};

/* "stereographic", "equidistant", "equisolid", "orthographic", "perspective"; NULL for an
 * unknown value. */
const char *eigcal_projection_name(int projection);
/* The enum value for a name above, or -1. */
int eigcal_projection_from_name(const char *name);

/* A model of degree 0 with the given base projection and parameters. Returns EIGCAL_EINVAL
 * for an unknown projection or non-positive f0 or f, EIGCAL_ENONFINITE for NaN. */
int eigcal_model_init(struct eigcal_model *m, int projection, double f0, double u0, double v0,
                      double f);
/* EIGCAL_OK when every field of m is finite and in range. */
int eigcal_model_check(const struct eigcal_model *m);
/* P = degree + 3. */
int eigcal_model_nparams(const struct eigcal_model *m);
/* Copy the parameter vector c = (u0, v0, f, a1..aK) out of / into the model. */
void eigcal_model_get_params(const struct eigcal_model *m, double *c);
void eigcal_model_set_params(struct eigcal_model *m, const double *c);
/* Raise (or lower) the degree; new coefficients start at zero. EIGCAL_EINVAL if out of
 * range. */
int eigcal_model_set_degree(struct eigcal_model *m, int degree);

/* The conditioning scale f0 for an image of this size: r / f0 stays within about 0..3 over
 * the frame (150 px for 640x480, the paper's choice). */
double eigcal_model_default_f0(int width, int height);

/* The base projection h(theta) (unit focal length) and its derivative. */
double eigcal_projection_h(int projection, double theta);
double eigcal_projection_dh(int projection, double theta);
/* The largest theta the base projection itself allows (pi, or pi/2 for orthographic and
 * perspective; exclusive for perspective). */
double eigcal_projection_theta_limit(int projection);

/* theta(r) by the closed form (eq. 3). Optional dtheta_dr. EIGCAL_EDOMAIN when r is
 * negative, beyond the monotone branch (d/d rho of the left side <= 0) or gives a value the
 * base projection cannot invert. */
int eigcal_model_theta(const struct eigcal_model *m, double r, double *theta, double *dtheta_dr);

/* r(theta) on the monotone branch: the inverse of eigcal_model_theta, by a safeguarded
 * Newton iteration bracketed in [0, r_max]. EIGCAL_EDOMAIN when theta is negative or beyond
 * eigcal_model_limits. */
int eigcal_model_radius(const struct eigcal_model *m, double theta, double *r);

/* The end of the valid branch: the largest theta (and its r) reachable while the left side
 * of (2) is increasing in rho and the base projection is invertible. Searched up to
 * r = 1000 f0; a model valid beyond that reports the theta at that radius (or the
 * projection's own limit). */
int eigcal_model_limits(const struct eigcal_model *m, double *theta_max, double *r_max);

/* The unit incident ray (eq. 6) of image point (x, y), with the limit (0, 0, 1) at the
 * principal point. jac, if not NULL, receives the analytic Jacobian (eqs. 7-12, with the
 * (2k+1) factor of the corrected eq. 8), laid out as jac[3*j + i] = d ray[i] / d c_j for
 * j = 0..P-1 (u0, v0, f, a1..aK). This checks only that rho is on an increasing part of the
 * polynomial (not the whole branch: use eigcal_model_limits for that) and returns
 * EIGCAL_EDOMAIN otherwise. */
int eigcal_model_ray(const struct eigcal_model *m, double x, double y, double ray[3], double *jac);

/* The same for many angles of one model: r_max from eigcal_model_limits (called once)
 * bounds the search, so no branch scan is repeated. Use this (and the _bounded projection
 * below) in loops over pixels or points. */
int eigcal_model_radius_bounded(const struct eigcal_model *m, double theta, double r_max, double *r);

/* The pixel weight of image point (x, y): w = 2 / (|dm/dx|^2 + |dm/dy|^2), the inverse of
 * the mean squared angle a ray turns per pixel, so that w (n . m)^2 is the squared distance
 * in pixels of the point from the image of the plane with normal n (exact for a conformal
 * lens such as the stereographic one, where the stretch is the same in every direction).
 * dw (P, optional) receives dw/dc_j analytically. Errors as for eigcal_model_ray. */
int eigcal_model_ray_weight(const struct eigcal_model *m, double x, double y, double *w, double *dw);

/* The image point of a direction X (any length > 0; need not be in front of the camera).
 * EIGCAL_EDOMAIN when its theta lies beyond the valid branch. */
int eigcal_model_project(const struct eigcal_model *m, const double X[3], double *x, double *y);

/* eigcal_model_project with the branch end r_max already known (eigcal_model_limits). */
int eigcal_model_project_bounded(const struct eigcal_model *m, const double X[3], double r_max,
                                 double *x, double *y);

/* d r / d c_j at a fixed theta for j = 0..P-1 (zero for u0, v0): the sensitivity of the
 * r(theta) curve, used for its uncertainty. Host only: not in the firmware configuration
 * (-DEIGCAL_SMALL, eigcal/eigcal.h), like eigcal_radius_std. */
int eigcal_model_radius_jacobian(const struct eigcal_model *m, double theta, double *dr_dc);

#ifdef __cplusplus
}
#endif
#endif
