/*
 * test_eig3.c: the closed-form 3x3 symmetric eigensolver against LAPACKE_dsyev.
 *
 * Every matrix is checked by properties (residual, orthonormality, order, det +1) and by the
 * LAPACK oracle (eigenvalues). ||A|| is the Frobenius norm throughout, and the bounds are
 *   max_j ||A v_j - w_j v_j||_2 / ||A||_F <= 64 eps,   ||V^T V - I||_F <= 64 eps,
 *   |det V - 1| <= 64 eps,   max_j |w_j - w_j(dsyev)| / ||A||_F <= 64 eps.
 * The errors are measured in long double (x87 extended on x86-64), so the measurement itself
 * adds almost nothing and 1e+150 entries cannot overflow while squaring.
 * The lower triangle handed to the solver is always NaN: reading it would fail the test.
 *
 * The solver source is compiled into this test so that its Jacobi fallback (static) can be
 * tested on its own as well; the library's eig3.o is then not linked for this binary.
 * test_eig3_small is this file built with -DEIGCAL_SMALL: the firmware configuration's
 * solver (Jacobi alone) over the same families and bounds, without the closed form's cases.
 */
#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <cmocka.h>

#include <lapacke.h>

#define EIG3_BOTH_PATHS /* the scalar closed form too, to compare with the SSE2 lanes */
#include "core/eig3.c"
#include "rng.h"

#define EPS DBL_EPSILON
#define BOUND 64.0 /* in eps */
#define N_RANDOM 1000000 /* 10^5 when EIGCAL_QUICK is set (make sanitize) */
#define N_FAMILY 2000 /* matrices per degenerate family and scale */

static const double scales[] = {1e-150, 1e-75, 1.0, 1e75, 1e150};
#define N_SCALES ((int)(sizeof scales / sizeof scales[0]))

/* ---- fixed-seed PRNG: xoshiro256** seeded by splitmix64 (rng.h) ---- */

/* Uniform in [-1, 1). */
static double rng_sym(struct tu_xoshiro *r)
{
    return (double)(tu_xoshiro_next(r) >> 11) * (2.0 / 9007199254740992.0) - 1.0;
}

/* ---- matrix builders ---- */

static void random_symmetric(struct tu_xoshiro *r, double A[9])
{
    A[0] = rng_sym(r); A[1] = rng_sym(r); A[2] = rng_sym(r);
    A[4] = rng_sym(r); A[5] = rng_sym(r); A[8] = rng_sym(r);
    A[3] = A[1]; A[6] = A[2]; A[7] = A[5];
}

/* A random rotation from a uniformly distributed unit quaternion (rejection sampling). */
static void random_rotation(struct tu_xoshiro *r, double Q[9])
{
    double a, b, c, d, n;
    do {
        a = rng_sym(r); b = rng_sym(r); c = rng_sym(r); d = rng_sym(r);
        n = a * a + b * b + c * c + d * d;
    } while (n > 1.0 || n < 1e-4);
    n = 1.0 / sqrt(n);
    a *= n; b *= n; c *= n; d *= n;
    Q[0] = a * a + b * b - c * c - d * d;
    Q[1] = 2 * (b * c - a * d);
    Q[2] = 2 * (b * d + a * c);
    Q[3] = 2 * (b * c + a * d);
    Q[4] = a * a - b * b + c * c - d * d;
    Q[5] = 2 * (c * d - a * b);
    Q[6] = 2 * (b * d - a * c);
    Q[7] = 2 * (c * d + a * b);
    Q[8] = a * a - b * b - c * c + d * d;
}

/* A = Q diag(d) Q^T, exactly symmetric. */
static void rotated_diagonal(const double Q[9], const double d[3], double A[9])
{
    int i, j, k;
    for (i = 0; i < 3; ++i)
        for (j = i; j < 3; ++j) {
            double s = 0.0;
            for (k = 0; k < 3; ++k)
                s += Q[3 * i + k] * d[k] * Q[3 * j + k];
            A[3 * i + j] = A[3 * j + i] = s;
        }
}

static void scale_matrix(double A[9], double s)
{
    int i;
    for (i = 0; i < 9; ++i)
        A[i] *= s;
}

/* ---- the checker ---- */

struct worst {
    double res, orth, eig, det; /* in eps */
    long count;
};

static struct worst total;

/* Counts of matrices for which the closed form failed its own test (Jacobi fallback). */
static long n_checked, n_fallback, n_fallback_reported;

static void worst_merge(struct worst *into, const struct worst *w)
{
    if (w->res > into->res) into->res = w->res;
    if (w->orth > into->orth) into->orth = w->orth;
    if (w->eig > into->eig) into->eig = w->eig;
    if (w->det > into->det) into->det = w->det;
    into->count += w->count;
}

/* Print the worst errors of one family; merge != 0 adds them to the solver's total. */
static void worst_report(const char *what, struct worst *w, int merge)
{
    print_message("  %-28s %8ld matrices: residual %.2f eps, ||V'V-I|| %.2f eps, "
                  "eigenvalues vs dsyev %.2f eps, |det V - 1| %.2f eps", what, w->count,
                  w->res, w->orth, w->eig, w->det);
    if (merge)
        print_message("; %ld Jacobi fallbacks", n_fallback - n_fallback_reported);
    print_message("\n");
    n_fallback_reported = n_fallback;
    if (merge)
        worst_merge(&total, w);
}

static void print_matrix(const char *why, const double A[9])
{
    print_message("%s: A = [%.17g %.17g %.17g; %.17g %.17g %.17g; %.17g %.17g %.17g]\n", why,
                  A[0], A[1], A[2], A[3], A[4], A[5], A[6], A[7], A[8]);
}

/* Check w, V (as returned for the symmetric A) and fold the errors into *wst. slack is an
 * absolute allowance on the residual and eigenvalue errors (subnormal spacing), else 0. */
static void check_result_slack(const double A[9], const double w[3], const double V[9],
                               double slack, struct worst *wst)
{
    long double nrm = 0.0L, res = 0.0L, orth = 0.0L, det, eig = 0.0L;
    double a[9], wl[3];
    int i, j, k;
    lapack_int info;

    for (i = 0; i < 9; ++i)
        nrm += (long double)A[i] * A[i];
    nrm = sqrtl(nrm);
    for (j = 0; j < 3; ++j) {
        long double r2 = 0.0L;
        for (i = 0; i < 3; ++i) {
            long double r = -(long double)w[j] * V[3 * i + j];
            for (k = 0; k < 3; ++k)
                r += (long double)A[3 * i + k] * V[3 * k + j];
            r2 += r * r;
        }
        r2 = sqrtl(r2) > slack ? sqrtl(r2) - slack : 0.0L;
        if (nrm > 0.0L && r2 / nrm > res)
            res = r2 / nrm;
        if (nrm == 0.0L && r2 > res) /* the zero matrix: w must be exactly 0 */
            res = r2;
    }
    for (i = 0; i < 3; ++i)
        for (j = 0; j < 3; ++j) {
            long double d = (i == j) ? -1.0L : 0.0L;
            for (k = 0; k < 3; ++k)
                d += (long double)V[3 * k + i] * V[3 * k + j];
            orth += d * d;
        }
    orth = sqrtl(orth);
    det = (long double)V[0] * ((long double)V[4] * V[8] - (long double)V[5] * V[7])
          - (long double)V[1] * ((long double)V[3] * V[8] - (long double)V[5] * V[6])
          + (long double)V[2] * ((long double)V[3] * V[7] - (long double)V[4] * V[6]);
    det = fabsl(det - 1.0L);

    memcpy(a, A, sizeof a);
    info = LAPACKE_dsyev(LAPACK_ROW_MAJOR, 'N', 'U', 3, a, 3, wl);
    assert_int_equal(info, 0);
    for (j = 0; j < 3; ++j) {
        long double e = fabsl((long double)w[j] - wl[j]);
        e = e > slack ? e - slack : 0.0L;
        e = nrm > 0.0L ? e / nrm : e;
        if (e > eig)
            eig = e;
    }

    res /= EPS; orth /= EPS; eig /= EPS; det /= EPS;
    if (!(res <= BOUND && orth <= BOUND && eig <= BOUND && det <= BOUND && w[0] <= w[1]
          && w[1] <= w[2])) {
        print_matrix("failing matrix", A);
        print_message("w = %.17g %.17g %.17g (dsyev %.17g %.17g %.17g); res %g orth %g eig %g "
                      "det %g (eps)\n", w[0], w[1], w[2], wl[0], wl[1], wl[2], (double)res,
                      (double)orth, (double)eig, (double)det);
    }
    assert_true(res <= BOUND);
    assert_true(orth <= BOUND);
    assert_true(eig <= BOUND);
    assert_true(det <= BOUND);
    assert_true(w[0] <= w[1] && w[1] <= w[2]);
    if ((double)res > wst->res) wst->res = (double)res;
    if ((double)orth > wst->orth) wst->orth = (double)orth;
    if ((double)eig > wst->eig) wst->eig = (double)eig;
    if ((double)det > wst->det) wst->det = (double)det;
    wst->count++;
}

static void check_result(const double A[9], const double w[3], const double V[9],
                         struct worst *wst)
{
    check_result_slack(A, w, V, 0.0, wst);
}

#ifdef EIGCAL_SMALL
/* test_eig3_small: the firmware configuration solves every matrix by Jacobi. */
#define closed_form_accepted(A) 0
#else
/* Replays the solver's normalisation and reports whether the closed form was accepted. On
 * x86-64 the solver's closed form is the SSE2 one (eig3_closed_lanes): it must return the
 * scalar closed form's verdict, eigenvalues and eigenvectors bit for bit, and the solver's
 * lanes entry (eig3_sym_lanes) the results of its scalar definition (eig3_sym_general). */
static int closed_form_accepted(const double A[9])
{
    double a[6] = {A[0], A[1], A[2], A[4], A[5], A[8]}, m, unit, lam[3], X[9];
    int k1, k2, ok;
    if (eig3_normalise(a, &k1, &m, &k2, &unit) < 2)
        return 1;
    ok = eig3_closed(a, unit, lam, X);
#if EIG3_LANES
    {
        double in[9], w[3], V[9], ws[3], Vs[9], lams[3], Xs[9];
        assert_int_equal(eig3_closed_scalar(a, unit, lams, Xs), ok);
        if (ok) { /* a rejected result is discarded (its NaNs may differ in sign) */
            assert_memory_equal(lam, lams, sizeof lam);
            assert_memory_equal(X, Xs, sizeof X);
        }
        memcpy(in, A, sizeof in);
        in[3] = in[6] = in[7] = NAN;
        assert_int_equal(eigcal_eig3_sym(in, w, V), eig3_sym_general(in, ws, Vs));
        assert_memory_equal(w, ws, sizeof w);
        assert_memory_equal(V, Vs, sizeof V);
    }
#endif
    return ok;
}
#endif

/* Solve A (lower triangle poisoned with NaN) and check the result. */
static void check_matrix(const double A[9], struct worst *wst)
{
    double in[9], w[3], V[9];
    int rc;
    memcpy(in, A, sizeof in);
    in[3] = in[6] = in[7] = NAN;
    rc = eigcal_eig3_sym(in, w, V);
    if (rc != EIGCAL_OK)
        print_matrix("solver failed", A);
    assert_int_equal(rc, EIGCAL_OK);
    check_result(A, w, V, wst);
    n_checked++;
    if (!closed_form_accepted(A))
        n_fallback++;
}

/* ---- random matrices ---- */

/* 10^6 random symmetric matrices with entries uniform in [-1, 1]. */
static void test_eig3_random_uniform(void **state)
{
    const char *quick = getenv("EIGCAL_QUICK");
    const long count = (quick != NULL && *quick != '\0' && strcmp(quick, "0") != 0)
                           ? N_RANDOM / 10 : N_RANDOM;
    struct tu_xoshiro r;
    struct worst wst = {0, 0, 0, 0, 0};
    double A[9];
    long n;
    (void)state;
    tu_xoshiro_seed(&r, 20130101u);
    for (n = 0; n < count; ++n) {
        random_symmetric(&r, A);
        check_matrix(A, &wst);
    }
    worst_report("random uniform [-1,1]", &wst, 1);
    assert_true(wst.count == count);
}

/* Random matrices at the scales 1e-150 .. 1e+150, and 1e-300 and 1e+300. */
static void test_eig3_random_scaled(void **state)
{
    static const double more[] = {1e-300, 1e300};
    struct tu_xoshiro r;
    struct worst wst = {0, 0, 0, 0, 0};
    double A[9];
    int s, n;
    (void)state;
    tu_xoshiro_seed(&r, 2u);
    for (s = 0; s < N_SCALES + 2; ++s)
        for (n = 0; n < 20000; ++n) {
            random_symmetric(&r, A);
            scale_matrix(A, s < N_SCALES ? scales[s] : more[s - N_SCALES]);
            check_matrix(A, &wst);
        }
    worst_report("random, scales 1e-300..1e300", &wst, 1);
}

/* Subnormal matrices (entries ~1e-310): the bounds hold up to 4 subnormal spacings, since
 * w itself cannot be represented more finely than that. */
static void test_eig3_subnormal_input(void **state)
{
    struct tu_xoshiro r;
    struct worst wst = {0, 0, 0, 0, 0};
    double A[9], in[9], w[3], V[9];
    int n;
    (void)state;
    tu_xoshiro_seed(&r, 10u);
    for (n = 0; n < 20000; ++n) {
        random_symmetric(&r, A);
        scale_matrix(A, (n & 1) ? 1e-310 : 1e-320);
        memcpy(in, A, sizeof in);
        in[3] = in[6] = in[7] = NAN;
        assert_int_equal(eigcal_eig3_sym(in, w, V), EIGCAL_OK);
        check_result_slack(A, w, V, 4.0 * nextafter(0.0, 1.0), &wst);
    }
    worst_report("subnormal (beyond 4 spacings)", &wst, 0);
}

/* ---- degenerate families, each at every scale ---- */

/* A family: count matrices from make(r, n, A) at every scale, checked and reported as what
 * (the generator's random stream seeded once with seed, as each family always was). */
static void check_family(const char *what, unsigned seed, int count,
                         void (*make)(struct tu_xoshiro *r, int n, double A[9]))
{
    struct tu_xoshiro r;
    struct worst wst = {0, 0, 0, 0, 0};
    double A[9];
    int s, n;
    tu_xoshiro_seed(&r, seed);
    for (s = 0; s < N_SCALES; ++s)
        for (n = 0; n < count; ++n) {
            make(&r, n, A);
            scale_matrix(A, scales[s]);
            check_matrix(A, &wst);
        }
    worst_report(what, &wst, 1);
}

static void make_diagonal(struct tu_xoshiro *r, int n, double A[9])
{
    double d[3];
    int kind = n % 5;
    d[0] = rng_sym(r); d[1] = rng_sym(r); d[2] = rng_sym(r);
    if (kind == 1) d[(n / 5) % 3] = d[(n / 5 + 1) % 3];
    if (kind == 2) d[1] = d[2] = d[0];
    if (kind == 3) d[(n / 5) % 3] = 0.0;
    if (kind == 4) d[(n / 5) % 3] = d[(n / 5 + 1) % 3] = 0.0;
    memset(A, 0, 9 * sizeof *A);
    A[0] = d[0]; A[4] = d[1]; A[8] = d[2];
}

/* Diagonal matrices with distinct, double, triple and zero entries in every order. */
static void test_eig3_diagonal_matrices(void **state)
{
    (void)state;
    check_family("diagonal", 3u, N_FAMILY, make_diagonal);
}

static void make_repeated(struct tu_xoshiro *r, int n, double A[9])
{
    double Q[9], d[3];
    random_rotation(r, Q);
    d[0] = d[1] = rng_sym(r);
    d[2] = (n % 4 == 0) ? d[0] : (n % 4 == 1) ? -d[0] : rng_sym(r);
    if (n % 8 == 3) { /* the double eigenvalue in the middle and at each end */
        double t = d[2]; d[2] = d[0]; d[0] = t;
    }
    rotated_diagonal(Q, d, A);
}

/* Double and triple eigenvalues: Q diag(a, a, b) Q^T and Q diag(a, a, a) Q^T. */
static void test_eig3_repeated_eigenvalues(void **state)
{
    (void)state;
    check_family("double and triple", 4u, 2 * N_FAMILY, make_repeated);
}

static void make_rank_deficient(struct tu_xoshiro *r, int n, double A[9])
{
    double u[3], v[3], a, b;
    int i, j;
    for (i = 0; i < 3; ++i) {
        u[i] = rng_sym(r);
        v[i] = rng_sym(r);
    }
    a = (n & 2) ? -1.0 : 1.0;
    b = (n & 1) ? rng_sym(r) : 0.0; /* odd n: rank 2 */
    for (i = 0; i < 3; ++i)
        for (j = 0; j < 3; ++j)
            A[3 * i + j] = a * u[i] * u[j] + b * v[i] * v[j];
}

/* Rank 1 (u u^T) and rank 2 (a u u^T + b v v^T) matrices. */
static void test_eig3_rank_deficient(void **state)
{
    (void)state;
    check_family("rank 1 and 2", 5u, 2 * N_FAMILY, make_rank_deficient);
}

/* The zero matrix (with +0 and -0 entries): eigenvalues exactly 0, V orthonormal. */
static void test_eig3_zero_matrix(void **state)
{
    struct worst wst = {0, 0, 0, 0, 0};
    double A[9], w[3], V[9];
    int k;
    (void)state;
    for (k = 0; k < 64; ++k) {
        int i;
        for (i = 0; i < 9; ++i)
            A[i] = ((k >> (i % 6)) & 1) ? -0.0 : 0.0;
        A[3] = A[1]; A[6] = A[2]; A[7] = A[5];
        check_matrix(A, &wst);
        assert_int_equal(eigcal_eig3_sym(A, w, V), EIGCAL_OK);
        assert_true(w[0] == 0.0 && w[1] == 0.0 && w[2] == 0.0);
    }
    worst_report("zero", &wst, 1);
}

/* Entries one ulp apart (nextafter): constant matrices, multiples of I and random matrices
 * with single entries nudged, and a subnormal off-diagonal on a multiple of I. */
static void test_eig3_entries_ulp_apart(void **state)
{
    static const int up[6] = {0, 1, 2, 4, 5, 8};
    struct tu_xoshiro r;
    struct worst wst = {0, 0, 0, 0, 0};
    double A[9], x;
    int s, n, i;
    (void)state;
    tu_xoshiro_seed(&r, 6u);
    for (s = 0; s < N_SCALES; ++s)
        for (n = 0; n < 2 * N_FAMILY; ++n) {
            x = rng_sym(&r) * scales[s];
            switch (n % 4) {
            case 0: /* every entry x, x^+ or x^- */
                for (i = 0; i < 6; ++i) {
                    uint64_t k = tu_xoshiro_next(&r) % 3;
                    A[up[i]] = k == 0 ? x : nextafter(x, k == 1 ? INFINITY : -INFINITY);
                }
                break;
            case 1: /* x I with diagonal entries an ulp apart */
                memset(A, 0, sizeof A);
                A[0] = x; A[4] = nextafter(x, INFINITY); A[8] = nextafter(x, -INFINITY);
                break;
            case 2: /* x I plus off-diagonal entries of one ulp of x, or the least subnormal */
                memset(A, 0, sizeof A);
                A[0] = A[4] = A[8] = x;
                for (i = 0; i < 3; ++i) {
                    double o = (n & 4) ? nextafter(0.0, 1.0) : nextafter(x, INFINITY) - x;
                    A[up[i == 0 ? 1 : i == 1 ? 2 : 4]] = (tu_xoshiro_next(&r) & 1) ? o : -o;
                }
                break;
            default: /* a random matrix with its entries nudged by an ulp */
                for (i = 0; i < 6; ++i) {
                    double e = rng_sym(&r) * scales[s];
                    A[up[i]] = (tu_xoshiro_next(&r) & 1) ? nextafter(e, INFINITY) : e;
                }
                break;
            }
            A[3] = A[1]; A[6] = A[2]; A[7] = A[5];
            check_matrix(A, &wst);
        }
    worst_report("entries an ulp apart", &wst, 1);
}

/* Nearly repeated eigenvalues, relative gaps 1e-8, 1e-12, 1e-15: pairs and triples. */
static void test_eig3_nearly_repeated(void **state)
{
    static const double gaps[] = {1e-8, 1e-12, 1e-15};
    struct tu_xoshiro r;
    struct worst wst = {0, 0, 0, 0, 0};
    double A[9], Q[9], d[3], a;
    int s, g, n;
    (void)state;
    tu_xoshiro_seed(&r, 7u);
    for (s = 0; s < N_SCALES; ++s)
        for (g = 0; g < 3; ++g)
            for (n = 0; n < N_FAMILY; ++n) {
                random_rotation(&r, Q);
                a = rng_sym(&r);
                switch (n % 3) {
                case 0: /* a close pair and a far third */
                    d[0] = a; d[1] = a * (1.0 + gaps[g]); d[2] = rng_sym(&r);
                    break;
                case 1: /* a close triple */
                    d[0] = a; d[1] = a * (1.0 + gaps[g]); d[2] = a * (1.0 - gaps[g]);
                    break;
                default: /* a close pair around zero, gap relative to the norm */
                    d[0] = gaps[g] * a; d[1] = -gaps[g] * a; d[2] = (a < 0.0) ? 1.0 : -1.0;
                    break;
                }
                rotated_diagonal(Q, d, A);
                scale_matrix(A, scales[s]);
                check_matrix(A, &wst);
            }
    worst_report("nearly repeated", &wst, 1);
}

/* Small-integer matrices (entries -2..2: exact zero determinants, exactly repeated and
 * integer eigenvalues) and graded matrices with entries spanning 10^-20..10^20. */
static void test_eig3_integer_and_graded(void **state)
{
    static const int up[6] = {0, 1, 2, 4, 5, 8};
    struct tu_xoshiro r;
    struct worst wst = {0, 0, 0, 0, 0};
    double A[9];
    int n, i;
    (void)state;
    tu_xoshiro_seed(&r, 11u);
    for (n = 0; n < 40000; ++n) {
        for (i = 0; i < 6; ++i)
            A[up[i]] = (n & 1) ? rng_sym(&r) * pow(10.0, 20.0 * rng_sym(&r))
                               : (double)((int)(tu_xoshiro_next(&r) % 5) - 2);
        A[3] = A[1]; A[6] = A[2]; A[7] = A[5];
        check_matrix(A, &wst);
    }
    worst_report("integer and graded", &wst, 1);
}

/* ---- specific properties ---- */

/* The header's example: eigenvalues 1, (7 - sqrt 5)/2, (7 + sqrt 5)/2 in ascending order. */
static void test_eig3_header_example_values(void **state)
{
    const double A[9] = {4, 1, 0, 1, 3, 0, 0, 0, 1};
    struct worst wst = {0, 0, 0, 0, 0};
    double w[3], V[9];
    (void)state;
    assert_int_equal(eigcal_eig3_sym(A, w, V), EIGCAL_OK);
    assert_true(fabs(w[0] - 1.0) <= 8 * EPS);
    assert_true(fabs(w[1] - (7.0 - sqrt(5.0)) / 2.0) <= 16 * EPS);
    assert_true(fabs(w[2] - (7.0 + sqrt(5.0)) / 2.0) <= 16 * EPS);
    assert_true(fabs(fabs(V[6]) - 1.0) <= 8 * EPS); /* eigenvector of 1 is +-e3 */
    check_matrix(A, &wst);
    worst_report("header example", &wst, 1);
}

/* NaN or infinity in any upper-triangle entry gives EIGCAL_ENONFINITE and NaN outputs. */
static void test_eig3_nonfinite_input_rejected(void **state)
{
    static const int up[6] = {0, 1, 2, 4, 5, 8};
    const double bad[3] = {NAN, INFINITY, -INFINITY};
    double A[9] = {4, 1, 0, 1, 3, 0, 0, 0, 1}, B[9], w[3], V[9];
    int i, k, j;
    (void)state;
    for (i = 0; i < 6; ++i)
        for (k = 0; k < 3; ++k) {
            memcpy(B, A, sizeof B);
            B[up[i]] = bad[k];
            for (j = 0; j < 3; ++j) w[j] = 0.0;
            for (j = 0; j < 9; ++j) V[j] = 0.0;
            assert_int_equal(eigcal_eig3_sym(B, w, V), EIGCAL_ENONFINITE);
            for (j = 0; j < 3; ++j) assert_true(isnan(w[j]));
            for (j = 0; j < 9; ++j) assert_true(isnan(V[j]));
        }
}

/* The same over random matrices at several scales, one entry NaN or infinite at a time
 * (the SSE2 entry does not test for NaN itself: its closed form must reject the result,
 * which this asserts directly, and the general path report it). */
static void test_eig3_nonfinite_random_rejected(void **state)
{
    static const int up[6] = {0, 1, 2, 4, 5, 8};
    const double bad[4] = {NAN, -NAN, INFINITY, -INFINITY};
    struct tu_xoshiro r;
    double A[9], B[9], w[3], V[9];
    int n, i, k, j;
    (void)state;
    tu_xoshiro_seed(&r, 77u);
    for (n = 0; n < 3000; ++n) {
        random_symmetric(&r, A);
        scale_matrix(A, ldexp(1.0, (int)(tu_xoshiro_next(&r) % 80) - 40));
        for (i = 0; i < 6; ++i)
            for (k = 0; k < 4; ++k) {
                memcpy(B, A, sizeof B);
                B[up[i]] = bad[k];
#if !defined(EIGCAL_SMALL) && EIG3_LANES
                assert_int_equal(eig3_sym_lanes(B, w, V), 0);
#endif
                assert_int_equal(eigcal_eig3_sym(B, w, V), EIGCAL_ENONFINITE);
                for (j = 0; j < 3; ++j) assert_true(isnan(w[j]));
                for (j = 0; j < 9; ++j) assert_true(isnan(V[j]));
            }
    }
}

/* Eigenvalues beyond DBL_MAX (finite input) are reported as EIGCAL_ENONFINITE, NaN outputs;
 * entries near DBL_MAX with representable eigenvalues still work. */
static void test_eig3_eigenvalue_overflow_reported(void **state)
{
    double A[9], w[3], V[9];
    int i;
    (void)state;
    for (i = 0; i < 9; ++i)
        A[i] = 1.5e308; /* eigenvalue 4.5e308 */
    assert_int_equal(eigcal_eig3_sym(A, w, V), EIGCAL_ENONFINITE);
    for (i = 0; i < 3; ++i) assert_true(isnan(w[i]));
    for (i = 0; i < 9; ++i) assert_true(isnan(V[i]));
    memset(A, 0, sizeof A);
    A[0] = 1e308; A[4] = -1e308; A[8] = 5e307; A[1] = A[3] = 1e300;
    assert_int_equal(eigcal_eig3_sym(A, w, V), EIGCAL_OK);
    assert_true(fabs(w[0] + 1e308) <= 4 * EPS * 1e308);
    assert_true(fabs(w[2] - 1e308) <= 4 * EPS * 1e308);
    assert_true(fabs(w[1] - 5e307) <= 4 * EPS * 1e308);
}

/* Only the upper triangle is read: any lower triangle gives bit-identical results. */
static void test_eig3_lower_triangle_ignored(void **state)
{
    const double junk[4] = {NAN, INFINITY, 1e300, -7.0};
    struct tu_xoshiro r;
    double A[9], B[9], w0[3], V0[9], w1[3], V1[9];
    int n, k;
    (void)state;
    tu_xoshiro_seed(&r, 8u);
    for (n = 0; n < 1000; ++n) {
        random_symmetric(&r, A);
        assert_int_equal(eigcal_eig3_sym(A, w0, V0), EIGCAL_OK);
        for (k = 0; k < 4; ++k) {
            memcpy(B, A, sizeof B);
            B[3] = junk[k]; B[6] = junk[(k + 1) % 4]; B[7] = junk[(k + 2) % 4];
            assert_int_equal(eigcal_eig3_sym(B, w1, V1), EIGCAL_OK);
            assert_memory_equal(w0, w1, sizeof w0);
            assert_memory_equal(V0, V1, sizeof V0);
        }
    }
}

/* The Jacobi fallback alone (forced) meets the same bounds on random and degenerate input. */
static void test_eig3_jacobi_fallback_accurate(void **state)
{
    struct tu_xoshiro r;
    struct worst wst = {0, 0, 0, 0, 0};
    double A[9], Q[9], d[3], b[6], lam[3], X[9];
    int n;
    (void)state;
    tu_xoshiro_seed(&r, 9u);
    for (n = 0; n < 100000; ++n) {
        if (n % 2 == 0) {
            random_symmetric(&r, A);
        } else {
            random_rotation(&r, Q);
            d[0] = rng_sym(&r);
            d[1] = (n % 4 == 1) ? d[0] : d[0] * (1.0 + 1e-12);
            d[2] = (n % 8 < 4) ? d[0] : rng_sym(&r);
            rotated_diagonal(Q, d, A);
        }
        b[0] = A[0]; b[1] = A[1]; b[2] = A[2]; b[3] = A[4]; b[4] = A[5]; b[5] = A[8];
        eig3_jacobi(b, lam, X); /* sorted ascending */
        check_result(A, lam, X, &wst);
    }
    worst_report("Jacobi fallback (forced)", &wst, 0);
}

#ifndef EIGCAL_SMALL /* the closed form's parts: not in the firmware configuration */
/* The acceptance test passes every eigenpair of the closed form's result and fails a
 * perturbed one or a non-finite probe. */
static void test_eig3_acceptance_test_rejects_bad(void **state)
{
    struct tu_xoshiro r;
    double b[6], lam[3], X[9], v[3], m;
    int n, j, i;
    (void)state;
    tu_xoshiro_seed(&r, 12u);
    for (n = 0; n < 1000; ++n) {
        b[0] = rng_sym(&r); b[1] = rng_sym(&r); b[2] = rng_sym(&r);
        b[3] = rng_sym(&r); b[4] = rng_sym(&r); b[5] = rng_sym(&r);
        m = (b[0] + b[3] + b[5]) / 3.0;
        b[0] -= m; b[3] -= m; b[5] -= m;
        scale6(b, -exponent_of(max_abs6(b)));
        assert_true(eig3_closed(b, 1.0, lam, X)); /* its verdict */
        j = n % 3;
        for (i = 0; i < 3; ++i)
            v[i] = X[3 * i + j];
        assert_true(eig3_accept(b, 1.0, lam[j], v, 1.0));
        assert_false(eig3_accept(b, 1.0, lam[j], v, NAN));
        assert_false(eig3_accept(b, 1.0, lam[j], v, HUGE_VAL));
        assert_false(eig3_accept(b, 1.0, lam[j] + 1e-13, v, 1.0)); /* eigenvalue off by 1e-13 */
        v[(n / 3) % 3] += 1e-13; /* a vector off by 1e-13 */
        assert_false(eig3_accept(b, 1.0, lam[j], v, 1.0));
    }
}

/* The scalar closed form's blend selects the bits of p > q ? a : b for every class of
 * operand: signed zeros, subnormals, infinities, NaN (never greater), equal operands. */
static void test_eig3_picks_agree(void **state)
{
    static const double v[] = {0.0, -0.0, 1.0, -1.0, 4.9e-324, -4.9e-324, 1e308, -1e308,
                               HUGE_VAL, -HUGE_VAL, NAN, 0.5, 2.2250738585072014e-308};
    const int n = (int)(sizeof v / sizeof v[0]);
    int i, j, k;
    (void)state;
    for (i = 0; i < n; ++i)
        for (j = 0; j < n; ++j)
            for (k = 0; k < n; ++k) {
                const double a = v[k], b = v[(k + 5) % n];
                const double x = pick_gt(v[i], v[j], a, b);
                const double want = v[i] > v[j] ? a : b;
                assert_memory_equal(&x, &want, sizeof x);
            }
}

/* eig3_closed on unit B, unit = 2^e with -12 <= e <= 32 (the range in which eig3_normalise
 * leaves B unscaled), returns exactly unit times the eigenvalues and the same bits of the
 * eigenvectors and the same verdict as on the normalised B (largest entry in [1, 2)): the
 * solver gives the results of always scaling, bit for bit, without the scaling. Over
 * random, rank-deficient, near-repeated and moment-matrix-like B. */
static void test_eig3_unscaled_bit_identical(void **state)
{
    struct tu_xoshiro r;
    int n, e;
    (void)state;
    tu_xoshiro_seed(&r, 33u);
    for (n = 0; n < 20000; ++n) {
        double A[9], Q[9], d[3], b[6], bs[6], lam[3], X[9], lams[3], Xs[9], m, unit;
        int i, ok, oks;
        if (n % 8 == 3) { /* a pair split only by a coupling t down to 2^-520 (r ~ t) */
            const int k = (int)(tu_xoshiro_next(&r) % 3), i0 = k == 2 ? 1 : 0;
            const int j0 = k == 0 ? 1 : 2, l0 = 3 - i0 - j0;
            memset(A, 0, sizeof A);
            A[4 * i0] = A[4 * j0] = rng_sym(&r);
            A[4 * l0] = rng_sym(&r);
            A[3 * i0 + j0] = A[3 * j0 + i0] = ldexp(rng_sym(&r), -(int)(tu_xoshiro_next(&r) % 520));
        } else if (n % 2 == 0) {
            random_symmetric(&r, A);
        } else { /* near-repeated or tiny eigenvalues */
            const double t = ldexp(1.0, -(int)(tu_xoshiro_next(&r) % (n % 8 == 1 ? 500 : 52)));
            random_rotation(&r, Q);
            d[0] = rng_sym(&r);
            d[1] = n % 4 == 1 ? d[0] + t : t;
            d[2] = n % 4 == 1 ? rng_sym(&r) : 1.0;
            rotated_diagonal(Q, d, A);
        }
        b[0] = A[0]; b[1] = A[1]; b[2] = A[2]; b[3] = A[4]; b[4] = A[5]; b[5] = A[8];
        m = (b[0] + b[3] + b[5]) / 3.0;
        b[0] -= m; b[3] -= m; b[5] -= m;
        if (max_abs6(b) == 0.0)
            continue;
        scale6(b, -exponent_of(max_abs6(b)));
        oks = eig3_closed(b, 1.0, lams, Xs);
        e = (int)(tu_xoshiro_next(&r) % 45) - 12;
        unit = ldexp(1.0, e);
        for (i = 0; i < 6; ++i)
            bs[i] = b[i] * unit;
        ok = eig3_closed(bs, unit, lam, X);
        assert_int_equal(ok, oks);
        for (i = 0; i < 3; ++i)
            lams[i] *= unit;
        assert_memory_equal(lam, lams, sizeof lam);
        assert_memory_equal(X, Xs, sizeof X);
    }
}

/* The degree-20 polynomial root of 4 y^3 - 3 y = beta equals cos(acos(beta) / 3) (the
 * trigonometric formula it replaces, in long double) to 1 ulp over [0, 1] and at its ends. */
static void test_eig3_cubic_root_matches_trig(void **state)
{
    double worst = 0.0;
    long n;
    (void)state;
    for (n = 0; n <= 200000; ++n) {
        const double b = (n == 200000) ? 1.0 : (double)n / 200000.0 + 1e-7 * (double)(n & 7);
        const double bb = b > 1.0 ? 1.0 : b;
        const long double ref = cosl(acosl((long double)bb) / 3.0L);
        const double e = (double)(fabsl((long double)cubic_root_largest(bb) - ref) / ref);
        if (e > worst)
            worst = e;
    }
    assert_true(fabs(cubic_root_largest(0.0) - 0.86602540378443865) <= EPS); /* sqrt(3)/2 */
    assert_true(fabs(cubic_root_largest(1.0) - 1.0) <= EPS);
    print_message("  cubic root vs cos(acos(beta)/3): %.2f eps\n", worst / EPS);
    assert_true(worst <= 1.0 * EPS);
}

#endif /* !EIGCAL_SMALL */

/* Summary over all matrices; the closed form is accepted almost always (speed). */
static void test_eig3_summary_closed_form_rate(void **state)
{
    (void)state;
    print_message("  eigcal_eig3_sym, all families: %ld matrices; worst residual %.2f eps, "
                  "||V'V-I|| %.2f eps, eigenvalues vs dsyev %.2f eps, |det V - 1| %.2f eps\n",
                  total.count,
                  total.res, total.orth, total.eig, total.det);
    print_message("  closed form rejected (Jacobi fallback taken) for %ld of %ld matrices\n",
                  n_fallback, n_checked);
    assert_true(total.res <= BOUND && total.orth <= BOUND && total.eig <= BOUND);
#ifndef EIGCAL_SMALL
    assert_true(n_fallback * 1000 <= n_checked);
#endif
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_eig3_header_example_values),
        cmocka_unit_test(test_eig3_nonfinite_input_rejected),
        cmocka_unit_test(test_eig3_nonfinite_random_rejected),
        cmocka_unit_test(test_eig3_eigenvalue_overflow_reported),
        cmocka_unit_test(test_eig3_lower_triangle_ignored),
        cmocka_unit_test(test_eig3_zero_matrix),
        cmocka_unit_test(test_eig3_diagonal_matrices),
        cmocka_unit_test(test_eig3_repeated_eigenvalues),
        cmocka_unit_test(test_eig3_rank_deficient),
        cmocka_unit_test(test_eig3_entries_ulp_apart),
        cmocka_unit_test(test_eig3_nearly_repeated),
        cmocka_unit_test(test_eig3_integer_and_graded),
        cmocka_unit_test(test_eig3_random_scaled),
        cmocka_unit_test(test_eig3_subnormal_input),
        cmocka_unit_test(test_eig3_random_uniform),
        cmocka_unit_test(test_eig3_jacobi_fallback_accurate),
#ifndef EIGCAL_SMALL
        cmocka_unit_test(test_eig3_acceptance_test_rejects_bad),
        cmocka_unit_test(test_eig3_picks_agree),
        cmocka_unit_test(test_eig3_unscaled_bit_identical),
        cmocka_unit_test(test_eig3_cubic_root_matches_trig),
#endif
        cmocka_unit_test(test_eig3_summary_closed_form_rate),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
