/*
 * test_synth_session.c: the session folders of host/synth/synth_session.h (eigcal-synth).
 */
#include "host/io/calib_io.h"
#include "host/io/png_io.h"
#include "host/io/session.h"
#include "host/synth/effects.h"
#include "host/synth/synth_session.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "support/fsutil.h"
#include "support/tmpdir.h"

/* A small, fast session: 80x60, two positions, one stripe angle. */
static void small_options(struct eigcal_synth_options *o)
{
    eigcal_synth_options_default(o);
    o->positions = 2;
    o->nangles = 1;
    o->angles[0] = 22.5;
    o->render.supersample = 1;
    o->render.clutter = 0;
    o->period_px = 8.0;
}

/* The circle lens puts half its field of view on the circle of 95% of the shorter side. */
static void test_synth_circle_lens_rim(void **state)
{
    static const int projs[] = {EIGCAL_PROJ_STEREOGRAPHIC, EIGCAL_PROJ_EQUIDISTANT,
                                EIGCAL_PROJ_EQUISOLID};
    struct eigcal_model m;
    int k;
    (void)state;
    for (k = 0; k < 3; k++) {
        double t = 0.5 * 190.0 * EIGCAL_PI / 180.0, X[3] = {sin(t), 0.0, cos(t)}, x, y;
        assert_int_equal(eigcal_synth_circle_lens(projs[k], 190.0, 640, 480, &m), 0);
        assert_int_equal(eigcal_model_project(&m, X, &x, &y), EIGCAL_OK);
        assert_true(fabs(hypot(x - m.u0, y - m.v0) - 0.95 * 240.0) < 1e-9);
        assert_true(fabs(m.u0 - 319.5) < 1e-12 && fabs(m.v0 - 239.5) < 1e-12);
    }
    /* a perspective base cannot reach 95 degrees */
    assert_int_equal(eigcal_synth_circle_lens(EIGCAL_PROJ_PERSPECTIVE, 190.0, 640, 480, &m),
                     -EINVAL);
}

/* The default lens scales with the width: f and the offset of the centre. */
static void test_synth_default_lens_scales(void **state)
{
    struct eigcal_model a, b;
    (void)state;
    assert_int_equal(eigcal_synth_default_lens(640, 480, &a), 0);
    assert_int_equal(eigcal_synth_default_lens(1280, 960, &b), 0);
    assert_true(fabs(a.f - 150.0) < 1e-12 && fabs(b.f - 300.0) < 1e-12);
    assert_true(fabs(a.u0 - 321.3) < 1e-12 && fabs(a.v0 - 238.2) < 1e-12);
    assert_true(fabs((b.u0 - 639.5) - 2.0 * (a.u0 - 319.5)) < 1e-12);
    assert_int_equal(a.degree, 2);
}

/* Angles that name the same frame file are refused, distinct ones pass. */
static void test_synth_check_angles(void **state)
{
    const double same[] = {0.0, 22.5, 22.5}, distinct[] = {0.0, 22.5, 90.0, -10.0};
    char err[128];
    (void)state;
    assert_int_equal(eigcal_synth_check_angles(same, 3, err, sizeof err), -EINVAL);
    assert_non_null(strstr(err, "22p5"));
    assert_int_equal(eigcal_synth_check_angles(distinct, 4, err, sizeof err), 0);
}

/* A session is written whole: session.txt lists every frame, the true lens reads back; a
 * second run is refused without force and leaves the folder, with force replaces it. */
static void test_synth_session_write_refuse_force(void **state)
{
    struct eigcal_synth_options o;
    struct eigcal_synth_result res;
    struct eigcal_session sess;
    struct eigcal_model lens;
    static struct eigcal_calib back;
    char dir[512], out[600], path[700], err[512];
    (void)state;
    tu_make_tmpdir(dir, sizeof dir, "synth");
    snprintf(out, sizeof out, "%s/s", dir);
    small_options(&o);
    assert_int_equal(eigcal_synth_default_lens(80, 60, &lens), 0);
    assert_int_equal(eigcal_synth_session_write(out, &lens, 80, 60, &o, &res, err, sizeof err), 0);
    assert_int_equal(res.frames, 6); /* white, black, one stripe frame at 2 positions */
    assert_true(res.theta_deg > 90.0);
    assert_int_equal(tu_count_entries(out), 8); /* 6 frames, session.txt, true_lens.json */
    if (eigcal_session_read(out, &sess, err, sizeof err) != 0)
        fail_msg("%s", err);
    assert_int_equal(sess.nframes, 6);
    eigcal_session_free(&sess);
    snprintf(path, sizeof path, "%s/p001_a22p5.png", out);
    assert_int_equal(access(path, R_OK), 0);
    snprintf(path, sizeof path, "%s/true_lens.json", out);
    assert_int_equal(eigcal_calib_read(path, &back, err, sizeof err), 0);
    assert_true(fabs(back.model.f - lens.f) < 1e-9 && back.width == 80);

    o.positions = 1;
    assert_int_equal(eigcal_synth_session_write(out, &lens, 80, 60, &o, &res, err, sizeof err),
                     -EEXIST);
    assert_non_null(strstr(err, "--force"));
    assert_int_equal(tu_count_entries(out), 8);
    o.force = 1;
    assert_int_equal(eigcal_synth_session_write(out, &lens, 80, 60, &o, &res, err, sizeof err), 0);
    assert_int_equal(res.frames, 3);
    assert_int_equal(tu_count_entries(out), 5);
    assert_int_equal(tu_count_entries(dir), 1); /* no temporary or old folder left */
    tu_remove_tree(dir);
}

/* With colour effects (and no channel chosen) the frames are those of a colour camera: RGB
 * PNGs whose green plane is the frame rendered with the green channel kept, and whose red
 * and blue planes differ from it by the lateral aberration. */
static void test_synth_session_colour_frames(void **state)
{
    struct eigcal_synth_options o;
    struct eigcal_synth_result res;
    struct eigcal_effects fx, fxg;
    struct eigcal_model lens;
    struct eigcal_grayf g = {0, 0, NULL}, ref = {0, 0, NULL}, r = {0, 0, NULL};
    char dir[512], a[600], b[600], pa[700], pb[700], err[512];
    int colour = -1;
    size_t i, n, differ = 0;
    (void)state;
    tu_make_tmpdir(dir, sizeof dir, "synthc");
    snprintf(a, sizeof a, "%s/rgb", dir);
    snprintf(b, sizeof b, "%s/green", dir);
    small_options(&o);
    o.positions = 1;
    assert_int_equal(eigcal_synth_default_lens(80, 60, &lens), 0);
    eigcal_effects_default(&fx);
    assert_int_equal(eigcal_effects_parse(&fx, "chroma=2", err, sizeof err), 0);
    fxg = fx;
    fxg.channel = 1;
    o.render.effects = &fx;
    assert_int_equal(eigcal_synth_session_write(a, &lens, 80, 60, &o, &res, err, sizeof err), 0);
    o.render.effects = &fxg;
    assert_int_equal(eigcal_synth_session_write(b, &lens, 80, 60, &o, &res, err, sizeof err), 0);
    snprintf(pa, sizeof pa, "%s/p000_a22p5.png", a);
    snprintf(pb, sizeof pb, "%s/p000_a22p5.png", b);
    if (eigcal_png_read_channel(pa, 1, &g, &colour, err, sizeof err) != 0) fail_msg("%s", err);
    assert_int_equal(colour, 1);
    if (eigcal_png_read_channel(pb, 1, &ref, &colour, err, sizeof err) != 0) fail_msg("%s", err);
    assert_int_equal(colour, 0); /* a channel chosen: one grey plane, as before */
    if (eigcal_png_read_channel(pa, 0, &r, NULL, err, sizeof err) != 0) fail_msg("%s", err);
    n = (size_t)g.width * (size_t)g.height;
    assert_int_equal(ref.width, g.width);
    for (i = 0; i < n; i++) {
        assert_true(g.data[i] == ref.data[i]);
        differ += fabsf(r.data[i] - g.data[i]) > 2.0f / 255.0f;
    }
    assert_true(differ > n / 50); /* red imaged 2 px out at the rim */
    eigcal_grayf_free(&g);
    eigcal_grayf_free(&ref);
    eigcal_grayf_free(&r);
    tu_remove_tree(dir);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_synth_circle_lens_rim),
        cmocka_unit_test(test_synth_default_lens_scales),
        cmocka_unit_test(test_synth_check_angles),
        cmocka_unit_test(test_synth_session_write_refuse_force),
        cmocka_unit_test(test_synth_session_colour_frames),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
