/*
 * Coverage of the image circle by line points (host/capture/coverage.h): the feedback
 * eigcal-capture gives after each position.
 */
#include "host/capture/coverage.h"
#include "eigcal/lm.h"
#include "host/calib/pipeline.h"
#include "host/io/png_io.h"
#include "host/synth/synthlines.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>


static const char *const sector_names[EIGCAL_CAPTURE_SECTORS] = {
    "right", "lower right", "bottom", "lower left", "left", "upper left", "top", "upper right"};

const char *eigcal_capture_sector_name(int sector)
{
    return sector >= 0 && sector < EIGCAL_CAPTURE_SECTORS ? sector_names[sector] : "?";
}

void eigcal_capture_cell(int width, int height, double fov, double x, double y, double *theta,
                         int *ring, int *sector)
{
    double cx = 0.5 * (width - 1), cy = 0.5 * (height - 1);
    double rr = hypot(x - cx, y - cy), half = 0.5 * (width < height ? width : height);
    double az = atan2(y - cy, x - cx) * 180.0 / EIGCAL_PI; /* 0 right, 90 down (y is down) */
    *theta = rr / half * 0.5 * fov;
    *ring = (int)(*theta / 15.0);
    if (*ring >= EIGCAL_CAPTURE_RINGS)
        *ring = EIGCAL_CAPTURE_RINGS - 1;
    if (az < 0.0)
        az += 360.0;
    *sector = (int)floor((az + 22.5) / 45.0) % EIGCAL_CAPTURE_SECTORS;
}

void eigcal_capture_coverage_count(const struct eigcal_lineset *ls, double fov,
                                   struct eigcal_capture_coverage *cov)
{
    int i, j, w = ls->width, h = ls->height;
    long best = -1;

    memset(cov->count, 0, sizeof cov->count);
    memset(cov->inside, 0, sizeof cov->inside);
    cov->fov = fov;
    cov->nlines = ls->nlines;
    cov->npoints = ls->npoints;
    cov->next_ring = cov->next_sector = -1;
    cov->next_theta = 0.0;
    for (i = 0; i < ls->npoints; i++) {
        double th;
        int ring, sect;
        eigcal_capture_cell(w, h, fov, ls->xy[2 * i], ls->xy[2 * i + 1], &th, &ring, &sect);
        cov->count[ring][sect]++;
    }
    /* A cell is shown if part of it is in the frame. */
    for (j = 0; j < h; j += 4)
        for (i = 0; i < w; i += 4) {
            double th;
            int ring, sect;
            eigcal_capture_cell(w, h, fov, i, j, &th, &ring, &sect);
            cov->inside[ring][sect] = 1;
        }
    /* The next position: the emptiest cell whose advised point (its sector's middle
     * azimuth at next_theta) is in the frame, the inner rings first among equals (the
     * coverage grows outward from what the screen already reached). A cell that only
     * touches the frame once pointed above row 0 ("97 degrees toward the top" on 640x480). */
    for (i = 0; i < EIGCAL_CAPTURE_RINGS; i++)
        for (j = 0; j < EIGCAL_CAPTURE_SECTORS; j++) {
            double rr = (15.0 * i + 7.0) / (0.5 * fov) * 0.5 * (w < h ? w : h);
            double px = 0.5 * (w - 1) + rr * cos(j * EIGCAL_PI / 4.0);
            double py = 0.5 * (h - 1) + rr * sin(j * EIGCAL_PI / 4.0);
            if (px < 0.0 || py < 0.0 || px > w - 1.0 || py > h - 1.0)
                continue;
            if (cov->inside[i][j] && (best < 0 || cov->count[i][j] < best)) {
                best = cov->count[i][j];
                cov->next_ring = i;
                cov->next_sector = j;
            }
        }
    if (cov->next_ring >= 0)
        cov->next_theta = 15.0 * cov->next_ring + 7.0;
}

int eigcal_capture_coverage_png(const char *path, const struct eigcal_lineset *ls,
                                const struct eigcal_capture_coverage *cov, char *err,
                                size_t errlen)
{
    struct eigcal_img8 img = {0, 0, 0, 0, NULL};
    int x, y, i, rc, w = ls->width, h = ls->height;
    long maxc = 1;

    if (eigcal_img8_alloc(&img, w, h, 3) != 0) {
        snprintf(err, errlen, "out of memory for a %dx%d picture", w, h);
        return -ENOMEM;
    }
    for (i = 0; i < EIGCAL_CAPTURE_RINGS * EIGCAL_CAPTURE_SECTORS; i++)
        if (cov->count[i / EIGCAL_CAPTURE_SECTORS][i % EIGCAL_CAPTURE_SECTORS] > maxc)
            maxc = cov->count[i / EIGCAL_CAPTURE_SECTORS][i % EIGCAL_CAPTURE_SECTORS];
    for (y = 0; y < h; y++)
        for (x = 0; x < w; x++) {
            double th, v;
            int ring, sect, ring2, sect2;
            unsigned char *p = img.data + (size_t)y * img.stride + 3 * (size_t)x;
            eigcal_capture_cell(w, h, cov->fov, x, y, &th, &ring, &sect);
            v = log1p((double)cov->count[ring][sect]) / log1p((double)maxc);
            p[0] = 40;
            p[1] = (unsigned char)(40 + 160 * v);
            p[2] = (unsigned char)(40 + 40 * v);
            /* Cell borders. */
            if (x + 1 < w) {
                eigcal_capture_cell(w, h, cov->fov, x + 1, y, &th, &ring2, &sect2);
                if (ring2 != ring || sect2 != sect)
                    p[0] = p[1] = p[2] = 140;
            }
            if (y + 1 < h) {
                eigcal_capture_cell(w, h, cov->fov, x, y + 1, &th, &ring2, &sect2);
                if (ring2 != ring || sect2 != sect)
                    p[0] = p[1] = p[2] = 140;
            }
        }
    for (i = 0; i < ls->npoints; i++) {
        int px = (int)lrint(ls->xy[2 * i]), py = (int)lrint(ls->xy[2 * i + 1]);
        if (px >= 0 && px < w && py >= 0 && py < h) {
            unsigned char *p = img.data + (size_t)py * img.stride + 3 * (size_t)px;
            p[0] = 255;
            p[1] = 60;
            p[2] = 40;
        }
    }
    rc = eigcal_png_write8(path, &img, err, errlen);
    eigcal_img8_free(&img);
    return rc;
}

/* ---- advice from the fit ---------------------------------------------------------------- */

#define EIGCAL_ADVISE_DEGREE 3

double eigcal_capture_position_std(const struct eigcal_model *m, const double *cov,
                                   double theta_eval)
{
    int P = eigcal_model_nparams(m), n = 0;
    double sum = 0.0, pp = cov[0] + cov[P + 1];
    for (double t = 0.0; t <= theta_eval + 1e-9; t += 2.5) {
        double rs;
        if (eigcal_radius_std(m, cov, t * EIGCAL_PI / 180.0, &rs) != EIGCAL_OK || !isfinite(rs))
            return (double)NAN;
        sum += pp + rs * rs;
        n++;
    }
    return n > 0 ? sqrt(sum / n) : (double)NAN;
}

/* Append src's groups (ids shifted by id_offset), lines and orthogonal pairs to dst: 0 or
 * -ENOMEM. */
static int append_lines(struct eigcal_lineset *dst, const struct eigcal_lineset *src,
                        int id_offset)
{
    int g0 = dst->ngroups, i;
    for (i = 0; i < src->ngroups; i++)
        if (eigcal_lineset_add_group(dst, src->group_id[i] + id_offset, src->group_attrs[i]) < 0)
            return -ENOMEM;
    for (i = 0; i < src->nlines; i++) {
        int a = src->line_start[i], g = src->line_group[i];
        if (eigcal_lineset_add_line(dst, g < 0 ? -1 : g0 + g, src->line_start[i + 1] - a,
                                    src->xy + 2 * a) < 0)
            return -ENOMEM;
    }
    for (i = 0; i < src->northo; i++)
        if (eigcal_lineset_add_ortho(dst, g0 + src->ortho[2 * i], g0 + src->ortho[2 * i + 1]) < 0)
            return -ENOMEM;
    return 0;
}

/* The screen's half angle the positions so far showed (degrees): per group, the largest
 * angle of its points' rays from their mean direction, which for a square screen of half
 * angle a is about atan(sqrt 2 tan a) (the corners); the median over groups. */
static double screen_half_angle(const struct eigcal_lineset *ls, const struct eigcal_model *m)
{
    double vals[256], v;
    int nv = 0, g, i, j, k;
    for (g = 0; g < ls->ngroups && nv < 256; g++) {
        double mean[3] = {0.0, 0.0, 0.0}, ray[3], cmin = 1.0, nrm;
        int cnt = 0;
        for (i = 0; i < ls->nlines; i++)
            if (ls->line_group[i] == g)
                for (j = ls->line_start[i]; j < ls->line_start[i + 1]; j++)
                    if (eigcal_model_ray(m, ls->xy[2 * j], ls->xy[2 * j + 1], ray, NULL) == EIGCAL_OK) {
                        for (k = 0; k < 3; k++)
                            mean[k] += ray[k];
                        cnt++;
                    }
        nrm = sqrt(mean[0] * mean[0] + mean[1] * mean[1] + mean[2] * mean[2]);
        if (cnt < 10 || nrm <= 0.0)
            continue;
        for (i = 0; i < ls->nlines; i++)
            if (ls->line_group[i] == g)
                for (j = ls->line_start[i]; j < ls->line_start[i + 1]; j++)
                    if (eigcal_model_ray(m, ls->xy[2 * j], ls->xy[2 * j + 1], ray, NULL) == EIGCAL_OK) {
                        double c = (ray[0] * mean[0] + ray[1] * mean[1] + ray[2] * mean[2]) / nrm;
                        if (c < cmin)
                            cmin = c;
                    }
        vals[nv++] = atan(tan(acos(cmin)) / sqrt(2.0)) * 180.0 / EIGCAL_PI;
    }
    if (nv == 0)
        return 30.0;
    for (i = 1; i < nv; i++) /* insertion sort: a few dozen groups */
        for (j = i; j > 0 && vals[j - 1] > vals[j]; j--) {
            v = vals[j];
            vals[j] = vals[j - 1];
            vals[j - 1] = v;
        }
    v = vals[nv / 2];
    return v < 10.0 ? 10.0 : v > 60.0 ? 60.0 : v;
}

/* Fit f's statistical weights extended to aug, whose first base_lines lines and base_ortho
 * pairs are f's: the new ones get the mean weight of the old (they are as good as the
 * average line; only the covariance's shape matters for the ranking). 0 or -ENOMEM. */
static int extend_weights(const struct eigcal_pipeline_fit *f, int base_lines, int base_ortho,
                          const struct eigcal_lineset *aug, struct eigcal_pipeline_fit *out)
{
    *out = *f;
    out->line_weight = out->ortho_weight = NULL;
    if (f->line_weight != NULL) {
        double mean = 0.0;
        if ((out->line_weight = malloc(sizeof(double) * (size_t)aug->nlines)) == NULL)
            return -ENOMEM;
        for (int i = 0; i < base_lines; i++)
            mean += (out->line_weight[i] = f->line_weight[i]) / base_lines;
        for (int i = base_lines; i < aug->nlines; i++)
            out->line_weight[i] = mean;
    }
    if (f->ortho_weight != NULL && aug->northo > 0) {
        double mean = 0.0;
        if ((out->ortho_weight = malloc(sizeof(double) * (size_t)aug->northo)) == NULL)
            return -ENOMEM;
        for (int i = 0; i < base_ortho; i++)
            mean += (out->ortho_weight[i] = f->ortho_weight[i]) / (base_ortho > 0 ? base_ortho : 1);
        for (int i = base_ortho; i < aug->northo; i++)
            out->ortho_weight[i] = base_ortho > 0 ? mean : 1.0;
    }
    return 0;
}

/* Residual degrees of freedom of the fit's terms on ls. */
static double dof_total(const struct eigcal_lineset *ls, const struct eigcal_pipeline_fit *f,
                        unsigned use)
{
    double d[3];
    struct eigcal_lines L = eigcal_pipeline_fit_lines(ls, f);
    eigcal_cost_dof(&L, use, d);
    return d[0] + d[1] + d[2];
}

int eigcal_capture_advise(const struct eigcal_lineset *ls, double fov,
                          struct eigcal_capture_advice *adv, char *err, size_t errlen)
{
    struct eigcal_pipeline_options po = eigcal_pipeline_options_default();
    struct eigcal_pipeline_result *r = calloc(1, sizeof *r);
    struct eigcal_pipeline_fit fk;
    const struct eigcal_pipeline_fit *F;
    double cov0[EIGCAL_MAX_PARAMS * EIGCAL_MAX_PARAMS];
    const struct eigcal_model *m;
    double theta_lim, r_lim, cov[EIGCAL_MAX_PARAMS * EIGCAL_MAX_PARAMS], best = INFINITY;
    double dof_now, field;
    int P, rc = -EINVAL, fitted;

    memset(adv, 0, sizeof *adv);
    memset(&fk, 0, sizeof fk);
    if (r == NULL) {
        snprintf(err, errlen, "out of memory");
        return -ENOMEM;
    }
    po.resample = 0; /* the jackknife's std is not used here, and it is most of the time */
    if ((fitted = eigcal_pipeline_run(ls, &po, r) == 0) == 0 || !r->has_cov) {
        /* (the pipeline's own message is for eigcal-calibrate's user; here it is just
         * too early) */
        snprintf(err, errlen, "%s", fitted ? "no covariance yet" : "no fit yet");
        goto done;
    }
    /* The ranking is made for the model the finished session will need, not the few
     * parameters a position or two support: below EIGCAL_ADVISE_DEGREE the fit is refitted
     * at that degree (a low-degree covariance says nothing about r(theta)'s shape beyond
     * the data and would rank every outward position alike). */
    F = &r->fit;
    memcpy(cov0, r->cov, sizeof cov0);
    if (r->fit.model.degree < EIGCAL_ADVISE_DEGREE &&
        eigcal_pipeline_refit(&r->lines, &r->fit.model, EIGCAL_ADVISE_DEGREE, &po, &fk) == 0 &&
        eigcal_pipeline_uncertainty(&r->lines, &fk, &po, cov, NULL) == 0) {
        F = &fk;
        memcpy(cov0, cov, sizeof cov0);
    }
    m = &F->model;
    P = eigcal_model_nparams(m);
    if (eigcal_model_limits(m, &theta_lim, &r_lim) != EIGCAL_OK) {
        snprintf(err, errlen, "the fit has no valid field");
        goto done;
    }
    field = fmin(0.5 * fov, theta_lim * 180.0 / EIGCAL_PI - 1.0);
    adv->theta_eval = fmin(90.0, field);
    adv->screen_half = screen_half_angle(&r->lines, m);
    adv->now_px = adv->next_px = eigcal_capture_position_std(m, cov0, adv->theta_eval);
    dof_now = dof_total(&r->lines, F, po.use) - P;
    for (int ti = 0; 15.0 * ti <= field; ti++) {
        for (int sj = 0; sj < (ti == 0 ? 1 : EIGCAL_CAPTURE_SECTORS); sj++) {
            double th = 15.0 * ti, az = 45.0 * sj, c2[2] = {th, az}, X[3], x, y, s, dof_aug;
            struct eigcal_synthlines_options so = eigcal_synthlines_defaults(ls->width, ls->height);
            struct eigcal_lineset cand, aug;
            struct eigcal_pipeline_fit fa;
            char e2[256];
            int ok;

            X[0] = sin(th * EIGCAL_PI / 180.0) * cos(az * EIGCAL_PI / 180.0);
            X[1] = sin(th * EIGCAL_PI / 180.0) * sin(az * EIGCAL_PI / 180.0);
            X[2] = cos(th * EIGCAL_PI / 180.0);
            if (eigcal_model_project(m, X, &x, &y) != EIGCAL_OK || x < 0.0 || y < 0.0 ||
                x > ls->width - 1.0 || y > ls->height - 1.0)
                continue;
            so.positions = 1;
            so.centers = c2;
            so.screen_half_deg = adv->screen_half;
            so.theta_keep_deg = field;
            if (eigcal_synthlines_make(m, &so, &cand, e2, sizeof e2) != 0) {
                eigcal_lineset_free(&cand);
                continue;
            }
            eigcal_lineset_init(&aug, ls->width, ls->height);
            ok = append_lines(&aug, &r->lines, 0) == 0 && append_lines(&aug, &cand, 1 << 20) == 0 &&
                 extend_weights(F, r->lines.nlines, r->lines.northo, &aug, &fa) == 0;
            /* Keep the current residual variance: the candidate's lines are exact through
             * the fit, so J stays and only the degrees of freedom grow; undo that. */
            if (ok && eigcal_pipeline_uncertainty(&aug, &fa, &po, cov, NULL) == 0 &&
                (dof_aug = dof_total(&aug, &fa, po.use) - P) > 0.0 && dof_now > 0.0) {
                for (int k = 0; k < P * P; k++)
                    cov[k] *= dof_aug / dof_now;
                s = eigcal_capture_position_std(m, cov, adv->theta_eval);
                adv->candidates++;
                if (isfinite(s) && s < best) {
                    best = s;
                    adv->theta = th;
                    adv->azimuth = az;
                    adv->sector = ti == 0 ? -1 : sj;
                    adv->x = x;
                    adv->y = y;
                    adv->next_px = s;
                }
            }
            free(fa.line_weight);
            free(fa.ortho_weight);
            eigcal_lineset_free(&aug);
            eigcal_lineset_free(&cand);
        }
    }
    if (!isfinite(best)) {
        snprintf(err, errlen, "no candidate position inside the image and the lens's field");
        goto done;
    }
    rc = 0;
done:
    eigcal_pipeline_fit_free(&fk);
    eigcal_pipeline_result_free(r);
    free(r);
    return rc;
}
