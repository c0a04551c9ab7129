/* host/calib/validate.c: straightness and angle errors of held-out lines through a
 * calibration, and the difference of two calibrations (see validate.h). */
#include "host/calib/validate.h"

#include <errno.h>
#include <ctype.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "eigcal/eig3.h"
#include "host/util/atomic.h"

#define DEG (180.0 / EIGCAL_PI)

int eigcal_validate_band_of(double theta_deg)
{
    int b;
    if (!(theta_deg > 0.0)) return 0;
    if (theta_deg < 90.0) return (int)(theta_deg / 30.0);
    b = 3 + (int)((theta_deg - 90.0) / 10.0);
    return b < EIGCAL_VALIDATE_NBANDS ? b : EIGCAL_VALIDATE_NBANDS - 1;
}

void eigcal_validate_band_range(int band, double *lo_deg, double *hi_deg)
{
    double lo, hi;
    if (band < 3) {
        lo = 30.0 * band;
        hi = lo + 30.0;
    } else {
        lo = 90.0 + 10.0 * (band - 3);
        hi = lo + 10.0;
    }
    if (lo_deg) *lo_deg = lo;
    if (hi_deg) *hi_deg = hi;
}

/* Running sum of squares and max, finished into a stat. */
struct acc {
    long n;
    int nlines, last_line;
    double ss, mx;
};

static void acc_add(struct acc *a, double d, int line)
{
    a->n++;
    a->ss += d * d;
    if (d > a->mx) a->mx = d;
    if (line != a->last_line) {
        a->nlines++;
        a->last_line = line;
    }
}

static struct eigcal_validate_stat acc_stat(const struct acc *a)
{
    struct eigcal_validate_stat s;
    s.npoints = a->n;
    s.nlines = a->nlines;
    s.rms_px = a->n > 0 ? sqrt(a->ss / (double)a->n) : 0.0;
    s.max_px = a->mx;
    return s;
}

static void acc_init(struct acc *a)
{
    a->n = 0;
    a->nlines = 0;
    a->last_line = -1;
    a->ss = a->mx = 0.0;
}

void eigcal_validate_result_free(struct eigcal_validate_result *res)
{
    if (!res) return;
    free(res->lines);
    free(res->positions);
    free(res->groups);
    free(res->pairs);
    memset(res, 0, sizeof *res);
}

static int cmp_int(const void *a, const void *b)
{
    int x = *(const int *)a, y = *(const int *)b;
    return (x > y) - (x < y);
}

/* The point's ray when (x, y) lies inside the model's valid field (radius r_max). */
static int ray_in_field(const struct eigcal_model *m, double r_max, double x, double y, double ray[3])
{
    if (hypot(x - m->u0, y - m->v0) > r_max) return -EDOM;
    return eigcal_model_ray(m, x, y, ray, NULL) == EIGCAL_OK ? 0 : -EDOM;
}

static double theta_of(const double v[3])
{
    return atan2(hypot(v[0], v[1]), v[2]);
}

/* The line's points through the model: its great circle, per-point residuals (added to the
 * band and the line's accumulators). */
static void validate_line(const struct eigcal_model *m, double r_max, const struct eigcal_lineset *ls, int k,
                          struct eigcal_validate_line *out, struct acc *bands, struct acc *line_acc)
{
    double M[9] = {0}, w[3], V[9], n[3], tsum = 0.0;
    int i, a, b, used = 0, i0 = ls->line_start[k], i1 = ls->line_start[k + 1];

    out->npoints = 0;
    out->noutside = 0;
    out->valid = 0;
    out->rms_px = out->max_px = 0.0;
    out->theta_min_deg = out->theta_max_deg = out->theta_mean_deg = 0.0;
    out->normal[0] = out->normal[1] = out->normal[2] = 0.0;
    acc_init(line_acc);
    for (i = i0; i < i1; i++) {
        double r[3];
        if (ray_in_field(m, r_max, ls->xy[2 * i], ls->xy[2 * i + 1], r) != 0) continue;
        for (a = 0; a < 3; a++)
            for (b = 0; b < 3; b++) M[3 * a + b] += r[a] * r[b];
        used++;
    }
    out->noutside = (i1 - i0) - used;
    if (used < 3 || eigcal_eig3_sym(M, w, V) != EIGCAL_OK) return;
    /* Points all on one ray have no plane: the two smallest eigenvalues both vanish. */
    if (!(w[1] > 1e-24 * w[2])) return;
    n[0] = V[0];
    n[1] = V[3];
    n[2] = V[6];
    out->theta_min_deg = 180.0;
    out->theta_max_deg = 0.0;
    for (i = i0; i < i1; i++) {
        double r[3], p[3], d, pn, px, py, th;
        double x = ls->xy[2 * i], y = ls->xy[2 * i + 1];
        if (ray_in_field(m, r_max, x, y, r) != 0) continue;
        d = r[0] * n[0] + r[1] * n[1] + r[2] * n[2];
        for (a = 0; a < 3; a++) p[a] = r[a] - d * n[a];
        pn = sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2]);
        /* The foot of the perpendicular leaves the field only for a point at the very edge
         * of it; such a point is counted as outside. */
        if (!(pn > 0.0) || eigcal_model_project_bounded(m, p, r_max, &px, &py) != EIGCAL_OK) {
            out->noutside++;
            continue;
        }
        /* The foot is the closest point in angle; in pixels the closest point of the
         * circle's image lies along the image normal, which a non-conformal lens (a_k != 0
         * stretches radially) turns away from the angular one. So take the component of
         * the offset across the image curve's tangent, from a second projection a small
         * step along the circle (the tangent n x p). Measured on 0.3 px noise through the
         * stereographic lens with a_k: 0.308 px with the plain distance, 0.295 across the
         * tangent, 0.293 expected (sigma sqrt((N - 2L) / N)). */
        {
            double t[3], q[3], qx, qy, tx, ty, tl;
            const double h = 1e-4;
            t[0] = n[1] * p[2] - n[2] * p[1];
            t[1] = n[2] * p[0] - n[0] * p[2];
            t[2] = n[0] * p[1] - n[1] * p[0];
            for (a = 0; a < 3; a++) q[a] = p[a] / pn + h * t[a] / pn;
            if (eigcal_model_project_bounded(m, q, r_max, &qx, &qy) != EIGCAL_OK) {
                for (a = 0; a < 3; a++) q[a] = p[a] / pn - h * t[a] / pn;
                if (eigcal_model_project_bounded(m, q, r_max, &qx, &qy) != EIGCAL_OK) qx = px, qy = py;
            }
            tx = qx - px;
            ty = qy - py;
            tl = hypot(tx, ty);
            d = tl > 0.0 ? fabs((x - px) * ty - (y - py) * tx) / tl : hypot(px - x, py - y);
        }
        th = theta_of(r) * DEG;
        acc_add(line_acc, d, k);
        acc_add(&bands[eigcal_validate_band_of(th)], d, k);
        if (th < out->theta_min_deg) out->theta_min_deg = th;
        if (th > out->theta_max_deg) out->theta_max_deg = th;
        tsum += th;
    }
    if (line_acc->n < 3) return;
    out->valid = 1;
    out->npoints = (int)line_acc->n;
    out->rms_px = sqrt(line_acc->ss / (double)line_acc->n);
    out->max_px = line_acc->mx;
    out->theta_mean_deg = tsum / (double)line_acc->n;
    memcpy(out->normal, n, sizeof n);
}

/* Directions of the parallel groups, angles of their lines, and the orthogonal pairs. */
static void validate_angles(const struct eigcal_lineset *ls, struct eigcal_validate_result *res)
{
    double pss = 0.0, oss = 0.0;
    long pn = 0;
    int g, k, p;

    res->parallel_rms_deg = res->parallel_max_deg = 0.0;
    res->groups_valid = 0;
    for (g = 0; g < ls->ngroups; g++) {
        struct eigcal_validate_group *G = &res->groups[g];
        double N[9] = {0}, w[3], V[9], ss = 0.0;
        int a, b;
        G->group = g;
        G->id = ls->group_id[g];
        G->position = eigcal_lineset_group_position(ls, g);
        G->nlines = 0;
        G->valid = 0;
        G->rms_deg = G->max_deg = 0.0;
        G->direction[0] = G->direction[1] = G->direction[2] = 0.0;
        for (k = 0; k < ls->nlines; k++) {
            const double *n = res->lines[k].normal;
            if (ls->line_group[k] != g || !res->lines[k].valid) continue;
            for (a = 0; a < 3; a++)
                for (b = 0; b < 3; b++) N[3 * a + b] += n[a] * n[b];
            G->nlines++;
        }
        if (G->nlines < 2 || eigcal_eig3_sym(N, w, V) != EIGCAL_OK || !(w[1] > 1e-20)) continue;
        G->direction[0] = V[0];
        G->direction[1] = V[3];
        G->direction[2] = V[6];
        G->valid = 1;
        res->groups_valid++;
        for (k = 0; k < ls->nlines; k++) {
            const double *n = res->lines[k].normal;
            double c, ang;
            if (ls->line_group[k] != g || !res->lines[k].valid) continue;
            c = fabs(n[0] * G->direction[0] + n[1] * G->direction[1] + n[2] * G->direction[2]);
            ang = asin(c < 1.0 ? c : 1.0) * DEG;
            ss += ang * ang;
            if (ang > G->max_deg) G->max_deg = ang;
        }
        G->rms_deg = sqrt(ss / (double)G->nlines);
        pss += ss;
        pn += G->nlines;
        if (G->max_deg > res->parallel_max_deg) res->parallel_max_deg = G->max_deg;
    }
    if (pn > 0) res->parallel_rms_deg = sqrt(pss / (double)pn);

    res->ortho_rms_deg = res->ortho_max_deg = 0.0;
    res->pairs_valid = 0;
    for (p = 0; p < ls->northo; p++) {
        struct eigcal_validate_pair *P = &res->pairs[p];
        const struct eigcal_validate_group *A, *B;
        double c;
        P->a = ls->ortho[2 * p];
        P->b = ls->ortho[2 * p + 1];
        P->valid = 0;
        P->angle_deg = P->error_deg = 0.0;
        A = &res->groups[P->a];
        B = &res->groups[P->b];
        if (!A->valid || !B->valid) continue;
        c = fabs(A->direction[0] * B->direction[0] + A->direction[1] * B->direction[1] +
                 A->direction[2] * B->direction[2]);
        P->angle_deg = acos(c < 1.0 ? c : 1.0) * DEG;
        P->error_deg = 90.0 - P->angle_deg;
        P->valid = 1;
        res->pairs_valid++;
        oss += P->error_deg * P->error_deg;
        if (P->error_deg > res->ortho_max_deg) res->ortho_max_deg = P->error_deg;
    }
    if (res->pairs_valid > 0) res->ortho_rms_deg = sqrt(oss / (double)res->pairs_valid);
}

int eigcal_validate_lines(const struct eigcal_model *m, const struct eigcal_lineset *ls,
                          struct eigcal_validate_result *res, char *err, size_t errlen)
{
    struct acc bands[EIGCAL_VALIDATE_NBANDS], all, line_acc, *pacc = NULL;
    double th_max, r_max;
    int *pos = NULL, k, b, np = 0;

    memset(res, 0, sizeof *res);
    if (!m || !ls || eigcal_model_check(m) != EIGCAL_OK ||
        eigcal_model_limits(m, &th_max, &r_max) != EIGCAL_OK) {
        eigcal_set_err(err, errlen, "the calibration's model is invalid");
        return -EINVAL;
    }
    if (ls->nlines < 1) {
        eigcal_set_err(err, errlen, "there are no lines to validate on");
        return -EINVAL;
    }
    res->nlines = ls->nlines;
    res->ngroups = ls->ngroups;
    res->npairs = ls->northo;
    res->lines = calloc((size_t)ls->nlines, sizeof *res->lines);
    res->groups = calloc((size_t)ls->ngroups + 1, sizeof *res->groups);
    res->pairs = calloc((size_t)ls->northo + 1, sizeof *res->pairs);
    pos = malloc(sizeof(int) * (size_t)ls->nlines);
    if (!res->lines || !res->groups || !res->pairs || !pos) goto nomem;

    for (b = 0; b < EIGCAL_VALIDATE_NBANDS; b++) acc_init(&bands[b]);
    acc_init(&all);
    for (k = 0; k < ls->nlines; k++) {
        struct eigcal_validate_line *L = &res->lines[k];
        L->group = ls->line_group[k];
        L->position = eigcal_lineset_group_position(ls, L->group);
        validate_line(m, r_max, ls, k, L, bands, &line_acc);
        res->points_outside += L->noutside;
        if (!L->valid) continue;
        res->lines_valid++;
        all.n += line_acc.n;
        all.ss += line_acc.ss;
        all.nlines++;
        if (line_acc.mx > all.mx) all.mx = line_acc.mx;
        pos[np++] = L->position;
    }
    if (res->lines_valid == 0) {
        eigcal_set_err(err, errlen,
                       "none of the %d lines has 3 points inside the calibration's valid field "
                       "(theta up to %.1f deg, r up to %.1f px): are the lines and the calibration of the same camera?",
                       ls->nlines, th_max * DEG, r_max);
        free(pos);
        eigcal_validate_result_free(res);
        return -EINVAL;
    }
    for (b = 0; b < EIGCAL_VALIDATE_NBANDS; b++) res->bands[b] = acc_stat(&bands[b]);
    res->overall = acc_stat(&all);

    /* Positions: the distinct values, ascending, then one accumulator each. */
    qsort(pos, (size_t)np, sizeof *pos, cmp_int);
    for (k = 0; k < np; k++)
        if (k == 0 || pos[k] != pos[res->npositions - 1]) pos[res->npositions++] = pos[k];
    res->positions = calloc((size_t)res->npositions, sizeof *res->positions);
    pacc = malloc(sizeof *pacc * (size_t)res->npositions);
    if (!res->positions || !pacc) goto nomem;
    for (k = 0; k < res->npositions; k++) acc_init(&pacc[k]);
    for (k = 0; k < ls->nlines; k++) {
        const struct eigcal_validate_line *L = &res->lines[k];
        const int *hit;
        struct acc *A;
        if (!L->valid) continue;
        hit = bsearch(&L->position, pos, (size_t)res->npositions, sizeof *pos, cmp_int);
        A = &pacc[hit - pos];
        A->n += L->npoints;
        A->ss += L->rms_px * L->rms_px * (double)L->npoints;
        A->nlines++;
        if (L->max_px > A->mx) A->mx = L->max_px;
    }
    for (k = 0; k < res->npositions; k++) {
        res->positions[k].position = pos[k];
        res->positions[k].s = acc_stat(&pacc[k]);
    }
    free(pacc);
    free(pos);
    validate_angles(ls, res);
    return 0;

nomem:
    free(pacc);
    free(pos);
    eigcal_validate_result_free(res);
    eigcal_set_err(err, errlen, "out of memory validating %d lines", ls->nlines);
    return -ENOMEM;
}

/* ---- compare ---- */

struct eigcal_compare_options eigcal_compare_options_default(void)
{
    struct eigcal_compare_options o;
    o.step = 0;
    o.theta_max_deg = 0.0;
    return o;
}

void eigcal_compare_result_free(struct eigcal_compare_result *res)
{
    if (!res) return;
    free(res->map);
    memset(res, 0, sizeof *res);
}

struct side {
    const struct eigcal_model *m;
    double th_max, r_max;
};

/* One pass: every grid point valid in `from`, through `to`. map (may be NULL) receives the
 * distances. */
static void compare_pass(const struct side *from, const struct side *to, double th_cap, int width, int height,
                         int step, int gw, int gh, struct acc *bands, struct acc *pass, float *map,
                         struct eigcal_compare_result *res)
{
    int gx, gy;
    for (gy = 0; gy < gh; gy++)
        for (gx = 0; gx < gw; gx++) {
            double x = (double)(gx * step), y = (double)(gy * step), ray[3], px, py, th, d;
            float *cell = map ? &map[(size_t)gy * (size_t)gw + (size_t)gx] : NULL;
            if (cell) *cell = (float)NAN;
            if (ray_in_field(from->m, from->r_max, x, y, ray) != 0 || (th = theta_of(ray)) > th_cap ||
                eigcal_model_project_bounded(to->m, ray, to->r_max, &px, &py) != EIGCAL_OK ||
                !(px >= -0.5 && px <= width - 0.5 && py >= -0.5 && py <= height - 0.5)) {
                res->outside++;
                continue;
            }
            d = hypot(px - x, py - y);
            if (th * DEG > res->theta_max_deg) res->theta_max_deg = th * DEG;
            acc_add(pass, d, 0);
            acc_add(&bands[eigcal_validate_band_of(th * DEG)], d, 0);
            if (cell) *cell = (float)d;
            if (map && d >= pass->mx) {
                res->max_x = x;
                res->max_y = y;
            }
        }
}

static struct eigcal_compare_stat cstat(const struct acc *a)
{
    struct eigcal_compare_stat s;
    s.n = a->n;
    s.rms_px = a->n > 0 ? sqrt(a->ss / (double)a->n) : 0.0;
    s.max_px = a->mx;
    return s;
}

int eigcal_compare_models(const struct eigcal_model *a, const struct eigcal_model *b, int width,
                          int height, const struct eigcal_compare_options *o,
                          struct eigcal_compare_result *res, char *err, size_t errlen)
{
    struct eigcal_compare_options dflt = eigcal_compare_options_default();
    struct side A, B;
    struct acc bands[EIGCAL_VALIDATE_NBANDS], pab, pba, all;
    double cap;
    int step, gw, gh, i;

    memset(res, 0, sizeof *res);
    if (!o) o = &dflt;
    if (!a || !b || eigcal_model_check(a) != EIGCAL_OK || eigcal_model_check(b) != EIGCAL_OK) {
        eigcal_set_err(err, errlen, "a model to compare is invalid");
        return -EINVAL;
    }
    if (width < 1 || height < 1 || width > 65535 || height > 65535 || o->step < 0 || o->step > 65535 ||
        !isfinite(o->theta_max_deg)) {
        eigcal_set_err(err, errlen, "bad image size %dx%d or compare options", width, height);
        return -EINVAL;
    }
    A.m = a;
    B.m = b;
    if (eigcal_model_limits(a, &A.th_max, &A.r_max) != EIGCAL_OK ||
        eigcal_model_limits(b, &B.th_max, &B.r_max) != EIGCAL_OK) {
        eigcal_set_err(err, errlen, "a model to compare has no valid branch");
        return -EINVAL;
    }
    step = o->step > 0 ? o->step : (int)ceil((width > height ? width : height) / 160.0);
    if (step < 1) step = 1;
    gw = (width - 1) / step + 1;
    gh = (height - 1) / step + 1;
    cap = A.th_max < B.th_max ? A.th_max : B.th_max;
    if (o->theta_max_deg > 0.0 && o->theta_max_deg / DEG < cap) cap = o->theta_max_deg / DEG;

    res->width = width;
    res->height = height;
    res->du0 = b->u0 - a->u0;
    res->dv0 = b->v0 - a->v0;
    res->dpp = hypot(res->du0, res->dv0);
    res->theta_max_deg = 0.0; /* the largest theta the passes meet */
    res->theta_limit_a_deg = A.th_max * DEG;
    res->theta_limit_b_deg = B.th_max * DEG;
    res->map_w = gw;
    res->map_h = gh;
    res->map_step = step;
    res->grid_points = (long)gw * (long)gh;
    res->map = malloc(sizeof(float) * (size_t)gw * (size_t)gh);
    if (!res->map) {
        eigcal_set_err(err, errlen, "out of memory for a %dx%d comparison grid", gw, gh);
        return -ENOMEM;
    }
    for (i = 0; i < EIGCAL_VALIDATE_NBANDS; i++) acc_init(&bands[i]);
    acc_init(&pab);
    acc_init(&pba);
    compare_pass(&A, &B, cap, width, height, step, gw, gh, bands, &pab, res->map, res);
    compare_pass(&B, &A, cap, width, height, step, gw, gh, bands, &pba, NULL, res);
    if (pab.n == 0 && pba.n == 0) {
        eigcal_compare_result_free(res);
        eigcal_set_err(err, errlen, "the two calibrations share no valid field on the %dx%d image "
                       "(valid up to %.1f and %.1f deg): are they of the same camera?",
                       width, height, A.th_max * DEG, B.th_max * DEG);
        return -EINVAL;
    }
    res->ab = cstat(&pab);
    res->ba = cstat(&pba);
    all = pab;
    all.n += pba.n;
    all.ss += pba.ss;
    if (pba.mx > all.mx) all.mx = pba.mx;
    res->overall = cstat(&all);
    for (i = 0; i < EIGCAL_VALIDATE_NBANDS; i++) res->bands[i] = cstat(&bands[i]);
    cap = res->theta_max_deg / DEG;

    /* r(theta) of both over the common range, every half degree (fewer samples when the
     * range is wider than the table). */
    res->ncurve = (int)floor(res->theta_max_deg / 0.5) + 1;
    if (res->ncurve > EIGCAL_COMPARE_CURVE) res->ncurve = EIGCAL_COMPARE_CURVE;
    if (res->ncurve < 2) res->ncurve = 2;
    for (i = 0; i < res->ncurve; i++) {
        double t = cap * (double)i / (double)(res->ncurve - 1), ra = NAN, rb = NAN;
        /* The end of a branch can miss by an ulp: step back a hair there. */
        if (eigcal_model_radius_bounded(a, t, A.r_max, &ra) != EIGCAL_OK)
            eigcal_model_radius_bounded(a, t * (1.0 - 1e-12), A.r_max, &ra);
        if (eigcal_model_radius_bounded(b, t, B.r_max, &rb) != EIGCAL_OK)
            eigcal_model_radius_bounded(b, t * (1.0 - 1e-12), B.r_max, &rb);
        res->curve[i][0] = t * DEG;
        res->curve[i][1] = ra;
        res->curve[i][2] = rb;
        res->curve[i][3] = rb - ra;
    }
    return 0;
}
