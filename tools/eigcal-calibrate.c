/* eigcal-calibrate: a lines file or a session folder in, a calibration file out. The
 * policy (base, degree, rejection, uncertainty, warnings) is host/calib/pipeline.h. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "host/calib/pipeline.h"
#include "host/io/calib_io.h"
#include "host/util/cli.h"

#define TOOL "eigcal-calibrate"
#define VERSION_STRING "eigcal-calibrate 0.1.0"

static void usage(FILE *f)
{
    fprintf(f,
            "usage: " TOOL " INPUT -o CALIB.json [options]\n"
            "  INPUT is a lines file (eigcal-lines 1) or a session folder (session.txt + frames).\n"
            "options:\n"
            "  -o, --output FILE      calibration file to write (JSON; - for stdout); required\n"
            "  --degree K|auto        correction degree K (0..%d); auto picks it by an information\n"
            "                         criterion over K = 1..8 (default: auto)\n"
            "  --base NAME            base projection: stereographic, equidistant, equisolid,\n"
            "                         orthographic, perspective (default: the best fitting of the\n"
            "                         first three at K = 2)\n"
            "  --constraints SET      c, cp or cpo: collinearity, parallelism, orthogonality (default cpo)\n"
            "  --fov-guess DEG        nominal field of view for the starting guess (the\n"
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
            "  --allow-degenerate     write the calibration even when the data do not determine it\n"
            "                         (singular normal matrix, f or the section 7.4 stretch ran away,\n"
            "                         data at the end of the lens's branch); marked in fit and warnings\n"
            "  --robust-ortho M       treatment of orthogonal pairs that are not orthogonal (J3 above\n"
            "                         3 times its expected value): auto (default: a common skew when\n"
            "                         the pairs share one, else J3 down-weighted), skew, downweight,\n"
            "                         or plain (keep the fit; the skew is still named)\n"
            "  --no-robust-ortho      the same as --robust-ortho plain\n"
            "  --no-resample          skip the jackknife over positions (pairs for lines files\n"
            "                         without positions) that gives std_resampled; it costs one\n"
            "                         refit per position and is skipped above 100000 points\n"
            "  --report DIR           write plots (r(theta) per degree with its uncertainty band,\n"
            "                         coverage by theta and azimuth, residual per line) and a text\n"
            "                         report with advice into DIR\n"
            "  -q, --quiet            no progress output\n"
            "  -h, --help             this help\n"
            "      --version          print the version and exit\n"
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

static void message(void *user, int level, const char *text)
{
    const struct progress_state *ps = user;
    if (level == EIGCAL_PIPELINE_NOTICE)
        fprintf(stderr, TOOL ": warning: %s\n", text);
    else if (!ps->quiet)
        fprintf(stderr, TOOL ": %s\n", text);
}

/* The parameters with their deviations and the residual, as the tool has always printed. */
static void print_summary(const struct eigcal_pipeline_result *r)
{
    double c[EIGCAL_MAX_PARAMS];
    int k;
    fprintf(stderr, TOOL ": %s after %d iterations (degree %d)\n", eigcal_stop_name(r->fit.rep.stop),
            r->fit.rep.total_iterations, r->model.degree);
    eigcal_model_get_params(&r->model, c);
    for (k = 0; k < 3 + r->model.degree; k++) {
        char nb[16];
        if (k < 3) snprintf(nb, sizeof nb, "%s", k == 0 ? "u0" : k == 1 ? "v0" : "f");
        else snprintf(nb, sizeof nb, "a%d", k - 2);
        fprintf(stderr, "  %-3s = %.6g", nb, c[k]);
        {
            double a = r->has_cov ? r->std[k] : (double)NAN, b = r->has_resampled ? r->jk.std_resampled[k] : (double)NAN;
            double u = eigcal_diag_combine(a, b, NULL);
            if (isfinite(u)) fprintf(stderr, "  +- %.2g", u);
            else fprintf(stderr, "  +- unknown");
            if (r->has_resampled) {
                /* both estimates, the larger above */
                fprintf(stderr, "  (analytic ");
                if (isfinite(a)) fprintf(stderr, "%.2g", a);
                else fprintf(stderr, "unknown");
                fprintf(stderr, ", resampled ");
                if (isfinite(b)) fprintf(stderr, "%.2g)", b);
                else fprintf(stderr, "unknown)");
            }
        }
        fprintf(stderr, "\n");
    }
    if (r->has_diag && r->n_r_theta > 0)
        fprintf(stderr, "  r(theta): data cover %.1f to %.1f degrees; r is extrapolated outside (the band grows there)\n",
                r->diag.theta_min * 180.0 / 3.14159265358979323846, r->diag.theta_max * 180.0 / 3.14159265358979323846);
    if (r->has_residuals)
        fprintf(stderr, "  residual: rms %.3f px, median %.3f px, max %.3f px\n", r->rms_px, r->median_px, r->max_px);
}

enum { OPT_OUT, OPT_DEGREE, OPT_BASE, OPT_CONSTRAINTS, OPT_FOV_GUESS, OPT_CENTER,
       OPT_FIX_CENTER, OPT_MAX_ITER, OPT_PAPER_J1, OPT_WEIGHTING, OPT_NO_REJECT,
       OPT_ALLOW_DEGENERATE, OPT_ROBUST_ORTHO, OPT_NO_ROBUST_ORTHO, OPT_NO_RESAMPLE, OPT_REPORT };

static const struct eigcal_cli_option options[] = {
    {"-o", "--output", 1, OPT_OUT, "missing value for %s"},
    {"--degree", NULL, 1, OPT_DEGREE, "missing value for %s"},
    {"--base", NULL, 1, OPT_BASE, "missing value for %s"},
    {"--constraints", NULL, 1, OPT_CONSTRAINTS, "missing value for %s"},
    {"--fov-guess", NULL, 1, OPT_FOV_GUESS, "missing value for %s"},
    {"--center", NULL, 1, OPT_CENTER, NULL},
    {"--fix-center", NULL, 0, OPT_FIX_CENTER, NULL},
    {"--max-iter", NULL, 1, OPT_MAX_ITER, "missing value for %s"},
    {"--paper-j1", NULL, 0, OPT_PAPER_J1, NULL},
    {"--weighting", NULL, 1, OPT_WEIGHTING, "missing value for %s"},
    {"--no-reject", NULL, 0, OPT_NO_REJECT, NULL},
    {"--allow-degenerate", NULL, 0, OPT_ALLOW_DEGENERATE, NULL},
    {"--robust-ortho", NULL, 1, OPT_ROBUST_ORTHO, "missing value for %s"},
    {"--no-robust-ortho", NULL, 0, OPT_NO_ROBUST_ORTHO, NULL},
    {"--no-resample", NULL, 0, OPT_NO_RESAMPLE, NULL},
    {"--report", NULL, 1, OPT_REPORT, "missing value for %s"},
    {NULL, NULL, 0, 0, NULL}};

static const struct eigcal_cli_rename renamed[] = {
    {"--projection", "--base"}, {"--fov", "--fov-guess"}, {NULL, NULL}};

/* The index of v in the NULL-ended names, or -1. */
static int word(const char *v, const char *const *names)
{
    int i;
    for (i = 0; names[i] != NULL; i++)
        if (strcmp(v, names[i]) == 0) return i;
    return -1;
}

/* Where the options go. */
struct request {
    struct eigcal_pipeline_options *o;
    const char **output, **report_dir, *ortho_opt;
};

/* One option into the request (user). */
static int take(void *user, int k, const char *arg, const char *v)
{
    static const char *const ortho[] = {"auto", "plain", "skew", "downweight", NULL};
    static const int ortho_v[] = {EIGCAL_PIPELINE_ORTHO_AUTO, EIGCAL_PIPELINE_ORTHO_PLAIN,
                                  EIGCAL_PIPELINE_ORTHO_SKEW, EIGCAL_PIPELINE_ORTHO_DOWNWEIGHT};
    static const char *const weights[] = {"statistical", "variance", "initial", NULL};
    static const int weights_v[] = {EIGCAL_WEIGHT_STATISTICAL, EIGCAL_WEIGHT_VARIANCE, EIGCAL_WEIGHT_INITIAL};
    static const char *const sets[] = {"c", "cp", "cpo", NULL};
    struct request *q = user;
    int i;
    long l;
    switch (k) {
    case OPT_OUT: *q->output = v; break;
    case OPT_REPORT: *q->report_dir = v; break;
    case OPT_FIX_CENTER: q->o->fix_center = 1; break;
    case OPT_PAPER_J1: q->o->paper_j1 = 1; break;
    case OPT_NO_REJECT: q->o->reject = 0; break;
    case OPT_ALLOW_DEGENERATE: q->o->allow_degenerate = 1; break;
    case OPT_NO_RESAMPLE: q->o->resample = 0; break;
    case OPT_NO_ROBUST_ORTHO:
    case OPT_ROBUST_ORTHO:
        i = k == OPT_NO_ROBUST_ORTHO ? 1 : word(v, ortho);
        if (i < 0)
            return eigcal_cli_usage_error(TOOL, "--robust-ortho takes auto, skew, downweight or plain", v);
        q->o->robust_ortho = ortho_v[i];
        q->ortho_opt = arg;
        break;
    case OPT_DEGREE:
        if (!strcmp(v, "auto")) q->o->degree = -1;
        else if (eigcal_cli_parse_long(v, 0, EIGCAL_MAX_DEGREE, &l))
            return eigcal_cli_usage_error(TOOL, "--degree takes auto or 0..13", v);
        else q->o->degree = (int)l;
        break;
    case OPT_BASE:
        q->o->projection = eigcal_projection_from_name(v);
        if (q->o->projection < 0)
            return eigcal_cli_usage_error(TOOL, "unknown base projection (stereographic, "
                                          "equidistant, equisolid, orthographic, perspective)", v);
        break;
    case OPT_CONSTRAINTS:
        if (word(v, sets) < 0)
            return eigcal_cli_usage_error(TOOL, "--constraints takes c, cp or cpo", v);
        q->o->use = EIGCAL_USE_COLLINEAR | (strchr(v, 'p') ? EIGCAL_USE_PARALLEL : 0u) |
                 (strchr(v, 'o') ? EIGCAL_USE_ORTHO : 0u);
        break;
    case OPT_FOV_GUESS:
        if (eigcal_cli_parse_double(v, &q->o->fov_deg) || !(q->o->fov_deg > 10.0 && q->o->fov_deg < 360.0))
            return eigcal_cli_usage_error(TOOL, "--fov-guess takes degrees in 10..360", v);
        break;
    case OPT_CENTER:
        if (!v || sscanf(v, "%lf,%lf", &q->o->center[0], &q->o->center[1]) != 2 || !isfinite(q->o->center[0]) ||
            !isfinite(q->o->center[1]))
            return eigcal_cli_usage_error(TOOL, "--center takes X,Y in pixels", v);
        q->o->have_center = 1;
        break;
    case OPT_MAX_ITER:
        if (eigcal_cli_parse_long(v, 1, 100000, &l))
            return eigcal_cli_usage_error(TOOL, "--max-iter takes 1..100000", v);
        q->o->max_iter = (int)l;
        break;
    case OPT_WEIGHTING:
        if ((i = word(v, weights)) < 0)
            return eigcal_cli_usage_error(TOOL, "--weighting takes statistical, variance or initial", v);
        q->o->weighting = weights_v[i];
        break;
    }
    return 0;
}

/* Parse argv into o, input, output and report_dir. Returns -1 to go on, or an exit status. */
static int parse(int argc, char **argv, struct eigcal_pipeline_options *o, const char **input,
                 const char **output, const char **report_dir, int *quiet)
{
    struct request q = {o, output, report_dir, NULL};
    struct eigcal_cli cli;
    int rc;
    eigcal_cli_init(&cli, TOOL, argc, argv, options, usage);
    cli.renamed = renamed;
    eigcal_cli_operands(&cli, input, 1, "more than one input given",
                        "no input given (a lines file or a session folder)");
    if ((rc = eigcal_cli_parse(&cli, take, &q)) >= 0)
        return rc;
    *quiet = cli.quiet;
    if (!*output) return eigcal_cli_usage_error(TOOL, "no output given: add -o CALIB.json", NULL);
    if (q.ortho_opt && !(o->use & EIGCAL_USE_ORTHO))
        return eigcal_cli_mode_error(TOOL, q.ortho_opt, "--constraints c or cp (no orthogonal pairs are fitted)");
    return -1;
}

int main(int argc, char **argv)
{
    const char *input = NULL, *output = NULL, *report_dir = NULL;
    struct eigcal_pipeline_options o = eigcal_pipeline_options_default();
    struct eigcal_pipeline_result r;
    struct progress_state ps = {0};
    struct eigcal_lineset ls;
    static struct eigcal_calib cal;
    char err[4400];
    int rc, k;

    if ((rc = parse(argc, argv, &o, &input, &output, &report_dir, &ps.quiet)) >= 0) return rc;
    if (eigcal_pipeline_check_outputs(output, report_dir, err, sizeof err) != 0) {
        fprintf(stderr, TOOL ": error: %s\n", err);
        return 1;
    }
    o.progress = progress;
    o.message = message;
    o.user = &ps;

    if (eigcal_pipeline_load(input, &o, &ls, err, sizeof err) != 0) {
        fprintf(stderr, TOOL ": error: %s\n", err);
        eigcal_lineset_free(&ls);
        return 1;
    }
    if (eigcal_pipeline_run(&ls, &o, &r) != 0) {
        fprintf(stderr, TOOL ": error: %s\n", r.error);
        eigcal_pipeline_result_free(&r);
        eigcal_lineset_free(&ls);
        return 1;
    }
    eigcal_lineset_free(&ls);
    eigcal_pipeline_calib(&r, &o, &cal);
    snprintf(cal.tool, sizeof cal.tool, "%s", VERSION_STRING);
    snprintf(cal.input, sizeof cal.input, "%s", input);

    if (!ps.quiet) print_summary(&r);
    for (k = 0; k < cal.nwarnings; k++) fprintf(stderr, TOOL ": warning: %s\n", cal.warnings[k]);
    rc = eigcal_pipeline_write(output, &cal, report_dir, &r, &o, input, err, sizeof err);
    eigcal_pipeline_result_free(&r);
    if (rc != 0) {
        fprintf(stderr, TOOL ": error: %s\n", err);
        return 1;
    }
    if (!ps.quiet && report_dir) fprintf(stderr, TOOL ": wrote the report to %s/\n", report_dir);
    if (!ps.quiet) fprintf(stderr, TOOL ": wrote %s\n", output);
    return 0;
}
