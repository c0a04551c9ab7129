/*
 * python_layout: prints the size of every C struct python/eigcal.py mirrors with ctypes and
 * the offset of each of its fields, as "STRUCT sizeof N" and "STRUCT FIELD N" lines, for
 * tests/e2e/python_check.py to compare with ctypes.sizeof and the ctypes field offsets.
 * Built and run by tests/e2e/python.sh.
 */
#include "eigcal/model.h"
#include "eigcal/remap.h"
#include "eigcal/view.h"
#include "host/io/calib_io.h"

#include <stddef.h>
#include <stdio.h>

#define SIZE(s) printf("%s sizeof %zu\n", #s, sizeof(struct s))
#define FIELD(s, f) printf("%s %s %zu\n", #s, #f, offsetof(struct s, f))

int main(void)
{
    SIZE(eigcal_model);
    FIELD(eigcal_model, projection);
    FIELD(eigcal_model, degree);
    FIELD(eigcal_model, f0);
    FIELD(eigcal_model, u0);
    FIELD(eigcal_model, v0);
    FIELD(eigcal_model, f);
    FIELD(eigcal_model, a);

    SIZE(eigcal_calib_fit);
    FIELD(eigcal_calib_fit, constraints);
    FIELD(eigcal_calib_fit, degree);
    FIELD(eigcal_calib_fit, iterations);
    FIELD(eigcal_calib_fit, stop);
    FIELD(eigcal_calib_fit, weighting);
    FIELD(eigcal_calib_fit, gamma);
    FIELD(eigcal_calib_fit, cost);
    FIELD(eigcal_calib_fit, cost_initial);
    FIELD(eigcal_calib_fit, lines);
    FIELD(eigcal_calib_fit, points);
    FIELD(eigcal_calib_fit, groups);
    FIELD(eigcal_calib_fit, ortho_pairs);
    FIELD(eigcal_calib_fit, rejected_lines);
    FIELD(eigcal_calib_fit, degenerate);
    FIELD(eigcal_calib_fit, degenerate_reason);
    FIELD(eigcal_calib_fit, ortho);
    FIELD(eigcal_calib_fit, skew_deg);
    FIELD(eigcal_calib_fit, skew_se_deg);

    SIZE(eigcal_calib_consistency);
    FIELD(eigcal_calib_consistency, sigma_px);
    FIELD(eigcal_calib_consistency, used);
    FIELD(eigcal_calib_consistency, cost);
    FIELD(eigcal_calib_consistency, dof);
    FIELD(eigcal_calib_consistency, leverage);
    FIELD(eigcal_calib_consistency, expected);
    FIELD(eigcal_calib_consistency, ratio);

    SIZE(eigcal_calib_resampled);
    FIELD(eigcal_calib_resampled, unit);
    FIELD(eigcal_calib_resampled, n);
    FIELD(eigcal_calib_resampled, failed);

    SIZE(eigcal_calib_bow);
    FIELD(eigcal_calib_bow, position);
    FIELD(eigcal_calib_bow, bow_px);
    FIELD(eigcal_calib_bow, se_px);
    FIELD(eigcal_calib_bow, rms_px);
    FIELD(eigcal_calib_bow, z);

    SIZE(eigcal_calib_std);
    FIELD(eigcal_calib_std, u0);
    FIELD(eigcal_calib_std, v0);
    FIELD(eigcal_calib_std, f);
    FIELD(eigcal_calib_std, a);

    SIZE(eigcal_calib_coverage);
    FIELD(eigcal_calib_coverage, theta_min_deg);
    FIELD(eigcal_calib_coverage, theta_max_deg);
    FIELD(eigcal_calib_coverage, valid_theta_max_deg);
    FIELD(eigcal_calib_coverage, valid_r_max);

    SIZE(eigcal_calib_residuals);
    FIELD(eigcal_calib_residuals, rms_px);
    FIELD(eigcal_calib_residuals, median_px);
    FIELD(eigcal_calib_residuals, max_px);
    FIELD(eigcal_calib_residuals, rms_rad);

    SIZE(eigcal_calib);
    FIELD(eigcal_calib, version);
    FIELD(eigcal_calib, width);
    FIELD(eigcal_calib, height);
    FIELD(eigcal_calib, model);
    FIELD(eigcal_calib, has_fit);
    FIELD(eigcal_calib, has_std);
    FIELD(eigcal_calib, has_coverage);
    FIELD(eigcal_calib, has_residuals);
    FIELD(eigcal_calib, fit);
    FIELD(eigcal_calib, std);
    FIELD(eigcal_calib, coverage);
    FIELD(eigcal_calib, residuals);
    FIELD(eigcal_calib, has_consistency);
    FIELD(eigcal_calib, has_std_resampled);
    FIELD(eigcal_calib, has_resampled);
    FIELD(eigcal_calib, consistency);
    FIELD(eigcal_calib, std_resampled);
    FIELD(eigcal_calib, resampled);
    FIELD(eigcal_calib, nbow);
    FIELD(eigcal_calib, bow);
    FIELD(eigcal_calib, n_r_theta);
    FIELD(eigcal_calib, r_theta_columns);
    FIELD(eigcal_calib, r_theta);
    FIELD(eigcal_calib, nwarnings);
    FIELD(eigcal_calib, warnings);
    FIELD(eigcal_calib, tool);
    FIELD(eigcal_calib, input);

    SIZE(eigcal_view);
    FIELD(eigcal_view, kind);
    FIELD(eigcal_view, width);
    FIELD(eigcal_view, height);
    FIELD(eigcal_view, focal);
    FIELD(eigcal_view, cx);
    FIELD(eigcal_view, cy);
    FIELD(eigcal_view, R);

    SIZE(eigcal_view_bounds);
    FIELD(eigcal_view_bounds, width);
    FIELD(eigcal_view_bounds, height);
    FIELD(eigcal_view_bounds, theta_max);
    FIELD(eigcal_view_bounds, theta_lens);
    FIELD(eigcal_view_bounds, r_lens);

    SIZE(eigcal_remap_table);
    FIELD(eigcal_remap_table, format);
    FIELD(eigcal_remap_table, width);
    FIELD(eigcal_remap_table, height);
    FIELD(eigcal_remap_table, mesh_log2);
    FIELD(eigcal_remap_table, frac_bits);
    FIELD(eigcal_remap_table, cols);
    FIELD(eigcal_remap_table, rows);
    FIELD(eigcal_remap_table, stride);
    FIELD(eigcal_remap_table, map_bytes);
    FIELD(eigcal_remap_table, frac_bytes);
    FIELD(eigcal_remap_table, mask_bytes);
    FIELD(eigcal_remap_table, src_width);
    FIELD(eigcal_remap_table, src_height);
    FIELD(eigcal_remap_table, map);
    FIELD(eigcal_remap_table, frac);
    FIELD(eigcal_remap_table, mask);
    FIELD(eigcal_remap_table, span_runs);
    FIELD(eigcal_remap_table, spans);
    return 0;
}
