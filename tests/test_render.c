/* Tests of host/render: the virtual camera. Its stripe edges are the known answer the edge
 * extractor is tested against, so the edge position is checked against eigcal_model_project
 * to a tenth of a pixel. */
#include "host/synth/render.h"
#include "host/util/vec3.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <setjmp.h>
#include <cmocka.h>

#include "assert_near.h"
#include "testutil.h"

#define W 160
#define H 120

/* The default synth lens scaled to 160x120: stereographic with a1, a2, 216 deg diagonal. */
static void small_lens(struct eigcal_model *m)
{
    assert_int_equal(tu_stereo2(m, 37.5, 79.95, 59.175, 37.5, -0.01, 0.002), EIGCAL_OK);
    assert_int_equal(eigcal_model_check(m), EIGCAL_OK);
}

/* A circular fisheye: equidistant, 360 degrees across an image circle of radius 55 px
 * (theta reaches 180 degrees at the rim). */
static void circle_lens(struct eigcal_model *m)
{
    double f = 55.0 / EIGCAL_PI; /* 180 deg at r = 55 px */

    assert_int_equal(eigcal_model_init(m, EIGCAL_PROJ_EQUIDISTANT, 40.0, 80.2, 59.7, f),
                     EIGCAL_OK);
}

/* Noise-free, blur-free, linear options: pixel values are the covered light fractions. */
static void exact_options(struct eigcal_render_options *o, int ss)
{
    eigcal_render_options_default(o);
    o->supersample = ss;
    o->blur_sigma = 0.0;
    o->noise_sigma = 0.0;
    o->gamma = 1.0;
    o->vignetting = 0.0;
    o->clutter = 0;
    o->bits = 16;
}

/* A screen of the given size at distance 1 along (theta, phi), facing the camera, rolled. */
static void screen_at(double theta_deg, double phi_deg, double roll_deg, double width,
                      struct eigcal_screen *s)
{
    double t = theta_deg * EIGCAL_PI / 180.0, p = phi_deg * EIGCAL_PI / 180.0, r = roll_deg * EIGCAL_PI / 180.0;
    double u[3] = {sin(t) * cos(p), sin(t) * sin(p), cos(t)}, a[3] = {0.0, 1.0, 0.0};
    double ex[3], ey[3];
    int i;

    if (fabs(u[1]) > 0.9) {
        a[0] = 1.0;
        a[1] = 0.0;
    }
    eigcal_cross3(a, u, ex);
    assert_int_equal(eigcal_normalize3(ex), 0);
    eigcal_cross3(u, ex, ey);
    for (i = 0; i < 3; i++) {
        s->center[i] = u[i];
        s->ex[i] = cos(r) * ex[i] + sin(r) * ey[i];
        s->ey[i] = -sin(r) * ex[i] + cos(r) * ey[i];
    }
    s->width = width;
    s->height = width * 0.625;
    s->bezel = 0.05 * width;
}

static double pix(const struct eigcal_grayf *g, double x, double y)
{
    int ix = (int)floor(x + 0.5), iy = (int)floor(y + 0.5);

    assert_in_range(ix, 0, g->width - 1);
    assert_in_range(iy, 0, g->height - 1);
    return (double)g->data[(size_t)iy * (size_t)g->width + (size_t)ix];
}

/* Equal options render identical frames; another seed or frame number changes them. */
static void test_render_deterministic_for_seed(void **state)
{
    struct eigcal_model m;
    struct eigcal_screen s;
    struct eigcal_render_options o;
    struct eigcal_grayf a, b;
    size_t i, n = (size_t)W * H, diff = 0;

    (void)state;
    small_lens(&m);
    screen_at(20.0, 30.0, 5.0, 1.0, &s);
    eigcal_render_options_default(&o);
    o.seed = 42;
    assert_int_equal(eigcal_render_frame(&m, W, H, &s, EIGCAL_PATTERN_STRIPES, 30.0, 0.2, &o, &a),
                     EIGCAL_OK);
    assert_int_equal(eigcal_render_frame(&m, W, H, &s, EIGCAL_PATTERN_STRIPES, 30.0, 0.2, &o, &b),
                     EIGCAL_OK);
    assert_memory_equal(a.data, b.data, n * sizeof *a.data);
    eigcal_grayf_free(&b);
    o.frame = 1;
    assert_int_equal(eigcal_render_frame(&m, W, H, &s, EIGCAL_PATTERN_STRIPES, 30.0, 0.2, &o, &b),
                     EIGCAL_OK);
    for (i = 0; i < n; i++)
        diff += a.data[i] != b.data[i];
    assert_true(diff > n / 4); /* new noise nearly everywhere */
    eigcal_grayf_free(&b);
    o.frame = 0;
    o.seed = 43;
    o.noise_sigma = 0.0;
    assert_int_equal(eigcal_render_frame(&m, W, H, &s, EIGCAL_PATTERN_STRIPES, 30.0, 0.2, &o, &b),
                     EIGCAL_OK);
    for (i = 0, diff = 0; i < n; i++)
        diff += fabs((double)a.data[i] - (double)b.data[i]) > 0.05;
    assert_true(diff > n / 20); /* another cluttered scene */
    eigcal_grayf_free(&a);
    eigcal_grayf_free(&b);
}

/* A white frame is bright over the screen's projected area, dark on the projected bezel,
 * background grey beyond; a black frame is dark on the screen. */
static void test_render_white_inside_dark_outside(void **state)
{
    struct eigcal_model m;
    struct eigcal_screen s;
    struct eigcal_render_options o;
    struct eigcal_grayf wf, bf;
    double x, y;
    int i, j, checked = 0;

    (void)state;
    small_lens(&m);
    screen_at(25.0, 200.0, -10.0, 1.2, &s);
    s.bezel = 0.2; /* several pixels wide */
    exact_options(&o, 4);
    assert_int_equal(eigcal_render_frame(&m, W, H, &s, EIGCAL_PATTERN_WHITE, 0.0, 1.0, &o, &wf),
                     EIGCAL_OK);
    assert_int_equal(eigcal_render_frame(&m, W, H, &s, EIGCAL_PATTERN_BLACK, 0.0, 1.0, &o, &bf),
                     EIGCAL_OK);
    for (i = -4; i <= 4; i++)
        for (j = -4; j <= 4; j++) {
            double su = 0.45 * s.width * i / 4.0, tv = 0.45 * s.height * j / 4.0;
            assert_int_equal(eigcal_render_project_screen_point(&m, &s, su, tv, &x, &y),
                             EIGCAL_OK);
            if (x < 0.0 || y < 0.0 || x > W - 1 || y > H - 1)
                continue;
            assert_near(pix(&wf, x, y), EIGCAL_RENDER_WHITE, 1e-4);
            assert_near(pix(&bf, x, y), EIGCAL_RENDER_BLACK, 1e-4);
            checked++;
        }
    assert_true(checked > 40);
    /* mid-bezel: left and right sides */
    for (i = -1; i <= 1; i += 2) {
        assert_int_equal(eigcal_render_project_screen_point(
                             &m, &s, i * (0.5 * s.width + 0.5 * s.bezel), 0.0, &x, &y),
                         EIGCAL_OK);
        assert_near(pix(&wf, x, y), EIGCAL_RENDER_BEZEL, 1e-4);
        /* well outside the screen and bezel: plain background */
        assert_int_equal(eigcal_render_project_screen_point(&m, &s, i * 1.0 * s.width, 0.0, &x,
                                                            &y),
                         EIGCAL_OK);
        assert_near(pix(&wf, x, y), o.background, 1e-4);
    }
    eigcal_grayf_free(&wf);
    eigcal_grayf_free(&bf);
}

/* A screen behind the image plane (incidence 100 deg, Z < 0) is seen by a 360 deg lens,
 * everything outside the image circle is black, and a field stop narrows the circle. */
static void test_render_screen_behind_camera_seen(void **state)
{
    struct eigcal_model m;
    struct eigcal_screen s;
    struct eigcal_render_options o;
    struct eigcal_grayf g;
    double x, y, tmax, rmax;

    (void)state;
    circle_lens(&m);
    assert_int_equal(eigcal_model_limits(&m, &tmax, &rmax), EIGCAL_OK);
    screen_at(100.0, 10.0, 0.0, 0.5, &s);
    assert_true(s.center[2] < 0.0);
    exact_options(&o, 2);
    o.vignetting = 0.0;
    assert_int_equal(eigcal_render_frame(&m, W, H, &s, EIGCAL_PATTERN_WHITE, 0.0, 1.0, &o, &g),
                     EIGCAL_OK);
    assert_int_equal(eigcal_render_project_screen_point(&m, &s, 0.0, 0.0, &x, &y), EIGCAL_OK);
    assert_near(hypot(x - m.u0, y - m.v0), 55.0 * 100.0 / 180.0, 1.0); /* r = f theta */
    assert_near(pix(&g, x, y), EIGCAL_RENDER_WHITE, 1e-4);
    /* the same direction mirrored to the front (Z > 0, theta 80) shows no screen */
    assert_true(pix(&g, 2.0 * m.u0 - x, 2.0 * m.v0 - y) < 0.5);
    /* image-circle: corners are black, just inside the rim is lit */
    assert_near(pix(&g, 0.0, 0.0), 0.0, 0.0);
    assert_near(pix(&g, W - 1, H - 1), 0.0, 0.0);
    assert_true(rmax > 54.0 && rmax < 56.0);
    assert_true(pix(&g, m.u0, m.v0 - 50.0) > 0.1);
    eigcal_grayf_free(&g);
    /* a field stop at 90 deg hides the screen and blacks out the rim */
    o.max_theta_deg = 90.0;
    assert_int_equal(eigcal_render_frame(&m, W, H, &s, EIGCAL_PATTERN_WHITE, 0.0, 1.0, &o, &g),
                     EIGCAL_OK);
    assert_near(pix(&g, x, y), 0.0, 0.0);
    assert_near(pix(&g, m.u0, m.v0 - 29.0), 0.0, 0.0);        /* r = 29 > 27.5 = r(90) */
    assert_near(pix(&g, m.u0, m.v0 - 26.0), o.background, 1e-4); /* inside, no vignetting */
    eigcal_grayf_free(&g);
}

/* Edge position from the pixel sums of one image row (axis 0) or column (axis 1): with the
 * white level on one side and the black level on the other, the covered fraction summed
 * over pixels a..b is the distance from the edge to the window's far end (exact for area
 * sampling, whatever the edge's slope). NAN when the window's ends are not flat white and
 * flat black. */
static double line_edge(const struct eigcal_grayf *g, int axis, int line, int a, int b)
{
    size_t step = axis == 0 ? 1 : (size_t)g->width;
    const float *r = axis == 0 ? g->data + (size_t)line * (size_t)g->width : g->data + line;
    double sum = 0.0, va = (double)r[(size_t)a * step], vb = (double)r[(size_t)b * step];
    int i;

    /* both ends of the window on flat white and black: exactly one edge inside */
    if (!(fabs(va - vb) > 0.8 && fmin(va, vb) < EIGCAL_RENDER_BLACK + 1e-4 &&
          fmax(va, vb) > EIGCAL_RENDER_WHITE - 1e-4))
        return NAN;
    for (i = a; i <= b; i++)
        sum += ((double)r[(size_t)i * step] - EIGCAL_RENDER_BLACK) /
               (EIGCAL_RENDER_WHITE - EIGCAL_RENDER_BLACK);
    return vb > va ? b + 0.5 - sum : a - 0.5 + sum;
}

struct edge_stats {
    int n, skipped;
    double sum, max;
};

/* Render stripes at each angle and compare every row (for steep edges) or column (for flat
 * ones) crossing of the central part of each stripe edge with its projected position. */
static void check_edges(const struct eigcal_model *m, const struct eigcal_screen *s,
                        const double *angles, int nangles, double period,
                        struct eigcal_render_options *o, struct edge_stats *st)
{
    struct eigcal_renderer *r;
    struct eigcal_grayf g;
    int ai, k, line;

    assert_int_equal(eigcal_renderer_create(m, W, H, o, &r), EIGCAL_OK);
    for (ai = 0; ai < nangles; ai++) {
        assert_int_equal(eigcal_renderer_frame(r, s, EIGCAL_PATTERN_STRIPES, angles[ai], period,
                                               o, &g),
                         EIGCAL_OK);
        for (k = -6; k <= 6; k++) {
            double s0, t0, s1, t1, p0[2], p1[2];
            int axis;
            /* the central 60% of the edge: away from the screen border */
            eigcal_render_stripe_edge_st(angles[ai], period, o->phase, k, -0.3 * s->height, &s0,
                                         &t0);
            eigcal_render_stripe_edge_st(angles[ai], period, o->phase, k, 0.3 * s->height, &s1,
                                         &t1);
            if (fabs(s0) > 0.45 * s->width || fabs(s1) > 0.45 * s->width ||
                fabs(t0) > 0.45 * s->height || fabs(t1) > 0.45 * s->height)
                continue;
            if (eigcal_render_project_screen_point(m, s, s0, t0, &p0[0], &p0[1]) != EIGCAL_OK ||
                eigcal_render_project_screen_point(m, s, s1, t1, &p1[0], &p1[1]) != EIGCAL_OK)
                continue;
            /* scan across the edge: along rows when it runs more vertically */
            axis = fabs(p1[1] - p0[1]) > fabs(p1[0] - p0[0]) ? 0 : 1;
            for (line = (int)ceil(fmin(p0[1 - axis], p1[1 - axis]));
                 line <= (int)floor(fmax(p0[1 - axis], p1[1 - axis])); line++) {
                double truth, meas, hint = p0[axis] + (p1[axis] - p0[axis]) *
                                                          (line - p0[1 - axis]) /
                                                          (p1[1 - axis] - p0[1 - axis]);
                int a, b, len = axis == 0 ? W : H;
                if (line < 0 || line >= (axis == 0 ? H : W))
                    continue;
                if (axis == 0)
                    assert_int_equal(eigcal_render_stripe_edge_at_row(m, s, angles[ai], period,
                                                                      o->phase, k, line, hint,
                                                                      &truth),
                                     EIGCAL_OK);
                else
                    assert_int_equal(eigcal_render_stripe_edge_at_col(m, s, angles[ai], period,
                                                                      o->phase, k, line, hint,
                                                                      &truth),
                                     EIGCAL_OK);
                a = (int)floor(truth) - 3;
                b = (int)floor(truth) + 4;
                if (a < 0 || b >= len)
                    continue;
                meas = line_edge(&g, axis, line, a, b);
                if (isnan(meas)) { /* a neighbouring edge within the window */
                    st->skipped++;
                    continue;
                }
                st->sum += fabs(meas - truth);
                st->max = fmax(st->max, fabs(meas - truth));
                st->n++;
                if (fabs(meas - truth) > 0.05) /* the extractor's budget is 0.1 */
                    fail_msg("angle %g edge %d %s %d: rendered %.4f, projected %.4f", angles[ai],
                             k, axis == 0 ? "row" : "column", line, meas, truth);
            }
        }
        eigcal_grayf_free(&g);
    }
    eigcal_renderer_free(r);
}

/* Noise-free, blur-free stripe edges lie where eigcal_model_project puts the screen's stripe
 * edge lines, within 0.05 px (mean below 0.01 px): steep, slanted and flat edges of a lens with a1, a2 != 0, and
 * of a screen behind the image plane (theta 100 deg) seen by a 360 deg lens. */
static void test_render_stripe_edge_matches_projection(void **state)
{
    static const double angles[] = {90.0, 60.0, 115.0, 0.0, 20.0, 160.0};
    struct eigcal_model m;
    struct eigcal_screen s;
    struct eigcal_render_options o;
    struct edge_stats front = {0, 0, 0.0, 0.0}, back = {0, 0, 0.0, 0.0};

    (void)state;
    exact_options(&o, 16);
    o.phase = 0.013;
    small_lens(&m);
    screen_at(30.0, 160.0, 8.0, 1.6, &s);
    check_edges(&m, &s, angles, 6, 0.6, &o, &front);
    print_message("stripe edges, front screen: %d crossings, mean |error| %.4f px, max %.4f px\n",
                  front.n, front.sum / front.n, front.max);
    assert_true(front.n > 300);
    assert_true(front.sum / front.n < 0.01); /* no systematic shift */
    assert_true(front.skipped == 0);

    /* equidistant, f = 30 px: theta 100 deg at r = 52 px, inside the 160 x 120 frame */
    assert_int_equal(eigcal_model_init(&m, EIGCAL_PROJ_EQUIDISTANT, 40.0, 80.2, 59.7, 30.0),
                     EIGCAL_OK);
    screen_at(100.0, 10.0, -15.0, 1.2, &s);
    check_edges(&m, &s, angles, 6, 0.5, &o, &back);
    print_message("stripe edges, screen behind: %d crossings, mean |error| %.4f px, max %.4f px\n",
                  back.n, back.sum / back.n, back.max);
    assert_true(back.n > 200);
    assert_true(back.sum / back.n < 0.01);
    assert_true(back.skipped < back.n / 8);
}

/* Positions: position 0 on the axis, the last near the visible limit, every screen facing
 * the camera with orthonormal axes, some behind the image plane for a > 180 deg lens. */
static void test_render_positions_spread_wide(void **state)
{
    struct eigcal_model m;
    struct eigcal_screen s[12];
    double vis, last = 0.0;
    int i, behind = 0;

    (void)state;
    circle_lens(&m);
    assert_int_equal(eigcal_render_visible_theta(&m, W, H, &vis), EIGCAL_OK);
    assert_near(vis, 180.0, 1e-6);
    assert_int_equal(eigcal_render_positions_upto(&m, 12, 60.0, vis, s), 12);
    assert_near(s[0].center[2], 1.0, 1e-12);
    for (i = 0; i < 12; i++) {
        double n[3], c = sqrt(s[i].center[0] * s[i].center[0] + s[i].center[1] * s[i].center[1] +
                              s[i].center[2] * s[i].center[2]);
        double th = acos(s[i].center[2] / c) * 180.0 / EIGCAL_PI;
        n[0] = s[i].ex[1] * s[i].ey[2] - s[i].ex[2] * s[i].ey[1];
        n[1] = s[i].ex[2] * s[i].ey[0] - s[i].ex[0] * s[i].ey[2];
        n[2] = s[i].ex[0] * s[i].ey[1] - s[i].ex[1] * s[i].ey[0];
        assert_near(s[i].ex[0] * s[i].ey[0] + s[i].ex[1] * s[i].ey[1] + s[i].ex[2] * s[i].ey[2],
                    0.0, 1e-12);
        /* facing: the normal is along the line of sight */
        assert_near((n[0] * s[i].center[0] + n[1] * s[i].center[1] + n[2] * s[i].center[2]) / c,
                    1.0, 1e-9);
        assert_near(s[i].width, 2.0 * tan(30.0 * EIGCAL_PI / 180.0), 1e-12);
        assert_true(th >= last - 1e-9);
        last = th;
        behind += s[i].center[2] < 0.0;
    }
    assert_near(last, vis - 5.0, 1e-6);
    assert_true(behind >= 1);
    assert_int_equal(eigcal_render_positions(&m, 0, 60.0, s), -EINVAL);
    assert_int_equal(eigcal_render_positions(&m, 3, 170.0, s), -EINVAL);
}

/* Gamma encodes linear light, vignetting darkens the rim, noise has the asked sigma. */
static void test_render_radiometry(void **state)
{
    struct eigcal_model m;
    struct eigcal_screen s;
    struct eigcal_render_options o;
    struct eigcal_grayf g;
    double x, y, sum = 0.0, sum2 = 0.0, sd;
    int i, j, n = 0;

    (void)state;
    circle_lens(&m);
    screen_at(0.0, 0.0, 0.0, 2.5, &s);
    exact_options(&o, 1);
    o.gamma = 2.2;
    assert_int_equal(eigcal_render_frame(&m, W, H, &s, EIGCAL_PATTERN_BLACK, 0.0, 1.0, &o, &g),
                     EIGCAL_OK);
    assert_near(pix(&g, m.u0, m.v0), pow(EIGCAL_RENDER_BLACK, 1.0 / 2.2), 1e-4);
    eigcal_grayf_free(&g);

    exact_options(&o, 1);
    o.vignetting = 0.5;
    assert_int_equal(eigcal_render_frame(&m, W, H, &s, EIGCAL_PATTERN_WHITE, 0.0, 1.0, &o, &g),
                     EIGCAL_OK);
    assert_near(pix(&g, m.u0, m.v0), EIGCAL_RENDER_WHITE, 1e-3);
    assert_int_equal(eigcal_render_project_screen_point(&m, &s, 1.0, 0.0, &x, &y), EIGCAL_OK);
    {
        double rr = ((x - m.u0) * (x - m.u0) + (y - m.v0) * (y - m.v0)) / (55.0 * 55.0);
        double xi = floor(x + 0.5), yi = floor(y + 0.5);
        rr = ((xi - m.u0) * (xi - m.u0) + (yi - m.v0) * (yi - m.v0)) / (55.0 * 55.0);
        assert_near(pix(&g, x, y), EIGCAL_RENDER_WHITE * (1.0 - 0.5 * rr), 2e-3);
    }
    eigcal_grayf_free(&g);

    exact_options(&o, 1);
    o.noise_sigma = 3.0;
    o.bits = 8;
    assert_int_equal(eigcal_render_frame(&m, W, H, &s, EIGCAL_PATTERN_BLACK, 0.0, 1.0, &o, &g),
                     EIGCAL_OK);
    for (j = -8; j <= 8; j++) /* inside the screen (r < 15 px) */
        for (i = -8; i <= 8; i++) {
            double v = pix(&g, m.u0 + i, m.v0 + j) * 255.0;
            assert_near(v, floor(v + 0.5), 1e-3); /* quantised to 8 bits */
            sum += v;
            sum2 += v * v;
            n++;
        }
    sd = sqrt(sum2 / n - (sum / n) * (sum / n));
    print_message("noise: asked 3.00, measured %.3f grey levels\n", sd);
    assert_true(sd > 2.6 && sd < 3.4);
    eigcal_grayf_free(&g);
}

/* Bad arguments are refused. */
static void test_render_bad_arguments(void **state)
{
    struct eigcal_model m;
    struct eigcal_screen s;
    struct eigcal_render_options o;
    struct eigcal_grayf g;

    (void)state;
    small_lens(&m);
    screen_at(0.0, 0.0, 0.0, 1.0, &s);
    exact_options(&o, 1);
    assert_int_equal(eigcal_render_frame(&m, W, H, &s, EIGCAL_PATTERN_OTHER, 0.0, 1.0, &o, &g),
                     -EINVAL);
    assert_null(g.data);
    assert_int_equal(eigcal_render_frame(&m, W, H, &s, EIGCAL_PATTERN_STRIPES, 0.0, 0.0, &o, &g),
                     -EINVAL);
    o.bits = 12;
    assert_int_equal(eigcal_render_frame(&m, W, H, &s, EIGCAL_PATTERN_WHITE, 0.0, 1.0, &o, &g),
                     -EINVAL);
    exact_options(&o, 0);
    assert_int_equal(eigcal_render_frame(&m, W, H, &s, EIGCAL_PATTERN_WHITE, 0.0, 1.0, &o, &g),
                     -EINVAL);
    exact_options(&o, 1);
    s.ex[0] = 2.0;
    assert_int_equal(eigcal_render_frame(&m, W, H, &s, EIGCAL_PATTERN_WHITE, 0.0, 1.0, &o, &g),
                     -EINVAL);
    screen_at(0.0, 0.0, 0.0, 1.0, &s);
    assert_int_equal(eigcal_render_frame(&m, 0, H, &s, EIGCAL_PATTERN_WHITE, 0.0, 1.0, &o, &g),
                     -EINVAL);
    m.f = -1.0;
    assert_int_equal(eigcal_render_frame(&m, W, H, &s, EIGCAL_PATTERN_WHITE, 0.0, 1.0, &o, &g),
                     -EINVAL);
    eigcal_renderer_free(NULL);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_render_deterministic_for_seed),
        cmocka_unit_test(test_render_white_inside_dark_outside),
        cmocka_unit_test(test_render_screen_behind_camera_seen),
        cmocka_unit_test(test_render_stripe_edge_matches_projection),
        cmocka_unit_test(test_render_positions_spread_wide),
        cmocka_unit_test(test_render_radiometry),
        cmocka_unit_test(test_render_bad_arguments),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
