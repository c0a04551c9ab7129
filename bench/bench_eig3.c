/*
 * bench_eig3.c: eigcal_eig3_sym against LAPACKE_dsyev and LAPACKE_dsyevd (eigenvalues and
 * eigenvectors, the same job) over the same 10^6 symmetric 3x3 matrices, for two workloads:
 *
 *   random: entries uniform in [-1, 1] (indefinite, eigenvalues of either sign, the sign of
 *           the cubic's beta random: every data-dependent branch is a coin toss);
 *   lines:  the moment matrices the cost builds per line (src/core/cost.c): sum of r r^T
 *           over 20 unit rays along a great-circle arc of 0.1..1.5 rad with 1e-3 noise, so
 *           positive semi-definite with one tiny eigenvalue and a small middle one.
 *
 * Matrices come from a fixed-seed xorshift generator. Each solver is timed over the whole set
 * with the thread's CPU clock (CLOCK_THREAD_CPUTIME_ID: time-slicing by other processes on a
 * shared machine is not counted), best of 3 alternating runs; a checksum of every result goes
 * to a volatile sink so the compiler cannot drop work. Prints one line per workload and LAPACK
 * routine:
 *   bench eig3: OURS ns/matrix vs LAPACKE_dsyev THEIRS ns/matrix (RATIO x)
 * and the floors of the same loop: a call through the same interface that only reads the 6
 * entries and writes 12 doubles, and the latency of one square root followed by one division
 * (the least any normalised eigenvector needs after the eigenvalue; the solver's chain holds
 * four of each).
 */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include <math.h>

#include <lapacke.h>

#include "eigcal/eig3.h"

#define N_MATRICES 1000000
#define N_RUNS 3

static volatile double sink;

static double now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return (double)ts.tv_sec * 1e9 + (double)ts.tv_nsec;
}

static uint64_t xorshift64(uint64_t *s)
{
    uint64_t x = *s;
    x ^= x << 13;
    x ^= x >> 7;
    x ^= x << 17;
    return *s = x;
}

static double uniform_sym(uint64_t *s)
{
    return (double)(xorshift64(s) >> 11) * (2.0 / 9007199254740992.0) - 1.0;
}

/* The random workload: entries uniform in [-1, 1]. */
static void fill_random(double *mats, long n, uint64_t *seed)
{
    long i;
    for (i = 0; i < n; ++i) {
        double *A = mats + 9 * i;
        A[0] = uniform_sym(seed); A[1] = uniform_sym(seed); A[2] = uniform_sym(seed);
        A[4] = uniform_sym(seed); A[5] = uniform_sym(seed); A[8] = uniform_sym(seed);
        A[3] = A[1]; A[6] = A[2]; A[7] = A[5];
    }
}

/* The lines workload: sum of r r^T over 20 noisy unit rays along a great-circle arc. */
static void fill_lines(double *mats, long n, uint64_t *seed)
{
    long i;
    int k, j;
    for (i = 0; i < n; ++i) {
        double *A = mats + 9 * i, a[3], b[3], na = 0.0, ab = 0.0, nb = 0.0, t0, span;
        for (j = 0; j < 3; ++j) {
            a[j] = uniform_sym(seed);
            b[j] = uniform_sym(seed);
            na += a[j] * a[j];
        }
        na = 1.0 / sqrt(na + 1e-300);
        for (j = 0; j < 3; ++j) {
            a[j] *= na;
            ab += a[j] * b[j];
        }
        for (j = 0; j < 3; ++j) {
            b[j] -= ab * a[j];
            nb += b[j] * b[j];
        }
        nb = 1.0 / sqrt(nb + 1e-300);
        t0 = 3.0 * uniform_sym(seed);
        span = 0.8 + 0.7 * uniform_sym(seed);
        for (j = 0; j < 9; ++j)
            A[j] = 0.0;
        for (k = 0; k < 20; ++k) {
            const double t = t0 + span * k / 19.0, c = cos(t), s = sin(t) * nb;
            double r[3], nr = 0.0;
            for (j = 0; j < 3; ++j) {
                r[j] = c * a[j] + s * b[j] + 1e-3 * uniform_sym(seed);
                nr += r[j] * r[j];
            }
            nr = 1.0 / nr;
            A[0] += r[0] * r[0] * nr; A[1] += r[0] * r[1] * nr; A[2] += r[0] * r[2] * nr;
            A[4] += r[1] * r[1] * nr; A[5] += r[1] * r[2] * nr; A[8] += r[2] * r[2] * nr;
        }
        A[3] = A[1]; A[6] = A[2]; A[7] = A[5];
    }
}

/* The floor of the call: the same interface, reading the upper triangle and writing w and V.
 * Called through a volatile pointer so that it is a real call, as the solver's is. */
static int trivial_solver(const double A[9], double w[3], double V[9])
{
    w[0] = A[0]; w[1] = A[4]; w[2] = A[8];
    V[0] = A[1]; V[1] = A[2]; V[2] = A[5];
    V[3] = A[0]; V[4] = A[4]; V[5] = A[8];
    V[6] = A[1]; V[7] = A[2]; V[8] = A[5];
    return 0;
}

static int (*volatile trivial_call)(const double *, double *, double *) = trivial_solver;

/* The latency of one square root followed by one division, in ns: y <- 1 / sqrt(y + 1). */
static double sqrt_div_latency(void)
{
    const long n = 20000000;
    double y = 1.0, t0;
    long i;
    t0 = now_ns();
    for (i = 0; i < n; ++i)
        y = 1.0 / sqrt(y + 1.0);
    t0 = (now_ns() - t0) / (double)n;
    sink += y;
    return t0;
}

enum solver { OURS, DSYEV, DSYEVD, TRIVIAL };

/* One pass over all matrices with the given solver; returns ns per matrix, or -1 on error. */
static double run_once(enum solver which, const double *mats, long n)
{
    double sum = 0.0, t0, t1;
    long i;
    t0 = now_ns();
    for (i = 0; i < n; ++i) {
        double a[9], w[3], V[9];
        int rc;
        if (which == OURS || which == TRIVIAL) {
            rc = which == OURS ? eigcal_eig3_sym(mats + 9 * i, w, V)
                               : trivial_call(mats + 9 * i, w, V);
            sum += w[0] + w[2] + V[0] + V[8];
        } else {
            memcpy(a, mats + 9 * i, sizeof a); /* LAPACK overwrites its input */
            rc = which == DSYEV ? LAPACKE_dsyev(LAPACK_ROW_MAJOR, 'V', 'U', 3, a, 3, w)
                                : LAPACKE_dsyevd(LAPACK_ROW_MAJOR, 'V', 'U', 3, a, 3, w);
            sum += w[0] + w[2] + a[0] + a[8];
        }
        if (rc != 0)
            return -1.0;
    }
    t1 = now_ns();
    sink += sum;
    return (t1 - t0) / (double)n;
}

/* Times the three solvers on one workload (best of N_RUNS alternating runs) and prints the
 * two lines; returns 0, or 1 if a solver failed. */
static int bench_workload(const char *name, const double *mats, double *floor_call)
{
    double ours = 1e300, theirs = 1e300, theirs_d = 1e300, triv = 1e300;
    int r;
    /* The runs of the solvers alternate, so a change of machine load or clock between them
     * affects all alike; each keeps its best run. */
    for (r = 0; r < N_RUNS; ++r) {
        double t0 = run_once(OURS, mats, N_MATRICES);
        double t1 = run_once(DSYEV, mats, N_MATRICES);
        double t2 = run_once(DSYEVD, mats, N_MATRICES);
        double t3 = run_once(TRIVIAL, mats, N_MATRICES);
        if (t0 < 0.0 || t1 < 0.0 || t2 < 0.0) {
            fprintf(stderr, "bench_eig3: error: a solver reported failure on a %s matrix\n",
                    name);
            return 1;
        }
        ours = t0 < ours ? t0 : ours;
        theirs = t1 < theirs ? t1 : theirs;
        theirs_d = t2 < theirs_d ? t2 : theirs_d;
        triv = t3 < triv ? t3 : triv;
    }
    printf("bench %s: %.1f ns/matrix vs LAPACKE_dsyev %.1f ns/matrix (%.1fx)\n", name, ours,
           theirs, theirs / ours);
    printf("bench %s: %.1f ns/matrix vs LAPACKE_dsyevd %.1f ns/matrix (%.1fx)\n", name, ours,
           theirs_d, theirs_d / ours);
    *floor_call = triv;
    return 0;
}

int main(void)
{
    double *mats = malloc(sizeof(double) * 9 * N_MATRICES);
    double floor_call, floor_call2, floor_chain;
    uint64_t seed = 0x2013e16ca1f1u;
    if (mats == NULL) {
        fprintf(stderr, "bench_eig3: error: out of memory for %d matrices\n", N_MATRICES);
        return 1;
    }
    fill_random(mats, N_MATRICES, &seed);
    if (bench_workload("eig3", mats, &floor_call)) {
        free(mats);
        return 1;
    }
    fill_lines(mats, N_MATRICES, &seed);
    if (bench_workload("eig3-lines", mats, &floor_call2)) {
        free(mats);
        return 1;
    }
    free(mats);
    floor_chain = sqrt_div_latency();
    printf("bench eig3 floor: call reading 6 and writing 12 doubles %.1f ns/matrix; "
           "dependent sqrt + division %.1f ns\n",
           floor_call < floor_call2 ? floor_call : floor_call2, floor_chain);
    return 0;
}
