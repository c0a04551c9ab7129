/* eigcal-calibrate: a lines file or a session folder in, a calibration file out. */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "eigcal/eig3.h"
#include "eigcal/lm.h"
#include "host/io/calib_io.h"
#include "host/util/cli.h"
#include "host/extract/extract.h"
#include "host/io/lines_io.h"
#include "host/calib/report.h"

#define PI 3.14159265358979323846
#define TOOL "eigcal-calibrate"
#define VERSION_STRING "eigcal-calibrate 0.1.0"

static void usage(FILE *f)
{
    fprintf(f,
            "usage: " TOOL " INPUT -o CALIB.json [options]\n"
            "  INPUT is a lines file (eigcal-lines 1) or a session folder (session.txt + frames).\n"
            "options:\n"
            "  -o, --output FILE      calibration file to write (JSON); required\n"
            "  --degree K|auto        correction degree K (0..%d); auto picks it by an information\n"
            "                         criterion over K = 1..8 (default: auto)\n"
            "  --projection NAME      base projection: stereographic, equidistant, equisolid,\n"
            "                         orthographic, perspective (default: the best fitting of the\n"
            "                         first three at K = 2)\n"
            "  --constraints SET      c, cp or cpo: collinearity, parallelism, orthogonality (default cpo)\n"
            "  --fov DEG              nominal field of view for the starting guess (the\n"
            "                         farthest point at half of it); without it the\n"
            "                         starting f is searched by the collinearity cost\n"
            "  --center X,Y           starting principal point (default: the image centre)\n"
            "  --fix-center           keep the principal point at the starting value\n"
            "  --max-iter N           LM iterations per fit (default 200)\n"
            "  --paper-j1             use the paper's unweighted collinearity cost (eq. 15) instead of\n"
            "                         the pixel-weighted one (biased under noise; for comparison)\n"
            "  --weighting W          statistical (default: inverse variances propagated from the\n"
            "                         point noise), variance (gamma_i = J_i / dof_i) or initial\n"
            "                         (the paper's gamma_i = J_i at the start)\n"
            "  --no-reject            keep every line (default: drop lines that do not fit)\n"
            "  --report DIR           write plots (r(theta) per degree with its uncertainty band,\n"
            "                         coverage by theta and azimuth, residual per line) and a text\n"
            "                         report with advice into DIR\n"
            "  --quiet                no progress output\n"
            "  -h, --help             this help\n"
            "Exit status: 0 success, 1 the calibration failed (bad data, no convergence), 2 usage.\n",
            EIGCAL_MAX_DEGREE);
}

struct progress_state {
    int quiet;
};

static void progress(void *user, const struct eigcal_lm_iter *it)
{
    const struct progress_state *ps = user;
    if (ps->quiet) return;
    fprintf(stderr, "  K=%d it %3d %s J1=%.6e J2=%.6e J3=%.6e J=%.6e lambda=%.1e step=%.3g\n", it->degree,
            it->iteration, it->accepted ? "+" : "-", it->j[0], it->j[1], it->j[2], it->total, it->lambda,
            it->step_norm);
}

static const char *param_name(int i, char *buf, size_t n)
{
    static const char *const base[3] = {"u0", "v0", "f"};
    if (i < 3) return base[i];
    snprintf(buf, n, "a%d", i - 2);
    return buf;
}

/* Per-point residuals in px (sqrt(w) |n . m| with the line's weighted normal), line RMS. */
static int residuals(const struct eigcal_model *m, const struct eigcal_lines *L, double *line_rms,
                     double *pts, int *npts)
{
    int k, n = 0;
    for (k = 0; k < L->nlines; k++) {
        double S[9] = {0}, w3[3], V[9], nrm[3], acc = 0.0;
        int i, i0 = L->line_start[k], i1 = L->line_start[k + 1];
        for (i = i0; i < i1; i++) {
            double r[3], w;
            if (eigcal_model_ray(m, L->xy[2 * i], L->xy[2 * i + 1], r, NULL) ||
                eigcal_model_ray_weight(m, L->xy[2 * i], L->xy[2 * i + 1], &w, NULL))
                return -1;
            for (int a = 0; a < 3; a++)
                for (int b = 0; b < 3; b++) S[3 * a + b] += w * r[a] * r[b];
        }
        if (eigcal_eig3_sym(S, w3, V)) return -1;
        nrm[0] = V[0];
        nrm[1] = V[3];
        nrm[2] = V[6];
        for (i = i0; i < i1; i++) {
            double r[3], w, d;
            eigcal_model_ray(m, L->xy[2 * i], L->xy[2 * i + 1], r, NULL);
            eigcal_model_ray_weight(m, L->xy[2 * i], L->xy[2 * i + 1], &w, NULL);
            d = sqrt(w) * fabs(r[0] * nrm[0] + r[1] * nrm[1] + r[2] * nrm[2]);
            acc += d * d;
            if (pts) pts[n] = d;
            n++;
        }
        line_rms[k] = sqrt(acc / (double)(i1 - i0));
    }
    if (npts) *npts = n;
    return 0;
}

/* The sum of squared point residuals (px^2) of a fit, the measure the base projection and
 * the degree are chosen by; HUGE_VAL when the fit failed or the buffers are missing. lr
 * (nlines) and pt (points) are scratch. */
static double residual_ss(const struct eigcal_model *m, const struct eigcal_lines *L, int rc,
                          double *lr, double *pt)
{
    double sum = 0.0;
    int i, np = 0;
    if (rc != EIGCAL_OK || !lr || !pt || residuals(m, L, lr, pt, &np) != 0) return HUGE_VAL;
    for (i = 0; i < np; i++) sum += pt[i] * pt[i];
    return sum;
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* Copy ls without the lines flagged in drop[] (groups and pairs kept; pruned afterwards). */
static int copy_without(const struct eigcal_lineset *ls, const unsigned char *drop, struct eigcal_lineset *out)
{
    int g, k, p;
    eigcal_lineset_init(out, ls->width, ls->height);
    for (g = 0; g < ls->ngroups; g++)
        if (eigcal_lineset_add_group(out, ls->group_id[g], ls->group_attrs[g]) < 0) return -1;
    for (p = 0; p < ls->northo; p++)
        if (eigcal_lineset_add_ortho(out, ls->ortho[2 * p], ls->ortho[2 * p + 1]) < 0) return -1;
    for (k = 0; k < ls->nlines; k++) {
        if (drop[k]) continue;
        if (eigcal_lineset_add_line(out, ls->line_group[k], ls->line_start[k + 1] - ls->line_start[k],
                                    ls->xy + 2 * ls->line_start[k]) < 0)
            return -1;
    }
    return eigcal_lineset_prune_groups(out, 2) < 0 ? -1 : 0;
}

struct fit_result {
    struct eigcal_model model;
    struct eigcal_lm_report rep;
    int rc;
    double *line_weight, *ortho_weight; /* the statistical weights of the final fit (owned) */
};

static void fit_free(struct fit_result *r)
{
    free(r->line_weight);
    free(r->ortho_weight);
    r->line_weight = r->ortho_weight = NULL;
}

/* The lines with the fit's statistical weights, for uncertainty and diagnostics. */
static struct eigcal_lines weighted_view(const struct eigcal_lineset *ls, const struct fit_result *r)
{
    struct eigcal_lines L = eigcal_lineset_view(ls);
    L.line_weight = r->line_weight;
    L.ortho_weight = r->ortho_weight;
    return L;
}

/* The starting f from a coarse search (eigcal_guess_scan) when no --fov was given; the
 * guess is kept if the search cannot run. */
static void scan_start(struct eigcal_model *m, const struct eigcal_lines *L)
{
    size_t n = eigcal_cost_work_doubles(m->degree + 3, L->nlines);
    double *w = malloc(sizeof(double) * n);
    if (w) eigcal_guess_scan(m, L, w, n);
    free(w);
}

static int fit(const struct eigcal_lineset *ls, const struct eigcal_model *start, int degree,
               const struct eigcal_lm_options *o, struct fit_result *res)
{
    struct eigcal_lines L = eigcal_lineset_view(ls);
    size_t n = eigcal_lm_work_doubles(degree + 3, L.nlines);
    double *work = malloc(n * sizeof *work);
    struct eigcal_lm_options oo = *o;
    res->line_weight = malloc(sizeof(double) * (size_t)(L.nlines + 1));
    res->ortho_weight = malloc(sizeof(double) * (size_t)(L.northo + 1));
    if (!work || !res->line_weight || !res->ortho_weight) {
        free(work);
        fit_free(res);
        return res->rc = EIGCAL_ENOMEM;
    }
    oo.line_weight_out = res->line_weight;
    oo.ortho_weight_out = res->ortho_weight;
    res->model = *start;
    memset(&res->rep, 0, sizeof res->rep);
    res->rc = eigcal_calibrate(&res->model, &L, degree, &oo, &res->rep, work, n);
    if (o->weighting != EIGCAL_WEIGHT_STATISTICAL) fit_free(res); /* unweighted view then */
    free(work);
    return res->rc;
}

int main(int argc, char **argv)
{
    const char *input = NULL, *output = NULL, *cons = "cpo", *report_dir = NULL;
    struct eigcal_model ladder[EIGCAL_MAX_DEGREE + 1], start_model;
    int nladder = 0;
    int degree = -1, projection = -1, quiet = 0, reject = 1, i, rc;
    double fov = 190.0, center[2] = {0, 0};
    int have_fov = 0;
    int have_center = 0, report_failed = 0;
    struct eigcal_lm_options o = eigcal_lm_options_default();
    struct progress_state ps;
    struct eigcal_lineset ls;
    struct eigcal_calib cal;
    struct stat st;
    char err[4400];
    struct fit_result best;
    struct eigcal_lines L;
    static const char *const pnames[3] = {"u0", "v0", "f"};

    for (i = 1; i < argc; i++) {
        const char *a = argv[i];
        const char *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (!strcmp(a, "-h") || !strcmp(a, "--help")) {
            usage(stdout);
            return 0;
        } else if (!strcmp(a, "-o") || !strcmp(a, "--output")) {
            if (!v) return eigcal_cli_usage_error(TOOL, "missing value for", a);
            output = v;
            i++;
        } else if (!strcmp(a, "--degree")) {
            long k;
            if (!v) return eigcal_cli_usage_error(TOOL, "missing value for", a);
            i++;
            if (!strcmp(v, "auto")) { degree = -1; continue; }
            if (eigcal_cli_parse_long(v, 0, EIGCAL_MAX_DEGREE, &k))
                return eigcal_cli_usage_error(TOOL, "--degree takes auto or 0..13", v);
            degree = (int)k;
        } else if (!strcmp(a, "--projection")) {
            if (!v) return eigcal_cli_usage_error(TOOL, "missing value for", a);
            projection = eigcal_projection_from_name(v);
            if (projection < 0)
                return eigcal_cli_usage_error(TOOL, "unknown projection (stereographic, "
                                              "equidistant, equisolid, orthographic, perspective)",
                                              v);
            i++;
        } else if (!strcmp(a, "--constraints")) {
            if (!v) return eigcal_cli_usage_error(TOOL, "missing value for", a);
            if (strcmp(v, "c") && strcmp(v, "cp") && strcmp(v, "cpo"))
                return eigcal_cli_usage_error(TOOL, "--constraints takes c, cp or cpo", v);
            cons = v;
            i++;
        } else if (!strcmp(a, "--fov")) {
            if (!v) return eigcal_cli_usage_error(TOOL, "missing value for", a);
            if (eigcal_cli_parse_double(v, &fov) || !(fov > 10.0 && fov < 360.0))
                return eigcal_cli_usage_error(TOOL, "--fov takes degrees in 10..360", v);
            have_fov = 1;
            i++;
        } else if (!strcmp(a, "--center")) {
            if (!v || sscanf(v, "%lf,%lf", &center[0], &center[1]) != 2 || !isfinite(center[0]) || !isfinite(center[1]))
                return eigcal_cli_usage_error(TOOL, "--center takes X,Y in pixels", v);
            have_center = 1;
            i++;
        } else if (!strcmp(a, "--fix-center")) {
            o.fix_center = 1;
        } else if (!strcmp(a, "--max-iter")) {
            long k;
            if (!v) return eigcal_cli_usage_error(TOOL, "missing value for", a);
            if (eigcal_cli_parse_long(v, 1, 100000, &k))
                return eigcal_cli_usage_error(TOOL, "--max-iter takes 1..100000", v);
            o.max_iter = (int)k;
            i++;
        } else if (!strcmp(a, "--paper-j1")) {
            o.use &= ~(unsigned)EIGCAL_USE_PIXEL_WEIGHTS;
        } else if (!strcmp(a, "--weighting")) {
            if (!v) return eigcal_cli_usage_error(TOOL, "missing value for", a);
            if (!strcmp(v, "statistical")) o.weighting = EIGCAL_WEIGHT_STATISTICAL;
            else if (!strcmp(v, "variance")) o.weighting = EIGCAL_WEIGHT_VARIANCE;
            else if (!strcmp(v, "initial")) o.weighting = EIGCAL_WEIGHT_INITIAL;
            else
                return eigcal_cli_usage_error(
                    TOOL, "--weighting takes statistical, variance or initial", v);
            i++;
        } else if (!strcmp(a, "--report")) {
            if (!v) return eigcal_cli_usage_error(TOOL, "missing value for", a);
            report_dir = v;
            i++;
        } else if (!strcmp(a, "--no-reject")) {
            reject = 0;
        } else if (!strcmp(a, "--quiet") || !strcmp(a, "-q")) {
            quiet = 1;
        } else if (a[0] == '-' && a[1]) {
            return eigcal_cli_usage_error(TOOL, "unknown option", a);
        } else if (!input) {
            input = a;
        } else {
            return eigcal_cli_usage_error(TOOL, "more than one input given", a);
        }
    }
    if (!input)
        return eigcal_cli_usage_error(TOOL, "no input given (a lines file or a session folder)",
                                      NULL);
    if (!output) return eigcal_cli_usage_error(TOOL, "no output given: add -o CALIB.json", NULL);

    o.use = (o.use & EIGCAL_USE_PIXEL_WEIGHTS) | EIGCAL_USE_COLLINEAR | (strchr(cons, 'p') ? EIGCAL_USE_PARALLEL : 0u) |
            (strchr(cons, 'o') ? EIGCAL_USE_ORTHO : 0u);
    ps.quiet = quiet;
    o.progress = progress;
    o.user = &ps;

    /* ---- the lines ---- */
    if (stat(input, &st) != 0) {
        fprintf(stderr, TOOL ": error: cannot open %s: %s\n", input, strerror(errno));
        return 1;
    }
    if (S_ISDIR(st.st_mode)) {
        struct eigcal_extract_options eo;
        struct eigcal_extract_report er;
        eigcal_extract_options_default(&eo);
        memset(&er, 0, sizeof er);
        if (!quiet) fprintf(stderr, TOOL ": extracting lines from session %s\n", input);
        if (eigcal_extract_session(input, &eo, &ls, &er, err, sizeof err) != 0) {
            fprintf(stderr, TOOL ": error: %s\n", err);
            eigcal_lineset_free(&ls);
            eigcal_extract_report_free(&er);
            return 1;
        }
        if (er.warning[0]) fprintf(stderr, TOOL ": warning: %s\n", er.warning);
        eigcal_extract_report_free(&er);
    } else if (eigcal_lineset_read(input, &ls, err, sizeof err) != 0) {
        fprintf(stderr, TOOL ": error: %s\n", err);
        return 1;
    }
    if (eigcal_lineset_prune_groups(&ls, 2) < 0) {
        fprintf(stderr, TOOL ": error: out of memory\n");
        return 1;
    }
    if (ls.nlines < 3) {
        fprintf(stderr, TOOL ": error: %s has only %d lines; at least 3 are needed (10 positions x 4 stripe angles is typical)\n",
                input, ls.nlines);
        eigcal_lineset_free(&ls);
        return 1;
    }
    if (!quiet)
        fprintf(stderr, TOOL ": %d lines, %d points, %d groups, %d orthogonal pairs, image %dx%d\n", ls.nlines,
                ls.npoints, ls.ngroups, ls.northo, ls.width, ls.height);

    /* ---- the fit: degree ladder, optional automatic degree, one rejection round ---- */
    {
        struct eigcal_model start;
        L = eigcal_lineset_view(&ls);
        if (projection < 0) {
            /* No base projection given: fit K = 2 on the stereographic, equidistant and
             * equisolid bases and keep the one whose pixel residual is smallest. A base far
             * from the lens needs many correction terms, and past about 150 degrees the
             * stereographic one cannot bend enough at all. */
            static const int cand[3] = {EIGCAL_PROJ_STEREOGRAPHIC, EIGCAL_PROJ_EQUIDISTANT, EIGCAL_PROJ_EQUISOLID};
            double best_res = HUGE_VAL;
            double *lr = malloc(sizeof(double) * (size_t)ls.nlines), *pt = malloc(sizeof(double) * (size_t)ls.npoints);
            int c;
            struct eigcal_lm_options oq = o;
            struct progress_state q = {1};
            oq.user = &q;
            oq.max_iter = 100;
            projection = EIGCAL_PROJ_STEREOGRAPHIC;
            for (c = 0; c < 3 && lr && pt; c++) {
                struct eigcal_model s0;
                struct fit_result fr;
                double sum;
                if (eigcal_guess(&s0, cand[c], ls.width, ls.height, &L, have_center ? center : NULL, fov)) continue;
                if (!have_fov) scan_start(&s0, &L);
                sum = residual_ss(&fr.model, &L, fit(&ls, &s0, 2, &oq, &fr), lr, pt);
                fit_free(&fr);
                if (!quiet) fprintf(stderr, TOOL ": base %s: pixel residual at K=2 %.4e px^2\n", eigcal_projection_name(cand[c]), sum);
                if (sum < best_res * 0.98) { /* ties go to the earlier (the paper's) base */
                    best_res = sum;
                    projection = cand[c];
                }
            }
            free(lr);
            free(pt);
            if (!quiet) fprintf(stderr, TOOL ": base projection %s (smallest residual; --projection sets it)\n", eigcal_projection_name(projection));
        }
        rc = eigcal_guess(&start, projection, ls.width, ls.height, &L, have_center ? center : NULL, fov);
        if (!rc && !have_fov) scan_start(&start, &L);
        start_model = start;
        if (rc) {
            fprintf(stderr, TOOL ": error: no starting guess: %s\n", eigcal_strerror(rc));
            return 1;
        }
        if (!quiet) {
            if (have_fov)
                fprintf(stderr, TOOL ": start: u0=%.2f v0=%.2f f=%.2f (%s, fov %.0f deg)\n", start.u0, start.v0, start.f, eigcal_projection_name(projection), fov);
            else
                fprintf(stderr, TOOL ": start: u0=%.2f v0=%.2f f=%.2f (%s, f from a search of the collinearity cost; --fov sets it)\n", start.u0, start.v0, start.f, eigcal_projection_name(projection));
        }
        if (degree < 0) {
            /* Automatic degree: the Bayesian information criterion of the pixel collinearity
             * residual, J1 / sigma^2 + P log N, over K = 1, 2, ... each fit started from the
             * previous one; the search stops two degrees after the last significant gain,
             * and the best fit is kept as the result. */
            double jk[EIGCAL_MAX_DEGREE + 1], crit_best = HUGE_VAL, sig2;
            struct fit_result fr[EIGCAL_MAX_DEGREE + 1];
            int k, kmax = 8, kbest = 1, klast = 0;
            double logn = log((double)ls.npoints);
            memset(fr, 0, sizeof fr);
            double *lr = malloc(sizeof(double) * (size_t)ls.nlines), *pt = malloc(sizeof(double) * (size_t)ls.npoints);
            for (k = 1; k <= kmax; k++) {
                struct eigcal_model s0 = k == 1 ? start : fr[k - 1].model;
                struct eigcal_lm_options ok = o;
                if (k > 1) {
                    /* started from the fit of degree k-1: one weighted fit is enough */
                    ok.stat_only = 1;
                    ok.stat_rounds = 1;
                }
                fit(&ls, &s0, k, &ok, &fr[k]);
                klast = k;
                jk[k] = residual_ss(&fr[k].model, &L, fr[k].rc, lr, pt);
                if (!quiet) fprintf(stderr, TOOL ": degree %d: pixel residual %.4e px^2 (%s)\n", k, jk[k], eigcal_strerror(fr[k].rc));
                if (k >= 3 && isfinite(jk[k])) {
                    /* no gain worth a parameter over the last two degrees: stop */
                    double dof = (double)(ls.npoints - 2 * ls.nlines - (k + 3)), s2 = jk[k] / (dof > 1 ? dof : 1);
                    if (jk[k - 2] - jk[k] < 2.0 * logn * s2) break;
                }
            }
            free(lr);
            free(pt);
            {
                double jmin = HUGE_VAL, dof;
                for (k = 1; k <= klast; k++) if (jk[k] < jmin) jmin = jk[k];
                dof = (double)(ls.npoints - 2 * ls.nlines - (klast + 3));
                sig2 = jmin / (dof > 1 ? dof : 1);
            }
            for (k = 1; k <= klast; k++) {
                double crit = jk[k] / (sig2 > 0 ? sig2 : 1e-300) + (double)(k + 3) * logn;
                if (crit < crit_best) { crit_best = crit; kbest = k; }
            }
            if (!isfinite(crit_best)) {
                fprintf(stderr, TOOL ": error: no degree could be fitted: %s (try --projection, --fov or --degree)\n", eigcal_strerror(fr[1].rc));
                for (k = 1; k <= klast; k++) fit_free(&fr[k]);
                eigcal_lineset_free(&ls);
                return 1;
            }
            degree = kbest;
            best = fr[kbest];
            for (k = 1; k <= klast; k++)
                if (fr[k].rc == EIGCAL_OK) ladder[nladder++] = fr[k].model;
            for (k = 1; k <= klast; k++) if (k != kbest) fit_free(&fr[k]);
            if (!quiet) fprintf(stderr, TOOL ": chose degree %d: the smallest Bayesian information criterion (pixel residual / sigma^2 + parameters x log points) over K = 1..%d\n", degree, klast);
        } else {
            if (!quiet) fprintf(stderr, TOOL ": fitting degree 0..%d with constraints %s\n", degree, cons);
            rc = fit(&ls, &start, degree, &o, &best);
            if (rc != EIGCAL_OK) {
                fprintf(stderr, TOOL ": error: the fit failed: %s%s\n", eigcal_strerror(rc),
                        rc == EIGCAL_ENOCONV ? " (raise --max-iter, or check the lines)" :
                        rc == EIGCAL_EDOMAIN ? " (points fell outside the lens model's range: try --fov or --projection)" : "");
                fit_free(&best);
                eigcal_lineset_free(&ls);
                return 1;
            }
        }
    }

    /* A fit that never left its start (no step lowered the cost at any damping) is no
     * calibration, whatever its stop reason says. */
    if (best.model.u0 == start_model.u0 && best.model.v0 == start_model.v0 && best.model.f == start_model.f) {
        fprintf(stderr, TOOL ": error: the fit did not move from its start: no step lowers the cost (%s); "
                        "try another --fov or --center, or --constraints cpo\n", eigcal_stop_name(best.rep.stop));
        fit_free(&best);
        eigcal_lineset_free(&ls);
        return 1;
    }
    eigcal_calib_init(&cal);
    if (reject) {
        double *lr = malloc(sizeof(double) * (size_t)ls.nlines), *sorted = malloc(sizeof(double) * (size_t)ls.nlines);
        unsigned char *drop = calloc((size_t)ls.nlines, 1);
        int ndrop = 0, k;
        if (!lr || !sorted || !drop) { fprintf(stderr, TOOL ": error: out of memory\n"); return 1; }
        L = eigcal_lineset_view(&ls);
        if (residuals(&best.model, &L, lr, NULL, NULL) == 0) {
            double med, lim;
            memcpy(sorted, lr, sizeof(double) * (size_t)ls.nlines);
            qsort(sorted, (size_t)ls.nlines, sizeof(double), cmp_double);
            med = sorted[ls.nlines / 2];
            /* A line whose RMS residual is far above the typical line's is not straight in the
             * scene (a reflection, a mis-linked chain): 4x the median and at least 0.5 px. */
            lim = fmax(4.0 * med, 0.5);
            for (k = 0; k < ls.nlines; k++)
                if (lr[k] > lim) {
                    drop[k] = 1;
                    ndrop++;
                    if (ndrop <= 10)
                        eigcal_calib_add_warning(&cal, "line %d (group %d, %d points) rejected: RMS residual %.2f px > %.2f px (4x the median line)",
                                                 k, ls.line_group[k] >= 0 ? ls.group_id[ls.line_group[k]] : -1,
                                                 ls.line_start[k + 1] - ls.line_start[k], lr[k], lim);
                }
            if (ndrop > 0 && ls.nlines - ndrop >= 3) {
                struct eigcal_lineset kept;
                if (copy_without(&ls, drop, &kept) == 0) {
                    struct fit_result refit;
                    if (!quiet) fprintf(stderr, TOOL ": rejected %d lines that do not fit; refitting\n", ndrop);
                    if (fit(&kept, &best.model, degree, &o, &refit) == EIGCAL_OK) {
                        eigcal_lineset_free(&ls);
                        fit_free(&best);
                        ls = kept;
                        best = refit;
                    } else {
                        eigcal_calib_add_warning(&cal, "the refit without the %d rejected lines failed (%s); the result keeps every line",
                                                 ndrop, eigcal_strerror(refit.rc));
                        fit_free(&refit);
                        eigcal_lineset_free(&kept);
                        ndrop = 0;
                    }
                }
            } else ndrop = 0;
            if (ndrop > 10) eigcal_calib_add_warning(&cal, "... and %d more lines rejected", ndrop - 10);
        }
        cal.fit.rejected_lines = ndrop;
        free(lr);
        free(sorted);
        free(drop);
    }

    /* ---- report ---- */
    L = weighted_view(&ls, &best);
    {
        const int P = best.model.degree + 3;
        size_t n = eigcal_lm_work_doubles(P, L.nlines);
        double *work = malloc(n * sizeof *work), cov[EIGCAL_MAX_PARAMS * EIGCAL_MAX_PARAMS], sd[EIGCAL_MAX_PARAMS];
        double *lr = malloc(sizeof(double) * (size_t)L.nlines), *pt = malloc(sizeof(double) * (size_t)ls.npoints);
        double tmax, rmax;
        struct eigcal_diag dg;
        int np = 0, have_cov, k;
        char nb[16], nb2[16];
        if (!work || !lr || !pt) { fprintf(stderr, TOOL ": error: out of memory\n"); return 1; }
        cal.width = ls.width;
        cal.height = ls.height;
        cal.model = best.model;
        cal.has_fit = 1;
        snprintf(cal.fit.constraints, sizeof cal.fit.constraints, "%s", cons);
        cal.fit.degree = best.model.degree;
        cal.fit.iterations = best.rep.total_iterations;
        snprintf(cal.fit.stop, sizeof cal.fit.stop, "%s", eigcal_stop_name(best.rep.stop));
        snprintf(cal.fit.weighting, sizeof cal.fit.weighting, "%s%s",
                 o.weighting == EIGCAL_WEIGHT_STATISTICAL ? "statistical" : o.weighting == EIGCAL_WEIGHT_VARIANCE ? "variance" : "initial",
                 (o.use & EIGCAL_USE_PIXEL_WEIGHTS) ? "+pixel-j1" : "+paper-j1");
        for (k = 0; k < 3; k++) {
            cal.fit.gamma[k] = best.rep.gamma[k];
            cal.fit.cost[k] = best.rep.j_final[k];
            cal.fit.cost_initial[k] = best.rep.j_initial[k];
        }
        cal.fit.lines = ls.nlines;
        cal.fit.points = ls.npoints;
        cal.fit.groups = ls.ngroups;
        cal.fit.ortho_pairs = ls.northo;

        have_cov = eigcal_uncertainty(&best.model, &L, &o, &best.rep, cov, sd, work, n) == EIGCAL_OK;
        if (have_cov) {
            cal.has_std = 1;
            cal.std.u0 = sd[0];
            cal.std.v0 = sd[1];
            cal.std.f = sd[2];
            for (k = 0; k < best.model.degree; k++) cal.std.a[k] = sd[3 + k];
        } else {
            eigcal_calib_add_warning(&cal, "the normal matrix is singular: no standard deviations (the data do not determine every parameter)");
        }
        eigcal_model_limits(&best.model, &tmax, &rmax);
        if (eigcal_diagnose(&best.model, &L, &o, &best.rep, 0.0, 0.0, &dg, work, n) == EIGCAL_OK) {
            cal.has_coverage = 1;
            cal.coverage.theta_min_deg = dg.theta_min * 180.0 / PI;
            cal.coverage.theta_max_deg = dg.theta_max * 180.0 / PI;
            cal.coverage.valid_theta_max_deg = tmax * 180.0 / PI;
            cal.coverage.valid_r_max = rmax;
            if (dg.cond > 1e10)
                eigcal_calib_add_warning(&cal, "the fit is poorly conditioned (condition number %.1e): the weakest direction is mostly %s%s%s; add positions that put lines where they would change it (more of the image circle, longer lines)",
                                         dg.cond, param_name(dg.weak_param, nb, sizeof nb), dg.weak_second >= 0 ? " and " : "",
                                         dg.weak_second >= 0 ? param_name(dg.weak_second, nb2, sizeof nb2) : "");
            if (dg.n_short > 0)
                eigcal_calib_add_warning(&cal, "%d lines span less than 3 degrees of view: they carry little curvature; use longer stripes or a closer screen", dg.n_short);
            if (dg.n_near_axis > 0)
                eigcal_calib_add_warning(&cal, "%d lines pass within about 1 degree of the principal point: their image is straight for any lens, so they say nothing about distortion", dg.n_near_axis);
            if (!(o.use & EIGCAL_USE_ORTHO) || dg.n_ortho == 0)
                eigcal_calib_add_warning(&cal, "no orthogonality constraint was used: collinearity and parallelism alone admit spurious solutions (paper section 7.4); show stripes at angles 90 degrees apart and use --constraints cpo");
            if (dg.theta_max * 180.0 / PI < 80.0)
                eigcal_calib_add_warning(&cal, "no lines beyond %.0f degrees of incidence: r(theta) past that is extrapolated; add positions with the screen near the rim of the image circle", dg.theta_max * 180.0 / PI);
            if (best.model.degree > dg.max_degree_advised)
                eigcal_calib_add_warning(&cal, "degree %d is high for data reaching %.0f degrees: the extra terms are poorly determined; consider --degree %d",
                                         best.model.degree, dg.theta_max * 180.0 / PI, dg.max_degree_advised);
        }
        if (best.rep.stop != EIGCAL_STOP_CONVERGED)
            eigcal_calib_add_warning(&cal, "the last fit ended by '%s', not by convergence of every parameter", eigcal_stop_name(best.rep.stop));
        if (residuals(&best.model, &L, lr, pt, &np) == 0 && np > 0) {
            double s = 0.0, mx = 0.0, sa = 0.0;
            for (i = 0; i < np; i++) {
                s += pt[i] * pt[i];
                if (pt[i] > mx) mx = pt[i];
            }
            qsort(pt, (size_t)np, sizeof(double), cmp_double);
            cal.has_residuals = 1;
            cal.residuals.rms_px = sqrt(s / np);
            cal.residuals.median_px = pt[np / 2];
            cal.residuals.max_px = mx;
            sa = best.rep.j_final[0];
            cal.residuals.rms_rad = (o.use & EIGCAL_USE_PIXEL_WEIGHTS) ? cal.residuals.rms_px / best.model.f : sqrt(sa / np);
        }
        /* r(theta) every degree up to the end of the valid branch */
        cal.n_r_theta = 0;
        for (k = 0; k <= 180 && cal.n_r_theta < EIGCAL_CALIB_MAX_RTHETA; k++) {
            double t = k * PI / 180.0, r, rs = 0.0;
            if (t > tmax) break;
            if (eigcal_model_radius(&best.model, t, &r)) break;
            if (have_cov) eigcal_radius_std(&best.model, cov, t, &rs);
            cal.r_theta[cal.n_r_theta][0] = (double)k;
            cal.r_theta[cal.n_r_theta][1] = r;
            cal.r_theta[cal.n_r_theta][2] = rs;
            cal.n_r_theta++;
        }
        snprintf(cal.tool, sizeof cal.tool, "%s", VERSION_STRING);
        snprintf(cal.input, sizeof cal.input, "%s", input);

        if (!quiet) {
            fprintf(stderr, TOOL ": %s after %d iterations (degree %d)\n", eigcal_stop_name(best.rep.stop), best.rep.total_iterations, best.model.degree);
            for (k = 0; k < 3 + best.model.degree; k++) {
                double c[EIGCAL_MAX_PARAMS];
                eigcal_model_get_params(&best.model, c);
                fprintf(stderr, "  %-3s = %.6g", k < 3 ? pnames[k] : param_name(k, nb, sizeof nb), c[k]);
                if (have_cov) fprintf(stderr, "  +- %.2g", sd[k]);
                fprintf(stderr, "\n");
            }
            if (cal.has_residuals)
                fprintf(stderr, "  residual: rms %.3f px, median %.3f px, max %.3f px\n", cal.residuals.rms_px, cal.residuals.median_px, cal.residuals.max_px);
        }
        for (k = 0; k < cal.nwarnings; k++) fprintf(stderr, TOOL ": warning: %s\n", cal.warnings[k]);
        if (report_dir) {
            struct eigcal_report_input ri = eigcal_report_input_default();
            const char *wp[EIGCAL_CALIB_MAX_WARNINGS];
            int npos = 0, g;
            for (k = 0; k < cal.nwarnings; k++) wp[k] = cal.warnings[k];
            /* distinct position= attributes of the groups */
            for (g = 0; g < ls.ngroups; g++) {
                const char *q = strstr(ls.group_attrs[g], "position=");
                int pos, seen = 0, h;
                if (!q || sscanf(q + 9, "%d", &pos) != 1) continue;
                for (h = 0; h < g && !seen; h++) {
                    const char *q2 = strstr(ls.group_attrs[h], "position=");
                    int p2;
                    seen = q2 && sscanf(q2 + 9, "%d", &p2) == 1 && p2 == pos;
                }
                npos += !seen;
            }
            ri.model = best.model;
            ri.models = nladder ? ladder : NULL;
            ri.nmodels = nladder;
            ri.cov = have_cov ? cov : NULL;
            ri.lines = L;
            ri.line_rms_px = lr;
            ri.width = ls.width;
            ri.height = ls.height;
            if (cal.has_coverage) {
                ri.theta_min_deg = cal.coverage.theta_min_deg;
                ri.theta_max_deg = cal.coverage.theta_max_deg;
            }
            ri.npositions = npos;
            ri.iterations = best.rep.total_iterations;
            ri.stop = eigcal_stop_name(best.rep.stop);
            ri.constraints = cons;
            ri.input = input;
            for (k = 0; k < 3; k++) ri.j[k] = best.rep.j_final[k];
            if (cal.has_residuals) {
                ri.rms_px = cal.residuals.rms_px;
                ri.median_px = cal.residuals.median_px;
                ri.max_px = cal.residuals.max_px;
            }
            ri.warnings = wp;
            ri.nwarnings = cal.nwarnings;
            if (eigcal_report_write(report_dir, &ri, err, sizeof err) != 0) {
                fprintf(stderr, TOOL ": error: the report could not be written: %s\n", err);
                report_failed = 1;
            } else if (!quiet)
                fprintf(stderr, TOOL ": wrote the report to %s/\n", report_dir);
        }
        free(work);
        free(lr);
        free(pt);
    }
    if (eigcal_calib_write(output, &cal, err, sizeof err) != 0) {
        fprintf(stderr, TOOL ": error: %s\n", err);
        eigcal_lineset_free(&ls);
        return 1;
    }
    if (!quiet) fprintf(stderr, TOOL ": wrote %s\n", output);
    fit_free(&best);
    eigcal_lineset_free(&ls);
    return report_failed ? 1 : 0;
}
