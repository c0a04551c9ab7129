/*
 * host/calib/pipeline.h: the calibration policy of eigcal-calibrate as a library call: from
 * a lines set to a calibrated lens with its uncertainty, diagnostics and warnings.
 *
 *   struct eigcal_pipeline_options o = eigcal_pipeline_options_default();
 *   struct eigcal_pipeline_result r;
 *   struct eigcal_lineset ls;
 *   static struct eigcal_calib cal;
 *   char err[4400];
 *   o.degree = -1;                               (the defaults: automatic base and degree, cpo)
 *   if (eigcal_pipeline_check_outputs("c.json", NULL, err, sizeof err) != 0 ||
 *       eigcal_pipeline_load("session1", &o, &ls, err, sizeof err) != 0) ...   (or a lines file)
 *   if (eigcal_pipeline_run(&ls, &o, &r) != 0)
 *       fprintf(stderr, "eigcal-calibrate: error: %s\n", r.error);    (r.failure says why)
 *   else {
 *       r.model, r.std, r.r_theta, r.warnings[i].code / .text ...
 *       eigcal_pipeline_calib(&r, &o, &cal);    (the calibration file's sections)
 *       eigcal_pipeline_write("c.json", &cal, NULL, &r, &o, "session1", err, sizeof err);
 *   }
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
 * 6a. Consistency of each cost with its chi-square expectation (eigcal_diag_consistency)
 *    at this plain fit; a ratio above EIGCAL_DIAG_RATIO_WARN is named. When J3's is (and the
 *    pair angles are off by more than EIGCAL_PIPELINE_ORTHO_MIN_DEG RMS), the
 *    pairs are refitted by o.robust_ortho (eigcal_diag_robust_ortho: a common skew, or J3
 *    down-weighted), which replaces the model, and the skew is named.
 * 6. Uncertainty (eigcal_uncertainty on the final fit's weighted lines, at the final model),
 *    diagnostics (eigcal_diagnose), residuals (host/calib/residuals.h), r(theta) every
 *    degree to the end of the valid branch, and the warnings.
 * 6b. Bow of the lines per position (eigcal_diag_bow), named above EIGCAL_DIAG_BOW_Z and
 *    EIGCAL_PIPELINE_BOW_MIN_PX.
 * 6c. Resampled uncertainty (o.resample): a jackknife over positions (pairs or groups for a
 *    lines file without positions), each replicate refitted from the final model at its
 *    degree with the same weighting and the same treatment of the pairs as the full fit;
 *    skipped above o.resample_max_points points. r(theta)'s band is the larger std, grown
 *    past the covered theta (eigcal_diag_band).
 * 7. Refusals of a fit the data do not determine (enum eigcal_pipeline_degeneracy below);
 *    allow_degenerate keeps it, marked. Before step 1, a line with no extent is refused.
 *
 * Errors: functions return 0, or a negative errno (-EINVAL for data or options that give no
 * calibration, -ENOMEM, a system call's -errno for files) with a message (one sentence
 * saying what is missing and what to do; no "error:" prefix) and, for eigcal_pipeline_run,
 * r->failure set to an enum eigcal_pipeline_failure.
 */
#ifndef EIGCAL_HOST_PIPELINE_H
#define EIGCAL_HOST_PIPELINE_H

#include <stddef.h>
#include "eigcal/lm.h"
#include "eigcal/model.h"
#include "host/calib/diagnose.h"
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
    int allow_degenerate; /* 1: a fit the data do not determine (step 7) is kept, with
                             r->degenerate set and a warning, instead of failing */
    int robust_ortho;    /* enum eigcal_pipeline_ortho (step 6a); default AUTO */
    int resample;        /* 1 (default): step 6c, the jackknife */
    long resample_max_points; /* more points than this, or more units x lines than
                                 EIGCAL_PIPELINE_RESAMPLE_MAX_UNIT_LINES: step 6c is
                                 skipped, with a note in the warnings; default
                                 EIGCAL_PIPELINE_RESAMPLE_MAX_POINTS, <= 0: no limit */
    /* Per LM iteration (may be NULL), and stage messages (may be NULL), with user. */
    void (*progress)(void *user, const struct eigcal_lm_iter *it);
    void (*message)(void *user, int level, const char *text);
    void *user;
};
struct eigcal_pipeline_options eigcal_pipeline_options_default(void);

/* Step 6a, the treatment of the orthogonal pairs after the final fit (host/calib/diagnose.h):
 * AUTO refits by eigcal_diag_robust_ortho (a common skew, or J3 down-weighted) only when J3
 * is inconsistent (ratio above EIGCAL_DIAG_RATIO_WARN); SKEW and DOWNWEIGHT force that
 * method; PLAIN keeps the fit as it is (the skew is still measured and named). */
enum eigcal_pipeline_ortho {
    EIGCAL_PIPELINE_ORTHO_AUTO = 0,
    EIGCAL_PIPELINE_ORTHO_PLAIN = 1,
    EIGCAL_PIPELINE_ORTHO_SKEW = 2,
    EIGCAL_PIPELINE_ORTHO_DOWNWEIGHT = 3
};
#define EIGCAL_PIPELINE_RESAMPLE_MAX_POINTS 100000L
/* The jackknife is also skipped (when resample_max_points > 0) when units x lines exceeds
 * this: its cost is one refit of about all the lines per unit, and a refit grows faster
 * than the lines (fisheye1: 15 x 210 lines, 0.6 s; 75 positions x 1050 lines took 50 s). */
#define EIGCAL_PIPELINE_RESAMPLE_MAX_UNIT_LINES 20000.0

/* Practical floors under the statistical tests of step 6. The tests compare with the point
 * noise estimated from J1, which on clean rendered or well-extracted data is a few
 * hundredths of a pixel, so that defects far too small to matter are significant (the demo
 * session: J3 3.6 times its expectation with no common skew, a 0.02 px bow, a resampled
 * std of 0.04 px against 0.02). A defect is named (and step 6a refits) only when it is also
 * large enough to matter:
 * - the pairs: the RMS deviation of the pair angles from 90 degrees at the plain fit above
 *   EIGCAL_PIPELINE_ORTHO_MIN_DEG (fisheye1: 0.19; the demo: 0.005);
 * - a bow: max(|mean bow|, RMS bow) of the position above EIGCAL_PIPELINE_BOW_MIN_PX
 *   (fisheye1: 0.1 to 0.44 px at the six positions with z > 5; the demo: 0.02);
 * - a disagreement: the two std differ by more than EIGCAL_PIPELINE_DISAGREE_MIN_PX (u0, v0,
 *   f and r(theta) over the covered theta), a fifth of the 0.25 px that eigcal's tables are
 *   held to by default. */
#define EIGCAL_PIPELINE_ORTHO_MIN_DEG 0.02
#define EIGCAL_PIPELINE_BOW_MIN_PX 0.1
#define EIGCAL_PIPELINE_DISAGREE_MIN_PX 0.05

/* Why eigcal_pipeline_run failed (r->failure). */
enum eigcal_pipeline_failure {
    EIGCAL_PIPELINE_OK = 0,
    EIGCAL_PIPELINE_EINVAL,   /* options or lines out of range (fewer than 3 lines, ...) */
    EIGCAL_PIPELINE_ENOMEM,
    EIGCAL_PIPELINE_ESTART,   /* no starting guess */
    EIGCAL_PIPELINE_EFIT,     /* the fit failed (no convergence, points off the model) */
    EIGCAL_PIPELINE_ESTALLED, /* the fit never left its start */
    EIGCAL_PIPELINE_ENOEXTENT, /* a line's points span less than EIGCAL_PIPELINE_MIN_EXTENT */
    EIGCAL_PIPELINE_EDEGENERATE /* step 7: r->degeneracy says why */
};

/* Step 7, the refusals (bits of r->degeneracy), checked on the final fit:
 * - SINGULAR: the normal matrix is singular, or numerically rank-deficient: the condition
 *   number of its correlation form (diagonal scaled to 1) is above
 *   EIGCAL_PIPELINE_MAX_COND. Its inverse, the covariance, then has fewer than about 4
 *   correct digits (relative error cond x 2.2e-16 > 2e-4) in the weakest direction, and
 *   that direction is determined 10^6 times worse than the best one: the data leave a
 *   combination of parameters free.
 * - RUNAWAY: f left [start f / 4, 4 x start f], the range the starting search covers.
 * - STRETCH: the paper's section 7.4 family tan(theta') = k tan(theta) (a stretch of the
 *   scene along the axis, which keeps lines straight and parallel lines parallel) is not
 *   fixed by the data: with d the parameter step that best reproduces the change of
 *   r(theta) for k = 1 + dk over the covered theta range (least squares of
 *   dr/dc d = r'(theta) sin(theta) cos(theta)), the standard deviation of k with every
 *   other direction held, 1 / sqrt(d^T cov^-1 d), exceeds EIGCAL_PIPELINE_MAX_STRETCH_STD.
 *   Measured: 2e-5 for cpo fits (rendered and real), 3e-4 to 1e-3 for c and cp fits near
 *   the truth, 2.5e-3 to 9e-3 for the drifted c and cp fits of docs/spurious-solutions.md
 *   (f 336 and 117 for 150) and the 0.3 px example at K = 8 (f 1600). A statistical test:
 *   a drifted minimum that the data curve sharply would pass it (f has its own test).
 * - BRANCH: the data reach within 1 degree of the end of the model's monotone branch (or
 *   beyond it), where r(theta) saturates: the fit bent the lens to its limit instead of
 *   mapping the data. */
enum eigcal_pipeline_degeneracy {
    EIGCAL_PIPELINE_D_SINGULAR = 1,
    EIGCAL_PIPELINE_D_RUNAWAY = 2,
    EIGCAL_PIPELINE_D_STRETCH = 4,
    EIGCAL_PIPELINE_D_BRANCH = 8
};
#define EIGCAL_PIPELINE_MAX_COND 1e12
#define EIGCAL_PIPELINE_MAX_STRETCH_STD 0.002
#define EIGCAL_PIPELINE_MIN_EXTENT 0.1 /* px: a line's bounding-box diagonal */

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
    EIGCAL_PIPELINE_W_NOT_CONVERGED,  /* the last fit stopped other than by convergence */
    EIGCAL_PIPELINE_W_DEGENERATE,     /* step 7 would refuse: kept by allow_degenerate */
    EIGCAL_PIPELINE_W_INCONSISTENT,   /* a cost well above its expectation (not J3's skew) */
    EIGCAL_PIPELINE_W_SKEW,           /* the orthogonal pairs share a skew */
    EIGCAL_PIPELINE_W_BOW,            /* the lines of a position bow */
    EIGCAL_PIPELINE_W_DISAGREE,       /* analytic and resampled std differ by more than 2x */
    EIGCAL_PIPELINE_W_RESAMPLE        /* the jackknife was skipped or failed */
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
    int rejected_lines;              /* lines dropped by step 5 (0 when its refit failed, -1
                                        when step 5 is off) */

    /* ---- uncertainty ---- */
    int has_cov;                     /* 0: the normal matrix is singular, cov and std NaN */
    double cov[EIGCAL_MAX_PARAMS * EIGCAL_MAX_PARAMS]; /* P x P, P = model.degree + 3 */
    double std[EIGCAL_MAX_PARAMS];

    /* ---- diagnostics ---- */
    int has_diag;
    int diag_rc;                     /* eigcal_diagnose's status */
    struct eigcal_diag diag;
    double valid_theta_max, valid_r_max; /* end of the monotone branch (rad, px) */

    /* ---- residuals (px) of the final fit ---- */
    int has_residuals;
    double *line_rms;                /* lines.nlines, owned */
    double rms_px, median_px, max_px, rms_rad;

    /* ---- step 6a/6b: consistency, orthogonality, bow ---- */
    int has_consistency;             /* eigcal_diag_consistency ran at the plain fit */
    struct eigcal_consistency consistency; /* at the plain fit (the one that names a defect) */
    struct eigcal_model plain_model; /* the fit before step 6a */
    int ortho_method;                /* enum eigcal_ortho_method applied */
    double skew_deg, skew_se_deg;    /* skew of the pairs at the final model (NaN: none) */
    double ratio3_skew;              /* (a)'s residual ratio, or 0 */
    double ortho_rms_deg;            /* RMS pair angle - 90 at the plain fit (NaN: not computed) */
    int has_bow;
    struct eigcal_bow bow;           /* owned */

    /* ---- step 6c: the jackknife ---- */
    int has_resampled;               /* 1: jk holds a result */
    int resample_skipped;            /* 1: not run (off, too many points, or failed) */
    struct eigcal_jackknife jk;
    int any_disagree;                /* a parameter or r(theta) in the covered range differs
                                        by more than EIGCAL_DIAG_DISAGREE */

    /* ---- r(theta): rows of theta (deg), r (px), std of r (px; NaN: unknown), resampled
     * std of r (px; NaN: unknown), extrapolated (1: theta outside the covered range) ---- */
    int n_r_theta;
    double r_theta[EIGCAL_PIPELINE_MAX_RTHETA][5];
    double r_band[EIGCAL_PIPELINE_MAX_RTHETA]; /* the std the text and plots use: the larger
                                        of the two, grown past the covered theta
                                        (eigcal_diag_band; NaN: both unknown) */

    /* ---- step 7 ---- */
    unsigned degeneracy;             /* enum eigcal_pipeline_degeneracy bits (0: none) */
    int degenerate;                  /* 1: degeneracy != 0 and kept (allow_degenerate) */
    char degenerate_reason[512];     /* the first reason, one sentence */
    double stretch_std;              /* the standard deviation of k (NaN: not computed) */

    /* ---- warnings, in the order the tool prints them ---- */
    int nwarnings;
    struct eigcal_pipeline_warning warnings[EIGCAL_CALIB_MAX_WARNINGS];
};

/* The lines of input: a session folder (edge extraction with default options; the
 * extraction's warning goes to o->message as EIGCAL_PIPELINE_NOTICE) or a lines file, groups
 * with fewer than 2 lines pruned, at least 3 lines. ls is initialised here (free it with
 * eigcal_lineset_free, also after a failure). Returns 0 or a negative errno with err filled:
 * stat's or the reader's (-ENOENT, ...), -EINVAL (bad file, fewer than 3 lines), -ENOMEM. */
int eigcal_pipeline_load(const char *input, const struct eigcal_pipeline_options *o,
                         struct eigcal_lineset *ls, char *err, size_t errlen);

/* Steps 1-6 on ls (not changed). r is initialised here; free it with
 * eigcal_pipeline_result_free, also after a failure. Returns 0, or -ENOMEM
 * (EIGCAL_PIPELINE_ENOMEM) or -EINVAL (every other failure) with r->failure and r->error
 * set. */
int eigcal_pipeline_run(const struct eigcal_lineset *ls, const struct eigcal_pipeline_options *o,
                        struct eigcal_pipeline_result *r);

void eigcal_pipeline_result_free(struct eigcal_pipeline_result *r);

/* One fit as the pipeline runs it (eigcal_calibrate with the LM options for o, from start
 * to `degree`, keeping the statistical weights of its last round): for refits on subsets
 * of the lines (resampling), started from r->model at r->model.degree. out is initialised
 * here; free it with eigcal_pipeline_fit_free. Returns 0 or the negative errno of
 * eigcal_calibrate's status (host/util/errors.h: -ETIME did not converge, the model usable;
 * -ENOMEM; ...); out->rc keeps the core status itself. */
int eigcal_pipeline_refit(const struct eigcal_lineset *ls, const struct eigcal_model *start, int degree,
                          const struct eigcal_pipeline_options *o, struct eigcal_pipeline_fit *out);
void eigcal_pipeline_fit_free(struct eigcal_pipeline_fit *f);

/* The lines of fit f's data with its statistical weights (a view of ls and f; valid while
 * both are). */
struct eigcal_lines eigcal_pipeline_fit_lines(const struct eigcal_lineset *ls,
                                              const struct eigcal_pipeline_fit *f);

/* The covariance (P x P) and std (P, may be NULL) of fit f on ls, with the LM options the
 * pipeline used for o (eigcal_uncertainty on eigcal_pipeline_fit_lines). Returns 0 or a
 * negative errno (-ERANGE: the data do not determine every parameter; -ENOMEM). */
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
 * (may be NULL). Returns 0 or the negative errno of eigcal_report_write with err filled. */
int eigcal_pipeline_report(const char *dir, const struct eigcal_pipeline_result *r,
                           const struct eigcal_pipeline_options *o, const char *input, char *err,
                           size_t errlen);

/* Check, before any work, that the calibration can be written to output (not a folder, its
 * folder exists and is writable) and the report into report_dir (a folder or a new name in
 * a writable folder, not output); either may be NULL. Returns 0 or a negative errno with err
 * filled: stat's or access's (-ENOENT, -EACCES), -EISDIR (output names a folder), -ENOTDIR
 * (a folder that is a file), -EINVAL (a special file, output and report_dir the same). */
int eigcal_pipeline_check_outputs(const char *output, const char *report_dir, char *err, size_t errlen);

/* Write c to output and (report_dir not NULL) the report of r into report_dir, all or
 * nothing: the calibration goes to a temporary name, the report is written, and only then
 * is the calibration renamed into place; on any failure the temporary file, the report
 * files this call created and a report folder it created are removed. Returns 0 or a
 * negative errno with err filled (the write's, the report's: "the report could not be
 * written: ..."). */
int eigcal_pipeline_write(const char *output, const struct eigcal_calib *c, const char *report_dir,
                          const struct eigcal_pipeline_result *r, const struct eigcal_pipeline_options *o,
                          const char *input, char *err, size_t errlen);

#endif
