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
        cmocka_unit_test(test_encode_jpeg_gain),
        cmocka_unit_test(test_chroma_green_channel_is_the_truth),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
