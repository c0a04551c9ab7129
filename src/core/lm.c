/*
 * Levenberg-Marquardt over the eigenvalue costs (paper section 7.1), the degree ladder, the
 * starting guess, uncertainty and diagnostics. See eigcal/lm.h.
 *
 * The Hessian used for the step is the paper's (eqs. 32, 37, 42): the Gauss-Newton-type
 * approximation that is exact at a noise-free solution. It is not positive semi-definite
 * in general: far from the solution its eigenvector-correction terms can outweigh the
 * Gauss-Newton part and make diagonal entries (or the whole matrix) indefinite. So the
 * step damps with Marquardt's |H_ii| (damped_step: H + lambda diag(|H_ii|), floored at
 * 1e-12 of the largest), and when Cholesky still refuses the damped matrix, or the step
 * does not lower J, lambda rises tenfold (a large enough lambda makes the scaled matrix
 * diagonally dominant, hence positive definite) until lambda passes 1e16 (stalled).
 */
#include <math.h>
#include <float.h>
#include <stddef.h>
#include "eigcal/lm.h"
#include "eigcal/linalg.h"
#include "core/model_internal.h"

const char *eigcal_stop_name(int stop)
{
    switch (stop) {
    case EIGCAL_STOP_CONVERGED: return "converged";
    case EIGCAL_STOP_MAX_ITER: return "iteration cap";
    case EIGCAL_STOP_STALLED: return "stalled";
    case EIGCAL_STOP_FAILED: return "failed";
    default: return "none";
    }
}

struct eigcal_lm_options eigcal_lm_options_default(void)
{
    struct eigcal_lm_options o;
    o.use = EIGCAL_USE_ALL | EIGCAL_USE_PIXEL_WEIGHTS;
    o.weighting = EIGCAL_WEIGHT_STATISTICAL;
    o.line_weight_out = NULL;
    o.ortho_weight_out = NULL;
    o.gamma[0] = o.gamma[1] = o.gamma[2] = 1.0;
    o.max_iter = 200;
    o.lambda0 = 1e-4;
    o.eps_center = 1e-3;
    o.eps_a1 = 1e-5;
    o.eps_ratio = 0.1;
    o.fix_center = 0;
    o.stat_rounds = 2;
    o.stat_only = 0;
    o.progress = NULL;
    o.user = NULL;
    return o;
}

size_t eigcal_lm_work_doubles(int nparams, int nlines)
{
    return EIGCAL_LM_WORK_DOUBLES(nparams, nlines);
}

/* The lines of group g: count[g] when counted in scratch (dof_counted), else counted here. */
static double group_lines(const struct eigcal_lines *L, const double *count, int g)
{
    int k, n = 0;
    if (count) return count[g];
    for (k = 0; k < L->nlines; k++) n += L->line_group[k] == g;
    return (double)n;
}

/* Lines per group counted in scratch (ngroups doubles), one pass: linear in lines + groups
 * (a count over all lines per group and per pair was quadratic: 5 s per call at 10^5 lines
 * in 11111 groups). Without scratch (eigcal_cost_dof) the count is taken per group and per
 * pair, with the same sums. */
static void dof_counted(const struct eigcal_lines *L, unsigned use, double dof[3], double *count)
{
    int k, g, p;
    dof[0] = dof[1] = dof[2] = 0.0;
    for (k = 0; k < L->nlines; k++) dof[0] += (double)(L->line_start[k + 1] - L->line_start[k] - 2);
    if (L->line_group) {
        if (count) {
            for (g = 0; g < L->ngroups; g++) count[g] = 0.0;
            for (k = 0; k < L->nlines; k++)
                if (L->line_group[k] >= 0 && L->line_group[k] < L->ngroups) count[L->line_group[k]] += 1.0;
        }
        for (g = 0; g < L->ngroups; g++) {
            const double n = group_lines(L, count, g);
            if (n > 2.0) dof[1] += n - 2.0;
        }
        /* pairs whose groups both have a direction (two lines or more) */
        for (p = 0; p < L->northo; p++)
            dof[2] += group_lines(L, count, L->ortho[2 * p]) >= 2.0
                      && group_lines(L, count, L->ortho[2 * p + 1]) >= 2.0;
    }
    if (!(use & EIGCAL_USE_COLLINEAR)) dof[0] = 0.0;
    if (!(use & EIGCAL_USE_PARALLEL) || L->ngroups == 0) dof[1] = 0.0;
    if (!(use & EIGCAL_USE_ORTHO) || L->northo == 0) dof[2] = 0.0;
}

void eigcal_cost_dof(const struct eigcal_lines *L, unsigned use, double dof[3])
{
    dof_counted(L, use, dof, NULL);
}

/* Per-parameter stopping thresholds (paper section 7.3). */
static void thresholds(const struct eigcal_model *m, const struct eigcal_lm_options *o, double *eps)
{
    double e = o->eps_a1;
    int k;
    eps[0] = eps[1] = eps[2] = o->eps_center;
    for (k = 0; k < m->degree; k++) {
        eps[3 + k] = e;
        e *= o->eps_ratio;
    }
}

/* Zero the weights of terms not in use (or with nothing to act on). */
static void weights_mask(unsigned use, const struct eigcal_lines *L, double gamma[3])
{
    if (!(use & EIGCAL_USE_COLLINEAR)) gamma[0] = 0.0;
    if (!(use & EIGCAL_USE_PARALLEL) || L->ngroups == 0) gamma[1] = 0.0;
    if (!(use & EIGCAL_USE_ORTHO) || L->northo == 0) gamma[2] = 0.0;
}

/* Weights from the unweighted costs: the paper's initial values, or residual variances.
 * A term that is exactly zero (noise-free data at the truth) gets a tiny floor so that it
 * still contributes its curvature. */
static void weights_from(const double j[3], const double dof[3], int variance, const unsigned use,
                         const struct eigcal_lines *L, double gamma[3])
{
    int i;
    for (i = 0; i < 3; i++) {
        double d = dof[i] > 1.0 ? dof[i] : 1.0;
        double v = variance ? j[i] / d : j[i];
        double floor_v = 1e-28 * (variance ? 1.0 : d);
        gamma[i] = v > floor_v ? v : floor_v;
    }
    weights_mask(use, L, gamma);
}

/* Raw costs at m with unit weights, for choosing weights. */
static int raw_costs(const struct eigcal_model *m, const struct eigcal_lines *L, unsigned use,
                     double j[3], double *work, size_t work_len)
{
    const double one[3] = {1.0, 1.0, 1.0};
    return eigcal_cost_eval(m, L, use, one, j, NULL, NULL, NULL, work, work_len);
}

/* Solve (H + lambda D) dc = -g, D = diag(|H_ii|) (floored), with fixed parameters held at
 * zero; EIGCAL_ESINGULAR (or Cholesky's error) when the damped matrix is not positive
 * definite, and the caller raises lambda. */
static int damped_step(int P, const double *H, const double *g, double lambda, int fix_center,
                       double *Hd, double *dc)
{
    int i, j;
    double dmax = 0.0;
    for (i = 0; i < P * P; i++) Hd[i] = H[i];
    for (i = 0; i < P; i++)
        if (fabs(H[i * P + i]) > dmax) dmax = fabs(H[i * P + i]);
    for (i = 0; i < P; i++) {
        /* Marquardt's scaling by |H_ii|: far from the solution the paper's Hessian can have
         * a negative diagonal entry (its eigenvector-correction terms outweigh the
         * Gauss-Newton part), and H_ii + lambda H_ii would then never turn positive */
        double d = H[i * P + i], a = fabs(d) > 1e-12 * dmax ? fabs(d) : 1e-12 * dmax + DBL_MIN;
        Hd[i * P + i] = d + lambda * a;
        dc[i] = -g[i];
    }
    if (fix_center)
        for (i = 0; i < 2; i++) {
            for (j = 0; j < P; j++) Hd[i * P + j] = Hd[j * P + i] = 0.0;
            Hd[i * P + i] = 1.0;
            dc[i] = 0.0;
        }
    {
        /* Solve the diagonally scaled system S Hd S y = S b, dc = S y with S = diag(Hd)^-1/2:
         * the diagonal of H spans 1e15 and more at high degree (a_k multiplies rho^(2k+1)),
         * and Cholesky's pivot test, relative to the largest diagonal entry, would refuse
         * every damped system although each is well conditioned after scaling. */
        double sc[EIGCAL_MAX_PARAMS];
        int rc;
        for (i = 0; i < P; i++) {
            double d = Hd[i * P + i];
            if (!(d > 0.0) || !isfinite(d)) return EIGCAL_ESINGULAR;
            sc[i] = 1.0 / sqrt(d);
        }
        for (i = 0; i < P; i++) {
            for (j = 0; j < P; j++) Hd[i * P + j] *= sc[i] * sc[j];
            dc[i] *= sc[i];
        }
        rc = eigcal_chol_solve(P, Hd, dc);
        if (rc) return rc;
        for (i = 0; i < P; i++) dc[i] *= sc[i];
        return EIGCAL_OK;
    }
}

/* The resolution of the cost, relative to J: far coarser than its ulps. Each line's
 * smallest eigenvalue carries an error of eps times its moment matrix's norm, (f / sigma)^2
 * times the eigenvalue itself (4e6 for fisheye1): glibc's libm without AVX2 and FMA
 * (GLIBC_TUNABLES=glibc.cpu.hwcaps=-AVX2,-FMA) moved J by 3e-11 of itself at the same
 * parameters, and sharper lines through a longer lens give some 10 times more. The last steps
 * of a fit lower J by 1e-11..1e-16 of itself (predicted), so the test Jn <= J there was a coin
 * toss decided by the last bits of the eigenvalues: one platform took a step and another did
 * not, or refused it and went on with more damping, and the calibrations differed by up to
 * 1e-4 px. */
#define LM_J_RESOLUTION 1e-9
/* A converged step is still refused when J rises by more than this, relative to J: far
 * beyond the rounding, a failure of the quadratic model. */
#define LM_J_RISE 1e-6

/* Converged (the paper's rule, section 7.3): every increment below its threshold (step < 1),
 * or, while the damping is light, a decrease predicted by the damped model,
 * pred = -g.dc - dc.(H + lambda D).dc / 2 = -g.dc / 2, within the cost's resolution (J can
 * confirm nothing more, and a further step could not be judged by it). A converged step is
 * taken unless J rose by more than LM_J_RISE |J| (with the cost's rounding noise Jn - J decides
 * nothing), and the fit stops when it is taken or when the damping is light (then no smaller
 * step can lower J). Any other step is taken when J does not rise: its predicted decrease
 * exceeds the noise of both costs, so that test is decided by the decrease, not by the
 * rounding. Each of the three boundaries lies far from the noise, so the fit's path and its
 * result do not depend on the last bits of the cost (test_lm moves every eigenvalue by up
 * to 1e-15 |A|; the calibrations agree to 1e-11 px). */
int eigcal_lm_step_test(int nparams, const double *grad, const double *dc, double step,
                        double lambda, double J, double Jn, int *converged)
{
    double pred = 0.0;
    int i, settled, taken;
    for (i = 0; i < nparams; i++) pred -= 0.5 * grad[i] * dc[i];
    settled = step < 1.0 || (lambda <= 1.0 && pred <= LM_J_RESOLUTION * fabs(J));
    taken = Jn < HUGE_VAL && Jn <= J + (settled ? LM_J_RISE * fabs(J) : 0.0);
    if (converged) *converged = settled && (taken || lambda <= 1.0);
    return taken;
}

static int fit_fixed(struct eigcal_model *m, const struct eigcal_lines *L,
                     const struct eigcal_lm_options *o, const double gamma[3],
                     struct eigcal_lm_report *rep, double *work, size_t work_len)
{
    const int P = m->degree + 3;
    const size_t cw = eigcal_cost_work_doubles(P, L->nlines);
    double *H, *Hd, *g, *c, *cn, *dc, *eps, *Hn, *gn;
    double J, jv[3], lambda = o->lambda0 > 0.0 ? o->lambda0 : 1e-4;
    struct eigcal_model trial;
    int rc, it, i;

    if (work_len < eigcal_lm_work_doubles(P, L->nlines)) return EIGCAL_ENOMEM;
    H = work + cw;
    Hd = H + P * P;
    g = Hd + P * P;
    c = g + P;
    cn = c + P;
    dc = cn + P;
    eps = dc + P;
    Hn = eps + P;
    gn = Hn + P * P;
    thresholds(m, o, eps);

    rep->degree = m->degree;
    rep->iterations = 0;
    rep->stop = EIGCAL_STOP_FAILED;
    for (i = 0; i < 3; i++) rep->gamma[i] = gamma[i];
    rc = eigcal_cost_eval(m, L, o->use, gamma, jv, &J, g, H, work, cw);
    if (rc) return rc;
    for (i = 0; i < 3; i++) rep->j_initial[i] = rep->j_final[i] = jv[i];
    rep->total_initial = rep->total_final = J;
    eigcal_model_get_params(m, c);
    rep->stop = EIGCAL_STOP_MAX_ITER;

    for (it = 1; it <= o->max_iter; it++) {
        int accepted = 0, done = 0, tries = 0, have_d = 0;
        double step = 0.0, Jn = HUGE_VAL, jn[3] = {0, 0, 0};
        for (;;) {
            rc = damped_step(P, H, g, lambda, o->fix_center, Hd, dc);
            if (rc == EIGCAL_OK) {
                step = 0.0;
                for (i = 0; i < P; i++) {
                    double s = fabs(dc[i]) / eps[i];
                    if (s > step) step = s;
                    cn[i] = c[i] + dc[i];
                }
                trial = *m;
                eigcal_model_set_params(&trial, cn);
                rc = eigcal_model_check(&trial);
                /* The first trial of an iteration, which is usually taken, brings its
                 * gradient and Hessian along: the derivative pass then reuses the rays of
                 * the cost pass, and the evaluation at the new point is not repeated. The
                 * numbers are those of the separate evaluation, bit for bit (and where the
                 * derivatives fail, the step is judged by its cost as before). A settled
                 * step needs none: taken, it ends the fit; refused, its point is left. */
                have_d = tries++ == 0 && !(step < 1.0);
#ifndef EIGCAL_SMALL
                /* Host builds also spare the last evaluation of a fit that converges by the
                 * predicted decrease (the bench's, one evaluation in 13): the step test
                 * tells a settled step before J is known, since a step that lowers J
                 * without bound (Jn = -HUGE_VAL) is taken and then converges exactly when it
                 * is settled. */
                if (have_d) {
                    int settled;
                    (void)eigcal_lm_step_test(P, g, dc, step, lambda, J, -HUGE_VAL, &settled);
                    have_d = !settled;
                }
#endif
                if (rc == EIGCAL_OK) {
                    rc = eigcal_cost_eval(&trial, L, o->use, gamma, jn, &Jn, have_d ? gn : NULL,
                                          have_d ? Hn : NULL, work, cw);
                    if (rc != EIGCAL_OK && have_d) { /* judge the step by its cost alone */
                        have_d = 0;
                        rc = eigcal_cost_eval(&trial, L, o->use, gamma, jn, &Jn, NULL, NULL, work, cw);
                    }
                }
                if (rc != EIGCAL_OK) Jn = HUGE_VAL; /* off the valid branch: reject */
                accepted = eigcal_lm_step_test(P, g, dc, step, lambda, J, Jn, &done);
                if (accepted || done) break;
            }
            lambda *= 10.0;
            if (lambda > 1e16) break;
        }
        rep->iterations = it;
        if (accepted) {
            for (i = 0; i < P; i++) c[i] = cn[i];
            *m = trial;
            J = Jn;
            for (i = 0; i < 3; i++) rep->j_final[i] = jn[i];
            rep->total_final = J;
            lambda = lambda * 0.1 > 1e-12 ? lambda * 0.1 : 1e-12;
        }
        if (o->progress) {
            struct eigcal_lm_iter info;
            info.degree = m->degree;
            info.iteration = it;
            info.accepted = accepted;
            for (i = 0; i < 3; i++) info.j[i] = rep->j_final[i];
            info.total = J;
            info.lambda = lambda;
            info.step_norm = step;
            o->progress(o->user, &info);
        }
        if (done) {
            rep->stop = EIGCAL_STOP_CONVERGED;
            break;
        }
        if (!accepted) {
            rep->stop = EIGCAL_STOP_STALLED;
            break;
        }
        if (have_d) {
            for (i = 0; i < P; i++) g[i] = gn[i];
            for (i = 0; i < P * P; i++) H[i] = Hn[i];
        } else {
            rc = eigcal_cost_eval(m, L, o->use, gamma, NULL, NULL, g, H, work, cw);
            if (rc) return rc;
        }
    }
    rep->lambda = lambda;
    return rep->stop == EIGCAL_STOP_MAX_ITER ? EIGCAL_ENOCONV : EIGCAL_OK;
}

static int choose_weights(const struct eigcal_model *m, const struct eigcal_lines *L,
                          const struct eigcal_lm_options *o, int variance, double gamma[3],
                          double *work, size_t work_len)
{
    double j[3], dof[3];
    int i, rc;
    if (o->weighting == EIGCAL_WEIGHT_FIXED) {
        for (i = 0; i < 3; i++) gamma[i] = o->gamma[i];
        return EIGCAL_OK;
    }
    rc = raw_costs(m, L, o->use, j, work, work_len);
    if (rc) return rc;
    dof_counted(L, o->use, dof, work); /* the cost workspace is free again */
    weights_from(j, dof, variance, o->use, L, gamma);
    return EIGCAL_OK;
}

int eigcal_lm_fit(struct eigcal_model *m, const struct eigcal_lines *L,
                  const struct eigcal_lm_options *o, struct eigcal_lm_report *rep,
                  double *work, size_t work_len)
{
    double gamma[3];
    int rc;
    if (!m || !L || !o || !rep || !work) return EIGCAL_EINVAL;
    rc = eigcal_model_check(m);
    if (rc) return rc;
    if (work_len < eigcal_lm_work_doubles(m->degree + 3, L->nlines)) return EIGCAL_ENOMEM;
    rc = choose_weights(m, L, o, o->weighting != EIGCAL_WEIGHT_INITIAL, gamma, work, work_len);
    if (rc) return rc;
    rc = fit_fixed(m, L, o, gamma, rep, work, work_len);
    rep->total_iterations = rep->iterations;
    return rc;
}

int eigcal_calibrate(struct eigcal_model *m, const struct eigcal_lines *L, int degree,
                     const struct eigcal_lm_options *o, struct eigcal_lm_report *rep,
                     double *work, size_t work_len)
{
    double gamma[3], j0[3] = {0, 0, 0}, t0 = 0.0;
    int rc = EIGCAL_OK, i, k, total = 0, first = 1;
    if (!m || !L || !o || !rep || !work) return EIGCAL_EINVAL;
    rc = eigcal_model_check(m);
    if (rc) return rc;
    if (degree < m->degree || degree > EIGCAL_MAX_DEGREE) return EIGCAL_EINVAL;
    if (work_len < eigcal_lm_work_doubles(degree + 3, L->nlines)) return EIGCAL_ENOMEM;
    /* The ladder runs with the paper's weights (the initial costs); the variance weighting
     * is applied once the shape is known, in a final refit. */
    rc = choose_weights(m, L, o, 0, gamma, work, work_len);
    if (rc) return rc;
    if (o->weighting == EIGCAL_WEIGHT_STATISTICAL && o->stat_only) {
        /* the start is a converged fit already: straight to the weighted fits */
        eigcal_model_set_degree(m, degree);
        rep->iterations = 0;
        rc = raw_costs(m, L, o->use, j0, work, work_len);
        if (rc) return rc;
        k = degree + 1; /* skip the ladder */
    } else
        k = m->degree;
    for (; k <= degree; k++) {
        eigcal_model_set_degree(m, k);
        rc = fit_fixed(m, L, o, gamma, rep, work, work_len);
        total += rep->iterations;
        if (first) {
            for (i = 0; i < 3; i++) j0[i] = rep->j_initial[i];
            t0 = rep->total_initial;
            first = 0;
        }
        if (rc && rc != EIGCAL_ENOCONV) return rc;
    }
    if (o->weighting == EIGCAL_WEIGHT_VARIANCE) {
        rc = choose_weights(m, L, o, 1, gamma, work, work_len);
        if (rc) return rc;
        rc = fit_fixed(m, L, o, gamma, rep, work, work_len);
        total += rep->iterations;
    } else if (o->weighting == EIGCAL_WEIGHT_STATISTICAL) {
        const int P = degree + 3;
        const size_t cw = eigcal_cost_work_doubles(P, L->nlines);
        double *lw = work + cw + 6 * P * P + 12 * P + 16, *ow = lw + L->nlines, j[3], dof[3];
        struct eigcal_lines W = *L;
        int round;
        if (L->northo > L->nlines) return EIGCAL_ENOMEM;
        if (o->line_weight_out) lw = o->line_weight_out;
        if (o->ortho_weight_out) ow = o->ortho_weight_out;
        dof_counted(L, o->use, dof, work);
        for (round = 0; round < (o->stat_rounds > 0 ? o->stat_rounds : 1); round++) {
            double sigma2;
            rc = raw_costs(m, L, o->use | EIGCAL_USE_COLLINEAR, j, work, cw);
            if (rc) return rc;
            sigma2 = j[0] / (dof[0] > 1.0 ? dof[0] : 1.0);
            if (!(sigma2 > 1e-28)) sigma2 = 1e-28; /* noise-free data: any scale will do */
            rc = eigcal_cost_stat_weights(m, L, o->use, sigma2, lw, ow, work, cw);
            if (rc) return rc;
            W.line_weight = lw;
            W.ortho_weight = ow;
            gamma[0] = sigma2;
            gamma[1] = gamma[2] = 1.0;
            weights_mask(o->use, L, gamma);
            rc = fit_fixed(m, &W, o, gamma, rep, work, work_len);
            total += rep->iterations;
            if (rc && rc != EIGCAL_ENOCONV) return rc;
        }
    }
    for (k = 0; k < 3; k++) rep->j_initial[k] = j0[k];
    if (o->weighting != EIGCAL_WEIGHT_VARIANCE) rep->total_initial = t0;
    rep->total_iterations = total;
    return rc;
}

int eigcal_guess(struct eigcal_model *m, int projection, int width, int height,
                 const struct eigcal_lines *L, const double *center, double fov_deg)
{
    double u0, v0, rfar = 0.0, half, lim, f;
    int i, n;
    if (!m || width <= 0 || height <= 0 || projection < 0 || projection >= EIGCAL_PROJ_COUNT)
        return EIGCAL_EINVAL;
    u0 = center ? center[0] : 0.5 * (double)(width - 1);
    v0 = center ? center[1] : 0.5 * (double)(height - 1);
    if (L && L->nlines > 0) {
        n = L->line_start[L->nlines];
        for (i = 0; i < n; i++) {
            double dx = L->xy[2 * i] - u0, dy = L->xy[2 * i + 1] - v0, r = sqrt(dx * dx + dy * dy);
            if (r > rfar) rfar = r;
        }
    }
    if (!(rfar > 0.0)) {
        double hw = 0.5 * (double)(width < height ? width : height);
        rfar = hw;
    }
    if (!(fov_deg > 0.0)) fov_deg = 190.0;
    half = 0.5 * fov_deg * EIGCAL_PI / 180.0;
    lim = eigcal_projection_theta_limit(projection);
    if (projection == EIGCAL_PROJ_PERSPECTIVE && half > 0.45 * EIGCAL_PI) half = 0.45 * EIGCAL_PI;
    if (half > 0.97 * lim) half = 0.97 * lim;
    f = rfar / eigcal_projection_h(projection, half);
    return eigcal_model_init(m, projection, eigcal_model_default_f0(width, height), u0, v0, f);
}

/* The guess puts the farthest point at half the nominal field of view; a lens that sees
 * much wider (a full-frame fisheye whose sensor shows 180 degrees off the axis) then starts
 * with f about twice too large, and LM settles in a wrong minimum 170 px away. J1 alone is
 * enough to place f within a factor 2^(1/8): the fit does the rest with all three terms. */
int eigcal_guess_scan(struct eigcal_model *m, const struct eigcal_lines *L, double *work,
                      size_t work_len)
{
    const unsigned use = EIGCAL_USE_COLLINEAR | EIGCAL_USE_PIXEL_WEIGHTS;
    struct eigcal_model t;
    double best = HUGE_VAL, fbest = 0.0;
    int k, rc;
    if (!m || !L || !work) return EIGCAL_EINVAL;
    if (!(m->f > 0.0) || !isfinite(m->f)) return EIGCAL_EINVAL;
    if (work_len < eigcal_cost_work_doubles(m->degree + 3, L->nlines)) return EIGCAL_ENOMEM;
    t = *m;
    for (k = -8; k <= 8; k++) {
        double j[3];
        t.f = m->f * pow(2.0, 0.25 * (double)k);
        rc = raw_costs(&t, L, use, j, work, work_len);
        if (rc == EIGCAL_ENOMEM || rc == EIGCAL_EINVAL) return rc;
        if (rc != EIGCAL_OK || !isfinite(j[0])) continue;
        if (j[0] < best) {
            best = j[0];
            fbest = t.f;
        }
    }
    if (!(fbest > 0.0)) return EIGCAL_EDOMAIN;
    m->f = fbest;
    return EIGCAL_OK;
}

#ifndef EIGCAL_SMALL /* the fit's reports, for the host tools (see eigcal/lm.h) */
/* Hessian of the weighted cost at m with the report's weights into H (P x P). */
static int hessian_at(const struct eigcal_model *m, const struct eigcal_lines *L,
                      const struct eigcal_lm_options *o, const struct eigcal_lm_report *rep,
                      double *J, double *H, double *g, double *work, size_t cw)
{
    return eigcal_cost_eval(m, L, o->use, rep->gamma, NULL, J, g, H, work, cw);
}

int eigcal_uncertainty(const struct eigcal_model *m, const struct eigcal_lines *L,
                       const struct eigcal_lm_options *o, const struct eigcal_lm_report *rep,
                       double *cov, double *std, double *work, size_t work_len)
{
    const int P = m->degree + 3;
    const size_t cw = eigcal_cost_work_doubles(P, L->nlines);
    const int off = o->fix_center ? 2 : 0, n = P - off;
    double *H, *g, *tmp, J, dof[3], dtot, s2;
    int rc, i, j;
    if (work_len < eigcal_lm_work_doubles(P, L->nlines)) return EIGCAL_ENOMEM;
    H = work + cw;
    tmp = H + P * P;   /* n x n */
    g = tmp + P * P;   /* 2P scratch: the gradient, then the inverse's scratch */
    rc = hessian_at(m, L, o, rep, &J, H, g, work, cw);
    if (rc) return rc;
    dof_counted(L, o->use, dof, work);
    dtot = dof[0] + dof[1] + dof[2] - (double)n;
    if (!(dtot > 0.0)) return EIGCAL_EDATA;
    s2 = J / dtot;
    /* Reduced matrix of the free parameters, scaled to unit diagonal (see damped_step) and
     * inverted in tmp; the scale is undone on the way out. */
    {
        double sc[EIGCAL_MAX_PARAMS];
        for (i = 0; i < n; i++) {
            double d = H[(i + off) * P + (i + off)];
            if (!(d > 0.0)) return EIGCAL_ESINGULAR;
            sc[i] = 1.0 / sqrt(d);
        }
        for (i = 0; i < n; i++)
            for (j = 0; j < n; j++) tmp[i * n + j] = H[(i + off) * P + (j + off)] * sc[i] * sc[j];
        rc = eigcal_chol_inverse(n, tmp, g);
        if (rc) return rc;
        for (i = 0; i < P * P; i++) cov[i] = 0.0;
        for (i = 0; i < n; i++)
            for (j = 0; j < n; j++) cov[(i + off) * P + (j + off)] = 2.0 * s2 * tmp[i * n + j] * sc[i] * sc[j];
    }
    if (std)
        for (i = 0; i < P; i++) std[i] = sqrt(cov[i * P + i] > 0.0 ? cov[i * P + i] : 0.0);
    return EIGCAL_OK;
}

int eigcal_radius_std(const struct eigcal_model *m, const double *cov, double theta, double *r_std)
{
    double d[EIGCAL_MAX_PARAMS], v = 0.0;
    const int P = m->degree + 3;
    int i, j, rc = eigcal_model_radius_jacobian(m, theta, d);
    if (rc) return rc;
    for (i = 0; i < P; i++)
        for (j = 0; j < P; j++) v += d[i] * cov[i * P + j] * d[j];
    *r_std = sqrt(v > 0.0 ? v : 0.0);
    return EIGCAL_OK;
}

int eigcal_diagnose(const struct eigcal_model *m, const struct eigcal_lines *L,
                    const struct eigcal_lm_options *o, const struct eigcal_lm_report *rep,
                    double short_span, double near_axis, struct eigcal_diag *d,
                    double *work, size_t work_len)
{
    const int P = m->degree + 3;
    const size_t cw = eigcal_cost_work_doubles(P, L->nlines);
    double *H, *C, *V, *w, J, best = -1.0, second = -1.0;
    int rc, i, j, k, g;
    if (work_len < eigcal_lm_work_doubles(P, L->nlines)) return EIGCAL_ENOMEM;
    if (!(short_span > 0.0)) short_span = 0.05;
    if (!(near_axis > 0.0)) near_axis = 0.02;
    H = work + cw;
    C = H + P * P;
    V = C + P * P;
    w = V + P * P;
    rc = hessian_at(m, L, o, rep, &J, H, w, work, cw);
    if (rc) return rc;
    /* Correlation form: scale-free, so the condition number compares parameters fairly. */
    for (i = 0; i < P; i++)
        for (j = 0; j < P; j++) {
            double s = sqrt(fabs(H[i * P + i]) * fabs(H[j * P + j]));
            C[i * P + j] = s > 0.0 ? H[i * P + j] / s : (i == j ? 1.0 : 0.0);
        }
    rc = eigcal_sym_eig(P, C, w, V);
    if (rc) return rc;
    d->cond = w[0] > 0.0 ? w[P - 1] / w[0] : HUGE_VAL;
    d->weak_param = 0;
    d->weak_second = -1;
    for (i = 0; i < P; i++) {
        double s = V[i * P + 0] * V[i * P + 0];
        if (s > best) {
            second = best;
            d->weak_second = d->weak_param;
            best = s;
            d->weak_param = i;
        } else if (s > second) {
            second = s;
            d->weak_second = i;
        }
    }
    d->weak_weight = best;
    if (d->weak_second == d->weak_param) d->weak_second = -1;

    d->n_short = d->n_near_axis = 0;
    d->theta_min = 10.0;
    d->theta_max = 0.0;
    for (k = 0; k < L->nlines; k++) {
        /* one line at a time: the stats of a single-line view need no workspace */
        struct eigcal_line_stat st;
        int base[2];
        struct eigcal_lines one;
        base[0] = 0;
        base[1] = L->line_start[k + 1] - L->line_start[k];
        one.xy = L->xy + 2 * L->line_start[k];
        one.line_start = base;
        one.line_group = NULL;
        one.ortho = NULL;
        one.nlines = 1;
        one.ngroups = 0;
        one.northo = 0;
        one.line_weight = NULL;
        one.ortho_weight = NULL;
        rc = eigcal_cost_line_stats(m, &one, &st);
        if (rc) return rc;
        if (st.span < short_span) d->n_short++;
        if (st.axis_angle < near_axis) d->n_near_axis++;
        if (st.theta_min < d->theta_min) d->theta_min = st.theta_min;
        if (st.theta_max > d->theta_max) d->theta_max = st.theta_max;
    }
    d->n_groups_used = 0;
    if (L->line_group) {
        double *count = work; /* the cost workspace is free again: ngroups <= nlines doubles */
        for (g = 0; g < L->ngroups; g++) count[g] = 0.0;
        for (k = 0; k < L->nlines; k++)
            if (L->line_group[k] >= 0) count[L->line_group[k]] += 1.0;
        for (g = 0; g < L->ngroups; g++) d->n_groups_used += count[g] >= 2.0;
    }
    d->n_ortho = L->northo;
    /* Each further odd power needs data reaching further out: about 15 degrees of
     * incidence per correction term is what the paper's data (95 degrees, K <= 5..6) had. */
    k = (int)floor(d->theta_max * 180.0 / EIGCAL_PI / 15.0);
    d->max_degree_advised = k < 1 ? 1 : (k > EIGCAL_MAX_DEGREE ? EIGCAL_MAX_DEGREE : k);
    return EIGCAL_OK;
}
#endif /* !EIGCAL_SMALL */
