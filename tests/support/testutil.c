#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "testutil.h"
#include "eigcal/cost.h"
#include "host/synth/synthlines.h"


void tu_lens(int which, struct tu_lens *out)
{
    memset(out, 0, sizeof *out);
    switch (which) {
    case 0:
        out->name = "stereographic+odd";
        out->width = 640;
        out->height = 480;
        out->fov_deg = 190.0;
        eigcal_model_init(&out->model, EIGCAL_PROJ_STEREOGRAPHIC, 150.0, 322.4, 236.7, 148.0);
        eigcal_model_set_degree(&out->model, 3);
        out->model.a[0] = -0.018;
        out->model.a[1] = 0.0031;
        out->model.a[2] = -0.00025;
        break;
    case 1:
        /* 190 degrees inside a 640x480 frame: the circle of 95 degrees has r = 300 px */
        out->name = "equidistant-190";
        out->width = 640;
        out->height = 480;
        out->fov_deg = 190.0;
        eigcal_model_init(&out->model, EIGCAL_PROJ_EQUIDISTANT, 150.0, 318.2, 241.9, 300.0 / (95.0 * EIGCAL_PI / 180.0));
        break;
    default:
        out->name = "equisolid-200-offset";
        out->width = 1024;
        out->height = 1024;
        out->fov_deg = 200.0;
        eigcal_model_init(&out->model, EIGCAL_PROJ_EQUISOLID, 320.0, 511.5 + 20.0, 511.5 - 6.0,
                          480.0 / (2.0 * sin(0.5 * 100.0 * EIGCAL_PI / 180.0)));
        break;
    }
}

struct eigcal_synthlines_options tu_synth_options(const struct tu_lens *lens, double noise,
                                                  unsigned long seed)
{
    struct eigcal_synthlines_options o = eigcal_synthlines_defaults(lens->width, lens->height);
    o.noise = noise;
    o.seed = seed;
    o.theta_keep_deg = 0.5 * lens->fov_deg;
    return o;
}

int tu_synth(const struct tu_lens *lens, const struct eigcal_synthlines_options *o,
             struct eigcal_lineset *ls)
{
    char err[256];
    if (eigcal_synthlines_make(&lens->model, o, ls, err, sizeof err) != 0) {
        fprintf(stderr, "tu_synth: %s\n", err);
        return -1;
    }
    return 0;
}

int tu_lines(const struct tu_lens *lens, double noise, unsigned long seed, struct eigcal_lineset *ls)
{
    struct eigcal_synthlines_options o = tu_synth_options(lens, noise, seed);
    return tu_synth(lens, &o, ls);
}

int tu_data_make(struct tu_data *d, int which, double noise, unsigned long seed)
{
    int rc;
    tu_lens(which, &d->lens);
    rc = tu_lines(&d->lens, noise, seed, &d->ls);
    if (rc == 0)
        d->L = eigcal_lineset_view(&d->ls);
    return rc;
}

int tu_defect_lines(double noise, unsigned long seed, double skew_deg, int bow_position,
                    double bow, struct tu_lens *lens, struct eigcal_lineset *ls)
{
    struct eigcal_synthlines_options o;
    tu_lens(0, lens);
    o = tu_synth_options(lens, noise, seed);
    o.skew_deg = skew_deg;
    o.bow_position = bow_position;
    o.bow = bow;
    return tu_synth(lens, &o, ls);
}

double tu_rtheta_error(const struct eigcal_model *est, const struct eigcal_model *truth,
                       double theta_max_deg)
{
    double worst = 0.0;
    int i;
    for (i = 0; i <= 180; i++) {
        double t = theta_max_deg * EIGCAL_PI / 180.0 * (double)i / 180.0, r1, r2;
        if (eigcal_model_radius(est, t, &r1) || eigcal_model_radius(truth, t, &r2)) return HUGE_VAL;
        if (fabs(r1 - r2) > worst) worst = fabs(r1 - r2);
    }
    return worst;
}

int tu_calibrate(const struct eigcal_lineset *ls, int projection, int degree, unsigned use,
                 struct eigcal_model *out, struct eigcal_lm_report *rep)
{
    return tu_calibrate_weights(ls, projection, degree, use, out, rep, NULL, NULL);
}

int tu_calibrate_weights(const struct eigcal_lineset *ls, int projection, int degree, unsigned use,
                         struct eigcal_model *out, struct eigcal_lm_report *rep, double *lw, double *ow)
{
    struct eigcal_lines L = eigcal_lineset_view(ls);
    struct eigcal_lm_options o = eigcal_lm_options_default();
    size_t n = eigcal_lm_work_doubles(degree + 3, L.nlines);
    double *work = malloc(n * sizeof *work);
    int rc;
    if (!work) return EIGCAL_ENOMEM;
    o.use = use;
    o.line_weight_out = lw;
    o.ortho_weight_out = ow;
    rc = eigcal_guess(out, projection, ls->width, ls->height, &L, NULL, 0.0);
    if (rc == EIGCAL_OK) rc = eigcal_calibrate(out, &L, degree, &o, rep, work, n);
    free(work);
    return rc;
}

double tu_tls_max_offset(const double *px, const double *py, int n)
{
    double mx = 0.0, my = 0.0, sxx = 0.0, syy = 0.0, sxy = 0.0, t, ux, uy, worst = 0.0;
    int i;
    if (n < 2)
        return 0.0;
    for (i = 0; i < n; i++) {
        mx += px[i];
        my += py[i];
    }
    mx /= n;
    my /= n;
    for (i = 0; i < n; i++) {
        sxx += (px[i] - mx) * (px[i] - mx);
        syy += (py[i] - my) * (py[i] - my);
        sxy += (px[i] - mx) * (py[i] - my);
    }
    /* the angle of the principal axis: no cancellation for lines near an axis, and a
     * direction (1, 0) when the points are all one point */
    t = 0.5 * atan2(2.0 * sxy, sxx - syy);
    ux = cos(t);
    uy = sin(t);
    for (i = 0; i < n; i++) {
        double e = fabs(-(px[i] - mx) * uy + (py[i] - my) * ux);
        if (e > worst)
            worst = e;
    }
    return worst;
}

int tu_calib_1280(struct eigcal_calib *c, int projection, double f, const double *a, int degree)
{
    int i, rc;
    eigcal_calib_init(c);
    c->width = 1280;
    c->height = 800;
    rc = eigcal_model_init(&c->model, projection, 300.0, 641.5, 398.25, f);
    if (rc == EIGCAL_OK)
        rc = eigcal_model_set_degree(&c->model, degree);
    for (i = 0; rc == EIGCAL_OK && i < degree; i++)
        c->model.a[i] = a[i];
    return rc;
}

int tu_stereo2(struct eigcal_model *m, double f0, double u0, double v0, double f, double a1,
               double a2)
{
    int rc = eigcal_model_init(m, EIGCAL_PROJ_STEREOGRAPHIC, f0, u0, v0, f);
    if (rc == EIGCAL_OK)
        rc = eigcal_model_set_degree(m, 2);
    if (rc == EIGCAL_OK) {
        m->a[0] = a1;
        m->a[1] = a2;
    }
    return rc;
}

double *tu_cost_work(int nparams, const struct eigcal_lines *L, size_t *n)
{
    *n = eigcal_cost_work_doubles(nparams, L->nlines);
    return malloc(*n * sizeof(double));
}

double *tu_doubles(int n)
{
    double *p = malloc(sizeof(double) * (size_t)(n > 0 ? n : 1));
    if (p == NULL) {
        fprintf(stderr, "tu_doubles: out of memory for %d doubles\n", n);
        abort();
    }
    return p;
}
