/* Tests of host/synth/effects (the rendering effects of real cameras and screens). */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <setjmp.h>
#include <cmocka.h>

#include "host/synth/effects.h"
#include "host/synth/render.h"

/* A screen 1 unit away along z, tilted 30 degrees about y. */
static void tilted_screen(struct eigcal_screen *s)
{
    double a = 30.0 * EIGCAL_PI / 180.0;
    memset(s, 0, sizeof *s);
    s->center[0] = 0.2;
    s->center[2] = 1.0;
    s->ex[0] = cos(a);
    s->ex[2] = sin(a);
    s->ey[1] = 1.0;
    s->width = 1.2;
    s->height = 0.75;
    s->bezel = 0.03;
}

/* The tilted screen and the effects with `effect` on (NULL: none). */
static void fixture(struct eigcal_screen *s, struct eigcal_effects *e, const char *effect)
{
    char err[128];
    tilted_screen(s);
    eigcal_effects_default(e);
    if (effect != NULL)
        assert_int_equal(eigcal_effects_parse(e, effect, err, sizeof err), 0);
}

/* Names, strengths and their limits; "all" turns on everything but curved. */
static void test_parse_names_and_limits(void **state)
{
    struct eigcal_effects e;
    char err[256];
    (void)state;
    eigcal_effects_default(&e);
    assert_int_equal(eigcal_effects_any(&e), 0);
    assert_int_equal(eigcal_effects_parse(&e, "jpeg=75", err, sizeof err), 0);
    assert_int_equal(e.jpeg_quality, 75);
    assert_int_equal(eigcal_effects_colour(&e), 0);
    assert_int_equal(eigcal_effects_parse(&e, "curved", err, sizeof err), 0);
    assert_true(e.curve_mm == 1500.0);
    assert_int_equal(eigcal_effects_parse(&e, "jpeg=0", err, sizeof err), -22);
    assert_non_null(strstr(err, "jpeg takes 1..100"));
    assert_int_equal(eigcal_effects_parse(&e, "display=4", err, sizeof err), -22);
    assert_non_null(strstr(err, "display takes 1..3.5"));
    assert_int_equal(eigcal_effects_parse(&e, "sparkle", err, sizeof err), -22);
    assert_non_null(strstr(err, "unknown effect 'sparkle'"));
    eigcal_effects_default(&e);
    assert_int_equal(eigcal_effects_parse(&e, "all", err, sizeof err), 0);
    assert_true(e.curve_mm == 0.0 && e.grid && e.subpixels && e.bayer && e.jpeg_quality == 60 &&
                e.flicker == 0.1 && e.exposure == 0.05 && e.chroma_px == 1.0);
    assert_int_equal(eigcal_effects_colour(&e), 1);
}

/* A ray through a screen point, flat or curved, hits the screen at that point's (s, t), and
 * the viewing cosine of the flat screen is the ray's against its normal. */
static void test_hit_inverts_screen_point(void **state)
{
    struct eigcal_screen s;
    struct eigcal_effects e;
    (void)state;
    for (int curved = 0; curved < 2; curved++) {
        fixture(&s, &e, curved ? "curved=1000" : NULL);
        for (double su = -0.55; su <= 0.55; su += 0.1)
            for (double tv = -0.35; tv <= 0.35; tv += 0.1) {
                double X[3], s2, t2, cv;
                eigcal_effects_screen_point(&e, &s, su, tv, X);
                assert_int_equal(eigcal_effects_hit(&e, &s, X, &s2, &t2, &cv), 1);
                assert_true(fabs(s2 - su) < 1e-9 && fabs(t2 - tv) < 1e-9);
                if (!curved) {
                    double n[3] = {-sin(30.0 * EIGCAL_PI / 180.0), 0.0, cos(30.0 * EIGCAL_PI / 180.0)};
                    double l = sqrt(X[0] * X[0] + X[1] * X[1] + X[2] * X[2]);
                    assert_true(fabs(cv - fabs(X[0] * n[0] + X[2] * n[2]) / l) < 1e-12);
                }
            }
    }
    /* the curved screen's sides come towards the camera: R (1 - cos(s / R)) */
    {
        double X[3], R = eigcal_effects_radius(&e, &s), P[3];
        eigcal_effects_screen_point(&e, &s, 0.5, 0.0, X);
        eigcal_render_screen_point(&s, R * sin(0.5 / R), 0.0, P);
        double d = -((X[0] - P[0]) * -sin(30.0 * EIGCAL_PI / 180.0) + (X[2] - P[2]) * cos(30.0 * EIGCAL_PI / 180.0));
        assert_true(fabs(fabs(d) - R * (1.0 - cos(0.5 / R))) < 1e-12);
    }
}

/* The pixel grid keeps the mean light: its aperture averages to 1 over a screen pixel, for
 * point samples and for footprints of many pixels (where it is 1 everywhere). */
static void test_grid_keeps_the_mean(void **state)
{
    struct eigcal_screen s;
    struct eigcal_effects e;
    (void)state;
    fixture(&s, &e, "subpixels=0.5");
    double p = s.width / e.grid_pixels, sum[3] = {0, 0, 0}, foot0[2] = {0, 0};
    int n = 0;
    for (int i = 0; i < 300; i++)
        for (int j = 0; j < 300; j++, n++) {
            double su = 0.1 + p * (i + 0.5) / 300.0, tv = 0.05 + p * (j + 0.5) / 300.0, ap[3];
            eigcal_effects_pixel(&e, &s, &su, &tv, foot0, ap);
            for (int c = 0; c < 3; c++)
                sum[c] += ap[c];
        }
    for (int c = 0; c < 3; c++)
        assert_true(fabs(sum[c] / n - 1.0) < 0.02);
    double su = 0.1234, tv = 0.0567, ap[3], foot[2] = {20.0 * p, 20.0 * p};
    eigcal_effects_pixel(&e, &s, &su, &tv, foot, ap);
    for (int c = 0; c < 3; c++)
        assert_true(fabs(ap[c] - 1.0) < 0.06);
}

/* A screen pixel of a stripe frame is lit as eigcal_pattern_render's level for it on a
 * display of gamma 2.2: its light is its coverage by the white stripe (within the 8-bit
 * steps), so an edge keeps its place; on a display of gamma 2.6 the edge pixels are darker
 * and the edge moves towards white, on one of 1.8 towards black. */
static void test_grid_pixel_light_is_its_coverage(void **state)
{
    struct eigcal_screen s;
    struct eigcal_effects e;
    double shift[3];
    const char *which[3] = {"grid", "display=2.6", "display=1.8"};
    (void)state;
    for (int k = 0; k < 3; k++) {
        fixture(&s, &e, which[k]);
        assert_true(e.grid && fabs(eigcal_effects_pitch(&e, &s) - s.width / 1920.0) < 1e-15);
        shift[k] = 0.0;
        for (int i = 0; i < 1400; i++) {
            double d = -0.7 + (i + 0.5) / 1000.0, v = fmin(1.0, fmax(0.0, 0.5 + d));
            double f = (eigcal_effects_stripe_light(&e, d) - EIGCAL_RENDER_BLACK) /
                       (EIGCAL_RENDER_WHITE - EIGCAL_RENDER_BLACK);
            if (k == 0)
                assert_true(fabs(f - v) < 0.006);
            shift[k] += ((d > 0.0) - f) / 1000.0; /* the light the edge lost, pixels */
        }
    }
    assert_true(fabs(shift[0]) < 0.002);
    assert_true(shift[1] > 0.03 && shift[2] < -0.03);
    eigcal_effects_default(&e);
    assert_true(eigcal_effects_pitch(&e, &s) == 0.0);
}

/* A sample's footprint integrates the screen pixels' light: ap lv of a footprint is the
 * mean of ap times the pixel's light over point samples filling it (the oracle), near an
 * edge of oblique stripes, for whole pixels and for subpixels; far from the edges it is
 * the stripe's light. */
static void test_stripe_sample_integrates_the_footprint(void **state)
{
    struct eigcal_screen s;
    struct eigcal_effects e;
    double a = 30.0 * EIGCAL_PI / 180.0;
    struct eigcal_stripes st = {cos(a), sin(a), 0.003, 2.0 / 0.05};
    const char *which[2] = {"grid", "subpixels"};
    (void)state;
    for (int k = 0; k < 2; k++) {
        fixture(&s, &e, which[k]);
        double p = eigcal_effects_pitch(&e, &s), foot[2] = {2.7 * p, 2.3 * p}, zero[2] = {0, 0};
        double worst = 0.0, spread = 0.0;
        for (int q = 0; q < 24; q++) {
            /* across the edge w = phase (t = phase / cos a at s = 0) */
            double su = (q - 12) * 0.31 * p * -sin(a), tv = 0.003 / cos(a) + (q - 12) * 0.31 * p * cos(a);
            double ap[3], lv[3], want[3] = {0, 0, 0};
            eigcal_effects_stripe_sample(&e, &s, &st, su, tv, foot, ap, lv);
            const int n = 300; /* the oracle is within 0.005 (grid) and 0.015 (subpixels) */
            for (int i = 0; i < n; i++)
                for (int j = 0; j < n; j++) {
                    double ps = su + foot[0] * ((i + 0.5) / n - 0.5);
                    double pt = tv + foot[1] * ((j + 0.5) / n - 0.5), apt[3], d;
                    eigcal_effects_pixel(&e, &s, &ps, &pt, zero, apt);
                    int white = eigcal_stripes_at(&st, ps, pt, &d);
                    double L = eigcal_effects_stripe_light(&e, white ? d / p : -d / p);
                    for (int c = 0; c < 3; c++)
                        want[c] += apt[c] * L / (n * n);
                }
            for (int c = 0; c < 3; c++) {
                worst = fmax(worst, fabs(ap[c] * lv[c] - want[c]));
                spread = fmax(spread, fabs(lv[c] - lv[0]) + fabs(want[c] - 0.5));
            }
        }
        assert_true(worst < 0.02);
        assert_true(spread > 0.3); /* the samples did cross the edge */
        double ap[3], lv[3];
        eigcal_effects_stripe_sample(&e, &s, &st, 0.0, 0.003 / cos(a) + 0.0125, foot, ap, lv);
        for (int c = 0; c < 3; c++)
            assert_true(lv[c] == EIGCAL_RENDER_WHITE || lv[c] == EIGCAL_RENDER_BLACK);
    }
}

/* Encoding: a pure gamma without the response effect; monotone with it. JPEG at quality
 * 100 keeps a smooth ramp within 2 grey levels; exposure and flicker gains stay in range. */
static void test_encode_jpeg_gain(void **state)
{
    struct eigcal_effects e;
    char err[64];
    float img[64 * 48];
    (void)state;
    eigcal_effects_default(&e);
    assert_true(fabs(eigcal_effects_encode(&e, 0.3, 2.2) - pow(0.3, 1.0 / 2.2)) < 1e-15);
    assert_int_equal(eigcal_effects_parse(&e, "response", err, sizeof err), 0);
    for (double v = 0.0; v < 1.0; v += 0.01)
        assert_true(eigcal_effects_encode(&e, v + 0.01, 2.2) > eigcal_effects_encode(&e, v, 2.2));
    assert_int_equal(eigcal_effects_parse(&e, "jpeg=100", err, sizeof err), 0);
    for (int y = 0; y < 48; y++)
        for (int x = 0; x < 64; x++)
            img[y * 64 + x] = (float)(floor((x + y) * 2.0) / 255.0);
    assert_int_equal(eigcal_effects_jpeg(&e, img, 64, 48, 8), 0);
    for (int y = 0; y < 48; y++)
        for (int x = 0; x < 64; x++)
            assert_true(fabs((double)img[y * 64 + x] * 255.0 - floor((x + y) * 2.0)) <= 2.0);
    assert_int_equal(eigcal_effects_parse(&e, "flicker=0.2", err, sizeof err), 0);
    assert_int_equal(eigcal_effects_parse(&e, "exposure=0.1", err, sizeof err), 0);
    double lo = 10, hi = 0;
    for (int y = 0; y < 480; y++) {
        double g = eigcal_effects_gain(&e, 1, 3, y);
        lo = g < lo ? g : lo;
        hi = g > hi ? g : hi;
    }
    assert_true(lo >= 0.9 * 0.8 - 1e-12 && hi <= 1.1 * 1.2 + 1e-12 && hi - lo > 0.3);
}

/* channel: a chroma render that keeps its green plane is the render without chroma (the
 * truth is green's lens; red and blue move about it), while its luma is not. */
static void test_chroma_green_channel_is_the_truth(void **state)
{
    struct eigcal_screen s;
    struct eigcal_effects e;
    struct eigcal_model lens;
    struct eigcal_render_options o;
    struct eigcal_renderer *r = NULL;
    struct eigcal_grayf plain, green, luma;
    (void)state;
    tilted_screen(&s);
    assert_int_equal(eigcal_model_init(&lens, EIGCAL_PROJ_STEREOGRAPHIC, 80.0, 160.0, 120.0, 80.0),
                     EIGCAL_OK);
    eigcal_render_options_default(&o);
    o.clutter = 0;
    o.noise_sigma = 0.0;
    assert_int_equal(eigcal_renderer_create(&lens, 320, 240, &o, &r), EIGCAL_OK);
    assert_int_equal(eigcal_renderer_frame(r, &s, EIGCAL_PATTERN_STRIPES, 30.0, 0.1, &o, &plain),
                     EIGCAL_OK);
    fixture(&s, &e, "chroma=2");
    o.effects = &e;
    e.channel = 1;
    assert_int_equal(eigcal_renderer_frame(r, &s, EIGCAL_PATTERN_STRIPES, 30.0, 0.1, &o, &green),
                     EIGCAL_OK);
    e.channel = -1;
    assert_int_equal(eigcal_renderer_frame(r, &s, EIGCAL_PATTERN_STRIPES, 30.0, 0.1, &o, &luma),
                     EIGCAL_OK);
    double dg = 0.0, dl = 0.0;
    for (int p = 0; p < 320 * 240; p++) {
        dg = fmax(dg, fabs((double)green.data[p] - (double)plain.data[p]));
        dl = fmax(dl, fabs((double)luma.data[p] - (double)plain.data[p]));
    }
    assert_true(dg <= 1.0 / 255.0 + 1e-6); /* float sums in another order: one level at most */
    assert_true(dl > 0.05);
    eigcal_grayf_free(&plain);
    eigcal_grayf_free(&green);
    eigcal_grayf_free(&luma);
    eigcal_renderer_free(r);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_parse_names_and_limits),
        cmocka_unit_test(test_hit_inverts_screen_point),
        cmocka_unit_test(test_grid_keeps_the_mean),
        cmocka_unit_test(test_grid_pixel_light_is_its_coverage),
        cmocka_unit_test(test_stripe_sample_integrates_the_footprint),
        cmocka_unit_test(test_encode_jpeg_gain),
        cmocka_unit_test(test_chroma_green_channel_is_the_truth),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
