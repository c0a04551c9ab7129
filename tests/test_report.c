/* Tests of host/report: the plots and text of eigcal-calibrate --report DIR. */
#include <dirent.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cairo.h>

#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <setjmp.h>
#include <cmocka.h>

#include "tmpdir.h"

#include "eigcal/lm.h"
#include "host/io/lines_io.h"
#include "host/calib/report.h"
#include "host/synth/synthlines.h"
#include "testutil.h"

static const char *const files[4] = {"rtheta.png", "coverage.png", "residuals.png", "report.txt"};

/* Remove dir and the files in it (one level), unless EIGCAL_TEST_KEEP is set (then print
 * where the report is, to look at the pictures). */
static void remove_tree(const char *dir)
{
    if (getenv("EIGCAL_TEST_KEEP") != NULL) {
        fprintf(stderr, "report kept in %s\n", dir);
        return;
    }
    tu_remove_tree(dir);
}

/* Read DIR/NAME back as a PNG, check its size, and return the share of pixels that are not
 * the white background. */
static double png_ink(const char *dir, const char *name, int w, int h)
{
    char p[4096];
    cairo_surface_t *s;
    const unsigned char *data;
    int x, y, stride;
    long ink = 0;
    snprintf(p, sizeof p, "%s/%s", dir, name);
    s = cairo_image_surface_create_from_png(p);
    assert_int_equal(cairo_surface_status(s), CAIRO_STATUS_SUCCESS);
    if (w > 0) assert_int_equal(cairo_image_surface_get_width(s), w);
    if (h > 0) assert_int_equal(cairo_image_surface_get_height(s), h);
    w = cairo_image_surface_get_width(s);
    h = cairo_image_surface_get_height(s);
    cairo_surface_flush(s);
    data = cairo_image_surface_get_data(s);
    stride = cairo_image_surface_get_stride(s);
    for (y = 0; y < h; y++)
        for (x = 0; x < w; x++) {
            uint32_t px;
            memcpy(&px, data + (size_t)y * (size_t)stride + 4u * (size_t)x, 4);
            if ((px & 0xffffffu) != 0xffffffu) ink++;
        }
    cairo_surface_destroy(s);
    return (double)ink / ((double)w * (double)h);
}

/* A stereographic lens of degree 2 with small a_k on 640x480, and lines from 4 positions
 * whose screen centres stay within 30 degrees of the axis (so coverage is short of 80). */
struct fixture {
    struct eigcal_model m, m1;
    struct eigcal_lineset ls;
    double cov[25];
    double *rms;
};

static void fixture_make(struct fixture *fx, int positions, double center_max_deg)
{
    struct eigcal_synthlines_options o = eigcal_synthlines_defaults(640, 480);
    char err[256];
    int k;
    assert_int_equal(eigcal_model_init(&fx->m, EIGCAL_PROJ_STEREOGRAPHIC, 150.0, 321.0, 238.0, 150.0), EIGCAL_OK);
    assert_int_equal(eigcal_model_set_degree(&fx->m, 2), EIGCAL_OK);
    fx->m.a[0] = -0.01;
    fx->m.a[1] = 0.001;
    fx->m1 = fx->m;
    assert_int_equal(eigcal_model_set_degree(&fx->m1, 1), EIGCAL_OK);
    fx->m1.f = 151.0;
    o.positions = positions;
    o.theta_center_max_deg = center_max_deg;
    o.lines_per_family = 5;
    assert_int_equal(eigcal_synthlines_make(&fx->m, &o, &fx->ls, err, sizeof err), 0);
    memset(fx->cov, 0, sizeof fx->cov);
    fx->cov[0] = 0.09;
    fx->cov[6] = 0.09;
    fx->cov[12] = 0.04;
    fx->cov[18] = 1e-6;
    fx->cov[24] = 1e-8;
    fx->cov[2 * 5 + 3] = fx->cov[3 * 5 + 2] = -1e-4;
    fx->rms = tu_doubles(fx->ls.nlines);
    for (k = 0; k < fx->ls.nlines; k++) fx->rms[k] = 0.05 + 0.2 * (double)(k % 7) / 7.0;
    fx->rms[3] = 2.5; /* one bad line, for the advice */
}

static void fixture_free(struct fixture *fx)
{
    free(fx->rms);
    eigcal_lineset_free(&fx->ls);
}

static struct eigcal_report_input fixture_input(const struct fixture *fx, const struct eigcal_model *models,
                                                int nmodels)
{
    static const char *const warn[1] = {"test warning: the screen moved at position 2"};
    struct eigcal_report_input in = eigcal_report_input_default();
    in.model = fx->m;
    in.models = models;
    in.nmodels = nmodels;
    in.cov = fx->cov;
    in.lines = eigcal_lineset_view(&fx->ls);
    in.line_rms_px = fx->rms;
    in.width = fx->ls.width;
    in.height = fx->ls.height;
    in.npositions = 4;
    in.iterations = 17;
    in.stop = "converged";
    in.constraints = "cpo";
    in.input = "synthetic";
    in.j[0] = 1e-6;
    in.j[1] = 2e-6;
    in.j[2] = 3e-7;
    in.rms_px = 0.21;
    in.median_px = 0.15;
    in.max_px = 2.9;
    in.warnings = warn;
    in.nwarnings = 1;
    return in;
}

/* The fixture of npos positions (screens 30 degrees off the axis), its report input without
 * extra models, and a fresh folder for the report (its name in dir). */
/* A report case: the fixture of npos positions, its report input and a fresh folder. */
struct report_case {
    struct fixture fx;
    struct eigcal_report_input in;
    char dir[512], err[512];
};

static void report_setup(struct report_case *rc, int npos)
{
    fixture_make(&rc->fx, npos, 30.0);
    rc->in = fixture_input(&rc->fx, NULL, 0);
    tu_make_tmpdir(rc->dir, sizeof rc->dir, "report");
    rc->err[0] = '\0';
}

/* The folder dir removed with its files, and the fixture freed. */
static void fixture_done(struct fixture *fx, const char *dir)
{
    remove_tree(dir);
    fixture_free(fx);
}

static void report_teardown(struct report_case *rc)
{
    fixture_done(&rc->fx, rc->dir);
}

/* Write the report of in into a new temporary folder (its name in dir) and return the text
 * of its report.txt (free it). */
static char *write_report_text(const struct eigcal_report_input *in, char *dir, size_t dirlen)
{
    char p[1024], err[512] = "";
    tu_make_tmpdir(dir, dirlen, "report");
    assert_int_equal(eigcal_report_write(dir, in, err, sizeof err), 0);
    snprintf(p, sizeof p, "%s/report.txt", dir);
    return tu_slurp(p, NULL);
}

/* All four files appear, the PNGs read back at their sizes with real content, the text names
 * every parameter and carries the caller's warning and the derived coverage advice. */
static void test_report_write_all_files(void **state)
{
    struct fixture fx;
    struct eigcal_model models[2];
    struct eigcal_report_input in;
    char dir[512], p[1024], err[512] = "";
    char *txt;
    int k;
    (void)state;
    fixture_make(&fx, 4, 30.0);
    models[0] = fx.m1;
    models[1] = fx.m;
    in = fixture_input(&fx, models, 2);
    tu_make_tmpdir(dir, sizeof dir, "report");
    assert_int_equal(eigcal_report_write(dir, &in, err, sizeof err), 0);
    for (k = 0; k < 4; k++) {
        struct stat st;
        snprintf(p, sizeof p, "%s/%s", dir, files[k]);
        assert_int_equal(stat(p, &st), 0);
        assert_true(st.st_size > 100);
    }
    assert_int_equal(tu_count_entries(dir), 4); /* no temporary file left */
    assert_true(png_ink(dir, "rtheta.png", 1000, 700) > 0.03);
    assert_true(png_ink(dir, "coverage.png", 860, 940) > 0.05);
    assert_true(png_ink(dir, "residuals.png", 1200, 880) > 0.3);
    snprintf(p, sizeof p, "%s/report.txt", dir);
    txt = tu_slurp(p, NULL);
    assert_non_null(strstr(txt, "  u0 "));
    assert_non_null(strstr(txt, "  v0 "));
    assert_non_null(strstr(txt, "  f "));
    assert_non_null(strstr(txt, "  a1 "));
    assert_non_null(strstr(txt, "  a2 "));
    assert_non_null(strstr(txt, "test warning: the screen moved at position 2"));
    assert_non_null(strstr(txt, "no lines beyond"));
    assert_non_null(strstr(txt, "only 4 positions"));
    assert_non_null(strstr(txt, "(worst: line 3, 2.50 px)"));
    assert_non_null(strstr(txt, "rms 0.2100 px, median 0.1500 px, max 2.9000 px"));
    assert_non_null(strstr(txt, "std"));
    free(txt);
    fixture_done(&fx, dir);
}

/* A second write over an existing report replaces the files and still leaves no
 * temporary file. */
static void test_report_write_overwrites_existing(void **state)
{
    struct report_case rc;
    (void)state;
    report_setup(&rc, 4);
    assert_int_equal(eigcal_report_write(rc.dir, &rc.in, rc.err, sizeof rc.err), 0);
    rc.in.cov = NULL;
    assert_int_equal(eigcal_report_write(rc.dir, &rc.in, rc.err, sizeof rc.err), 0);
    assert_int_equal(tu_count_entries(rc.dir), 4);
    assert_true(png_ink(rc.dir, "rtheta.png", 1000, 700) > 0.03);
    report_teardown(&rc);
}

/* A missing folder is created (one level); a path under a regular file fails with a message
 * naming it, and so does a regular file given as the folder. */
static void test_report_write_bad_dir_fails(void **state)
{
    struct report_case rc;
    char sub[1024], file[1024];
    (void)state;
    report_setup(&rc, 3);
    snprintf(sub, sizeof sub, "%s/new", rc.dir);
    assert_int_equal(eigcal_report_write(sub, &rc.in, rc.err, sizeof rc.err), 0);
    assert_int_equal(tu_count_entries(sub), 4);

    snprintf(file, sizeof file, "%s/plain", rc.dir);
    tu_write_file(file, "x\n", 2);
    snprintf(sub, sizeof sub, "%s/plain/report", rc.dir);
    rc.err[0] = '\0';
    assert_int_equal(eigcal_report_write(sub, &rc.in, rc.err, sizeof rc.err), -ENOTDIR);
    assert_non_null(strstr(rc.err, sub));
    rc.err[0] = '\0';
    assert_int_equal(eigcal_report_write(file, &rc.in, rc.err, sizeof rc.err), -ENOTDIR);
    assert_non_null(strstr(rc.err, file));
    assert_non_null(strstr(rc.err, "not a folder"));
    report_teardown(&rc);
}

/* A folder that cannot be written (mode 0555; skipped as root, who may write anyway) fails
 * naming the file and leaves nothing behind. */
static void test_report_write_readonly_dir_fails(void **state)
{
    struct report_case rc;
    (void)state;
    if (geteuid() == 0) {
        skip();
        return;
    }
    report_setup(&rc, 3);
    assert_int_equal(chmod(rc.dir, 0555), 0);
    assert_int_equal(eigcal_report_write(rc.dir, &rc.in, rc.err, sizeof rc.err), -EACCES);
    assert_non_null(strstr(rc.err, rc.dir));
    assert_int_equal(tu_count_entries(rc.dir), 0);
    chmod(rc.dir, 0755);
    report_teardown(&rc);
}

/* Without per-line residuals or statistics the report computes them: exact lines through
 * the true lens fit to well under a millipixel. */
static void test_report_write_computes_residuals(void **state)
{
    struct fixture fx;
    struct eigcal_report_input in;
    char dir[512];
    char *txt, *at;
    double rms = -1.0;
    (void)state;
    fixture_make(&fx, 4, 30.0);
    in = fixture_input(&fx, NULL, 0);
    in.line_rms_px = NULL;
    in.rms_px = in.median_px = in.max_px = -1.0;
    in.theta_max_deg = -1.0;
    txt = write_report_text(&in, dir, sizeof dir);
    at = strstr(txt, "points:       rms ");
    assert_non_null(at);
    assert_int_equal(sscanf(at, "points:       rms %lf", &rms), 1);
    assert_true(rms >= 0.0 && rms < 1e-3);
    assert_null(strstr(txt, "(worst: line"));
    free(txt);
    assert_true(png_ink(dir, "residuals.png", 1200, 880) > 0.3);
    fixture_done(&fx, dir);
}

/* Invalid input (no image size, no lines, bad model) fails with a message and writes
 * nothing. */
static void test_report_write_invalid_input_fails(void **state)
{
    struct report_case rc;
    (void)state;
    report_setup(&rc, 3);
    rc.in.width = 0;
    assert_int_equal(eigcal_report_write(rc.dir, &rc.in, rc.err, sizeof rc.err), -EINVAL);
    assert_non_null(strstr(rc.err, "image size"));
    rc.in = fixture_input(&rc.fx, NULL, 0);
    rc.in.lines.nlines = 0;
    assert_int_equal(eigcal_report_write(rc.dir, &rc.in, rc.err, sizeof rc.err), -EINVAL);
    rc.in = fixture_input(&rc.fx, NULL, 0);
    rc.in.model.f = -1.0;
    assert_int_equal(eigcal_report_write(rc.dir, &rc.in, rc.err, sizeof rc.err), -EINVAL);
    assert_non_null(strstr(rc.err, "model"));
    assert_int_equal(eigcal_report_write(rc.dir, NULL, rc.err, sizeof rc.err), -EINVAL);
    assert_int_equal(tu_count_entries(rc.dir), 0);
    report_teardown(&rc);
}

/* A real fit of the acceptance lens (degree ladder 1..3 with its covariance) over data that
 * reach the rim: the report has no coverage advice and the band is drawn. */
static void test_report_write_real_fit(void **state)
{
    struct tu_lens lens;
    struct eigcal_lineset ls;
    struct eigcal_model models[3];
    struct eigcal_lm_report rep;
    struct eigcal_report_input in;
    struct eigcal_lines L;
    struct eigcal_lm_options o = eigcal_lm_options_default();
    double cov[36], *lw, *ow, *work;
    size_t n;
    char dir[512];
    char *txt;
    int k;
    (void)state;
    tu_lens(0, &lens);
    assert_int_equal(tu_lines(&lens, 0.3, 7, &ls), 0);
    lw = tu_doubles(ls.nlines);
    ow = tu_doubles(ls.northo);
    for (k = 1; k <= 3; k++)
        assert_true(tu_calibrate_weights(&ls, EIGCAL_PROJ_STEREOGRAPHIC, k, EIGCAL_USE_ALL | EIGCAL_USE_PIXEL_WEIGHTS,
                                         &models[k - 1], &rep, lw, ow) == EIGCAL_OK);
    L = eigcal_lineset_view(&ls);
    L.line_weight = lw;
    L.ortho_weight = ow;
    n = eigcal_lm_work_doubles(6, L.nlines);
    work = malloc(n * sizeof *work);
    assert_non_null(work);
    o.use = EIGCAL_USE_ALL | EIGCAL_USE_PIXEL_WEIGHTS;
    assert_int_equal(eigcal_uncertainty(&models[2], &L, &o, &rep, cov, NULL, work, n), EIGCAL_OK);

    in = eigcal_report_input_default();
    in.model = models[2];
    in.models = models;
    in.nmodels = 3;
    in.cov = cov;
    in.lines = L;
    in.width = ls.width;
    in.height = ls.height;
    in.npositions = 10;
    in.iterations = rep.total_iterations;
    in.stop = eigcal_stop_name(rep.stop);
    in.constraints = "cpo";
    in.input = "tu_lens 0, 0.3 px noise";
    for (k = 0; k < 3; k++) in.j[k] = rep.j_final[k];
    txt = write_report_text(&in, dir, sizeof dir);
    assert_null(strstr(txt, "no lines beyond"));
    assert_non_null(strstr(txt, "  a3 "));
    assert_non_null(strstr(txt, "2 std (px)"));
    {
        /* the computed RMS is near the 0.3 px noise (0.3 per axis, about 0.3 across a line) */
        double rms = -1.0;
        char *at = strstr(txt, "points:       rms ");
        assert_non_null(at);
        assert_int_equal(sscanf(at, "points:       rms %lf", &rms), 1);
        assert_true(rms > 0.2 && rms < 0.4);
    }
    free(txt);
    assert_true(png_ink(dir, "rtheta.png", 1000, 700) > 0.03);
    assert_true(png_ink(dir, "coverage.png", 860, 940) > 0.05);
    remove_tree(dir);
    free(work);
    free(lw);
    free(ow);
    eigcal_lineset_free(&ls);
}

/* Lines only on the right of the image, ungrouped: the advice names the empty azimuth
 * sectors and the missing orthogonal pairs, and coverage.png shades the empty side. */
static void test_report_advice_empty_sectors(void **state)
{
    struct fixture fx;
    struct eigcal_lineset half;
    struct eigcal_report_input in;
    char dir[512];
    char *txt;
    int k, i;
    (void)state;
    fixture_make(&fx, 6, 40.0);
    eigcal_lineset_init(&half, fx.ls.width, fx.ls.height);
    for (k = 0; k < fx.ls.nlines; k++) {
        int keep = 1, i0 = fx.ls.line_start[k], i1 = fx.ls.line_start[k + 1];
        for (i = i0; i < i1; i++)
            if (fx.ls.xy[2 * i] < fx.m.u0 + 20.0) keep = 0;
        if (keep) assert_true(eigcal_lineset_add_line(&half, -1, i1 - i0, fx.ls.xy + 2 * i0) >= 0);
    }
    assert_true(half.nlines >= 3);
    in = fixture_input(&fx, NULL, 0);
    in.lines = eigcal_lineset_view(&half);
    in.line_rms_px = NULL;
    in.npositions = 0;
    txt = write_report_text(&in, dir, sizeof dir);
    assert_non_null(strstr(txt, "azimuth sectors have no line points"));
    assert_non_null(strstr(txt, "no orthogonal pairs"));
    assert_null(strstr(txt, "positions:"));
    free(txt);
    assert_true(png_ink(dir, "coverage.png", 860, 940) > 0.05);
    remove_tree(dir);
    eigcal_lineset_free(&half);
    fixture_free(&fx);
}

/* The equisolid 200-degree lens on 1024x1024, whose frame corners lie beyond the valid
 * branch: the report still draws every plot, computes the residuals of the exact lines
 * (near zero) and finds the data reach the rim. */
static void test_report_write_circle_inside_frame(void **state)
{
    struct tu_lens lens;
    struct eigcal_lineset ls;
    struct eigcal_report_input in = eigcal_report_input_default();
    char dir[512];
    char *txt;
    double rms = -1.0;
    (void)state;
    tu_lens(2, &lens);
    assert_int_equal(tu_lines(&lens, 0.0, 3, &ls), 0);
    in.model = lens.model;
    in.lines = eigcal_lineset_view(&ls);
    in.width = ls.width;
    in.height = ls.height;
    txt = write_report_text(&in, dir, sizeof dir);
    assert_null(strstr(txt, "no lines beyond"));
    assert_int_equal(sscanf(strstr(txt, "points:       rms "), "points:       rms %lf", &rms), 1);
    assert_true(rms >= 0.0 && rms < 1e-3);
    free(txt);
    assert_true(png_ink(dir, "rtheta.png", 1000, 700) > 0.03);
    assert_true(png_ink(dir, "coverage.png", 860, 940) > 0.05);
    assert_true(png_ink(dir, "residuals.png", 1200, 1130) > 0.3);
    remove_tree(dir);
    eigcal_lineset_free(&ls);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_report_write_all_files),
        cmocka_unit_test(test_report_write_overwrites_existing),
        cmocka_unit_test(test_report_write_bad_dir_fails),
        cmocka_unit_test(test_report_write_readonly_dir_fails),
        cmocka_unit_test(test_report_write_computes_residuals),
        cmocka_unit_test(test_report_write_invalid_input_fails),
        cmocka_unit_test(test_report_write_real_fit),
        cmocka_unit_test(test_report_write_circle_inside_frame),
        cmocka_unit_test(test_report_advice_empty_sectors),
    };
    int failed = cmocka_run_group_tests(tests, NULL, NULL);
    /* drop cairo's font caches so that a leak checker sees only our own allocations */
    cairo_debug_reset_static_data();
    return failed;
}
