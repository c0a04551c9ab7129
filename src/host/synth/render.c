#include "host/synth/render.h"
#include "host/util/errors.h"
#include "host/util/vec3.h"

#include <errno.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#define DEG (EIGCAL_PI / 180.0)
#define CLUTTER_RECTS 28 /* rectangles per cube face */
#define TILE 8           /* pixels per side of a culling tile */

struct eigcal_renderer {
    struct eigcal_model lens;
    int width, height, ss;
    double theta_max, r_max;
    size_t nsamples;     /* width * height * ss * ss, pixel-major */
    float *ray;          /* 3 per sample */
    unsigned char *valid; /* per sample: inside the image circle */
    float *bg;           /* clutter per sample, computed on first use */
    float *bg_mean;      /* clutter per pixel (mean of its samples), with bg */
    unsigned long bg_seed;
    float *vfrac;        /* per pixel: fraction of its samples inside the image circle */
    int ntx, nty;        /* tiles across and down */
    double *tile_dir;    /* 3 per tile: unit mean ray of its valid samples */
    double *tile_rad;    /* per tile: largest angle from tile_dir to a sample ray; < 0 empty */
};

void eigcal_render_options_default(struct eigcal_render_options *o)
{
    memset(o, 0, sizeof *o);
    o->supersample = 4;
    o->blur_sigma = 0.8;
    o->noise_sigma = 2.0;
    o->gamma = 2.2;
    o->vignetting = 0.3;
    o->clutter = 1;
    o->seed = 1;
    o->bits = 8;
    o->phase = 0.0;
    o->background = 0.18;
    o->frame = 0;
    o->max_theta_deg = 0.0;
    o->effects = NULL;
}

/* splitmix64: a tiny, well-mixed generator; the state is the caller's. */
static uint64_t next_u64(uint64_t *s)
{
    uint64_t z = (*s += 0x9E3779B97F4A7C15ull);

    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

/* Uniform in (0, 1]: 53 random bits, never 0 so log() below is finite. */
static double next_unit(uint64_t *s)
{
    return ((double)(next_u64(s) >> 11) + 1.0) / 9007199254740992.0;
}


static int options_ok(const struct eigcal_render_options *o)
{
    return o != NULL && o->supersample >= 1 && o->supersample <= 32 && o->blur_sigma >= 0.0 &&
           o->blur_sigma <= 50.0 && o->noise_sigma >= 0.0 && isfinite(o->noise_sigma) &&
           o->gamma > 0.0 && isfinite(o->gamma) && o->vignetting >= 0.0 &&
           o->vignetting <= 1.0 && (o->bits == 8 || o->bits == 16) && isfinite(o->phase) &&
           o->background >= 0.0 && o->background <= 1.0 && o->max_theta_deg >= 0.0 &&
           o->max_theta_deg <= 360.0;
}

static int screen_ok(const struct eigcal_screen *scr)
{
    int i;

    if (scr == NULL)
        return 0;
    for (i = 0; i < 3; i++)
        if (!isfinite(scr->center[i]) || !isfinite(scr->ex[i]) || !isfinite(scr->ey[i]))
            return 0;
    return scr->width > 0.0 && scr->height > 0.0 && scr->bezel >= 0.0 && isfinite(scr->width) &&
           isfinite(scr->height) && isfinite(scr->bezel) &&
           fabs(eigcal_dot3(scr->ex, scr->ex) - 1.0) < 1e-6 &&
           fabs(eigcal_dot3(scr->ey, scr->ey) - 1.0) < 1e-6 &&
           fabs(eigcal_dot3(scr->ex, scr->ey)) < 1e-6;
}

/* The cone of rays of every TILE x TILE block of pixels, so that a frame shades only the
 * blocks whose cone can meet the screen (most of a wide image misses a 60 degree screen),
 * and the valid fraction of every pixel for the blocks it skips. */
static int make_tiles(struct eigcal_renderer *r)
{
    int ss2 = r->ss * r->ss, tx, ty, x, y, j, nt;
    size_t npix = (size_t)r->width * (size_t)r->height, p;

    r->ntx = (r->width + TILE - 1) / TILE;
    r->nty = (r->height + TILE - 1) / TILE;
    nt = r->ntx * r->nty;
    r->vfrac = malloc(sizeof *r->vfrac * npix);
    r->tile_dir = malloc(sizeof *r->tile_dir * 3 * (size_t)nt);
    r->tile_rad = malloc(sizeof *r->tile_rad * (size_t)nt);
    if (r->vfrac == NULL || r->tile_dir == NULL || r->tile_rad == NULL)
        return -ENOMEM;
    for (p = 0; p < npix; p++) {
        int nv = 0;
        for (j = 0; j < ss2; j++)
            nv += r->valid[p * (size_t)ss2 + (size_t)j];
        r->vfrac[p] = (float)nv / (float)ss2;
    }
    for (ty = 0; ty < r->nty; ty++) {
        for (tx = 0; tx < r->ntx; tx++) {
            int t = ty * r->ntx + tx, any = 0;
            double *dir = &r->tile_dir[3 * t], mind = 1.0;
            dir[0] = dir[1] = dir[2] = 0.0;
            for (y = ty * TILE; y < (ty + 1) * TILE && y < r->height; y++)
                for (x = tx * TILE; x < (tx + 1) * TILE && x < r->width; x++)
                    for (j = 0; j < ss2; j++) {
                        size_t k = ((size_t)y * (size_t)r->width + (size_t)x) * (size_t)ss2 +
                                   (size_t)j;
                        if (!r->valid[k])
                            continue;
                        dir[0] += (double)r->ray[3 * k];
                        dir[1] += (double)r->ray[3 * k + 1];
                        dir[2] += (double)r->ray[3 * k + 2];
                        any = 1;
                    }
            if (!any || eigcal_normalize3(dir) != 0) {
                /* empty, or rays so spread that they cancel: always shade it */
                r->tile_rad[t] = any ? 4.0 : -1.0;
                continue;
            }
            for (y = ty * TILE; y < (ty + 1) * TILE && y < r->height; y++)
                for (x = tx * TILE; x < (tx + 1) * TILE && x < r->width; x++)
                    for (j = 0; j < ss2; j++) {
                        size_t k = ((size_t)y * (size_t)r->width + (size_t)x) * (size_t)ss2 +
                                   (size_t)j;
                        double c;
                        if (!r->valid[k])
                            continue;
                        c = dir[0] * (double)r->ray[3 * k] + dir[1] * (double)r->ray[3 * k + 1] +
                            dir[2] * (double)r->ray[3 * k + 2];
                        if (c < mind)
                            mind = c;
                    }
            r->tile_rad[t] = acos(mind < -1.0 ? -1.0 : mind > 1.0 ? 1.0 : mind);
        }
    }
    return EIGCAL_OK;
}

int eigcal_renderer_create(const struct eigcal_model *lens, int width, int height,
                           const struct eigcal_render_options *o, struct eigcal_renderer **out)
{
    struct eigcal_renderer *r;
    int x, y, i, j, ss;
    size_t k = 0, n;

    if (out == NULL)
        return -EINVAL;
    *out = NULL;
    if (lens == NULL || !options_ok(o) || width < 1 || height < 1 || width > 16384 ||
        height > 16384)
        return -EINVAL;
    if (eigcal_model_check(lens) != EIGCAL_OK)
        return -EINVAL;
    ss = o->supersample;
    n = (size_t)width * (size_t)height * (size_t)ss * (size_t)ss;
    if (n > ((size_t)1 << 31))
        return -EINVAL;
    r = calloc(1, sizeof *r);
    if (r == NULL)
        return -ENOMEM;
    r->lens = *lens;
    r->width = width;
    r->height = height;
    r->ss = ss;
    r->nsamples = n;
    if (eigcal_model_limits(lens, &r->theta_max, &r->r_max) != EIGCAL_OK || !(r->r_max > 0.0)) {
        free(r);
        return -EDOM;
    }
    if (o->max_theta_deg > 0.0 && o->max_theta_deg * DEG < r->theta_max) {
        double rs;
        if (eigcal_model_radius(lens, o->max_theta_deg * DEG, &rs) != EIGCAL_OK || !(rs > 0.0)) {
            free(r);
            return -EDOM;
        }
        r->theta_max = o->max_theta_deg * DEG;
        r->r_max = rs;
    }
    r->ray = malloc(sizeof *r->ray * 3 * n);
    r->valid = malloc(n);
    if (r->ray == NULL || r->valid == NULL) {
        eigcal_renderer_free(r);
        return -ENOMEM;
    }
    for (y = 0; y < height; y++) {
        for (x = 0; x < width; x++) {
            for (j = 0; j < ss; j++) {
                for (i = 0; i < ss; i++, k++) {
                    double px = x - 0.5 + (i + 0.5) / ss, py = y - 0.5 + (j + 0.5) / ss;
                    double dx = px - lens->u0, dy = py - lens->v0, ray[3];
                    r->valid[k] = 0;
                    r->ray[3 * k] = r->ray[3 * k + 1] = r->ray[3 * k + 2] = 0.0f;
                    if (dx * dx + dy * dy > r->r_max * r->r_max)
                        continue;
                    if (eigcal_model_ray(lens, px, py, ray, NULL) != EIGCAL_OK ||
                        !isfinite(ray[0]) || !isfinite(ray[1]) || !isfinite(ray[2]))
                        continue;
                    r->ray[3 * k] = (float)ray[0];
                    r->ray[3 * k + 1] = (float)ray[1];
                    r->ray[3 * k + 2] = (float)ray[2];
                    r->valid[k] = 1;
                }
            }
        }
    }
    if (make_tiles(r) != EIGCAL_OK) {
        eigcal_renderer_free(r);
        return -ENOMEM;
    }
    *out = r;
    return EIGCAL_OK;
}

void eigcal_renderer_free(struct eigcal_renderer *r)
{
    if (r == NULL)
        return;
    free(r->ray);
    free(r->valid);
    free(r->bg);
    free(r->bg_mean);
    free(r->vfrac);
    free(r->tile_dir);
    free(r->tile_rad);
    free(r);
}

/* The cluttered scene: a cube around the camera whose faces carry a gradient and
 * overlapping rectangles of random grey, each with its own gradient. Straight rectangle
 * sides are scene lines that are not on the screen: distractors for the edge extractor. */
struct clutter_rect {
    double u0, u1, v0, v1, level, gu, gv;
};

static void clutter_make(unsigned long seed, struct clutter_rect rects[6][CLUTTER_RECTS + 1])
{
    uint64_t s = 0x6a09e667f3bcc909ull ^ (uint64_t)seed;
    int f, i;

    for (f = 0; f < 6; f++) {
        /* rects[f][0] is the face itself. */
        rects[f][0].u0 = rects[f][0].v0 = -2.0;
        rects[f][0].u1 = rects[f][0].v1 = 2.0;
        rects[f][0].level = 0.10 + 0.25 * next_unit(&s);
        rects[f][0].gu = 0.08 * (next_unit(&s) - 0.5);
        rects[f][0].gv = 0.08 * (next_unit(&s) - 0.5);
        for (i = 1; i <= CLUTTER_RECTS; i++) {
            double cu = 2.0 * next_unit(&s) - 1.0, cv = 2.0 * next_unit(&s) - 1.0;
            double hu = 0.05 + 0.30 * next_unit(&s), hv = 0.05 + 0.30 * next_unit(&s);
            rects[f][i].u0 = cu - hu;
            rects[f][i].u1 = cu + hu;
            rects[f][i].v0 = cv - hv;
            rects[f][i].v1 = cv + hv;
            rects[f][i].level = 0.03 + 0.55 * next_unit(&s);
            rects[f][i].gu = 0.3 * (next_unit(&s) - 0.5);
            rects[f][i].gv = 0.3 * (next_unit(&s) - 0.5);
        }
    }
}

static double clutter_at(struct clutter_rect rects[6][CLUTTER_RECTS + 1], const float d[3])
{
    double ax = fabs((double)d[0]), ay = fabs((double)d[1]), az = fabs((double)d[2]);
    double u, v, m;
    int f, i;

    if (ax >= ay && ax >= az) {
        f = d[0] > 0.0f ? 0 : 1;
        m = ax;
        u = (double)d[1] / m;
        v = (double)d[2] / m;
    } else if (ay >= az) {
        f = d[1] > 0.0f ? 2 : 3;
        m = ay;
        u = (double)d[0] / m;
        v = (double)d[2] / m;
    } else {
        f = d[2] > 0.0f ? 4 : 5;
        m = az;
        u = (double)d[0] / m;
        v = (double)d[1] / m;
    }
    for (i = CLUTTER_RECTS; i > 0; i--) {
        const struct clutter_rect *c = &rects[f][i];
        if (u >= c->u0 && u <= c->u1 && v >= c->v0 && v <= c->v1)
            break;
    }
    {
        const struct clutter_rect *c = &rects[f][i];
        double l = c->level + c->gu * u + c->gv * v;
        return l < 0.0 ? 0.0 : l > 1.0 ? 1.0 : l;
    }
}

static int clutter_cache(struct eigcal_renderer *r, unsigned long seed)
{
    struct clutter_rect rects[6][CLUTTER_RECTS + 1];
    size_t k;
    int j, ss2 = r->ss * r->ss;

    if (r->bg != NULL && r->bg_seed == seed)
        return EIGCAL_OK;
    if (r->bg == NULL) {
        r->bg = malloc(sizeof *r->bg * r->nsamples);
        r->bg_mean = malloc(sizeof *r->bg_mean * (size_t)r->width * (size_t)r->height);
        if (r->bg == NULL || r->bg_mean == NULL) {
            free(r->bg);
            free(r->bg_mean);
            r->bg = r->bg_mean = NULL;
            return -ENOMEM;
        }
    }
    clutter_make(seed, rects);
    for (k = 0; k < r->nsamples; k++)
        r->bg[k] = r->valid[k] ? (float)clutter_at(rects, &r->ray[3 * k]) : 0.0f;
    for (k = 0; k < (size_t)r->width * (size_t)r->height; k++) {
        double acc = 0.0;
        for (j = 0; j < ss2; j++)
            acc += (double)r->bg[k * (size_t)ss2 + (size_t)j];
        r->bg_mean[k] = (float)(acc / ss2);
    }
    r->bg_seed = seed;
    return EIGCAL_OK;
}

int eigcal_render_blur(float *img, int width, int height, double sigma)
{
    int rad = (int)ceil(3.5 * sigma), i, x, y, n = width > height ? width : height;
    double *k, *line, sum = 0.0;

    if (rad < 1)
        return EIGCAL_OK;
    k = malloc(sizeof *k * (size_t)(2 * rad + 1));
    line = malloc(sizeof *line * (size_t)n);
    if (k == NULL || line == NULL) {
        free(k);
        free(line);
        return -ENOMEM;
    }
    for (i = -rad; i <= rad; i++)
        sum += k[i + rad] = exp(-0.5 * i * i / (sigma * sigma));
    for (i = 0; i <= 2 * rad; i++)
        k[i] /= sum;
    for (y = 0; y < height; y++) {
        float *row = img + (size_t)y * (size_t)width;
        for (x = 0; x < width; x++)
            line[x] = (double)row[x];
        for (x = 0; x < width; x++) {
            double acc = 0.0;
            for (i = -rad; i <= rad; i++) {
                int xx = x + i < 0 ? 0 : x + i >= width ? width - 1 : x + i;
                acc += k[i + rad] * line[xx];
            }
            row[x] = (float)acc;
        }
    }
    for (x = 0; x < width; x++) {
        for (y = 0; y < height; y++)
            line[y] = (double)img[(size_t)y * (size_t)width + (size_t)x];
        for (y = 0; y < height; y++) {
            double acc = 0.0;
            for (i = -rad; i <= rad; i++) {
                int yy = y + i < 0 ? 0 : y + i >= height ? height - 1 : y + i;
                acc += k[i + rad] * line[yy];
            }
            img[(size_t)y * (size_t)width + (size_t)x] = (float)acc;
        }
    }
    free(k);
    free(line);
    return EIGCAL_OK;
}

/* The light of an active-area point (s, t) of the pattern. */
static double pattern_level(int pattern, double su, double tv, const struct eigcal_stripes *st)
{
    double d;

    if (pattern == EIGCAL_PATTERN_WHITE)
        return EIGCAL_RENDER_WHITE;
    if (pattern == EIGCAL_PATTERN_BLACK)
        return EIGCAL_RENDER_BLACK;
    /* In range by the check on inv_half in the caller. */
    return eigcal_stripes_at(st, su, tv, &d) ? EIGCAL_RENDER_WHITE : EIGCAL_RENDER_BLACK;
}

/* The screen-coordinate extent (s, t) of one supersample of the pixel whose samples start at
 * k0: from its first sample and its neighbours along x and y (0 when they miss the screen,
 * or with one sample per pixel). */
static void footprint(const struct eigcal_renderer *r, const struct eigcal_effects *fx,
                      const struct eigcal_screen *scr, size_t k0, double foot[2])
{
    double st[3][2], cv;
    size_t ks[3] = {k0, k0 + 1, k0 + (size_t)r->ss};

    foot[0] = foot[1] = 0.0;
    if (r->ss < 2)
        return;
    for (int i = 0; i < 3; i++) {
        const float *df = &r->ray[3 * ks[i]];
        double d[3] = {(double)df[0], (double)df[1], (double)df[2]};
        if (!r->valid[ks[i]] || !eigcal_effects_hit(fx, scr, d, &st[i][0], &st[i][1], &cv))
            return;
    }
    for (int a = 0; a < 2; a++)
        foot[a] = fmax(fabs(st[1][a] - st[0][a]), fabs(st[2][a] - st[0][a]));
}

/* The stages after the optical blur that effects add in linear light, the blur of the
 * colour planes included; frees the planes. */
static int linear_effects(const struct eigcal_renderer *r, const struct eigcal_effects *fx,
                          double blur_sigma, float *out, float *rgb[3])
{
    int rc = 0;

    for (int c = 0; c < 3 && rgb[0] != NULL && rc == 0 && blur_sigma > 0.0; c++)
        rc = eigcal_render_blur(rgb[c], r->width, r->height, blur_sigma);
    /* The rim: the image circle, or the farthest corner when the circle overfills the frame. */
    double rim = 0.0;
    for (int c = 0; c < 4; c++) {
        double d = hypot((c & 1 ? r->width - 1 : 0) - r->lens.u0, (c & 2 ? r->height - 1 : 0) - r->lens.v0);
        rim = d > rim ? d : rim;
    }
    rim = rim < r->r_max ? rim : r->r_max;
    if (rc == 0)
        rc = eigcal_effects_linear(fx, out, rgb[0] != NULL ? rgb : NULL, r->width, r->height,
                                   r->lens.u0, r->lens.v0, rim);
    for (int c = 0; c < 3; c++) {
        free(rgb[c]);
        rgb[c] = NULL;
    }
    return rc;
}

int eigcal_renderer_frame(struct eigcal_renderer *r, const struct eigcal_screen *scr,
                          int pattern, double angle_deg, double period,
                          const struct eigcal_render_options *o, struct eigcal_grayf *out)
{
    double n[3], cn, hw, hh, bw, bh, ca, sa, inv_half, levels, inv_gamma, spare = 0.0;
    double alpha = 0.0, cdir[3] = {0.0, 0.0, 1.0};
    struct eigcal_stripes stg;
    int grid_stripes, have_spare = 0, cull;
    int x, y, tx, ty, ss2, rc, clutter;
    uint64_t rng;
    const struct eigcal_effects *fx = eigcal_effects_any(o != NULL ? o->effects : NULL)
                                          ? o->effects : NULL;
    float *rgb[3] = {NULL, NULL, NULL};

    if (out != NULL) {
        out->width = out->height = 0;
        out->data = NULL;
    }
    if (r == NULL || out == NULL || !screen_ok(scr) || !options_ok(o))
        return -EINVAL;
    if (pattern != EIGCAL_PATTERN_WHITE && pattern != EIGCAL_PATTERN_BLACK &&
        pattern != EIGCAL_PATTERN_STRIPES)
        return -EINVAL;
    if (pattern == EIGCAL_PATTERN_STRIPES && (!(period > 0.0) || !isfinite(period) ||
                                              !isfinite(angle_deg)))
        return -EINVAL;
    clutter = o->clutter != 0;
    if (clutter && (rc = clutter_cache(r, o->seed)) != EIGCAL_OK)
        return rc;
    if (eigcal_grayf_alloc(out, r->width, r->height) != 0)
        return -ENOMEM;
    if (eigcal_effects_colour(fx)) {
        for (int c = 0; c < 3; c++)
            rgb[c] = calloc((size_t)r->width * (size_t)r->height, sizeof *rgb[c]);
        if (rgb[0] == NULL || rgb[1] == NULL || rgb[2] == NULL) {
            (void)linear_effects(r, NULL, 0.0, out->data, rgb);
            eigcal_grayf_free(out);
            return -ENOMEM;
        }
    }

    eigcal_cross3(scr->ex, scr->ey, n);
    cn = eigcal_dot3(scr->center, n);
    hw = 0.5 * scr->width;
    hh = 0.5 * scr->height;
    bw = hw + scr->bezel;
    bh = hh + scr->bezel;
    ca = cos(angle_deg * DEG);
    sa = sin(angle_deg * DEG);
    inv_half = 2.0 / period;
    /* The stripe index of any active-area point must fit a long long (and stay exact). */
    if (pattern == EIGCAL_PATTERN_STRIPES &&
        !((sqrt(hw * hw + hh * hh) + fabs(o->phase)) * inv_half < 1e15)) {
        eigcal_grayf_free(out);
        return -EINVAL;
    }
    ss2 = r->ss * r->ss;
    stg.ca = ca;
    stg.sa = sa;
    stg.phase = o->phase;
    stg.inv_half = inv_half;
    grid_stripes = pattern == EIGCAL_PATTERN_STRIPES && eigcal_effects_pitch(fx, scr) > 0.0;

    /* Only tiles whose cone of rays can meet the screen's bounding sphere (angular radius
     * alpha about its centre direction cdir) are shaded sample by sample; the others see
     * the background alone. */
    {
        double R = sqrt(bw * bw + bh * bh), dist = sqrt(eigcal_dot3(scr->center, scr->center));
        cull = dist > 1.001 * R;
        if (cull) {
            alpha = asin(R / dist) + 1e-4; /* margin for the float rays */
            cdir[0] = scr->center[0] / dist;
            cdir[1] = scr->center[1] / dist;
            cdir[2] = scr->center[2] / dist;
        }
    }

    /* Shade the samples in linear light and average each pixel's. A sample looks along its
     * ray d: it meets the screen plane at k d with k = (c . n) / (d . n), seen only when
     * k > 0, i.e. in front along the ray whatever the sign of d_z (theta > 90 deg works). */
    for (ty = 0; ty < r->nty; ty++) {
        for (tx = 0; tx < r->ntx; tx++) {
            int ti = ty * r->ntx + tx, shade = 1;
            if (r->tile_rad[ti] < 0.0) {
                shade = 0;
            } else if (cull) {
                double c = eigcal_dot3(&r->tile_dir[3 * ti], cdir);
                c = c < -1.0 ? -1.0 : c > 1.0 ? 1.0 : c;
                shade = acos(c) - r->tile_rad[ti] <= alpha;
            }
            for (y = ty * TILE; y < (ty + 1) * TILE && y < r->height; y++) {
                for (x = tx * TILE; x < (tx + 1) * TILE && x < r->width; x++) {
                    size_t p = (size_t)y * (size_t)r->width + (size_t)x, k;
                    double acc = 0.0, foot[2] = {0.0, 0.0};
                    int j;
                    if (!shade) {
                        out->data[p] = clutter ? r->bg_mean[p]
                                               : (float)(o->background * (double)r->vfrac[p]);
                        if (rgb[0] != NULL)
                            rgb[0][p] = rgb[1][p] = rgb[2][p] = out->data[p];
                        continue;
                    }
                    if (fx != NULL && fx->grid)
                        footprint(r, fx, scr, p * (size_t)ss2, foot);
                    for (j = 0, k = p * (size_t)ss2; j < ss2; j++, k++) {
                        const float *df = &r->ray[3 * k];
                        double d[3], dn, t, q[3], su, tv, v;
                        if (!r->valid[k])
                            continue;
                        d[0] = (double)df[0];
                        d[1] = (double)df[1];
                        d[2] = (double)df[2];
                        v = clutter ? (double)r->bg[k] : o->background;
                        if (fx != NULL) {
                            double cv, ap[3] = {1.0, 1.0, 1.0}, lv[3];
                            if (eigcal_effects_hit(fx, scr, d, &su, &tv, &cv)) {
                                int active = fabs(su) <= hw && fabs(tv) <= hh;
                                if (active && grid_stripes) {
                                    eigcal_effects_stripe_sample(fx, scr, &stg, su, tv, foot,
                                                                 ap, lv);
                                } else if (active) {
                                    eigcal_effects_pixel(fx, scr, &su, &tv, foot, ap);
                                    v = pattern_level(pattern, su, tv, &stg);
                                    lv[0] = lv[1] = lv[2] = v;
                                } else {
                                    v = fabs(su) <= bw && fabs(tv) <= bh ? EIGCAL_RENDER_BEZEL
                                                                         : v;
                                    lv[0] = lv[1] = lv[2] = v;
                                }
                                for (int c = 0; c < 3 && active; c++)
                                    lv[c] = eigcal_effects_view(fx, lv[c], cv);
                            } else {
                                lv[0] = lv[1] = lv[2] = v;
                            }
                            if (rgb[0] != NULL)
                                for (int c = 0; c < 3; c++)
                                    rgb[c][p] += (float)(lv[c] * ap[c] / ss2);
                            acc += (lv[0] * ap[0] + lv[1] * ap[1] + lv[2] * ap[2]) / 3.0;
                            continue;
                        }
                        dn = eigcal_dot3(d, n);
                        if (dn != 0.0 && (t = cn / dn) > 0.0) {
                            q[0] = t * d[0] - scr->center[0];
                            q[1] = t * d[1] - scr->center[1];
                            q[2] = t * d[2] - scr->center[2];
                            su = eigcal_dot3(q, scr->ex);
                            tv = eigcal_dot3(q, scr->ey);
                            if (fabs(su) <= hw && fabs(tv) <= hh)
                                v = pattern_level(pattern, su, tv, &stg);
                            else if (fabs(su) <= bw && fabs(tv) <= bh)
                                v = EIGCAL_RENDER_BEZEL;
                        }
                        acc += v;
                    }
                    out->data[p] = (float)(acc / ss2);
                }
            }
        }
    }

    if (o->blur_sigma > 0.0 && (rc = eigcal_render_blur(out->data, r->width, r->height, o->blur_sigma)) != 0) {
        (void)linear_effects(r, NULL, 0.0, out->data, rgb);
        eigcal_grayf_free(out);
        return rc;
    }
    if (fx != NULL && (rc = linear_effects(r, fx, o->blur_sigma, out->data, rgb)) != 0) {
        eigcal_grayf_free(out);
        return rc;
    }

    rng = 0x243F6A8885A308D3ull ^ ((uint64_t)o->seed * 0x9E3779B97F4A7C15ull) ^
          ((uint64_t)(unsigned)o->frame << 32);
    (void)next_u64(&rng);
    levels = o->bits == 16 ? 65535.0 : 255.0;
    inv_gamma = 1.0 / o->gamma;
    for (y = 0; y < r->height; y++) {
        for (x = 0; x < r->width; x++) {
            size_t p = (size_t)y * (size_t)r->width + (size_t)x;
            double dx = x - r->lens.u0, dy = y - r->lens.v0;
            double rr = (dx * dx + dy * dy) / (r->r_max * r->r_max);
            double v = (double)out->data[p];
            if (rr > 1.0)
                rr = 1.0;
            v *= 1.0 - o->vignetting * rr;
            if (fx != NULL)
                v = eigcal_effects_encode(fx, v * eigcal_effects_gain(fx, o->seed, o->frame, y),
                                          o->gamma);
            else if (inv_gamma != 1.0)
                v = v > 0.0 ? pow(v, inv_gamma) : 0.0;
            if (o->noise_sigma > 0.0) {
                /* Marsaglia's polar method: two normals per accepted pair of uniforms,
                 * used in turn, without the sin and cos of Box-Muller. */
                double g;
                if (have_spare) {
                    g = spare;
                    have_spare = 0;
                } else {
                    double u1, u2, q, f;
                    do {
                        u1 = 2.0 * next_unit(&rng) - 1.0;
                        u2 = 2.0 * next_unit(&rng) - 1.0;
                        q = u1 * u1 + u2 * u2;
                    } while (q >= 1.0 || q == 0.0);
                    f = sqrt(-2.0 * log(q) / q);
                    g = u1 * f;
                    spare = u2 * f;
                    have_spare = 1;
                }
                v += o->noise_sigma / 255.0 * g;
            }
            v = v < 0.0 ? 0.0 : v > 1.0 ? 1.0 : v;
            out->data[p] = (float)(floor(v * levels + 0.5) / levels);
        }
    }
    if (fx != NULL && (rc = eigcal_effects_jpeg(fx, out->data, r->width, r->height, o->bits)) != 0) {
        eigcal_grayf_free(out);
        return rc;
    }
    return EIGCAL_OK;
}

int eigcal_render_frame(const struct eigcal_model *lens, int width, int height,
                        const struct eigcal_screen *scr, int pattern, double angle_deg,
                        double period, const struct eigcal_render_options *o,
                        struct eigcal_grayf *out)
{
    struct eigcal_renderer *r;
    int rc;

    if (out != NULL) {
        out->width = out->height = 0;
        out->data = NULL;
    }
    rc = eigcal_renderer_create(lens, width, height, o, &r);
    if (rc != EIGCAL_OK)
        return rc;
    rc = eigcal_renderer_frame(r, scr, pattern, angle_deg, period, o, out);
    eigcal_renderer_free(r);
    return rc;
}

int eigcal_render_visible_theta(const struct eigcal_model *lens, int width, int height,
                                double *theta_deg)
{
    double theta_max, r_max, best = 0.0;
    int c;

    if (lens == NULL || theta_deg == NULL || width < 1 || height < 1)
        return -EINVAL;
    if (eigcal_model_limits(lens, &theta_max, &r_max) != EIGCAL_OK)
        return -EDOM;
    for (c = 0; c < 4; c++) {
        double cx = (c & 1) ? width - 0.5 : -0.5, cy = (c & 2) ? height - 0.5 : -0.5;
        double r = hypot(cx - lens->u0, cy - lens->v0), th;
        if (r >= r_max || eigcal_model_theta(lens, r, &th, NULL) != EIGCAL_OK)
            th = theta_max;
        if (th > best)
            best = th;
    }
    *theta_deg = (best > theta_max ? theta_max : best) / DEG;
    return EIGCAL_OK;
}

int eigcal_render_positions(const struct eigcal_model *lens, int n, double fov_deg,
                            struct eigcal_screen *out)
{
    return eigcal_render_positions_upto(lens, n, fov_deg, 180.0, out);
}

int eigcal_render_positions_upto(const struct eigcal_model *lens, int n, double fov_deg,
                                 double theta_cap_deg, struct eigcal_screen *out)
{
    double theta_max, r_max, tmax, cmin, w;
    int i;

    if (lens == NULL || out == NULL || n < 1 || !(fov_deg > 0.0) || !(fov_deg < 150.0) ||
        !(theta_cap_deg > 0.0))
        return -EINVAL;
    if (eigcal_model_limits(lens, &theta_max, &r_max) != EIGCAL_OK)
        return -EDOM;
    tmax = theta_max > EIGCAL_PI ? EIGCAL_PI : theta_max;
    if (tmax > theta_cap_deg * DEG)
        tmax = theta_cap_deg * DEG;
    tmax -= 5.0 * DEG;
    if (!(tmax > 0.0))
        return -EDOM;
    cmin = cos(tmax);
    w = 2.0 * tan(0.5 * fov_deg * DEG);
    for (i = 0; i < n; i++) {
        /* Equal solid angle per position: cos(theta) evenly spaced from 1 to cos(tmax);
         * azimuths by the golden angle so neighbours never line up. */
        double ct = n > 1 ? 1.0 - (1.0 - cmin) * i / (n - 1) : 1.0;
        double st = sqrt(fmax(0.0, 1.0 - ct * ct));
        double phi = i * 2.39996322972865332;
        double roll = 20.0 * DEG * sin(1.7 * i);
        double u[3];
        struct eigcal_screen *s = &out[i];
        u[0] = st * cos(phi);
        u[1] = st * sin(phi);
        u[2] = ct;
        if (eigcal_screen_frame(u, roll, s->ex, s->ey) != 0)
            return -EDOM;
        memcpy(s->center, u, sizeof u);
        s->width = w;
        s->height = w * 10.0 / 16.0;
        s->bezel = 0.03 * w;
    }
    return n;
}

void eigcal_render_screen_point(const struct eigcal_screen *scr, double s, double t,
                                double X[3])
{
    int i;

    for (i = 0; i < 3; i++)
        X[i] = scr->center[i] + s * scr->ex[i] + t * scr->ey[i];
}

int eigcal_render_project_screen_point(const struct eigcal_model *lens,
                                       const struct eigcal_screen *scr, double s, double t,
                                       double *x, double *y)
{
    double X[3];

    if (lens == NULL || scr == NULL || x == NULL || y == NULL)
        return -EINVAL;
    eigcal_render_screen_point(scr, s, t, X);
    return eigcal_host_errno(eigcal_model_project(lens, X, x, y));
}

void eigcal_render_stripe_edge_st(double angle_deg, double period, double phase, int k,
                                  double u, double *s, double *t)
{
    double ca = cos(angle_deg * DEG), sa = sin(angle_deg * DEG);
    double w = phase + k * 0.5 * period;

    /* across-stripe unit (-sin A, cos A) times w, plus along-stripe (cos A, sin A) times u */
    *s = -sa * w + ca * u;
    *t = ca * w + sa * u;
}

/* The image of edge point u: returns its coordinate on axis (0 = x, 1 = y) minus c0, and
 * the other coordinate in *other; NAN when it does not project. */
static double edge_off(const struct eigcal_model *lens, const struct eigcal_screen *scr,
                       double angle_deg, double period, double phase, int k, double u, int axis,
                       double c0, double *other)
{
    double s, t, x, y;

    eigcal_render_stripe_edge_st(angle_deg, period, phase, k, u, &s, &t);
    if (eigcal_render_project_screen_point(lens, scr, s, t, &x, &y) != EIGCAL_OK)
        return NAN;
    *other = axis == 0 ? y : x;
    return (axis == 0 ? x : y) - c0;
}

/* Where the image of edge k crosses the image line {axis coordinate = c0}: the other
 * coordinate of the crossing nearest hint, by a scan of the edge's active part and
 * bisection. */
static int edge_crossing(const struct eigcal_model *lens, const struct eigcal_screen *scr,
                         double angle_deg, double period, double phase, int k, int axis,
                         double c0, double hint, double *out)
{
    enum { STEPS = 2000 };
    double ca = cos(angle_deg * DEG), sa = sin(angle_deg * DEG);
    double w = phase + k * 0.5 * period, hw, hh, ulo = -INFINITY, uhi = INFINITY;
    double best = INFINITY, bestv = 0.0, prev = NAN, uprev = 0.0, ov = 0.0;
    int i, found = 0;

    if (lens == NULL || scr == NULL || out == NULL || !(period > 0.0) || !isfinite(c0))
        return -EINVAL;
    hw = 0.5 * scr->width;
    hh = 0.5 * scr->height;
    /* The u range where (s, t) = w (-sa, ca) + u (ca, sa) stays in the active area. */
    if (fabs(ca) > 1e-12) {
        double a = (-hw + sa * w) / ca, b = (hw + sa * w) / ca;
        ulo = fmax(ulo, fmin(a, b));
        uhi = fmin(uhi, fmax(a, b));
    } else if (fabs(-sa * w) > hw) {
        return -EDOM;
    }
    if (fabs(sa) > 1e-12) {
        double a = (-hh - ca * w) / sa, b = (hh - ca * w) / sa;
        ulo = fmax(ulo, fmin(a, b));
        uhi = fmin(uhi, fmax(a, b));
    } else if (fabs(ca * w) > hh) {
        return -EDOM;
    }
    if (!(uhi > ulo))
        return -EDOM;
    for (i = 0; i <= STEPS; i++) {
        double u = ulo + (uhi - ulo) * i / STEPS;
        double f = edge_off(lens, scr, angle_deg, period, phase, k, u, axis, c0, &ov);
        if (f == 0.0 || (isfinite(prev) && isfinite(f) && (prev < 0.0) != (f < 0.0))) {
            double a = uprev, b = u, fa = prev;
            int it;
            if (f != 0.0) {
                for (it = 0; it < 100 && b - a > 1e-15 * (1.0 + fabs(a)); it++) {
                    double m = 0.5 * (a + b);
                    double fm = edge_off(lens, scr, angle_deg, period, phase, k, m, axis, c0, &ov);
                    if (!isfinite(fm))
                        break;
                    if ((fm < 0.0) == (fa < 0.0)) {
                        a = m;
                        fa = fm;
                    } else {
                        b = m;
                    }
                }
                (void)edge_off(lens, scr, angle_deg, period, phase, k, 0.5 * (a + b), axis, c0,
                               &ov);
            }
            if (fabs(ov - hint) < best) {
                best = fabs(ov - hint);
                bestv = ov;
                found = 1;
            }
        }
        prev = f;
        uprev = u;
    }
    if (!found)
        return -EDOM;
    *out = bestv;
    return EIGCAL_OK;
}

int eigcal_render_stripe_edge_at_row(const struct eigcal_model *lens,
                                     const struct eigcal_screen *scr, double angle_deg,
                                     double period, double phase, int k, double y,
                                     double x_hint, double *x)
{
    return edge_crossing(lens, scr, angle_deg, period, phase, k, 1, y, x_hint, x);
}

int eigcal_render_stripe_edge_at_col(const struct eigcal_model *lens,
                                     const struct eigcal_screen *scr, double angle_deg,
                                     double period, double phase, int k, double x,
                                     double y_hint, double *y)
{
    return edge_crossing(lens, scr, angle_deg, period, phase, k, 0, x, y_hint, y);
}
