/*
 * eig3.c: closed-form eigen-decomposition of a symmetric 3x3 matrix (eigcal/eig3.h).
 *
 * Method (in the spirit of Smith 1961 and Eberly's "robust eigensolver for 3x3 symmetric
 * matrices"; written from the mathematics, no code taken):
 *
 * 1. Scale A by an exact power of two 2^-k1 so that its largest entry lies in [1, 2), then
 *    shift by m = trace/3: B = A 2^-k1 - m I. Scale B again by 2^-k2 so that its largest
 *    entry lies in [1, 2). Both scalings are exact, so inputs from the subnormal range up to
 *    DBL_MAX neither overflow nor underflow in the invariants below, and the second scaling
 *    keeps tr(B^2) away from underflow when A is a tiny perturbation of a multiple of I.
 *    B's diagonal is not a_ii - m but the deviation from the mean formed from differences,
 *    b00 = ((a00 - a11) + (a00 - a22)) / 3 and so on: each difference is one rounding of a
 *    number of size |B|, so the trace of B is zero to eps |B|, not eps |A|, as the cubic
 *    below assumes (a_ii - m leaves eps |A|, large against B when A is near a multiple of
 *    I), and B does not wait for m, which only enters the eigenvalues m + lambda at the
 *    end (one rounding of the diagonal, eps |A|, the backward error allowed anyway; it
 *    replaced a second shift by the mean of a_ii - m, two dependent shifts on the chain
 *    of dependent operations that sets the run time). The first scaling is skipped
 *    (k1 = 0) when 2^-300 <= max|A| <= 2^300, where it protects nothing: only B's own
 *    scaling matters to the invariants. The second is skipped (k2 = 0) when
 *    2^-12 <= max|B| < 2^33: the closed form is exact in its scale there (eig3_closed), so
 *    its results are those for the normalised B, bit for bit, without the scaling on the
 *    chain.
 *
 * 2. B has trace 0, so det(B - x I) = -(x^3 - 3 p^2 x - det B) with p^2 = tr(B^2)/6, and the
 *    substitution x = 2 p y gives 4 y^3 - 3 y = det(B) / (2 p^3) = beta (y = cos(theta) and
 *    beta = cos(3 theta)). beta is clamped to [-1, 1] (rounding pushes it just outside for
 *    double roots), and the largest root y of the cubic for |beta| is found without acos and
 *    cos, by one polynomial of degree 20 (cubic_root_largest).
 *
 * 3. Only the root farthest from the other two is taken from the cubic: the largest when
 *    beta >= 0, the smallest when beta < 0 (as minus the largest root of -B). With trace 0
 *    and det >= 0 the middle root x2 is <= 0, so the largest root x3 is the spectral radius
 *    rho of B and x3 - x2 >= rho, x3 - x1 >= rho: this root is simple and well separated.
 *    Near a double root the cubic determines the double root only to sqrt(eps) (the cubic,
 *    not the matrix, is ill conditioned there), which is why the other two eigenvalues are
 *    not taken from the trigonometric formula.
 *
 * 4. Its eigenvector spans the null space of C = B - x I, which has rank 2 with nonzero
 *    eigenvalues d1, d2 of size >= rho. adj(C) = d1 d2 v v^T, and the three cross products
 *    of rows of C are the columns of adj(C); the one of largest norm, c, has norm
 *    >= |d1 d2| / sqrt(3) >= rho^2 / sqrt(3), so v = c / |c| is well conditioned.
 *
 * 5. The other two eigenvectors lie in the plane orthogonal to v. An orthonormal basis
 *    (U, W = v x U) of that plane is built from the two larger components of c, the 2x2
 *    matrix [U W]^T B [U W] is diagonalised by one Jacobi rotation (stable for any gap,
 *    including exactly repeated eigenvalues, and orthogonal by construction), and its
 *    eigenvalues are the other two of B. (v, U, W) is right-handed and the rotation keeps
 *    it so, hence det(V) = +1 without a determinant test.
 *
 * 6. A cheap test checks ||B v - x v|| of the isolated pair against a few eps (in units of
 *    the normalised B; orthonormality holds by construction and the other two pairs
 *    follow, see eig3_accept). If it fails, or a non-finite intermediate shows up,
 *    cyclic Jacobi rotations on B are used instead; they converge quadratically for any
 *    symmetric matrix and need no separation between eigenvalues.
 *
 * The core may call only libm functions from the allowed list (scripts/check-core.sh), so the
 * power-of-two scaling works on the IEEE-754 bits rather than ldexp/ilogb.
 */
#include "eigcal/eig3.h"

#include <math.h>
#include <stdint.h>
#include <string.h>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#define EIG3_EPS 2.220446049250313080847e-16
/* Tolerance of the acceptance test, in units of the normalised B (largest entry in [1, 2),
 * Frobenius norm < 6). The closed form gives residuals of 1-4 eps, the largest seen in
 * 2 10^7 random and degenerate matrices was 14 eps. Since 2^k2 <= 2 max|A| 2^-k1, a
 * residual of 24 eps here is at most 48 eps ||A|| (plus the rounding of the shift), inside
 * the 64 eps promised. */
#define EIG3_RES_TOL (24.0 * EIG3_EPS)
#define EIG3_JACOBI_SWEEPS 32

/* The firmware configuration (EIGCAL_SMALL, eigcal/eigcal.h) keeps only the fallback,
 * cyclic Jacobi, and solves every matrix with it (eigcal_eig3_sym at the end): the closed
 * form, its exact scaling and shift are the solver's speed, not its accuracy, and 3 KB of
 * Cortex-M7 code. */
#ifndef EIGCAL_SMALL
/* 2^k as a double for -1022 <= k <= 1023, built from its bits. */
static double pow2i(int k)
{
    uint64_t bits = (uint64_t)(k + 1023) << 52;
    double x;
    memcpy(&x, &bits, sizeof x);
    return x;
}

/* The binary exponent e of a finite x > 0, so that x 2^-e lies in [1, 2). */
static int exponent_of(double x)
{
    uint64_t bits;
    int e;
    memcpy(&bits, &x, sizeof bits);
    e = (int)((bits >> 52) & 0x7ff);
    if (e != 0)
        return e - 1023;
    x *= 18014398509481984.0; /* 2^54: subnormal to normal, exact */
    memcpy(&bits, &x, sizeof bits);
    return (int)((bits >> 52) & 0x7ff) - 1023 - 54;
}

/* x 2^k, exact unless the result over- or underflows; k may exceed the exponent range. */
static double scale2(double x, int k)
{
    while (k > 1000) {
        x *= pow2i(1000);
        k -= 1000;
    }
    while (k < -1000) {
        x *= pow2i(-1000);
        k += 1000;
    }
    return x * pow2i(k);
}

/* Multiply the six upper-triangle entries by 2^k. */
static void scale6(double a[6], int k)
{
    int i;
    if (k >= -1000 && k <= 1000) {
        double s = pow2i(k);
        for (i = 0; i < 6; ++i)
            a[i] *= s;
    } else {
        for (i = 0; i < 6; ++i)
            a[i] = scale2(a[i], k);
    }
}

/* The largest magnitude of six entries, as a tree of maxima (not a serial chain). */
static double max_abs6(const double a[6])
{
    const double x0 = fabs(a[0]), x1 = fabs(a[1]), x2 = fabs(a[2]);
    const double x3 = fabs(a[3]), x4 = fabs(a[4]), x5 = fabs(a[5]);
    const double m01 = x0 > x1 ? x0 : x1, m23 = x2 > x3 ? x2 : x3, m45 = x4 > x5 ? x4 : x5;
    const double m03 = m01 > m23 ? m01 : m23;
    return m03 > m45 ? m03 : m45;
}

/* Two implementations of the closed form give the same bits: a scalar one (below, any
 * C99 target) and, on x86-64 (SSE2 is in its baseline), one that does the same IEEE
 * operations two at a time in the lanes of __m128d (eig3_closed_lanes). An operation on a
 * lane is the scalar operation, so only the number of instructions differs. EIG3_PORTABLE
 * forces the scalar one; test_eig3 defines EIG3_BOTH_PATHS to build both and compare them
 * on every matrix of its families. */
#if defined(__SSE2__) && !defined(EIG3_PORTABLE)
#define EIG3_LANES 1
#else
#define EIG3_LANES 0
#endif
#if !EIG3_LANES || defined(EIG3_BOTH_PATHS)
#define EIG3_SCALAR 1
#else
#define EIG3_SCALAR 0
#endif

#if EIG3_SCALAR
/* p > q ? a : b, exactly and without a branch: the choices of eig3_closed are coin tosses on
 * random input, and a mispredicted branch costs more than a blend through a bit mask (the
 * compiler turns a plain ?: into a branch). */
static double pick_gt(double p, double q, double a, double b)
{
    const uint64_t m = (uint64_t)0 - (uint64_t)(p > q);
    uint64_t ua, ub;
    double r;
    memcpy(&ua, &a, sizeof ua);
    memcpy(&ub, &b, sizeof ub);
    ua = (ua & m) | (ub & ~m);
    memcpy(&r, &ua, sizeof r);
    return r;
}
#endif

#endif /* !EIGCAL_SMALL */

/* Swap columns i and j of X (and lam) and negate one of them, keeping det(X). */
static void swap_columns(double lam[3], double X[9], int i, int j)
{
    double t = lam[i];
    int r;
    lam[i] = lam[j];
    lam[j] = t;
    for (r = 0; r < 3; ++r) {
        t = X[3 * r + i];
        X[3 * r + i] = X[3 * r + j];
        X[3 * r + j] = -t;
    }
}

static void sort_ascending(double lam[3], double X[9])
{
    if (lam[0] > lam[1])
        swap_columns(lam, X, 0, 1);
    if (lam[1] > lam[2])
        swap_columns(lam, X, 1, 2);
    if (lam[0] > lam[1])
        swap_columns(lam, X, 0, 1);
}

/* tan of the Jacobi angle that zeroes b in [[a, b], [b, c]]: the root of t^2 + 2 theta t - 1
 * of smaller magnitude, theta = (c - a) / (2 b). Large theta takes 1/(2 theta) (relative
 * error 1/(4 theta^2)) so that theta^2 cannot overflow. */
static double jacobi_tan(double a, double b, double c)
{
    double theta, t;
    if (b == 0.0)
        return 0.0;
    theta = (c - a) / (2.0 * b);
    if (fabs(theta) > 1e8)
        return 0.5 / theta;
    t = 1.0 / (fabs(theta) + sqrt(theta * theta + 1.0));
    return theta < 0.0 ? -t : t;
}

/* Kept out of line where the compiler allows it: the fallback, inlined, crowds the closed
 * form's registers (a hint only; the results do not depend on it). */
#if defined(__GNUC__)
#define EIG3_COLD __attribute__((noinline, cold))
#else
#define EIG3_COLD
#endif

/* Cyclic Jacobi on the symmetric B (upper triangle b00 b01 b02 b11 b12 b22): the fallback,
 * with its eigenvalues sorted ascending. */
EIG3_COLD static void eig3_jacobi(const double b[6], double lam[3], double X[9])
{
    double S[9];
    const int P[3] = {0, 0, 1}, Q[3] = {1, 2, 2};
    int sweep, k, r;

    S[0] = b[0]; S[1] = b[1]; S[2] = b[2];
    S[3] = b[1]; S[4] = b[3]; S[5] = b[4];
    S[6] = b[2]; S[7] = b[4]; S[8] = b[5];
    memset(X, 0, 9 * sizeof X[0]);
    X[0] = X[4] = X[8] = 1.0;

    for (sweep = 0; sweep < EIG3_JACOBI_SWEEPS; ++sweep) {
        double off = S[1] * S[1] + S[2] * S[2] + S[5] * S[5];
        double dia = S[0] * S[0] + S[4] * S[4] + S[8] * S[8];
        /* Off-diagonal below eps/64 of the norm changes nothing at double precision. */
        if (off <= (EIG3_EPS * EIG3_EPS / 4096.0) * (dia + off))
            break;
        for (k = 0; k < 3; ++k) {
            int p = P[k], q = Q[k];
            double apq = S[3 * p + q];
            double t = jacobi_tan(S[3 * p + p], apq, S[3 * q + q]);
            double cs, sn;
            if (t == 0.0)
                continue;
            cs = 1.0 / sqrt(t * t + 1.0);
            sn = t * cs;
            /* S <- J^T S J with J = [[cs, sn], [-sn, cs]] in the (p, q) plane. */
            for (r = 0; r < 3; ++r) {
                double sp = S[3 * r + p], sq = S[3 * r + q];
                S[3 * r + p] = cs * sp - sn * sq;
                S[3 * r + q] = sn * sp + cs * sq;
            }
            for (r = 0; r < 3; ++r) {
                double sp = S[3 * p + r], sq = S[3 * q + r];
                S[3 * p + r] = cs * sp - sn * sq;
                S[3 * q + r] = sn * sp + cs * sq;
            }
            S[3 * p + q] = S[3 * q + p] = 0.0;
            for (r = 0; r < 3; ++r) {
                double xp = X[3 * r + p], xq = X[3 * r + q];
                X[3 * r + p] = cs * xp - sn * xq;
                X[3 * r + q] = sn * xp + cs * xq;
            }
        }
    }
    lam[0] = S[0];
    lam[1] = S[4];
    lam[2] = S[8];
    sort_ascending(lam, X);
}

#ifndef EIGCAL_SMALL
#if EIG3_SCALAR
/* The acceptance test, on the isolated eigenpair (x, v) alone: ||B v - x v|| against
 * EIG3_RES_TOL in units of unit = 2^k <= max|B| < 2^(k+1), one always-taken branch; probe is
 * a sum of the other intermediates (of the rotation and the basis), so that a NaN or
 * infinity anywhere fails it too. The other two pairs need no test of their own: (v, U, W)
 * is orthonormal to a few eps by construction whenever the intermediates are finite and
 * |c|^2 is not near underflow (eig3_closed turns that case into a NaN): U' . c = 0 exactly,
 * W is the rounded cross product of two orthogonal vectors, the scalings are correctly
 * rounded square roots and reciprocals, and (cs, sn) is a unit vector to 2 eps. In that
 * basis B couples v to the plane of U and W only by [U W]^T (B v - x v), of norm at most
 * ||B v - x v||, and the plane's 2x2 block is diagonalised by one rotation to a few eps, so
 * ||B x_j - lambda_j x_j|| <= ||B v - x v|| + a few eps |B| for the other two. The test
 * suite measures all three residuals and ||V^T V - I|| over all its families. */
static int eig3_accept(const double b[6], double unit, double x, const double v[3],
                       double probe)
{
    const double tol = EIG3_RES_TOL * unit;
    const double r0 = (b[0] - x) * v[0] + b[1] * v[1] + b[2] * v[2];
    const double r1 = b[1] * v[0] + (b[3] - x) * v[1] + b[4] * v[2];
    const double r2 = b[2] * v[0] + b[4] * v[1] + (b[5] - x) * v[2];
    /* 0 probe is 0 for a finite probe and NaN otherwise */
    return r0 * r0 + r1 * r1 + r2 * r2 + 0.0 * probe <= tol * tol;
}
#endif /* EIG3_SCALAR */

/* The largest root y of 4 y^3 - 3 y = beta for 0 <= beta <= 1, i.e. cos(acos(beta) / 3),
 * without acos and cos. On this branch y lies in [sqrt(3)/2, 1] and the root is analytic in
 * beta on [0, 1] (its nearest singularity is the double root at beta = -1, three half-widths
 * from the middle), so a polynomial in t = beta - 1/2 converges geometrically: degree 20
 * (Chebyshev interpolation in 60-digit arithmetic, then rounded to doubles) gives 1.14 ulp
 * at most, evaluated in this order and measured against long double over 2 10^7 points of
 * [0, 1] (a degree-8 start and one Newton step gave 0.47 ulp; either is a few eps |B| in
 * the isolated eigenvalue, far inside the acceptance test). No division: the Newton step's
 * 4 y^3 - 3 y - beta over 12 y^2 - 3 was some 20 cycles of the chain; Estrin's scheme has
 * 5 levels of a multiplication and an addition, in parallel with the powers of t, and c_0
 * joins last so that only that sum rounds at the size of y (Estrin on all 21 coefficients,
 * one addition shorter, gave 3.5 ulp). y(1) = 1 exactly, y(0) = sqrt(3)/2 + 1 ulp. */
static double cubic_root_largest(double beta)
{
    const double t = beta - 0.5, t2 = t * t, t4 = t2 * t2, t8 = t4 * t4, t16 = t8 * t8;
    /* Estrin on y - c_0: the pairs c_(2i) + c_(2i+1) t (c_1 t alone), then levels in t^2,
     * t^4, t^8, t^16; c_0 is added last, the only sum of the size of y */
    const double e0 = 0.13164361454489948 * t;
    const double e1 = -0.025725655950656342 + 0.008853239646705903 * t;
    const double e2 = -0.0037383244706254018 + 0.0017572613955909072 * t;
    const double e3 = -0.00088264181042924626 + 0.00046378108517347176 * t;
    const double e4 = -0.0002517855995605848 + 0.00014012212325185085 * t;
    const double e5 = -7.9510144969348486e-05 + 4.5831333346930234e-05 * t;
    const double e6 = -2.6759086175330437e-05 + 1.5770253793989906e-05 * t;
    const double e7 = -9.3924631169115098e-06 + 5.7557724167909965e-06 * t;
    const double e8 = -3.4811410859366565e-06 + 1.744696264460405e-06 * t;
    const double e9 = -1.0627647317207453e-06 + 1.3143036809364301e-06 * t;
    const double f0 = e0 + e1 * t2, f1 = e2 + e3 * t2, f2 = e4 + e5 * t2;
    const double f3 = e6 + e7 * t2, f4 = (e8 + e9 * t2) + -8.1379975651256929e-07 * t4;
    const double g0 = f0 + f1 * t4, g1 = f2 + f3 * t4;
    return 0.93969262078590843 + (g0 + (g1 * t8 + f4 * t16));
}

#if EIG3_SCALAR

/* The closed form of steps 2-5 for B with 2^-12 <= unit <= max|B| < 2 unit, unit a power of
 * two (eig3_normalise). Every step is homogeneous in B and its thresholds are scaled by
 * powers of unit, so for B = unit B' the results are exactly unit times (eigenvalues) or
 * equal to (eigenvectors) those for the normalised B' (largest entry in [1, 2)): a scaling by
 * a power of two commutes with every rounding as long as nothing over- or underflows, and
 * the intermediates (|B|^-8 to |B|^9, and r^2 and q >= 1e-300 |B|^2 where the rotation is
 * used) stay in range, except products of entries below 2^-460 |B| (subnormal in one
 * computation and not in the other; their contributions are far below eps |B|) and the
 * overflow that sends a catastrophically small |c|^2 to the fallback. The run time is the latency of a
 * chain of square roots and divisions, so the 2x2 problem is set up in the
 * unnormalised basis (U' from the components of c, g = c x U') and the normalisations
 * 1/|c| and 1/|U'| are applied as scalars, in parallel with it. The choices (the sign of
 * beta, the column of adj(C), the rotation's quadrant, the place of the isolated root) are
 * exact blends, not branches: they are coin tosses on random input. Returns the verdict of
 * the acceptance test. */
static int eig3_closed_scalar(const double b[6], double unit, double lam[3], double X[9])
{
    const double b00 = b[0], b01 = b[1], b02 = b[2], b11 = b[3], b12 = b[4], b22 = b[5];
    const double unit2 = unit * unit;
    double p2, p, ip2, det, beta, x, c0, c1, c2, nc, s, su, nu, inu, u0, u1, u2;
    double g0, g1, g2, h0, h1, h2, ea, eb, ec, d, r, cs, sn, mid, sw, cw, in, ad, big;
    double ic, icu, ebd, eb2;
    double v[3], x1[3], x2[3], l1, l2;
    int i;

    p2 = (b00 * b00 + b11 * b11 + b22 * b22 + 2.0 * (b01 * b01 + b02 * b02 + b12 * b12))
         * (1.0 / 6.0);
    /* The run time is the latency of a chain of square roots and divisions: each
     * 1/sqrt(q) is taken as sqrt(q) (1/q), whose two halves run in parallel (1.5 ulp
     * instead of 1, and some 10 cycles less per use). */
    p = sqrt(p2);
    ip2 = 1.0 / p2;
    det = b00 * (b11 * b22 - b12 * b12) - b01 * (b01 * b22 - b12 * b02)
          + b02 * (b01 * b12 - b11 * b02);
    beta = ((0.5 * det) * ip2) * ip2 * p; /* det / (2 p^3); the root, slower, last */
    /* The smallest root of B is minus the largest root of -B (beta -> -beta); |beta| is
     * clamped to 1 (rounding pushes it just beyond at double roots). */
    {
        const double ab = fabs(beta);
        x = 2.0 * p * cubic_root_largest(ab < 1.0 ? ab : 1.0);
        x = pick_gt(0.0, beta, -x, x);
    }

    /* The eigenvector is a column of adj(C), C = B - x I, whose columns are the cross
     * products of rows of C (adj(C) is symmetric: six distinct entries). adj(C) = d1 d2 v v^T
     * with d1 d2 > 0, so the column k of the largest diagonal entry d1 d2 v_k^2 is the
     * longest, and its k-th entry is its largest in magnitude. */
    {
        const double d0 = b00 - x, d1 = b11 - x, d2 = b22 - x;
        const double a00 = d1 * d2 - b12 * b12, a11 = d0 * d2 - b02 * b02;
        const double a22 = d0 * d1 - b01 * b01, a01 = b02 * b12 - b01 * d2;
        const double a02 = b01 * b12 - b02 * d1, a12 = b01 * b02 - d0 * b12;
        /* k1 = a11 > a00; k2 = a22 > (k1 ? a11 : a00); k = 2 if k2, else k1; k > 0 iff
         * max(a11, a22) > a00. */
        const double m01 = pick_gt(a11, a00, a11, a00);
        const double m12 = pick_gt(a22, a11, a22, a11);
        c0 = pick_gt(a22, m01, a02, pick_gt(a11, a00, a01, a00));
        c1 = pick_gt(a22, m01, a12, pick_gt(a11, a00, a11, a01));
        c2 = pick_gt(a22, m01, a22, pick_gt(a11, a00, a12, a02));
        nc = c0 * c0 + c1 * c1 + c2 * c2;
        /* U' orthogonal to c from c_k and one more entry, |U'|^2 >= c_k^2 >= nc / 3. */
        u0 = pick_gt(m12, a00, 0.0, -c2);
        u1 = pick_gt(m12, a00, c2, 0.0);
        u2 = pick_gt(m12, a00, -c1, c0);
    }
    /* nc >= (|B|/2)^4 / 3 > 0 in exact arithmetic; a tiny one fails the test later. */
    ic = 1.0 / nc;
    s = sqrt(nc) * ic;
    if (!(nc >= 0x1p-600 * (unit2 * unit2))) /* orthonormality by construction needs |c| far from underflow */
        s = NAN;

    nu = u0 * u0 + u1 * u1 + u2 * u2;
    inu = 1.0 / nu;
    su = sqrt(nu) * inu;
    g0 = c1 * u2 - c2 * u1; /* |g| = |c| |U'| */
    g1 = c2 * u0 - c0 * u2;
    g2 = c0 * u1 - c1 * u0;

    /* The 2x2 matrix [U W]^T B [U W], U = U' su, W = g su s. ec and eb^2 have the
     * factor s^2 = 1/|c|^2 as ic = 1/nc, the division that runs beside the square root:
     * the rotation's r waits for neither sqrt(nc) nor s (only eb itself has s). eb^2 is
     * (ebd inu) (ebd inu ic), factors of the size unit^3 t and t / unit for a coupling t
     * of the pair (ebd^2 inu^2 ic would pass through unit^14 t^2 and underflow for a t the
     * rotation still resolves): the results keep their exact scaling with unit. */
    icu = ic * inu;
    h0 = b00 * u0 + b01 * u1 + b02 * u2;
    h1 = b01 * u0 + b11 * u1 + b12 * u2;
    h2 = b02 * u0 + b12 * u1 + b22 * u2;
    ea = (u0 * h0 + u1 * h1 + u2 * h2) * inu;
    ebd = g0 * h0 + g1 * h1 + g2 * h2;
    eb = ebd * (inu * s);
    eb2 = ebd * inu;
    eb2 = eb2 * (eb2 * ic); /* |B|^2 t^2 from |B|^3 t and t / |B| (ebd = |B|^7 t) */
    h0 = b00 * g0 + b01 * g1 + b02 * g2;
    h1 = b01 * g0 + b11 * g1 + b12 * g2;
    h2 = b02 * g0 + b12 * g1 + b22 * g2;
    ec = (g0 * h0 + g1 * h1 + g2 * h2) * icu;

    /* One Jacobi rotation. Its tangent sgn(d) eb / (|d| + r), r = sqrt(d^2 + eb^2), is the
     * root of smaller magnitude of t^2 + 2 (d / eb) t - 1; the rotation (cs, sn) is the
     * vector (|d| + r, sgn(d) eb) over its norm sqrt(2 r (r + |d|)), which needs one square
     * root and one division less than going through t. The eigenvalues are mid -+ r, and
     * for d < 0 the rotation by a further quarter turn, (cs, sn) -> (-sn, cs), puts the
     * smaller first. A block with r below 1e-150 |B| is a multiple of I to double
     * precision (and its squares may underflow): no rotation. */
    d = 0.5 * (ec - ea);
    mid = 0.5 * (ea + ec);
    r = sqrt(d * d + eb2);
    ad = fabs(d);
    {
        const double q = 2.0 * r * (r + ad);
        in = sqrt(q) * (1.0 / q);
    }
    big = ad + r;
    cs = pick_gt(0.0, d, eb, big); /* d >= 0: (big, small), else (small, big) */
    sn = pick_gt(0.0, d, big, eb);
    sw = (sn * s) * in; /* sn s before in is known, off the chain */
    cw = (cs * s) * in;
    cs *= in;
    sn *= in;
    if (!(r > 1e-150 * unit)) {
        cs = 1.0;
        sn = 0.0;
        r = 0.0;
        sw = sn * s;
        cw = cs * s;
    }
    for (i = 0; i < 3; ++i) {
        const double ui = (i == 0 ? u0 : i == 1 ? u1 : u2) * su;
        const double gi = (i == 0 ? g0 : i == 1 ? g1 : g2) * su;
        v[i] = (i == 0 ? c0 : i == 1 ? c1 : c2) * s;
        x1[i] = cs * ui - sw * gi;
        x2[i] = sn * ui + cw * gi;
    }
    l1 = mid - r;
    l2 = mid + r;

    /* (v, U, W) is right-handed (W = v x U) and so is (v, x1, x2). beta >= 0: columns
     * (x1, x2, v), a cyclic shift of (v, x1, x2); else (v, x1, x2). Either way the
     * eigenvalues come out ascending (x is the isolated root, at distance >= rho from the
     * other two, and r >= 0), so no sort is needed. The columns are placed by computed
     * indices, not by a branch. */
    {
        const int ok = eig3_accept(b, unit, x, v, mid + r + cs + sn + su);
        const int neg = beta < 0.0, iv = 2 - 2 * neg, i1 = neg, i2 = 1 + neg;
        lam[iv] = x;
        lam[i1] = l1;
        lam[i2] = l2;
        for (i = 0; i < 3; ++i) {
            X[3 * i + iv] = v[i];
            X[3 * i + i1] = x1[i];
            X[3 * i + i2] = x2[i];
        }
        return ok;
    }
}

#endif /* EIG3_SCALAR */

#if EIG3_LANES
/* Lane helpers: (a1, b0) etc. name which lanes of which operand land where. */
#define LO_HI(a, b) _mm_shuffle_pd((a), (b), 2) /* (a0, b1) */
#define HI_LO(a, b) _mm_shuffle_pd((a), (b), 1) /* (a1, b0) */
#define SWAP(a) _mm_shuffle_pd((a), (a), 1)     /* (a1, a0) */
#define SPLAT0(a) _mm_unpacklo_pd((a), (a))     /* (a0, a0) */
#define SPLAT1(a) _mm_unpackhi_pd((a), (a))     /* (a1, a1) */
/* An order of issue the compiler keeps: the instruction that uses a after this point is
 * emitted after the one that computed b (an empty asm: no instruction, no dependence at run
 * time). */
#if defined(__GNUC__)
#define EIG3_AFTER(a, b) __asm__("" : "+x"(a) : "x"(b))
#else
#define EIG3_AFTER(a, b) ((void)0)
#endif
/* A double as lane 0 of a vector whose lane 1 is left as it is (the ops that take it use
 * lane 0 alone): no instruction, where _mm_set_sd must clear lane 1. */
#if defined(__GNUC__)
static __m128d lane0(double a)
{
    __m128d v;
    __asm__("" : "=x"(v) : "0"(a));
    return v;
}
#else
#define lane0 _mm_set_sd
#endif
/* m ? a : b lane by lane, m all ones or all zeros in each lane. */
#define BLEND(m, a, b) _mm_or_pd(_mm_and_pd((m), (a)), _mm_andnot_pd((m), (b)))

/* 2 ((b01^2 + b02^2) + b12^2) in lane 0, from the off-diagonal lanes of X, Y, Z (below):
 * passed to eig3_closed_lanes apart, since it does not depend on the shifts of the
 * diagonal. */
static __m128d off_squares2(__m128d X, __m128d Y, __m128d Z)
{
    const __m128d q = _mm_add_pd(_mm_add_pd(_mm_mul_pd(X, X), _mm_mul_pd(Y, Y)),
                                 _mm_mul_pd(Z, Z));
    return _mm_mul_sd(_mm_set_sd(2.0), SPLAT1(q));
}

/* eig3_closed_scalar in lanes, operation for operation, on B given as X = (b00, b01),
 * Y = (b11, b02), Z = (b22, b12): every diagonal entry shares its vector with an
 * off-diagonal one, so that subtracting x from lane 0 (subsd) shifts the diagonal alone and
 * the adjugate's six entries come out as three vectors (a00, a01), (a11, a02), (a22, a12).
 * The vectors of the eigenvector step are (c_i, u_i) (|c|^2 and |U'|^2 together, one
 * square root and one division for both) and then (u_i, g_i) (B U' and B g together).
 * off2 is off_squares2(X, Y, Z). Writes the columns of V, puts the isolated root in *x_out
 * and the other two, ascending, in *l12, and *neg_out = beta < 0 (the root's column is
 * 2 - 2 neg, the pair's neg and neg + 1). Returns the verdict of the acceptance test. */
static int eig3_closed_lanes(__m128d X, __m128d Y, __m128d Z, __m128d off2, double unit,
                             double V[9], double *x_out, __m128d *l12, int *neg_out)
{
    const __m128d zero = _mm_setzero_pd(), sign0 = _mm_set_sd(-0.0), one = _mm_set1_pd(1.0);
    const __m128d signs = _mm_set1_pd(-0.0), half = _mm_set1_pd(0.5), two = _mm_set1_pd(2.0);
    const __m128d lo = _mm_castsi128_pd(_mm_set_epi32(0, 0, -1, -1)); /* lane 0 all ones */
    const __m128d b00 = SPLAT0(X), b01 = SPLAT1(X), b11 = SPLAT0(Y), b02 = SPLAT1(Y);
    const __m128d b22 = SPLAT0(Z), b12 = SPLAT1(Z);
    const double unit2 = unit * unit;
    __m128d q, t12, p, ip2, beta, x, Xd, Yd, Zd, P1, P2, P3, H23, k1, k2, kpos, C01, C2;
    __m128d U01, U2, CU0, CU1, CU2, nn, S, inv, T0, T1, T2, G01, G2, UG0, UG1, UG2;
    __m128d H0, H1, H2, dd, ebd, is, icu, eb2, ea, eb, ec, d, mid, r, rad, qq, in, md, CS, NW;
    __m128d su, s, L, R01, R2, sum, probe;
    double det;
    int i, neg, ok;

    /* p^2 = ((b00^2 + b11^2) + b22^2 + off2) / 6 */
    q = _mm_add_sd(_mm_add_sd(_mm_mul_sd(X, X), _mm_mul_sd(Y, Y)), _mm_mul_sd(Z, Z));
    q = _mm_mul_sd(_mm_add_sd(q, off2), _mm_set_sd(1.0 / 6.0));
    p = _mm_sqrt_sd(q, q);
    ip2 = _mm_div_sd(one, q);
    /* det = (b00 t0 - b01 t1) + b02 t2, (t1, t2) = (b01 b22 - b12 b02, b01 b12 - b11 b02) */
    t12 = _mm_sub_pd(_mm_mul_pd(b01, Z), _mm_mul_pd(HI_LO(Z, Y), b02));
    {
        const __m128d t0 = _mm_sub_sd(_mm_mul_sd(Y, Z), _mm_mul_sd(b12, b12));
        const __m128d bt = _mm_mul_pd(_mm_unpackhi_pd(X, Y), t12); /* (b01 t1, b02 t2) */
        det = _mm_cvtsd_f64(_mm_add_sd(_mm_sub_sd(_mm_mul_sd(X, t0), bt), SPLAT1(bt)));
    }
    beta = _mm_mul_sd(_mm_mul_sd(_mm_mul_sd(_mm_set_sd(0.5 * det), ip2), ip2), p);
    {
        /* x = (2 p) y, negated for beta < 0: the sign goes on 2 p ((-a) b = -(a b)), off
         * the chain through the cubic */
        const double ab = fabs(_mm_cvtsd_f64(beta));
        const __m128d p2s = _mm_xor_pd(_mm_mul_sd(_mm_set_sd(2.0), p),
                                       _mm_and_pd(_mm_cmplt_sd(beta, zero), sign0));
        x = _mm_mul_sd(p2s, lane0(cubic_root_largest(ab < 1.0 ? ab : 1.0)));
    }
    neg = _mm_cvtsd_f64(beta) < 0.0;

    /* adj(C), C = B - x I: (a00, a01), (a11, a02), (a22, a12) */
    Xd = _mm_sub_sd(X, x); /* (d0, b01) */
    Yd = _mm_sub_sd(Y, x); /* (d1, b02) */
    Zd = _mm_sub_sd(Z, x); /* (d2, b12) */
    P1 = _mm_sub_pd(_mm_mul_pd(Yd, Zd), _mm_mul_pd(SWAP(Zd), _mm_unpackhi_pd(Z, X)));
    P2 = _mm_sub_pd(_mm_mul_pd(Xd, Zd), _mm_mul_pd(SWAP(Yd), b02));
    P3 = _mm_sub_pd(_mm_mul_pd(Xd, Yd), _mm_mul_pd(SWAP(Xd), _mm_unpackhi_pd(X, Z)));
    /* k1 = a11 > a00, k2 = a22 > max(a11, a00), kpos = max(a22, a11) > a00 (maxsd is
     * exactly pick_gt(p, q, p, q); cmpltsd with swapped operands, since GCC emulates
     * cmpgtsd by cmpltsd and a shuffle) */
    k1 = SPLAT0(_mm_cmplt_sd(P1, P2));
    k2 = SPLAT0(_mm_cmplt_sd(_mm_max_sd(P2, P1), P3));
    kpos = SPLAT0(_mm_cmplt_sd(P1, _mm_max_sd(P3, P2)));
    H23 = _mm_unpackhi_pd(P2, P3); /* (a02, a12) */
    C01 = BLEND(k2, H23, BLEND(k1, HI_LO(P1, P2), P1));  /* (c0, c1) */
    C2 = BLEND(k2, P3, BLEND(k1, SWAP(H23), H23));       /* (c2, -) */
    /* U' = kpos ? (0, c2, -c1) : (-c2, 0, c0) */
    U01 = _mm_and_pd(_mm_xor_pd(SPLAT0(C2), sign0), _mm_xor_pd(kpos, lo));
    U2 = BLEND(kpos, _mm_xor_pd(SWAP(C01), sign0), C01);
    CU0 = _mm_unpacklo_pd(C01, U01); /* (c0, u0) */
    CU1 = _mm_unpackhi_pd(C01, U01); /* (c1, u1) */
    CU2 = _mm_unpacklo_pd(C2, U2);   /* (c2, u2) */
    nn = _mm_add_pd(_mm_add_pd(_mm_mul_pd(CU0, CU0), _mm_mul_pd(CU1, CU1)),
                    _mm_mul_pd(CU2, CU2)); /* (|c|^2, |U'|^2) */
    /* the square root first: the divider takes the division while the root is under way
     * (the other order delays the root by the division's occupancy) */
    S = _mm_sqrt_pd(nn);
    EIG3_AFTER(nn, S);
    inv = _mm_div_pd(one, nn);
    S = _mm_mul_pd(S, inv); /* (s, su) */
    if (!(_mm_cvtsd_f64(nn) >= 0x1p-600 * (unit2 * unit2)))
        S = _mm_move_sd(S, _mm_set_sd(NAN));
    /* g = c x U': g_i = c_(i+1) u_(i+2) - c_(i+2) u_(i+1) */
    T0 = _mm_mul_pd(CU1, SWAP(CU2));
    T1 = _mm_mul_pd(CU2, SWAP(CU0));
    T2 = _mm_mul_pd(CU0, SWAP(CU1));
    G01 = _mm_sub_pd(_mm_unpacklo_pd(T0, T1), _mm_unpackhi_pd(T0, T1)); /* (g0, g1) */
    G2 = _mm_sub_sd(T2, SPLAT1(T2));                                    /* (g2, -) */
    UG0 = HI_LO(CU0, G01);           /* (u0, g0) */
    UG1 = _mm_unpackhi_pd(CU1, G01); /* (u1, g1) */
    UG2 = HI_LO(CU2, G2);            /* (u2, g2) */

    /* (B U')_i and (B g)_i together; the 2x2 block's entries ea, eb, ec */
    H0 = _mm_add_pd(_mm_add_pd(_mm_mul_pd(b00, UG0), _mm_mul_pd(b01, UG1)), _mm_mul_pd(b02, UG2));
    H1 = _mm_add_pd(_mm_add_pd(_mm_mul_pd(b01, UG0), _mm_mul_pd(b11, UG1)), _mm_mul_pd(b12, UG2));
    H2 = _mm_add_pd(_mm_add_pd(_mm_mul_pd(b02, UG0), _mm_mul_pd(b12, UG1)), _mm_mul_pd(b22, UG2));
    dd = _mm_add_pd(_mm_add_pd(_mm_mul_pd(UG0, H0), _mm_mul_pd(UG1, H1)), _mm_mul_pd(UG2, H2));
    ebd = _mm_add_sd(_mm_add_sd(_mm_mul_sd(G01, H0), _mm_mul_sd(SPLAT1(G01), H1)),
                     _mm_mul_sd(G2, H2));
    s = SPLAT0(S);
    su = SPLAT1(S);
    is = _mm_mul_pd(SPLAT1(inv), s);                /* inu s */
    icu = _mm_mul_pd(SPLAT0(inv), SPLAT1(inv));     /* ic inu */
    ea = _mm_mul_pd(SPLAT0(dd), SPLAT1(inv));
    ec = _mm_mul_pd(SPLAT1(dd), icu);
    eb = _mm_mul_pd(SPLAT0(ebd), is);
    eb2 = _mm_mul_pd(SPLAT0(ebd), SPLAT1(inv));
    eb2 = _mm_mul_pd(eb2, _mm_mul_pd(eb2, SPLAT0(inv)));

    /* One Jacobi rotation (see eig3_closed_scalar), from here on in both lanes (no shuffles
     * on the chain): d = 0.5 (ec - ea), mid = 0.5 (ea + ec), r, |d| + r and the rotation's
     * vector before its scaling by 1/sqrt(q), (|d| + r, eb) or, for d < 0, (eb, |d| + r). */
    d = _mm_mul_pd(_mm_sub_pd(ec, ea), half);
    mid = _mm_mul_pd(_mm_add_pd(ea, ec), half);
    r = _mm_add_pd(_mm_mul_pd(d, d), eb2);
    r = _mm_sqrt_pd(r);
    rad = _mm_add_pd(r, _mm_andnot_pd(signs, d));
    qq = _mm_mul_pd(_mm_mul_pd(two, r), rad);
    md = _mm_cmpgt_pd(zero, d);
    CS = BLEND(md, _mm_unpacklo_pd(eb, rad), _mm_unpacklo_pd(rad, eb));
    NW = _mm_mul_pd(_mm_xor_pd(SWAP(CS), sign0), s); /* before in, off the chain */
    in = _mm_mul_pd(_mm_sqrt_pd(qq), _mm_div_pd(one, qq));
    CS = _mm_mul_pd(CS, in); /* (cs, sn) */
    NW = _mm_mul_pd(NW, in); /* (-sn, cs) s = (-sw, cw) */
    if (!(_mm_cvtsd_f64(r) > 1e-150 * unit)) {
        CS = _mm_set_sd(1.0);
        NW = _mm_xor_pd(SWAP(_mm_mul_pd(CS, s)), sign0);
        r = zero;
    }
    L = _mm_add_pd(mid, _mm_xor_pd(r, sign0)); /* (mid - r, mid + r) */

    /* The acceptance test on (x, v), v = c s (eig3_accept): (r0, r1) and r2 of B v - x v */
    {
        const __m128d v01 = _mm_mul_pd(C01, s), v2 = SPLAT0(_mm_mul_sd(C2, s));
        const __m128d v0 = SPLAT0(v01), v1 = SPLAT1(v01), w02 = _mm_unpackhi_pd(Yd, Zd);
        const __m128d tol = _mm_set_sd(EIG3_RES_TOL * unit);
        R01 = _mm_add_pd(_mm_add_pd(_mm_mul_pd(Xd, v0), _mm_mul_pd(HI_LO(Xd, Yd), v1)),
                         _mm_mul_pd(w02, v2));
        R2 = _mm_mul_pd(w02, v01);
        R2 = _mm_add_sd(_mm_add_sd(R2, SPLAT1(R2)), _mm_mul_sd(Zd, v2));
        R01 = _mm_mul_pd(R01, R01);
        sum = _mm_add_sd(_mm_add_sd(R01, SPLAT1(R01)), _mm_mul_sd(R2, R2));
        probe = _mm_add_sd(_mm_add_sd(_mm_add_sd(SPLAT1(L), CS), SPLAT1(CS)), su);
        sum = _mm_add_sd(sum, _mm_mul_sd(zero, probe));
        ok = _mm_cvtsd_f64(sum) <= _mm_cvtsd_f64(_mm_mul_sd(tol, tol));
        for (i = 0; i < 3; ++i)
            V[3 * i + 2 - 2 * neg] = _mm_cvtsd_f64(i == 0 ? v01 : i == 1 ? v1 : v2);
    }
    /* The pair's columns: (x1, x2)_i = (cs, sn) ui + (-sw, cw) gi, (ui, gi) = (u_i, g_i) su */
    for (i = 0; i < 3; ++i) {
        const __m128d ug = _mm_mul_pd(i == 0 ? UG0 : i == 1 ? UG1 : UG2, su);
        _mm_storeu_pd(V + 3 * i + neg,
                      _mm_add_pd(_mm_mul_pd(CS, SPLAT0(ug)), _mm_mul_pd(NW, SPLAT1(ug))));
    }
    *x_out = _mm_cvtsd_f64(x);
    *l12 = L;
    *neg_out = neg;
    return ok;
}

/* eig3_closed_scalar's interface and results, by eig3_closed_lanes. */
static int eig3_closed(const double b[6], double unit, double lam[3], double X[9])
{
    __m128d l12;
    double x;
    int neg;
    const __m128d Xb = _mm_loadu_pd(b), Yb = SWAP(_mm_loadu_pd(b + 2));
    const __m128d Zb = SWAP(_mm_loadu_pd(b + 4));
    const int ok = eig3_closed_lanes(Xb, Yb, Zb, off_squares2(Xb, Yb, Zb), unit, X, &x, &l12,
                                     &neg);
    lam[2 - 2 * neg] = x;
    _mm_storeu_pd(lam + neg, l12);
    return ok;
}
#else
#define eig3_closed eig3_closed_scalar
#endif

static void set_identity(double V[9])
{
    memset(V, 0, 9 * sizeof V[0]);
    V[0] = V[4] = V[8] = 1.0;
}

#endif /* !EIGCAL_SMALL */

static void set_nan(double w[3], double V[9])
{
    int i;
    for (i = 0; i < 3; ++i)
        w[i] = NAN;
    for (i = 0; i < 9; ++i)
        V[i] = NAN;
}

#ifndef EIGCAL_SMALL
/* Step 1 on the upper triangle a (in place): a <- (a 2^-k1 - m I) 2^-k2, with *unit
 * the power of two 2^e <= max|a| < 2^(e+1) of the result (the shifted diagonal is
 * computed from differences, see step 1). Returns 0 for the zero matrix, 1 for a multiple of
 * I (eigenvalue m 2^k1), else 2. For 2^-12 <= max|B| < 2^33, the
 * common case, B is not scaled (k2 = 0): eig3_closed is exact in its scale there (see
 * there), so the results are those for the normalised B, bit for bit, and the exponent
 * extraction and the six multiplications stay off the chain of dependent operations. */
static int eig3_normalise(double a[6], int *k1, double *m, int *k2, double *unit)
{
    double amax = max_abs6(a), bmax, a00;
    if (amax == 0.0)
        return 0;
    /* For 2^-300 <= max|A| <= 2^300 the scaling of A can be skipped: the shift below then
     * neither overflows nor loses anything against eps ||A|| (a subnormal sum is off by
     * at most 2^-1075), and B gets its own exact scaling anyway. */
    if (amax >= 0x1p-300 && amax <= 0x1p300) {
        *k1 = 0;
    } else {
        *k1 = exponent_of(amax);
        scale6(a, -*k1);
    }
    *m = (a[0] + a[3] + a[5]) * (1.0 / 3.0);
    a00 = a[0];
    {
        const double a11 = a[3], a22 = a[5];
        a[0] = ((a00 - a11) + (a00 - a22)) * (1.0 / 3.0);
        a[3] = ((a11 - a00) + (a11 - a22)) * (1.0 / 3.0);
        a[5] = ((a22 - a00) + (a22 - a11)) * (1.0 / 3.0);
    }
    bmax = max_abs6(a);
    if (bmax == 0.0) { /* equal diagonal entries (their differences are 0): A is a00 I */
        *m = a00;
        return 1;
    }
    {
        uint64_t bits;
        memcpy(&bits, &bmax, sizeof bits);
        bits &= (uint64_t)0x7ff << 52; /* bmax > 0: 2^e, or 0 for a subnormal bmax */
        memcpy(unit, &bits, sizeof *unit);
    }
    if (*unit >= 0x1p-12 && *unit <= 0x1p32) {
        *k2 = 0;
        return 2;
    }
    *unit = 1.0;
    *k2 = exponent_of(bmax);
    if (*k2 >= -1000) { /* the common case, inline: one multiplication per entry */
        const double sc = pow2i(-*k2);
        a[0] *= sc; a[1] *= sc; a[2] *= sc; a[3] *= sc; a[4] *= sc; a[5] *= sc;
    } else {
        scale6(a, -*k2);
    }
    return 2;
}

/* The whole solver, for any A: the definition of its results (eig3_sym_lanes gives the same
 * bits for its common case). */
#if EIG3_LANES
EIG3_COLD
#endif
static int eig3_sym_general(const double A[9], double w[3], double V[9])
{
    double a[6], m = 0.0, unit = 1.0, lam[3];
    int k1 = 0, k2 = 0, kind;

    a[0] = A[0]; a[1] = A[1]; a[2] = A[2];
    a[3] = A[4]; a[4] = A[5]; a[5] = A[8];
    /* 0 x is (+-)0 for every finite x and NaN for NaN and infinities: one test for six. */
    if (!(0.0 * a[0] + 0.0 * a[1] + 0.0 * a[2] + 0.0 * a[3] + 0.0 * a[4] + 0.0 * a[5]
          == 0.0)) {
        set_nan(w, V);
        return EIGCAL_ENONFINITE;
    }

    kind = eig3_normalise(a, &k1, &m, &k2, &unit);
    if (kind < 2) { /* A = 0 or A = m 2^k1 I, exactly */
        w[0] = w[1] = w[2] = kind == 0 ? 0.0 : scale2(m, k1);
        set_identity(V);
        return EIGCAL_OK;
    }

    if (!eig3_closed(a, unit, lam, V)) {
        eig3_jacobi(a, lam, V);
    }

    if (k1 >= -1000 && k1 <= 1000 && k2 >= -1000) { /* |w| < 3 2^1001: no overflow */
        const double s1 = pow2i(k1), s2 = pow2i(k2);
        w[0] = (m + lam[0] * s2) * s1;
        w[1] = (m + lam[1] * s2) * s1;
        w[2] = (m + lam[2] * s2) * s1;
        return EIGCAL_OK;
    }
    w[0] = scale2(m + scale2(lam[0], k2), k1);
    w[1] = scale2(m + scale2(lam[1], k2), k1);
    w[2] = scale2(m + scale2(lam[2], k2), k1);
    if (!(isfinite(w[0]) && isfinite(w[1]) && isfinite(w[2]))) { /* beyond DBL_MAX */
        set_nan(w, V);
        return EIGCAL_ENONFINITE;
    }
    return EIGCAL_OK;
}

#if EIG3_LANES
/* eig3_sym_general's common case in lanes: 2^-300 <= max|A| <= 2^300
 * (A is not scaled, k1 = 0), 2^-12 <= max|B| < 2^33 (B is not scaled, k2 = 0) and the closed
 * form accepted; then w = m + lam, which is (m + lam 2^k2) 2^k1 there, and the
 * results are eig3_sym_general's, bit for bit. Returns 0, having written at most V, when A
 * is not such a case. A is held as X = (a00, a01), Y = (a11, a02), Z = (a22, a12), as
 * eig3_closed_lanes takes it, and the shift acts on lane 0 alone. */
static int eig3_sym_lanes(const double A[9], double w[3], double V[9])
{
    const __m128d sign = _mm_set1_pd(-0.0);
    const __m128d third = _mm_set_sd(1.0 / 3.0);
    __m128d X = _mm_loadu_pd(A);
    __m128d Y = _mm_loadh_pd(_mm_load_sd(A + 4), A + 2);
    __m128d Z = _mm_loadh_pd(_mm_load_sd(A + 8), A + 5);
    __m128d mx, m, off2, l12;
    double amax, unit, x;
    int neg;
    /* 2^-300 <= max|A| <= 2^300, false for infinities. maxpd may drop a NaN (it returns
     * its second operand when either is one), but a NaN anywhere in A makes p^2, p and x
     * NaN, hence every entry of adj(C), c and |U'|^2, and su in the acceptance test's probe:
     * the closed form rejects its result and eig3_sym_general reports the NaN. */
    mx = _mm_max_pd(_mm_max_pd(_mm_andnot_pd(sign, X), _mm_andnot_pd(sign, Y)),
                    _mm_andnot_pd(sign, Z));
    amax = _mm_cvtsd_f64(_mm_max_sd(mx, SPLAT1(mx)));
    if (!(amax >= 0x1p-300 && amax <= 0x1p300))
        return 0;
    off2 = off_squares2(X, Y, Z); /* from the loads, in parallel with the shift */
    m = _mm_mul_sd(_mm_add_sd(_mm_add_sd(X, Y), Z), third);
    {
        /* b00 = ((a00 - a11) + (a00 - a22)) / 3 etc. (eig3_normalise), lane 1 kept */
        const __m128d X0 = X, Y0 = Y;
        X = _mm_mul_sd(_mm_add_sd(_mm_sub_sd(X, Y0), _mm_sub_sd(X, Z)), third);
        Y = _mm_mul_sd(_mm_add_sd(_mm_sub_sd(Y, X0), _mm_sub_sd(Y, Z)), third);
        Z = _mm_mul_sd(_mm_add_sd(_mm_sub_sd(Z, X0), _mm_sub_sd(Z, Y0)), third);
    }
    mx = _mm_max_pd(_mm_max_pd(_mm_andnot_pd(sign, X), _mm_andnot_pd(sign, Y)),
                    _mm_andnot_pd(sign, Z));
    /* unit = 2^e <= max|B| < 2^(e+1) from the exponent bits (0 for B = 0) */
    unit = _mm_cvtsd_f64(_mm_and_pd(_mm_max_sd(mx, SPLAT1(mx)),
                                    _mm_castsi128_pd(_mm_set_epi32(0, 0, 0x7ff00000, 0))));
    if (!(unit >= 0x1p-12 && unit <= 0x1p32))
        return 0;
    if (!eig3_closed_lanes(X, Y, Z, off2, unit, V, &x, &l12, &neg))
        return 0;
    _mm_storeu_pd(w + neg, _mm_add_pd(SPLAT0(m), l12));
    w[2 - 2 * neg] = _mm_cvtsd_f64(m) + x;
    return 1;
}
#endif

int eigcal_eig3_sym(const double A[9], double w[3], double V[9])
{
#if EIG3_LANES
    if (eig3_sym_lanes(A, w, V))
        return EIGCAL_OK;
#endif
    return eig3_sym_general(A, w, V);
}

#else /* EIGCAL_SMALL */

/* Cyclic Jacobi is backward stable for any symmetric matrix without the closed form's shift
 * (its residual and orthogonality are a few eps ||A|| whatever the spread of the entries),
 * and its tests are relative: A is only scaled by exact powers of two, first by 2^200 when
 * it is tiny (subnormal entries become normal), then by 1/unit, unit the power of two with
 * unit <= max|A| < 2 unit, so that the rotations' squares neither over- nor underflow. The
 * zero matrix comes out as w = 0, V = I, no rotation taken. test_eig3_small holds this path
 * to the host's contract (64 eps) over the same families. */
int eigcal_eig3_sym(const double A[9], double w[3], double V[9])
{
    static const unsigned char upper[6] = {0, 1, 2, 4, 5, 8};
    double a[6], lam[3], amax = 0.0, pre, unit = 1.0, inv, probe = 0.0;
    int i;

    for (i = 0; i < 6; ++i) {
        a[i] = A[upper[i]];
        probe += 0.0 * a[i]; /* NaN for a NaN or an infinity */
        if (fabs(a[i]) > amax)
            amax = fabs(a[i]);
    }
    if (!(probe == 0.0)) {
        set_nan(w, V);
        return EIGCAL_ENONFINITE;
    }
    pre = amax < 0x1p-900 ? 0x1p200 : 1.0;
    amax *= pre;
    if (amax > 0.0) {
        uint64_t bits;
        memcpy(&bits, &amax, sizeof bits);
        bits &= (uint64_t)0x7ff << 52; /* amax is normal here: 2^e <= amax */
        memcpy(&unit, &bits, sizeof unit);
    }
    inv = 1.0 / unit;
    for (i = 0; i < 6; ++i)
        a[i] = a[i] * pre * inv;
    eig3_jacobi(a, lam, V);
    for (i = 0; i < 3; ++i) {
        w[i] = lam[i] * unit / pre;
        if (!isfinite(w[i])) { /* beyond DBL_MAX */
            set_nan(w, V);
            return EIGCAL_ENONFINITE;
        }
    }
    return EIGCAL_OK;
}
#endif /* EIGCAL_SMALL */
