/*
 * eigcal/eig3.h: closed-form eigen-decomposition of a symmetric 3x3 matrix.
 *
 *   double A[9] = {4, 1, 0,  1, 3, 0,  0, 0, 1}, w[3], V[9];
 *   if (eigcal_eig3_sym(A, w, V) == EIGCAL_OK) {
 *       // w[0] <= w[1] <= w[2]; column j of V (V[0*3+j], V[1*3+j], V[2*3+j]) is the unit
 *       // eigenvector of w[j]; V is orthogonal with det(V) = +1.
 *   }
 *
 * The solver shifts by the trace and scales by the largest entry, solves the characteristic
 * cubic by the trigonometric formula, takes eigenvectors from the best-conditioned cross
 * product of rows of (A - w I), and checks the result with a cheap residual and
 * orthogonality test; a failing test triggers a Jacobi refinement that always succeeds.
 * Accuracy (tested over 10^6 random and many degenerate matrices, scales 1e-150..1e+150):
 * ||A v - w v|| <= 64 eps ||A|| and ||V^T V - I|| <= 64 eps. The firmware configuration
 * (-DEIGCAL_SMALL, eigcal/eigcal.h) solves every matrix by the Jacobi rotations alone,
 * within the same bounds (test_eig3_small); its results differ from the host's in the last
 * bits.
 */
#ifndef EIGCAL_EIG3_H
#define EIGCAL_EIG3_H

#include "eigcal/status.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Eigenvalues w ascending and unit eigenvectors (columns of V, row-major) of the symmetric
 * 3x3 matrix A (row-major; only the upper triangle A[0],A[1],A[2],A[4],A[5],A[8] is read).
 * Returns EIGCAL_OK, or EIGCAL_ENONFINITE if A holds a NaN or infinity (w and V are then
 * set to NaN). Never allocates. A and V may not alias. */
int eigcal_eig3_sym(const double A[9], double w[3], double V[9]);

#ifdef __cplusplus
}
#endif
#endif
