/* bench calibrate: one calibration of about 50,000 points at K = 5 by eigcal's LM (analytic
 * gradient and the paper's Hessian) against the same cost minimised by LM with
 * finite-difference derivatives and by GSL's Nelder-Mead simplex. Same data, same start,
 * same fixed weights. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <gsl/gsl_multimin.h>

#include "eigcal/linalg.h"
#include "eigcal/lm.h"
#include "host/synth/synthlines.h"
#include "testutil.h"

#define K 5
#define P (K + 3)

static struct eigcal_lines L;
static struct eigcal_model base;
static double gamma_w[3];
static double *work;
static size_t nwork;
static unsigned use = EIGCAL_USE_ALL | EIGCAL_USE_PIXEL_WEIGHTS;
static long nevals;

static double clock_s(clockid_t id)
{
    struct timespec t;
    clock_gettime(id, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static double now(void) { return clock_s(CLOCK_MONOTONIC); }

/* The cost at parameters c (a large value off the valid branch). */
static double cost_at(const double *c)
{
    struct eigcal_model m = base;
    double t;
    nevals++;
    eigcal_model_set_params(&m, c);
    if (eigcal_model_check(&m) || eigcal_cost_eval(&m, &L, use, gamma_w, NULL, &t, NULL, NULL, work, nwork)) return 1e30;
    return t;
}

static const double scale[P] = {1e-3, 1e-3, 1e-3, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10};

/* LM with central-difference gradient and Hessian (the way calibrations were done before
 * analytic eigenvalue derivatives): same damping, and the same step test and stopping rule
 * as eigcal's (eigcal_lm_step_test). */
static int fd_lm(double *c, int max_iter, double *Jout)
{
    double J = cost_at(c), lambda = 1e-4;
    int it;
    for (it = 1; it <= max_iter; it++) {
        double g[P], H[P * P], Hd[P * P], dc[P], cn[P], h[P];
        int i, j, done = 0;
        for (i = 0; i < P; i++) h[i] = scale[i] * 10.0;
        for (i = 0; i < P; i++) {
            double cp[P], cm[P];
            memcpy(cp, c, sizeof cp);
            memcpy(cm, c, sizeof cm);
            cp[i] += h[i];
            cm[i] -= h[i];
            g[i] = (cost_at(cp) - cost_at(cm)) / (2 * h[i]);
        }
        for (i = 0; i < P; i++)
            for (j = i; j < P; j++) {
                double cpp[P], cpm[P], cmp[P], cmm[P];
                memcpy(cpp, c, sizeof cpp); memcpy(cpm, c, sizeof cpm); memcpy(cmp, c, sizeof cmp); memcpy(cmm, c, sizeof cmm);
                cpp[i] += h[i]; cpp[j] += h[j];
                cpm[i] += h[i]; cpm[j] -= h[j];
                cmp[i] -= h[i]; cmp[j] += h[j];
                cmm[i] -= h[i]; cmm[j] -= h[j];
                H[i * P + j] = H[j * P + i] = (cost_at(cpp) - cost_at(cpm) - cost_at(cmp) + cost_at(cmm)) / (4 * h[i] * h[j]);
            }
        for (;;) {
            double Jn, step = 0.0;
            memcpy(Hd, H, sizeof Hd);
            for (i = 0; i < P; i++) { Hd[i * P + i] += lambda * fabs(H[i * P + i]); dc[i] = -g[i]; }
            if (eigcal_chol_solve(P, Hd, dc) == EIGCAL_OK) {
                for (i = 0; i < P; i++) { cn[i] = c[i] + dc[i]; step = fmax(step, fabs(dc[i]) / scale[i]); }
                Jn = cost_at(cn);
                if (eigcal_lm_step_test(P, g, dc, step, lambda, J, Jn, &done)) {
                    memcpy(c, cn, sizeof cn);
                    J = Jn;
                    lambda = fmax(lambda / 10, 1e-12);
                    break;
                }
                if (done) break;
            }
            lambda *= 10;
            if (lambda > 1e16) { done = 1; break; }
        }
        if (done) break;
    }
    *Jout = J;
    return it;
}

static double nm_f(const gsl_vector *x, void *p)
{
    double c[P];
    int i;
    (void)p;
    for (i = 0; i < P; i++) c[i] = gsl_vector_get(x, (size_t)i) * scale[i] * 1e3;
    return cost_at(c);
}

int main(void)
{
    struct tu_lens lens;
    struct eigcal_lineset ls;
    struct eigcal_synthlines_options so;
    struct eigcal_model start, m;
    struct eigcal_lm_options o = eigcal_lm_options_default();
    struct eigcal_lm_report rep;
    double c0[P], c[P], t0, t_ours = 0.0, t_fd, t_nm, J_ours, J_fd, J_nm, one[3] = {1, 1, 1}, j0[3];
    int it_fd, it_nm = 0, status, i;
    char err[256];

    tu_lens(0, &lens);
    so = eigcal_synthlines_defaults(lens.width, lens.height);
    so.spacing = 1.25;
    so.noise = 0.3;
    so.seed = 11;
    so.theta_keep_deg = 0.5 * lens.fov_deg;
    if (eigcal_synthlines_make(&lens.model, &so, &ls, err, sizeof err)) { fprintf(stderr, "%s\n", err); return 1; }
    L = eigcal_lineset_view(&ls);
    nwork = eigcal_lm_work_doubles(P, L.nlines);
    work = malloc(nwork * sizeof *work);
    eigcal_guess(&start, EIGCAL_PROJ_STEREOGRAPHIC, lens.width, lens.height, &L, NULL, 190.0);
    eigcal_model_set_degree(&start, K);
    base = start;
    eigcal_cost_eval(&start, &L, use, one, j0, NULL, NULL, NULL, work, nwork);
    for (i = 0; i < 3; i++) gamma_w[i] = j0[i];
    eigcal_model_get_params(&start, c0);

    /* ours; EIGCAL_BENCH_OURS=N: only eigcal's fit, N times (best wall and CPU time), with J
     * and the parameters to every digit (for profiling and for checking that a change keeps
     * the bits) */
    o.weighting = EIGCAL_WEIGHT_FIXED;
    memcpy(o.gamma, gamma_w, sizeof gamma_w);
    {
        const char *e = getenv("EIGCAL_BENCH_OURS");
        const int reps = e ? (atoi(e) > 1 ? atoi(e) : 1) : 1;
        double t_cpu = 0.0;
        int r;
        for (r = 0; r < reps; r++) {
            double w0, c0s, tw, tc;
            m = start;
            c0s = clock_s(CLOCK_PROCESS_CPUTIME_ID);
            w0 = now();
            eigcal_lm_fit(&m, &L, &o, &rep, work, nwork);
            tw = now() - w0;
            tc = clock_s(CLOCK_PROCESS_CPUTIME_ID) - c0s;
            if (r == 0 || tw < t_ours) t_ours = tw;
            if (r == 0 || tc < t_cpu) t_cpu = tc;
        }
        J_ours = rep.total_final;
        if (e) {
            printf("bench calibrate: %.1f ms (%.1f ms CPU, best of %d; %d it, J=%.17g, c =", 1e3 * t_ours,
                   1e3 * t_cpu, reps, rep.iterations, J_ours);
            eigcal_model_get_params(&m, c);
            for (i = 0; i < P; i++) printf(" %.17g", c[i]);
            printf(")\n");
            free(work);
            eigcal_lineset_free(&ls);
            return 0;
        }
    }

    /* finite-difference LM */
    memcpy(c, c0, sizeof c);
    nevals = 0;
    t0 = now();
    it_fd = fd_lm(c, 200, &J_fd);
    t_fd = now() - t0;

    /* Nelder-Mead (GSL nmsimplex2), parameters scaled to the stopping thresholds */
    {
        const gsl_multimin_fminimizer_type *T = gsl_multimin_fminimizer_nmsimplex2;
        gsl_multimin_fminimizer *s = gsl_multimin_fminimizer_alloc(T, P);
        gsl_vector *x = gsl_vector_alloc(P), *ss = gsl_vector_alloc(P);
        gsl_multimin_function F;
        F.n = P;
        F.f = nm_f;
        F.params = NULL;
        for (i = 0; i < P; i++) {
            gsl_vector_set(x, (size_t)i, c0[i] / (scale[i] * 1e3));
            gsl_vector_set(ss, (size_t)i, i < 3 ? 5.0 : 50.0);
        }
        gsl_multimin_fminimizer_set(s, &F, x, ss);
        t0 = now();
        do {
            it_nm++;
            if (gsl_multimin_fminimizer_iterate(s)) break;
            status = gsl_multimin_test_size(gsl_multimin_fminimizer_size(s), 1e-3);
        } while (status == GSL_CONTINUE && it_nm < 20000);
        t_nm = now() - t0;
        J_nm = s->fval;
        gsl_vector_free(x);
        gsl_vector_free(ss);
        gsl_multimin_fminimizer_free(s);
    }
    printf("# %d points, %d lines, K=%d, same start and weights; J is the weighted cost (eq. 43)\n", ls.npoints, L.nlines, K);
    printf("bench calibrate-vs-fd-lm: %.1f ms (%d it, J=%.6g) vs fd-LM %.1f ms (%d it, J=%.6g) (%.1fx)\n", 1e3 * t_ours,
           rep.iterations, J_ours, 1e3 * t_fd, it_fd, J_fd, t_fd / t_ours);
    printf("bench calibrate-vs-nelder-mead: %.1f ms (%d it, J=%.6g) vs GSL nmsimplex2 %.1f ms (%d it, J=%.6g) (%.1fx)\n",
           1e3 * t_ours, rep.iterations, J_ours, 1e3 * t_nm, it_nm, J_nm, t_nm / t_ours);
    free(work);
    eigcal_lineset_free(&ls);
    return 0;
}
