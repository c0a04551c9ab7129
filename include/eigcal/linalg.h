/*
 * eigcal/linalg.h: small dense linear algebra for the optimiser (n up to EIGCAL_MAX_PARAMS).
 *
 *   double A[4] = {4, 2, 2, 3}, b[2] = {1, 2};
 *   if (eigcal_chol_solve(2, A, b) == EIGCAL_OK) ...   // b now holds x with A x = b
 *
 * Matrices are row-major n x n; nothing is allocated.
 */
#ifndef EIGCAL_LINALG_H
#define EIGCAL_LINALG_H

#include "eigcal/status.h"

#ifdef __cplusplus
extern "C" {
#endif

/* In-place Cholesky factorisation A = L L^T of a symmetric positive definite matrix (lower
 * triangle of A receives L; the strict upper triangle is left alone). Returns
 * EIGCAL_ESINGULAR when a pivot is not positive (relative to the largest diagonal entry
 * times n * eps), EIGCAL_ENONFINITE on NaN, EIGCAL_EINVAL for n out of 1..64. */
int eigcal_chol_factor(int n, double *A);
/* Solve L L^T x = b with the factor from eigcal_chol_factor; b is overwritten by x. */
void eigcal_chol_backsolve(int n, const double *L, double *b);
/* Factor A (destroyed) and solve A x = b (b overwritten). */
int eigcal_chol_solve(int n, double *A, double *b);
/* The inverse of a symmetric positive definite matrix: A is overwritten by its inverse.
 * tmp needs 2 n doubles. */
int eigcal_chol_inverse(int n, double *A, double *tmp);

/* Eigen-decomposition of a symmetric n x n matrix by cyclic Jacobi rotations: w ascending,
 * eigenvectors in the columns of V. A is destroyed. For diagnostics (condition numbers,
 * weak parameter directions); n up to 64. Returns EIGCAL_ENOCONV after 100 sweeps. */
int eigcal_sym_eig(int n, double *A, double *w, double *V);

#ifdef __cplusplus
}
#endif
#endif
