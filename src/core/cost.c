/*
 * The three costs of Kanatani (2013) with their derivatives. See eigcal/cost.h.
 *
 * For each line k the 3x3 moment matrix M_k of its rays is decomposed with the closed-form
 * eigensolver: lambda_min is its term of J1 and n_k (the eigenvector) the normal of the plane
 * through the lens centre that best holds the rays. A second pass over the points with the
 * ray Jacobian gives, per parameter c,
 *     A_i(c) = (n_i, M_c n) = sum_a (n_i . m_c)(m . n) + (n_i . m)(m_c . n)      (eq. 20)
 * for the three eigenvectors (i = 0 is n itself, giving the gradient, eq. 21), and the
 * Gauss-Newton block sum_a (n . m_c)(n . m_c') of eq. (25). From those,
 *     dn/dc = - sum_{i=1,2} A_i(c) n_i / (lambda_i - lambda_min)                 (eq. 30)
 * and the Hessian of eq. (32). Groups repeat the same construction one level up with the
 * normals n_k in place of the rays (eqs. 34-38), and orthogonal pairs use the group
 * directions and their derivatives (eqs. 39-42).
 *
 * Memory: nothing per point is stored; the points are visited twice (rays, then rays with
 * Jacobians), so the workspace grows with the number of lines only.
 */
#include <math.h>
#include <float.h>
#include <stddef.h>
#include "eigcal/cost.h"
#include "eigcal/eig3.h"
#include "core/cost_internal.h"
#include "core/model_internal.h"

/* Per-line and per-group records inside the caller's workspace. */
#define REC_FIXED 12 /* w[3], V[9] */

static size_t rec_len(int P) { return (size_t)REC_FIXED + 5u * (size_t)P; }

size_t eigcal_cost_work_doubles(int nparams, int nlines)
{
    return EIGCAL_COST_WORK_DOUBLES(nparams, nlines);
}

int eigcal_lines_check(const struct eigcal_lines *L)
{
    int k, p;
    if (!L || !L->xy || !L->line_start || L->nlines < 1) return EIGCAL_EINVAL;
    if (L->ngroups < 0 || L->northo < 0 || L->ngroups > L->nlines) return EIGCAL_EINVAL;
    if (L->line_start[0] != 0) return EIGCAL_EINVAL;
    for (k = 0; k < L->nlines; k++) {
        if (L->line_start[k + 1] - L->line_start[k] < 3) return EIGCAL_EINVAL;
        if (L->line_group) {
            int g = L->line_group[k];
            if (g < -1 || g >= L->ngroups) return EIGCAL_EINVAL;
        }
    }
    if (L->northo > 0 && !L->ortho) return EIGCAL_EINVAL;
    for (p = 0; p < L->northo; p++) {
        int a = L->ortho[2 * p], b = L->ortho[2 * p + 1];
        if (a < 0 || b < 0 || a >= L->ngroups || b >= L->ngroups || a == b) return EIGCAL_EINVAL;
    }
    for (p = 0; p < 2 * L->line_start[L->nlines]; p++)
        if (!isfinite(L->xy[p])) return EIGCAL_ENONFINITE;
    if (L->line_weight)
        for (k = 0; k < L->nlines; k++)
            if (!(L->line_weight[k] >= 0.0) || !isfinite(L->line_weight[k])) return EIGCAL_EINVAL;
    if (L->ortho_weight)
        for (p = 0; p < L->northo; p++)
            if (!(L->ortho_weight[p] >= 0.0) || !isfinite(L->ortho_weight[p])) return EIGCAL_EINVAL;
    return EIGCAL_OK;
}

/* Eq. (30): the derivative of the unit eigenvector e0 of a moment matrix S (eigenvalues
 * w0 < w1 < w2, other eigenvectors e2 for w2 and e1 for w1) along parameter c is
 * -(e2 (e2^T S_c e0) / (w2 - w0) + e1 (e1^T S_c e0) / (w1 - w0)). A1[c] = e2^T S_c e0 and
 * A2[c] = e1^T S_c e0 are accumulated by the caller over the points (or lines); gap1 and
 * gap2 are the two gaps, so d[3c..3c+2] receives the derivative for each of the P
 * parameters. */
static void eigvec_derivative(int P, const double *A1, const double *A2, double gap1, double gap2,
                              const double e2[3], const double e1[3], double *d)
{
    int c;
    for (c = 0; c < P; c++) {
        const double b1 = A1[c] / gap1, b2 = A2[c] / gap2;
        d[3 * c + 0] = -(b1 * e2[0] + b2 * e1[0]);
        d[3 * c + 1] = -(b1 * e2[1] + b2 * e1[1]);
        d[3 * c + 2] = -(b1 * e2[2] + b2 * e1[2]);
    }
}

/* The part of the paper's Hessian of an eigenvalue cost that comes from the eigenvector's
 * motion (eqs. 32 and 37): -2 sum_j A_j[c] A_j[c'] / gap_j, divided by the cost's gamma, added
 * to the upper triangle of hess. */
static void eigvec_hessian_term(int P, const double *A1, const double *A2, double gap1, double gap2,
                                double gamma, double *hess)
{
    int c, c2;
    for (c = 0; c < P; c++)
        for (c2 = c; c2 < P; c2++)
            hess[c * P + c2] -= 2.0 * (A1[c] * A1[c2] / gap1 + A2[c] * A2[c2] / gap2) / gamma;
}

/* One point (or line) of a cost level with q[c] = e0 . dm/dc: its Gauss-Newton Hessian
 * term v q q^T into hess's upper triangle (v = 2 w / gamma for weight w). */
static void hess_rank1(int P, double v, const double *q, double *hess)
{
    int c, c2;
    for (c = 0; c < P; c++) {
        const double a = v * q[c];
        for (c2 = c; c2 < P; c2++) hess[c * P + c2] += a * q[c2];
    }
}

/* One point (or line) of a level's derivative pass, weight v (derivatives wc, or NULL when
 * fixed): with p = e . m and qc = e . dm/dc for the level's three eigenvectors e0, e_hi,
 * e_mid, dM/dc = sum v (m_c m^T + m m_c^T) + v_c m m^T gives A1 += e_hi . dM/dc e0,
 * A2 += e_mid . dM/dc e0 and the gradient's g += e0 . dM/dc e0. */
static void level_point(int P, double v, double pn, double p1, double p2, const double *qn,
                        const double *q1, const double *q2, const double *wc, double *A1,
                        double *A2, double *g)
{
    int c;
    for (c = 0; c < P; c++) {
        const double w = wc ? wc[c] : 0.0;
        A1[c] += v * (q1[c] * pn + p1 * qn[c]) + w * p1 * pn;
        A2[c] += v * (q2[c] * pn + p2 * qn[c]) + w * p2 * pn;
        g[c] += 2.0 * v * qn[c] * pn + w * pn * pn;
    }
}

/* The start of one level's derivative pass from the eigenvectors V of its moment matrix
 * (columns in ascending eigenvalue order): e0 of the smallest eigenvalue, e_hi of the
 * largest and e_mid of the middle one, and the sums A1, A2 and gsum set to zero. */
static void level_start(int P, const double V[9], double e0[3], double e_hi[3], double e_mid[3],
                        double *A1, double *A2, double *gsum)
{
    int c;
    col3(V, 0, e0);
    col3(V, 2, e_hi);
    col3(V, 1, e_mid);
    for (c = 0; c < P; c++) A1[c] = A2[c] = gsum[c] = 0.0;
}

/* The end of one level (lines for J1, groups for J2) once its sums A1, A2 and gsum are
 * formed: the eigenvector derivative de (eq. 30) for the next level and, when the level's
 * cost is used (weight gamma), its gradient and Hessian terms. */
static void level_finish(int P, const double *A1, const double *A2, double gap1, double gap2,
                         const double *e1, const double *e2, double *de, int used, double gamma,
                         const double *gsum, double *grad, double *hess)
{
    int c;
    eigvec_derivative(P, A1, A2, gap1, gap2, e1, e2, de);
    if (!used) return;
    if (grad)
        for (c = 0; c < P; c++) grad[c] += gsum[c] / gamma;
    if (hess) eigvec_hessian_term(P, A1, A2, gap1, gap2, gamma, hess);
}

/* Eigen-decomposition of a moment matrix with the error mapped to eigcal codes. */
static int eig_moment(const double S[9], double *w, double *V)
{
    int rc = eigcal_eig3_sym(S, w, V);
    if (rc) return rc;
    if (!(w[1] - w[0] > 0.0) || !(w[2] - w[0] > 0.0)) return EIGCAL_EDATA;
    return EIGCAL_OK;
}

/* Per point of a line, what the derivative pass needs again: the record of
 * eigcal_model_ray_fit with EIGCAL_FIT_BASE (19 doubles: the ray, the pixel weight and the
 * values its derivatives are made of). The moment pass keeps it for the first points of
 * each line in a buffer on the stack (not with EIGCAL_SMALL: 48 KB, 323 points; 24 KB had
 * left 12 % of the bench's points, on lines of up to 245, to be evaluated twice), so that
 * the derivative pass reads it instead of evaluating the model again; points beyond it are
 * evaluated again, to the same bits. */
#define POINT_CACHE_DOUBLES 6144
#define POINT_REC (EIGCAL_FIT_REC_FIXED + EIGCAL_FIT_BASE_DOUBLES)

/* The ray of a point record. */
static void rec_ray(const double *rec, double ray[3])
{
    ray[0] = rec[0] * rec[2];
    ray[1] = rec[1] * rec[2];
    ray[2] = rec[3];
}

#ifdef EIGCAL_SMALL
/* The ray m, t = dm/dtheta and g of a point record (eigcal_model_ray_fit) against v:
 * m . v, t . v and g . v, from e . v and (ey, -ex) . v. */
static void rec_dots(const double *rec, const double v[3], double *pv, double *tv, double *gv)
{
    const double e = rec[0] * v[0] + rec[1] * v[1], f = rec[1] * v[0] - rec[0] * v[1];
    *pv = rec[2] * e + rec[3] * v[2];
    *tv = rec[3] * e - rec[2] * v[2];
    *gv = rec[4] * f;
}

/* Firmware: the same sums from the three vectors v . dm/dc and level_point (smaller code,
 * the last bits differ). */
static void line_point(int P, const double *pt, const double n[3], const double n1[3],
                       const double n2[3], double *A1, double *A2, double *gs, double *qn)
{
    const double *beta = pt + EIGCAL_FIT_REC_FIXED;
    double q1[EIGCAL_MAX_PARAMS], q2[EIGCAL_MAX_PARAMS], pn, p1, p2, tn, t1, t2, gn, g1, g2;
    int c;
    rec_dots(pt, n, &pn, &tn, &gn);
    rec_dots(pt, n1, &p1, &t1, &g1);
    rec_dots(pt, n2, &p2, &t2, &g2);
    for (c = 0; c < P; c++) { /* d m / dc . v = alpha_c (g . v) + beta_c (t . v) */
        const double al = c == 0 ? -pt[1] : (c == 1 ? pt[0] : 0.0);
        qn[c] = al * gn + beta[c] * tn;
        q1[c] = al * g1 + beta[c] * t1;
        q2[c] = al * g2 + beta[c] * t2;
    }
    level_point(P, pt[5], pn, p1, p2, qn, q1, q2, beta + P, A1, A2, gs);
}
#endif

#ifndef EIGCAL_SMALL
/* A line's derivative sums, two points at a time (one in each lane: core/lane2.h). With the
 * factors of eigcal_fit_factors2, the
 * parameter c = 2 + k (k = 1..K) enters every term of a point through rho^(2k) alone:
 *   A_j[2+k] += t2^k (B y_j + F z_j + (2k+1) E z_j)              (line_point's sums, j = 0..2)
 *   H[c][2+k] += t2^k v q_c B tn  (c = 0, 1, 2),   H[2+k][2+k'] += t2^(k+k') v (B tn)^2
 * (the Gauss-Newton term v q q^T with q_(2+k) = t2^k B tn), so that the K x K block takes
 * 2K - 1 sums per point instead of K (K + 1) / 2, and no per-parameter vector is formed. */
struct line_sums {
    lane2 a[3][3]; /* gs (n), A1 (n1), A2 (n2) at c < 3 */
    lane2 h3[6];   /* H[c][c'], c <= c' < 3 */
    struct {
        lane2 a[3];  /* gs, A1, A2 at c = 2 + k */
        lane2 hx[3]; /* H[c][2+k], c < 3 */
        lane2 hk[2]; /* sums of v (B tn)^2 t2^j, j = 2k - 1 and 2k */
    } k[EIGCAL_MAX_DEGREE + 1]; /* k = 1..K */
};

/* n point records (EIGCAL_FIT_BASE, stride apart) into s: e the line's eigenvectors n, n1,
 * n2, hs the Gauss-Newton factor (2 / gamma), gn whether the Gauss-Newton sums are wanted,
 * weight whether the records carry the pixel weight. */
static void line_chunk(const struct eigcal_fit_consts *fc, const double *rec, int n, size_t stride,
                       const double *const e[3], double hs, int gn, int weight, struct line_sums *restrict s)
{
    const int K = fc->degree;
    static const double pad[POINT_REC]; /* weight 0: adds 0 */
    int i, j, k;
    for (i = 0; i < n; i += 2) {
        const double *const p = rec + (size_t)i * stride, *const q = i + 1 < n ? p + stride : pad;
        const lane2 ex = l2_load(p, q), ey = l2_load(p + 1, q + 1), st = l2_load(p + 2, q + 2);
        const lane2 ct = l2_load(p + 3, q + 3), g0 = l2_load(p + 4, q + 4), w = l2_load(p + 5, q + 5);
        lane2 fa[EIGCAL_FIT_FACTORS];
        eigcal_fit_factors2(fc, p, q, weight, fa);
        const lane2 b0 = fa[EIGCAL_FF_BETA], b1 = fa[EIGCAL_FF_BETA + 1], b2 = fa[EIGCAL_FF_BETA + 2];
        const lane2 d0 = fa[EIGCAL_FF_DW], d1 = fa[EIGCAL_FF_DW + 1], d2 = fa[EIGCAL_FF_DW + 2];
        const lane2 B = fa[EIGCAL_FF_B], E = fa[EIGCAL_FF_E], F = fa[EIGCAL_FF_F], t2 = fa[EIGCAL_FF_T2];
        lane2 pv[3], tv[3], gv[3], wk[3], v2[3], G[3], rk = t2, t;
        for (j = 0; j < 3; j++) { /* m, t = dm/dtheta and g against e_j (rec_dots) */
            const lane2 vx = l2_set(e[j][0]), vy = l2_set(e[j][1]), vz = l2_set(e[j][2]);
            const lane2 ee = l2_add(l2_mul(ex, vx), l2_mul(ey, vy)), ff = l2_sub(l2_mul(ey, vx), l2_mul(ex, vy));
            pv[j] = l2_add(l2_mul(st, ee), l2_mul(ct, vz));
            tv[j] = l2_sub(l2_mul(ct, ee), l2_mul(st, vz));
            gv[j] = l2_mul(g0, ff);
        }
        for (j = 0; j < 3; j++) { /* line_point's X, Y, Z for e_j (j = 0: the gradient's) */
            const lane2 x = l2_mul(w, l2_add(l2_mul(gv[j], pv[0]), l2_mul(pv[j], gv[0])));
            const lane2 y = l2_mul(w, l2_add(l2_mul(tv[j], pv[0]), l2_mul(pv[j], tv[0])));
            const lane2 z = l2_mul(pv[j], pv[0]);
            const lane2 v = l2_mul(E, z);
            lane2 *const a = s->a[j];
            v2[j] = l2_add(v, v);
            wk[j] = l2_add(l2_add(l2_mul(B, y), l2_mul(F, z)), v);
            /* alpha = (-ey, ex, 0, ..., 0) */
            a[0] = l2_add(a[0], l2_sub(l2_add(l2_mul(b0, y), l2_mul(d0, z)), l2_mul(ey, x)));
            a[1] = l2_add(a[1], l2_add(l2_add(l2_mul(b1, y), l2_mul(d1, z)), l2_mul(ex, x)));
            a[2] = l2_add(a[2], l2_add(l2_mul(b2, y), l2_mul(d2, z)));
        }
        if (gn) {
            const lane2 tn = tv[0], gnv = gv[0], vw = l2_mul(w, l2_set(hs)), Q = l2_mul(B, tn);
            const lane2 q0 = l2_sub(l2_mul(b0, tn), l2_mul(ey, gnv)), q1 = l2_add(l2_mul(b1, tn), l2_mul(ex, gnv));
            const lane2 q2 = l2_mul(b2, tn);
            const lane2 vq0 = l2_mul(vw, q0), vq1 = l2_mul(vw, q1), vq2 = l2_mul(vw, q2), vQ = l2_mul(vw, Q);
            G[0] = l2_mul(vq0, Q);
            G[1] = l2_mul(vq1, Q);
            G[2] = l2_mul(vq2, Q);
            t = l2_mul(vQ, Q);
            s->h3[0] = l2_add(s->h3[0], l2_mul(vq0, q0));
            s->h3[1] = l2_add(s->h3[1], l2_mul(vq0, q1));
            s->h3[2] = l2_add(s->h3[2], l2_mul(vq0, q2));
            s->h3[3] = l2_add(s->h3[3], l2_mul(vq1, q1));
            s->h3[4] = l2_add(s->h3[4], l2_mul(vq1, q2));
            s->h3[5] = l2_add(s->h3[5], l2_mul(vq2, q2));
        } else
            G[0] = G[1] = G[2] = t = l2_zero();
        for (k = 1; k <= K; k++) { /* rk = t2^k, t = v (B tn)^2 t2^(2k - 2) */
            lane2 *const a = s->k[k].a, *const hx = s->k[k].hx, *const hk = s->k[k].hk;
            for (j = 0; j < 3; j++) {
                wk[j] = l2_add(wk[j], v2[j]); /* B y + F z + (2k+1) E z */
                a[j] = l2_add(a[j], l2_mul(rk, wk[j]));
                hx[j] = l2_add(hx[j], l2_mul(rk, G[j]));
            }
            t = l2_mul(t, t2);
            hk[0] = l2_add(hk[0], t);
            t = l2_mul(t, t2);
            hk[1] = l2_add(hk[1], t);
            rk = l2_mul(rk, t2);
        }
    }
}

/* The derivative pass of line k (points i0..i1, with the records of its first cap points in
 * cache from the moment pass, the others evaluated again cap at a time): its sums A1, A2, gs
 * (zero on entry) along its eigenvectors n, n1, n2, and its Gauss-Newton terms, factor hs,
 * added to hess's upper triangle (hess NULL: none). */
static int line_derivs(const struct eigcal_model *m, const struct eigcal_lines *L, int k, int pixel,
                       double *cache, int cap, const double n[3], const double n1[3],
                       const double n2[3], double hs, double *hess, double *A1, double *A2, double *gs)
{
    const int P = m->degree + 3, K = m->degree, i0 = L->line_start[k], i1 = L->line_start[k + 1];
    const int what = pixel ? EIGCAL_FIT_WEIGHT : 0;
    const size_t pr = POINT_REC;
    const double *const e[3] = {n, n1, n2};
    double *const out[3] = {gs, A1, A2};
    struct line_sums s;
    struct eigcal_fit_consts fc;
    int i, j, c, c2, rc;
    eigcal_fit_consts(m, &fc);
    for (j = 0; j < 3; j++) {
        for (c = 0; c < 3; c++) s.a[j][c] = l2_zero();
        for (c = 1; c <= K; c++) s.k[c].a[j] = s.k[c].hx[j] = l2_zero();
    }
    for (c = 0; c < 6; c++) s.h3[c] = l2_zero();
    for (c = 1; c <= K; c++) s.k[c].hk[0] = s.k[c].hk[1] = l2_zero();
    for (i = i0; i < i1; i += cap) {
        const int cnt = i1 - i < cap ? i1 - i : cap;
        for (j = 0; i > i0 && j < cnt; j++) { /* beyond the moment pass's records */
            rc = eigcal_model_ray_fit(m, L->xy[2 * (i + j)], L->xy[2 * (i + j) + 1], what | EIGCAL_FIT_BASE,
                                      cache + (size_t)j * pr);
            if (rc) return rc;
        }
        line_chunk(&fc, cache, cnt, pr, e, hs, hess != NULL, pixel, &s);
    }
    for (j = 0; j < 3; j++) {
        for (c = 0; c < 3; c++) out[j][c] += l2_sum(s.a[j][c]);
        for (c = 1; c <= K; c++) out[j][2 + c] += l2_sum(s.k[c].a[j]);
    }
    if (!hess) return EIGCAL_OK;
    for (c = 0, i = 0; c < 3; c++)
        for (c2 = c; c2 < 3; c2++) hess[c * P + c2] += l2_sum(s.h3[i++]);
    for (c = 0; c < 3; c++)
        for (c2 = 1; c2 <= K; c2++) hess[c * P + 2 + c2] += l2_sum(s.k[c2].hx[c]);
    for (c = 1; c <= K; c++) /* t2^(c + c2) is the sum j = c + c2 */
        for (c2 = c; c2 <= K; c2++) hess[(2 + c) * P + 2 + c2] += l2_sum(s.k[(c + c2 + 1) / 2].hk[(c + c2 + 1) % 2]);
    return EIGCAL_OK;
}
#endif

/* The moment matrix of line k (eigcal_cost_line_moment); with cache (cap points of POINT_REC
 * doubles) the first points' records are kept there, with the values of their derivatives
 * (EIGCAL_FIT_BASE: eigcal_fit_factors2 forms them). */
static int line_moment(const struct eigcal_model *m, const struct eigcal_lines *L, int k,
                       int pixel_weights, double r_max, double S[9], double *cache, int cap)
{
    const int i0 = L->line_start[k], i1 = L->line_start[k + 1];
    const int what = pixel_weights ? EIGCAL_FIT_WEIGHT : 0;
    int i, rc;
    for (i = 0; i < 9; i++) S[i] = 0.0;
    for (i = i0; i < i1; i++) {
        double rec_l[EIGCAL_FIT_REC_FIXED], *rec = rec_l, ray[3];
        const double dx = L->xy[2 * i] - m->u0, dy = L->xy[2 * i + 1] - m->v0;
        const int cached = cache && i - i0 < cap;
        if (dx * dx + dy * dy > r_max * r_max) return EIGCAL_EDOMAIN;
        if (cached) rec = cache + (size_t)(i - i0) * POINT_REC;
        rc = eigcal_model_ray_fit(m, L->xy[2 * i], L->xy[2 * i + 1],
                                  cached ? what | EIGCAL_FIT_BASE : what, rec);
        if (rc) return rc;
        rec_ray(rec, ray);
        moment_add(S, rec[5], ray);
    }
    S[3] = S[1];
    S[6] = S[2];
    S[7] = S[5];
    return EIGCAL_OK;
}

int eigcal_cost_line_moment(const struct eigcal_model *m, const struct eigcal_lines *L, int k,
                            int pixel_weights, double r_max, double S[9])
{
    return line_moment(m, L, k, pixel_weights, r_max, S, NULL, 0);
}

int eigcal_cost_eval(const struct eigcal_model *m, const struct eigcal_lines *L, unsigned use,
                     const double gamma[3], double j[3], double *total, double *grad,
                     double *hess, double *work, size_t work_len)
{
    const int P = m->degree + 3;
    const int want_d = grad != NULL || hess != NULL;
    const int use_c = (use & EIGCAL_USE_COLLINEAR) && gamma[0] > 0.0;
    const int use_p = (use & EIGCAL_USE_PARALLEL) && gamma[1] > 0.0 && L->ngroups > 0;
    const int use_o = (use & EIGCAL_USE_ORTHO) && gamma[2] > 0.0 && L->northo > 0;
    const int need_groups = use_p || use_o;
    const int pixel = (use & EIGCAL_USE_PIXEL_WEIGHTS) != 0;
    const size_t rl = rec_len(P);
    double jj[3] = {0.0, 0.0, 0.0};
    double *lines_w, *groups_w, *g_loc, *by_group, *group_start;
    double theta_max, r_max;
#ifndef EIGCAL_SMALL
    double cache[POINT_CACHE_DOUBLES];
    const int cap = POINT_CACHE_DOUBLES / POINT_REC;
#else
    double *const cache = NULL; /* firmware: no 48 KB of stack; the points are evaluated again */
    const int cap = 0;
#endif
    int rc, k, g, c, c2;

    if (P > EIGCAL_MAX_PARAMS) return EIGCAL_EINVAL;
    rc = eigcal_model_check(m);
    if (rc) return rc;
    rc = eigcal_lines_check(L);
    if (rc) return rc;
    if (!use_c && !use_p && !use_o) return EIGCAL_EINVAL;
    if (use & ~(unsigned)(EIGCAL_USE_ALL | EIGCAL_USE_PIXEL_WEIGHTS)) return EIGCAL_EINVAL;
    if (work_len < eigcal_cost_work_doubles(P, L->nlines)) return EIGCAL_ENOMEM;
    rc = eigcal_model_limits(m, &theta_max, &r_max);
    if (rc) return rc;

    lines_w = work;
    groups_w = lines_w + (size_t)L->nlines * rl;
    g_loc = groups_w + (size_t)L->ngroups * rl; /* P <= 16 scratch doubles */
    by_group = g_loc + 16;                       /* nlines line indices, sorted by group */
    group_start = by_group + L->nlines;          /* ngroups + 1 offsets into by_group */
    if (grad)
        for (c = 0; c < P; c++) grad[c] = 0.0;
    if (hess)
        for (c = 0; c < P * P; c++) hess[c] = 0.0;

    /* ---- lines: J1 and the normals (needed by J2, J3 too) ---- */
    for (k = 0; k < L->nlines; k++) {
        double *rec = lines_w + (size_t)k * rl;
        double *w = rec, *V = rec + 3, *A1 = rec + REC_FIXED, *A2 = A1 + P, *dn = A2 + P;
        double S[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0};
        const int in_group = L->line_group && L->line_group[k] >= 0;
        if (!use_c && !(need_groups && in_group)) continue;
        rc = line_moment(m, L, k, pixel, r_max, S, want_d ? cache : NULL, cap);
        if (rc) return rc;
        rc = eig_moment(S, w, V);
        if (rc) return rc;
        if (use_c) jj[0] += w[0] > 0.0 ? w[0] : 0.0;
        if (!want_d) continue;
        {
            double n[3], n1[3], n2[3], gn[EIGCAL_MAX_PARAMS];
            const double gap1 = w[2] - w[0], gap2 = w[1] - w[0];
            const double hs = 2.0 / gamma[0]; /* the Gauss-Newton term's factor */
            const int gn_hess = use_c && hess != NULL;
            level_start(P, V, n, n1, n2, A1, A2, gn);
#ifndef EIGCAL_SMALL
            rc = line_derivs(m, L, k, pixel, cache, cap, n, n1, n2, hs, gn_hess ? hess : NULL, A1, A2, gn);
            if (rc) return rc;
#else
            int i;
            for (i = L->line_start[k]; i < L->line_start[k + 1]; i++) {
                double rec_l[EIGCAL_FIT_REC_FIXED + 2 * EIGCAL_MAX_PARAMS], qa[EIGCAL_MAX_PARAMS];
                rc = eigcal_model_ray_fit(m, L->xy[2 * i], L->xy[2 * i + 1],
                                          EIGCAL_FIT_DERIV | (pixel ? EIGCAL_FIT_WEIGHT : 0), rec_l);
                if (rc) return rc;
                line_point(P, rec_l, n, n1, n2, A1, A2, gn, qa);
                if (gn_hess) hess_rank1(P, rec_l[5] * hs, qa, hess);
            }
#endif
            level_finish(P, A1, A2, gap1, gap2, n1, n2, dn, use_c, gamma[0], gn, grad, hess);
        }
    }

    /* ---- groups: J2 and the directions l_g (needed by J3 too) ---- */
    if (need_groups) {
        /* The lines of each group in index order (a stable counting sort, the indices held
         * as doubles, exact below 2^53), so that both passes below visit each group's lines
         * in the order a scan of all lines per group did, with the same sums, in time
         * linear in the lines: the scan per group was quadratic (10^5 lines in 11111
         * groups spent about 10 s per evaluation in it). */
        for (g = 0; g <= L->ngroups; g++) group_start[g] = 0.0;
        for (k = 0; L->line_group && k < L->nlines; k++)
            if (L->line_group[k] >= 0) group_start[L->line_group[k] + 1] += 1.0;
        for (g = 0; g < L->ngroups; g++) group_start[g + 1] += group_start[g];
        for (k = 0; L->line_group && k < L->nlines; k++) /* group_start[g] moves to its end */
            if (L->line_group[k] >= 0) by_group[(size_t)group_start[L->line_group[k]]++] = (double)k;
        for (g = L->ngroups; g > 0; g--) group_start[g] = group_start[g - 1];
        group_start[0] = 0.0;
        for (g = 0; g < L->ngroups; g++) {
            double *rec = groups_w + (size_t)g * rl;
            double *w = rec, *V = rec + 3, *B1 = rec + REC_FIXED, *B2 = B1 + P, *dl = B2 + P;
            double S[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0};
            double l[3], l1[3], l2[3];
            const int j0 = (int)group_start[g], j1 = (int)group_start[g + 1];
            const int count = j1 - j0;
            int q;
            for (q = j0; q < j1; q++) {
                const double *n;
                double nn[3];
                k = (int)by_group[q];
                const double v = L->line_weight ? L->line_weight[k] : 1.0;
                n = lines_w + (size_t)k * rl + 3;
                col3(n, 0, nn);
                moment_add(S, v, nn);
            }
            S[3] = S[1];
            S[6] = S[2];
            S[7] = S[5];
            /* A group of fewer than two lines (or of coincident lines) has no direction:
             * it is marked (w[0] < 0) and left out of J2 and J3, not an error. */
            rc = count >= 2 ? eig_moment(S, w, V) : EIGCAL_EDATA;
            if (rc == EIGCAL_EDATA) {
                w[0] = -1.0;
                continue;
            }
            if (rc) return rc;
            /* rounding can leave mu_min a hair below zero: keep the marker unambiguous */
            if (w[0] < 0.0) w[0] = 0.0;
            if (use_p) jj[1] += w[0] > 0.0 ? w[0] : 0.0;
            if (!want_d) continue;
            level_start(P, V, l, l1, l2, B1, B2, g_loc);
            for (q = j0; q < j1; q++) {
                const double *lrec, *dn;
                double nn[3], pl, p1, p2, ql[EIGCAL_MAX_PARAMS], q1[EIGCAL_MAX_PARAMS], q2[EIGCAL_MAX_PARAMS];
                k = (int)by_group[q];
                lrec = lines_w + (size_t)k * rl;
                dn = lrec + REC_FIXED + 2 * P;
                const double v = L->line_weight ? L->line_weight[k] : 1.0;
                col3(lrec + 3, 0, nn);
                pl = dot3(nn, l);
                p1 = dot3(nn, l1);
                p2 = dot3(nn, l2);
                for (c = 0; c < P; c++) {
                    ql[c] = dot3(dn + 3 * c, l);
                    q1[c] = dot3(dn + 3 * c, l1);
                    q2[c] = dot3(dn + 3 * c, l2);
                }
                level_point(P, v, pl, p1, p2, ql, q1, q2, NULL, B1, B2, g_loc);
                if (use_p && hess) hess_rank1(P, 2.0 * v / gamma[1], ql, hess);
            }
            level_finish(P, B1, B2, w[2] - w[0], w[1] - w[0], l1, l2, dl, use_p, gamma[1], g_loc,
                         grad, hess);
        }
    }

    /* ---- orthogonal pairs: J3 ---- */
    if (use_o) {
        int p;
        for (p = 0; p < L->northo; p++) {
            const double *ra = groups_w + (size_t)L->ortho[2 * p] * rl;
            const double *rb = groups_w + (size_t)L->ortho[2 * p + 1] * rl;
            double la[3], lb[3], d;
            if (ra[0] < 0.0 || rb[0] < 0.0) continue;
            col3(ra + 3, 0, la);
            col3(rb + 3, 0, lb);
            const double u = L->ortho_weight ? L->ortho_weight[p] : 1.0;
            d = dot3(la, lb);
            jj[2] += u * d * d;
            if (!want_d) continue;
            {
                const double *dla = ra + REC_FIXED + 2 * P, *dlb = rb + REC_FIXED + 2 * P;
                double D[EIGCAL_MAX_PARAMS];
                for (c = 0; c < P; c++) {
                    D[c] = dot3(dla + 3 * c, lb) + dot3(la, dlb + 3 * c);
                    if (grad) grad[c] += 2.0 * u * d * D[c] / gamma[2];
                }
                if (hess)
                    for (c = 0; c < P; c++)
                        for (c2 = c; c2 < P; c2++) hess[c * P + c2] += 2.0 * u * D[c] * D[c2] / gamma[2];
            }
        }
    }

    rc = derivs_finish(P, grad, hess);
    {
        double t = 0.0;
        if (use_c) t += jj[0] / gamma[0];
        if (use_p) t += jj[1] / gamma[1];
        if (use_o) t += jj[2] / gamma[2];
        if (!isfinite(t) || rc) return EIGCAL_ENONFINITE;
        if (total) *total = t;
    }
    if (j) {
        j[0] = jj[0];
        j[1] = jj[1];
        j[2] = jj[2];
    }
    return EIGCAL_OK;
}

#ifndef EIGCAL_SMALL /* diagnostics for the host tools (see eigcal/cost.h) */
int eigcal_cost_line_stats(const struct eigcal_model *m, const struct eigcal_lines *L,
                           struct eigcal_line_stat *stats)
{
    double theta_max, r_max;
    int k, rc = eigcal_lines_check(L);
    if (rc) return rc;
    rc = eigcal_model_limits(m, &theta_max, &r_max);
    if (rc) return rc;
    for (k = 0; k < L->nlines; k++) {
        struct eigcal_line_stat *st = stats + k;
        double S[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0}, w[3], V[9], first[3] = {0, 0, 1}, best = 2.0;
        double last[3] = {0, 0, 1};
        const int i0 = L->line_start[k], i1 = L->line_start[k + 1];
        int i;
        st->npoints = i1 - i0;
        st->theta_min = 10.0;
        st->theta_max = 0.0;
        for (i = i0; i < i1; i++) {
            double ray[3], t;
            const double dx = L->xy[2 * i] - m->u0, dy = L->xy[2 * i + 1] - m->v0;
            if (dx * dx + dy * dy > r_max * r_max) return EIGCAL_EDOMAIN;
            rc = eigcal_model_ray(m, L->xy[2 * i], L->xy[2 * i + 1], ray, NULL);
            if (rc) return rc;
            t = acos(ray[2] > 1.0 ? 1.0 : (ray[2] < -1.0 ? -1.0 : ray[2]));
            if (t < st->theta_min) st->theta_min = t;
            if (t > st->theta_max) st->theta_max = t;
            if (i == i0) { first[0] = ray[0]; first[1] = ray[1]; first[2] = ray[2]; }
            last[0] = ray[0]; last[1] = ray[1]; last[2] = ray[2];
            S[0] += ray[0] * ray[0];
            S[1] += ray[0] * ray[1];
            S[2] += ray[0] * ray[2];
            S[4] += ray[1] * ray[1];
            S[5] += ray[1] * ray[2];
            S[8] += ray[2] * ray[2];
        }
        S[3] = S[1];
        S[6] = S[2];
        S[7] = S[5];
        rc = eigcal_eig3_sym(S, w, V);
        if (rc) return rc;
        st->lambda_min = w[0] > 0.0 ? w[0] : 0.0;
        st->rms_angle = sqrt(st->lambda_min / (double)st->npoints);
        best = dot3(first, last);
        st->span = acos(best > 1.0 ? 1.0 : (best < -1.0 ? -1.0 : best));
        col3(V, 0, st->normal);
        st->axis_angle = asin(fabs(st->normal[2]) > 1.0 ? 1.0 : fabs(st->normal[2]));
    }
    return EIGCAL_OK;
}
#endif

int eigcal_cost_stat_weights(const struct eigcal_model *m, const struct eigcal_lines *L, unsigned use,
                             double sigma2, double *line_weight, double *ortho_weight,
                             double *work, size_t work_len)
{
    /* The normals' covariance from the point noise: for the line fit with residuals
     * sqrt(w)(n . m) of variance sigma2, cov(n) = sigma2 sum_i n_i n_i^T / (lambda_i -
     * lambda_min) (i over the two other eigenvectors); so Var(l . n_k) = sigma2 sum_i
     * (l . n_i)^2 / gap_i. Likewise, with N weighted by the inverses of those variances,
     * cov(l) = sum_i l_i l_i^T / (mu_i - mu_min) and Var(l_a . l_b) follows. */
    const int P = m->degree + 3;
    const size_t rl = rec_len(P);
    const double one[3] = {1.0, 1.0, 1.0};
    struct eigcal_lines W = *L;
    double *lines_w = work, *groups_w = work + (size_t)L->nlines * rl;
    int k, g, p, pass, rc;
    if (!(sigma2 > 0.0) || !isfinite(sigma2)) return EIGCAL_EINVAL;
    for (k = 0; k < L->nlines; k++) line_weight[k] = 1.0 / sigma2;
    for (p = 0; p < L->northo; p++) ortho_weight[p] = 1.0;
    W.ortho_weight = NULL;
    /* Two passes: the first finds l with unit line weights, the second with the new ones. */
    for (pass = 0; pass < 2; pass++) {
        W.line_weight = pass ? line_weight : NULL;
        rc = eigcal_cost_eval(m, &W, (use & EIGCAL_USE_PIXEL_WEIGHTS) | EIGCAL_USE_ALL, one, NULL, NULL, NULL, NULL,
                              work, work_len);
        if (rc) return rc;
        if (pass == 1) break;
        for (k = 0; k < L->nlines; k++) {
            const double *rec = lines_w + (size_t)k * rl, *w = rec, *V = rec + 3;
            const double *gr;
            double l[3], n1[3], n2[3], a, b, var;
            g = L->line_group ? L->line_group[k] : -1;
            if (g < 0) continue;
            gr = groups_w + (size_t)g * rl;
            if (gr[0] < 0.0) continue;
            col3(gr + 3, 0, l);
            col3(V, 2, n1);
            col3(V, 1, n2);
            a = dot3(l, n1);
            b = dot3(l, n2);
            var = sigma2 * (a * a / (w[2] - w[0]) + b * b / (w[1] - w[0]));
            line_weight[k] = var > 0.0 && isfinite(var) ? 1.0 / var : 1.0 / sigma2;
        }
    }
    for (p = 0; p < L->northo; p++) {
        const double *ra = groups_w + (size_t)L->ortho[2 * p] * rl;
        const double *rb = groups_w + (size_t)L->ortho[2 * p + 1] * rl;
        double la[3], lb[3], a1[3], a2[3], b1[3], b2[3], var, x, y, z, t;
        if (ra[0] < 0.0 || rb[0] < 0.0) continue;
        col3(ra + 3, 0, la);
        col3(ra + 3, 2, a1);
        col3(ra + 3, 1, a2);
        col3(rb + 3, 0, lb);
        col3(rb + 3, 2, b1);
        col3(rb + 3, 1, b2);
        x = dot3(lb, a1);
        y = dot3(lb, a2);
        z = dot3(la, b1);
        t = dot3(la, b2);
        var = x * x / (ra[2] - ra[0]) + y * y / (ra[1] - ra[0]) + z * z / (rb[2] - rb[0]) + t * t / (rb[1] - rb[0]);
        ortho_weight[p] = var > 0.0 && isfinite(var) ? 1.0 / var : 1.0;
    }
    return EIGCAL_OK;
}
