/*
 * host/calib/diagnose.h: checks of a finished calibration against its own data, for the
 * errors that the analytic covariance (pixel noise only, eigcal_uncertainty) cannot see.
 *
 * 1. Resampled uncertainty. A delete-one jackknife over screen positions (the group key
 *    `position`), or over orthogonal pairs / line groups for lines files without
 *    positions: each replicate leaves one unit out and refits through the caller's fit
 *    function, so an error that differs from position to position (a board that moved, a
 *    local blur, a skewed print) shows in the spread. Jackknife variance
 *        var = (n - 1) / n * sum_i (x_i - mean)^2
 *    over the n replicates. eigcal_diag_band combines it with the analytic std (the larger
 *    is used; a ratio above 2 either way is flagged) and makes the band grow beyond the
 *    theta range the data covered.
 * 2. Consistency. Each cost against its expectation under the estimated point noise: with
 *    the statistical weights (eigcal_cost_stat_weights) J1 / sigma^2, J2 and J3 are sums of
 *    unit-variance residuals, chi-square with
 *        dof1 = sum over lines (points - 2)        (a plane through the centre: 2 unknowns)
 *        dof2 = sum over groups (lines - 2)        (a common direction: 2 unknowns)
 *        dof3 = number of pairs with two directions
 *    less the share of the P model parameters that each term absorbs (its leverage
 *    tr(H^-1 H_i), H_i the Gauss-Newton Hessian of term i, H their sum; the leverages add up
 *    to P). The ratio cost / expected is about 1 for a constraint the scene satisfies; J1's
 *    ratio is 1 by construction when sigma is estimated from J1.
 * 3. Skew. The mean signed deviation from 90 degrees of the paired group directions, each
 *    oriented along the point order of its lines (so a board printed with a skew gives the
 *    same sign in every image), inverse-variance weighted.
 * 4. Bow. A quadratic in the arc parameter fitted to each line's signed pixel residuals from
 *    its plane; its curvature term (the sagitta, px) pooled per group and per position and
 *    compared with its noise-based standard error.
 *
 * Robust orthogonality: the default argued. Two ways keep a skewed target from pulling the
 * lens: (a) estimate one common skew and hold the pairs to 90 + skew degrees
 * (eigcal_diag_fit_skew, on the new core cost eigcal/cost_skew.h with the skew profiled out),
 * or (b) down-weight J3 by its consistency ratio (variance inflation, gamma3 = ratio, so that
 * the weighted J3 ends at its expectation; eigcal_diag_fit_downweighted). The default
 * (eigcal_diag_robust_ortho) is (a) when J3 is inconsistent AND the pairs share one skew
 * (3 standard errors from 0, >= 80% of the pairs of its sign), and the common skew explains
 * most of J3's excess ((a)'s ratio J3s / (pairs - 1) under EIGCAL_DIAG_RATIO_WARN or under a
 * quarter of the plain ratio: on fisheye1 174 falls to 13, the pairs scattering about the
 * common skew by a little more than their noise); otherwise (b). Why (a) first:
 * - a skewed print is one angle of one sign for every image of the board, so (a) is the
 *   right model for the common case, and it keeps what J3 knows about f and the a_k: all
 *   but one of its degrees of freedom. (b) throws that away with the skew. Measured
 *   (tests/test_diagnose.c, 0.2 degrees rendered, 0.05 px noise): centre error plain 0.42 px,
 *   (b) 0.07, (a) 0.06; worst r(theta) error to 80 degrees plain 0.28 px, (b) 0.14, (a) 0.02.
 *   On fisheye1 (real board at 90.17 degrees): centre 0.68 px from the free-board
 *   re-adjustment of its README with the plain fit, 0.21 with (b), 0.08 with (a).
 * - (a) is wrong when there is no common skew (several boards, mislabelled families,
 *   stripes of a monitor that are not square, a skew of mixed sign): the sign test and
 *   (a)'s residual ratio catch that, and (b) assumes nothing about the cause.
 * The skew estimate is reported in both cases, so that the user learns the target's defect.
 * Measure the skew at the robust fit: the plain fit hides part of it in the lens (0.17 of a
 * rendered 0.2 degrees).
 *
 * Usage (after a fit of `m` on the lineset `ls` with options `o`; see tests/test_diagnose.c):
 *   struct eigcal_lines L = eigcal_lineset_view(&ls);
 *   struct eigcal_consistency cs;
 *   eigcal_diag_consistency(&m, &L, o.use, 0.0, &cs);        ratios in cs.ratio[]
 *   struct eigcal_ortho_result orr;                           J3 inconsistent: refit m
 *   eigcal_diag_robust_ortho(&m, &L, &o, &cs, &orr);          orr.method, orr.skew_deg
 *   struct eigcal_skew sk;
 *   eigcal_diag_skew(&m, &L, o.use, &sk, NULL);
 *   sk.ratio3 = cs.ratio[2];                                  the plain fit's ratio, for the text
 *   eigcal_diag_skew_sentence(&sk, msg, sizeof msg);          "... about 0.19 degrees of skew ..."
 *   double th[3] = {0.5, 0.96, 1.5}, rstd[3], rshift[3];      radians
 *   struct eigcal_jackknife jk;                               my_fit: the same policy as above
 *   eigcal_diag_jackknife(&ls, &m, EIGCAL_JK_AUTO, my_fit, ctx, th, 3, &jk, rstd, rshift,
 *                         err, sizeof err);
 *   eigcal_diag_band(th, 3, theta_lo, theta_hi, analytic_rstd, rstd, band, extrap, disagree);
 *   struct eigcal_bow bow;
 *   eigcal_diag_bow(&m, &L, &ls, o.use, cs.sigma, &bow);
 *   eigcal_diag_bow_sentence(&bow, &ls, msg, sizeof msg);     "the lines of position 3 bow ..."
 *   eigcal_diag_bow_free(&bow);
 *
 * Host code: may allocate. Functions returning int give 0 or a negative errno
 * (host/util/errors.h: a core status is mapped by eigcal_host_errno, so -EINVAL bad
 * arguments or data, -ENOMEM, -EDOM a point off the lens's branch, -ERANGE a singular
 * system, -ETIME no convergence, -ENODATA too few data); those that take err fill it.
 */
#ifndef EIGCAL_HOST_DIAGNOSE_H
#define EIGCAL_HOST_DIAGNOSE_H

#include <stddef.h>
#include "eigcal/lm.h"
#include "host/io/lines_io.h"

/* A constraint whose ratio cost / expected exceeds this is named in the warnings. The 99.9%
 * point of chi-square / dof is below 2 for dof >= 30 and about 3 for dof = 10: a ratio of 3
 * is not noise for the sets eigcal sees. */
#define EIGCAL_DIAG_RATIO_WARN 3.0
/* Analytic and resampled std disagree when one exceeds the other by this factor. */
#define EIGCAL_DIAG_DISAGREE 2.0
/* A pooled bow is reported when its z (chi-square excess, see struct eigcal_bow_unit) is
 * above this. */
#define EIGCAL_DIAG_BOW_Z 5.0
/* The theta (radians) over which the extrapolation floor of eigcal_diag_band doubles. */
#define EIGCAL_DIAG_EXTRAP_SCALE (5.0 * 3.14159265358979323846 / 180.0)

/* ---- 1. jackknife ---- */

/* Fit callback: fit the subset (a lineset owned by the caller of the callback, valid during
 * the call; it may be pruned or modified) starting from *start, write the result to *out at
 * the same degree. Return 0 on success, nonzero when the fit failed (the replicate is then
 * left out and counted in nfailed). */
typedef int (*eigcal_diag_fit_fn)(void *user, struct eigcal_lineset *subset,
                                  const struct eigcal_model *start, struct eigcal_model *out);

enum eigcal_jk_unit {
    EIGCAL_JK_AUTO = 0,     /* positions when every group has one and there are >= 3, else pairs */
    EIGCAL_JK_POSITION = 1, /* leave out every group with one value of `position` */
    EIGCAL_JK_PAIR = 2      /* leave out one connected set of orthogonal pairs, or one unpaired group */
};

struct eigcal_jackknife {
    int unit;       /* EIGCAL_JK_POSITION or EIGCAL_JK_PAIR: what was left out */
    int nunits;     /* units found */
    int nused;      /* replicates that fitted (the n of the formula) */
    int nfailed;    /* replicates whose fit failed */
    int nparams;    /* P of the model */
    double std_resampled[EIGCAL_MAX_PARAMS]; /* (u0, v0, f, a1..aK) */
    double shift_max[EIGCAL_MAX_PARAMS];     /* max over replicates |x_i - x_full| */
};

/* Jackknife of the fit `full` (the fit of all of ls) with the callback fn. For each theta[t]
 * (radians, ntheta >= 0) r_std[t] gets the jackknife std of r(theta) and r_shift[t] (may be
 * NULL) the largest |r_i(theta) - r_full(theta)| of one replicate. A replicate whose model
 * does not reach theta[t] makes r_std[t] NaN (unknown). Returns 0, or with err filled
 * -ENOMEM (no memory) or -EINVAL (fewer than 3 units, fewer than 3 successful replicates,
 * bad arguments). */
int eigcal_diag_jackknife(const struct eigcal_lineset *ls, const struct eigcal_model *full, int unit,
                          eigcal_diag_fit_fn fn, void *user, const double *theta, int ntheta,
                          struct eigcal_jackknife *out, double *r_std, double *r_shift, char *err,
                          size_t errlen);

/* The jackknife std of x[0..n) (n >= 2): sqrt((n - 1) / n * sum (x_i - mean)^2). */
double eigcal_diag_jackknife_std(const double *x, int n);

/* The unit of each group of ls for the given mode (EIGCAL_JK_POSITION or EIGCAL_JK_PAIR):
 * unit_of_group[g] in 0..n-1 (n returned). For positions: -1 when group g has no
 * `position=` attribute (then such a group is never left out). Returns n, or -ENOMEM. */
int eigcal_diag_units(const struct eigcal_lineset *ls, int mode, int *unit_of_group);

/* ls without the groups whose unit is `leave` (their lines, and pairs naming them); ungrouped
 * lines are kept. out is initialised here. Returns 0 or -ENOMEM. */
int eigcal_diag_subset(const struct eigcal_lineset *ls, const int *unit_of_group, int leave,
                       struct eigcal_lineset *out);

/* The larger of an analytic and a resampled std; an unknown one (NaN or negative) yields the
 * other. *disagree (may be NULL) = 1 when both are known and one exceeds the other by more
 * than EIGCAL_DIAG_DISAGREE. */
double eigcal_diag_combine(double analytic, double resampled, int *disagree);

/* Theta range (radians) covered by the data at model m (over all points). Returns 0, -EINVAL
 * (no lines, a bad model) or a negative errno. */
int eigcal_diag_coverage(const struct eigcal_model *m, const struct eigcal_lines *L, double *theta_min,
                         double *theta_max);

/* The band of r(theta) for n thetas: band[t] = eigcal_diag_combine(analytic[t], resampled[t]);
 * beyond theta_max (the covered range) it is at least the band at the last covered theta of
 * the list, s_c, grown as s_c * (1 + ((theta - theta_max) / EIGCAL_DIAG_EXTRAP_SCALE)^2): no
 * data constrain r there, so the band must not shrink or stay flat as a polynomial happens
 * to. extrapolated[t] (may be NULL) = 1 outside [theta_min, theta_max]; disagree[t] (may be
 * NULL) as for eigcal_diag_combine. analytic or resampled may be NULL (unknown). thetas must
 * be ascending. */
void eigcal_diag_band(const double *theta, int n, double theta_min, double theta_max,
                      const double *analytic, const double *resampled, double *band, int *extrapolated,
                      int *disagree);

/* ---- 2. consistency ---- */

struct eigcal_consistency {
    double sigma;        /* point noise used, px (pixel-weighted J1) or rad */
    int sigma_estimated; /* 1: sigma from J1 (then ratio[0] = 1 by construction) */
    int used[3];         /* terms in use that have degrees of freedom */
    double cost[3];      /* J1 / sigma^2, J2, J3 with the statistical weights */
    double dof[3];       /* eigcal_cost_dof */
    double leverage[3];  /* tr(H^-1 H_i): the model parameters each term absorbs */
    double expected[3];  /* dof - leverage */
    double ratio[3];     /* cost / expected (0 when not used) */
};

/* Consistency of each constraint at the fitted model m. L without weights (they are
 * computed here for sigma); use as in the fit (EIGCAL_USE_PIXEL_WEIGHTS for px). sigma: the
 * point noise if known (> 0), else 0 to estimate it as sqrt(J1 / (dof1 - leverage1)).
 * Returns 0, -ERANGE (the Hessian is singular; then the leverages are taken as 0 and the
 * ratios are still filled), -ENODATA (no collinearity term, or no noise to measure) or a
 * negative errno. */
int eigcal_diag_consistency(const struct eigcal_model *m, const struct eigcal_lines *L, unsigned use,
                            double sigma, struct eigcal_consistency *out);

/* The warning naming term i (0, 1, 2) when its ratio exceeds EIGCAL_DIAG_RATIO_WARN:
 * "the lines are not straight: J1 is 2.5 times its expected value" (only with a given
 * sigma), "the parallel families are not parallel: J2 is 4.1 times ...", "the orthogonal
 * pairs are not orthogonal: J3 is 174 times ..." (eigcal_diag_skew_sentence says more).
 * Returns 1 and fills buf, or 0 (buf = ""). */
int eigcal_diag_consistency_sentence(const struct eigcal_consistency *cs, int i, char *buf, size_t len);

/* ---- 3. skew of the orthogonal pairs ---- */

struct eigcal_skew {
    int npairs;        /* pairs with two directions */
    double skew_deg;   /* weighted mean of (angle - 90), degrees */
    double se_deg;     /* its standard error from the spread of the pairs (0 for one pair) */
    int nsame_sign;    /* pairs whose deviation has the sign of the mean */
    double ratio3;     /* J3 consistency ratio (from eigcal_diag_consistency) */
};

/* Skew of the orthogonal pairs at model m: per pair the angle between the two group
 * directions, each oriented along its lines' point order, minus 90 degrees; pair_deg
 * (northo, may be NULL) gets them (NaN for a pair without two directions). Also fills
 * ratio3. Returns 0, -ENODATA (no pairs, or no pair has two directions) or a negative
 * errno. */
int eigcal_diag_skew(const struct eigcal_model *m, const struct eigcal_lines *L, unsigned use,
                     struct eigcal_skew *out, double *pair_deg);

/* The warning sentence when the pairs are inconsistent (ratio3 above EIGCAL_DIAG_RATIO_WARN
 * and the skew more than 3 standard errors): "the orthogonal pairs are not orthogonal: about
 * 0.17 degrees of skew (J3 is 152 times its expected value)". Returns 1 and fills buf, or 0
 * (no warning, buf = ""). */
int eigcal_diag_skew_sentence(const struct eigcal_skew *s, char *buf, size_t len);

/* Refit m (in place, at its degree) with J3 down-weighted by `scale` (>= 1; typically the
 * J3 ratio): statistical weights at sigma, gamma = (sigma^2, 1, scale), EIGCAL_WEIGHT_FIXED,
 * two rounds with the weights recomputed. o: the fit's options (use, thresholds). Returns
 * 0, -ETIME (eigcal_lm_fit did not converge in the last round; m is its last iterate) or a
 * negative errno (-EINVAL: sigma <= 0 or scale < 1); rep may be NULL. */
int eigcal_diag_fit_downweighted(struct eigcal_model *m, const struct eigcal_lines *L,
                                 const struct eigcal_lm_options *o, double sigma, double scale,
                                 struct eigcal_lm_report *rep);

/* Refit m (in place, at its degree) with the pairs held to a common skew estimated jointly
 * (eigcal/cost_skew.h, profiled): J1 / sigma^2 + J2 + J3s with the statistical weights at
 * sigma, two rounds with the weights recomputed, the damped Gauss-Newton step and the
 * stopping thresholds of eigcal_lm_fit (o: use must include EIGCAL_USE_ORTHO). skew_deg (may
 * be NULL): the common skew at the result, degrees (angle - 90, as eigcal_diag_skew);
 * iterations (may be NULL): steps taken. Returns 0 or a negative errno (-EINVAL: sigma <= 0
 * or no EIGCAL_USE_ORTHO). */
int eigcal_diag_fit_skew(struct eigcal_model *m, const struct eigcal_lines *L,
                         const struct eigcal_lm_options *o, double sigma, double *skew_deg, int *iterations);

enum eigcal_ortho_method {
    EIGCAL_ORTHO_PLAIN = 0,      /* J3 consistent: the fit stays as it is */
    EIGCAL_ORTHO_SKEW = 1,       /* (a) common skew estimated */
    EIGCAL_ORTHO_DOWNWEIGHT = 2  /* (b) J3 down-weighted by its ratio */
};

struct eigcal_ortho_result {
    int method;        /* enum eigcal_ortho_method */
    double ratio3;     /* J3's consistency ratio at the plain fit */
    double skew_deg;   /* the skew at the final model (eigcal_diag_skew), degrees */
    double se_deg;
    double ratio3_skew; /* (a)'s J3s / (pairs - 1) when (a) was tried, else 0: above
                           EIGCAL_DIAG_RATIO_WARN the pairs scatter about the common skew
                           by more than their noise (worth a warning of its own) */
};

/* The default robust treatment of the orthogonal pairs described at the top: m (the plain
 * fit, changed in place unless the method is EIGCAL_ORTHO_PLAIN) is refitted by (a) or (b).
 * o: the fit's options. cs: eigcal_diag_consistency at the plain fit. Returns 0 (also without
 * a measurable skew: then the method is EIGCAL_ORTHO_PLAIN) or a negative errno (m unchanged
 * then; -ETIME when the down-weighted refit did not converge). */
int eigcal_diag_robust_ortho(struct eigcal_model *m, const struct eigcal_lines *L,
                             const struct eigcal_lm_options *o, const struct eigcal_consistency *cs,
                             struct eigcal_ortho_result *out);

/* ---- 4. bow of the lines ---- */

/* The pooled bow of one group or position. */
struct eigcal_bow_unit {
    int id;          /* group index, or position value */
    int nlines;      /* lines with >= 4 points that entered */
    double bow_px;   /* signed inverse-variance mean sagitta, px (sign: along n = m_first x m_last) */
    double se_px;    /* its standard error from the noise */
    double rms_px;   /* sqrt(max(0, mean(c^2 - se^2))): the bow whatever its sign per line */
    double chi2;     /* sum over lines (c / se)^2 */
    double z;        /* (chi2 - nlines) / sqrt(2 nlines): the chi-square excess in sigmas */
};

struct eigcal_bow {
    double sigma;                   /* noise used, px */
    int ngroups, npositions;
    struct eigcal_bow_unit *groups;    /* ngroups, by group index */
    struct eigcal_bow_unit *positions; /* npositions, ascending position (empty when none) */
    int worst_position;             /* index into positions of the largest z, or -1 */
};

/* Bow of the lines at model m, noise sigma (px; <= 0: estimated from J1 as in
 * eigcal_diag_consistency). ls gives the positions (may be NULL: no per-position pooling).
 * use: EIGCAL_USE_PIXEL_WEIGHTS decides px (set it). Returns 0 or a negative errno; free
 * with eigcal_diag_bow_free. */
int eigcal_diag_bow(const struct eigcal_model *m, const struct eigcal_lines *L,
                    const struct eigcal_lineset *ls, unsigned use, double sigma, struct eigcal_bow *out);
void eigcal_diag_bow_free(struct eigcal_bow *b);

/* "the lines of position 3 bow by about 0.3 px: the target is not flat" for the worst
 * position whose z exceeds EIGCAL_DIAG_BOW_Z (or, without positions, the worst group:
 * "the lines of group 7 ..."). Returns 1 and fills buf, or 0 (buf = ""). */
int eigcal_diag_bow_sentence(const struct eigcal_bow *b, const struct eigcal_lineset *ls, char *buf,
                             size_t len);

/* The ratio of the least to the most bowing direction of a position below which its lines
 * bow as on a cylinder (eigcal_diag_curved_sentence). */
#define EIGCAL_DIAG_CURVED_RATIO 0.35

/* A screen curved about one axis (a curved monitor, radius 1000-1800 mm) bends the lines
 * of a position by their angle to that axis: those along it stay straight, those across
 * it bow. "the screen looks curved (a curved monitor?): at 7 of 10 positions ..." when at
 * two positions or more, and at least half of those whose bow exceeds EIGCAL_DIAG_BOW_Z
 * and min_px, the least bowing group (at least 2 lines) is below EIGCAL_DIAG_CURVED_RATIO
 * of the most bowing one, which itself exceeds the z and min_px. ls gives the positions.
 * Returns 1 and fills buf, or 0 (buf = ""). */
int eigcal_diag_curved_sentence(const struct eigcal_bow *b, const struct eigcal_lineset *ls,
                                double min_px, char *buf, size_t len);

#endif
