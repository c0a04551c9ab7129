/* The calibration pipeline: see host/calib/pipeline.h. */
#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "eigcal/linalg.h"
#include "host/calib/pipeline.h"
#include "host/calib/report.h"
#include "host/calib/residuals.h"
#include "host/extract/extract.h"
#include "host/util/atomic.h"
#include "host/util/errors.h"


struct eigcal_pipeline_options eigcal_pipeline_options_default(void)
{
    struct eigcal_pipeline_options o;
    memset(&o, 0, sizeof o);
    o.degree = -1;
    o.projection = -1;
    o.use = EIGCAL_USE_COLLINEAR | EIGCAL_USE_PARALLEL | EIGCAL_USE_ORTHO;
    o.max_iter = 200;
    o.weighting = EIGCAL_WEIGHT_STATISTICAL;
    o.reject = 1;
    o.robust_ortho = EIGCAL_PIPELINE_ORTHO_AUTO;
    o.resample = 1;
    o.resample_max_points = EIGCAL_PIPELINE_RESAMPLE_MAX_POINTS;
    return o;
}

struct eigcal_lm_options eigcal_pipeline_lm_options(const struct eigcal_pipeline_options *po)
{
    struct eigcal_lm_options o = eigcal_lm_options_default();
    o.max_iter = po->max_iter;
    o.fix_center = po->fix_center;
    o.weighting = po->weighting;
    if (po->paper_j1) o.use &= ~(unsigned)EIGCAL_USE_PIXEL_WEIGHTS;
    o.use = (o.use & EIGCAL_USE_PIXEL_WEIGHTS) | EIGCAL_USE_COLLINEAR | (po->use & EIGCAL_USE_PARALLEL) |
            (po->use & EIGCAL_USE_ORTHO);
    o.progress = po->progress;
    o.user = po->user;
    return o;
}

const char *eigcal_pipeline_constraints_name(unsigned use)
{
    static const char *const names[4] = {"c", "cp", "co", "cpo"};
    return names[((use & EIGCAL_USE_PARALLEL) ? 1 : 0) + ((use & EIGCAL_USE_ORTHO) ? 2 : 0)];
}

static void say(const struct eigcal_pipeline_options *o, int level, const char *fmt, ...)
    EIGCAL_PRINTF(3, 4);
static void say(const struct eigcal_pipeline_options *o, int level, const char *fmt, ...)
{
    char buf[1024];
    va_list ap;
    if (!o->message) return;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    o->message(o->user, level, buf);
}

static void warn(struct eigcal_pipeline_result *r, int code, const char *fmt, ...)
    EIGCAL_PRINTF(3, 4);
static void warn(struct eigcal_pipeline_result *r, int code, const char *fmt, ...)
{
    va_list ap;
    if (r->nwarnings >= EIGCAL_CALIB_MAX_WARNINGS) return;
    r->warnings[r->nwarnings].code = code;
    va_start(ap, fmt);
    vsnprintf(r->warnings[r->nwarnings].text, sizeof r->warnings[r->nwarnings].text, fmt, ap);
    va_end(ap);
    r->nwarnings++;
}

/* Record the failure and its message (printf-style) in r; -ENOMEM for
 * EIGCAL_PIPELINE_ENOMEM, else -EINVAL. */
static int fail(struct eigcal_pipeline_result *r, int failure, const char *fmt, ...)
    EIGCAL_PRINTF(3, 4);
static int fail(struct eigcal_pipeline_result *r, int failure, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(r->error, sizeof r->error, fmt, ap);
    va_end(ap);
    r->failure = failure;
    return failure == EIGCAL_PIPELINE_ENOMEM ? -ENOMEM : -EINVAL;
}

static const char *param_name(int i, char *buf, size_t n)
{
    static const char *const base[3] = {"u0", "v0", "f"};
    if (i < 3) return base[i];
    snprintf(buf, n, "a%d", i - 2);
    return buf;
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* The sum of squared point residuals (px^2) of a fit, the measure the base projection and
 * the degree are chosen by; HUGE_VAL when the fit failed or the buffers are missing. lr
 * (nlines) and pt (points) are scratch. */
static double residual_ss(const struct eigcal_model *m, const struct eigcal_lines *L, int rc,
                          double *lr, double *pt)
{
    double sum = 0.0;
    int i;
    if (rc != EIGCAL_OK || !lr || !pt || eigcal_line_residuals(m, L, lr, pt) != 0) return HUGE_VAL;
    for (i = 0; i < L->line_start[L->nlines]; i++) sum += pt[i] * pt[i];
    return sum;
}

/* Copy ls without the lines flagged in drop[] (NULL: none), groups with fewer than 2 lines
 * pruned. Returns 0 or -ENOMEM. */
static int copy_without(const struct eigcal_lineset *ls, const unsigned char *drop, struct eigcal_lineset *out)
{
    int g, k, p;
    eigcal_lineset_init(out, ls->width, ls->height);
    for (g = 0; g < ls->ngroups; g++)
        if (eigcal_lineset_add_group(out, ls->group_id[g], ls->group_attrs[g]) < 0) return -ENOMEM;
    for (p = 0; p < ls->northo; p++)
        if (eigcal_lineset_add_ortho(out, ls->ortho[2 * p], ls->ortho[2 * p + 1]) < 0) return -ENOMEM;
    for (k = 0; k < ls->nlines; k++) {
        if (drop && drop[k]) continue;
        if (eigcal_lineset_add_line(out, ls->line_group[k], ls->line_start[k + 1] - ls->line_start[k],
                                    ls->xy + 2 * ls->line_start[k]) < 0)
            return -ENOMEM;
    }
    return eigcal_lineset_prune_groups(out, 2) < 0 ? -ENOMEM : 0;
}

void eigcal_pipeline_fit_free(struct eigcal_pipeline_fit *f)
{
    if (!f) return;
    free(f->line_weight);
    free(f->ortho_weight);
    f->line_weight = f->ortho_weight = NULL;
}

struct eigcal_lines eigcal_pipeline_fit_lines(const struct eigcal_lineset *ls,
                                              const struct eigcal_pipeline_fit *f)
{
    struct eigcal_lines L = eigcal_lineset_view(ls);
    L.line_weight = f->line_weight;
    L.ortho_weight = f->ortho_weight;
    return L;
}

/* The starting f from a coarse search (eigcal_guess_scan) when no field of view was given;
 * the guess is kept if the search cannot run. */
static void scan_start(struct eigcal_model *m, const struct eigcal_lines *L)
{
    size_t n = eigcal_cost_work_doubles(m->degree + 3, L->nlines);
    double *w = malloc(sizeof(double) * n);
    if (w) eigcal_guess_scan(m, L, w, n);
    free(w);
}

/* eigcal_calibrate from start to `degree`, leaving the statistical weights of its last
 * round in res (the lines are unweighted for the other weightings). */
static int fit(const struct eigcal_lineset *ls, const struct eigcal_model *start, int degree,
               const struct eigcal_lm_options *o, struct eigcal_pipeline_fit *res)
{
    struct eigcal_lines L = eigcal_lineset_view(ls);
    size_t n = eigcal_lm_work_doubles(degree + 3, L.nlines);
    double *work = malloc(n * sizeof *work);
    struct eigcal_lm_options oo = *o;
    res->line_weight = malloc(sizeof(double) * (size_t)(L.nlines + 1));
    res->ortho_weight = malloc(sizeof(double) * (size_t)(L.northo + 1));
    if (!work || !res->line_weight || !res->ortho_weight) {
        free(work);
        eigcal_pipeline_fit_free(res);
        return res->rc = EIGCAL_ENOMEM;
    }
    oo.line_weight_out = res->line_weight;
    oo.ortho_weight_out = res->ortho_weight;
    res->model = *start;
    memset(&res->rep, 0, sizeof res->rep);
    res->rc = eigcal_calibrate(&res->model, &L, degree, &oo, &res->rep, work, n);
    if (o->weighting != EIGCAL_WEIGHT_STATISTICAL) eigcal_pipeline_fit_free(res);
    free(work);
    return res->rc;
}

int eigcal_pipeline_refit(const struct eigcal_lineset *ls, const struct eigcal_model *start, int degree,
                          const struct eigcal_pipeline_options *o, struct eigcal_pipeline_fit *out)
{
    struct eigcal_lm_options lo = eigcal_pipeline_lm_options(o);
    memset(out, 0, sizeof *out);
    return eigcal_host_errno(fit(ls, start, degree, &lo, out));
}

int eigcal_pipeline_uncertainty(const struct eigcal_lineset *ls, const struct eigcal_pipeline_fit *f,
                                const struct eigcal_pipeline_options *o, double *cov, double *std)
{
    struct eigcal_lines L = eigcal_pipeline_fit_lines(ls, f);
    struct eigcal_lm_options lo = eigcal_pipeline_lm_options(o);
    size_t n = eigcal_lm_work_doubles(f->model.degree + 3, L.nlines);
    double *work = malloc(n * sizeof *work);
    int rc;
    if (!work) return -ENOMEM;
    rc = eigcal_uncertainty(&f->model, &L, &lo, &f->rep, cov, std, work, n);
    free(work);
    return eigcal_host_errno(rc);
}

int eigcal_pipeline_load(const char *input, const struct eigcal_pipeline_options *o,
                         struct eigcal_lineset *ls, char *err, size_t errlen)
{
    struct stat st;
    char e[4400];
    int rc;
    eigcal_lineset_init(ls, 0, 0);
    if (stat(input, &st) != 0) {
        rc = -errno;
        snprintf(err, errlen, "cannot open %s: %s", input, strerror(-rc));
        return rc;
    }
    if (S_ISDIR(st.st_mode)) {
        struct eigcal_extract_options eo;
        struct eigcal_extract_report er;
        eigcal_extract_options_default(&eo);
        memset(&er, 0, sizeof er);
        say(o, EIGCAL_PIPELINE_INFO, "extracting lines from session %s", input);
        rc = eigcal_extract_session(input, &eo, ls, &er, e, sizeof e);
        if (rc != 0) {
            snprintf(err, errlen, "%s", e);
            eigcal_extract_report_free(&er);
            return rc < 0 ? rc : -EINVAL;
        }
        if (er.warning[0]) say(o, EIGCAL_PIPELINE_NOTICE, "%s", er.warning);
        eigcal_extract_report_free(&er);
    } else if ((rc = eigcal_lineset_read(input, ls, e, sizeof e)) != 0) {
        snprintf(err, errlen, "%s", e);
        return rc < 0 ? rc : -EINVAL;
    }
    if (eigcal_lineset_prune_groups(ls, 2) < 0) {
        snprintf(err, errlen, "out of memory");
        return -ENOMEM;
    }
    if (ls->nlines < 3) {
        snprintf(err, errlen,
                 "%s has only %d lines; at least 3 are needed (10 positions x 4 stripe angles is typical)",
                 input, ls->nlines);
        return -EINVAL;
    }
    say(o, EIGCAL_PIPELINE_INFO, "%d lines, %d points, %d groups, %d orthogonal pairs, image %dx%d", ls->nlines,
        ls->npoints, ls->ngroups, ls->northo, ls->width, ls->height);
    return 0;
}

static void result_init(struct eigcal_pipeline_result *r)
{
    int i;
    memset(r, 0, sizeof *r);
    eigcal_lineset_init(&r->lines, 0, 0);
    r->projection = -1;
    r->rejected_lines = -1;
    for (i = 0; i < 3; i++) r->base_residual[i] = NAN;
    for (i = 0; i <= EIGCAL_MAX_DEGREE; i++) r->degree_residual[i] = NAN;
    for (i = 0; i < EIGCAL_MAX_PARAMS * EIGCAL_MAX_PARAMS; i++) r->cov[i] = NAN;
    for (i = 0; i < EIGCAL_MAX_PARAMS; i++) r->std[i] = NAN;
    r->rms_px = r->median_px = r->max_px = r->rms_rad = NAN;
    r->stretch_std = NAN;
    r->skew_deg = r->skew_se_deg = r->ortho_rms_deg = NAN;
    for (i = 0; i < EIGCAL_MAX_PARAMS; i++) r->jk.std_resampled[i] = NAN;
}

void eigcal_pipeline_result_free(struct eigcal_pipeline_result *r)
{
    if (!r) return;
    eigcal_pipeline_fit_free(&r->fit);
    free(r->line_rms);
    r->line_rms = NULL;
    if (r->has_bow) eigcal_diag_bow_free(&r->bow);
    r->has_bow = 0;
    eigcal_lineset_free(&r->lines);
}

/* Step 1: the base projection whose K = 2 fit leaves the smallest pixel residual. */
static int choose_base(const struct eigcal_lineset *ls, const struct eigcal_pipeline_options *po,
                       const struct eigcal_lm_options *o, struct eigcal_pipeline_result *r)
{
    /* A base far from the lens needs many correction terms, and past about 150 degrees
     * the stereographic one cannot bend enough at all. */
    static const int cand[3] = {EIGCAL_PROJ_STEREOGRAPHIC, EIGCAL_PROJ_EQUIDISTANT, EIGCAL_PROJ_EQUISOLID};
    struct eigcal_lines L = eigcal_lineset_view(ls);
    double best_res = HUGE_VAL, fov = po->fov_deg > 0.0 ? po->fov_deg : 190.0;
    double *lr = malloc(sizeof(double) * (size_t)ls->nlines), *pt = malloc(sizeof(double) * (size_t)ls->npoints);
    struct eigcal_lm_options oq = *o;
    int c, projection = EIGCAL_PROJ_STEREOGRAPHIC;
    oq.progress = NULL;
    oq.max_iter = 100;
    for (c = 0; c < 3 && lr && pt; c++) {
        struct eigcal_model s0;
        struct eigcal_pipeline_fit fr;
        double sum;
        memset(&fr, 0, sizeof fr);
        if (eigcal_guess(&s0, cand[c], ls->width, ls->height, &L, po->have_center ? po->center : NULL, fov)) continue;
        if (!(po->fov_deg > 0.0)) scan_start(&s0, &L);
        sum = residual_ss(&fr.model, &L, fit(ls, &s0, 2, &oq, &fr), lr, pt);
        eigcal_pipeline_fit_free(&fr);
        r->base_residual[c] = sum;
        say(po, EIGCAL_PIPELINE_INFO, "base %s: pixel residual at K=2 %.4e px^2", eigcal_projection_name(cand[c]), sum);
        if (sum < best_res * 0.98) { /* ties go to the earlier (the paper's) base */
            best_res = sum;
            projection = cand[c];
        }
    }
    free(lr);
    free(pt);
    say(po, EIGCAL_PIPELINE_INFO, "base projection %s (smallest residual; --base sets it)",
        eigcal_projection_name(projection));
    return projection;
}

/* Step 3: the automatic degree. The Bayesian information criterion of the pixel
 * collinearity residual, J1 / sigma^2 + P log N, over K = 1, 2, ... each fit started from
 * the previous one; the search stops two degrees after the last significant gain, and the
 * best fit is kept as the result. */
static int choose_degree(const struct eigcal_lineset *ls, const struct eigcal_pipeline_options *po,
                         const struct eigcal_lm_options *o, struct eigcal_pipeline_result *r)
{
    struct eigcal_lines L = eigcal_lineset_view(ls);
    double jk[EIGCAL_MAX_DEGREE + 1], crit_best = HUGE_VAL, sig2;
    struct eigcal_pipeline_fit fr[EIGCAL_MAX_DEGREE + 1];
    int k, kmax = 8, kbest = 1, klast = 0;
    double logn = log((double)ls->npoints);
    double *lr = malloc(sizeof(double) * (size_t)ls->nlines), *pt = malloc(sizeof(double) * (size_t)ls->npoints);
    memset(fr, 0, sizeof fr);
    for (k = 1; k <= kmax; k++) {
        struct eigcal_model s0 = k == 1 ? r->start : fr[k - 1].model;
        struct eigcal_lm_options ok = *o;
        if (k > 1) {
            /* started from the fit of degree k-1: one weighted fit is enough */
            ok.stat_only = 1;
            ok.stat_rounds = 1;
        }
        fit(ls, &s0, k, &ok, &fr[k]);
        klast = k;
        jk[k] = residual_ss(&fr[k].model, &L, fr[k].rc, lr, pt);
        r->degree_residual[k] = jk[k];
        say(po, EIGCAL_PIPELINE_INFO, "degree %d: pixel residual %.4e px^2 (%s)", k, jk[k], eigcal_strerror(fr[k].rc));
        if (k >= 3 && isfinite(jk[k])) {
            /* no gain worth a parameter over the last two degrees: stop */
            double dof = (double)(ls->npoints - 2 * ls->nlines - (k + 3)), s2 = jk[k] / (dof > 1 ? dof : 1);
            if (jk[k - 2] - jk[k] < 2.0 * logn * s2) break;
        }
    }
    free(lr);
    free(pt);
    {
        double jmin = HUGE_VAL, dof;
        for (k = 1; k <= klast; k++)
            if (jk[k] < jmin) jmin = jk[k];
        dof = (double)(ls->npoints - 2 * ls->nlines - (klast + 3));
        sig2 = jmin / (dof > 1 ? dof : 1);
    }
    for (k = 1; k <= klast; k++) {
        double crit = jk[k] / (sig2 > 0 ? sig2 : 1e-300) + (double)(k + 3) * logn;
        if (crit < crit_best) {
            crit_best = crit;
            kbest = k;
        }
    }
    if (!isfinite(crit_best)) {
        int rc1 = fr[1].rc;
        for (k = 1; k <= klast; k++) eigcal_pipeline_fit_free(&fr[k]);
        return fail(r, EIGCAL_PIPELINE_EFIT, "no degree could be fitted: %s (try --base, --fov-guess or --degree)",
                    eigcal_strerror(rc1));
    }
    r->fit = fr[kbest];
    r->degree_chosen = 1;
    for (k = 1; k <= klast; k++)
        if (fr[k].rc == EIGCAL_OK) r->ladder[r->nladder++] = fr[k].model;
    for (k = 1; k <= klast; k++)
        if (k != kbest) eigcal_pipeline_fit_free(&fr[k]);
    say(po, EIGCAL_PIPELINE_INFO,
        "chose degree %d: the smallest Bayesian information criterion (pixel residual / sigma^2 + parameters x log points) over K = 1..%d",
        kbest, klast);
    return 0;
}

/* Step 5: drop the lines far above the typical residual and refit from the result. */
static int reject_lines(const struct eigcal_pipeline_options *po, const struct eigcal_lm_options *o,
                        struct eigcal_pipeline_result *r)
{
    struct eigcal_lineset *ls = &r->lines;
    double *lr = malloc(sizeof(double) * (size_t)ls->nlines), *sorted = malloc(sizeof(double) * (size_t)ls->nlines);
    unsigned char *drop = calloc((size_t)ls->nlines, 1);
    struct eigcal_lines L = eigcal_lineset_view(ls);
    int ndrop = 0, k;
    if (!lr || !sorted || !drop) {
        free(lr);
        free(sorted);
        free(drop);
        return fail(r, EIGCAL_PIPELINE_ENOMEM, "out of memory");
    }
    if (eigcal_line_residuals(&r->fit.model, &L, lr, NULL) == 0) {
        double med, lim;
        memcpy(sorted, lr, sizeof(double) * (size_t)ls->nlines);
        qsort(sorted, (size_t)ls->nlines, sizeof(double), cmp_double);
        med = sorted[ls->nlines / 2];
        /* A line whose RMS residual is far above the typical line's is not straight in the
         * scene (a reflection, a mis-linked chain): 4x the median and at least 0.5 px. */
        lim = fmax(4.0 * med, 0.5);
        for (k = 0; k < ls->nlines; k++)
            if (lr[k] > lim) {
                drop[k] = 1;
                ndrop++;
                if (ndrop <= 10)
                    warn(r, EIGCAL_PIPELINE_W_REJECTED,
                         "line %d (group %d, %d points) rejected: RMS residual %.2f px > %.2f px (4x the median line)", k,
                         ls->line_group[k] >= 0 ? ls->group_id[ls->line_group[k]] : -1,
                         ls->line_start[k + 1] - ls->line_start[k], lr[k], lim);
            }
        if (ndrop > 0 && ls->nlines - ndrop >= 3) {
            struct eigcal_lineset kept;
            if (copy_without(ls, drop, &kept) == 0) {
                struct eigcal_pipeline_fit refit;
                memset(&refit, 0, sizeof refit);
                say(po, EIGCAL_PIPELINE_INFO, "rejected %d lines that do not fit; refitting", ndrop);
                if (fit(&kept, &r->fit.model, r->fit.model.degree, o, &refit) == EIGCAL_OK) {
                    eigcal_lineset_free(ls);
                    eigcal_pipeline_fit_free(&r->fit);
                    *ls = kept;
                    r->fit = refit;
                } else {
                    warn(r, EIGCAL_PIPELINE_W_REFIT_FAILED,
                         "the refit without the %d rejected lines failed (%s); the result keeps every line", ndrop,
                         eigcal_strerror(refit.rc));
                    eigcal_pipeline_fit_free(&refit);
                    eigcal_lineset_free(&kept);
                    ndrop = 0;
                }
            } else {
                eigcal_lineset_free(&kept);
                ndrop = 0;
            }
        } else
            ndrop = 0;
        if (ndrop > 10) warn(r, EIGCAL_PIPELINE_W_REJECTED_MORE, "... and %d more lines rejected", ndrop - 10);
    }
    r->rejected_lines = ndrop;
    free(lr);
    free(sorted);
    free(drop);
    return 0;
}

/* Step 6: uncertainty, diagnostics, residuals, r(theta) and the warnings of the final fit. */
static int describe(const struct eigcal_pipeline_options *po, const struct eigcal_lm_options *o,
                    struct eigcal_pipeline_result *r)
{
    const struct eigcal_model *m = &r->fit.model;
    struct eigcal_lines L = eigcal_pipeline_fit_lines(&r->lines, &r->fit);
    const int P = m->degree + 3;
    size_t n = eigcal_lm_work_doubles(P, L.nlines);
    double *work = malloc(n * sizeof *work), *pt = malloc(sizeof(double) * (size_t)(L.line_start[L.nlines] + 1));
    struct eigcal_diag dg;
    char nb[16], nb2[16];
    int k, i;
    r->line_rms = malloc(sizeof(double) * (size_t)(L.nlines + 1));
    if (!work || !pt || !r->line_rms) {
        free(work);
        free(pt);
        return fail(r, EIGCAL_PIPELINE_ENOMEM, "out of memory");
    }
    r->has_cov = eigcal_pipeline_uncertainty(&r->lines, &r->fit, po, r->cov, r->std) == 0;
    if (!r->has_cov) {
        for (i = 0; i < P * P; i++) r->cov[i] = NAN;
        for (i = 0; i < P; i++) r->std[i] = NAN;
        warn(r, EIGCAL_PIPELINE_W_SINGULAR,
             "the normal matrix is singular: no standard deviations (the data do not determine every parameter)");
    }
    eigcal_model_limits(m, &r->valid_theta_max, &r->valid_r_max);
    r->diag_rc = eigcal_diagnose(m, &L, o, &r->fit.rep, 0.0, 0.0, &dg, work, n);
    if (r->diag_rc == EIGCAL_OK) {
        r->has_diag = 1;
        r->diag = dg;
        if (dg.cond > 1e10)
            warn(r, EIGCAL_PIPELINE_W_CONDITION,
                 "the fit is poorly conditioned (condition number %.1e): the weakest direction is mostly %s%s%s; add positions that put lines where they would change it (more of the image circle, longer lines)",
                 dg.cond, param_name(dg.weak_param, nb, sizeof nb), dg.weak_second >= 0 ? " and " : "",
                 dg.weak_second >= 0 ? param_name(dg.weak_second, nb2, sizeof nb2) : "");
        if (dg.n_short > 0)
            warn(r, EIGCAL_PIPELINE_W_SHORT_LINES,
                 "%d lines span less than 3 degrees of view: they carry little curvature; use longer stripes or a closer screen",
                 dg.n_short);
        if (dg.n_near_axis > 0)
            warn(r, EIGCAL_PIPELINE_W_NEAR_AXIS,
                 "%d lines pass within about 1 degree of the principal point: their image is straight for any lens, so they say nothing about distortion",
                 dg.n_near_axis);
        if (!(o->use & EIGCAL_USE_ORTHO) || dg.n_ortho == 0)
            warn(r, EIGCAL_PIPELINE_W_NO_ORTHO,
                 "no orthogonality constraint was used: collinearity and parallelism alone admit spurious solutions (paper section 7.4); show stripes at angles 90 degrees apart and use --constraints cpo");
        if (dg.theta_max * 180.0 / EIGCAL_PI < 80.0)
            warn(r, EIGCAL_PIPELINE_W_COVERAGE,
                 "no lines beyond %.0f degrees of incidence: r(theta) past that is extrapolated; add positions with the screen near the rim of the image circle",
                 dg.theta_max * 180.0 / EIGCAL_PI);
        if (m->degree > dg.max_degree_advised)
            warn(r, EIGCAL_PIPELINE_W_DEGREE,
                 "degree %d is high for data reaching %.0f degrees: the extra terms are poorly determined; consider --degree %d",
                 m->degree, dg.theta_max * 180.0 / EIGCAL_PI, dg.max_degree_advised);
    }
    if (r->fit.rep.stop != EIGCAL_STOP_CONVERGED)
        warn(r, EIGCAL_PIPELINE_W_NOT_CONVERGED, "the last fit ended by '%s', not by convergence of every parameter",
             eigcal_stop_name(r->fit.rep.stop));
    if (eigcal_line_residuals(m, &L, r->line_rms, pt) == 0 && L.line_start[L.nlines] > 0) {
        double s = 0.0, mx = 0.0;
        int np = L.line_start[L.nlines];
        for (i = 0; i < np; i++) {
            s += pt[i] * pt[i];
            if (pt[i] > mx) mx = pt[i];
        }
        qsort(pt, (size_t)np, sizeof(double), cmp_double);
        r->has_residuals = 1;
        r->rms_px = sqrt(s / np);
        r->median_px = pt[np / 2];
        r->max_px = mx;
        r->rms_rad = (o->use & EIGCAL_USE_PIXEL_WEIGHTS) ? r->rms_px / m->f : sqrt(r->fit.rep.j_final[0] / np);
    }
    /* r(theta) every degree up to the end of the valid branch */
    r->n_r_theta = 0;
    for (k = 0; k <= 180 && r->n_r_theta < EIGCAL_PIPELINE_MAX_RTHETA; k++) {
        double t = k * EIGCAL_PI / 180.0, rad, rs = NAN;
        if (t > r->valid_theta_max) break;
        if (eigcal_model_radius(m, t, &rad)) break;
        if (r->has_cov && eigcal_radius_std(m, r->cov, t, &rs) != EIGCAL_OK) rs = NAN;
        r->r_theta[r->n_r_theta][0] = (double)k;
        r->r_theta[r->n_r_theta][1] = rad;
        r->r_theta[r->n_r_theta][2] = rs;
        r->r_theta[r->n_r_theta][3] = NAN;
        r->r_theta[r->n_r_theta][4] = NAN;
        r->r_band[r->n_r_theta] = rs;
        r->n_r_theta++;
    }
    free(work);
    free(pt);
    return 0;
}

/* The first line whose points span less than EIGCAL_PIPELINE_MIN_EXTENT (bounding-box
 * diagonal, px), or -1; its span in *span. */
static int line_without_extent(const struct eigcal_lineset *ls, double *span)
{
    int k, i;
    for (k = 0; k < ls->nlines; k++) {
        double x0 = HUGE_VAL, x1 = -HUGE_VAL, y0 = HUGE_VAL, y1 = -HUGE_VAL;
        for (i = ls->line_start[k]; i < ls->line_start[k + 1]; i++) {
            x0 = fmin(x0, ls->xy[2 * i]);
            x1 = fmax(x1, ls->xy[2 * i]);
            y0 = fmin(y0, ls->xy[2 * i + 1]);
            y1 = fmax(y1, ls->xy[2 * i + 1]);
        }
        *span = ls->line_start[k + 1] > ls->line_start[k] ? hypot(x1 - x0, y1 - y0) : 0.0;
        if (!(*span >= EIGCAL_PIPELINE_MIN_EXTENT)) return k;
    }
    return -1;
}

/* The standard deviation of the stretch k of tan(theta') = k tan(theta) at k = 1 with the
 * other directions held (see STRETCH in pipeline.h), over theta in [t0, t1]; NaN when it
 * cannot be computed, HUGE_VAL when the covariance is not positive definite. */
static double stretch_std(const struct eigcal_model *m, const double *cov, double t0, double t1)
{
    enum { NS = 64 };
    const int P = m->degree + 3, Q = m->degree + 1; /* f, a1..aK: r(theta) ignores u0, v0 */
    double A[EIGCAL_MAX_PARAMS * EIGCAL_MAX_PARAMS], b[EIGCAL_MAX_PARAMS], sc[EIGCAL_MAX_PARAMS];
    double C[EIGCAL_MAX_PARAMS * EIGCAL_MAX_PARAMS], d[EIGCAL_MAX_PARAMS], x[EIGCAL_MAX_PARAMS];
    double y[EIGCAL_MAX_PARAMS], q = 0.0;
    int i, j, l, n, idx[EIGCAL_MAX_PARAMS];
    if (!(t1 > t0)) return NAN;
    memset(A, 0, sizeof A);
    memset(b, 0, sizeof b);
    for (i = 0; i < NS; i++) {
        double t = t0 + (t1 - t0) * (i + 0.5) / NS, h = 1e-6, rp, rm, J[EIGCAL_MAX_PARAMS], dr;
        if (eigcal_model_radius(m, t + h, &rp) || eigcal_model_radius(m, t - h, &rm) ||
            eigcal_model_radius_jacobian(m, t, J))
            return NAN;
        dr = (rp - rm) / (2.0 * h) * sin(t) * cos(t); /* d r(theta'(k)) / dk at k = 1 */
        for (j = 0; j < Q; j++) {
            b[j] += J[2 + j] * dr;
            for (l = 0; l < Q; l++) A[j * Q + l] += J[2 + j] * J[2 + l];
        }
    }
    /* diagonal scaling: the columns of f and a_k differ by many orders of magnitude */
    for (j = 0; j < Q; j++) sc[j] = A[j * Q + j] > 0.0 ? 1.0 / sqrt(A[j * Q + j]) : 1.0;
    for (j = 0; j < Q; j++) {
        b[j] *= sc[j];
        for (l = 0; l < Q; l++) A[j * Q + l] *= sc[j] * sc[l];
        A[j * Q + j] += 1e-12;
    }
    if (eigcal_chol_solve(Q, A, b) != EIGCAL_OK) return NAN;
    d[0] = d[1] = 0.0;
    for (j = 0; j < Q; j++) d[2 + j] = b[j] * sc[j];
    /* d^T cov^-1 d = y^T C^-1 y with cov = S C S, S = diag(sqrt(cov_jj)), y = S^-1 d */
    /* over the free parameters only: a fixed one (--fix-center) has zero variance */
    for (j = 0, n = 0; j < P; j++)
        if (cov[j * P + j] > 0.0) {
            sc[n] = 1.0 / sqrt(cov[j * P + j]);
            idx[n++] = j;
        }
    for (j = 0; j < n; j++) {
        x[j] = y[j] = d[idx[j]] * sc[j];
        for (l = 0; l < n; l++) C[j * n + l] = cov[idx[j] * P + idx[l]] * sc[j] * sc[l];
    }
    if (n == 0 || eigcal_chol_solve(n, C, x) != EIGCAL_OK) return HUGE_VAL;
    for (j = 0; j < n; j++) q += y[j] * x[j];
    return q > 0.0 ? 1.0 / sqrt(q) : HUGE_VAL;
}

/* Step 7 on the described final fit: set r->degeneracy and r->degenerate_reason. */
static void check_determined(struct eigcal_pipeline_result *r)
{
    const struct eigcal_model *m = &r->fit.model;
    const char *tail = ""; /* the refusal adds how to keep the file */
    char why[512] = "", nb[16], nb2[16];
    unsigned bits = 0;
    if (r->has_diag && r->diag.theta_max > r->valid_theta_max - EIGCAL_PI / 180.0) {
        bits |= EIGCAL_PIPELINE_D_BRANCH;
        snprintf(why, sizeof why,
                 "no valid branch over the data: the fitted lens's monotone branch ends at %.2f degrees and the data reach %.2f degrees, where r(theta) saturates; use another --base (or leave it out) or give --fov-guess%s",
                 r->valid_theta_max * 180.0 / EIGCAL_PI, r->diag.theta_max * 180.0 / EIGCAL_PI, tail);
    } else if (!r->has_diag && r->diag_rc == EIGCAL_EDOMAIN) {
        bits |= EIGCAL_PIPELINE_D_BRANCH;
        snprintf(why, sizeof why,
                 "no valid branch over the data: some points fall outside the fitted lens's monotone branch; use another --base (or leave it out) or give --fov-guess%s",
                 tail);
    }
    if (!(m->f >= r->start.f / 4.0 && m->f <= 4.0 * r->start.f)) {
        if (!bits)
            snprintf(why, sizeof why,
                     "the fit ran away: f went from %.2f px at the start to %.6g px, outside a quarter to four times the start (the drift of the paper's section 7.4, or a base projection that cannot map the data); use --constraints cpo with orthogonal pairs, another --base or --fov-guess%s",
                     r->start.f, m->f, tail);
        bits |= EIGCAL_PIPELINE_D_RUNAWAY;
    }
    if (!r->has_cov || (r->has_diag && !(r->diag.cond <= EIGCAL_PIPELINE_MAX_COND))) {
        if (!bits) {
            if (r->has_diag)
                snprintf(why, sizeof why,
                         "the data do not determine every parameter: the normal matrix is %s (condition number %.1e, above %.0e), its weakest direction mostly %s%s%s; add positions that cover more of the image circle, use --constraints cpo with orthogonal pairs, or lower --degree%s",
                         r->has_cov ? "numerically rank-deficient" : "singular", r->diag.cond, EIGCAL_PIPELINE_MAX_COND,
                         param_name(r->diag.weak_param, nb, sizeof nb), r->diag.weak_second >= 0 ? " and " : "",
                         r->diag.weak_second >= 0 ? param_name(r->diag.weak_second, nb2, sizeof nb2) : "", tail);
            else
                snprintf(why, sizeof why,
                         "the data do not determine every parameter: the normal matrix is singular; add positions that cover more of the image circle, use --constraints cpo with orthogonal pairs, or lower --degree%s",
                         tail);
        }
        bits |= EIGCAL_PIPELINE_D_SINGULAR;
    }
    if (r->has_cov && r->has_diag) {
        r->stretch_std = stretch_std(m, r->cov, r->diag.theta_min, fmin(r->diag.theta_max, r->valid_theta_max));
        if (!(r->stretch_std <= EIGCAL_PIPELINE_MAX_STRETCH_STD) && !isnan(r->stretch_std)) {
            if (!bits)
                snprintf(why, sizeof why,
                         "the data do not fix the stretch tan(theta') = k tan(theta) of the paper's section 7.4 (k is known only to +-%.2g, above %.2g), which keeps lines straight and parallel lines parallel; use --constraints cpo with orthogonal pairs or a lower --degree%s",
                         r->stretch_std, EIGCAL_PIPELINE_MAX_STRETCH_STD, tail);
            bits |= EIGCAL_PIPELINE_D_STRETCH;
        }
    }
    r->degeneracy = bits;
    if (bits) snprintf(r->degenerate_reason, sizeof r->degenerate_reason, "%s", why);
}

/* ---- step 6a: consistency of the costs and the treatment of the orthogonal pairs ---- */
static int ortho_step(const struct eigcal_pipeline_options *po, const struct eigcal_lm_options *o,
                      struct eigcal_pipeline_result *r)
{
    struct eigcal_lines L = eigcal_lineset_view(&r->lines);
    struct eigcal_consistency *cs = &r->consistency;
    struct eigcal_model m = r->fit.model;
    struct eigcal_skew sk;
    char msg[EIGCAL_CALIB_WARNING_LEN];
    int rc, i, inconsistent3;
    r->plain_model = r->fit.model;
    r->ortho_method = EIGCAL_ORTHO_PLAIN;
    rc = eigcal_diag_consistency(&r->fit.model, &L, o->use, 0.0, cs);
    if (rc != 0 && rc != -ERANGE) return 0; /* nothing to say (-ERANGE: a singular Hessian, ratios filled) */
    r->has_consistency = 1;
    inconsistent3 = (o->use & EIGCAL_USE_ORTHO) && cs->used[2] && cs->ratio[2] > EIGCAL_DIAG_RATIO_WARN;
    if (inconsistent3) {
        /* the practical floor: the RMS deviation of the pair angles from 90 degrees */
        double *dev = malloc(sizeof(double) * (size_t)(L.northo + 1)), ss = 0.0;
        int np = 0;
        if (dev && eigcal_diag_skew(&r->fit.model, &L, o->use, &sk, dev) == 0)
            for (i = 0; i < L.northo; i++)
                if (isfinite(dev[i])) ss += dev[i] * dev[i], np++;
        free(dev);
        r->ortho_rms_deg = np > 0 ? sqrt(ss / np) : (double)NAN;
        if (np > 0 && !(r->ortho_rms_deg > EIGCAL_PIPELINE_ORTHO_MIN_DEG)) inconsistent3 = 0;
    }
    if ((o->use & EIGCAL_USE_ORTHO) && cs->used[2] && po->robust_ortho != EIGCAL_PIPELINE_ORTHO_PLAIN &&
        (inconsistent3 || po->robust_ortho != EIGCAL_PIPELINE_ORTHO_AUTO)) {
        struct eigcal_ortho_result orr;
        memset(&orr, 0, sizeof orr);
        if (po->robust_ortho == EIGCAL_PIPELINE_ORTHO_AUTO) {
            rc = eigcal_diag_robust_ortho(&m, &L, o, cs, &orr);
            if (rc == 0) r->ratio3_skew = orr.ratio3_skew;
        } else if (po->robust_ortho == EIGCAL_PIPELINE_ORTHO_SKEW) {
            rc = eigcal_diag_fit_skew(&m, &L, o, cs->sigma, NULL, NULL);
            orr.method = EIGCAL_ORTHO_SKEW;
        } else {
            rc = eigcal_diag_fit_downweighted(&m, &L, o, cs->sigma, cs->ratio[2] > 1.0 ? cs->ratio[2] : 1.0, NULL);
            orr.method = EIGCAL_ORTHO_DOWNWEIGHT;
        }
        if (rc == 0 && eigcal_model_check(&m) == EIGCAL_OK) {
            r->fit.model = m;
            r->ortho_method = orr.method;
            if (orr.method != EIGCAL_ORTHO_PLAIN)
                say(po, EIGCAL_PIPELINE_INFO, "orthogonal pairs: %s refit (J3 %.3g times its expected value); centre moved %.3f px",
                    orr.method == EIGCAL_ORTHO_SKEW ? "common-skew" : "down-weighted", cs->ratio[2],
                    hypot(m.u0 - r->plain_model.u0, m.v0 - r->plain_model.v0));
        } else {
            warn(r, EIGCAL_PIPELINE_W_INCONSISTENT,
                 "the robust refit of the orthogonal pairs failed (%s): the plain fit is kept, and the orthogonality cost may pull the centre",
                 rc < 0 ? strerror(-rc) : "the refitted model is invalid");
        }
    }
    /* the skew at the final model (the plain fit hides part of it in the lens) */
    if ((o->use & EIGCAL_USE_ORTHO) && eigcal_diag_skew(&r->fit.model, &L, o->use, &sk, NULL) == 0) {
        r->skew_deg = sk.skew_deg;
        r->skew_se_deg = sk.se_deg;
        sk.ratio3 = cs->ratio[2];
        if ((inconsistent3 || r->ortho_method != EIGCAL_ORTHO_PLAIN) && eigcal_diag_skew_sentence(&sk, msg, sizeof msg)) {
            warn(r, EIGCAL_PIPELINE_W_SKEW, "%s%s", msg,
                 r->ortho_method == EIGCAL_ORTHO_SKEW ? "; estimated with the lens, so that it does not pull the centre"
                 : r->ortho_method == EIGCAL_ORTHO_DOWNWEIGHT ? "; the orthogonality cost was down-weighted by that factor"
                                                            : "; --robust-ortho auto keeps it from pulling the centre");
            inconsistent3 = 0; /* said */
        }
    }
    for (i = 0; i < 3; i++) {
        if (i == 2 && !inconsistent3) continue;
        if (eigcal_diag_consistency_sentence(cs, i, msg, sizeof msg))
            warn(r, EIGCAL_PIPELINE_W_INCONSISTENT, "%s", msg);
    }
    if (r->ratio3_skew > EIGCAL_DIAG_RATIO_WARN && r->ortho_method == EIGCAL_ORTHO_SKEW)
        warn(r, EIGCAL_PIPELINE_W_INCONSISTENT,
             "the orthogonal pairs scatter about their common skew by more than their noise (%.3g times): the board may not be flat, or the pairs are not all of one target",
             r->ratio3_skew);
    return 0;
}

/* ---- step 6b: bow of the lines per position ---- */
static void bow_step(const struct eigcal_lm_options *o, struct eigcal_pipeline_result *r)
{
    struct eigcal_lines L = eigcal_lineset_view(&r->lines);
    char msg[EIGCAL_CALIB_WARNING_LEN];
    if (eigcal_diag_bow(&r->fit.model, &L, &r->lines, o->use, r->has_consistency ? r->consistency.sigma : 0.0,
                        &r->bow) != 0)
        return;
    r->has_bow = 1;
    {
        /* the worst position (or, without positions, group) above both floors */
        const struct eigcal_bow_unit *u = r->bow.npositions > 0 ? r->bow.positions : r->bow.groups;
        int n = r->bow.npositions > 0 ? r->bow.npositions : r->bow.ngroups, k, w = -1;
        for (k = 0; k < n; k++) {
            double size = fabs(u[k].bow_px) > u[k].rms_px ? fabs(u[k].bow_px) : u[k].rms_px;
            if (u[k].nlines > 0 && u[k].z > EIGCAL_DIAG_BOW_Z && size > EIGCAL_PIPELINE_BOW_MIN_PX &&
                (w < 0 || u[k].z > u[w].z))
                w = k;
        }
        if (w >= 0) {
            double size = fabs(u[w].bow_px) > u[w].rms_px ? fabs(u[w].bow_px) : u[w].rms_px;
            int others = 0;
            for (k = 0; k < n; k++) {
                double sz = fabs(u[k].bow_px) > u[k].rms_px ? fabs(u[k].bow_px) : u[k].rms_px;
                others += k != w && u[k].nlines > 0 && u[k].z > EIGCAL_DIAG_BOW_Z && sz > EIGCAL_PIPELINE_BOW_MIN_PX;
            }
            snprintf(msg, sizeof msg, "the lines of %s %d bow by about %.1g px: the target is not flat%s",
                     r->bow.npositions > 0 ? "position" : "group",
                     r->bow.npositions > 0 ? u[w].id : (r->lines.group_id ? r->lines.group_id[w] : w), size,
                     others ? " (and at other positions: see \"bow\" in the calibration file)" : "");
            warn(r, EIGCAL_PIPELINE_W_BOW, "%s", msg);
        }
    }
    if (eigcal_diag_curved_sentence(&r->bow, &r->lines, EIGCAL_PIPELINE_BOW_MIN_PX, msg, sizeof msg))
        warn(r, EIGCAL_PIPELINE_W_BOW, "%s", msg);
}

/* ---- step 6c: the jackknife, each replicate fitted as the full fit was ---- */
struct jk_ctx {
    const struct eigcal_pipeline_options *po;
    const struct eigcal_lm_options *o;
    int method;     /* enum eigcal_ortho_method of the full fit */
    double sigma;   /* point noise of the full fit */
    double scale;   /* the down-weighting of J3 */
};

static int jk_fit(void *user, struct eigcal_lineset *sub, const struct eigcal_model *start, struct eigcal_model *out)
{
    const struct jk_ctx *x = user;
    struct eigcal_pipeline_fit f;
    struct eigcal_lines L;
    int rc;
    if (eigcal_lineset_prune_groups(sub, 2) < 0 || sub->nlines < 3) return -EINVAL;
    rc = eigcal_pipeline_refit(sub, start, start->degree, x->po, &f);
    *out = f.model;
    eigcal_pipeline_fit_free(&f);
    if (rc != 0 && rc != -ETIME) return -EINVAL; /* -ETIME: unconverged, used as is */
    L = eigcal_lineset_view(sub);
    if (x->method == EIGCAL_ORTHO_SKEW) rc = eigcal_diag_fit_skew(out, &L, x->o, x->sigma, NULL, NULL);
    else if (x->method == EIGCAL_ORTHO_DOWNWEIGHT) rc = eigcal_diag_fit_downweighted(out, &L, x->o, x->sigma, x->scale, NULL);
    else rc = 0;
    return rc == 0 || rc == -ETIME ? 0 : -EINVAL; /* -ETIME: unconverged, kept as the core fit's ENOCONV */
}

/* The number of replicates the jackknife of ls would fit (positions, else pairs/groups). */
static int resample_units(const struct eigcal_lineset *ls)
{
    int *u = malloc(sizeof(int) * (size_t)(ls->ngroups + 1)), n, g, all = 1;
    if (!u) return 0;
    n = eigcal_diag_units(ls, EIGCAL_JK_POSITION, u);
    for (g = 0; g < ls->ngroups && n > 0; g++) all &= u[g] >= 0;
    if (!(n >= 3 && all)) n = eigcal_diag_units(ls, EIGCAL_JK_PAIR, u);
    free(u);
    return n > 0 ? n : 0;
}

static void resample_step(const struct eigcal_pipeline_options *po, const struct eigcal_lm_options *o,
                          struct eigcal_pipeline_result *r)
{
    double th[EIGCAL_PIPELINE_MAX_RTHETA], an[EIGCAL_PIPELINE_MAX_RTHETA], rs[EIGCAL_PIPELINE_MAX_RTHETA];
    int ex[EIGCAL_PIPELINE_MAX_RTHETA], dis[EIGCAL_PIPELINE_MAX_RTHETA];
    double t0 = r->has_diag ? r->diag.theta_min : 0.0, t1 = r->has_diag ? r->diag.theta_max : 0.0;
    char err[512], where[160] = "";
    int k, n = r->n_r_theta;
    r->resample_skipped = 1;
    for (k = 0; k < n; k++) {
        th[k] = r->r_theta[k][0] * EIGCAL_PI / 180.0;
        an[k] = r->r_theta[k][2];
        rs[k] = NAN;
    }
    if (!po->resample) {
        say(po, EIGCAL_PIPELINE_INFO, "resampled uncertainty: off (--no-resample)");
    } else if (!r->has_cov) {
        /* the data leave a direction free: the spread of refits along it says nothing */
        say(po, EIGCAL_PIPELINE_INFO, "resampled uncertainty: skipped (the normal matrix is singular)");
    } else if (po->resample_max_points > 0 && r->lines.npoints > po->resample_max_points) {
        warn(r, EIGCAL_PIPELINE_W_RESAMPLE,
             "note: the resampled uncertainty was skipped for %d points (more than %ld; it costs one refit per position): only the analytic std, which sees pixel noise only, is given",
             r->lines.npoints, po->resample_max_points);
    } else if (po->resample_max_points > 0 &&
               resample_units(&r->lines) * (double)r->lines.nlines > EIGCAL_PIPELINE_RESAMPLE_MAX_UNIT_LINES) {
        warn(r, EIGCAL_PIPELINE_W_RESAMPLE,
             "note: the resampled uncertainty was skipped: %d units to leave out, each a refit of %d lines, is more than %.0f line refits; only the analytic std, which sees pixel noise only, is given",
             resample_units(&r->lines), r->lines.nlines, EIGCAL_PIPELINE_RESAMPLE_MAX_UNIT_LINES);
    } else {
        struct jk_ctx x;
        x.po = po;
        x.o = o;
        x.method = r->ortho_method;
        x.sigma = r->has_consistency ? r->consistency.sigma : 0.0;
        x.scale = r->has_consistency && r->consistency.ratio[2] > 1.0 ? r->consistency.ratio[2] : 1.0;
        say(po, EIGCAL_PIPELINE_INFO, "resampled uncertainty: jackknife (one refit per unit; --no-resample skips it)");
        if (eigcal_diag_jackknife(&r->lines, &r->fit.model, EIGCAL_JK_AUTO, jk_fit, &x, th, n, &r->jk, rs, NULL, err,
                                  sizeof err) == 0) {
            r->has_resampled = 1;
            r->resample_skipped = 0;
        } else {
            warn(r, EIGCAL_PIPELINE_W_RESAMPLE, "no resampled uncertainty: %s", err);
            for (k = 0; k < EIGCAL_MAX_PARAMS; k++) r->jk.std_resampled[k] = NAN;
        }
    }
    if (n == 0) return;
    if (!r->has_diag) t1 = th[n - 1];
    eigcal_diag_band(th, n, t0, t1, an, r->has_resampled ? rs : NULL, r->r_band, ex, dis);
    for (k = 0; k < n; k++) {
        r->r_theta[k][3] = rs[k];
        r->r_theta[k][4] = ex[k] ? 1.0 : 0.0;
        if (dis[k] && !ex[k] && !r->any_disagree && fabs(rs[k] - an[k]) > EIGCAL_PIPELINE_DISAGREE_MIN_PX) {
            r->any_disagree = 1;
            snprintf(where, sizeof where, "r(%.0f deg): %.3g px analytic, %.3g px resampled", r->r_theta[k][0], an[k],
                     rs[k]);
        }
    }
    if (r->has_resampled) {
        const int P = r->fit.model.degree + 3;
        char nb[16];
        for (k = 0; k < P && k < 3; k++) {
            int d = 0;
            eigcal_diag_combine(r->std[k], r->jk.std_resampled[k], &d);
            if (d && !r->any_disagree && fabs(r->std[k] - r->jk.std_resampled[k]) > EIGCAL_PIPELINE_DISAGREE_MIN_PX) {
                r->any_disagree = 1;
                snprintf(where, sizeof where, "%s: %.3g analytic, %.3g resampled", param_name(k, nb, sizeof nb), r->std[k],
                         r->jk.std_resampled[k]);
            }
        }
        if (r->any_disagree)
            warn(r, EIGCAL_PIPELINE_W_DISAGREE,
                 "the analytic and resampled standard deviations disagree by more than %.0fx (%s): errors that differ from %s to %s, not pixel noise alone, decide the uncertainty; the text and plots use the larger",
                 EIGCAL_DIAG_DISAGREE, where, r->jk.unit == EIGCAL_JK_POSITION ? "position" : "pair",
                 r->jk.unit == EIGCAL_JK_POSITION ? "position" : "pair");
    }
}

int eigcal_pipeline_run(const struct eigcal_lineset *in, const struct eigcal_pipeline_options *po,
                        struct eigcal_pipeline_result *r)
{
    struct eigcal_lm_options o;
    struct eigcal_lines L;
    double fov;
    int rc;
    result_init(r);
    if (!in || !po) return fail(r, EIGCAL_PIPELINE_EINVAL, "no lines or no options given");
    if (po->degree < -1 || po->degree > EIGCAL_MAX_DEGREE || po->projection < -1 ||
        po->projection > EIGCAL_PROJ_PERSPECTIVE || po->max_iter < 1 || !(po->fov_deg >= 0.0 && po->fov_deg < 360.0))
        return fail(r, EIGCAL_PIPELINE_EINVAL, "an option is out of range (degree %d, projection %d, max_iter %d, fov %g)",
                    po->degree, po->projection, po->max_iter, po->fov_deg);
    if (copy_without(in, NULL, &r->lines) != 0) return fail(r, EIGCAL_PIPELINE_ENOMEM, "out of memory");
    if (r->lines.nlines < 3)
        return fail(r, EIGCAL_PIPELINE_EINVAL,
                    "the lines set has only %d lines; at least 3 are needed (10 positions x 4 stripe angles is typical)",
                    r->lines.nlines);
    {
        double span;
        int k = line_without_extent(&r->lines, &span);
        if (k >= 0)
            return fail(r, EIGCAL_PIPELINE_ENOEXTENT,
                        "line %d (group %d, %d points) has no extent: its points span %.3g px (less than %.1f px), so it gives no direction; remove it from the lines file or extract the lines again",
                        k, r->lines.line_group[k] >= 0 ? r->lines.group_id[r->lines.line_group[k]] : -1,
                        r->lines.line_start[k + 1] - r->lines.line_start[k], span, EIGCAL_PIPELINE_MIN_EXTENT);
    }
    o = eigcal_pipeline_lm_options(po);
    L = eigcal_lineset_view(&r->lines);
    fov = po->fov_deg > 0.0 ? po->fov_deg : 190.0;

    /* ---- steps 1 and 2: base projection and start ---- */
    r->projection = po->projection >= 0 ? po->projection : choose_base(&r->lines, po, &o, r);
    rc = eigcal_guess(&r->start, r->projection, r->lines.width, r->lines.height, &L,
                      po->have_center ? po->center : NULL, fov);
    if (rc) return fail(r, EIGCAL_PIPELINE_ESTART, "no starting guess: %s", eigcal_strerror(rc));
    if (!(po->fov_deg > 0.0)) scan_start(&r->start, &L);
    if (po->fov_deg > 0.0)
        say(po, EIGCAL_PIPELINE_INFO, "start: u0=%.2f v0=%.2f f=%.2f (%s, fov %.0f deg)", r->start.u0, r->start.v0,
            r->start.f, eigcal_projection_name(r->projection), fov);
    else
        say(po, EIGCAL_PIPELINE_INFO,
            "start: u0=%.2f v0=%.2f f=%.2f (%s, f from a search of the collinearity cost; --fov-guess sets it)", r->start.u0,
            r->start.v0, r->start.f, eigcal_projection_name(r->projection));

    /* ---- step 3: the degree ---- */
    if (po->degree < 0) {
        if ((rc = choose_degree(&r->lines, po, &o, r)) != 0) return rc;
    } else {
        say(po, EIGCAL_PIPELINE_INFO, "fitting degree 0..%d with constraints %s", po->degree,
            eigcal_pipeline_constraints_name(po->use));
        rc = fit(&r->lines, &r->start, po->degree, &o, &r->fit);
        if (rc != EIGCAL_OK)
            return fail(r, EIGCAL_PIPELINE_EFIT, "the fit failed: %s%s", eigcal_strerror(rc),
                        rc == EIGCAL_ENOCONV ? " (raise --max-iter, or check the lines)"
                        : rc == EIGCAL_EDOMAIN
                            ? " (points fell outside the lens model's range: try --fov-guess or --base)"
                            : "");
    }

    /* ---- step 4: a fit that never left its start (no step lowered the cost at any
     * damping) is no calibration, whatever its stop reason says ---- */
    if (r->fit.model.u0 == r->start.u0 && r->fit.model.v0 == r->start.v0 && r->fit.model.f == r->start.f)
        return fail(r, EIGCAL_PIPELINE_ESTALLED,
                    "the fit did not move from its start: no step lowers the cost (%s); try another --fov-guess or --center, or --constraints cpo",
                    eigcal_stop_name(r->fit.rep.stop));

    /* ---- steps 5 and 6 ---- */
    if (po->reject && (rc = reject_lines(po, &o, r)) != 0) return rc;
    ortho_step(po, &o, r);
    if ((rc = describe(po, &o, r)) != 0) return rc;
    r->model = r->fit.model;
    bow_step(&o, r);
    resample_step(po, &o, r);

    /* ---- step 7 ---- */
    check_determined(r);
    if (r->degeneracy) {
        if (!po->allow_degenerate) return fail(r, EIGCAL_PIPELINE_EDEGENERATE, "%s (--allow-degenerate writes the file anyway, marked)", r->degenerate_reason);
        r->degenerate = 1;
        warn(r, EIGCAL_PIPELINE_W_DEGENERATE, "written with --allow-degenerate although %s", r->degenerate_reason);
    }
    return 0;
}

void eigcal_pipeline_calib(const struct eigcal_pipeline_result *r, const struct eigcal_pipeline_options *po,
                           struct eigcal_calib *c)
{
    const struct eigcal_model *m = &r->model;
    struct eigcal_lm_options o = eigcal_pipeline_lm_options(po);
    int k;
    eigcal_calib_init(c);
    c->width = r->lines.width;
    c->height = r->lines.height;
    c->model = *m;
    c->has_fit = 1;
    snprintf(c->fit.constraints, sizeof c->fit.constraints, "%s", eigcal_pipeline_constraints_name(po->use));
    c->fit.degree = m->degree;
    c->fit.iterations = r->fit.rep.total_iterations;
    snprintf(c->fit.stop, sizeof c->fit.stop, "%s", eigcal_stop_name(r->fit.rep.stop));
    snprintf(c->fit.weighting, sizeof c->fit.weighting, "%s%s",
             o.weighting == EIGCAL_WEIGHT_STATISTICAL ? "statistical"
             : o.weighting == EIGCAL_WEIGHT_VARIANCE  ? "variance"
                                                      : "initial",
             (o.use & EIGCAL_USE_PIXEL_WEIGHTS) ? "+pixel-j1" : "+paper-j1");
    for (k = 0; k < 3; k++) {
        c->fit.gamma[k] = r->fit.rep.gamma[k];
        c->fit.cost[k] = r->fit.rep.j_final[k];
        c->fit.cost_initial[k] = r->fit.rep.j_initial[k];
    }
    c->fit.lines = r->lines.nlines;
    c->fit.points = r->lines.npoints;
    c->fit.groups = r->lines.ngroups;
    c->fit.ortho_pairs = r->lines.northo;
    if (r->rejected_lines >= 0) c->fit.rejected_lines = r->rejected_lines;
    if (r->degenerate) {
        c->fit.degenerate = 1;
        snprintf(c->fit.degenerate_reason, sizeof c->fit.degenerate_reason, "%s", r->degenerate_reason);
    }
    c->has_std = 1; /* unknown deviations are NaN: null in the file, never 0 */
    {
        c->std.u0 = r->std[0];
        c->std.v0 = r->std[1];
        c->std.f = r->std[2];
        for (k = 0; k < m->degree; k++) c->std.a[k] = r->std[3 + k];
    }
    if (r->has_diag) {
        c->has_coverage = 1;
        c->coverage.theta_min_deg = r->diag.theta_min * 180.0 / EIGCAL_PI;
        c->coverage.theta_max_deg = r->diag.theta_max * 180.0 / EIGCAL_PI;
        c->coverage.valid_theta_max_deg = r->valid_theta_max * 180.0 / EIGCAL_PI;
        c->coverage.valid_r_max = r->valid_r_max;
    }
    if (r->has_residuals) {
        c->has_residuals = 1;
        c->residuals.rms_px = r->rms_px;
        c->residuals.median_px = r->median_px;
        c->residuals.max_px = r->max_px;
        c->residuals.rms_rad = r->rms_rad;
    }
    if (r->has_consistency || r->ortho_method != EIGCAL_ORTHO_PLAIN) {
        snprintf(c->fit.ortho, sizeof c->fit.ortho, "%s",
                 r->ortho_method == EIGCAL_ORTHO_SKEW         ? "common-skew"
                 : r->ortho_method == EIGCAL_ORTHO_DOWNWEIGHT ? "down-weighted"
                                                              : "plain");
        c->fit.skew_deg = r->skew_deg;
        c->fit.skew_se_deg = r->skew_se_deg;
    }
    if (r->has_consistency) {
        const struct eigcal_consistency *cs = &r->consistency;
        c->has_consistency = 1;
        c->consistency.sigma_px = (o.use & EIGCAL_USE_PIXEL_WEIGHTS) ? cs->sigma : cs->sigma * m->f;
        for (k = 0; k < 3; k++) {
            c->consistency.used[k] = cs->used[k];
            c->consistency.cost[k] = cs->cost[k];
            c->consistency.dof[k] = cs->dof[k];
            c->consistency.leverage[k] = cs->leverage[k];
            c->consistency.expected[k] = cs->expected[k];
            c->consistency.ratio[k] = cs->ratio[k];
        }
    }
    c->has_resampled = 1;
    if (r->has_resampled) {
        c->has_std_resampled = 1;
        snprintf(c->resampled.unit, sizeof c->resampled.unit, "%s", r->jk.unit == EIGCAL_JK_POSITION ? "position" : "pair");
        c->resampled.n = r->jk.nused;
        c->resampled.failed = r->jk.nfailed;
        c->std_resampled.u0 = r->jk.std_resampled[0];
        c->std_resampled.v0 = r->jk.std_resampled[1];
        c->std_resampled.f = r->jk.std_resampled[2];
        for (k = 0; k < m->degree; k++) c->std_resampled.a[k] = r->jk.std_resampled[3 + k];
    } else {
        snprintf(c->resampled.unit, sizeof c->resampled.unit, "skipped");
    }
    if (r->has_bow)
        for (k = 0; k < r->bow.npositions && c->nbow < EIGCAL_CALIB_MAX_BOW; k++) {
            const struct eigcal_bow_unit *u = &r->bow.positions[k];
            c->bow[c->nbow].position = u->id;
            c->bow[c->nbow].bow_px = u->bow_px;
            c->bow[c->nbow].se_px = u->se_px;
            c->bow[c->nbow].rms_px = u->rms_px;
            c->bow[c->nbow].z = u->z;
            c->nbow++;
        }
    c->n_r_theta = r->n_r_theta < EIGCAL_CALIB_MAX_RTHETA ? r->n_r_theta : EIGCAL_CALIB_MAX_RTHETA;
    c->r_theta_columns = 5;
    for (k = 0; k < c->n_r_theta; k++) memcpy(c->r_theta[k], r->r_theta[k], sizeof c->r_theta[k]);
    for (k = 0; k < r->nwarnings; k++) eigcal_calib_add_warning(c, "%s", r->warnings[k].text);
}

int eigcal_pipeline_report(const char *dir, const struct eigcal_pipeline_result *r,
                           const struct eigcal_pipeline_options *po, const char *input, char *err,
                           size_t errlen)
{
    struct eigcal_report_input ri = eigcal_report_input_default();
    const struct eigcal_lineset *ls = &r->lines;
    const char *wp[EIGCAL_CALIB_MAX_WARNINGS];
    int npos = 0, g, k;
    for (k = 0; k < r->nwarnings; k++) wp[k] = r->warnings[k].text;
    /* distinct position= attributes of the groups */
    for (g = 0; g < ls->ngroups; g++) {
        int pos = eigcal_lineset_group_position(ls, g), seen = 0, h;
        if (pos < 0) continue;
        for (h = 0; h < g && !seen; h++) seen = eigcal_lineset_group_position(ls, h) == pos;
        npos += !seen;
    }
    ri.model = r->model;
    ri.models = r->nladder ? r->ladder : NULL;
    ri.nmodels = r->nladder;
    ri.cov = r->has_cov ? r->cov : NULL;
    if (r->has_resampled) ri.std_resampled = r->jk.std_resampled;
    ri.rtheta = r->n_r_theta > 0 ? &r->r_theta[0][0] : NULL;
    ri.band = r->n_r_theta > 0 ? r->r_band : NULL;
    ri.n_rtheta = r->n_r_theta;
    ri.disagree = r->any_disagree;
    ri.lines = eigcal_pipeline_fit_lines(ls, &r->fit);
    ri.line_rms_px = r->line_rms;
    ri.width = ls->width;
    ri.height = ls->height;
    if (r->has_diag) {
        ri.theta_min_deg = r->diag.theta_min * 180.0 / EIGCAL_PI;
        ri.theta_max_deg = r->diag.theta_max * 180.0 / EIGCAL_PI;
    }
    ri.npositions = npos;
    ri.iterations = r->fit.rep.total_iterations;
    ri.stop = eigcal_stop_name(r->fit.rep.stop);
    ri.constraints = eigcal_pipeline_constraints_name(po->use);
    ri.input = input;
    for (k = 0; k < 3; k++) ri.j[k] = r->fit.rep.j_final[k];
    if (r->has_residuals) {
        ri.rms_px = r->rms_px;
        ri.median_px = r->median_px;
        ri.max_px = r->max_px;
    }
    ri.warnings = wp;
    ri.nwarnings = r->nwarnings;
    return eigcal_report_write(dir, &ri, err, errlen);
}

/* 0 when folder dir exists and files can be created in it; else the -errno of stat or
 * access (-ENOTDIR for a file) with err naming what. */
static int check_folder(const char *dir, const char *what, const char *opt, char *err, size_t errlen)
{
    struct stat st;
    int rc;
    if (stat(dir, &st) != 0) {
        rc = -errno;
        snprintf(err, errlen, "cannot write %s: folder %s: %s; create it or give another %s", what, dir,
                 strerror(-rc), opt);
        return rc;
    }
    if (!S_ISDIR(st.st_mode)) {
        snprintf(err, errlen, "cannot write %s: %s is not a folder; give another %s", what, dir, opt);
        return -ENOTDIR;
    }
    if (access(dir, W_OK | X_OK) != 0) {
        rc = -errno;
        snprintf(err, errlen, "cannot write %s: folder %s: %s; give another %s", what, dir, strerror(-rc), opt);
        return rc;
    }
    return 0;
}

/* The folder part of path ("." when there is none) into buf. */
static void parent_of(const char *path, char *buf, size_t n)
{
    const char *slash = strrchr(path, '/');
    if (!slash) snprintf(buf, n, ".");
    else if (slash == path) snprintf(buf, n, "/");
    else snprintf(buf, n, "%.*s", (int)(slash - path), path);
}

int eigcal_pipeline_check_outputs(const char *output, const char *report_dir, char *err, size_t errlen)
{
    struct stat st;
    char parent[4096];
    int rc;
    if (output && strcmp(output, EIGCAL_ATOMIC_STDOUT) == 0) output = NULL; /* stdout */
    if (output) {
        if (!output[0] || output[strlen(output) - 1] == '/') {
            snprintf(err, errlen, "cannot write the calibration to '%s': that names a folder; give a file name with -o", output);
            return -EISDIR;
        }
        if (stat(output, &st) == 0 && !S_ISREG(st.st_mode)) {
            snprintf(err, errlen, "cannot write the calibration to %s: it is %s, not a file; give another -o", output,
                     S_ISDIR(st.st_mode) ? "a folder" : "a special file");
            return S_ISDIR(st.st_mode) ? -EISDIR : -EINVAL;
        }
        parent_of(output, parent, sizeof parent);
        if ((rc = check_folder(parent, "the calibration", "-o", err, errlen)) != 0) return rc;
    }
    if (report_dir) {
        if (output && strcmp(output, report_dir) == 0) {
            snprintf(err, errlen, "-o and --report both name %s; give the report its own folder", output);
            return -EINVAL;
        }
        if (stat(report_dir, &st) == 0) {
            if (!S_ISDIR(st.st_mode)) {
                snprintf(err, errlen, "cannot write the report into %s: it is a file, not a folder; give --report a folder (it is created if missing)", report_dir);
                return -ENOTDIR;
            }
            return check_folder(report_dir, "the report", "--report", err, errlen);
        }
        if (errno != ENOENT) {
            rc = -errno;
            snprintf(err, errlen, "cannot write the report into %s: %s; give another --report", report_dir, strerror(-rc));
            return rc;
        }
        parent_of(report_dir, parent, sizeof parent);
        if ((rc = check_folder(parent, "the report", "--report", err, errlen)) != 0) return rc;
    }
    return 0;
}

static const char *const report_files[4] = {"rtheta.png", "coverage.png", "residuals.png", "report.txt"};

int eigcal_pipeline_write(const char *output, const struct eigcal_calib *c, const char *report_dir,
                          const struct eigcal_pipeline_result *r, const struct eigcal_pipeline_options *o,
                          const char *input, char *err, size_t errlen)
{
    char *text = NULL, tmp[4200], e[4400];
    FILE *f;
    int had[4] = {0, 0, 0, 0}, had_dir = 0, k, rc;
    struct stat st;
    if ((rc = eigcal_calib_format(c, &text, err, errlen)) != 0) return rc < 0 ? rc : -EINVAL;
    f = eigcal_atomic_open(output, tmp, sizeof tmp);
    if (!f) {
        rc = -errno;
        snprintf(err, errlen, "cannot create %s: %s", output, strerror(-rc));
        free(text);
        return rc;
    }
    if (fputs(text, f) == EOF) {
        rc = errno ? -errno : -EIO;
        snprintf(err, errlen, "cannot write %s: %s", output, strerror(-rc));
        eigcal_atomic_abort(f, tmp);
        free(text);
        return rc;
    }
    free(text);
    if (report_dir) {
        had_dir = stat(report_dir, &st) == 0;
        for (k = 0; k < 4 && had_dir; k++) {
            char p[4200];
            snprintf(p, sizeof p, "%s/%s", report_dir, report_files[k]);
            had[k] = stat(p, &st) == 0;
        }
        if ((rc = eigcal_pipeline_report(report_dir, r, o, input, e, sizeof e)) != 0) {
            snprintf(err, errlen, "the report could not be written: %s", e);
            eigcal_atomic_abort(f, tmp);
            goto undo_report;
        }
    }
    rc = eigcal_atomic_commit(f, tmp, output);
    if (rc != 0) {
        snprintf(err, errlen, "cannot write %s: %s", output, strerror(-rc));
        if (report_dir) goto undo_report;
        return rc;
    }
    return 0;
undo_report:
    /* leave no output of this run: the report files it created, and its folder if new */
    for (k = 0; k < 4; k++) {
        char p[4200];
        if (had[k]) continue;
        snprintf(p, sizeof p, "%s/%s", report_dir, report_files[k]);
        unlink(p);
    }
    if (!had_dir) rmdir(report_dir);
    return rc < 0 ? rc : -EINVAL;
}
