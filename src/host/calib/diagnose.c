/* Checks of a calibration against its own data: see host/calib/diagnose.h. */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "eigcal/cost_skew.h"
#include "eigcal/eig3.h"
#include "eigcal/linalg.h"
#include "host/calib/diagnose.h"
#include "host/util/errors.h"

#define DEG (180.0 / EIGCAL_PI)
#define DNAN ((double)NAN)

static double dot3(const double *a, const double *b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

static void cross3(const double *a, const double *b, double *c)
{
    c[0] = a[1] * b[2] - a[2] * b[1];
    c[1] = a[2] * b[0] - a[0] * b[2];
    c[2] = a[0] * b[1] - a[1] * b[0];
}

static void seterr(char *err, size_t errlen, const char *msg)
{
    if (err && errlen) snprintf(err, errlen, "%s", msg);
}

/* ------------------------------------------------------------------ jackknife */

double eigcal_diag_jackknife_std(const double *x, int n)
{
    double mean = 0.0, s = 0.0;
    int i;
    if (n < 2) return DNAN;
    for (i = 0; i < n; i++) mean += x[i];
    mean /= (double)n;
    for (i = 0; i < n; i++) s += (x[i] - mean) * (x[i] - mean);
    return sqrt((double)(n - 1) / (double)n * s);
}

static int find_root(int *parent, int a)
{
    while (parent[a] != a) {
        parent[a] = parent[parent[a]];
        a = parent[a];
    }
    return a;
}

int eigcal_diag_units(const struct eigcal_lineset *ls, int mode, int *unit_of_group)
{
    int g, n = 0;
    int *tmp = malloc(sizeof(int) * (size_t)(ls->ngroups > 0 ? ls->ngroups : 1) * 2);
    if (!tmp) return -ENOMEM;
    if (mode == EIGCAL_JK_POSITION) {
        /* distinct positions in ascending order */
        int *pos = tmp, np = 0, i;
        for (g = 0; g < ls->ngroups; g++) {
            int v = eigcal_lineset_group_position(ls, g), j;
            if (v < 0) continue;
            for (j = 0; j < np && pos[j] != v; j++) {}
            if (j == np) pos[np++] = v;
        }
        for (i = 1; i < np; i++) {
            int v = pos[i], j = i;
            while (j > 0 && pos[j - 1] > v) { pos[j] = pos[j - 1]; j--; }
            pos[j] = v;
        }
        for (g = 0; g < ls->ngroups; g++) {
            int v = eigcal_lineset_group_position(ls, g), j;
            unit_of_group[g] = -1;
            for (j = 0; v >= 0 && j < np; j++)
                if (pos[j] == v) unit_of_group[g] = j;
        }
        n = np;
    } else {
        int *parent = tmp, *label = tmp + ls->ngroups, p;
        for (g = 0; g < ls->ngroups; g++) { parent[g] = g; label[g] = -1; }
        for (p = 0; p < ls->northo; p++) {
            int a = find_root(parent, ls->ortho[2 * p]), b = find_root(parent, ls->ortho[2 * p + 1]);
            if (a != b) parent[a] = b;
        }
        for (g = 0; g < ls->ngroups; g++) {
            int r = find_root(parent, g);
            if (label[r] < 0) label[r] = n++;
            unit_of_group[g] = label[r];
        }
    }
    free(tmp);
    return n;
}

int eigcal_diag_subset(const struct eigcal_lineset *ls, const int *unit_of_group, int leave,
                       struct eigcal_lineset *out)
{
    int *newidx = malloc(sizeof(int) * (size_t)(ls->ngroups > 0 ? ls->ngroups : 1));
    int g, k, p;
    eigcal_lineset_init(out, ls->width, ls->height);
    if (!newidx) return -ENOMEM;
    for (g = 0; g < ls->ngroups; g++) {
        newidx[g] = -1;
        if (unit_of_group[g] == leave && leave >= 0) continue;
        newidx[g] = eigcal_lineset_add_group(out, ls->group_id[g], ls->group_attrs ? ls->group_attrs[g] : NULL);
        if (newidx[g] < 0) goto fail;
    }
    for (p = 0; p < ls->northo; p++) {
        int a = newidx[ls->ortho[2 * p]], b = newidx[ls->ortho[2 * p + 1]];
        if (a >= 0 && b >= 0 && eigcal_lineset_add_ortho(out, a, b) < 0) goto fail;
    }
    for (k = 0; k < ls->nlines; k++) {
        int g0 = ls->line_group[k], i0 = ls->line_start[k];
        if (g0 >= 0 && newidx[g0] < 0) continue;
        if (eigcal_lineset_add_line(out, g0 >= 0 ? newidx[g0] : -1, ls->line_start[k + 1] - i0, ls->xy + 2 * i0) < 0)
            goto fail;
    }
    free(newidx);
    return 0;
fail:
    free(newidx);
    eigcal_lineset_free(out);
    return -ENOMEM;
}

int eigcal_diag_jackknife(const struct eigcal_lineset *ls, const struct eigcal_model *full, int unit,
                          eigcal_diag_fit_fn fn, void *user, const double *theta, int ntheta,
                          struct eigcal_jackknife *out, double *r_std, double *r_shift, char *err,
                          size_t errlen)
{
    const int P = full ? full->degree + 3 : 0;
    int *uog = NULL, n, i, c, t, rc = -EINVAL, used = 0;
    double *par = NULL, *rad = NULL, *col = NULL, *rfull = NULL;
    int *rbad = NULL;
    if (!ls || !full || !fn || !out || ntheta < 0 || (ntheta > 0 && (!theta || !r_std)) ||
        eigcal_model_check(full) != EIGCAL_OK) {
        seterr(err, errlen, "jackknife: bad arguments");
        return -EINVAL;
    }
    memset(out, 0, sizeof *out);
    out->nparams = P;
    uog = malloc(sizeof(int) * (size_t)(ls->ngroups > 0 ? ls->ngroups : 1));
    if (!uog) goto nomem;
    if (unit == EIGCAL_JK_AUTO) {
        int g, all = ls->ngroups > 0;
        for (g = 0; g < ls->ngroups; g++)
            if (eigcal_lineset_group_position(ls, g) < 0) all = 0;
        unit = EIGCAL_JK_PAIR;
        if (all) {
            n = eigcal_diag_units(ls, EIGCAL_JK_POSITION, uog);
            if (n < 0) goto nomem;
            if (n >= 3) unit = EIGCAL_JK_POSITION;
        }
    }
    if (unit != EIGCAL_JK_POSITION && unit != EIGCAL_JK_PAIR) {
        seterr(err, errlen, "jackknife: unknown unit");
        goto done;
    }
    n = eigcal_diag_units(ls, unit, uog);
    if (n < 0) goto nomem;
    out->unit = unit;
    out->nunits = n;
    if (n < 3) {
        if (err && errlen)
            snprintf(err, errlen, "jackknife: only %d %s to leave out; at least 3 are needed", n,
                     unit == EIGCAL_JK_POSITION ? "positions" : "orthogonal pairs or groups");
        goto done;
    }
    par = malloc(sizeof(double) * (size_t)n * (size_t)P);
    rad = malloc(sizeof(double) * ((size_t)n * (size_t)ntheta + 1));
    rbad = calloc((size_t)ntheta + 1, sizeof(int));
    col = malloc(sizeof(double) * (size_t)n);
    rfull = malloc(sizeof(double) * ((size_t)ntheta + 1));
    if (!par || !rad || !rbad || !col || !rfull) goto nomem;
    for (t = 0; t < ntheta; t++)
        if (eigcal_model_radius(full, theta[t], &rfull[t]) != EIGCAL_OK) rbad[t] = 1;
    for (i = 0; i < n; i++) {
        struct eigcal_lineset sub;
        struct eigcal_model m = *full;
        if (eigcal_diag_subset(ls, uog, i, &sub) != 0) goto nomem;
        if (fn(user, &sub, full, &m) != 0 || m.degree != full->degree || eigcal_model_check(&m) != EIGCAL_OK) {
            out->nfailed++;
            eigcal_lineset_free(&sub);
            continue;
        }
        eigcal_lineset_free(&sub);
        eigcal_model_get_params(&m, par + (size_t)used * (size_t)P);
        for (t = 0; t < ntheta; t++) {
            double r;
            if (eigcal_model_radius(&m, theta[t], &r) != EIGCAL_OK) {
                rbad[t] = 1;
                r = DNAN;
            }
            rad[(size_t)used * (size_t)ntheta + (size_t)t] = r;
        }
        used++;
    }
    out->nused = used;
    if (used < 3) {
        if (err && errlen)
            snprintf(err, errlen, "jackknife: only %d of %d replicate fits succeeded; at least 3 are needed", used, n);
        goto done;
    }
    {
        double cf[EIGCAL_MAX_PARAMS];
        eigcal_model_get_params(full, cf);
        for (c = 0; c < P; c++) {
            out->shift_max[c] = 0.0;
            for (i = 0; i < used; i++) {
                col[i] = par[(size_t)i * (size_t)P + (size_t)c];
                if (fabs(col[i] - cf[c]) > out->shift_max[c]) out->shift_max[c] = fabs(col[i] - cf[c]);
            }
            out->std_resampled[c] = eigcal_diag_jackknife_std(col, used);
        }
    }
    for (t = 0; t < ntheta; t++) {
        double sh = 0.0;
        if (rbad[t]) {
            r_std[t] = DNAN;
            if (r_shift) r_shift[t] = DNAN;
            continue;
        }
        for (i = 0; i < used; i++) {
            col[i] = rad[(size_t)i * (size_t)ntheta + (size_t)t];
            if (fabs(col[i] - rfull[t]) > sh) sh = fabs(col[i] - rfull[t]);
        }
        r_std[t] = eigcal_diag_jackknife_std(col, used);
        if (r_shift) r_shift[t] = sh;
    }
    rc = 0;
    goto done;
nomem:
    seterr(err, errlen, "jackknife: out of memory");
    rc = -ENOMEM;
done:
    free(uog);
    free(par);
    free(rad);
    free(rbad);
    free(col);
    free(rfull);
    return rc;
}

double eigcal_diag_combine(double analytic, double resampled, int *disagree)
{
    const int ka = analytic >= 0.0 && isfinite(analytic), kr = resampled >= 0.0 && isfinite(resampled);
    if (disagree)
        *disagree = ka && kr &&
                    (analytic > EIGCAL_DIAG_DISAGREE * resampled || resampled > EIGCAL_DIAG_DISAGREE * analytic);
    if (ka && kr) return analytic > resampled ? analytic : resampled;
    if (ka) return analytic;
    if (kr) return resampled;
    return DNAN;
}

static int coverage_status(const struct eigcal_model *m, const struct eigcal_lines *L, double *theta_min,
                           double *theta_max)
{
    struct eigcal_line_stat *st;
    int k, rc;
    double lo = HUGE_VAL, hi = 0.0;
    if (!m || !L || L->nlines < 1) return EIGCAL_EINVAL;
    st = malloc(sizeof *st * (size_t)L->nlines);
    if (!st) return EIGCAL_ENOMEM;
    rc = eigcal_cost_line_stats(m, L, st);
    if (rc == EIGCAL_OK)
        for (k = 0; k < L->nlines; k++) {
            if (st[k].theta_min < lo) lo = st[k].theta_min;
            if (st[k].theta_max > hi) hi = st[k].theta_max;
        }
    free(st);
    if (rc) return rc;
    if (theta_min) *theta_min = lo;
    if (theta_max) *theta_max = hi;
    return EIGCAL_OK;
}

void eigcal_diag_band(const double *theta, int n, double theta_min, double theta_max,
                      const double *analytic, const double *resampled, double *band, int *extrapolated,
                      int *disagree)
{
    double last = DNAN; /* the band at the last covered theta */
    int t;
    for (t = 0; t < n; t++) {
        int dis = 0;
        double b = eigcal_diag_combine(analytic ? analytic[t] : DNAN, resampled ? resampled[t] : DNAN, &dis);
        const int ex = theta[t] < theta_min || theta[t] > theta_max;
        if (theta[t] <= theta_max && isfinite(b)) last = b;
        if (theta[t] > theta_max && isfinite(last)) {
            const double q = (theta[t] - theta_max) / EIGCAL_DIAG_EXTRAP_SCALE;
            const double floor_b = last * (1.0 + q * q);
            if (!(b >= floor_b)) b = floor_b;
        }
        band[t] = b;
        if (extrapolated) extrapolated[t] = ex;
        if (disagree) disagree[t] = dis;
    }
}

/* ------------------------------------------------------------------ consistency */

/* The statistically weighted view of L at m for noise sigma2 (arrays owned by the caller). */
static int weighted_view(const struct eigcal_model *m, const struct eigcal_lines *L, unsigned use,
                         double sigma2, double *lw, double *ow, struct eigcal_lines *W)
{
    const int P = m->degree + 3;
    size_t nw = eigcal_lm_work_doubles(P, L->nlines);
    double *work = malloc(sizeof(double) * nw);
    int rc;
    if (!work) return EIGCAL_ENOMEM;
    rc = eigcal_cost_stat_weights(m, L, use, sigma2, lw, ow, work, nw);
    free(work);
    *W = *L;
    W->line_weight = lw;
    W->ortho_weight = ow;
    return rc;
}

static int consistency_status(const struct eigcal_model *m, const struct eigcal_lines *L, unsigned use,
                              double sigma, struct eigcal_consistency *out)
{
    const int P = m ? m->degree + 3 : 0;
    const unsigned pix = use & EIGCAL_USE_PIXEL_WEIGHTS;
    const double one[3] = {1.0, 1.0, 1.0};
    double *lw = NULL, *ow = NULL, *work = NULL;
    double H[3][EIGCAL_MAX_PARAMS * EIGCAL_MAX_PARAMS], Hs[EIGCAL_MAX_PARAMS * EIGCAL_MAX_PARAMS];
    double tmp[2 * EIGCAL_MAX_PARAMS], j[3], gamma[3], grad[EIGCAL_MAX_PARAMS];
    struct eigcal_lines W;
    size_t nw;
    int rc, i, c, singular = 0;
    if (!m || !L || !out || eigcal_model_check(m) != EIGCAL_OK) return EIGCAL_EINVAL;
    rc = eigcal_lines_check(L);
    if (rc) return rc;
    memset(out, 0, sizeof *out);
    eigcal_cost_dof(L, use, out->dof);
    for (i = 0; i < 3; i++) out->used[i] = out->dof[i] > 0.0;
    if (!out->used[0]) return EIGCAL_EDATA; /* the noise needs the collinearity term */
    nw = eigcal_lm_work_doubles(P, L->nlines);
    work = malloc(sizeof(double) * nw);
    lw = malloc(sizeof(double) * (size_t)L->nlines);
    ow = malloc(sizeof(double) * (size_t)(L->northo > 0 ? L->northo : 1));
    if (!work || !lw || !ow) {
        rc = EIGCAL_ENOMEM;
        goto done;
    }
    rc = eigcal_cost_eval(m, L, EIGCAL_USE_COLLINEAR | pix, one, j, NULL, NULL, NULL, work, nw);
    if (rc) goto done;
    /* Two passes when sigma is estimated: the leverage of J1 needs the weights, which need
     * sigma; a first sigma from dof1 alone is within P / dof1 of the final one. */
    out->sigma_estimated = !(sigma > 0.0);
    {
        double s2 = out->sigma_estimated ? j[0] / out->dof[0] : sigma * sigma;
        int pass;
        for (pass = 0; pass < (out->sigma_estimated ? 2 : 1); pass++) {
            if (!(s2 > 0.0) || !isfinite(s2)) {
                rc = EIGCAL_EDATA;
                goto done;
            }
            if (out->used[1] || out->used[2]) {
                rc = weighted_view(m, L, use, s2, lw, ow, &W);
                if (rc) goto done;
            } else {
                W = *L;
            }
            gamma[0] = s2;
            gamma[1] = 1.0;
            gamma[2] = 1.0;
            for (c = 0; c < P * P; c++) Hs[c] = 0.0;
            for (i = 0; i < 3; i++) {
                double ji[3];
                if (!out->used[i]) continue;
                rc = eigcal_cost_eval(m, &W, (1u << i) | pix, gamma, ji, NULL, grad, H[i], work, nw);
                if (rc) goto done;
                out->cost[i] = i == 0 ? ji[0] / s2 : ji[i];
                for (c = 0; c < P * P; c++) Hs[c] += H[i][c];
            }
            singular = eigcal_chol_inverse(P, Hs, tmp) != EIGCAL_OK;
            for (i = 0; i < 3; i++) {
                double tr = 0.0;
                int a, b;
                out->leverage[i] = 0.0;
                if (!out->used[i] || singular) continue;
                for (a = 0; a < P; a++)
                    for (b = 0; b < P; b++) tr += Hs[a * P + b] * H[i][b * P + a];
                out->leverage[i] = tr;
            }
            if (out->sigma_estimated) s2 = j[0] / (out->dof[0] - out->leverage[0]);
        }
        out->sigma = sqrt(gamma[0]);
        if (out->sigma_estimated) {
            /* the last pass's cost[0] used the previous s2: restate it with the final one */
            out->sigma = sqrt(s2);
            out->cost[0] = j[0] / s2;
        }
    }
    for (i = 0; i < 3; i++) {
        out->expected[i] = out->used[i] ? out->dof[i] - out->leverage[i] : 0.0;
        if (out->used[i] && !(out->expected[i] > 0.0)) out->expected[i] = out->dof[i];
        out->ratio[i] = out->used[i] && out->expected[i] > 0.0 ? out->cost[i] / out->expected[i] : 0.0;
    }
    rc = singular ? EIGCAL_ESINGULAR : EIGCAL_OK;
done:
    free(work);
    free(lw);
    free(ow);
    return rc;
}

int eigcal_diag_consistency_sentence(const struct eigcal_consistency *cs, int i, char *buf, size_t len)
{
    static const char *const what[3] = {"the lines are not straight", "the parallel families are not parallel",
                                        "the orthogonal pairs are not orthogonal"};
    if (len) buf[0] = '\0';
    if (!cs || i < 0 || i > 2 || !cs->used[i] || !(cs->ratio[i] > EIGCAL_DIAG_RATIO_WARN)) return 0;
    if (i == 0 && cs->sigma_estimated) return 0; /* 1 by construction */
    snprintf(buf, len, cs->ratio[i] >= 10.0 ? "%s: J%d is %.0f times its expected value under %.2g px of point noise"
                                            : "%s: J%d is %.2g times its expected value under %.2g px of point noise",
             what[i], i + 1, cs->ratio[i], cs->sigma);
    return 1;
}

/* ------------------------------------------------------------------ skew */

/* Per line: unit normal of the (pixel-weighted) plane and the travel vector m_last - m_first. */
static int line_plane(const struct eigcal_model *m, const struct eigcal_lines *L, int k, int pix,
                      double n[3], double travel[3])
{
    double S[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0}, w[3], V[9], first[3] = {0, 0, 0}, ray[3] = {0, 0, 0};
    const int i0 = L->line_start[k], i1 = L->line_start[k + 1];
    int i, rc;
    rc = eigcal_cost_line_moment(m, L, k, pix, INFINITY, S);
    if (rc == EIGCAL_OK) rc = eigcal_model_ray(m, L->xy[2 * i0], L->xy[2 * i0 + 1], first, NULL);
    if (rc == EIGCAL_OK) rc = eigcal_model_ray(m, L->xy[2 * i1 - 2], L->xy[2 * i1 - 1], ray, NULL);
    if (rc) return rc;
    rc = eigcal_eig3_sym(S, w, V);
    if (rc) return rc;
    n[0] = V[0];
    n[1] = V[3];
    n[2] = V[6];
    for (i = 0; i < 3; i++) travel[i] = ray[i] - first[i];
    {
        /* orient n along m_first x m_last, so that signed residuals mean the same thing on
         * every line of a family */
        double cx[3];
        cross3(first, ray, cx);
        if (dot3(cx, n) < 0.0)
            for (i = 0; i < 3; i++) n[i] = -n[i];
    }
    return EIGCAL_OK;
}

static int skew_status(const struct eigcal_model *m, const struct eigcal_lines *L, unsigned use,
                       struct eigcal_skew *out, double *pair_deg)
{
    const int pix = (use & EIGCAL_USE_PIXEL_WEIGHTS) != 0;
    struct eigcal_consistency cs;
    struct eigcal_lines W;
    double *lw = NULL, *ow = NULL, *nrm = NULL, *dir = NULL, *dev = NULL;
    int *ok = NULL;
    int rc, k, g, p;
    double sw = 0.0, swx = 0.0;
    if (!m || !L || !out) return EIGCAL_EINVAL;
    memset(out, 0, sizeof *out);
    if (L->northo < 1 || !L->line_group) return EIGCAL_EDATA;
    rc = consistency_status(m, L, use, 0.0, &cs);
    if (rc && rc != EIGCAL_ESINGULAR) return rc;
    out->ratio3 = cs.ratio[2];
    lw = malloc(sizeof(double) * (size_t)L->nlines);
    ow = malloc(sizeof(double) * (size_t)L->northo);
    nrm = malloc(sizeof(double) * 6 * (size_t)L->nlines);
    dir = malloc(sizeof(double) * 3 * (size_t)L->ngroups);
    ok = malloc(sizeof(int) * (size_t)L->ngroups);
    dev = malloc(sizeof(double) * (size_t)L->northo);
    if (!lw || !ow || !nrm || !dir || !ok || !dev) {
        rc = EIGCAL_ENOMEM;
        goto done;
    }
    rc = weighted_view(m, L, use, cs.sigma * cs.sigma, lw, ow, &W);
    if (rc) goto done;
    for (k = 0; k < L->nlines; k++) {
        if (L->line_group[k] < 0) continue;
        rc = line_plane(m, L, k, pix, nrm + 6 * k, nrm + 6 * k + 3);
        if (rc) goto done;
    }
    /* group directions as in the cost (eq. 34 with the line weights), oriented along the
     * summed travel of their lines */
    for (g = 0; g < L->ngroups; g++) {
        double S[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0}, w[3], V[9], tr[3] = {0, 0, 0};
        int count = 0;
        ok[g] = 0;
        for (k = 0; k < L->nlines; k++) {
            const double *n = nrm + 6 * k;
            if (L->line_group[k] != g) continue;
            S[0] += lw[k] * n[0] * n[0];
            S[1] += lw[k] * n[0] * n[1];
            S[2] += lw[k] * n[0] * n[2];
            S[4] += lw[k] * n[1] * n[1];
            S[5] += lw[k] * n[1] * n[2];
            S[8] += lw[k] * n[2] * n[2];
            tr[0] += nrm[6 * k + 3];
            tr[1] += nrm[6 * k + 4];
            tr[2] += nrm[6 * k + 5];
            count++;
        }
        if (count < 2) continue;
        S[3] = S[1];
        S[6] = S[2];
        S[7] = S[5];
        if (eigcal_eig3_sym(S, w, V) != EIGCAL_OK || !(w[1] > w[0])) continue;
        dir[3 * g] = V[0];
        dir[3 * g + 1] = V[3];
        dir[3 * g + 2] = V[6];
        if (dot3(dir + 3 * g, tr) < 0.0)
            for (k = 0; k < 3; k++) dir[3 * g + k] = -dir[3 * g + k];
        ok[g] = 1;
    }
    for (p = 0; p < L->northo; p++) {
        const int a = L->ortho[2 * p], b = L->ortho[2 * p + 1];
        double d;
        dev[p] = DNAN;
        if (!ok[a] || !ok[b]) continue;
        d = dot3(dir + 3 * a, dir + 3 * b);
        if (d > 1.0) d = 1.0;
        if (d < -1.0) d = -1.0;
        dev[p] = (acos(d) - 0.5 * EIGCAL_PI) * DEG; /* angle - 90 degrees */
        sw += ow[p];
        swx += ow[p] * dev[p];
        out->npairs++;
    }
    if (out->npairs < 1 || !(sw > 0.0)) {
        rc = EIGCAL_EDATA;
        goto done;
    }
    out->skew_deg = swx / sw;
    {
        double ss = 0.0;
        for (p = 0; p < L->northo; p++) {
            if (isnan(dev[p])) continue;
            ss += ow[p] * (dev[p] - out->skew_deg) * (dev[p] - out->skew_deg);
            if ((dev[p] > 0.0) == (out->skew_deg > 0.0)) out->nsame_sign++;
        }
        out->se_deg = out->npairs > 1 ? sqrt(ss / (sw * (double)(out->npairs - 1))) : 0.0;
    }
    if (pair_deg)
        for (p = 0; p < L->northo; p++) pair_deg[p] = dev[p];
    rc = EIGCAL_OK;
done:
    free(lw);
    free(ow);
    free(nrm);
    free(dir);
    free(ok);
    free(dev);
    return rc;
}

int eigcal_diag_skew_sentence(const struct eigcal_skew *s, char *buf, size_t len)
{
    if (len) buf[0] = '\0';
    if (!s || s->npairs < 1 || !(s->ratio3 > EIGCAL_DIAG_RATIO_WARN)) return 0;
    if (s->npairs > 1 && !(fabs(s->skew_deg) > 3.0 * s->se_deg)) {
        snprintf(buf, len,
                 "the orthogonal pairs are not orthogonal: J3 is %.0f times its expected value, "
                 "but without a common skew (%.2g +- %.2g degrees over %d pairs)",
                 s->ratio3, s->skew_deg, s->se_deg, s->npairs);
        return 1;
    }
    snprintf(buf, len,
             "the orthogonal pairs are not orthogonal: about %.2g degrees of skew "
             "(J3 is %.0f times its expected value; %d of %d pairs share the sign)",
             fabs(s->skew_deg), s->ratio3, s->nsame_sign, s->npairs);
    return 1;
}

/* The memory of a weighted fit: nw doubles of work, a weight per line and per ortho pair. */
struct wbufs {
    double *work, *lw, *ow;
    size_t nw;
};

static void wbufs_free(struct wbufs *b)
{
    free(b->work);
    free(b->lw);
    free(b->ow);
}

static int wbufs_alloc(struct wbufs *b, size_t nw, const struct eigcal_lines *L)
{
    b->nw = nw;
    b->work = malloc(sizeof(double) * nw);
    b->lw = malloc(sizeof(double) * (size_t)L->nlines);
    b->ow = malloc(sizeof(double) * (size_t)(L->northo > 0 ? L->northo : 1));
    if (b->work && b->lw && b->ow) return EIGCAL_OK;
    wbufs_free(b);
    return EIGCAL_ENOMEM;
}

static int fit_downweighted_status(struct eigcal_model *m, const struct eigcal_lines *L,
                                   const struct eigcal_lm_options *o, double sigma, double scale,
                                   struct eigcal_lm_report *rep)
{
    struct eigcal_lm_options oo = *o;
    struct eigcal_lm_report r;
    const int P = m->degree + 3;
    struct wbufs b;
    int rc, round;
    memset(&r, 0, sizeof r);
    rc = wbufs_alloc(&b, eigcal_lm_work_doubles(P, L->nlines), L);
    if (rc) return rc;
    if (!(sigma > 0.0) || !(scale >= 1.0) || !isfinite(scale)) {
        rc = EIGCAL_EINVAL;
        goto done;
    }
    oo.weighting = EIGCAL_WEIGHT_FIXED;
    oo.gamma[0] = sigma * sigma;
    oo.gamma[1] = 1.0;
    oo.gamma[2] = scale;
    oo.line_weight_out = NULL;
    oo.ortho_weight_out = NULL;
    for (round = 0; round < 2; round++) {
        struct eigcal_lines W;
        rc = weighted_view(m, L, oo.use, sigma * sigma, b.lw, b.ow, &W);
        if (rc) break;
        rc = eigcal_lm_fit(m, &W, &oo, &r, b.work, b.nw);
        if (rc && rc != EIGCAL_ENOCONV) break;
    }
    if (rep) *rep = r;
done:
    wbufs_free(&b);
    return rc;
}

/* J1 / sigma^2 + J2 (+ J3 with a jointly estimated common skew) at m, with derivatives. */
static int skew_total(const struct eigcal_model *m, const struct eigcal_lines *W, unsigned use, double s2,
                      double *total, double *grad, double *hess, double *dbar, double *work, size_t nw)
{
    const int P = m->degree + 3;
    const double gamma[3] = {s2, 1.0, 1.0};
    double t12, t3, g3[EIGCAL_MAX_PARAMS], h3[EIGCAL_MAX_PARAMS * EIGCAL_MAX_PARAMS], j3;
    int rc, c;
    rc = eigcal_cost_eval(m, W, use & (EIGCAL_USE_COLLINEAR | EIGCAL_USE_PARALLEL | EIGCAL_USE_PIXEL_WEIGHTS), gamma,
                          NULL, &t12, grad, hess, work, nw);
    if (rc) return rc;
    rc = eigcal_cost_skew_eval(m, W, use, 1.0, 1, 0.0, &j3, dbar, grad ? g3 : NULL, hess ? h3 : NULL, work, nw);
    if (rc) return rc;
    t3 = j3;
    *total = t12 + t3;
    if (grad)
        for (c = 0; c < P; c++) grad[c] += g3[c];
    if (hess)
        for (c = 0; c < P * P; c++) hess[c] += h3[c];
    return EIGCAL_OK;
}

static int fit_skew_status(struct eigcal_model *m, const struct eigcal_lines *L,
                           const struct eigcal_lm_options *o, double sigma, double *skew_deg, int *iterations)
{
    const int P = m->degree + 3;
    const double s2 = sigma * sigma;
    size_t nw = eigcal_lm_work_doubles(P, L->nlines), ns = eigcal_cost_skew_work_doubles(P, L->nlines);
    struct wbufs b;
    double dbar = 0.0;
    int rc, round, iters = 0;
    rc = wbufs_alloc(&b, ns > nw ? ns : nw, L);
    if (rc) return rc;
    if (!(sigma > 0.0) || !isfinite(sigma) || !(o->use & EIGCAL_USE_ORTHO)) {
        rc = EIGCAL_EINVAL;
        goto done;
    }
    for (round = 0; round < 2 && rc == EIGCAL_OK; round++) {
        struct eigcal_lines W;
        double lambda = o->lambda0 > 0.0 ? o->lambda0 : 1e-4, total, g[EIGCAL_MAX_PARAMS];
        double H[EIGCAL_MAX_PARAMS * EIGCAL_MAX_PARAMS];
        int it, done_fit = 0;
        rc = weighted_view(m, L, o->use, s2, b.lw, b.ow, &W);
        if (rc) break;
        rc = skew_total(m, &W, o->use, s2, &total, g, H, &dbar, b.work, b.nw);
        if (rc) break;
        /* the damped Gauss-Newton step of eigcal_lm_fit, on this cost */
        for (it = 0; it < (o->max_iter > 0 ? o->max_iter : 200) && !done_fit; it++) {
            double A[EIGCAL_MAX_PARAMS * EIGCAL_MAX_PARAMS], dc[EIGCAL_MAX_PARAMS], cpar[EIGCAL_MAX_PARAMS];
            int c, accepted = 0, converged = 0;
            iters++;
            while (!accepted) {
                struct eigcal_model t = *m;
                double tt, big = 0.0;
                for (c = 0; c < P * P; c++) A[c] = H[c];
                for (c = 0; c < P; c++) {
                    A[c * P + c] *= 1.0 + lambda;
                    dc[c] = -g[c];
                }
                if (eigcal_chol_solve(P, A, dc) != EIGCAL_OK) {
                    lambda *= 10.0;
                    if (lambda > 1e16) { done_fit = 1; break; }
                    continue;
                }
                for (c = 0; c < P; c++) {
                    const double thr = c < 3 ? o->eps_center
                                             : o->eps_a1 * pow(o->eps_ratio, (double)(c - 3));
                    if (fabs(dc[c]) / thr > big) big = fabs(dc[c]) / thr;
                }
                eigcal_model_get_params(m, cpar);
                for (c = 0; c < P; c++) cpar[c] += dc[c];
                eigcal_model_set_params(&t, cpar);
                if (eigcal_model_check(&t) != EIGCAL_OK ||
                    skew_total(&t, &W, o->use, s2, &tt, NULL, NULL, NULL, b.work, b.nw) != EIGCAL_OK)
                    tt = HUGE_VAL;
                if (eigcal_lm_step_test(P, g, dc, big, lambda, total, tt, &converged)) {
                    *m = t;
                    accepted = 1;
                    lambda = lambda > 1e-12 ? lambda / 10.0 : lambda;
                    rc = skew_total(m, &W, o->use, s2, &total, g, H, &dbar, b.work, b.nw);
                    if (rc) { done_fit = 1; break; }
                    if (converged) done_fit = 1;
                } else {
                    lambda *= 10.0;
                    if (lambda > 1e16 || big < 1e-3 || converged) { done_fit = 1; break; }
                }
            }
        }
    }
    if (rc == EIGCAL_OK && skew_deg) {
        if (dbar > 1.0) dbar = 1.0;
        if (dbar < -1.0) dbar = -1.0;
        *skew_deg = (acos(dbar) - 0.5 * EIGCAL_PI) * DEG;
    }
    if (iterations) *iterations = iters;
done:
    wbufs_free(&b);
    return rc;
}

/* J3s / (pairs - 1) at m with the statistical weights: the consistency of the pairs with
 * one common skew. */
static int skew_ratio(const struct eigcal_model *m, const struct eigcal_lines *L, unsigned use, double sigma,
                      double *ratio)
{
    const int P = m->degree + 3;
    size_t nw = eigcal_cost_skew_work_doubles(P, L->nlines), nl = eigcal_lm_work_doubles(P, L->nlines);
    struct wbufs b;
    struct eigcal_lines W;
    struct eigcal_skew sk;
    double j3 = 0.0;
    int rc = wbufs_alloc(&b, nw > nl ? nw : nl, L);
    if (rc) return rc;
    rc = weighted_view(m, L, use, sigma * sigma, b.lw, b.ow, &W);
    if (rc == EIGCAL_OK)
        rc = eigcal_cost_skew_eval(m, &W, use, 1.0, 1, 0.0, &j3, NULL, NULL, NULL, b.work, b.nw);
    if (rc == EIGCAL_OK) rc = skew_status(m, L, use, &sk, NULL);
    if (rc == EIGCAL_OK) *ratio = sk.npairs > 1 ? j3 / (double)(sk.npairs - 1) : 0.0;
    wbufs_free(&b);
    return rc;
}

static int robust_ortho_status(struct eigcal_model *m, const struct eigcal_lines *L,
                               const struct eigcal_lm_options *o, const struct eigcal_consistency *cs,
                               struct eigcal_ortho_result *out)
{
    struct eigcal_skew sk;
    struct eigcal_model t = *m;
    int rc;
    memset(out, 0, sizeof *out);
    out->method = EIGCAL_ORTHO_PLAIN;
    out->ratio3 = cs->ratio[2];
    rc = skew_status(m, L, o->use, &sk, NULL);
    if (rc) return rc == EIGCAL_EDATA ? EIGCAL_OK : rc;
    out->skew_deg = sk.skew_deg;
    out->se_deg = sk.se_deg;
    if (!(cs->ratio[2] > EIGCAL_DIAG_RATIO_WARN)) return EIGCAL_OK;
    if (sk.npairs >= 3 && fabs(sk.skew_deg) > 3.0 * sk.se_deg && 5 * sk.nsame_sign >= 4 * sk.npairs) {
        rc = fit_skew_status(&t, L, o, cs->sigma, NULL, NULL);
        if (rc == EIGCAL_OK) rc = skew_ratio(&t, L, o->use, cs->sigma, &out->ratio3_skew);
        if (rc == EIGCAL_OK && (out->ratio3_skew <= EIGCAL_DIAG_RATIO_WARN || out->ratio3_skew < 0.25 * cs->ratio[2])) {
            out->method = EIGCAL_ORTHO_SKEW;
            goto measured;
        }
        t = *m;
    }
    rc = fit_downweighted_status(&t, L, o, cs->sigma, cs->ratio[2], NULL);
    if (rc) return rc;
    out->method = EIGCAL_ORTHO_DOWNWEIGHT;
measured:
    *m = t;
    if (skew_status(m, L, o->use, &sk, NULL) == EIGCAL_OK) {
        out->skew_deg = sk.skew_deg;
        out->se_deg = sk.se_deg;
    }
    return EIGCAL_OK;
}

/* ------------------------------------------------------------------ bow */

/* Fit e = a + b t + c t^2 to (t_i, e_i) by least squares; c and the (c, c) entry of
 * (X^T X)^-1 (the variance of c per unit noise variance). */
static int quad_fit(const double *t, const double *e, int n, double *c, double *vcc)
{
    double A[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0}, b[3] = {0, 0, 0}, inv[9], tmp[6];
    int i;
    for (i = 0; i < n; i++) {
        const double x[3] = {1.0, t[i], t[i] * t[i]};
        int r, s;
        for (r = 0; r < 3; r++) {
            b[r] += x[r] * e[i];
            for (s = 0; s < 3; s++) A[3 * r + s] += x[r] * x[s];
        }
    }
    memcpy(inv, A, sizeof inv);
    if (eigcal_chol_inverse(3, inv, tmp) != EIGCAL_OK) return EIGCAL_ESINGULAR;
    *c = inv[6] * b[0] + inv[7] * b[1] + inv[8] * b[2];
    *vcc = inv[8];
    return EIGCAL_OK;
}

static void pool_add(struct eigcal_bow_unit *u, double c, double se, double *sw, double *swc, double *sq)
{
    const double w = 1.0 / (se * se);
    u->nlines++;
    *sw += w;
    *swc += w * c;
    *sq += c * c - se * se;
    u->chi2 += c * c * w;
}

static void pool_end(struct eigcal_bow_unit *u, double sw, double swc, double sq)
{
    if (u->nlines < 1 || !(sw > 0.0)) return;
    u->bow_px = swc / sw;
    u->se_px = 1.0 / sqrt(sw);
    u->rms_px = sq > 0.0 ? sqrt(sq / (double)u->nlines) : 0.0;
    u->z = (u->chi2 - (double)u->nlines) / sqrt(2.0 * (double)u->nlines);
    if (fabs(u->bow_px) / u->se_px > u->z) u->z = fabs(u->bow_px) / u->se_px;
}

static int bow_status(const struct eigcal_model *m, const struct eigcal_lines *L,
                      const struct eigcal_lineset *ls, unsigned use, double sigma, struct eigcal_bow *out)
{
    const int pix = (use & EIGCAL_USE_PIXEL_WEIGHTS) != 0;
    double *lc = NULL, *lse = NULL, *t = NULL, *e = NULL, *acc = NULL;
    int *pos = NULL, *gpos = NULL;
    int rc, k, g, maxn = 0, np = 0;
    if (!m || !L || !out) return EIGCAL_EINVAL;
    memset(out, 0, sizeof *out);
    out->worst_position = -1;
    rc = eigcal_lines_check(L);
    if (rc) return rc;
    if (!(sigma > 0.0)) {
        struct eigcal_consistency cs;
        rc = consistency_status(m, L, use | EIGCAL_USE_COLLINEAR, 0.0, &cs);
        if (rc && rc != EIGCAL_ESINGULAR) return rc;
        sigma = cs.sigma;
    }
    out->sigma = sigma;
    for (k = 0; k < L->nlines; k++)
        if (L->line_start[k + 1] - L->line_start[k] > maxn) maxn = L->line_start[k + 1] - L->line_start[k];
    lc = malloc(sizeof(double) * (size_t)L->nlines);
    lse = malloc(sizeof(double) * (size_t)L->nlines);
    t = malloc(sizeof(double) * (size_t)maxn);
    e = malloc(sizeof(double) * (size_t)maxn);
    out->ngroups = L->ngroups;
    out->groups = calloc((size_t)(L->ngroups > 0 ? L->ngroups : 1), sizeof *out->groups);
    gpos = malloc(sizeof(int) * (size_t)(L->ngroups > 0 ? L->ngroups : 1));
    pos = malloc(sizeof(int) * (size_t)(L->ngroups > 0 ? L->ngroups : 1));
    acc = calloc(3 * (size_t)(2 * L->ngroups + 1), sizeof(double));
    if (!lc || !lse || !t || !e || !out->groups || !gpos || !pos || !acc) {
        rc = EIGCAL_ENOMEM;
        goto fail;
    }
    /* per line: signed residuals from the plane, the quadratic's curvature = sagitta */
    for (k = 0; k < L->nlines; k++) {
        const int i0 = L->line_start[k], n = L->line_start[k + 1] - i0;
        double nn[3], tr[3], len = 0.0, c, vcc;
        int i;
        lse[k] = 0.0;
        if (n < 4) continue;
        rc = line_plane(m, L, k, pix, nn, tr);
        if (rc) goto fail;
        for (i = 0; i < n; i++) {
            double ray[3], pw = 1.0;
            const double *p = L->xy + 2 * (i0 + i);
            rc = eigcal_model_ray(m, p[0], p[1], ray, NULL);
            if (rc == EIGCAL_OK && pix) rc = eigcal_model_ray_weight(m, p[0], p[1], &pw, NULL);
            if (rc) goto fail;
            e[i] = sqrt(pw) * dot3(nn, ray);
            if (i > 0) len += hypot(p[0] - p[-2], p[1] - p[-1]);
            t[i] = len;
        }
        if (!(len > 0.0)) continue;
        for (i = 0; i < n; i++) t[i] = 2.0 * t[i] / len - 1.0;
        if (quad_fit(t, e, n, &c, &vcc) != EIGCAL_OK) continue;
        /* the middle sits -c from the chord through the ends (along n) */
        lc[k] = -c;
        lse[k] = sigma * sqrt(vcc);
    }
    /* positions */
    for (g = 0; g < L->ngroups; g++) {
        int v = ls ? eigcal_lineset_group_position(ls, g) : -1, j;
        gpos[g] = -1;
        if (v < 0) continue;
        for (j = 0; j < np && pos[j] != v; j++) {}
        if (j == np) pos[np++] = v;
        gpos[g] = j;
    }
    out->npositions = np;
    out->positions = calloc((size_t)(np > 0 ? np : 1), sizeof *out->positions);
    if (!out->positions) {
        rc = EIGCAL_ENOMEM;
        goto fail;
    }
    for (g = 0; g < L->ngroups; g++) out->groups[g].id = g;
    for (k = 0; k < np; k++) out->positions[k].id = pos[k];
    for (k = 0; k < L->nlines; k++) {
        g = L->line_group ? L->line_group[k] : -1;
        if (g < 0 || !(lse[k] > 0.0)) continue;
        pool_add(&out->groups[g], lc[k], lse[k], acc + 3 * g, acc + 3 * g + 1, acc + 3 * g + 2);
        if (gpos[g] >= 0) {
            double *a = acc + 3 * (size_t)(L->ngroups + gpos[g]);
            pool_add(&out->positions[gpos[g]], lc[k], lse[k], a, a + 1, a + 2);
        }
    }
    for (g = 0; g < L->ngroups; g++) pool_end(&out->groups[g], acc[3 * g], acc[3 * g + 1], acc[3 * g + 2]);
    for (k = 0; k < np; k++) {
        double *a = acc + 3 * (size_t)(L->ngroups + k);
        pool_end(&out->positions[k], a[0], a[1], a[2]);
    }
    /* positions in ascending order of their value */
    for (k = 1; k < np; k++) {
        struct eigcal_bow_unit u = out->positions[k];
        int j = k;
        while (j > 0 && out->positions[j - 1].id > u.id) {
            out->positions[j] = out->positions[j - 1];
            j--;
        }
        out->positions[j] = u;
    }
    out->worst_position = -1;
    for (k = 0; k < np; k++)
        if (out->positions[k].nlines > 0 &&
            (out->worst_position < 0 || out->positions[k].z > out->positions[out->worst_position].z))
            out->worst_position = k;
    rc = EIGCAL_OK;
    goto done;
fail:
    eigcal_diag_bow_free(out);
done:
    free(lc);
    free(lse);
    free(t);
    free(e);
    free(gpos);
    free(pos);
    free(acc);
    return rc;
}

void eigcal_diag_bow_free(struct eigcal_bow *b)
{
    if (!b) return;
    free(b->groups);
    free(b->positions);
    b->groups = NULL;
    b->positions = NULL;
    b->ngroups = b->npositions = 0;
    b->worst_position = -1;
}

static double bow_size(const struct eigcal_bow_unit *u)
{
    return fabs(u->bow_px) > u->rms_px ? fabs(u->bow_px) : u->rms_px;
}

int eigcal_diag_bow_sentence(const struct eigcal_bow *b, const struct eigcal_lineset *ls, char *buf,
                             size_t len)
{
    int g, worst = -1;
    (void)ls;
    if (len) buf[0] = '\0';
    if (!b) return 0;
    if (b->worst_position >= 0) {
        const struct eigcal_bow_unit *u = &b->positions[b->worst_position];
        if (!(u->z > EIGCAL_DIAG_BOW_Z)) return 0;
        snprintf(buf, len, "the lines of position %d bow by about %.1g px: the target is not flat", u->id,
                 bow_size(u));
        return 1;
    }
    for (g = 0; g < b->ngroups; g++)
        if (b->groups[g].nlines > 0 && (worst < 0 || b->groups[g].z > b->groups[worst].z)) worst = g;
    if (worst < 0 || !(b->groups[worst].z > EIGCAL_DIAG_BOW_Z)) return 0;
    snprintf(buf, len, "the lines of group %d bow by about %.1g px: the target is not flat",
             ls && ls->group_id ? ls->group_id[worst] : worst, bow_size(&b->groups[worst]));
    return 1;
}

int eigcal_diag_curved_sentence(const struct eigcal_bow *b, const struct eigcal_lineset *ls,
                                double min_px, char *buf, size_t len)
{
    int k, g, bowed = 0, curved = 0;
    double worst = 0.0;
    if (len) buf[0] = '\0';
    if (!b || !ls || b->npositions < 1) return 0;
    /* A cylinder bends its lines by their angle to its axis: at a position, the lines
     * along the axis stay straight while those across it bow; an error of the lens bends
     * every direction through the same part of the image alike. */
    for (k = 0; k < b->npositions; k++) {
        const struct eigcal_bow_unit *u = &b->positions[k];
        double lo = HUGE_VAL, hi = 0.0;
        int hi_z = 0, ng = 0;
        if (u->nlines == 0 || !(u->z > EIGCAL_DIAG_BOW_Z) || !(bow_size(u) > min_px)) continue;
        bowed++;
        for (g = 0; g < b->ngroups && g < ls->ngroups; g++) {
            const struct eigcal_bow_unit *gu = &b->groups[g];
            double sz;
            if (gu->nlines < 2 || eigcal_lineset_group_position(ls, g) != u->id) continue;
            sz = bow_size(gu);
            ng++;
            if (sz < lo) lo = sz;
            if (sz > hi) {
                hi = sz;
                hi_z = gu->z > EIGCAL_DIAG_BOW_Z;
            }
        }
        if (ng >= 2 && hi_z && hi > min_px && lo < EIGCAL_DIAG_CURVED_RATIO * hi) {
            curved++;
            if (hi > worst) worst = hi;
        }
    }
    if (curved < 2 || 2 * curved < bowed) return 0;
    snprintf(buf, len,
             "the screen looks curved (a curved monitor?): at %d of %d positions whose lines bow, "
             "the lines of one direction are straight while the others bow by up to %.1g px, as on "
             "a cylinder; no lens does that and the calibration absorbs it: calibrate on a flat "
             "screen",
             curved, bowed, worst);
    return 1;
}

/* ------------------------------------------------------------------ the host convention */

/* The public checks: the core codes of the work above mapped once, at the boundary
 * (host/util/errors.h: EIGCAL_ESINGULAR -ERANGE, EIGCAL_EDATA -ENODATA, EIGCAL_ENOCONV -ETIME). */
int eigcal_diag_coverage(const struct eigcal_model *m, const struct eigcal_lines *L, double *theta_min,
                         double *theta_max)
{
    return eigcal_host_errno(coverage_status(m, L, theta_min, theta_max));
}

int eigcal_diag_consistency(const struct eigcal_model *m, const struct eigcal_lines *L, unsigned use,
                            double sigma, struct eigcal_consistency *out)
{
    return eigcal_host_errno(consistency_status(m, L, use, sigma, out));
}

int eigcal_diag_skew(const struct eigcal_model *m, const struct eigcal_lines *L, unsigned use,
                     struct eigcal_skew *out, double *pair_deg)
{
    return eigcal_host_errno(skew_status(m, L, use, out, pair_deg));
}

int eigcal_diag_fit_downweighted(struct eigcal_model *m, const struct eigcal_lines *L,
                                 const struct eigcal_lm_options *o, double sigma, double scale,
                                 struct eigcal_lm_report *rep)
{
    return eigcal_host_errno(fit_downweighted_status(m, L, o, sigma, scale, rep));
}

int eigcal_diag_fit_skew(struct eigcal_model *m, const struct eigcal_lines *L,
                         const struct eigcal_lm_options *o, double sigma, double *skew_deg, int *iterations)
{
    return eigcal_host_errno(fit_skew_status(m, L, o, sigma, skew_deg, iterations));
}

int eigcal_diag_robust_ortho(struct eigcal_model *m, const struct eigcal_lines *L,
                             const struct eigcal_lm_options *o, const struct eigcal_consistency *cs,
                             struct eigcal_ortho_result *out)
{
    return eigcal_host_errno(robust_ortho_status(m, L, o, cs, out));
}

int eigcal_diag_bow(const struct eigcal_model *m, const struct eigcal_lines *L,
                    const struct eigcal_lineset *ls, unsigned use, double sigma, struct eigcal_bow *out)
{
    return eigcal_host_errno(bow_status(m, L, ls, use, sigma, out));
}
