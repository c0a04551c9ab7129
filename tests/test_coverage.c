/* tests/test_coverage.c: eigcal-capture's advice (host/capture/coverage.h): the cell advice
 * stays in the frame, the fit's advice ranks positions by the expected reduction of the
 * image-position uncertainty, its prediction matches a refit, and (EIGCAL_LONG) following
 * it for 8 positions is at least as accurate as a plain spread of incidence angles. */
#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <setjmp.h>
#include <cmocka.h>

#include "eigcal/lm.h"
#include "host/calib/pipeline.h"
#include "host/capture/coverage.h"
#include "host/synth/synthlines.h"

/* The fake camera's lens (tests/shim/fakecam.c): stereographic f0 150, (322.5, 237.5), f 125,
 * 640x480, a 190-degree field stop. */
static void fake_lens(struct eigcal_model *m)
{
    assert_int_equal(eigcal_model_init(m, EIGCAL_PROJ_STEREOGRAPHIC, 150.0, 322.5, 237.5, 125.0), EIGCAL_OK);
}

/* Add to ls the stripe lines of one screen centred at (theta, azimuth) degrees, seen through
 * the true lens with noise px (seeded). */
static void add_screen(struct eigcal_lineset *ls, const struct eigcal_model *lens, double theta,
                       double azimuth, double noise, unsigned long seed, int position)
{
    struct eigcal_synthlines_options so = eigcal_synthlines_defaults(640, 480);
    struct eigcal_lineset one;
    double c[2] = {theta, azimuth};
    char err[256];
    int g0 = ls->ngroups, i;
    so.positions = 1;
    so.centers = c;
    so.screen_half_deg = 40.0;
    so.theta_keep_deg = 95.0;
    so.noise = noise;
    so.seed = seed;
    assert_int_equal(eigcal_synthlines_make(lens, &so, &one, err, sizeof err), 0);
    for (i = 0; i < one.ngroups; i++)
        assert_true(eigcal_lineset_add_group(ls, 1000 * position + one.group_id[i] % 1000, one.group_attrs[i]) >= 0);
    for (i = 0; i < one.nlines; i++)
        assert_true(eigcal_lineset_add_line(ls, g0 + one.line_group[i], one.line_start[i + 1] - one.line_start[i],
                                            one.xy + 2 * one.line_start[i]) >= 0);
    for (i = 0; i < one.northo; i++)
        assert_true(eigcal_lineset_add_ortho(ls, g0 + one.ortho[2 * i], g0 + one.ortho[2 * i + 1]) >= 0);
    eigcal_lineset_free(&one);
}

/* RMS px error of the fit against the true lens over theta bands [0,30), [30,60), [60,90]:
 * rays on a 1 x 10 degree grid projected by both. */
static void band_errors(const struct eigcal_model *fit, const struct eigcal_model *truth, double e[3])
{
    double s[3] = {0.0, 0.0, 0.0};
    int n[3] = {0, 0, 0};
    for (int t = 0; t <= 90; t++)
        for (int a = 0; a < 360; a += 10) {
            double X[3], x0, y0, x1, y1, th = t * EIGCAL_PI / 180.0, az = a * EIGCAL_PI / 180.0;
            int b = t < 30 ? 0 : t < 60 ? 1 : 2;
            X[0] = sin(th) * cos(az);
            X[1] = sin(th) * sin(az);
            X[2] = cos(th);
            assert_int_equal(eigcal_model_project(truth, X, &x0, &y0), EIGCAL_OK);
            if (eigcal_model_project(fit, X, &x1, &y1) != EIGCAL_OK) {
                x1 = y1 = 1e9;
            }
            s[b] += (x1 - x0) * (x1 - x0) + (y1 - y0) * (y1 - y0);
            n[b]++;
        }
    for (int b = 0; b < 3; b++)
        e[b] = sqrt(s[b] / n[b]);
}

/* Calibrate ls with the pipeline (no jackknife); the errors against truth into e. */
static void calibrate(const struct eigcal_lineset *ls, const struct eigcal_model *truth, double e[3],
                      double *pos_std)
{
    struct eigcal_pipeline_options po = eigcal_pipeline_options_default();
    struct eigcal_pipeline_result *r = calloc(1, sizeof *r);
    assert_non_null(r);
    po.resample = 0;
    assert_int_equal(eigcal_pipeline_run(ls, &po, r), 0);
    band_errors(&r->fit.model, truth, e);
    if (pos_std != NULL)
        *pos_std = r->has_cov ? eigcal_capture_position_std(&r->fit.model, r->cov, 90.0) : (double)NAN;
    eigcal_pipeline_result_free(r);
    free(r);
}

/* A cell that only touches the frame is never advised: with every cell whose centre is in
 * a 640x480 frame covered but the corner ring (beyond 90 degrees of a nominal 180-degree
 * lens) empty, the advice is in that ring at a point inside the frame (the old choice was
 * "toward the top, about 97 degrees off the axis", above row 0). */
static void test_cells_advice_inside_frame(void **state)
{
    static double xy[2 * 640 * 480];
    struct eigcal_lineset ls;
    struct eigcal_capture_coverage cov;
    int n = 0;
    (void)state;
    memset(&ls, 0, sizeof ls);
    ls.width = 640;
    ls.height = 480;
    for (int y = 0; y < 480; y += 2)
        for (int x = 0; x < 640; x += 2) {
            double th;
            int ring, sect;
            eigcal_capture_cell(640, 480, 180.0, x, y, &th, &ring, &sect);
            if (ring < EIGCAL_CAPTURE_RINGS - 1) {
                xy[2 * n] = x;
                xy[2 * n + 1] = y;
                n++;
            }
        }
    ls.xy = xy;
    ls.npoints = n;
    eigcal_capture_coverage_count(&ls, 180.0, &cov);
    assert_int_equal(cov.next_ring, EIGCAL_CAPTURE_RINGS - 1);
    assert_int_equal(cov.count[cov.next_ring][cov.next_sector], 0);
    {
        double rr = cov.next_theta / 90.0 * 240.0, a = cov.next_sector * EIGCAL_PI / 4.0;
        double px = 319.5 + rr * cos(a), py = 239.5 + rr * sin(a);
        assert_true(px >= 0.0 && px <= 639.0 && py >= 0.0 && py <= 479.0);
    }
    assert_true(cov.next_sector != 2 && cov.next_sector != 6); /* top and bottom: outside */
}

/* The score: sqrt(var u0 + var v0 + var r(theta)) averaged over theta; with only u0 and v0
 * uncertain it is their root sum, with f uncertain it grows with r's sensitivity to f. */
static void test_position_std_oracle(void **state)
{
    struct eigcal_model m;
    double cov[9] = {0.04, 0.0, 0.0, 0.0, 0.09, 0.0, 0.0, 0.0, 0.0}, s, sum = 0.0;
    int n = 0;
    (void)state;
    fake_lens(&m);
    assert_true(fabs(eigcal_capture_position_std(&m, cov, 90.0) - sqrt(0.13)) < 1e-12);
    cov[8] = 0.01; /* var f */
    for (double t = 0.0; t <= 90.0 + 1e-9; t += 2.5) {
        double r;
        assert_int_equal(eigcal_model_radius(&m, t * EIGCAL_PI / 180.0, &r), EIGCAL_OK);
        sum += 0.13 + 0.01 * (r / 125.0) * (r / 125.0); /* r is linear in f */
        n++;
    }
    s = eigcal_capture_position_std(&m, cov, 90.0);
    assert_true(fabs(s - sqrt(sum / n)) < 1e-9);
}

/* Three screens near the axis leave r(theta) beyond 50 degrees unknown: the advice goes out
 * there (not near the axis again), inside the image and the field, expects a reduction,
 * and the expected error is what a refit with that screen's (noisy) lines gives within a
 * factor 2. */
static void test_advise_goes_where_the_fit_is_weak(void **state)
{
    struct eigcal_model lens;
    struct eigcal_lineset ls;
    struct eigcal_capture_advice adv;
    double e[3], after;
    char err[300];
    (void)state;
    fake_lens(&lens);
    eigcal_lineset_init(&ls, 640, 480);
    add_screen(&ls, &lens, 0.0, 0.0, 0.2, 1, 0);
    add_screen(&ls, &lens, 20.0, 0.0, 0.2, 2, 1);
    add_screen(&ls, &lens, 20.0, 135.0, 0.2, 3, 2);
    assert_int_equal(eigcal_capture_advise(&ls, 180.0, &adv, err, sizeof err), 0);
    printf("advice: theta %g azimuth %g at (%.0f, %.0f), %d candidates, %.4f -> %.4f px\n",
           adv.theta, adv.azimuth, adv.x, adv.y, adv.candidates, adv.now_px, adv.next_px);
    assert_true(adv.theta >= 45.0);
    assert_true(adv.theta <= 90.0);
    assert_true(adv.candidates > 20);
    assert_true(adv.x >= 0.0 && adv.x <= 639.0 && adv.y >= 0.0 && adv.y <= 479.0);
    assert_true(adv.next_px < 0.8 * adv.now_px);
    add_screen(&ls, &lens, adv.theta, adv.azimuth, 0.2, 4, 3);
    calibrate(&ls, &lens, e, &after);
    printf("refit: position std %.4f px (expected %.4f)\n", after, adv.next_px);
    assert_true(after < 2.0 * adv.next_px && after > 0.5 * adv.next_px);
    eigcal_lineset_free(&ls);
}

/* One strategy for n positions: 0 the advice from the fit (the cells' when it has none),
 * 1 the old cell advice alone, 2 a plain spread of incidence angles 0..90 degrees. */
static void run_strategy(int strategy, int n, unsigned long seed, double e[3])
{
    struct eigcal_model lens;
    struct eigcal_lineset ls;
    fake_lens(&lens);
    eigcal_lineset_init(&ls, 640, 480);
    for (int p = 0; p < n; p++) {
        double th = 0.0, az = 0.0;
        if (strategy == 2) {
            th = 90.0 * p / (n - 1);
            az = fmod(137.5 * p, 360.0);
        } else if (p > 0) {
            struct eigcal_capture_advice adv;
            struct eigcal_capture_coverage cov;
            char err[300];
            if (strategy == 0 && eigcal_capture_advise(&ls, 180.0, &adv, err, sizeof err) == 0) {
                th = adv.theta;
                az = adv.azimuth;
            } else {
                eigcal_capture_coverage_count(&ls, 180.0, &cov);
                th = cov.next_theta;
                az = 45.0 * cov.next_sector;
            }
        }
        add_screen(&ls, &lens, th, az, 0.2, seed * 100 + (unsigned long)p, p);
    }
    calibrate(&ls, &lens, e, NULL);
    eigcal_lineset_free(&ls);
}

/* Following the advice for 8 positions is at least as accurate as a plain spread of
 * incidence angles (and better than the cell advice), over 4 noise seeds: the figures are
 * printed (RMS px error per band of theta, mean over seeds). EIGCAL_LONG only. */
static void test_advice_followed_vs_spread(void **state)
{
    const char *names[3] = {"advice (fit)", "advice (cells)", "spread 0-90"};
    double mean[3][3] = {{0}}, worst[3] = {0};
    const int seeds = 4;
    (void)state;
    if (getenv("EIGCAL_LONG") == NULL) {
        skip();
    }
    for (int s = 0; s < 3; s++) {
        for (unsigned long k = 1; k <= (unsigned long)seeds; k++) {
            double e[3];
            run_strategy(s, 8, k, e);
            for (int b = 0; b < 3; b++)
                mean[s][b] += e[b] / seeds;
        }
        worst[s] = fmax(mean[s][0], fmax(mean[s][1], mean[s][2]));
        printf("%-15s 8 positions: RMS px error 0-30 %.4f, 30-60 %.4f, 60-90 %.4f deg\n",
               names[s], mean[s][0], mean[s][1], mean[s][2]);
    }
    assert_true(worst[0] <= worst[2]);
    assert_true(worst[0] <= worst[1]);
}

/* Too early for the fit's advice (no fit: too few lines; a fit but no covariance): the
 * advice is refused with -EINVAL and says which, so that the capture falls back to cells. */
static void test_advise_refuses_without_fit(void **state)
{
    struct eigcal_lineset ls;
    struct eigcal_capture_advice adv;
    char err[256];
    (void)state;
    eigcal_lineset_init(&ls, 640, 480);
    err[0] = '\0';
    assert_int_equal(eigcal_capture_advise(&ls, 180.0, &adv, err, sizeof err), -EINVAL);
    assert_string_equal(err, "no fit yet");
    eigcal_lineset_free(&ls);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_cells_advice_inside_frame),
        cmocka_unit_test(test_position_std_oracle),
        cmocka_unit_test(test_advise_goes_where_the_fit_is_weak),
        cmocka_unit_test(test_advice_followed_vs_spread),
        cmocka_unit_test(test_advise_refuses_without_fit),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
