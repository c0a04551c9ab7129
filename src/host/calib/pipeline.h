/*
 * host/calib/pipeline.h: the calibration policy of eigcal-calibrate as a library call: from
 * a lines set to a calibrated lens with its uncertainty, diagnostics and warnings.
 *
 *   struct eigcal_pipeline_options o = eigcal_pipeline_options_default();
 *   struct eigcal_pipeline_result r;
 *   struct eigcal_lineset ls;
 *   char err[4400];
 *   o.use = EIGCAL_USE_ALL;                      (the default: cpo)
 *   if (eigcal_pipeline_load("session1", &o, &ls, err, sizeof err) != 0 ||   (or a lines file)
 *       eigcal_pipeline_run(&ls, &o, &r) != 0) {
 *       fprintf(stderr, "eigcal-calibrate: error: %s\n", err or r.error);
 *       ...
 *   }
 *   r.model, r.std, r.r_theta, r.warnings[i].text ...
 *   eigcal_pipeline_calib(&r, &o, &cal);        (the calibration file's sections)
 *   eigcal_pipeline_result_free(&r);
 *   eigcal_lineset_free(&ls);
 *
 * What eigcal_pipeline_run does, in order:
 * 1. Base projection (o.projection < 0): K = 2 fits (at most 100 iterations, no progress)
 *    on the stereographic, equidistant and equisolid bases from their own starting guesses;
 *    the smallest sum of squared pixel residuals wins, a tie within 2% goes to the earlier
 *    (the paper's) base.
 * 2. Start: eigcal_guess at o.fov_deg (or 190 degrees) and o.center, then, without a field
 *    of view, the f search of eigcal_guess_scan.
 * 3. Degree (o.degree < 0): K = 1, 2, ... up to 8, each started from the last; stop when two
 *    more degrees lowered the pixel residual J by less than 2 log(N) s^2; keep the K with
 *    the smallest J / sigma^2 + (K + 3) log N (a Bayesian information criterion, sigma^2
 *    from the smallest J). o.degree >= 0: the degree ladder 0..K of eigcal_calibrate.
 * 4. Refusals (below): a fit that never left its start, or one the data do not determine.
 * 5. Rejection (o.reject): lines whose RMS residual exceeds max(4 x the median line, 0.5 px)
 *    are dropped and the fit repeated from the result (kept only when it succeeds).
 * 6. Uncertainty (eigcal_uncertainty on the final fit's weighted lines), diagnostics
 *    (eigcal_diagnose), residuals (host/calib/residuals.h), r(theta) every degree to the
 *    end of the valid branch, and the warnings.
 *
 * Errors: functions return 0, or -1 with a message (one sentence saying what is missing and
 * what to do; no "error:" prefix) and, for eigcal_pipeline_run, r->failure set to an
 * enum eigcal_pipeline_failure.
 */
#ifndef EIGCAL_HOST_PIPELINE_H
#define EIGCAL_HOST_PIPELINE_H

#include <stddef.h>
#include "eigcal/lm.h"
#include "eigcal/model.h"
#include "host/io/calib_io.h"
#include "host/io/lines_io.h"

/* Levels of eigcal_pipeline_options.message. */
enum eigcal_pipeline_level {
    EIGCAL_PIPELINE_INFO = 0,   /* a stage ("base projection stereographic ...") */
    EIGCAL_PIPELINE_NOTICE = 1  /* something the user must see (an extraction warning) */
};

struct eigcal_pipeline_options {
    int degree;          /* K in 0..EIGCAL_MAX_DEGREE, or -1: chosen (step 3); default -1 */
    int projection;      /* enum eigcal_projection, or -1: chosen (step 1); default -1 */
    unsigned use;        /* EIGCAL_USE_COLLINEAR | _PARALLEL | _ORTHO; default all three */
    double fov_deg;      /* nominal field of view for the start, degrees; 0: searched */
    int have_center;     /* 1: start the principal point at center[] (default: the image centre) */
    double center[2];
    int fix_center;      /* 1: keep the principal point at its start */
    int max_iter;        /* LM iterations per fit; default 200 */
    int paper_j1;        /* 1: the paper's unweighted J1 (eq. 15) */
    int weighting;       /* enum eigcal_weighting; default EIGCAL_WEIGHT_STATISTICAL */
    int reject;          /* 1 (default): step 5 */
    /* Per LM iteration (may be NULL), and stage messages (may be NULL), with user. */
    void (*progress)(void *user, const struct eigcal_lm_iter *it);
    void (*message)(void *user, int level, const char *text);
    void *user;
};
struct eigcal_pipeline_options eigcal_pipeline_options_default(void);

/* Why eigcal_pipeline_run failed (r->failure). */
enum eigcal_pipeline_failure {
    EIGCAL_PIPELINE_OK = 0,
    EIGCAL_PIPELINE_EINVAL,   /* options or lines out of range (fewer than 3 lines, ...) */
    EIGCAL_PIPELINE_ENOMEM,
    EIGCAL_PIPELINE_ESTART,   /* no starting guess */
    EIGCAL_PIPELINE_EFIT,     /* the fit failed (no convergence, points off the model) */
    EIGCAL_PIPELINE_ESTALLED  /* the fit never left its start */
};

/* What a warning is about (r->warnings[i].code); the text says it to a user. */
enum eigcal_pipeline_warning_code {
    EIGCAL_PIPELINE_W_REJECTED = 1,   /* a line was rejected (one per line, at most 10) */
    EIGCAL_PIPELINE_W_REJECTED_MORE,  /* "... and N more lines rejected" */
    EIGCAL_PIPELINE_W_REFIT_FAILED,   /* the refit without rejected lines failed */
    EIGCAL_PIPELINE_W_SINGULAR,       /* no covariance: the normal matrix is singular */
    EIGCAL_PIPELINE_W_CONDITION,      /* poorly conditioned (condition number > 1e10) */
    EIGCAL_PIPELINE_W_SHORT_LINES,    /* lines spanning less than 3 degrees */
    EIGCAL_PIPELINE_W_NEAR_AXIS,      /* lines through the principal point */
    EIGCAL_PIPELINE_W_NO_ORTHO,       /* no orthogonality: spurious solutions possible */
    EIGCAL_PIPELINE_W_COVERAGE,       /* no lines beyond 80 degrees */
    EIGCAL_PIPELINE_W_DEGREE,         /* degree above what the coverage supports */
    EIGCAL_PIPELINE_W_NOT_CONVERGED   /* the last fit stopped other than by convergence */
};

struct eigcal_pipeline_warning {
    int code;                               /* enum eigcal_pipeline_warning_code */
    char text[EIGCAL_CALIB_WARNING_LEN];
};

/* One fit: the model, its LM report and (statistical weighting) the weights of its last
 * round, which its uncertainty and diagnostics must be computed with. */
struct eigcal_pipeline_fit {
    struct eigcal_model model;
    struct eigcal_lm_report rep;
    int rc;                          /* eigcal_calibrate's status */
    double *line_weight;             /* nlines, owned, or NULL (unweighted lines) */
    double *ortho_weight;            /* northo, owned, or NULL */
};

#define EIGCAL_PIPELINE_MAX_RTHETA 181 /* r(theta) rows: 0..180 degrees */

struct eigcal_pipeline_result {
    int failure;                     /* enum eigcal_pipeline_failure */
    char error[512];                 /* the message when failure != 0 */

    /* ---- the fit ---- */
    struct eigcal_pipeline_fit fit;  /* the final fit (after rejection and refit) */
    struct eigcal_model model;       /* = fit.model */
    struct eigcal_model start;       /* the starting model of the ladder */
    int projection;                  /* the base used (chosen or given) */
    int degree_chosen;               /* 1: step 3 chose the degree */
    double base_residual[3];         /* step 1: px^2 of stereographic, equidistant, equisolid
                                        (HUGE_VAL: failed; NaN: not run) */
    double degree_residual[EIGCAL_MAX_DEGREE + 1]; /* step 3: px^2 by K (NaN: not run) */
    struct eigcal_model ladder[EIGCAL_MAX_DEGREE + 1]; /* step 3's successful fits, K order */
    int nladder;
    struct eigcal_lineset lines;     /* the lines of the final fit (owned: the input minus
                                        the rejected lines) */
    int rejected_lines;              /* lines dropped by step 5 (0 when its refit failed) */

    /* ---- uncertainty ---- */
    int has_cov;                     /* 0: the normal matrix is singular, cov and std NaN */
    double cov[EIGCAL_MAX_PARAMS * EIGCAL_MAX_PARAMS]; /* P x P, P = model.degree + 3 */
    double std[EIGCAL_MAX_PARAMS];

    /* ---- diagnostics ---- */
    int has_diag;
    struct eigcal_diag diag;
    double valid_theta_max, valid_r_max; /* end of the monotone branch (rad, px) */

    /* ---- residuals (px) of the final fit ---- */
    int has_residuals;
    double *line_rms;                /* lines.nlines, owned */
    double rms_px, median_px, max_px, rms_rad;

    /* ---- r(theta): rows of theta (deg), r (px), std of r (px; NaN: unknown) ---- */
    int n_r_theta;
    double r_theta[EIGCAL_PIPELINE_MAX_RTHETA][3];

    /* ---- warnings, in the order the tool prints them ---- */
    int nwarnings;
    struct eigcal_pipeline_warning warnings[EIGCAL_CALIB_MAX_WARNINGS];
};

/* The lines of input: a session folder (edge extraction with default options; the
 * extraction's warning goes to o->message as EIGCAL_PIPELINE_NOTICE) or a lines file, groups
 * with fewer than 2 lines pruned, at least 3 lines. ls is initialised here (free it with
 * eigcal_lineset_free, also after a failure). Returns 0 or -1 with err filled. */
int eigcal_pipeline_load(const char *input, const struct eigcal_pipeline_options *o,
                         struct eigcal_lineset *ls, char *err, size_t errlen);

/* Steps 1-6 on ls (not changed). r is initialised here; free it with
 * eigcal_pipeline_result_free, also after a failure. Returns 0, or -1 with r->failure and
 * r->error set. */
int eigcal_pipeline_run(const struct eigcal_lineset *ls, const struct eigcal_pipeline_options *o,
                        struct eigcal_pipeline_result *r);

void eigcal_pipeline_result_free(struct eigcal_pipeline_result *r);

/* The lines of fit f's data with its statistical weights (a view of ls and f; valid while
 * both are). */
struct eigcal_lines eigcal_pipeline_fit_lines(const struct eigcal_lineset *ls,
                                              const struct eigcal_pipeline_fit *f);

/* The covariance (P x P) and std (P, may be NULL) of fit f on ls, with the LM options the
 * pipeline used for o (eigcal_uncertainty on eigcal_pipeline_fit_lines). Returns an
 * EIGCAL_ status (EIGCAL_ESINGULAR: the data do not determine every parameter). */
int eigcal_pipeline_uncertainty(const struct eigcal_lineset *ls, const struct eigcal_pipeline_fit *f,
                                const struct eigcal_pipeline_options *o, double *cov, double *std);

/* The LM options the pipeline runs with for o. */
struct eigcal_lm_options eigcal_pipeline_lm_options(const struct eigcal_pipeline_options *o);

/* "c", "cp", "cpo", ... for a constraint mask (static strings). */
const char *eigcal_pipeline_constraints_name(unsigned use);

/* Fill the calibration file's image, model, fit, std, coverage, residuals, r_theta and
 * warnings sections from r (c is initialised here; tool and input are left empty). */
void eigcal_pipeline_calib(const struct eigcal_pipeline_result *r,
                           const struct eigcal_pipeline_options *o, struct eigcal_calib *c);

/* Write the report (host/calib/report.h) of r into dir; input names the data in its title
 * (may be NULL). Returns 0 or -1 with err filled. */
int eigcal_pipeline_report(const char *dir, const struct eigcal_pipeline_result *r,
                           const struct eigcal_pipeline_options *o, const char *input, char *err,
                           size_t errlen);

#endif
