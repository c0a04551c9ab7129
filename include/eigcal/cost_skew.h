/*
 * eigcal/cost_skew.h: the orthogonality cost J3 (eq. 39) for pairs that meet at a common
 * angle other than 90 degrees (a target printed or assembled with a skew).
 *
 *   J3s = sum over pairs p of u_p (la_p . lb_p - t)^2
 *
 * la, lb the directions of the two groups (eq. 34, with the line weights of struct
 * eigcal_lines), each ORIENTED along the point order of its lines: l_g . T_g > 0 with T_g the
 * sum over the group's lines of (m_last - m_first). So the cosine has a sign, and a board
 * whose rows meet its columns at 90 + s degrees gives la . lb = cos(90 + s) = -sin(s) in
 * every image, while eq. (39) could only ask for 0. The orientation is piecewise constant in
 * the parameters (it only flips when a group's direction turns through 90 degrees from its
 * travel), so it adds nothing to the derivatives.
 *
 * t is either the caller's (cos_target) or, with profile = 1, estimated jointly: the weighted
 * mean cosine dbar = sum u d / sum u, the minimiser of J3s over t. The profiled cost
 * sum u (d - dbar)^2 has the gradient 2 sum u (d - dbar) D (D = dd/dc; dbar's own derivative
 * drops out because J3s is stationary in t) and the Gauss-Newton Hessian
 * 2 [sum u D D^T - (sum u D)(sum u D)^T / sum u]: a common skew takes one degree of freedom
 * from J3 and nothing else.
 *
 *   static double work[EIGCAL_COST_SKEW_WORK_DOUBLES(8, 220)];
 *   double j3, dbar, grad[8], hess[64];
 *   eigcal_cost_skew_eval(&m, &L, EIGCAL_USE_PIXEL_WEIGHTS, 1.0, 1, 0.0, &j3, &dbar, grad, hess,
 *                         work, sizeof work / sizeof work[0]);
 *   skew_deg = acos(dbar) * 180 / pi - 90;
 *
 * No heap, no stdio, no globals.
 */
#ifndef EIGCAL_COST_SKEW_H
#define EIGCAL_COST_SKEW_H

#include <stddef.h>
#include "eigcal/cost.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Doubles of workspace for P parameters and nlines lines (groups never outnumber lines). */
#define EIGCAL_COST_SKEW_WORK_DOUBLES(P, NLINES) (2u * (size_t)(NLINES) * (4u + 3u * (size_t)(P)) + 8u)
size_t eigcal_cost_skew_work_doubles(int nparams, int nlines);

/* Evaluate J3s / gamma3 at model m. use: only EIGCAL_USE_PIXEL_WEIGHTS is read (the lines'
 * planes weighted as in J1). profile: 1 to take t = dbar, 0 to use cos_target. j3 (optional):
 * the unweighted J3s. cos_mean (optional): dbar. grad (P) and hess (P x P, row-major), both
 * optional, of J3s / gamma3. Pairs whose groups lack a direction (fewer than 2 lines, or
 * coincident lines) are left out, as in eigcal_cost_eval. Returns EIGCAL_OK, EIGCAL_EINVAL
 * (bad lines, gamma3 <= 0, |cos_target| > 1), EIGCAL_EDATA (no pair has two directions),
 * EIGCAL_EDOMAIN (a point off the valid branch), EIGCAL_ENONFINITE, EIGCAL_ENOMEM (work_len
 * too small). */
int eigcal_cost_skew_eval(const struct eigcal_model *m, const struct eigcal_lines *L, unsigned use,
                          double gamma3, int profile, double cos_target, double *j3, double *cos_mean,
                          double *grad, double *hess, double *work, size_t work_len);

#ifdef __cplusplus
}
#endif
#endif
