/*
 * bench_eig3.c: eigcal_eig3_sym against LAPACKE_dsyev and LAPACKE_dsyevd (eigenvalues and
 * eigenvectors, the same job) over the same 10^6 random symmetric 3x3 matrices.
 *
 * Entries uniform in [-1, 1] from a fixed-seed xorshift generator. Each solver is timed with
 * CLOCK_MONOTONIC over the whole set, best of 3 alternating runs; a checksum of every result
 * goes to a volatile sink so the compiler cannot drop work. Prints one line per LAPACK
 * routine:
 *   bench eig3: OURS ns/matrix vs LAPACKE_dsyev THEIRS ns/matrix (RATIO x)
 */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include <lapacke.h>

#include "eigcal/eig3.h"

#define N_MATRICES 1000000
#define N_RUNS 3

static volatile double sink;

static double now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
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

enum solver { OURS, DSYEV, DSYEVD };

/* One pass over all matrices with the given solver; returns ns per matrix, or -1 on error. */
static double run_once(enum solver which, const double *mats, long n)
{
    double sum = 0.0, t0, t1;
    long i;
    t0 = now_ns();
    for (i = 0; i < n; ++i) {
        double a[9], w[3], V[9];
        int rc;
        if (which == OURS) {
            rc = eigcal_eig3_sym(mats + 9 * i, w, V);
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

int main(void)
{
    double *mats = malloc(sizeof(double) * 9 * N_MATRICES);
    double ours, theirs, theirs_d;
    uint64_t seed = 0x2013e16ca1f1u;
    long i;
    int r;
    if (mats == NULL) {
        fprintf(stderr, "bench_eig3: error: out of memory for %d matrices\n", N_MATRICES);
        return 1;
    }
    for (i = 0; i < N_MATRICES; ++i) {
        double *A = mats + 9 * i;
        A[0] = uniform_sym(&seed); A[1] = uniform_sym(&seed); A[2] = uniform_sym(&seed);
        A[4] = uniform_sym(&seed); A[5] = uniform_sym(&seed); A[8] = uniform_sym(&seed);
        A[3] = A[1]; A[6] = A[2]; A[7] = A[5];
    }
    /* The runs of the three solvers alternate, so a change of machine load or clock
     * between them affects all three alike; each keeps its best run. */
    ours = theirs = theirs_d = 1e300;
    for (r = 0; r < N_RUNS; ++r) {
        double t0 = run_once(OURS, mats, N_MATRICES);
        double t1 = run_once(DSYEV, mats, N_MATRICES);
        double t2 = run_once(DSYEVD, mats, N_MATRICES);
        if (t0 < 0.0 || t1 < 0.0 || t2 < 0.0) {
            fprintf(stderr, "bench_eig3: error: a solver reported failure on a random "
                            "matrix\n");
            free(mats);
            return 1;
        }
        ours = t0 < ours ? t0 : ours;
        theirs = t1 < theirs ? t1 : theirs;
        theirs_d = t2 < theirs_d ? t2 : theirs_d;
    }
    free(mats);
    printf("bench eig3: %.1f ns/matrix vs LAPACKE_dsyev %.1f ns/matrix (%.1fx)\n", ours, theirs,
           theirs / ours);
    printf("bench eig3: %.1f ns/matrix vs LAPACKE_dsyevd %.1f ns/matrix (%.1fx)\n", ours,
           theirs_d, theirs_d / ours);
    return 0;
}
