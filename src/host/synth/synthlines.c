/* Exact projected lines for tests and examples: see host/synth/synthlines.h. */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "host/synth/synthlines.h"
#include "host/util/vec3.h"


double eigcal_rand_uniform(unsigned long long *state)
{
    unsigned long long x = *state ? *state : 0x9E3779B97F4A7C15ull;
    x ^= x >> 12;
    x ^= x << 25;
    x ^= x >> 27;
    *state = x;
    return (double)((x * 2685821657736338717ull) >> 11) * (1.0 / 9007199254740992.0);
}

double eigcal_rand_normal(unsigned long long *state)
{
    double u1, u2;
    do u1 = eigcal_rand_uniform(state); while (u1 <= 0.0);
    u2 = eigcal_rand_uniform(state);
    return sqrt(-2.0 * log(u1)) * cos(2.0 * EIGCAL_PI * u2);
}

struct eigcal_synthlines_options eigcal_synthlines_defaults(int width, int height)
{
    /* What is not named is 0: no noise, skew or bow, theta limits from the lens, no centers. */
    static const struct eigcal_synthlines_options defaults = {
        .positions = 10, .nangles = 4, .angles = {0.0, 45.0, 90.0, 135.0},
        .lines_per_family = 9, .screen_half_deg = 32.0, .spacing = 4.0, .seed = 1,
        .bow_position = -1};
    struct eigcal_synthlines_options o = defaults;
    o.width = width;
    o.height = height;
    return o;
}

/* Emit the visible runs of one scene line as lines of group g. */
static int emit_line(const struct eigcal_model *lens, const struct eigcal_synthlines_options *o,
                     double theta_keep, double r_lim, const double *P0, const double *u, const double *bw,
                     double s0, double s1, int g, unsigned long long *rng, struct eigcal_lineset *ls, double *buf,
                     int bufcap)
{
    const int fine = 3000;
    int i, n = 0, added = 0;
    double lastx = 0.0, lasty = 0.0;
    for (i = 0; i <= fine + 1; i++) {
        int ok = 0;
        double x = 0.0, y = 0.0;
        if (i <= fine) {
            double s = s0 + (s1 - s0) * (double)i / (double)fine, X[3];
            X[0] = P0[0] + s * u[0];
            X[1] = P0[1] + s * u[1];
            X[2] = P0[2] + s * u[2];
            if (bw) {
                const double q = (2.0 * s - s0 - s1) / (s1 - s0), b = 1.0 - q * q;
                X[0] += b * bw[0];
                X[1] += b * bw[1];
                X[2] += b * bw[2];
            }
            {
                double th = atan2(sqrt(X[0] * X[0] + X[1] * X[1]), X[2]);
                ok = th <= theta_keep && eigcal_model_project_bounded(lens, X, r_lim, &x, &y) == EIGCAL_OK &&
                     x >= 0.0 && y >= 0.0 && x <= (double)(o->width - 1) && y <= (double)(o->height - 1);
            }
        }
        if (ok) {
            if (n == 0 || hypot(x - lastx, y - lasty) >= o->spacing) {
                if (n < bufcap) {
                    buf[2 * n] = x;
                    buf[2 * n + 1] = y;
                    n++;
                }
                lastx = x;
                lasty = y;
            }
        } else if (n > 0) {
            if (n >= 8) {
                int k;
                for (k = 0; k < 2 * n; k++) buf[k] += o->noise * eigcal_rand_normal(rng);
                int rc = eigcal_lineset_add_line(ls, g, n, buf);
                if (rc < 0) return rc;
                added++;
            }
            n = 0;
        }
    }
    return added;
}

int eigcal_synthlines_make(const struct eigcal_model *lens, const struct eigcal_synthlines_options *o,
                           struct eigcal_lineset *ls, char *err, size_t errlen)
{
    double theta_lim, r_lim, tcmax, theta_keep, h;
    unsigned long long rng = (unsigned long long)o->seed * 0x9E3779B97F4A7C15ull + 12345u;
    const int bufcap = 4096;
    double *buf;
    int p, a, j;

    eigcal_lineset_init(ls, o->width, o->height);
    if (eigcal_model_limits(lens, &theta_lim, &r_lim) != EIGCAL_OK) {
        snprintf(err, errlen, "invalid lens model");
        return -EINVAL;
    }
    tcmax = o->theta_center_max_deg > 0.0 ? o->theta_center_max_deg * EIGCAL_PI / 180.0
                                          : fmin(theta_lim - 20.0 * EIGCAL_PI / 180.0, 85.0 * EIGCAL_PI / 180.0);
    theta_keep = o->theta_keep_deg > 0.0 ? o->theta_keep_deg * EIGCAL_PI / 180.0 : 0.98 * theta_lim;
    h = tan(o->screen_half_deg * EIGCAL_PI / 180.0);
    buf = malloc(sizeof(double) * 2 * (size_t)bufcap);
    if (!buf) {
        snprintf(err, errlen, "out of memory");
        return -ENOMEM;
    }
    for (p = 0; p < o->positions; p++) {
        /* Screen centres: one on the axis, the rest on three rings out to tcmax with the
         * azimuth advanced by the golden angle, so every sector of the image circle is hit. */
        const double ring[3] = {0.4, 0.72, 1.0};
        double tc = p == 0 ? 0.0 : tcmax * ring[(p - 1) % 3];
        double ph = 2.39996322972865332 * (double)p + 0.3;
        if (o->centers != NULL) {
            tc = o->centers[2 * p] * EIGCAL_PI / 180.0;
            ph = o->centers[2 * p + 1] * EIGCAL_PI / 180.0;
        }
        double d[3], ex[3], ey[3], up[3] = {0.0, 1.0, 0.0}, roll = 2.0 * EIGCAL_PI * eigcal_rand_uniform(&rng);
        d[0] = sin(tc) * cos(ph);
        d[1] = sin(tc) * sin(ph);
        d[2] = cos(tc);
        if (fabs(d[1]) > 0.9) { up[0] = 1.0; up[1] = 0.0; }
        eigcal_cross3(up, d, ex);
        (void)eigcal_normalize3(ex); /* up is never along d here */
        eigcal_cross3(d, ex, ey);
        {
            /* a random roll of the screen in its own plane */
            double c = cos(roll), s = sin(roll), e2[3], f2[3];
            for (j = 0; j < 3; j++) {
                e2[j] = c * ex[j] + s * ey[j];
                f2[j] = -s * ex[j] + c * ey[j];
            }
            memcpy(ex, e2, sizeof ex);
            memcpy(ey, f2, sizeof ey);
        }
        for (a = 0; a < o->nangles; a++) {
            char attrs[64];
            const double nominal = fmod(fmod(o->angles[a], 180.0) + 180.0, 180.0);
            double al = (o->angles[a] + (nominal >= 90.0 ? o->skew_deg : 0.0)) * EIGCAL_PI / 180.0, u[3], w[3], bw[3];
            const int bowed = p == o->bow_position && o->bow != 0.0;
            int g, id = p * 1000 + (int)lround(o->angles[a]);
            snprintf(attrs, sizeof attrs, "position=%d angle=%g", p, o->angles[a]);
            g = eigcal_lineset_add_group(ls, id, attrs);
            if (g < 0) goto fail;
            for (j = 0; j < 3; j++) {
                u[j] = cos(al) * ex[j] + sin(al) * ey[j];
                w[j] = -sin(al) * ex[j] + cos(al) * ey[j];
                bw[j] = o->bow * w[j];
            }
            for (j = 0; j < o->lines_per_family; j++) {
                /* offset t along w; the line's extent inside the square screen |a|,|b| <= h */
                double t = h * (-0.85 + 1.7 * (double)j / (double)(o->lines_per_family > 1 ? o->lines_per_family - 1 : 1));
                double ca = cos(al), sa = sin(al), s0 = -1e9, s1 = 1e9, P0[3];
                /* screen coords of t w + s u: a = -t sa + s ca, b = t ca + s sa */
                if (fabs(ca) > 1e-9) {
                    double lo = (-h + t * sa) / ca, hi = (h + t * sa) / ca;
                    if (lo > hi) { double q = lo; lo = hi; hi = q; }
                    s0 = fmax(s0, lo);
                    s1 = fmin(s1, hi);
                } else if (fabs(t * sa) > h) continue;
                if (fabs(sa) > 1e-9) {
                    double lo = (-h - t * ca) / sa, hi = (h - t * ca) / sa;
                    if (lo > hi) { double q = lo; lo = hi; hi = q; }
                    s0 = fmax(s0, lo);
                    s1 = fmin(s1, hi);
                } else if (fabs(t * ca) > h) continue;
                if (!(s1 > s0)) continue;
                for (int q = 0; q < 3; q++) P0[q] = d[q] + t * w[q];
                if (emit_line(lens, o, theta_keep, r_lim, P0, u, bowed ? bw : NULL, s0, s1, g, &rng, ls, buf, bufcap) < 0) goto fail;
            }
        }
        for (a = 0; a < o->nangles; a++) {
            int b;
            for (b = a + 1; b < o->nangles; b++) {
                double dd = fabs(fmod(fabs(o->angles[a] - o->angles[b]), 180.0) - 90.0);
                if (dd < 1e-9) {
                    int ga = eigcal_lineset_group_index(ls, p * 1000 + (int)lround(o->angles[a]));
                    int gb = eigcal_lineset_group_index(ls, p * 1000 + (int)lround(o->angles[b]));
                    if (eigcal_lineset_add_ortho(ls, ga, gb) < 0) goto fail;
                }
            }
        }
    }
    free(buf);
    if (ls->nlines < 3) {
        snprintf(err, errlen, "no lines are visible through this lens");
        eigcal_lineset_free(ls);
        return -EINVAL;
    }
    return 0;
fail:
    free(buf);
    snprintf(err, errlen, "could not build the line set (out of memory?)");
    eigcal_lineset_free(ls);
    return -ENOMEM;
}
