/*
 * host/calib/residuals.h: the pixel residual of every line point under a lens model, the
 * one measure the calibration pipeline chooses the base and the degree by, rejects lines by,
 * and reports (eigcal-calibrate, its JSON and report.txt all use this function).
 *
 * A point's residual is sqrt(w) |n . m|: m its unit ray, w its pixel weight
 * (eigcal_model_ray_weight, px^2 per rad^2) and n the unit normal of the pixel-weighted
 * plane fit of its line's rays (the eigenvector of the smallest eigenvalue of
 * sum w m m^T). For a small residual it is the distance in px from the point to the image
 * of the fitted scene line.
 *
 *   double *lr = malloc(nlines * sizeof *lr), *pt = malloc(npoints * sizeof *pt);
 *   if (eigcal_line_residuals(&model, &L, lr, pt) != 0) ...some line is off the model...
 */
#ifndef EIGCAL_HOST_RESIDUALS_H
#define EIGCAL_HOST_RESIDUALS_H

#include "eigcal/cost.h"
#include "eigcal/model.h"

/* line_rms (L->nlines, required) gets each line's RMS residual in px, pts (L->npoints, or
 * NULL) each point's residual in px, indexed like L->xy. A line with no points, with a
 * point off the model's valid branch, or whose scatter matrix has no eigenvectors gets NaN
 * (and NaN for its points). Returns the number of such lines: 0 when every line has a
 * residual. */
int eigcal_line_residuals(const struct eigcal_model *m, const struct eigcal_lines *L,
                          double *line_rms, double *pts);

#endif
