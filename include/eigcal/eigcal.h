/*
 * eigcal/eigcal.h: the umbrella header of the eigcal core (portable C99, no heap, no stdio).
 *
 *   #include <eigcal/eigcal.h>
 *
 *   struct eigcal_model m;                      // the lens (model.h)
 *   struct eigcal_lines L = {...};              // image lines (cost.h)
 *   static double work[EIGCAL_LM_WORK_DOUBLES(EIGCAL_MAX_PARAMS, 400)];
 *   struct eigcal_lm_options o = eigcal_lm_options_default();
 *   struct eigcal_lm_report rep;
 *   eigcal_guess(&m, EIGCAL_PROJ_STEREOGRAPHIC, 640, 480, &L, NULL, 0.0);
 *   eigcal_calibrate(&m, &L, 4, &o, &rep, work, sizeof work / sizeof work[0]);   // lm.h
 *
 * Modules: status.h (codes), eig3.h (closed-form 3x3 eigensolver), model.h (lens model,
 * rays and their Jacobians), cost.h (the three eigenvalue costs), linalg.h (Cholesky,
 * Jacobi), lm.h (Levenberg-Marquardt, uncertainty, diagnostics), view.h (virtual views),
 * remap.h (remap tables and the integer runtime).
 *
 * Firmware configuration: built with -DEIGCAL_SMALL (as `make cross` does), the core leaves
 * out what only the host tools use and its host fast paths, 15 KB of Cortex-M7 code: the
 * one-channel fast paths of eigcal_remap_u8 (every table then takes the general loop, with
 * the same bytes), the closed form of eigcal_eig3_sym (every matrix then goes to cyclic
 * Jacobi, its fallback, within the same 64 eps contract: test_eig3_small), the fit's reports
 * (eigcal_uncertainty, eigcal_radius_std, eigcal_model_radius_jacobian, eigcal_diagnose,
 * eigcal_cost_line_stats, eigcal_chol_inverse, eigcal_sym_eig), a table's error report
 * (eigcal_remap_measure; cost_skew.c and remap_exact.c are not compiled), the parsers of
 * names (eigcal_view_kind_from_name, eigcal_view_dir_from_name,
 * eigcal_remap_format_from_name), the inverse view map eigcal_view_pixel, and the cost's
 * per-line point buffer (24 KB of stack; the points are evaluated again, to the same bits).
 * It keeps the lens model, the costs and their derivatives, the 3x3 eigensolver, Cholesky,
 * LM and eigcal_calibrate, the views, table building, packs and the runtime remap. The
 * suites test_remap_small, test_eig3_small, test_cost_small and test_lm_small run against
 * the objects of this configuration on the host.
 */
#ifndef EIGCAL_EIGCAL_H
#define EIGCAL_EIGCAL_H

#include "eigcal/status.h"
#include "eigcal/eig3.h"
#include "eigcal/model.h"
#include "eigcal/cost.h"
#include "eigcal/linalg.h"
#include "eigcal/lm.h"
#include "eigcal/view.h"
#include "eigcal/remap.h"

#endif
