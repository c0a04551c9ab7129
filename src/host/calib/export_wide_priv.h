/*
 * Private to src/host/calib/export_wide*.c: what the per-model files share.
 */
#ifndef EIGCAL_HOST_EXPORT_WIDE_PRIV_H
#define EIGCAL_HOST_EXPORT_WIDE_PRIV_H

#include "host/calib/export_wide.h"

#define EW_PI 3.14159265358979323846
#define EW_DEG (EW_PI / 180.0)

/* eigcal's side of a fit: the model, its branch end and the fitted field. */
struct ew_truth {
    const struct eigcal_model *m;
    double r_lim;  /* end of the valid branch, px */
    double top;    /* theta_top, radians */
    double slope;  /* dr/dtheta at the axis, px per radian */
};

/* r(theta) of eigcal's model (px); EIGCAL_OK or the model's error. */
int ew_truth_radius(const struct ew_truth *t, double theta, double *r);

/* Linear least squares min |A x - b| folded row by row (normal equations with a
 * Givens-free dense Cholesky would lose digits on polynomial bases, so these fold rows into
 * an n x n triangle by Givens rotations). n <= EW_LS_MAX. */
#define EW_LS_MAX 32
struct ew_ls {
    int n;
    double R[EW_LS_MAX * EW_LS_MAX];
    double z[EW_LS_MAX];
};
void ew_ls_init(struct ew_ls *ls, int n);
void ew_ls_add(struct ew_ls *ls, const double *a, double b);
/* Back substitution into x; EIGCAL_ESINGULAR when a pivot is zero. */
int ew_ls_solve(const struct ew_ls *ls, double *x);

/* The per-model fits: fill the model's parameters and theta_model_deg of w. Return 0 or a
 * negative errno (-EINVAL, -ENOMEM) with err filled. */
int ew_fit_ocam(const struct ew_truth *t, struct eigcal_wide_fit *w, char *err, size_t errlen);
int ew_fit_mrcal(const struct ew_truth *t, struct eigcal_wide_fit *w, char *err, size_t errlen);
int ew_project_ocam(const struct eigcal_wide_fit *w, const double X[3], double *x, double *y);
int ew_project_mrcal(const struct eigcal_wide_fit *w, const double X[3], double *x, double *y);

#endif
