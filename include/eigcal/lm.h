/*
 * eigcal/lm.h: Levenberg-Marquardt over (u0, v0, f, a1..aK), the degree ladder, the
 * starting guess, uncertainty and diagnostics.
 *
 *   struct eigcal_model m;
 *   eigcal_guess(&m, EIGCAL_PROJ_STEREOGRAPHIC, 640, 480, &lines, NULL, 0.0);
 *   struct eigcal_lm_options o = eigcal_lm_options_default();
 *   struct eigcal_lm_report rep;
 *   static double work[EIGCAL_LM_WORK_DOUBLES(EIGCAL_MAX_PARAMS, 2000)];
 *   int rc = eigcal_calibrate(&m, &lines, 5, &o, &rep, work, sizeof work / sizeof work[0]);
 *
 * The cost is eq. (43) of the paper; its Hessian is the paper's (eqs. 32, 37, 42). The
 * damped step solves (H + lambda diag(|H_11|, ..., |H_PP|)) dc = -g by Cholesky (the
 * absolute values because that Hessian can be indefinite away from the solution); a step
 * that does not lower J, or a damped matrix that is not positive definite, raises lambda
 * tenfold, a step that lowers J lowers it tenfold. The iteration stops when every
 * parameter moved by less than its threshold (the paper's section 7.3: 1e-3 px for u0, v0,
 * f and 10^-(4+k) for a_k, at f0 = 150 px) or at the iteration cap.
 */
#ifndef EIGCAL_LM_H
#define EIGCAL_LM_H

#include <stddef.h>
#include "eigcal/cost.h"

#ifdef __cplusplus
extern "C" {
#endif

enum eigcal_stop {
    EIGCAL_STOP_NONE = 0,
    EIGCAL_STOP_CONVERGED = 1, /* every increment below its threshold */
    EIGCAL_STOP_MAX_ITER = 2,  /* iteration cap reached */
    EIGCAL_STOP_STALLED = 3,   /* no step lowers J even at the largest damping */
    EIGCAL_STOP_FAILED = 4     /* the cost could not be evaluated at the start */
};
/* "converged", "iteration cap", "stalled", "failed" */
const char *eigcal_stop_name(int stop);

/* How the weights gamma of eq. (43) are chosen. */
enum eigcal_weighting {
    /* gamma_i = J_i at the starting point of the first fit (the paper's choice) */
    EIGCAL_WEIGHT_INITIAL = 0,
    /* after convergence, gamma_i = J_i / dof_i (the residual variance of each term: then J
     * is a sum of independent normalised residuals, J ~ dof) and the fit is repeated; the
     * covariance estimate assumes this weighting */
    EIGCAL_WEIGHT_VARIANCE = 1,
    /* the caller's gamma, as given */
    EIGCAL_WEIGHT_FIXED = 2,
    /* after the ladder: sigma^2 = J1 / dof1 (the point noise), per-line and per-pair
     * inverse variances for J2 and J3 (eigcal_cost_stat_weights) and gamma = (sigma^2, 1, 1);
     * the fit is repeated twice with weights recomputed. Every term is then a sum of
     * residuals of unit variance (the default) */
    EIGCAL_WEIGHT_STATISTICAL = 3
};

/* One accepted or rejected LM step, for progress output. */
struct eigcal_lm_iter {
    int degree;
    int iteration;
    int accepted;       /* 1 when the step lowered J */
    double j[3];        /* unweighted J1, J2, J3 at the current point */
    double total;       /* weighted J */
    double lambda;      /* damping used for this step */
    double step_norm;   /* max over parameters of |dc_j| / threshold_j */
};

struct eigcal_lm_options {
    unsigned use;          /* enum eigcal_constraint mask; default EIGCAL_USE_ALL */
    int weighting;         /* enum eigcal_weighting; default EIGCAL_WEIGHT_STATISTICAL */
    double gamma[3];       /* weights for EIGCAL_WEIGHT_FIXED */
    int max_iter;          /* per fit; default 200 */
    double lambda0;        /* starting damping, default 1e-4 */
    double eps_center;     /* threshold for u0, v0, f in px; default 1e-3 */
    double eps_a1;         /* threshold for a1; a_k gets eps_a1 * eps_ratio^(k-1) */
    double eps_ratio;      /* default 1e-5 and 0.1: the paper's 1e-5, 1e-6, ... */
    int fix_center;        /* 1: keep u0, v0 fixed */
    int stat_rounds;       /* EIGCAL_WEIGHT_STATISTICAL: weighted refits (default 2) */
    int stat_only;         /* 1: the start is already a fit; skip the paper-weighted ladder
                              and go straight to the weighted fits at the target degree */
    /* EIGCAL_WEIGHT_STATISTICAL: where to leave the line (nlines) and pair (northo) weights
     * of the final fit, so that eigcal_uncertainty and eigcal_diagnose can be given the
     * same weighted view (set them in struct eigcal_lines). NULL: kept in the workspace
     * only. */
    double *line_weight_out;
    double *ortho_weight_out;
    void (*progress)(void *user, const struct eigcal_lm_iter *it); /* optional */
    void *user;
};
struct eigcal_lm_options eigcal_lm_options_default(void);

struct eigcal_lm_report {
    int degree;           /* degree of the last fit */
    int iterations;       /* of the last fit */
    int total_iterations; /* over the whole degree ladder */
    int stop;             /* enum eigcal_stop of the last fit */
    double j_initial[3], j_final[3];
    double total_initial, total_final;
    double gamma[3];      /* weights of the last fit */
    double lambda;        /* final damping */
};

/* Workspace in doubles for eigcal_lm_fit / eigcal_calibrate / eigcal_uncertainty (with at
 * most NLINES orthogonal pairs). */
#define EIGCAL_LM_WORK_DOUBLES(P, NLINES) \
    (EIGCAL_COST_WORK_DOUBLES(P, NLINES) + 6u * (size_t)(P) * (size_t)(P) + 12u * (size_t)(P) + 16u + \
     2u * (size_t)(NLINES))
size_t eigcal_lm_work_doubles(int nparams, int nlines);

/* One LM fit at the model's current degree, starting from *m. On EIGCAL_OK or
 * EIGCAL_ENOCONV (cap reached) *m holds the best point found. */
int eigcal_lm_fit(struct eigcal_model *m, const struct eigcal_lines *L,
                  const struct eigcal_lm_options *o, struct eigcal_lm_report *rep,
                  double *work, size_t work_len);

/* The step test of eigcal_lm_fit, for fits that run their own damped loop: whether the step
 * dc (nparams values, the solution of (H + lambda D) dc = -grad with D a positive diagonal),
 * whose largest increment is `step` times its threshold (eps_center, eps_a1...), is taken
 * from the cost J to the cost Jn after it (HUGE_VAL when the trial is invalid: refused).
 * *converged (NULL: not wanted) is set to whether the fit stops with it. The test does not
 * hang on the last bits of J and Jn (see lm.c). */
int eigcal_lm_step_test(int nparams, const double *grad, const double *dc, double step,
                        double lambda, double J, double Jn, int *converged);

/* The degree ladder: fit at m->degree, then raise the degree by one and refit from the last
 * result, up to `degree`. rep describes the last fit and the total iteration count. */
int eigcal_calibrate(struct eigcal_model *m, const struct eigcal_lines *L, int degree,
                     const struct eigcal_lm_options *o, struct eigcal_lm_report *rep,
                     double *work, size_t work_len);

/* A starting model of degree 0 with no guess from the user: principal point at `center`
 * (2 values; NULL: the image centre, ((w-1)/2, (h-1)/2)), f so that the data point
 * farthest from the centre sits at half the nominal field of view fov_deg (0: 190 degrees,
 * clamped to what the projection allows). f0 from eigcal_model_default_f0. */
int eigcal_guess(struct eigcal_model *m, int projection, int width, int height,
                 const struct eigcal_lines *L, const double *center, double fov_deg);

/* Refine the f of a starting model by a coarse search, for when the field of view is not
 * known: the pixel collinearity cost J1 (EIGCAL_USE_COLLINEAR | EIGCAL_USE_PIXEL_WEIGHTS)
 * at f 2^(k/4), k = -8..8 (a quarter to four times the given f), everything else kept;
 * m->f gets the smallest. An f at which points leave the model's valid branch is skipped.
 * work: eigcal_cost_work_doubles(m->degree + 3, L->nlines) doubles. Returns EIGCAL_OK,
 * EIGCAL_EINVAL, EIGCAL_ENOMEM, or EIGCAL_EDOMAIN (m unchanged) when no f could be
 * evaluated. */
int eigcal_guess_scan(struct eigcal_model *m, const struct eigcal_lines *L, double *work,
                      size_t work_len);

/* Degrees of freedom of each term (J1: sum of (points - 2) over lines; J2: sum over groups
 * of (lines - 2); J3: number of pairs) for the constraints in `use`. */
void eigcal_cost_dof(const struct eigcal_lines *L, unsigned use, double dof[3]);

/* Uncertainty at a converged model (weights as in rep->gamma): cov (P x P, row-major) =
 * 2 s^2 H^-1 with H the Hessian of the weighted cost and s^2 = J / (dof - P) the residual
 * variance factor; std (P, optional) its square roots. EIGCAL_ESINGULAR if H is singular. */
int eigcal_uncertainty(const struct eigcal_model *m, const struct eigcal_lines *L,
                       const struct eigcal_lm_options *o, const struct eigcal_lm_report *rep,
                       double *cov, double *std, double *work, size_t work_len);

/* Standard deviation of r(theta) at a fixed theta from the covariance above. */
int eigcal_radius_std(const struct eigcal_model *m, const double *cov, double theta,
                      double *r_std);

/* Diagnostics a user needs before trusting a result. */
struct eigcal_diag {
    double cond;            /* condition number of the correlation form of H */
    int weak_param;         /* parameter index dominating H's weakest direction */
    double weak_weight;     /* its share (0..1) of that eigenvector */
    int weak_second;        /* the next largest share, -1 if none */
    int n_short;            /* lines spanning less than short_span rad */
    int n_near_axis;        /* lines whose plane is within near_axis rad of the axis */
    int n_groups_used, n_ortho;
    double theta_min, theta_max; /* incidence range covered by the data, rad */
    int max_degree_advised; /* the highest degree the covered theta range supports */
};
/* Fill d from the Hessian at m (work as for the fit) and per-line stats. short_span and
 * near_axis are the thresholds (rad; 0 gives 0.05 and 0.02). */
int eigcal_diagnose(const struct eigcal_model *m, const struct eigcal_lines *L,
                    const struct eigcal_lm_options *o, const struct eigcal_lm_report *rep,
                    double short_span, double near_axis, struct eigcal_diag *d,
                    double *work, size_t work_len);

#ifdef __cplusplus
}
#endif
#endif
