#include "host/synth/effects.h"
#include "host/synth/pattern.h"
#include "host/synth/render.h"
#include "host/util/atomic.h"
#include "host/util/cli.h"
#include "host/util/vec3.h"

#include <errno.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <jpeglib.h>

void eigcal_effects_default(struct eigcal_effects *e)
{
    static const struct eigcal_effects none = {
        .screen_mm = 600.0, .grid_pixels = 1920.0, .grid_fill = 0.7, .display_gamma = 2.2,
        .flicker_rows = 120.0, .channel = -1};
    *e = none;
}

int eigcal_effects_any(const struct eigcal_effects *e)
{
    return e != NULL && (e->curve_mm > 0.0 || e->grid || e->subpixels || e->viewangle > 0.0 ||
                         e->chroma_px != 0.0 || e->fieldblur_px > 0.0 || e->bayer ||
                         e->exposure > 0.0 || e->flicker > 0.0 || e->response > 0.0 ||
                         e->jpeg_quality > 0);
}

int eigcal_effects_colour(const struct eigcal_effects *e)
{
    return e != NULL && (e->chroma_px != 0.0 || e->bayer || e->subpixels);
}

const char *eigcal_effects_help(void)
{
    return "  --effect NAME[=S]      a real camera's or screen's effect (repeatable; all off\n"
           "                         by default; docs/effects.md): curved[=MM] (screen radius,\n"
           "                         1500), grid[=FILL] (screen pixels, 0.7), subpixels,\n"
           "                         viewangle[=S] (TN panel 1), chroma[=PX] (1), fieldblur[=PX]\n"
           "                         (1), bayer, exposure[=REL] (0.05), flicker[=AMP] (0.1),\n"
           "                         response[=S] (1), jpeg[=Q] (60), all (all but curved),\n"
           "                         display=G (the screen's gamma, 2.2; implies grid)\n";
}

/* One name: its strength from "=S" (or the default), checked against [lo, hi]. */
struct effect_name {
    const char *name;
    double def, lo, hi;
};

static const struct effect_name names[] = {
    {"curved", 1500.0, 100.0, 100000.0}, {"grid", 0.7, 0.05, 1.0},  {"subpixels", 0.7, 0.05, 1.0},
    {"viewangle", 1.0, 0.0, 2.0},        {"chroma", 1.0, -10.0, 10.0}, {"fieldblur", 1.0, 0.0, 10.0},
    {"bayer", 1.0, 1.0, 1.0},            {"exposure", 0.05, 0.0, 0.5}, {"flicker", 0.1, 0.0, 0.9},
    {"response", 1.0, 0.0, 1.0},         {"jpeg", 60.0, 1.0, 100.0},   {"display", 2.2, 1.0, 3.5},
    {"all", 1.0, 1.0, 1.0},              {NULL, 0.0, 0.0, 0.0}};

static void set_effect(struct eigcal_effects *e, int which, double v)
{
    switch (which) {
    case 0: e->curve_mm = v; break;
    case 1: e->grid = 1; e->grid_fill = v; break;
    case 2: e->grid = 1; e->subpixels = 1; e->grid_fill = v; break;
    case 3: e->viewangle = v; break;
    case 4: e->chroma_px = v; break;
    case 5: e->fieldblur_px = v; break;
    case 6: e->bayer = 1; break;
    case 7: e->exposure = v; break;
    case 8: e->flicker = v; break;
    case 9: e->response = v; break;
    case 10: e->jpeg_quality = (int)lround(v); break;
    case 11: e->grid = 1; e->display_gamma = v; break;
    default:
        for (int k = 1; k < 11; k++)
            set_effect(e, k, names[k].def);
        break;
    }
}

int eigcal_effects_parse(struct eigcal_effects *e, const char *arg, char *err, size_t errlen)
{
    const char *eq = strchr(arg, '=');
    size_t len = eq != NULL ? (size_t)(eq - arg) : strlen(arg);
    int i;

    for (i = 0; names[i].name != NULL; i++)
        if (strlen(names[i].name) == len && strncmp(arg, names[i].name, len) == 0)
            break;
    if (names[i].name == NULL) {
        eigcal_set_err(err, errlen,
                       "unknown effect '%.*s' (curved, grid, subpixels, viewangle, chroma, "
                       "fieldblur, bayer, exposure, flicker, response, jpeg, display, all)",
                       (int)len, arg);
        return -EINVAL;
    }
    double v = names[i].def;
    if (eq != NULL && (eigcal_cli_parse_double_strict(eq + 1, &v) != 0 || !(v >= names[i].lo) ||
                       !(v <= names[i].hi))) {
        eigcal_set_err(err, errlen, "bad strength in effect '%s': %s takes %g..%g", arg,
                       names[i].name, names[i].lo, names[i].hi);
        return -EINVAL;
    }
    set_effect(e, i, v);
    return 0;
}

static void normal_to_camera(const struct eigcal_screen *scr, double nc[3])
{
    eigcal_cross3(scr->ex, scr->ey, nc);
    if (eigcal_dot3(nc, scr->center) > 0.0)
        nc[0] = -nc[0], nc[1] = -nc[1], nc[2] = -nc[2];
}

double eigcal_effects_radius(const struct eigcal_effects *e, const struct eigcal_screen *scr)
{
    if (e == NULL || !(e->curve_mm > 0.0))
        return 0.0;
    return e->curve_mm / e->screen_mm * scr->width;
}

void eigcal_effects_screen_point(const struct eigcal_effects *e, const struct eigcal_screen *scr,
                                 double s, double t, double X[3])
{
    double R = eigcal_effects_radius(e, scr), nc[3];

    if (R == 0.0) {
        eigcal_render_screen_point(scr, s, t, X);
        return;
    }
    /* The cylinder touches the flat screen along its t axis; its axis lies R towards the
     * camera, so the sides come forward by R (1 - cos(s / R)). */
    normal_to_camera(scr, nc);
    for (int i = 0; i < 3; i++)
        X[i] = scr->center[i] + R * sin(s / R) * scr->ex[i] + t * scr->ey[i] +
               R * (1.0 - cos(s / R)) * nc[i];
}

int eigcal_effects_hit(const struct eigcal_effects *e, const struct eigcal_screen *scr,
                       const double d[3], double *s, double *t, double *cos_view)
{
    double R = eigcal_effects_radius(e, scr), nc[3], q[3];
    double dl = sqrt(eigcal_dot3(d, d));

    normal_to_camera(scr, nc);
    if (R == 0.0) {
        double dn = eigcal_dot3(d, nc), k;
        if (dn == 0.0 || !((k = eigcal_dot3(scr->center, nc) / dn) > 0.0))
            return 0;
        for (int i = 0; i < 3; i++)
            q[i] = k * d[i] - scr->center[i];
        *s = eigcal_dot3(q, scr->ex);
        *t = eigcal_dot3(q, scr->ey);
        *cos_view = fabs(dn) / dl;
        return 1;
    }
    /* |P - A| = R across the axis (A = centre + R nc, direction ey), P = k d: the far root
     * of a quadratic in k (the camera sits inside the cylinder). */
    double A[3], dp[3], ap[3], a, b, c, disc, k, P[3], rel[3], ex_c, nc_c, nrm[3];
    for (int i = 0; i < 3; i++)
        A[i] = scr->center[i] + R * nc[i];
    double dy = eigcal_dot3(d, scr->ey), ay = eigcal_dot3(A, scr->ey);
    for (int i = 0; i < 3; i++) {
        dp[i] = d[i] - dy * scr->ey[i];
        ap[i] = A[i] - ay * scr->ey[i];
    }
    a = eigcal_dot3(dp, dp);
    b = -2.0 * eigcal_dot3(dp, ap);
    c = eigcal_dot3(ap, ap) - R * R;
    disc = b * b - 4.0 * a * c;
    if (a == 0.0 || disc < 0.0)
        return 0;
    k = (-b + sqrt(disc)) / (2.0 * a);
    if (!(k > 0.0))
        return 0;
    for (int i = 0; i < 3; i++) {
        P[i] = k * d[i];
        rel[i] = P[i] - A[i];
    }
    ex_c = eigcal_dot3(rel, scr->ex);
    nc_c = -eigcal_dot3(rel, nc);
    /* Only the half of the cylinder on the screen's side (|s| < pi R / 2 is plenty). */
    if (!(nc_c > 0.0))
        return 0;
    *s = R * atan2(ex_c, nc_c);
    *t = eigcal_dot3(rel, scr->ey);
    for (int i = 0; i < 3; i++)
        nrm[i] = rel[i] - eigcal_dot3(rel, scr->ey) * scr->ey[i];
    *cos_view = fabs(eigcal_dot3(nrm, d)) / (sqrt(eigcal_dot3(nrm, nrm)) * dl);
    return 1;
}

/* The fraction of [x - f/2, x + f/2] covered by apertures [0, a) + k p (a box filter of the
 * sample's footprint f over the aperture pattern; a point sample when f is 0). */
static double coverage(double x, double f, double a, double p)
{
    if (!(f > 1e-3 * p)) {
        double m = x / p - floor(x / p);
        return m * p < a ? 1.0 : 0.0;
    }
    /* C(x): the covered length in [0, x]. */
    double lo = x - 0.5 * f, hi = x + 0.5 * f, c[2];
    for (int i = 0; i < 2; i++) {
        double v = i == 0 ? lo : hi, n = floor(v / p), m = v - n * p;
        c[i] = n * a + (m < a ? m : a);
    }
    return (c[1] - c[0]) / f;
}

void eigcal_effects_pixel(const struct eigcal_effects *e, const struct eigcal_screen *scr,
                          double *s, double *t, const double foot[2], double ap[3])
{
    ap[0] = ap[1] = ap[2] = 1.0;
    if (e == NULL || !e->grid)
        return;
    double p = scr->width / e->grid_pixels, side = sqrt(e->grid_fill) * p;
    double us = *s + 0.5 * scr->width, ut = *t + 0.5 * scr->height;
    double is = floor(us / p), it = floor(ut / p);
    *s = (is + 0.5) * p - 0.5 * scr->width;
    *t = (it + 0.5) * p - 0.5 * scr->height;
    /* Apertures centred in their pixel (or subpixel third); the weights keep the mean light
     * of a lit pixel at the pattern's level. */
    double ct = coverage(ut - 0.5 * (p - side), foot[1], side, p);
    if (!e->subpixels) {
        ap[0] = ap[1] = ap[2] = ct * coverage(us - 0.5 * (p - side), foot[0], side, p) /
                                e->grid_fill;
        return;
    }
    double p3 = p / 3.0, s3 = side / 3.0;
    for (int c = 0; c < 3; c++)
        ap[c] = 3.0 * ct * coverage(us - c * p3 - 0.5 * (p3 - s3), foot[0], s3, p) /
                e->grid_fill;
}

double eigcal_effects_pitch(const struct eigcal_effects *e, const struct eigcal_screen *scr)
{
    return e != NULL && e->grid ? scr->width / e->grid_pixels : 0.0;
}

double eigcal_effects_stripe_light(const struct eigcal_effects *e, double d)
{
    int l = eigcal_pattern_edge_level(d, EIGCAL_PATTERN_GAMMA);

    if (l == 0 || l == 255)
        return l == 0 ? EIGCAL_RENDER_BLACK : EIGCAL_RENDER_WHITE;
    return EIGCAL_RENDER_BLACK +
           (EIGCAL_RENDER_WHITE - EIGCAL_RENDER_BLACK) * pow(l / 255.0, e->display_gamma);
}

/* The length of [lo, hi] inside [a, a + w]. */
static double overlap(double lo, double hi, double a, double w)
{
    double l = fmax(lo, a), h = fmin(hi, a + w);
    return h > l ? h - l : 0.0;
}

/* The light of the screen pixel whose centre is (s, t). */
static double pixel_light(const struct eigcal_effects *e, const struct eigcal_stripes *st,
                          double s, double t, double p)
{
    double d;
    int white = eigcal_stripes_at(st, s, t, &d);
    return eigcal_effects_stripe_light(e, white ? d / p : -d / p);
}

void eigcal_effects_stripe_sample(const struct eigcal_effects *e, const struct eigcal_screen *scr,
                                  const struct eigcal_stripes *st, double s, double t,
                                  const double foot[2], double ap[3], double lv[3])
{
    double p = eigcal_effects_pitch(e, scr), sc = s, tc = t, d;
    int white = eigcal_stripes_at(st, s, t, &d);

    eigcal_effects_pixel(e, scr, &sc, &tc, foot, ap);
    lv[0] = lv[1] = lv[2] = white ? EIGCAL_RENDER_WHITE : EIGCAL_RENDER_BLACK;
    /* The pixel centres in the footprint lie within (foot_s + foot_t) / 2 + p across the
     * stripes of (s, t), and only those within p / 2 of an edge are partly lit. */
    if (!(p > 0.0) || d > 0.5 * (foot[0] + foot[1]) + 1.5 * p)
        return;
    if (!(foot[0] > 1e-3 * p && foot[1] > 1e-3 * p)) {
        lv[0] = lv[1] = lv[2] = pixel_light(e, st, sc, tc, p);
        return;
    }
    /* Every pixel the footprint meets, weighted by its apertures' overlap with it (the sum
     * of the weights is ap's coverage). */
    double hw = 0.5 * scr->width, hh = 0.5 * scr->height, side = sqrt(e->grid_fill) * p;
    double ls = s + hw - 0.5 * foot[0], hs = s + hw + 0.5 * foot[0];
    double lt = t + hh - 0.5 * foot[1], ht = t + hh + 0.5 * foot[1];
    double num[3] = {0.0, 0.0, 0.0}, den[3] = {0.0, 0.0, 0.0};
    int nc = e->subpixels ? 3 : 1;
    double w = side / nc, cell = p / nc;
    for (long j = (long)floor(lt / p); j <= (long)floor(ht / p); j++) {
        double wt = overlap(lt, ht, j * p + 0.5 * (p - side), side);
        if (wt <= 0.0)
            continue;
        for (long i = (long)floor(ls / p); i <= (long)floor(hs / p); i++) {
            double L = pixel_light(e, st, (i + 0.5) * p - hw, (j + 0.5) * p - hh, p);
            for (int c = 0; c < nc; c++) {
                double ws = wt * overlap(ls, hs, i * p + c * cell + 0.5 * (cell - w), w);
                num[c] += ws * L;
                den[c] += ws;
            }
        }
    }
    for (int c = 0; c < nc; c++)
        if (den[c] > 0.0)
            lv[c] = num[c] / den[c];
    if (nc == 1)
        lv[1] = lv[2] = lv[0];
}

double eigcal_effects_view(const struct eigcal_effects *e, double level, double cos_view)
{
    if (e == NULL || !(e->viewangle > 0.0))
        return level;
    double f = 1.0 - cos_view;
    return (1.0 - 0.5 * e->viewangle * f) * level + 0.04 * e->viewangle * f * EIGCAL_RENDER_WHITE;
}

/* Bilinear sample of img at (x, y), borders clamped. */
static double sample(const float *img, int w, int h, double x, double y)
{
    x = x < 0.0 ? 0.0 : x > w - 1 ? w - 1 : x;
    y = y < 0.0 ? 0.0 : y > h - 1 ? h - 1 : y;
    int x0 = (int)x, y0 = (int)y, x1 = x0 + 1 < w ? x0 + 1 : x0, y1 = y0 + 1 < h ? y0 + 1 : y0;
    double fx = x - x0, fy = y - y0;
    const float *r0 = img + (size_t)y0 * (size_t)w, *r1 = img + (size_t)y1 * (size_t)w;
    return (1 - fy) * ((1 - fx) * (double)r0[x0] + fx * (double)r0[x1]) +
           fy * ((1 - fx) * (double)r1[x0] + fx * (double)r1[x1]);
}

/* Blend img with a copy blurred by extra sigma by the weight (r / r_max)^2: a symmetric
 * point spread that widens towards the rim (the mixture of two Gaussians about the same
 * centre moves no edge). */
static int field_blur(float *img, int w, int h, double u0, double v0, double r_max, double px)
{
    size_t n = (size_t)w * (size_t)h;
    float *b = malloc(sizeof *b * n);
    int rc;

    if (b == NULL)
        return -ENOMEM;
    memcpy(b, img, sizeof *b * n);
    if ((rc = eigcal_render_blur(b, w, h, px)) != 0) {
        free(b);
        return rc;
    }
    for (int y = 0; y < h; y++)
        for (int x = 0; x < w; x++) {
            size_t p = (size_t)y * (size_t)w + (size_t)x;
            double rr = ((x - u0) * (x - u0) + (y - v0) * (y - v0)) / (r_max * r_max);
            rr = rr > 1.0 ? 1.0 : rr;
            img[p] = (float)((1.0 - rr) * (double)img[p] + rr * (double)b[p]);
        }
    free(b);
    return 0;
}

/* Plane c magnified about (u0, v0) by 1 + m: value at x is the plane's at u0 + (x - u0) /
 * (1 + m). */
static int magnify(float *plane, int w, int h, double u0, double v0, double m)
{
    size_t n = (size_t)w * (size_t)h;
    float *src = malloc(sizeof *src * n);

    if (src == NULL)
        return -ENOMEM;
    memcpy(src, plane, sizeof *src * n);
    for (int y = 0; y < h; y++)
        for (int x = 0; x < w; x++)
            plane[(size_t)y * (size_t)w + (size_t)x] =
                (float)sample(src, w, h, u0 + (x - u0) / (1.0 + m), v0 + (y - v0) / (1.0 + m));
    free(src);
    return 0;
}

/* RGGB: the channel of site (x, y). */
static int bayer_channel(int x, int y)
{
    return (y & 1) == 0 ? ((x & 1) == 0 ? 0 : 1) : ((x & 1) == 0 ? 1 : 2);
}

/* Keep each plane only at its own sites and fill the others by the mean of the nearest
 * sites of that channel (the 3x3 bilinear demosaic). */
static int bayer(float *rgb[3], int w, int h)
{
    size_t n = (size_t)w * (size_t)h;
    float *m = malloc(sizeof *m * n);

    if (m == NULL)
        return -ENOMEM;
    for (int y = 0; y < h; y++)
        for (int x = 0; x < w; x++)
            m[(size_t)y * (size_t)w + (size_t)x] =
                rgb[bayer_channel(x, y)][(size_t)y * (size_t)w + (size_t)x];
    for (int c = 0; c < 3; c++)
        for (int y = 0; y < h; y++)
            for (int x = 0; x < w; x++) {
                double acc = 0.0;
                int cnt = 0;
                if (bayer_channel(x, y) == c) {
                    rgb[c][(size_t)y * (size_t)w + (size_t)x] = m[(size_t)y * (size_t)w + (size_t)x];
                    continue;
                }
                /* Green: the 4 edge neighbours; red and blue: the 2 or 4 nearest of theirs. */
                for (int dy = -1; dy <= 1; dy++)
                    for (int dx = -1; dx <= 1; dx++) {
                        int xx = x + dx, yy = y + dy;
                        if ((dx == 0 && dy == 0) || xx < 0 || yy < 0 || xx >= w || yy >= h ||
                            bayer_channel(xx, yy) != c)
                            continue;
                        if (c == 1 && dx != 0 && dy != 0)
                            continue;
                        acc += (double)m[(size_t)yy * (size_t)w + (size_t)xx];
                        cnt++;
                    }
                rgb[c][(size_t)y * (size_t)w + (size_t)x] = cnt > 0 ? (float)(acc / cnt) : 0.0f;
            }
    free(m);
    return 0;
}

int eigcal_effects_linear(const struct eigcal_effects *e, float *out, float *rgb[3], int width,
                          int height, double u0, double v0, double r_max)
{
    int rc;

    if (e == NULL)
        return 0;
    if (e->fieldblur_px > 0.0) {
        if (rgb == NULL || rgb[0] == NULL) {
            if ((rc = field_blur(out, width, height, u0, v0, r_max, e->fieldblur_px)) != 0)
                return rc;
        } else {
            for (int c = 0; c < 3; c++)
                if ((rc = field_blur(rgb[c], width, height, u0, v0, r_max, e->fieldblur_px)) != 0)
                    return rc;
        }
    }
    if (rgb == NULL || rgb[0] == NULL)
        return 0;
    if (e->chroma_px != 0.0 && r_max > 0.0) {
        if ((rc = magnify(rgb[0], width, height, u0, v0, e->chroma_px / r_max)) != 0 ||
            (rc = magnify(rgb[2], width, height, u0, v0, -e->chroma_px / r_max)) != 0)
            return rc;
    }
    if (e->bayer && (rc = bayer(rgb, width, height)) != 0)
        return rc;
    if (e->channel >= 0 && e->channel <= 2) {
        memcpy(out, rgb[e->channel], sizeof *out * (size_t)width * (size_t)height);
        return 0;
    }
    for (size_t p = 0; p < (size_t)width * (size_t)height; p++)
        out[p] = (float)(0.299 * (double)rgb[0][p] + 0.587 * (double)rgb[1][p] +
                         0.114 * (double)rgb[2][p]);
    return 0;
}

/* A well-mixed hash of (seed, frame, salt) to [0, 1). */
static double hash_unit(unsigned long seed, int frame, unsigned salt)
{
    uint64_t z = (uint64_t)seed * 0x9E3779B97F4A7C15ull ^ ((uint64_t)(unsigned)frame << 20) ^
                 ((uint64_t)salt << 52);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    z ^= z >> 31;
    return (double)(z >> 11) / 9007199254740992.0;
}

double eigcal_effects_gain(const struct eigcal_effects *e, unsigned long seed, int frame, int y)
{
    double g = 1.0;

    if (e == NULL)
        return 1.0;
    if (e->exposure > 0.0)
        g *= 1.0 + e->exposure * (2.0 * hash_unit(seed, frame, 1) - 1.0);
    if (e->flicker > 0.0)
        g *= 1.0 + e->flicker * sin(2.0 * EIGCAL_PI *
                                    (y / e->flicker_rows + hash_unit(seed, frame, 2)));
    return g;
}

double eigcal_effects_encode(const struct eigcal_effects *e, double v, double gamma)
{
    double g = v > 0.0 ? (gamma != 1.0 ? pow(v, 1.0 / gamma) : v) : 0.0;

    if (e == NULL || !(e->response > 0.0))
        return g;
    g = g > 1.0 ? 1.0 : g;
    return (1.0 - e->response) * g + e->response * g * g * (3.0 - 2.0 * g);
}

int eigcal_effects_jpeg(const struct eigcal_effects *e, float *img, int width, int height,
                        int bits)
{
    struct jpeg_compress_struct cc;
    struct jpeg_decompress_struct dc;
    struct jpeg_error_mgr jerr;
    unsigned char *buf = NULL, *row;
    unsigned long len = 0;
    double levels = bits == 16 ? 65535.0 : 255.0;

    if (e == NULL || e->jpeg_quality <= 0)
        return 0;
    row = malloc((size_t)width);
    if (row == NULL)
        return -ENOMEM;
    cc.err = jpeg_std_error(&jerr);
    jpeg_create_compress(&cc);
    jpeg_mem_dest(&cc, &buf, &len);
    cc.image_width = (JDIMENSION)width;
    cc.image_height = (JDIMENSION)height;
    cc.input_components = 1;
    cc.in_color_space = JCS_GRAYSCALE;
    jpeg_set_defaults(&cc);
    jpeg_set_quality(&cc, e->jpeg_quality, TRUE);
    jpeg_start_compress(&cc, TRUE);
    for (int y = 0; y < height; y++) {
        for (int x = 0; x < width; x++) {
            double v = (double)img[(size_t)y * (size_t)width + (size_t)x] * 255.0;
            row[x] = (unsigned char)(v < 0.0 ? 0 : v > 255.0 ? 255 : (int)(v + 0.5));
        }
        JSAMPROW rp = row;
        jpeg_write_scanlines(&cc, &rp, 1);
    }
    jpeg_finish_compress(&cc);
    jpeg_destroy_compress(&cc);

    dc.err = jpeg_std_error(&jerr);
    jpeg_create_decompress(&dc);
    jpeg_mem_src(&dc, buf, len);
    if (jpeg_read_header(&dc, TRUE) != JPEG_HEADER_OK) {
        jpeg_destroy_decompress(&dc);
        free(buf);
        free(row);
        return -EIO;
    }
    dc.out_color_space = JCS_GRAYSCALE;
    jpeg_start_decompress(&dc);
    for (int y = 0; y < height && dc.output_scanline < dc.output_height; y++) {
        JSAMPROW rp = row;
        jpeg_read_scanlines(&dc, &rp, 1);
        for (int x = 0; x < width; x++)
            img[(size_t)y * (size_t)width + (size_t)x] =
                (float)(floor(row[x] / 255.0 * levels + 0.5) / levels);
    }
    jpeg_finish_decompress(&dc);
    jpeg_destroy_decompress(&dc);
    free(buf);
    free(row);
    return 0;
}

void eigcal_effects_edge_offsets(const struct eigcal_model *lens, const struct eigcal_screen *scr,
                                 const struct eigcal_effects *e, double angle_deg, double period,
                                 double phase, const double *xy, int n, double *sum,
                                 double *sum2, long *count, long *outside)
{
    double ca = cos(angle_deg * EIGCAL_PI / 180.0), sa = sin(angle_deg * EIGCAL_PI / 180.0);

    for (int i = 0; i < n; i++) {
        double r[3], su, tv, cv, X[3], x0, y0, xp, yp, xm, ym, s0, t0, h = 1e-4;
        if (eigcal_model_ray(lens, xy[2 * i], xy[2 * i + 1], r, NULL) != EIGCAL_OK ||
            !eigcal_effects_hit(e, scr, r, &su, &tv, &cv) || fabs(su) > 0.5 * scr->width ||
            fabs(tv) > 0.5 * scr->height) {
            (*outside)++;
            continue;
        }
        double wv = -sa * su + ca * tv;
        int k = (int)lround((wv - phase) / (0.5 * period));
        double u = ca * su + sa * tv;
        eigcal_render_stripe_edge_st(angle_deg, period, phase, k, u, &s0, &t0);
        eigcal_effects_screen_point(e, scr, s0, t0, X);
        int bad = eigcal_model_project(lens, X, &x0, &y0) != EIGCAL_OK;
        eigcal_render_stripe_edge_st(angle_deg, period, phase, k, u + h, &s0, &t0);
        eigcal_effects_screen_point(e, scr, s0, t0, X);
        bad |= eigcal_model_project(lens, X, &xp, &yp) != EIGCAL_OK;
        eigcal_render_stripe_edge_st(angle_deg, period, phase, k, u - h, &s0, &t0);
        eigcal_effects_screen_point(e, scr, s0, t0, X);
        bad |= eigcal_model_project(lens, X, &xm, &ym) != EIGCAL_OK;
        double tx = xp - xm, ty = yp - ym, tl = hypot(tx, ty);
        if (bad || !(tl > 0.0)) {
            (*outside)++;
            continue;
        }
        double dist = fabs((xy[2 * i] - x0) * ty / tl - (xy[2 * i + 1] - y0) * tx / tl);
        /* Stripe k (between edges k and k + 1) is white when k is even. */
        double side = wv - phase > 0.5 * period * (double)k ? 1.0 : -1.0;
        double off = (k % 2 == 0) ? side * dist : -side * dist;
        *sum += off;
        *sum2 += off * off;
        (*count)++;
    }
}
