/*
 * core/cost_internal.h: what the two cost files (cost.c, cost_skew.c) share inside the core
 * (not installed).
 */
#ifndef EIGCAL_CORE_COST_INTERNAL_H
#define EIGCAL_CORE_COST_INTERNAL_H

#include <math.h>

#include "eigcal/status.h"

static inline double dot3(const double *a, const double *b)
{
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

/* Column j of a row-major 3x3 matrix. */
static inline void col3(const double *V, int j, double *v)
{
    v[0] = V[j];
    v[1] = V[3 + j];
    v[2] = V[6 + j];
}

/* S += v n n^T for the symmetric 3x3 S (upper triangle; the caller mirrors it). */
static inline void moment_add(double S[9], double v, const double n[3])
{
    S[0] += v * n[0] * n[0];
    S[1] += v * n[0] * n[1];
    S[2] += v * n[0] * n[2];
    S[4] += v * n[1] * n[1];
    S[5] += v * n[1] * n[2];
    S[8] += v * n[2] * n[2];
}

/* The P x P Hessian's lower triangle from its upper one, then whether the gradient and the
 * Hessian (either may be NULL) are finite: EIGCAL_OK or EIGCAL_ENONFINITE. */
static inline int derivs_finish(int P, const double *grad, double *hess)
{
    int c, c2;
    if (hess)
        for (c = 0; c < P; c++)
            for (c2 = 0; c2 < c; c2++) hess[c * P + c2] = hess[c2 * P + c];
    if (grad)
        for (c = 0; c < P; c++)
            if (!isfinite(grad[c])) return EIGCAL_ENONFINITE;
    if (hess)
        for (c = 0; c < P * P; c++)
            if (!isfinite(hess[c])) return EIGCAL_ENONFINITE;
    return EIGCAL_OK;
}

#endif
