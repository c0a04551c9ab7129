/* Tests of host/edges (contours, chains, morphology) and host/extract (session -> lines). */
#include <dirent.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <setjmp.h>
#include <cmocka.h>

#include "testutil.h"
#include "tmpdir.h"

#include "eigcal/model.h"
#include "host/extract/edges.h"
#include "host/extract/extract.h"
#include "host/io/lines_io.h"
#include "host/io/png_io.h"
#include "host/synth/render.h"
#include "host/io/session.h"

#define W 640
#define H 480
#define PERIOD 0.1

/* ---- helpers ---------------------------------------------------------------------------- */

/* The lens eigcal-synth uses by default for 640x480 (stereographic, 216 degrees). */
static void fisheye(struct eigcal_model *m)
{
    assert_int_equal(tu_stereo2(m, 150.0, 321.3, 238.2, 150.0, -0.01, 0.002), EIGCAL_OK);
}

static double dot3(const double *a, const double *b)
{
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

struct offsets {
    double mean, mabs, rms;
    long n, outside;
};

/* Signed distances (positive towards the white side) of image points to the true image of
 * the nearest stripe edge: each point is cast back onto the screen (eigcal_model_ray), the
 * edge k nearest to it is found there, and the distance is taken to the tangent of that
 * edge's exact projection (eigcal_render_project_screen_point) at the foot of the point.
 * Points whose ray misses the active screen area are counted in outside. */
static void measure(const struct eigcal_model *lens, const struct eigcal_screen *sc, double angle,
                    double period, const double *xy, int n, struct offsets *acc)
{
    double nrm[3] = {sc->ex[1] * sc->ey[2] - sc->ex[2] * sc->ey[1],
                     sc->ex[2] * sc->ey[0] - sc->ex[0] * sc->ey[2],
                     sc->ex[0] * sc->ey[1] - sc->ex[1] * sc->ey[0]};
    double ca = cos(angle * EIGCAL_PI / 180.0), sa = sin(angle * EIGCAL_PI / 180.0);
    for (int i = 0; i < n; i++) {
        double x = xy[2 * i], y = xy[2 * i + 1], r[3];
        if (eigcal_model_ray(lens, x, y, r, NULL) != EIGCAL_OK) {
            acc->outside++;
            continue;
        }
        double dn = dot3(r, nrm), t = dn != 0.0 ? dot3(sc->center, nrm) / dn : -1.0;
        double q[3] = {t * r[0] - sc->center[0], t * r[1] - sc->center[1], t * r[2] - sc->center[2]};
        double su = dot3(q, sc->ex), tv = dot3(q, sc->ey);
        if (t <= 0.0 || fabs(su) > 0.5 * sc->width || fabs(tv) > 0.5 * sc->height) {
            acc->outside++;
            continue;
        }
        double wv = -sa * su + ca * tv;
        int k = (int)lround(wv / (0.5 * period));
        double u = ca * su + sa * tv, s0, t0, x0, y0, xp, yp, xm, ym, hstep = 1e-4;
        eigcal_render_stripe_edge_st(angle, period, 0.0, k, u, &s0, &t0);
        assert_int_equal(eigcal_render_project_screen_point(lens, sc, s0, t0, &x0, &y0), EIGCAL_OK);
        eigcal_render_stripe_edge_st(angle, period, 0.0, k, u + hstep, &s0, &t0);
        assert_int_equal(eigcal_render_project_screen_point(lens, sc, s0, t0, &xp, &yp), EIGCAL_OK);
        eigcal_render_stripe_edge_st(angle, period, 0.0, k, u - hstep, &s0, &t0);
        assert_int_equal(eigcal_render_project_screen_point(lens, sc, s0, t0, &xm, &ym), EIGCAL_OK);
        double tx = xp - xm, ty = yp - ym, tl = hypot(tx, ty);
        double dist = fabs((x - x0) * ty / tl - (y - y0) * tx / tl);
        /* Stripe k (between edges k and k+1) is white when k is even. */
        double side = wv > 0.5 * period * (double)k ? 1.0 : -1.0;
        double off = (k % 2 == 0) ? side * dist : -side * dist;
        acc->mean += off;
        acc->mabs += fabs(off);
        acc->rms += off * off;
        acc->n++;
    }
}

static void offsets_finish(struct offsets *a)
{
    if (a->n > 0) {
        a->mean /= (double)a->n;
        a->mabs /= (double)a->n;
        a->rms = sqrt(a->rms / (double)a->n);
    }
}

/* Frames of one position rendered in memory: white, black and stripes at angles. */
struct position_frames {
    struct eigcal_grayf white, black, stripes[4];
    const struct eigcal_grayf *sp[4];
    int nangles;
    double angles[4];
    double period; /* stripe period, screen units */
};

/* The frames of screen sc at stripe period `period` (screen units). */
static void render_position_period(struct eigcal_renderer *r, const struct eigcal_screen *sc,
                                   const struct eigcal_render_options *base, double period,
                                   struct position_frames *pf)
{
    struct eigcal_render_options o = *base;
    static const double angles[4] = {0.0, 45.0, 90.0, 135.0};
    pf->nangles = 4;
    pf->period = period;
    o.frame = 1;
    assert_int_equal(eigcal_renderer_frame(r, sc, EIGCAL_PATTERN_WHITE, 0.0, PERIOD, &o, &pf->white),
                     EIGCAL_OK);
    o.frame = 2;
    assert_int_equal(eigcal_renderer_frame(r, sc, EIGCAL_PATTERN_BLACK, 0.0, PERIOD, &o, &pf->black),
                     EIGCAL_OK);
    for (int k = 0; k < 4; k++) {
        o.frame = 3 + k;
        pf->angles[k] = angles[k];
        assert_int_equal(eigcal_renderer_frame(r, sc, EIGCAL_PATTERN_STRIPES, angles[k], period, &o,
                                               &pf->stripes[k]),
                         EIGCAL_OK);
        pf->sp[k] = &pf->stripes[k];
    }
}

static void render_position(struct eigcal_renderer *r, const struct eigcal_screen *sc,
                            const struct eigcal_render_options *base, struct position_frames *pf)
{
    render_position_period(r, sc, base, PERIOD, pf);
}

static void free_position(struct position_frames *pf)
{
    eigcal_grayf_free(&pf->white);
    eigcal_grayf_free(&pf->black);
    for (int k = 0; k < 4; k++)
        eigcal_grayf_free(&pf->stripes[k]);
}

/* Extract every stripe frame of pf (with or without its references) and measure. */
static void extract_and_measure(const struct eigcal_model *lens, const struct eigcal_screen *sc,
                                struct position_frames *pf, int use_refs, double gamma,
                                struct offsets *acc, double *gamma_used)
{
    struct eigcal_extract_options o;
    struct eigcal_extract_refs *refs = malloc(sizeof *refs);
    char err[512];
    assert_non_null(refs);
    eigcal_extract_options_default(&o);
    o.gamma = gamma;
    assert_int_equal(eigcal_extract_refs_build(refs, use_refs ? &pf->white : NULL,
                                               use_refs ? &pf->black : NULL, pf->sp, pf->nangles,
                                               &o, err, sizeof err),
                     0);
    if (gamma_used != NULL)
        *gamma_used = refs->gamma;
    for (int k = 0; k < pf->nangles; k++) {
        struct eigcal_chains ch;
        eigcal_chains_init(&ch);
        assert_int_equal(eigcal_extract_frame(refs, &pf->stripes[k], &o, &ch, NULL, NULL, err,
                                              sizeof err),
                         0);
        measure(lens, sc, pf->angles[k], pf->period, ch.xy, ch.npoints, acc);
        eigcal_chains_free(&ch);
    }
    eigcal_extract_refs_free(refs);
    free(refs);
}

/* Render the four stripe frames (and references) of screen sc, extract them with or
 * without the references (use_refs) and measure them against the true curves: offsets in
 * *acc (finished), the gamma used in *g. */
static void accuracy_at(const struct eigcal_model *lens, const struct eigcal_screen *sc,
                        struct eigcal_renderer *r, const struct eigcal_render_options *o,
                        int use_refs, struct offsets *acc, double *g)
{
    struct position_frames pf;
    render_position(r, sc, o, &pf);
    memset(acc, 0, sizeof *acc);
    extract_and_measure(lens, sc, &pf, use_refs, 0.0, acc, g);
    offsets_finish(acc);
    free_position(&pf);
}

/* Write a session folder: positions pos[0..npos) of scr, white/black when refs, stripes at
 * 0/45/90/135, 8 or 16 bits. */
static void write_session(const char *dir, const struct eigcal_model *lens,
                          const struct eigcal_screen *scr, const int *pos, int npos, int refs,
                          int bits)
{
    struct eigcal_render_options o;
    struct eigcal_renderer *r = NULL;
    struct eigcal_session s;
    char err[4200], file[64], path[4200];
    eigcal_render_options_default(&o);
    o.bits = bits;
    assert_int_equal(eigcal_renderer_create(lens, W, H, &o, &r), EIGCAL_OK);
    eigcal_session_init(&s, W, H);
    for (int i = 0; i < npos; i++) {
        struct position_frames pf;
        render_position(r, &scr[pos[i]], &o, &pf);
        for (int k = -2; k < 4; k++) {
            const struct eigcal_grayf *img;
            int pattern;
            double ang = 0.0;
            if (k == -2 || k == -1) {
                if (!refs)
                    continue;
                pattern = k == -2 ? EIGCAL_PATTERN_WHITE : EIGCAL_PATTERN_BLACK;
                img = k == -2 ? &pf.white : &pf.black;
                snprintf(file, sizeof file, "p%03d_%s.png", pos[i], k == -2 ? "white" : "black");
            } else {
                pattern = EIGCAL_PATTERN_STRIPES;
                img = &pf.stripes[k];
                ang = pf.angles[k];
                snprintf(file, sizeof file, "p%03d_a%03d.png", pos[i], (int)ang);
            }
            snprintf(path, sizeof path, "%s/%s", dir, file);
            if (bits == 16)
                assert_int_equal(eigcal_png_write_gray16(path, img, err, sizeof err), 0);
            else
                assert_int_equal(eigcal_png_write_gray8(path, img, err, sizeof err), 0);
            assert_int_equal(eigcal_session_add(&s, pos[i], pattern, ang, file), 0);
        }
        free_position(&pf);
    }
    assert_int_equal(eigcal_session_write(dir, &s, err, sizeof err), 0);
    eigcal_session_free(&s);
    eigcal_renderer_free(r);
}

/* A fresh session folder (its name in dir) of the synth lens (in *lens) at positions
 * pos[0..npos) of its ten screens (scr), with references, 8 or 16 bits. */
static void make_session(char *dir, size_t n, struct eigcal_model *lens,
                         struct eigcal_screen scr[10], const int *pos, int npos, int bits)
{
    fisheye(lens);
    assert_int_equal(eigcal_render_positions(lens, 10, 60.0, scr), 10);
    tu_make_tmpdir(dir, n, "test-extract");
    write_session(dir, lens, scr, pos, npos, 1, bits);
}

/* ---- edges on hand-made images ---------------------------------------------------------- */

/* A w x h float image, uninitialised (free it). */
static float *new_image(int w, int h)
{
    float *img = malloc((size_t)w * (size_t)h * sizeof *img);
    assert_non_null(img);
    return img;
}

/* A w x h image of the values f(x, y, par) at the pixel centres' integer coordinates. */
static float *image_of(int w, int h, float (*f)(int x, int y, const double *par), const double *par)
{
    float *img = new_image(w, h);
    for (int y = 0; y < h; y++)
        for (int x = 0; x < w; x++)
            img[y * w + x] = f(x, y, par);
    return img;
}

/* A bright disc of radius par[2] about (par[0], par[1]). */
static float disc(int x, int y, const double *par)
{
    return hypot(x - par[0], y - par[1]) < par[2] ? 1.0f : 0.0f;
}

/* A straight edge x nx + y ny = c (par = nx, ny, c) blurred by a Gaussian of sigma par[3]. */
static float blurred_edge(int x, int y, const double *par)
{
    return (float)(0.5 * erfc(-(x * par[0] + y * par[1] - par[2]) / (par[3] * sqrt(2.0))));
}

/* The bright square x > par[0], y > par[0]. */
static float square(int x, int y, const double *par)
{
    return (x > par[0] && y > par[0]) ? 1.0f : 0.0f;
}

/* eigcal_edges_find on img (mask may be NULL) with the default options (left in *o), the
 * statistics zeroed first; ch is initialised here and freed by the caller. */
/* One run of the edge finder: its default options, its statistics and its chains. */
struct edge_run {
    struct eigcal_edge_options o;
    struct eigcal_edge_stats st;
    struct eigcal_chains ch;
};

static void find_edges(const float *img, int w, int h, const unsigned char *mask,
                       struct edge_run *e)
{
    eigcal_edge_options_default(&e->o);
    memset(&e->st, 0, sizeof e->st);
    eigcal_chains_init(&e->ch);
    assert_int_equal(eigcal_edges_find(img, w, h, mask, &e->o, &e->ch, &e->st), 0);
}

/* A disc: its contour is closed and dropped (no straight line images as a loop). */
static void test_edges_closed_contour_dropped(void **state)
{
    static const double par[3] = {60.3, 49.6, 30.0};
    (void)state;
    int w = 120, h = 100;
    float *img = image_of(w, h, disc, par);
    struct edge_run e;
    find_edges(img, w, h, NULL, &e);
    assert_int_equal(e.st.closed, 1);
    assert_int_equal(e.ch.nchains, 0);
    assert_true(e.st.points > 100);
    eigcal_chains_free(&e.ch);
    free(img);
}

/* A straight blurred edge: one chain, evenly resampled at the spacing, on the true line. */
static void test_edges_straight_resampled_evenly(void **state)
{
    (void)state;
    int w = 200, h = 150;
    double nx = cos(0.3), ny = sin(0.3), c = 80.37;
    const double par[4] = {nx, ny, c, 1.2};
    float *img = image_of(w, h, blurred_edge, par);
    struct edge_run e;
    find_edges(img, w, h, NULL, &e);
    assert_int_equal(e.ch.nchains, 1);
    assert_int_equal(e.st.kept, 1);
    double worst = 0.0;
    for (int i = e.ch.start[0]; i < e.ch.start[1]; i++) {
        double d = fabs(e.ch.xy[2 * i] * nx + e.ch.xy[2 * i + 1] * ny - c);
        worst = d > worst ? d : worst;
        if (i > e.ch.start[0]) {
            double sp = hypot(e.ch.xy[2 * i] - e.ch.xy[2 * i - 2], e.ch.xy[2 * i + 1] - e.ch.xy[2 * i - 1]);
            assert_true(fabs(sp - e.o.spacing) < 0.1 * e.o.spacing);
        }
    }
    printf("    straight edge: %d points, worst offset %.4f px\n", e.ch.npoints, worst);
    assert_true(worst < 0.03);
    eigcal_chains_free(&e.ch);
    free(img);
}

/* An L-shaped edge (the corner of a bright square): split at the corner into two chains. */
static void test_edges_corner_split(void **state)
{
    static const double par[1] = {60.0};
    (void)state;
    int w = 160, h = 160;
    float *img = image_of(w, h, square, par);
    assert_int_equal(eigcal_edges_gauss(img, w, h, 0.8), 0);
    struct edge_run e;
    find_edges(img, w, h, NULL, &e);
    assert_int_equal(e.st.corner_splits, 1);
    assert_int_equal(e.ch.nchains, 2);
    /* Neither piece reaches round the corner. */
    for (int k = 0; k < 2; k++) {
        double x0 = e.ch.xy[2 * e.ch.start[k]], y0 = e.ch.xy[2 * e.ch.start[k] + 1];
        double x1 = e.ch.xy[2 * (e.ch.start[k + 1] - 1)], y1 = e.ch.xy[2 * (e.ch.start[k + 1] - 1) + 1];
        assert_true(fabs(x1 - x0) < 1.0 || fabs(y1 - y0) < 1.0);
    }
    eigcal_chains_free(&e.ch);
    free(img);
}

/* A mask cuts a chain where it ends: no point outside it, short pieces dropped. */
static void test_edges_mask_cuts_chains(void **state)
{
    (void)state;
    int w = 200, h = 120;
    float *img = new_image(w, h);
    unsigned char *mask = malloc((size_t)w * (size_t)h);
    assert_non_null(mask);
    for (int y = 0; y < h; y++)
        for (int x = 0; x < w; x++) {
            img[y * w + x] = (float)(0.5 * erfc(-(y - 60.25) / (1.0 * sqrt(2.0))));
            mask[y * w + x] = (unsigned char)(x < 90 || x > 110); /* a gap in the middle */
            if (x > 185)
                mask[y * w + x] = 0; /* leaves a 14 px stub at the right */
        }
    struct edge_run e;
    find_edges(img, w, h, mask, &e);
    assert_int_equal(e.ch.nchains, 2);
    for (int i = 0; i < e.ch.npoints; i++) {
        int x = (int)floor(e.ch.xy[2 * i]);
        assert_true(x < 90 || (x >= 110 && x < 186));
    }
    eigcal_chains_free(&e.ch);
    free(img);
    free(mask);
}

/* Box maximum / minimum and erosion against brute force. */
static void test_edges_morphology_matches_brute_force(void **state)
{
    (void)state;
    int w = 37, h = 23, r = 4;
    size_t n = (size_t)w * (size_t)h;
    float *in = malloc(n * sizeof *in), *mx = malloc(n * sizeof *mx), *mn = malloc(n * sizeof *mn);
    unsigned char *m = malloc(n), *m0 = malloc(n);
    assert_non_null(in);
    assert_non_null(mx);
    assert_non_null(mn);
    assert_non_null(m);
    assert_non_null(m0);
    unsigned long long s = 12345;
    for (size_t i = 0; i < n; i++) {
        s = s * 6364136223846793005ull + 1442695040888963407ull;
        in[i] = (float)(s >> 40) / (float)(1 << 24);
        m0[i] = m[i] = (unsigned char)((s >> 20) % 10 != 0);
    }
    assert_int_equal(eigcal_edges_maxmin(in, w, h, r, mx, mn), 0);
    assert_int_equal(eigcal_edges_erode(m, w, h, 2), 0);
    /* Also a mask whose top and bottom rows are empty (eroded as a band of rows). */
    unsigned char *b = malloc(n), *b0 = malloc(n);
    assert_non_null(b);
    assert_non_null(b0);
    for (size_t i = 0; i < n; i++)
        b0[i] = b[i] = (unsigned char)(i >= (size_t)(4 * w) && i < (size_t)(17 * w) && m0[i]);
    b0[(size_t)(16 * w)] = b[(size_t)(16 * w)] = 0;
    assert_int_equal(eigcal_edges_erode(b, w, h, 1), 0);
    for (int y = 0; y < h; y++)
        for (int x = 0; x < w; x++) {
            int all = 1;
            for (int dy = -1; dy <= 1; dy++)
                for (int dx = -1; dx <= 1; dx++) {
                    int xx = x + dx, yy = y + dy;
                    if (xx < 0 || yy < 0 || xx >= w || yy >= h || !b0[yy * w + xx])
                        all = 0;
                }
            assert_int_equal(b[y * w + x] != 0, all);
        }
    free(b);
    free(b0);
    for (int y = 0; y < h; y++)
        for (int x = 0; x < w; x++) {
            float bmx = -1.0f, bmn = 2.0f;
            int all = 1;
            for (int dy = -r; dy <= r; dy++)
                for (int dx = -r; dx <= r; dx++) {
                    int xx = x + dx, yy = y + dy;
                    if (xx < 0 || yy < 0 || xx >= w || yy >= h)
                        continue;
                    bmx = fmaxf(bmx, in[yy * w + xx]);
                    bmn = fminf(bmn, in[yy * w + xx]);
                }
            for (int dy = -2; dy <= 2; dy++)
                for (int dx = -2; dx <= 2; dx++) {
                    int xx = x + dx, yy = y + dy;
                    if (xx < 0 || yy < 0 || xx >= w || yy >= h || !m0[yy * w + xx])
                        all = 0;
                }
            assert_true(mx[y * w + x] == bmx);
            assert_true(mn[y * w + x] == bmn);
            assert_int_equal(m[y * w + x] != 0, all);
        }
    free(in);
    free(mx);
    free(mn);
    free(m);
    free(m0);
}

/* Only components of at least the given fraction of the largest survive. */
static void test_edges_keep_large_components(void **state)
{
    (void)state;
    int w = 50, h = 40;
    unsigned char *m = calloc((size_t)w * (size_t)h, 1);
    assert_non_null(m);
    for (int y = 5; y < 30; y++)
        for (int x = 5; x < 30; x++)
            m[y * w + x] = 1; /* 625 px */
    for (int y = 2; y < 6; y++)
        for (int x = 40; x < 44; x++)
            m[y * w + x] = 1; /* 16 px */
    assert_int_equal(eigcal_edges_keep_large(m, w, h, 0.2), 625);
    assert_int_equal(m[3 * w + 41], 0);
    assert_int_equal(m[10 * w + 10], 1);
    free(m);
}

/* Random masks: the components kept are those a pixel flood fill finds large enough. */
static void test_edges_keep_large_matches_flood_fill(void **state)
{
    (void)state;
    int w = 61, h = 47;
    size_t n = (size_t)w * (size_t)h;
    unsigned char *m = malloc(n), *m0 = malloc(n);
    int *label = malloc(n * sizeof *label), *stack = malloc(n * sizeof *stack);
    long *area = malloc((n + 1) * sizeof *area);
    assert_non_null(m);
    assert_non_null(m0);
    assert_non_null(label);
    assert_non_null(stack);
    assert_non_null(area);
    unsigned long long s = 777;
    for (int trial = 0; trial < 20; trial++) {
        int density = 3 + trial % 5; /* inside with probability density / 10 */
        for (size_t i = 0; i < n; i++) {
            s = s * 6364136223846793005ull + 1442695040888963407ull;
            m0[i] = m[i] = (unsigned char)((s >> 33) % 10 < (unsigned)density);
            label[i] = 0;
        }
        int nlab = 0;
        long best = 0, kept = 0;
        for (size_t i = 0; i < n; i++) {
            if (!m0[i] || label[i])
                continue;
            int sp = 0;
            area[++nlab] = 0;
            label[i] = nlab;
            stack[sp++] = (int)i;
            while (sp > 0) {
                int p = stack[--sp], x = p % w, y = p / w;
                area[nlab]++;
                int nb[4] = {x > 0 ? p - 1 : -1, x < w - 1 ? p + 1 : -1, y > 0 ? p - w : -1,
                             y < h - 1 ? p + w : -1};
                for (int k = 0; k < 4; k++)
                    if (nb[k] >= 0 && m0[nb[k]] && !label[nb[k]]) {
                        label[nb[k]] = nlab;
                        stack[sp++] = nb[k];
                    }
            }
            best = area[nlab] > best ? area[nlab] : best;
        }
        double frac = trial < 10 ? 0.2 : 1.0;
        for (size_t i = 0; i < n; i++)
            kept += m0[i] && (double)area[label[i]] >= frac * (double)best;
        assert_int_equal(eigcal_edges_keep_large(m, w, h, frac), kept);
        for (size_t i = 0; i < n; i++)
            assert_int_equal(m[i] != 0, m0[i] && (double)area[label[i]] >= frac * (double)best);
    }
    free(m);
    free(m0);
    free(label);
    free(stack);
    free(area);
}

/* ---- rendered frames -------------------------------------------------------------------- */

/* The offsets of one frame's contour printed as what, and the bounds every accuracy case
 * holds: more than min_n points, none off the screen, mean |offset| <= 0.05 px, RMS <= 0.15 px. */
static void check_offsets(const char *what, const struct offsets *acc, double g, long min_n)
{
    printf("    %s: %ld points, mean %+.4f px, mean |offset| %.4f px, RMS %.4f px (gamma %.3f)\n",
           what, acc->n, acc->mean, acc->mabs, acc->rms, g);
    assert_true(acc->n > min_n);
    assert_int_equal(acc->outside, 0);
    assert_true(acc->mabs <= 0.05);
    assert_true(acc->rms <= 0.15);
}

/* The fisheye, its 10 screen positions and a renderer with the default options in o
 * (supersample > 0 replaces theirs). */
static struct eigcal_renderer *fisheye_scene(struct eigcal_model *lens,
                                             struct eigcal_screen scr[10],
                                             struct eigcal_render_options *o, int supersample)
{
    struct eigcal_renderer *r = NULL;
    fisheye(lens);
    assert_int_equal(eigcal_render_positions(lens, 10, 60.0, scr), 10);
    eigcal_render_options_default(o);
    if (supersample > 0)
        o->supersample = supersample;
    assert_int_equal(eigcal_renderer_create(lens, W, H, o, &r), EIGCAL_OK);
    return r;
}

/* Accuracy on straight edges (a perspective lens): the contour lies on the true line. */
static void test_extract_accuracy_straight_edges(void **state)
{
    (void)state;
    struct eigcal_model lens;
    assert_int_equal(eigcal_model_init(&lens, EIGCAL_PROJ_PERSPECTIVE, 150.0, 320.0, 240.0, 300.0),
                     EIGCAL_OK);
    struct eigcal_screen sc = {{0.0, 0.0, 1.0}, {cos(0.1), sin(0.1), 0.0}, {-sin(0.1), cos(0.1), 0.0},
                               1.4, 0.9, 0.05};
    struct eigcal_render_options o;
    struct eigcal_renderer *r = NULL;
    struct offsets acc;
    double g;
    eigcal_render_options_default(&o); /* blur 0.8 px, noise 2 levels, gamma 2.2 */
    assert_int_equal(eigcal_renderer_create(&lens, W, H, &o, &r), EIGCAL_OK);
    accuracy_at(&lens, &sc, r, &o, 1, &acc, &g);
    check_offsets("straight edges", &acc, g, 3000);
    assert_true(fabs(acc.mean) <= 0.05);
    eigcal_renderer_free(r);
}

/* Accuracy on a fisheye at three positions, 2 grey levels of noise, 0.8 px blur, gamma 2.2
 * estimated: mean |offset| <= 0.05 px and RMS <= 0.15 px against the true curves. */
static void test_extract_accuracy_fisheye(void **state)
{
    (void)state;
    struct eigcal_model lens;
    struct eigcal_screen scr[10];
    struct eigcal_render_options o;
    static const int pos[3] = {0, 2, 4};
    /* 6 x 6 samples a pixel: with 4 x 4 the rendered image of an edge along a pixel row
     * itself moves in steps of 1/4 px (errors of up to 0.125 px that are the renderer's). */
    struct eigcal_renderer *r = fisheye_scene(&lens, scr, &o, 6);
    assert_true(o.noise_sigma == 2.0 && o.blur_sigma == 0.8);
    for (int i = 0; i < 3; i++) {
        struct offsets acc;
        char what[32];
        double g;
        accuracy_at(&lens, &scr[pos[i]], r, &o, 1, &acc, &g);
        snprintf(what, sizeof what, "fisheye position %d", pos[i]);
        check_offsets(what, &acc, g, 1500);
        assert_true(fabs(acc.mean) <= 0.05);
        assert_true(fabs(g - 2.2) < 0.15);
    }
    eigcal_renderer_free(r);
}

/* The fisheye, its 10 screens, default render options (o->effects NULL) and flicker of
 * amplitude 0.1 in fx: a renderer of them. */
static struct eigcal_renderer *flicker_renderer(struct eigcal_model *lens,
                                                struct eigcal_screen *scr,
                                                struct eigcal_render_options *o,
                                                struct eigcal_effects *fx)
{
    struct eigcal_renderer *r = NULL;
    char err[256];
    fisheye(lens);
    assert_int_equal(eigcal_render_positions(lens, 10, 60.0, scr), 10);
    eigcal_render_options_default(o);
    eigcal_effects_default(fx);
    assert_int_equal(eigcal_effects_parse(fx, "flicker=0.1", err, sizeof err), 0);
    assert_int_equal(eigcal_renderer_create(lens, W, H, o, &r), EIGCAL_OK);
    return r;
}

/* Flicker bands (amplitude 0.1, a period of 120 rows, another phase in every frame, the
 * references included) renormalised row by row: at two fisheye positions, stripes of
 * eigcal-synth's default period (0.2 screen units, about 30 px), the edges stay within
 * 0.01 px (mean) and 1.25 times the RMS of the same frames without flicker. Known limits,
 * not asserted: position 0 (the screen on the axis, no vignetting) has its white clipped
 * in the bright bands (0.92 x 1.1 > 1): mean -0.015 px, RMS 0.070 px against 0.048; and at
 * half the period (7 px stripes) rows inside a stripe parallel to them have no plateau to
 * give their level. */
/* The edge offsets at screen position pos with stripes of the given period, rendered
 * without (clean) and with (band) the flicker of fx. */
static void flicker_offsets(struct eigcal_renderer *r, const struct eigcal_model *lens,
                            const struct eigcal_screen *sc, struct eigcal_render_options *o,
                            struct eigcal_effects *fx, double period, struct offsets *clean,
                            struct offsets *band)
{
    struct offsets *acc[2] = {clean, band};
    for (int k = 0; k < 2; k++) {
        struct position_frames pf;
        o->effects = k ? fx : NULL;
        render_position_period(r, sc, o, period, &pf);
        memset(acc[k], 0, sizeof *acc[k]);
        extract_and_measure(lens, sc, &pf, 1, 2.2, acc[k], NULL);
        offsets_finish(acc[k]);
        free_position(&pf);
    }
}

/* At fisheye positions 2 and 4, stripes of the given period under flicker keep at least
 * min_kept of the points of the same frames without flicker, within 0.01 px (mean) and
 * rms_factor times their RMS. */
static void check_flicker_edges(double period, double min_kept, double rms_factor)
{
    struct eigcal_model lens;
    struct eigcal_screen scr[10];
    struct eigcal_render_options o;
    struct eigcal_effects fx;
    static const int pos[2] = {2, 4};
    struct eigcal_renderer *r = flicker_renderer(&lens, scr, &o, &fx);
    for (int i = 0; i < 2; i++) {
        struct offsets clean, band;
        flicker_offsets(r, &lens, &scr[pos[i]], &o, &fx, period, &clean, &band);
        printf("    flicker 0.1, period %.1f, position %d: %ld points, mean %+.4f px, RMS %.4f px "
               "(without: %ld, %+.4f, %.4f)\n",
               period, pos[i], band.n, band.mean, band.rms, clean.n, clean.mean, clean.rms);
        assert_true(band.n > 800);
        assert_true((double)band.n >= min_kept * (double)clean.n);
        assert_true(fabs(band.mean) <= 0.01);
        assert_true(band.rms <= rms_factor * clean.rms);
    }
    eigcal_renderer_free(r);
}

static void test_extract_flicker_rows_renormalised(void **state)
{
    (void)state;
    check_flicker_edges(0.2, 0.9, 1.25);
}

/* Stripes of half the period (7 px in the image): rows inside a stripe parallel to them,
 * and the rows at the screen's ends, have no plateau of one level, and the levels the fit
 * carries to them from rows beyond are off under flicker. Such rows farther than 4 rows
 * from levels of their own are left out: the edges kept stay within 0.01 px (mean) and 1.3
 * times the RMS of the same frames without flicker, with at least 70% of their points
 * (all rows kept, position 2 had its RMS at 0.059 px against 0.025 without flicker). */
static void test_extract_flicker_unlevelled_rows_left_out(void **state)
{
    (void)state;
    check_flicker_edges(0.1, 0.7, 1.3);
}

/* A stripe frame lit 3% more than its references (an exposure that moved a little between
 * the frames: below the 4% at which the extractor once started to renormalise the rows, so
 * that its half level sat 1.5% of the contrast off): renormalised, its edges stay within
 * 0.004 px (mean) of those of the same frames without the change (0.011 px off when left
 * alone). */
static void test_extract_small_exposure_change_renormalised(void **state)
{
    (void)state;
    struct eigcal_model lens;
    struct eigcal_screen scr[10];
    struct eigcal_render_options o;
    struct eigcal_effects fx;
    struct eigcal_renderer *r = flicker_renderer(&lens, scr, &o, &fx);
    struct offsets clean, lit;
    struct position_frames pf;
    float scale = (float)pow(1.03, 1.0 / 2.2); /* linear gain 1.03 in the encoded frame */

    o.effects = NULL;
    render_position(r, &scr[2], &o, &pf);
    memset(&clean, 0, sizeof clean);
    extract_and_measure(&lens, &scr[2], &pf, 1, 2.2, &clean, NULL);
    offsets_finish(&clean);
    for (int k = 0; k < pf.nangles; k++) {
        struct eigcal_grayf *f = &pf.stripes[k];
        for (size_t i = 0; i < (size_t)f->width * (size_t)f->height; i++)
            f->data[i] = f->data[i] * scale > 1.0f ? 1.0f : f->data[i] * scale;
    }
    memset(&lit, 0, sizeof lit);
    extract_and_measure(&lens, &scr[2], &pf, 1, 2.2, &lit, NULL);
    offsets_finish(&lit);
    free_position(&pf);
    printf("    stripes lit 3%% more: mean %+.4f px, RMS %.4f px (without: %+.4f, %.4f)\n",
           lit.mean, lit.rms, clean.mean, clean.rms);
    assert_true(lit.n > 800);
    assert_true(fabs(lit.mean - clean.mean) <= 0.004);
    assert_true(lit.rms <= 1.1 * clean.rms);
    eigcal_renderer_free(r);
}

/* Wide stripes parallel to the rows (a black stripe taller than the envelope's window of
 * 25 rows, as at 1280x800): the rows inside it have no white, which is no band; every frame
 * of a clean render passes eigcal_extract_frame_check (before, such rows read as a band
 * keeping 3% of the contrast, and bench_extract's 1280x800 session lost a frame; the deep
 * bands of test_extract_refs_rebuild_same_as_build, as dark, are still found). */
static void test_extract_wide_black_stripe_is_no_band(void **state)
{
    (void)state;
    struct eigcal_model lens;
    struct eigcal_screen scr[10];
    struct eigcal_render_options o;
    struct eigcal_effects fx;
    char err[256], why[300];
    struct eigcal_renderer *r = flicker_renderer(&lens, scr, &o, &fx);
    static const int pos[3] = {0, 2, 4};
    o.effects = NULL;
    for (int i = 0; i < 3; i++) {
        struct position_frames pf;
        struct eigcal_extract_options eo;
        struct eigcal_extract_refs *refs = calloc(1, sizeof *refs);
        assert_non_null(refs);
        render_position_period(r, &scr[pos[i]], &o, 0.6, &pf);
        eigcal_extract_options_default(&eo);
        assert_int_equal(eigcal_extract_refs_build(refs, &pf.white, &pf.black, pf.sp, pf.nangles,
                                                   &eo, err, sizeof err),
                         0);
        for (int k = 0; k < pf.nangles; k++) {
            int rc = eigcal_extract_frame_check(refs, &pf.stripes[k], why, sizeof why);
            if (rc != 0)
                printf("    position %d angle %g: %s\n", pos[i], pf.angles[k], why);
            assert_int_equal(rc, 0);
        }
        eigcal_extract_refs_free(refs);
        free(refs);
        free_position(&pf);
    }
    eigcal_renderer_free(r);
}

/* The white at the top of the camera's range: eigcal-synth's default white reads 245 of
 * 255 (below EIGCAL_EXTRACT_WHITE_CEILING), its response curve (strength 1) puts it at 254.
 * With flicker on top, the white stripes no longer show the bands: such frames are spoiled
 * and named so; without flicker the same frames are used (nothing to renormalise). */
static void test_extract_white_at_ceiling(void **state)
{
    (void)state;
    struct eigcal_model lens;
    struct eigcal_screen scr[10];
    struct eigcal_render_options o;
    struct eigcal_effects fx, resp;
    char err[256], why[300];
    struct eigcal_renderer *r = flicker_renderer(&lens, scr, &o, &fx);
    eigcal_effects_default(&resp);
    assert_int_equal(eigcal_effects_parse(&resp, "response", err, sizeof err), 0);
    assert_int_equal(eigcal_effects_parse(&fx, "response", err, sizeof err), 0);
    const struct eigcal_effects *cases[3] = {NULL, &resp, &fx};
    for (int c = 0; c < 3; c++) {
        struct position_frames pf;
        struct eigcal_extract_options eo;
        struct eigcal_extract_refs *refs = calloc(1, sizeof *refs);
        assert_non_null(refs);
        o.effects = cases[c];
        render_position(r, &scr[2], &o, &pf);
        eigcal_extract_options_default(&eo);
        assert_int_equal(eigcal_extract_refs_build(refs, &pf.white, &pf.black, pf.sp, pf.nangles,
                                                   &eo, err, sizeof err),
                         0);
        int spoiled = 0;
        for (int k = 0; k < pf.nangles; k++) {
            int rc = eigcal_extract_frame_check(refs, &pf.stripes[k], why, sizeof why);
            assert_true(rc == 0 || rc == 1);
            spoiled += rc;
            if (rc == 1)
                assert_non_null(strstr(why, "white reference at the top of the camera's range"));
        }
        printf("    %s: white median %.1f of 255, %d of %d frames spoiled\n",
               c == 0 ? "default" : c == 1 ? "response" : "response and flicker",
               255.0 * refs->white_top, spoiled, pf.nangles);
        if (c == 0)
            assert_true(refs->white_top < EIGCAL_EXTRACT_WHITE_CEILING && refs->white_top > 0.9);
        else
            assert_true(refs->white_top >= EIGCAL_EXTRACT_WHITE_CEILING);
        assert_int_equal(spoiled, c == 2 ? pf.nangles : 0);
        eigcal_extract_refs_free(refs);
        free(refs);
        free_position(&pf);
    }
    eigcal_renderer_free(r);
}

/* The verdict on frames left out for bands: nothing when none were, advice (the exposure,
 * the power-line filter) when some were, a refusal when more than half were. */
static void test_extract_bands_verdict(void **state)
{
    (void)state;
    char msg[600];
    assert_int_equal(eigcal_extract_bands_verdict(0, 8, msg, sizeof msg), 0);
    assert_string_equal(msg, "");
    assert_int_equal(eigcal_extract_bands_verdict(4, 8, msg, sizeof msg), 0);
    assert_non_null(strstr(msg, "4 of 8 stripe frames left out"));
    assert_non_null(strstr(msg, "power-line frequency filter"));
    assert_null(strstr(msg, "more than half"));
    assert_int_equal(eigcal_extract_bands_verdict(5, 8, msg, sizeof msg), 1);
    assert_non_null(strstr(msg, "more than half"));
}

/* The gamma estimated from the frames of screen sc (mask: white - black above 0.2,
 * eroded by 8 px). */
static double estimate_gamma_at(struct eigcal_renderer *r, const struct eigcal_screen *sc,
                                const struct eigcal_render_options *o)
{
    struct position_frames pf;
    render_position(r, sc, o, &pf);
    unsigned char *mask = malloc((size_t)W * H);
    assert_non_null(mask);
    for (size_t k = 0; k < (size_t)W * H; k++)
        mask[k] = (unsigned char)(pf.white.data[k] - pf.black.data[k] > 0.2f);
    assert_int_equal(eigcal_edges_erode(mask, W, H, 8), 0);
    double g = eigcal_extract_estimate_gamma(&pf.white, &pf.black, mask, pf.sp, 4, 1.0);
    free(mask);
    free_position(&pf);
    return g;
}

/* The gamma estimate follows the camera's gamma (1.0 linear, 1.8) within 0.1. */
static void test_extract_gamma_estimate_follows_camera(void **state)
{
    (void)state;
    struct eigcal_model lens;
    struct eigcal_screen scr[10];
    static const double gammas[2] = {1.0, 1.8};
    fisheye(&lens);
    assert_int_equal(eigcal_render_positions(&lens, 10, 60.0, scr), 10);
    for (int i = 0; i < 2; i++) {
        struct eigcal_render_options o;
        struct eigcal_renderer *r = NULL;
        eigcal_render_options_default(&o);
        o.gamma = gammas[i];
        assert_int_equal(eigcal_renderer_create(&lens, W, H, &o, &r), EIGCAL_OK);
        double g = estimate_gamma_at(r, &scr[4], &o);
        printf("    camera gamma %.2f: estimated %.3f\n", gammas[i], g);
        assert_true(fabs(g - gammas[i]) < 0.1);
        eigcal_renderer_free(r);
    }
}

/* The gamma estimate on frames with flicker bands (amplitude 0.1, another phase in every
 * frame, the references included) stays within 0.06 of the camera's 2.2 at four positions
 * (the balance of the stripes' widths read at a half level that the bands moved gave
 * 1.85 to 2.63 before the rows were renormalised in the search). */
static void test_extract_gamma_estimate_under_flicker(void **state)
{
    (void)state;
    struct eigcal_model lens;
    struct eigcal_screen scr[10];
    struct eigcal_render_options o;
    struct eigcal_effects fx;
    static const int pos[6] = {0, 1, 2, 3, 4, 5};
    double worst = 0.0;
    struct eigcal_renderer *r = flicker_renderer(&lens, scr, &o, &fx);
    o.effects = &fx;
    for (int i = 0; i < 6; i++) {
        o.seed = (unsigned long)(1 + i); /* another flicker phase in every frame */
        double g = estimate_gamma_at(r, &scr[pos[i]], &o);
        printf("    flicker 0.1, position %d: gamma estimated %.3f (camera 2.2)\n", pos[i], g);
        worst = fabs(g - 2.2) > worst ? fabs(g - 2.2) : worst;
    }
    eigcal_renderer_free(r);
    assert_true(worst < 0.06);
}

/* Without white and black frames the references come from the stripes: still on the curve
 * and never off the screen. */
static void test_extract_without_references(void **state)
{
    (void)state;
    struct eigcal_model lens;
    struct eigcal_screen scr[10];
    struct eigcal_render_options o;
    struct eigcal_renderer *r = fisheye_scene(&lens, scr, &o, 0);
    struct offsets acc;
    double g;
    accuracy_at(&lens, &scr[2], r, &o, 0, &acc, &g);
    check_offsets("no references", &acc, g, 1000);
    eigcal_renderer_free(r);
}

/* ---- sessions ----------------------------------------------------------------------------- */

static int parse_group(const char *attrs, int *pos, double *angle)
{
    return sscanf(attrs, "position=%d angle=%lf", pos, angle) == 2 ? 0 : -1;
}

/* A cluttered two-position session: one group per stripe frame with position= and angle=,
 * ortho pairs exactly (0, 90) and (45, 135) per position, every point on the screen. */
static void test_extract_session_groups_and_ortho(void **state)
{
    (void)state;
    char dir[64], err[4200];
    struct eigcal_model lens;
    struct eigcal_screen scr[10];
    static const int pos[2] = {1, 3};
    make_session(dir, sizeof dir, &lens, scr, pos, 2, 8);
    struct eigcal_extract_options o;
    struct eigcal_extract_report rep;
    struct eigcal_lineset ls;
    eigcal_extract_options_default(&o);
    int rc = eigcal_extract_session(dir, &o, &ls, &rep, err, sizeof err);
    if (rc != 0)
        printf("    %s\n", err);
    assert_int_equal(rc, 0);
    assert_int_equal(ls.width, W);
    assert_int_equal(ls.height, H);
    assert_int_equal(rep.positions, 2);
    assert_int_equal(rep.frames_read, 12);
    assert_int_equal(ls.ngroups, 8);
    assert_int_equal(ls.northo, 4);
    assert_int_equal(rep.warning[0], '\0');
    for (int g = 0; g < ls.ngroups; g++) {
        int p;
        double a;
        assert_int_equal(ls.group_id[g], g);
        assert_int_equal(parse_group(ls.group_attrs[g], &p, &a), 0);
        assert_int_equal(p, pos[g / 4]);
        assert_true(a == 45.0 * (double)(g % 4));
    }
    for (int k = 0; k < ls.northo; k++) {
        int pa, pb;
        double aa, ab;
        assert_int_equal(parse_group(ls.group_attrs[ls.ortho[2 * k]], &pa, &aa), 0);
        assert_int_equal(parse_group(ls.group_attrs[ls.ortho[2 * k + 1]], &pb, &ab), 0);
        assert_int_equal(pa, pb);
        assert_true(fabs(fabs(aa - ab) - 90.0) < 1e-9);
    }
    /* Every line has a group, enough lines per group, and no point off the screen. */
    int per_group[8] = {0};
    struct offsets acc;
    memset(&acc, 0, sizeof acc);
    for (int l = 0; l < ls.nlines; l++) {
        int g = ls.line_group[l], p;
        double a;
        assert_true(g >= 0 && g < 8);
        per_group[g]++;
        parse_group(ls.group_attrs[g], &p, &a);
        measure(&lens, &scr[p], a, PERIOD, ls.xy + 2 * (size_t)ls.line_start[l],
                ls.line_start[l + 1] - ls.line_start[l], &acc);
    }
    offsets_finish(&acc);
    printf("    session: %d lines, %d points, mean |offset| %.4f px, RMS %.4f px, gamma %.3f\n",
           ls.nlines, ls.npoints, acc.mabs, acc.rms, rep.gamma);
    for (int g = 0; g < 8; g++)
        assert_true(per_group[g] >= 5);
    assert_int_equal(acc.outside, 0);
    assert_true(acc.rms <= 0.15);
    /* The result survives the writer and the reader. */
    char path[4200];
    struct eigcal_lineset back;
    snprintf(path, sizeof path, "%s/lines.txt", dir);
    assert_int_equal(eigcal_lineset_write(path, &ls, err, sizeof err), 0);
    assert_int_equal(eigcal_lineset_read(path, &back, err, sizeof err), 0);
    assert_int_equal(back.nlines, ls.nlines);
    assert_int_equal(back.northo, 4);
    eigcal_lineset_free(&back);
    eigcal_lineset_free(&ls);
    eigcal_extract_report_free(&rep);
    tu_remove_tree(dir);
}

/* The lines file of session dir extracted with jobs threads, as bytes (free them); the
 * report's warnings in warn. */
static char *session_bytes(const char *dir, int jobs, size_t *len, char *warn, size_t wlen)
{
    char err[4200], path[4200];
    struct eigcal_extract_options o;
    struct eigcal_extract_report rep;
    struct eigcal_lineset ls;
    eigcal_extract_options_default(&o);
    o.jobs = jobs;
    int rc = eigcal_extract_session(dir, &o, &ls, &rep, err, sizeof err);
    if (rc != 0)
        printf("    %s\n", err);
    assert_int_equal(rc, 0);
    snprintf(warn, wlen, "%s", rep.warning);
    snprintf(path, sizeof path, "%s/lines-%d.txt", dir, jobs);
    assert_int_equal(eigcal_lineset_write(path, &ls, err, sizeof err), 0);
    eigcal_lineset_free(&ls);
    eigcal_extract_report_free(&rep);
    char *bytes = tu_slurp(path, len);
    assert_non_null(bytes);
    return bytes;
}

/* One thread or several, the same lines file byte for byte, the same warnings, and the same
 * first error (the earliest position's) when two positions have a broken frame. */
static void test_extract_session_same_for_every_thread_count(void **state)
{
    (void)state;
    char dir[64], w1[4096], wn[4096], err1[4200], errn[4200], path[4200];
    struct eigcal_model lens;
    struct eigcal_screen scr[10];
    static const int pos[3] = {0, 2, 4};
    make_session(dir, sizeof dir, &lens, scr, pos, 3, 8);
    size_t n1, nn;
    char *b1 = session_bytes(dir, 1, &n1, w1, sizeof w1);
    static const int jobs[2] = {2, 5};
    for (int t = 0; t < 2; t++) {
        char *bn = session_bytes(dir, jobs[t], &nn, wn, sizeof wn);
        assert_true(n1 > 1000);
        assert_int_equal(nn, n1);
        assert_memory_equal(bn, b1, n1);
        assert_string_equal(wn, w1);
        free(bn);
    }
    free(b1);
    /* Break a stripe frame of the last position and the white frame of the second. */
    snprintf(path, sizeof path, "%s/p004_a045.png", dir);
    tu_write_file(path, "not a png", 9);
    snprintf(path, sizeof path, "%s/p002_white.png", dir);
    tu_write_file(path, "\x89PNG", 4);
    struct eigcal_extract_options o;
    struct eigcal_lineset ls;
    eigcal_extract_options_default(&o);
    o.jobs = 1;
    int rc1 = eigcal_extract_session(dir, &o, &ls, NULL, err1, sizeof err1);
    eigcal_lineset_free(&ls);
    o.jobs = 3;
    int rcn = eigcal_extract_session(dir, &o, &ls, NULL, errn, sizeof errn);
    eigcal_lineset_free(&ls);
    assert_int_equal(rc1, -EINVAL);
    assert_int_equal(rcn, rc1);
    assert_non_null(strstr(err1, "p002_white.png"));
    assert_string_equal(errn, err1);
    tu_remove_tree(dir);
}

/* References rebuilt in place (a position after another, then a smaller frame) are those a
 * fresh build gives; the checked frame step equals the check and the frame in turn. */
static void test_extract_refs_rebuild_same_as_build(void **state)
{
    (void)state;
    struct position_frames pf[2];
    struct eigcal_extract_options o;
    char err[512];
    struct eigcal_model lens;
    struct eigcal_screen scr[10];
    fisheye(&lens);
    struct eigcal_render_options ro;
    struct eigcal_renderer *r = NULL;
    assert_int_equal(eigcal_render_positions(&lens, 10, 60.0, scr), 10);
    eigcal_render_options_default(&ro);
    eigcal_extract_options_default(&o);
    assert_int_equal(eigcal_renderer_create(&lens, W, H, &ro, &r), EIGCAL_OK);
    render_position(r, &scr[1], &ro, &pf[0]);
    render_position(r, &scr[5], &ro, &pf[1]);
    struct eigcal_extract_refs *a = malloc(sizeof *a), *b = malloc(sizeof *b);
    assert_non_null(a);
    assert_non_null(b);
    assert_int_equal(eigcal_extract_refs_build(a, &pf[0].white, &pf[0].black, pf[0].sp, 4, &o, err,
                                               sizeof err), 0);
    for (int step = 0; step < 3; step++) {
        /* step 0: another position with references; 1: without; 2: a 320x200 crop */
        struct position_frames *q = &pf[step == 0 ? 1 : 0];
        struct eigcal_grayf crop[6];
        const struct eigcal_grayf *csp[4];
        const struct eigcal_grayf *wh = step == 1 ? NULL : &q->white;
        const struct eigcal_grayf *bl = step == 1 ? NULL : &q->black;
        const struct eigcal_grayf *const *sp = q->sp;
        if (step == 2) {
            for (int k = 0; k < 6; k++) {
                const struct eigcal_grayf *src =
                    k == 0 ? &q->white : k == 1 ? &q->black : &q->stripes[k - 2];
                assert_int_equal(eigcal_grayf_alloc(&crop[k], 320, 200), 0);
                for (int y = 0; y < 200; y++)
                    memcpy(crop[k].data + (size_t)y * 320, src->data + (size_t)(y + 140) * W + 160,
                           320 * sizeof(float));
                if (k >= 2)
                    csp[k - 2] = &crop[k];
            }
            wh = &crop[0];
            bl = &crop[1];
            sp = csp;
        }
        assert_int_equal(eigcal_extract_refs_rebuild(a, wh, bl, sp, 4, &o, err, sizeof err), 0);
        assert_int_equal(eigcal_extract_refs_build(b, wh, bl, sp, 4, &o, err, sizeof err), 0);
        size_t n = (size_t)a->width * (size_t)a->height;
        assert_int_equal(a->width, b->width);
        assert_int_equal(a->height, b->height);
        assert_true(a->gamma == b->gamma);
        assert_int_equal(a->gamma_estimated, b->gamma_estimated);
        assert_int_equal(a->mask_pixels, b->mask_pixels);
        assert_true(a->mask_pixels > 1000);
        assert_memory_equal(a->white, b->white, n * sizeof *a->white);
        assert_memory_equal(a->black, b->black, n * sizeof *a->black);
        assert_memory_equal(a->mask, b->mask, n);
        assert_memory_equal(a->lut, b->lut, sizeof a->lut);
        eigcal_extract_refs_free(b);
        if (step == 2)
            for (int k = 0; k < 6; k++)
                eigcal_grayf_free(&crop[k]);
    }
    /* The session's per-frame step: the chains of eigcal_extract_frame, or the refusal of
     * eigcal_extract_frame_check (a frame with bands of 60 rows at 20% of the light). */
    assert_int_equal(eigcal_extract_refs_rebuild(a, &pf[0].white, &pf[0].black, pf[0].sp, 4, &o,
                                                 err, sizeof err), 0);
    for (int k = 0; k < 5; k++) {
        struct eigcal_grayf dim;
        const struct eigcal_grayf *f = k < 4 ? &pf[0].stripes[k] : &dim;
        if (k == 4) {
            assert_int_equal(eigcal_grayf_alloc(&dim, W, H), 0);
            for (size_t i = 0; i < (size_t)W * H; i++)
                dim.data[i] = pf[0].stripes[0].data[i] * ((i / W / 60) % 2 ? 0.2f : 1.0f);
        }
        struct eigcal_chains c1, c2;
        char why1[300] = "", why2[300] = "";
        eigcal_chains_init(&c1);
        eigcal_chains_init(&c2);
        int r1 = eigcal_extract_frame_check(a, f, why1, sizeof why1);
        if (r1 == 0)
            assert_int_equal(eigcal_extract_frame(a, f, &o, &c1, NULL, NULL, err, sizeof err), 0);
        int r2 = eigcal_extract_frame_checked(a, f, &o, &c2, NULL, why2, sizeof why2, err,
                                              sizeof err);
        assert_int_equal(r2, r1);
        assert_int_equal(r1, k == 4);
        assert_string_equal(why2, why1);
        assert_int_equal(c2.nchains, c1.nchains);
        assert_int_equal(c2.npoints, c1.npoints);
        if (c1.npoints > 0)
            assert_memory_equal(c2.xy, c1.xy, 2 * (size_t)c1.npoints * sizeof *c1.xy);
        assert_true(k == 4 || c1.nchains >= 5);
        eigcal_chains_free(&c1);
        eigcal_chains_free(&c2);
        if (k == 4)
            eigcal_grayf_free(&dim);
    }
    eigcal_extract_refs_free(a);
    free(a);
    free(b);
    free_position(&pf[0]);
    free_position(&pf[1]);
    eigcal_renderer_free(r);
}

/* 16-bit frames of one position: read in full, lines found, and a warning that one
 * position makes a weak calibration; debug images are written, one per frame and a mask. */
static void test_extract_one_position_16bit_warns_and_debugs(void **state)
{
    (void)state;
    char dir[64], ddir[128], err[4200], path[300];
    struct eigcal_model lens;
    struct eigcal_screen scr[10];
    static const int pos[1] = {4};
    make_session(dir, sizeof dir, &lens, scr, pos, 1, 16);
    snprintf(ddir, sizeof ddir, "%s/debug", dir);
    struct eigcal_extract_options o;
    struct eigcal_extract_report rep;
    struct eigcal_lineset ls;
    eigcal_extract_options_default(&o);
    o.debug_dir = ddir;
    assert_int_equal(eigcal_extract_session(dir, &o, &ls, &rep, err, sizeof err), 0);
    assert_int_equal(rep.positions, 1);
    assert_non_null(strstr(rep.warning, "one camera position"));
    assert_true(ls.nlines >= 20);
    assert_int_equal(ls.northo, 2);
    static const char *names[5] = {"p004_a000_edges.png", "p004_a045_edges.png",
                                   "p004_a090_edges.png", "p004_a135_edges.png",
                                   "p004_mask.png"};
    for (int i = 0; i < 5; i++) {
        struct eigcal_img8 im;
        snprintf(path, sizeof path, "%s/%s", ddir, names[i]);
        assert_int_equal(eigcal_png_read8(path, 0, &im, err, sizeof err), 0);
        assert_int_equal(im.width, W);
        assert_int_equal(im.height, H);
        assert_int_equal(im.channels, i < 4 ? 3 : 1);
        eigcal_img8_free(&im);
    }
    eigcal_lineset_free(&ls);
    eigcal_extract_report_free(&rep);
    tu_remove_tree(dir);
}

/* Colour (RGB) frames of grey content give the same lines as the grey frames. */
static void test_extract_colour_frames_same_as_grey(void **state)
{
    (void)state;
    char dir[64], err[4200], path[300];
    struct eigcal_model lens;
    struct eigcal_screen scr[10];
    static const int pos[1] = {2};
    static const char *files[6] = {"p002_white.png", "p002_black.png", "p002_a000.png",
                                   "p002_a045.png",  "p002_a090.png",  "p002_a135.png"};
    struct eigcal_extract_options o;
    struct eigcal_lineset grey, colour;
    make_session(dir, sizeof dir, &lens, scr, pos, 1, 8);
    eigcal_extract_options_default(&o);
    assert_int_equal(eigcal_extract_session(dir, &o, &grey, NULL, err, sizeof err), 0);
    for (int i = 0; i < 6; i++) {
        struct eigcal_img8 im;
        snprintf(path, sizeof path, "%s/%s", dir, files[i]);
        assert_int_equal(eigcal_png_read8(path, 3, &im, err, sizeof err), 0);
        assert_int_equal(im.channels, 3);
        assert_int_equal(eigcal_png_write8(path, &im, err, sizeof err), 0);
        eigcal_img8_free(&im);
    }
    assert_int_equal(eigcal_extract_session(dir, &o, &colour, NULL, err, sizeof err), 0);
    assert_int_equal(colour.nlines, grey.nlines);
    assert_int_equal(colour.npoints, grey.npoints);
    assert_true(grey.nlines >= 20);
    for (int i = 0; i < 2 * grey.npoints; i++)
        assert_true(fabs(colour.xy[i] - grey.xy[i]) < 1e-4);
    eigcal_lineset_free(&grey);
    eigcal_lineset_free(&colour);
    tu_remove_tree(dir);
}

/* extract_session over dir fails (-1) with a message naming p000_a045.png (left in err,
 * printed after what). */
static void refused_naming_frame(const char *dir, const struct eigcal_extract_options *o,
                                 const char *what, int code, char *err, size_t n)
{
    struct eigcal_lineset ls;
    assert_int_equal(eigcal_extract_session(dir, o, &ls, NULL, err, n), code);
    printf("    %s: %s\n", what, err);
    assert_non_null(strstr(err, "p000_a045.png"));
    eigcal_lineset_free(&ls);
}

/* A truncated frame, a corrupt one, a missing one and one of the wrong size are errors
 * that name the file. */
static void test_extract_bad_frames_named(void **state)
{
    (void)state;
    char dir[64], err[4200], path[300];
    struct eigcal_model lens;
    struct eigcal_screen scr[10];
    static const int pos[1] = {0};
    struct eigcal_extract_options o;
    make_session(dir, sizeof dir, &lens, scr, pos, 1, 8);
    eigcal_extract_options_default(&o);

    /* Truncated: keep the first half of the file. */
    snprintf(path, sizeof path, "%s/p000_a045.png", dir);
    FILE *f = fopen(path, "rb");
    assert_non_null(f);
    char *buf = malloc(1 << 20);
    assert_non_null(buf);
    size_t n = fread(buf, 1, 1 << 20, f);
    fclose(f);
    assert_true(n > 100);
    f = fopen(path, "wb");
    assert_non_null(f);
    assert_int_equal(fwrite(buf, 1, n / 2, f), n / 2);
    fclose(f);
    refused_naming_frame(dir, &o, "truncated", -EINVAL, err, sizeof err);

    /* Corrupt: whole length, bytes in the middle overwritten. */
    memset(buf + n / 2, 0x5a, 64);
    f = fopen(path, "wb");
    assert_non_null(f);
    assert_int_equal(fwrite(buf, 1, n, f), n);
    fclose(f);
    refused_naming_frame(dir, &o, "corrupt", -EINVAL, err, sizeof err);

    /* Wrong size: a 320x240 frame in a 640x480 session. */
    struct eigcal_grayf small;
    assert_int_equal(eigcal_grayf_alloc(&small, 320, 240), 0);
    assert_int_equal(eigcal_png_write_gray8(path, &small, err, sizeof err), 0);
    eigcal_grayf_free(&small);
    refused_naming_frame(dir, &o, "wrong size", -EINVAL, err, sizeof err);
    assert_non_null(strstr(err, "320x240"));

    /* Missing. */
    assert_int_equal(unlink(path), 0);
    refused_naming_frame(dir, &o, "missing", -ENOENT, err, sizeof err);
    free(buf);
    tu_remove_tree(dir);
}

/* Frames without any screen (uniform grey) give "no lines found" and what to check. */
static void test_extract_no_lines_is_an_error(void **state)
{
    (void)state;
    char dir[64], err[4200], path[300];
    struct eigcal_grayf g;
    struct eigcal_session s;
    struct eigcal_extract_options o;
    struct eigcal_lineset ls;
    tu_make_tmpdir(dir, sizeof dir, "test-extract");
    assert_int_equal(eigcal_grayf_alloc(&g, W, H), 0);
    for (size_t i = 0; i < (size_t)W * H; i++)
        g.data[i] = 0.4f;
    eigcal_session_init(&s, W, H);
    static const char *files[2] = {"p000_a000.png", "p000_a090.png"};
    for (int k = 0; k < 2; k++) {
        snprintf(path, sizeof path, "%s/%s", dir, files[k]);
        assert_int_equal(eigcal_png_write_gray8(path, &g, err, sizeof err), 0);
        assert_int_equal(eigcal_session_add(&s, 0, EIGCAL_PATTERN_STRIPES, 90.0 * k, files[k]), 0);
    }
    assert_int_equal(eigcal_session_write(dir, &s, err, sizeof err), 0);
    eigcal_session_free(&s);
    eigcal_grayf_free(&g);
    eigcal_extract_options_default(&o);
    assert_int_equal(eigcal_extract_session(dir, &o, &ls, NULL, err, sizeof err), -EINVAL);
    printf("    %s\n", err);
    assert_non_null(strstr(err, "no lines found"));
    assert_non_null(strstr(err, "exposure"));
    eigcal_lineset_free(&ls);
    tu_remove_tree(dir);
}

/* A folder without session.txt: the session reader's error comes through. */
static void test_extract_missing_session_is_an_error(void **state)
{
    (void)state;
    char dir[64], err[4200];
    struct eigcal_lineset ls;
    tu_make_tmpdir(dir, sizeof dir, "test-extract");
    assert_int_equal(eigcal_extract_session(dir, NULL, &ls, NULL, err, sizeof err), -ENOENT);
    assert_non_null(strstr(err, "session.txt"));
    eigcal_lineset_free(&ls);
    tu_remove_tree(dir);
}

/* The default thread count: EIGCAL_JOBS when it is a whole number 1..1024, else the
 * online cores (junk, 0 and out-of-range values are ignored). */
static void test_extract_default_jobs_from_environment(void **state)
{
    (void)state;
    long cores = sysconf(_SC_NPROCESSORS_ONLN);
    assert_int_equal(setenv("EIGCAL_JOBS", "3", 1), 0);
    assert_int_equal(eigcal_extract_default_jobs(), 3);
    assert_int_equal(setenv("EIGCAL_JOBS", "1", 1), 0);
    assert_int_equal(eigcal_extract_default_jobs(), 1);
    static const char *junk[] = {"0", "-2", "2x", "", "5000"};
    for (int i = 0; i < 5; i++) {
        assert_int_equal(setenv("EIGCAL_JOBS", junk[i], 1), 0);
        assert_int_equal(eigcal_extract_default_jobs(), cores);
    }
    assert_int_equal(unsetenv("EIGCAL_JOBS"), 0);
    assert_int_equal(eigcal_extract_default_jobs(), cores);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_edges_closed_contour_dropped),
        cmocka_unit_test(test_edges_straight_resampled_evenly),
        cmocka_unit_test(test_edges_corner_split),
        cmocka_unit_test(test_edges_mask_cuts_chains),
        cmocka_unit_test(test_edges_morphology_matches_brute_force),
        cmocka_unit_test(test_edges_keep_large_components),
        cmocka_unit_test(test_edges_keep_large_matches_flood_fill),
        cmocka_unit_test(test_extract_accuracy_straight_edges),
        cmocka_unit_test(test_extract_accuracy_fisheye),
        cmocka_unit_test(test_extract_flicker_rows_renormalised),
        cmocka_unit_test(test_extract_flicker_unlevelled_rows_left_out),
        cmocka_unit_test(test_extract_white_at_ceiling),
        cmocka_unit_test(test_extract_wide_black_stripe_is_no_band),
        cmocka_unit_test(test_extract_small_exposure_change_renormalised),
        cmocka_unit_test(test_extract_gamma_estimate_under_flicker),
        cmocka_unit_test(test_extract_bands_verdict),
        cmocka_unit_test(test_extract_gamma_estimate_follows_camera),
        cmocka_unit_test(test_extract_without_references),
        cmocka_unit_test(test_extract_session_groups_and_ortho),
        cmocka_unit_test(test_extract_session_same_for_every_thread_count),
        cmocka_unit_test(test_extract_refs_rebuild_same_as_build),
        cmocka_unit_test(test_extract_one_position_16bit_warns_and_debugs),
        cmocka_unit_test(test_extract_colour_frames_same_as_grey),
        cmocka_unit_test(test_extract_bad_frames_named),
        cmocka_unit_test(test_extract_no_lines_is_an_error),
        cmocka_unit_test(test_extract_missing_session_is_an_error),
        cmocka_unit_test(test_extract_default_jobs_from_environment),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
