/*
 * J3 with a common, signed target cosine: see eigcal/cost_skew.h.
 *
 * The derivatives follow cost.c (eqs. 20, 30 and 36-38 of the paper): for each line the
 * eigenvector n of M = sum w m m^T moves as dn/dc = - sum_{i=1,2} (n_i . dM n) n_i /
 * (lambda_i - lambda_0) with n_i . dM n = sum w ((n_i . m_c)(m . n) + (n_i . m)(m_c . n)) +
 * w_c (n_i . m)(n . m); one level up the group direction l of N = sum v n n^T moves the same
 * way with dN = sum v (dn n^T + n dn^T). Only the lines of groups that are in a pair are
 * visited; nothing per point is stored.
 */
#include <math.h>
#include <stddef.h>
#include "eigcal/cost_skew.h"
#include "eigcal/eig3.h"
#include "core/cost_internal.h"


size_t eigcal_cost_skew_work_doubles(int nparams, int nlines)
{
    return EIGCAL_COST_SKEW_WORK_DOUBLES(nparams, nlines);
}

/* Records: per line n[3], flag, dn[3P]; per group l[3], flag, dl[3P]. flag > 0: valid. */
static size_t rec_len(int P) { return 4u + 3u * (size_t)P; }

int eigcal_cost_skew_eval(const struct eigcal_model *m, const struct eigcal_lines *L, unsigned use,
                          double gamma3, int profile, double cos_target, double *j3, double *cos_mean,
                          double *grad, double *hess, double *work, size_t work_len)
{
    const int P = m ? m->degree + 3 : 0;
    const int pixel = (use & EIGCAL_USE_PIXEL_WEIGHTS) != 0;
    const int want_d = grad != NULL || hess != NULL;
    const size_t rl = rec_len(P);
    double *lines_w, *groups_w;
    double theta_max, r_max, su = 0.0, sud = 0.0, sudd = 0.0;
    double suD[EIGCAL_MAX_PARAMS], sudD[EIGCAL_MAX_PARAMS];
    int rc, k, g, p, c, c2, npairs = 0;

    if (!m || P > EIGCAL_MAX_PARAMS) return EIGCAL_EINVAL;
    rc = eigcal_model_check(m);
    if (rc) return rc;
    rc = eigcal_lines_check(L);
    if (rc) return rc;
    if (!L->line_group || L->northo < 1) return EIGCAL_EDATA;
    if (!(gamma3 > 0.0) || !isfinite(gamma3) || !(fabs(cos_target) <= 1.0)) return EIGCAL_EINVAL;
    if (work_len < eigcal_cost_skew_work_doubles(P, L->nlines)) return EIGCAL_ENOMEM;
    rc = eigcal_model_limits(m, &theta_max, &r_max);
    if (rc) return rc;
    lines_w = work;
    groups_w = work + (size_t)L->nlines * rl;

    /* groups wanted: those named by a pair (flag 0 = wanted, -1 = not) */
    for (g = 0; g < L->ngroups; g++) groups_w[(size_t)g * rl + 3] = -1.0;
    for (p = 0; p < L->northo; p++) {
        groups_w[(size_t)L->ortho[2 * p] * rl + 3] = 0.0;
        groups_w[(size_t)L->ortho[2 * p + 1] * rl + 3] = 0.0;
    }

    /* ---- lines: normals and their derivatives ---- */
    for (k = 0; k < L->nlines; k++) {
        double *rec = lines_w + (size_t)k * rl, *dn = rec + 4;
        double S[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0}, w[3], V[9], n[3], n1[3], n2[3];
        double A1[EIGCAL_MAX_PARAMS], A2[EIGCAL_MAX_PARAMS];
        const int i0 = L->line_start[k], i1 = L->line_start[k + 1];
        int i;
        g = L->line_group[k];
        rec[3] = -1.0;
        if (g < 0 || groups_w[(size_t)g * rl + 3] < -0.5) continue;
        rc = eigcal_cost_line_moment(m, L, k, pixel, r_max, S);
        if (rc) return rc;
        rc = eigcal_eig3_sym(S, w, V);
        if (rc) return rc;
        if (!(w[1] - w[0] > 0.0) || !(w[2] - w[0] > 0.0)) return EIGCAL_EDATA;
        col3(V, 0, n);
        col3(V, 2, n1);
        col3(V, 1, n2);
        rec[0] = n[0];
        rec[1] = n[1];
        rec[2] = n[2];
        rec[3] = 1.0;
        if (!want_d) continue;
        for (c = 0; c < P; c++) A1[c] = A2[c] = 0.0;
        for (i = i0; i < i1; i++) {
            double ray[3], jac[3 * EIGCAL_MAX_PARAMS], dw[EIGCAL_MAX_PARAMS], pw = 1.0, pn, p1, p2;
            rc = eigcal_model_ray(m, L->xy[2 * i], L->xy[2 * i + 1], ray, jac);
            if (rc == EIGCAL_OK && pixel) rc = eigcal_model_ray_weight(m, L->xy[2 * i], L->xy[2 * i + 1], &pw, dw);
            if (rc) return rc;
            pn = dot3(ray, n);
            p1 = dot3(ray, n1);
            p2 = dot3(ray, n2);
            for (c = 0; c < P; c++) {
                const double *mc = jac + 3 * c, wc = pixel ? dw[c] : 0.0, qn = dot3(mc, n);
                A1[c] += pw * (dot3(mc, n1) * pn + p1 * qn) + wc * p1 * pn;
                A2[c] += pw * (dot3(mc, n2) * pn + p2 * qn) + wc * p2 * pn;
            }
        }
        for (c = 0; c < P; c++) {
            const double b1 = A1[c] / (w[2] - w[0]), b2 = A2[c] / (w[1] - w[0]);
            dn[3 * c + 0] = -(b1 * n1[0] + b2 * n2[0]);
            dn[3 * c + 1] = -(b1 * n1[1] + b2 * n2[1]);
            dn[3 * c + 2] = -(b1 * n1[2] + b2 * n2[2]);
        }
    }

    /* ---- groups: oriented directions and their derivatives ---- */
    for (g = 0; g < L->ngroups; g++) {
        double *rec = groups_w + (size_t)g * rl, *dl = rec + 4;
        double S[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0}, w[3], V[9], l[3], l1[3], l2[3], T[3] = {0, 0, 0};
        double B1[EIGCAL_MAX_PARAMS], B2[EIGCAL_MAX_PARAMS], s;
        int count = 0;
        if (rec[3] < -0.5) continue;
        rec[3] = -1.0;
        for (k = 0; k < L->nlines; k++) {
            const double *n = lines_w + (size_t)k * rl;
            const double v = L->line_weight ? L->line_weight[k] : 1.0;
            const int a = L->line_start[k], b = L->line_start[k + 1] - 1;
            double ra[3], rb[3];
            if (L->line_group[k] != g) continue;
            moment_add(S, v, n);
            rc = eigcal_model_ray(m, L->xy[2 * a], L->xy[2 * a + 1], ra, NULL);
            if (rc == EIGCAL_OK) rc = eigcal_model_ray(m, L->xy[2 * b], L->xy[2 * b + 1], rb, NULL);
            if (rc) return rc;
            T[0] += rb[0] - ra[0];
            T[1] += rb[1] - ra[1];
            T[2] += rb[2] - ra[2];
            count++;
        }
        if (count < 2) continue;
        S[3] = S[1];
        S[6] = S[2];
        S[7] = S[5];
        rc = eigcal_eig3_sym(S, w, V);
        if (rc) return rc;
        if (!(w[1] - w[0] > 0.0) || !(w[2] - w[0] > 0.0)) continue; /* no direction */
        col3(V, 0, l);
        col3(V, 2, l1);
        col3(V, 1, l2);
        s = dot3(l, T) < 0.0 ? -1.0 : 1.0;
        rec[0] = s * l[0];
        rec[1] = s * l[1];
        rec[2] = s * l[2];
        rec[3] = 1.0;
        if (!want_d) continue;
        for (c = 0; c < P; c++) B1[c] = B2[c] = 0.0;
        for (k = 0; k < L->nlines; k++) {
            const double *n = lines_w + (size_t)k * rl, *dn = n + 4;
            const double v = L->line_weight ? L->line_weight[k] : 1.0;
            double pl, p1, p2;
            if (L->line_group[k] != g) continue;
            pl = dot3(n, l);
            p1 = dot3(n, l1);
            p2 = dot3(n, l2);
            for (c = 0; c < P; c++) {
                const double *dnc = dn + 3 * c;
                const double ql = dot3(dnc, l);
                B1[c] += v * (dot3(dnc, l1) * pl + p1 * ql);
                B2[c] += v * (dot3(dnc, l2) * pl + p2 * ql);
            }
        }
        for (c = 0; c < P; c++) {
            const double b1 = s * B1[c] / (w[2] - w[0]), b2 = s * B2[c] / (w[1] - w[0]);
            dl[3 * c + 0] = -(b1 * l1[0] + b2 * l2[0]);
            dl[3 * c + 1] = -(b1 * l1[1] + b2 * l2[1]);
            dl[3 * c + 2] = -(b1 * l1[2] + b2 * l2[2]);
        }
    }

    /* ---- pairs ---- */
    for (c = 0; c < P; c++) suD[c] = sudD[c] = 0.0;
    if (hess)
        for (c = 0; c < P * P; c++) hess[c] = 0.0;
    for (p = 0; p < L->northo; p++) {
        const double *ra = groups_w + (size_t)L->ortho[2 * p] * rl;
        const double *rb = groups_w + (size_t)L->ortho[2 * p + 1] * rl;
        const double u = L->ortho_weight ? L->ortho_weight[p] : 1.0;
        double d, D[EIGCAL_MAX_PARAMS];
        if (ra[3] < 0.5 || rb[3] < 0.5) continue;
        d = dot3(ra, rb);
        npairs++;
        su += u;
        sud += u * d;
        sudd += u * d * d;
        if (!want_d) continue;
        for (c = 0; c < P; c++) {
            D[c] = dot3(ra + 4 + 3 * c, rb) + dot3(ra, rb + 4 + 3 * c);
            suD[c] += u * D[c];
            sudD[c] += u * d * D[c];
        }
        if (hess)
            for (c = 0; c < P; c++)
                for (c2 = c; c2 < P; c2++) hess[c * P + c2] += 2.0 * u * D[c] * D[c2] / gamma3;
    }
    if (npairs == 0 || !(su > 0.0)) return EIGCAL_EDATA;
    {
        const double dbar = sud / su, t = profile ? dbar : cos_target;
        /* sum u (d - t)^2 = sudd - 2 t sud + t^2 su */
        double jv = sudd - 2.0 * t * sud + t * t * su;
        if (jv < 0.0) jv = 0.0;
        if (grad)
            for (c = 0; c < P; c++) grad[c] = 2.0 * (sudD[c] - t * suD[c]) / gamma3;
        if (hess && profile)
            for (c = 0; c < P; c++)
                for (c2 = c; c2 < P; c2++) hess[c * P + c2] -= 2.0 * suD[c] * suD[c2] / (su * gamma3);
        if (derivs_finish(P, grad, hess) || !isfinite(jv)) return EIGCAL_ENONFINITE;
        if (j3) *j3 = jv;
        if (cos_mean) *cos_mean = dbar;
    }
    return EIGCAL_OK;
}
