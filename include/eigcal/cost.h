/*
 * eigcal/cost.h: the three eigenvalue costs of Kanatani (2013) and their derivatives.
 *
 *   J1 = sum over lines k of lambda_min(M_k),   M_k = sum_a m_a m_a^T       (eq. 14, 15)
 *   J2 = sum over groups g of mu_min(N_g),      N_g = sum_{k in g} n_k n_k^T (eq. 34, 35)
 *   J3 = sum over orthogonal pairs (l_g . l_g')^2                          (eq. 39)
 *
 * with analytic gradients (eqs. 21, 36, 40) and the paper's Gauss-Newton-type Hessians
 * (eqs. 32, 37, 42), combined as J = J1/gamma1 + J2/gamma2 + J3/gamma3 (eq. 43) over the
 * chosen subset of constraints. m_a are incident rays of eigcal/model.h, n_k the unit
 * normals of the planes through the lens centre and each line, l_g the common direction
 * of a parallel group.
 *
 *   struct eigcal_lines L = { xy, line_start, line_group, ortho, nlines, ngroups, northo };
 *   static double work[EIGCAL_COST_WORK_DOUBLES(8, 220)];
 *   double j[3], total, grad[8], hess[64], gamma[3] = {1, 1, 1};
 *   eigcal_cost_eval(&m, &L, EIGCAL_USE_ALL, gamma, j, &total, grad, hess,
 *                    work, sizeof work / sizeof work[0]);
 */
#ifndef EIGCAL_COST_H
#define EIGCAL_COST_H

#include <stddef.h>
#include "eigcal/model.h"

#ifdef __cplusplus
extern "C" {
#endif

/* A non-owning view of a set of image lines.
 * Line k has points xy[2*i], xy[2*i+1] for i in [line_start[k], line_start[k+1]).
 * line_group[k] is a group index in 0..ngroups-1 or -1 (collinearity only); may be NULL
 * (no groups). ortho holds northo pairs of group indices (ortho[2*p], ortho[2*p+1]). */
struct eigcal_lines {
    const double *xy;
    const int *line_start; /* nlines + 1 entries, non-decreasing, line_start[0] = 0 */
    const int *line_group; /* nlines entries or NULL */
    const int *ortho;      /* 2 * northo entries or NULL */
    int nlines;
    int ngroups;
    int northo;
    /* Optional statistical weights (NULL: all 1): line_weight[k] multiplies line k's normal
     * in its group's moment matrix N_g (eq. 34), ortho_weight[p] pair p's term of J3 (eq.
     * 39). eigcal_cost_stat_weights computes the inverse variances. */
    const double *line_weight;
    const double *ortho_weight;
};

/* Which constraints a cost uses (bit mask). */
enum eigcal_constraint {
    EIGCAL_USE_COLLINEAR = 1,
    EIGCAL_USE_PARALLEL = 2,
    EIGCAL_USE_ORTHO = 4,
    EIGCAL_USE_ALL = 7,
    /* Not a constraint but a variant of J1: each ray's term is weighted by the pixel
     * weight of eigcal_model_ray_weight, so that J1 sums squared pixel distances instead
     * of squared angles. The paper's plain eq. (15) lets the noise part of J1 shrink as
     * the rays spread (larger f), which biases f upwards by a fixed fraction however many
     * points there are (measured: +0.35% at 0.3 px noise); the weighted form keeps the
     * noise part near its constant expectation. eigcal_lm_options_default() sets it. */
    EIGCAL_USE_PIXEL_WEIGHTS = 8
};

/* Doubles of workspace eigcal_cost_eval needs for P parameters and nlines lines (groups
 * never outnumber lines): a record per line and per group, P scratch, and the lines sorted
 * by group (so that the cost stays linear in the lines). The macro is for static arrays;
 * the function is the same number. */
#define EIGCAL_COST_WORK_DOUBLES(P, NLINES) ((size_t)(NLINES) * (38u + 10u * (size_t)(P)) + 17u)
size_t eigcal_cost_work_doubles(int nparams, int nlines);

/* Check a line set: offsets in range, groups and pairs valid, coordinates finite, at least
 * 3 points per line. Returns EIGCAL_OK, EIGCAL_EINVAL (naming nothing: the host readers
 * give the detailed messages) or EIGCAL_ENONFINITE. */
int eigcal_lines_check(const struct eigcal_lines *L);

/* Evaluate the costs at model m.
 * use: mask of enum eigcal_constraint. gamma: the weights of eq. (43) (a term whose weight
 * is not positive is left out). j (3, optional): the unweighted J1, J2, J3 (zero for terms
 * not in use). total (optional): the weighted sum. grad (P, optional) and hess (P x P,
 * row-major, optional): of the weighted sum; the Hessian needs the gradient's work, so
 * asking for hess without grad is allowed but costs the same.
 * Returns EIGCAL_OK, EIGCAL_EDOMAIN when a point falls outside the model's valid branch,
 * EIGCAL_ENONFINITE, EIGCAL_ENOMEM when work_len is too small, EIGCAL_EDATA when a line's
 * rays are degenerate (all points on one ray). Groups with fewer than 2 lines (or whose
 * lines coincide) have no direction and are left out of J2 and J3. */
int eigcal_cost_eval(const struct eigcal_model *m, const struct eigcal_lines *L, unsigned use,
                     const double gamma[3], double j[3], double *total, double *grad,
                     double *hess, double *work, size_t work_len);

/* Inverse-variance weights for J2 and J3 at model m, for point noise of variance sigma2
 * (px^2 with EIGCAL_USE_PIXEL_WEIGHTS in use, else squared angle): line_weight (nlines)
 * = 1 / Var(l_g . n_k), propagated from the points through the line fit; ortho_weight
 * (northo) = 1 / Var(l_a . l_b) through the group fits. With them, J1 / sigma2, J2 and J3
 * are sums of residuals of unit variance, so gamma = (sigma2, 1, 1) weighs them by the
 * information they carry. work as for eigcal_cost_eval. */
int eigcal_cost_stat_weights(const struct eigcal_model *m, const struct eigcal_lines *L, unsigned use,
                             double sigma2, double *line_weight, double *ortho_weight,
                             double *work, size_t work_len);

/* Per-line figures for diagnostics and reports. */
struct eigcal_line_stat {
    int npoints;
    double lambda_min;   /* the line's term of J1 */
    double rms_angle;    /* sqrt(lambda_min / npoints): RMS ray-to-plane angle, rad */
    double span;         /* angle between the extreme rays of the line, rad */
    double axis_angle;   /* angle between the line's plane and the optical axis, rad:
                            near 0 the line passes near the principal point and its image
                            is straight whatever the lens, so it carries no radial data */
    double theta_min, theta_max; /* incidence angles the line covers, rad */
    double normal[3];    /* unit normal n_k */
};

/* The moment matrix S = sum_i w_i m_i m_i^T (row-major, symmetric) of the rays m_i of line k,
 * w_i the pixel weights of eigcal_model_ray_weight when pixel_weights is nonzero, else 1:
 * the matrix whose smallest eigenvalue is the line's term of J1 (eq. 15). A point farther
 * than r_max px from the principal point gives EIGCAL_EDOMAIN (INFINITY: no such test);
 * otherwise the codes of eigcal_model_ray. No checks of m, L or k (the callers' job). */
int eigcal_cost_line_moment(const struct eigcal_model *m, const struct eigcal_lines *L, int k,
                            int pixel_weights, double r_max, double S[9]);

/* Fill stats[k] for every line. EIGCAL_EDOMAIN if a point is off the valid branch. */
int eigcal_cost_line_stats(const struct eigcal_model *m, const struct eigcal_lines *L,
                           struct eigcal_line_stat *stats);

#ifdef __cplusplus
}
#endif
#endif
