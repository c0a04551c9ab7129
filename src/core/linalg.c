/*
 * Small dense solvers for the optimiser. n is at most EIGCAL_MAX_PARAMS in practice
 * (the limit of 64 only bounds the stack use of the Jacobi sweep).
 */
#include <math.h>
#include <float.h>
#include "eigcal/linalg.h"

int eigcal_chol_factor(int n, double *A)
{
    double dmax = 0.0, tol;
    int i, j, k;
    if (n < 1 || n > 64 || !A) return EIGCAL_EINVAL;
    for (i = 0; i < n; i++) {
        if (!isfinite(A[i * n + i])) return EIGCAL_ENONFINITE;
        if (A[i * n + i] > dmax) dmax = A[i * n + i];
    }
    /* A pivot below this is indistinguishable from rounding in a matrix of this scale. */
    tol = dmax * (double)n * DBL_EPSILON;
    if (!(dmax > 0.0)) return EIGCAL_ESINGULAR;
    for (j = 0; j < n; j++) {
        double d = A[j * n + j];
        for (k = 0; k < j; k++) d -= A[j * n + k] * A[j * n + k];
        if (!isfinite(d)) return EIGCAL_ENONFINITE;
        if (!(d > tol)) return EIGCAL_ESINGULAR;
        d = sqrt(d);
        A[j * n + j] = d;
        for (i = j + 1; i < n; i++) {
            double s = A[i * n + j];
            for (k = 0; k < j; k++) s -= A[i * n + k] * A[j * n + k];
            A[i * n + j] = s / d;
        }
    }
    return EIGCAL_OK;
}

void eigcal_chol_backsolve(int n, const double *L, double *b)
{
    int i, k;
    for (i = 0; i < n; i++) {
        double s = b[i];
        for (k = 0; k < i; k++) s -= L[i * n + k] * b[k];
        b[i] = s / L[i * n + i];
    }
    for (i = n - 1; i >= 0; i--) {
        double s = b[i];
        for (k = i + 1; k < n; k++) s -= L[k * n + i] * b[k];
        b[i] = s / L[i * n + i];
    }
}

int eigcal_chol_solve(int n, double *A, double *b)
{
    int i, rc = eigcal_chol_factor(n, A);
    if (rc) return rc;
    eigcal_chol_backsolve(n, A, b);
    for (i = 0; i < n; i++)
        if (!isfinite(b[i])) return EIGCAL_ENONFINITE;
    return EIGCAL_OK;
}

#ifndef EIGCAL_SMALL /* used by the fit's reports only (see eigcal/linalg.h) */
int eigcal_chol_inverse(int n, double *A, double *tmp)
{
    /* Column j of the inverse solves L L^T x = e_j. The factor's diagonal is kept in
     * tmp[n..2n) because the inverse is gathered into the upper triangle including the
     * diagonal, which the later back-substitutions would otherwise read. */
    double *diag = tmp + n;
    int i, j, k, rc = eigcal_chol_factor(n, A);
    if (rc) return rc;
    for (i = 0; i < n; i++) diag[i] = A[i * n + i];
    for (j = n - 1; j >= 0; j--) {
        for (i = 0; i < n; i++) tmp[i] = (i == j) ? 1.0 : 0.0;
        for (i = 0; i < n; i++) {
            double s = tmp[i];
            for (k = 0; k < i; k++) s -= A[i * n + k] * tmp[k];
            tmp[i] = s / diag[i];
        }
        for (i = n - 1; i >= 0; i--) {
            double s = tmp[i];
            for (k = i + 1; k < n; k++) s -= A[k * n + i] * tmp[k];
            tmp[i] = s / diag[i];
        }
        /* rows i <= j of column j; the strict lower triangle (L) is untouched */
        for (i = 0; i <= j; i++) A[i * n + j] = tmp[i];
    }
    for (j = 0; j < n; j++)
        for (i = j + 1; i < n; i++) A[i * n + j] = A[j * n + i];
    return EIGCAL_OK;
}

int eigcal_sym_eig(int n, double *A, double *w, double *V)
{
    int i, j, k, sweep;
    if (n < 1 || n > 64) return EIGCAL_EINVAL;
    double amax = 0.0;
    for (i = 0; i < n * n; i++) {
        if (!isfinite(A[i])) return EIGCAL_ENONFINITE;
        if (fabs(A[i]) > amax) amax = fabs(A[i]);
    }
    /* Work on A / max|a_ij| so that the sums of squares of the convergence test neither
     * overflow nor underflow; the eigenvalues are scaled back at the end. */
    if (amax > 0.0)
        for (i = 0; i < n * n; i++) A[i] /= amax;
    for (i = 0; i < n; i++)
        for (j = 0; j < n; j++) V[i * n + j] = (i == j) ? 1.0 : 0.0;
    for (sweep = 0; sweep < 100; sweep++) {
        double off = 0.0, diag = 0.0;
        for (i = 0; i < n; i++) {
            diag += A[i * n + i] * A[i * n + i];
            for (j = i + 1; j < n; j++) off += A[i * n + j] * A[i * n + j];
        }
        if (off <= DBL_EPSILON * DBL_EPSILON * diag || off == 0.0) break;
        for (i = 0; i < n; i++) {
            for (j = i + 1; j < n; j++) {
                double apq = A[i * n + j], app, aqq, tau, t, c, s;
                if (apq == 0.0) continue;
                app = A[i * n + i];
                aqq = A[j * n + j];
                tau = (aqq - app) / (2.0 * apq);
                t = (tau >= 0.0 ? 1.0 : -1.0) / (fabs(tau) + sqrt(1.0 + tau * tau));
                c = 1.0 / sqrt(1.0 + t * t);
                s = t * c;
                for (k = 0; k < n; k++) {
                    double aki = A[k * n + i], akj = A[k * n + j];
                    A[k * n + i] = c * aki - s * akj;
                    A[k * n + j] = s * aki + c * akj;
                }
                for (k = 0; k < n; k++) {
                    double aik = A[i * n + k], ajk = A[j * n + k];
                    A[i * n + k] = c * aik - s * ajk;
                    A[j * n + k] = s * aik + c * ajk;
                }
                for (k = 0; k < n; k++) {
                    double vki = V[k * n + i], vkj = V[k * n + j];
                    V[k * n + i] = c * vki - s * vkj;
                    V[k * n + j] = s * vki + c * vkj;
                }
            }
        }
    }
    if (sweep == 100) return EIGCAL_ENOCONV;
    for (i = 0; i < n; i++) w[i] = A[i * n + i] * amax;
    /* Sort ascending, carrying the eigenvector columns. */
    for (i = 0; i < n; i++) {
        int m = i;
        for (j = i + 1; j < n; j++)
            if (w[j] < w[m]) m = j;
        if (m != i) {
            double t = w[i];
            w[i] = w[m];
            w[m] = t;
            for (k = 0; k < n; k++) {
                t = V[k * n + i];
                V[k * n + i] = V[k * n + m];
                V[k * n + m] = t;
            }
        }
    }
    return EIGCAL_OK;
}
#endif
