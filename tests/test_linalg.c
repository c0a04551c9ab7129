/*
 * test_linalg.c: Cholesky factor, solve and inverse, and the Jacobi eigensolver of
 * eigcal/linalg.h, by properties and against LAPACKE_dsyev.
 *
 * Random SPD matrices are A = B B^T + n I with B uniform in [-1, 1] (condition number below
 * about 3 for n <= 16); random symmetric matrices have entries uniform in [-1, 1]. Norms are
 * Frobenius for matrices and 2-norms for vectors; errors are accumulated in long double so
 * that measuring adds almost nothing. Bounds:
 *   ||A x - b|| <= 1e-12 ||A|| ||x||,  ||x - x_true|| <= 1e-12 ||x_true||,
 *   ||L L^T - A|| <= 1e-13 ||A||,  ||A A^-1 - I|| <= 1e-12,
 *   |w_j - w_j(dsyev)| <= 1e-12 ||A||,  ||V^T V - I|| <= 1e-12,  ||A V - V W|| <= 1e-12 ||A||.
 */
#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <cmocka.h>

#include <lapacke.h>

#include "eigcal/linalg.h"
#include "rng.h"

#define NMAX 64      /* the largest n the solvers accept */
#define N_TEST 16    /* random matrices of n = 1..N_TEST */
#define N_EACH 200   /* random matrices per n */

/* ---- fixed-seed PRNG (splitmix64, rng.h) ---- */

/* Uniform in [-1, 1). */
static double rng_sym(struct tu_splitmix *g)
{
    return (double)(tu_splitmix_next(g) >> 11) * (2.0 / 9007199254740992.0) - 1.0;
}

/* ---- matrices ---- */

/* A = B B^T + n I, B n x n uniform in [-1, 1]. */
static void random_spd(struct tu_splitmix *g, int n, double *A)
{
    double B[NMAX * NMAX];
    int i, j, k;
    for (i = 0; i < n * n; i++) B[i] = rng_sym(g);
    for (i = 0; i < n; i++)
        for (j = 0; j <= i; j++) {
            double s = i == j ? (double)n : 0.0;
            for (k = 0; k < n; k++) s += B[i * n + k] * B[j * n + k];
            A[i * n + j] = A[j * n + i] = s;
        }
}

static void random_symmetric(struct tu_splitmix *g, int n, double *A)
{
    int i, j;
    for (i = 0; i < n; i++)
        for (j = 0; j <= i; j++) A[i * n + j] = A[j * n + i] = rng_sym(g);
}

static double frobenius(int n, const double *A)
{
    long double s = 0.0L;
    int i;
    for (i = 0; i < n * n; i++) s += (long double)A[i] * A[i];
    return (double)sqrtl(s);
}

static double vec_norm(int n, const double *x)
{
    long double s = 0.0L;
    int i;
    for (i = 0; i < n; i++) s += (long double)x[i] * x[i];
    return (double)sqrtl(s);
}

/* ||A x - b||. */
static double residual(int n, const double *A, const double *x, const double *b)
{
    long double s = 0.0L;
    int i, k;
    for (i = 0; i < n; i++) {
        long double r = -(long double)b[i];
        for (k = 0; k < n; k++) r += (long double)A[i * n + k] * x[k];
        s += r * r;
    }
    return (double)sqrtl(s);
}

/* ---- Cholesky ---- */

/* chol_solve recovers a known x on random SPD matrices, n = 1..16, with a small residual. */
static void test_chol_solve_random_spd(void **state)
{
    struct tu_splitmix g = {21u};
    double A[NMAX * NMAX], F[NMAX * NMAX], x0[NMAX], b[NMAX], x[NMAX];
    double worst_res = 0.0, worst_err = 0.0;
    int n, l, i;
    (void)state;
    for (n = 1; n <= N_TEST; n++)
        for (l = 0; l < N_EACH; l++) {
            double res, err;
            random_spd(&g, n, A);
            for (i = 0; i < n; i++) x0[i] = rng_sym(&g);
            for (i = 0; i < n; i++) {
                long double s = 0.0L;
                int k;
                for (k = 0; k < n; k++) s += (long double)A[i * n + k] * x0[k];
                b[i] = (double)s;
            }
            memcpy(F, A, sizeof(double) * (size_t)(n * n));
            memcpy(x, b, sizeof(double) * (size_t)n);
            assert_int_equal(eigcal_chol_solve(n, F, x), EIGCAL_OK);
            res = residual(n, A, x, b) / (frobenius(n, A) * vec_norm(n, x));
            for (i = 0; i < n; i++) x0[i] -= x[i];
            err = vec_norm(n, x0) / vec_norm(n, x);
            if (res > worst_res) worst_res = res;
            if (err > worst_err) worst_err = err;
            assert_true(res <= 1e-12);
            assert_true(err <= 1e-12);
        }
    print_message("  chol_solve, %d matrices: ||Ax-b||/(||A|| ||x||) %.3g, ||x - x_true||/||x|| "
                  "%.3g\n", N_TEST * N_EACH, worst_res, worst_err);
}

/* L L^T = A with the strict upper triangle untouched; backsolve solves with the factor. */
static void test_chol_factor_reconstructs_matrix(void **state)
{
    struct tu_splitmix g = {22u};
    double A[NMAX * NMAX], F[NMAX * NMAX], b[NMAX], x[NMAX], worst = 0.0;
    int n, l, i, j, k;
    (void)state;
    for (n = 1; n <= N_TEST; n++)
        for (l = 0; l < 50; l++) {
            long double e = 0.0L;
            random_spd(&g, n, A);
            memcpy(F, A, sizeof(double) * (size_t)(n * n));
            for (i = 0; i < n; i++)
                for (j = i + 1; j < n; j++) F[i * n + j] = 1000.0 + (double)(i * n + j);
            assert_int_equal(eigcal_chol_factor(n, F), EIGCAL_OK);
            for (i = 0; i < n; i++) {
                assert_true(F[i * n + i] > 0.0);
                for (j = i + 1; j < n; j++)
                    assert_true(F[i * n + j] == 1000.0 + (double)(i * n + j));
            }
            for (i = 0; i < n; i++)
                for (j = 0; j <= i; j++) {
                    long double s = -(long double)A[i * n + j];
                    for (k = 0; k <= j; k++) s += (long double)F[i * n + k] * F[j * n + k];
                    e += (i == j ? 1.0L : 2.0L) * s * s;
                }
            e = sqrtl(e) / frobenius(n, A);
            if ((double)e > worst) worst = (double)e;
            assert_true(e <= 1e-13L);
            for (k = 0; k < 3; k++) {
                for (i = 0; i < n; i++) b[i] = x[i] = rng_sym(&g);
                eigcal_chol_backsolve(n, F, x);
                assert_true(residual(n, A, x, b) <= 1e-12 * frobenius(n, A) * vec_norm(n, x));
            }
        }
    print_message("  chol_factor: ||L L^T - A||/||A|| %.3g\n", worst);
}

/* The header example: A = [4 2; 2 3], b = (1, 2) gives x = (-1/8, 3/4). */
static void test_chol_solve_header_example(void **state)
{
    double A[4] = {4, 2, 2, 3}, b[2] = {1, 2};
    (void)state;
    assert_int_equal(eigcal_chol_solve(2, A, b), EIGCAL_OK);
    assert_true(fabs(b[0] + 0.125) <= 1e-15);
    assert_true(fabs(b[1] - 0.75) <= 1e-15);
}

/* Singular, indefinite and below-tolerance (n eps dmax) matrices give EIGCAL_ESINGULAR. */
static void test_chol_factor_singular_and_indefinite(void **state)
{
    struct tu_splitmix g = {23u};
    double ones[4] = {1, 1, 1, 1};
    double rank1[9] = {1, 2, 3, 2, 4, 6, 3, 6, 9};
    double rank2[9] = {2, 1, 1, 1, 2, -1, 1, -1, 2}; /* eigenvalues 3, 3, 0 */
    double zero[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0};
    double indef[4] = {1, 2, 2, 1};
    double negdef[4] = {-1, 0, 0, -2};
    double diag[9] = {1, 0, 0, 0, -1, 0, 0, 0, 1};
    double tiny[4] = {1, 0, 0, 1e-17}, small[4] = {1, 0, 0, 1e-14};
    double near[4] = {1, 1, 1, 1.0 + DBL_EPSILON}; /* pivot eps < 2 eps */
    double A[NMAX * NMAX];
    int n;
    (void)state;
    assert_int_equal(eigcal_chol_factor(2, ones), EIGCAL_ESINGULAR);
    assert_int_equal(eigcal_chol_factor(3, rank1), EIGCAL_ESINGULAR);
    assert_int_equal(eigcal_chol_factor(3, rank2), EIGCAL_ESINGULAR);
    assert_int_equal(eigcal_chol_factor(3, zero), EIGCAL_ESINGULAR);
    assert_int_equal(eigcal_chol_factor(2, indef), EIGCAL_ESINGULAR);
    assert_int_equal(eigcal_chol_factor(2, negdef), EIGCAL_ESINGULAR);
    assert_int_equal(eigcal_chol_factor(3, diag), EIGCAL_ESINGULAR);
    assert_int_equal(eigcal_chol_factor(2, tiny), EIGCAL_ESINGULAR);
    assert_int_equal(eigcal_chol_factor(2, near), EIGCAL_ESINGULAR);
    assert_int_equal(eigcal_chol_factor(2, small), EIGCAL_OK);
    assert_true(fabs(small[3] - 1e-7) <= 1e-22);
    for (n = 2; n <= N_TEST; n++) {
        /* indefinite: an SPD matrix with one diagonal entry made negative */
        random_spd(&g, n, A);
        A[(n - 1) * n + (n - 1)] = -1.0;
        assert_int_equal(eigcal_chol_factor(n, A), EIGCAL_ESINGULAR);
    }
    assert_int_equal(eigcal_chol_solve(2, indef, ones), EIGCAL_ESINGULAR);
}

/* Exactly singular integer Gram matrices: rejected, or accepted with a rounding-level pivot. */
static void test_chol_factor_rank_deficient_random(void **state)
{
    /* B B^T with B an integer n x (n-1) matrix, so A is exact and exactly singular. Rounding
     * leaves the last pivot at up to ~1e5 n eps dmax, so the documented tolerance (n eps dmax)
     * does not always see it; an accepted factor must still show a pivot^2 <= 1e-8 dmax. The
     * acceptance rate is printed. */
    struct tu_splitmix g = {30u};
    double A[NMAX * NMAX], B[NMAX * NMAX], worst = 0.0;
    int n, l, i, j, k, accepted = 0, total = 0;
    (void)state;
    for (n = 2; n <= N_TEST; n++)
        for (l = 0; l < 100; l++) {
            double dmax = 0.0, pmin = HUGE_VAL;
            int rc;
            for (i = 0; i < n; i++)
                for (k = 0; k < n - 1; k++)
                    B[i * n + k] = (double)((int)(tu_splitmix_next(&g) % 7) - 3);
            for (i = 0; i < n; i++)
                for (j = 0; j < n; j++) {
                    double s = 0.0;
                    for (k = 0; k < n - 1; k++) s += B[i * n + k] * B[j * n + k];
                    A[i * n + j] = s;
                }
            for (i = 0; i < n; i++)
                if (A[i * n + i] > dmax) dmax = A[i * n + i];
            rc = eigcal_chol_factor(n, A);
            total++;
            if (rc == EIGCAL_ESINGULAR) continue;
            assert_int_equal(rc, EIGCAL_OK);
            accepted++;
            for (i = 0; i < n; i++)
                if (A[i * n + i] * A[i * n + i] < pmin) pmin = A[i * n + i] * A[i * n + i];
            pmin /= dmax;
            if (pmin / ((double)n * DBL_EPSILON) > worst) worst = pmin / ((double)n * DBL_EPSILON);
            if (!(pmin <= 1e-8))
                print_message("n = %d: accepted, smallest pivot^2 %.3g dmax\n", n, pmin);
            assert_true(pmin <= 1e-8);
        }
    print_message("  rank n-1 integer Gram matrices: %d of %d accepted as SPD, smallest pivot^2 "
                  "up to %.3g n eps dmax\n", accepted, total, worst);
}

/* NaN or infinite entries give EIGCAL_ENONFINITE; n outside 1..64 gives EIGCAL_EINVAL. */
static void test_chol_factor_nonfinite_and_bad_size(void **state)
{
    struct tu_splitmix g = {24u};
    double A[NMAX * NMAX], F[NMAX * NMAX], b[NMAX];
    int n, i;
    (void)state;
    for (n = 1; n <= N_TEST; n++) {
        random_spd(&g, n, A);
        memcpy(F, A, sizeof(double) * (size_t)(n * n));
        F[(n / 2) * n + n / 2] = NAN;
        assert_int_equal(eigcal_chol_factor(n, F), EIGCAL_ENONFINITE);
        memcpy(F, A, sizeof(double) * (size_t)(n * n));
        F[(n - 1) * n + (n - 1)] = INFINITY;
        assert_int_equal(eigcal_chol_factor(n, F), EIGCAL_ENONFINITE);
        if (n > 1) {
            memcpy(F, A, sizeof(double) * (size_t)(n * n));
            F[(n - 1) * n + 0] = NAN; /* lower triangle, last row */
            assert_int_equal(eigcal_chol_factor(n, F), EIGCAL_ENONFINITE);
            memcpy(F, A, sizeof(double) * (size_t)(n * n));
            F[1 * n + 0] = NAN;
            assert_int_equal(eigcal_chol_factor(n, F), EIGCAL_ENONFINITE);
        }
        memcpy(F, A, sizeof(double) * (size_t)(n * n));
        for (i = 0; i < n; i++) b[i] = 1.0;
        b[n - 1] = NAN;
        assert_int_equal(eigcal_chol_solve(n, F, b), EIGCAL_ENONFINITE);
    }
    assert_int_equal(eigcal_chol_factor(0, A), EIGCAL_EINVAL);
    assert_int_equal(eigcal_chol_factor(-3, A), EIGCAL_EINVAL);
    assert_int_equal(eigcal_chol_factor(NMAX + 1, A), EIGCAL_EINVAL);
    assert_int_equal(eigcal_chol_factor(2, NULL), EIGCAL_EINVAL);
}

/* The largest size, n = 64, factors and solves. */
static void test_chol_solve_largest_size(void **state)
{
    struct tu_splitmix g = {25u};
    double A[NMAX * NMAX], F[NMAX * NMAX], b[NMAX], x[NMAX];
    int i;
    (void)state;
    random_spd(&g, NMAX, A);
    memcpy(F, A, sizeof F);
    for (i = 0; i < NMAX; i++) b[i] = x[i] = rng_sym(&g);
    assert_int_equal(eigcal_chol_solve(NMAX, F, x), EIGCAL_OK);
    assert_true(residual(NMAX, A, x, b) <= 1e-12 * frobenius(NMAX, A) * vec_norm(NMAX, x));
}

/* chol_inverse: A A^-1 = I (1e-12), symmetric, within 2 n doubles of tmp; singular fails. */
static void test_chol_inverse_random_spd(void **state)
{
    struct tu_splitmix g = {26u};
    double A[NMAX * NMAX], X[NMAX * NMAX], tmp[2 * NMAX + 4], worst = 0.0;
    double ones[4] = {1, 1, 1, 1};
    int n, l, i, j, k;
    (void)state;
    for (n = 1; n <= N_TEST; n++)
        for (l = 0; l < N_EACH; l++) {
            long double e = 0.0L;
            random_spd(&g, n, A);
            memcpy(X, A, sizeof(double) * (size_t)(n * n));
            for (i = 0; i < 4; i++) tmp[2 * n + i] = -7.0;
            assert_int_equal(eigcal_chol_inverse(n, X, tmp), EIGCAL_OK);
            for (i = 0; i < 4; i++) assert_true(tmp[2 * n + i] == -7.0);
            for (i = 0; i < n; i++)
                for (j = 0; j < n; j++) {
                    long double s = i == j ? -1.0L : 0.0L;
                    assert_true(X[i * n + j] == X[j * n + i]);
                    for (k = 0; k < n; k++) s += (long double)A[i * n + k] * X[k * n + j];
                    e += s * s;
                }
            e = sqrtl(e);
            if ((double)e > worst) worst = (double)e;
            assert_true(e <= 1e-12L);
        }
    /* a 2x2 by hand: [4 2; 2 3]^-1 = [3 -2; -2 4] / 8 */
    X[0] = 4; X[1] = 2; X[2] = 2; X[3] = 3;
    assert_int_equal(eigcal_chol_inverse(2, X, tmp), EIGCAL_OK);
    assert_true(fabs(X[0] - 0.375) <= 1e-15 && fabs(X[1] + 0.25) <= 1e-15);
    assert_true(fabs(X[2] + 0.25) <= 1e-15 && fabs(X[3] - 0.5) <= 1e-15);
    assert_int_equal(eigcal_chol_inverse(2, ones, tmp), EIGCAL_ESINGULAR);
    print_message("  chol_inverse, %d matrices: ||A A^-1 - I|| %.3g\n", N_TEST * N_EACH, worst);
}

/* ---- symmetric eigensolver ---- */

struct eig_worst {
    double eig, orth, res; /* relative as in the file comment */
};

/* Solve a copy of the symmetric A and check w, V against dsyev and by properties. */
static void check_sym_eig(int n, const double *A, struct eig_worst *wst)
{
    double a[NMAX * NMAX], w[NMAX], V[NMAX * NMAX], wl[NMAX], nrm = frobenius(n, A);
    long double eig = 0.0L, orth = 0.0L, res = 0.0L;
    int i, j, k;
    lapack_int info;
    memcpy(a, A, sizeof(double) * (size_t)(n * n));
    assert_int_equal(eigcal_sym_eig(n, a, w, V), EIGCAL_OK);
    memcpy(a, A, sizeof(double) * (size_t)(n * n));
    info = LAPACKE_dsyev(LAPACK_ROW_MAJOR, 'N', 'U', n, a, n, wl);
    assert_int_equal(info, 0);
    for (j = 0; j < n; j++) {
        long double d = fabsl((long double)w[j] - wl[j]);
        if (d > eig) eig = d;
        if (j > 0) assert_true(w[j - 1] <= w[j]);
    }
    for (i = 0; i < n; i++)
        for (j = 0; j < n; j++) {
            long double s = i == j ? -1.0L : 0.0L, r = -(long double)w[j] * V[i * n + j];
            for (k = 0; k < n; k++) {
                s += (long double)V[k * n + i] * V[k * n + j];
                r += (long double)A[i * n + k] * V[k * n + j];
            }
            orth += s * s;
            res += r * r;
        }
    if (nrm > 0.0) {
        eig /= nrm;
        res = sqrtl(res) / nrm;
    } else {
        res = sqrtl(res);
    }
    orth = sqrtl(orth);
    if (!(eig <= 1e-12L && orth <= 1e-12L && res <= 1e-12L))
        print_message("sym_eig n = %d: eigenvalues %.3g, orthonormality %.3g, residual %.3g\n",
                      n, (double)eig, (double)orth, (double)res);
    assert_true(eig <= 1e-12L);
    assert_true(orth <= 1e-12L);
    assert_true(res <= 1e-12L);
    if ((double)eig > wst->eig) wst->eig = (double)eig;
    if ((double)orth > wst->orth) wst->orth = (double)orth;
    if ((double)res > wst->res) wst->res = (double)res;
}

/* sym_eig against dsyev on random symmetric matrices, n = 1..16. */
static void test_sym_eig_random_symmetric(void **state)
{
    struct tu_splitmix g = {27u};
    struct eig_worst wst = {0, 0, 0};
    double A[NMAX * NMAX];
    int n, l;
    (void)state;
    for (n = 1; n <= N_TEST; n++)
        for (l = 0; l < N_EACH; l++) {
            random_symmetric(&g, n, A);
            check_sym_eig(n, A, &wst);
        }
    print_message("  sym_eig, %d random matrices: eigenvalues vs dsyev %.3g, ||V'V - I|| %.3g, "
                  "||AV - VW|| %.3g\n", N_TEST * N_EACH, wst.eig, wst.orth, wst.res);
}

/* sym_eig on SPD matrices (the optimiser's use), on n = 64 and on scaled matrices. */
static void test_sym_eig_spd_large_and_scaled(void **state)
{
    static const double scales[] = {1e-100, 1e-20, 1e20, 1e100};
    struct tu_splitmix g = {28u};
    struct eig_worst wst = {0, 0, 0};
    double A[NMAX * NMAX];
    int n, l, s, i;
    (void)state;
    for (n = 1; n <= N_TEST; n++)
        for (l = 0; l < 20; l++) {
            random_spd(&g, n, A);
            check_sym_eig(n, A, &wst);
        }
    random_symmetric(&g, NMAX, A);
    check_sym_eig(NMAX, A, &wst);
    random_spd(&g, NMAX, A);
    check_sym_eig(NMAX, A, &wst);
    for (s = 0; s < (int)(sizeof scales / sizeof scales[0]); s++)
        for (n = 2; n <= N_TEST; n += 7) {
            random_symmetric(&g, n, A);
            for (i = 0; i < n * n; i++) A[i] *= scales[s];
            check_sym_eig(n, A, &wst);
        }
    print_message("  sym_eig, SPD, n = 64, scaled: eigenvalues %.3g, ||V'V - I|| %.3g, "
                  "||AV - VW|| %.3g\n", wst.eig, wst.orth, wst.res);
}

/* Degenerate cases: zero, identity, unsorted diagonal, repeated eigenvalues, [0 1; 1 0]. */
static void test_sym_eig_degenerate(void **state)
{
    struct tu_splitmix g = {29u};
    struct eig_worst wst = {0, 0, 0};
    double A[NMAX * NMAX], Q[NMAX * NMAX], d[NMAX], w[NMAX], V[NMAX * NMAX];
    double swap[4] = {0, 1, 1, 0};
    int n, i, j, k;
    (void)state;
    for (n = 1; n <= N_TEST; n++) {
        memset(A, 0, sizeof(double) * (size_t)(n * n));
        check_sym_eig(n, A, &wst);
        for (i = 0; i < n; i++) A[i * n + i] = 1.0;
        check_sym_eig(n, A, &wst);
        for (i = 0; i < n; i++) A[i * n + i] = (double)((i * 7) % n) - 0.5 * (double)n;
        memcpy(Q, A, sizeof(double) * (size_t)(n * n));
        assert_int_equal(eigcal_sym_eig(n, Q, w, V), EIGCAL_OK);
        for (i = 0; i + 1 < n; i++) assert_true(w[i] <= w[i + 1]);
        check_sym_eig(n, A, &wst);
        /* Q diag(d) Q^T with pairs of equal eigenvalues; Q orthonormal from dsyev */
        random_symmetric(&g, n, Q);
        assert_int_equal(LAPACKE_dsyev(LAPACK_ROW_MAJOR, 'V', 'U', n, Q, n, d), 0);
        for (i = 0; i < n; i++) d[i] = (double)(i / 2);
        for (i = 0; i < n; i++)
            for (j = 0; j <= i; j++) {
                double s = 0.0;
                for (k = 0; k < n; k++) s += Q[i * n + k] * d[k] * Q[j * n + k];
                A[i * n + j] = A[j * n + i] = s;
            }
        check_sym_eig(n, A, &wst);
    }
    assert_int_equal(eigcal_sym_eig(2, swap, w, V), EIGCAL_OK);
    assert_true(fabs(w[0] + 1.0) <= 1e-15 && fabs(w[1] - 1.0) <= 1e-15);
    print_message("  sym_eig, degenerate: eigenvalues %.3g, ||V'V - I|| %.3g, ||AV - VW|| %.3g\n",
                  wst.eig, wst.orth, wst.res);
}

/* sym_eig is right (or fails) at scales 1e-200..1e200, where squared entries under/overflow. */
static void test_sym_eig_extreme_scales(void **state)
{
    static const double scales[] = {1e-200, 1e-170, 1e155, 1e200};
    struct tu_splitmix g = {31u};
    struct eig_worst wst = {0, 0, 0};
    double A[NMAX * NMAX], w[2], V[4];
    int s, i, rc, wrong = 0;
    (void)state;
    for (s = 0; s < (int)(sizeof scales / sizeof scales[0]); s++) {
        A[0] = A[3] = 2.0 * scales[s];
        A[1] = A[2] = scales[s];
        rc = eigcal_sym_eig(2, A, w, V);
        if (rc == EIGCAL_OK && !(fabs(w[0] / scales[s] - 1.0) <= 1e-14 &&
                                 fabs(w[1] / scales[s] - 3.0) <= 1e-14)) {
            print_message("[2 1; 1 2] * %g: EIGCAL_OK with w = (%.17g, %.17g) * %g, expected "
                          "(1, 3)\n", scales[s], w[0] / scales[s], w[1] / scales[s], scales[s]);
            wrong++;
        }
    }
    assert_int_equal(wrong, 0);
    for (s = 0; s < (int)(sizeof scales / sizeof scales[0]); s++) {
        random_symmetric(&g, 5, A);
        for (i = 0; i < 25; i++) A[i] *= scales[s];
        check_sym_eig(5, A, &wst);
    }
}

/* NaN or infinite entries give EIGCAL_ENONFINITE; n outside 1..64 gives EIGCAL_EINVAL. */
static void test_sym_eig_nonfinite_and_bad_size(void **state)
{
    double A[9] = {1, 0, 0, 0, 2, 0, 0, 0, 3}, w[NMAX], V[NMAX * NMAX];
    (void)state;
    A[5] = NAN;
    assert_int_equal(eigcal_sym_eig(3, A, w, V), EIGCAL_ENONFINITE);
    A[5] = 0.0;
    A[0] = -INFINITY;
    assert_int_equal(eigcal_sym_eig(3, A, w, V), EIGCAL_ENONFINITE);
    assert_int_equal(eigcal_sym_eig(0, A, w, V), EIGCAL_EINVAL);
    assert_int_equal(eigcal_sym_eig(NMAX + 1, A, w, V), EIGCAL_EINVAL);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_chol_solve_header_example),
        cmocka_unit_test(test_chol_solve_random_spd),
        cmocka_unit_test(test_chol_factor_reconstructs_matrix),
        cmocka_unit_test(test_chol_factor_singular_and_indefinite),
        cmocka_unit_test(test_chol_factor_rank_deficient_random),
        cmocka_unit_test(test_chol_factor_nonfinite_and_bad_size),
        cmocka_unit_test(test_chol_solve_largest_size),
        cmocka_unit_test(test_chol_inverse_random_spd),
        cmocka_unit_test(test_sym_eig_random_symmetric),
        cmocka_unit_test(test_sym_eig_spd_large_and_scaled),
        cmocka_unit_test(test_sym_eig_degenerate),
        cmocka_unit_test(test_sym_eig_extreme_scales),
        cmocka_unit_test(test_sym_eig_nonfinite_and_bad_size),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
