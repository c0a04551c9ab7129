/* Tests of host/calib_io: the calibration JSON reader, writer and file hash. */
#include <dirent.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <setjmp.h>
#include <cmocka.h>

#include "assert_near.h"
#include "tmpdir.h"

#include "host/io/calib_io.h"

/* A valid calibration to vary in the error tests: body is spliced in after "model". */
#define HEAD_OK "{\"format\": \"eigcal-calibration\", \"version\": 1, " \
                "\"image\": {\"width\": 640, \"height\": 480}, "
#define MODEL_OK "\"model\": {\"projection\": \"stereographic\", \"f0\": 150, \"u0\": 320, " \
                 "\"v0\": 240, \"f\": 146.5, \"a\": [-0.01]}"

/* Parse text as "c.json" and insist it fails with a message holding every keyword. */
static void expect_error(const char *text, const char *kw1, const char *kw2)
{
    static struct eigcal_calib c;
    char err[512];

    err[0] = '\0';
    assert_int_equal(eigcal_calib_parse(text, strlen(text), "c.json", &c, err, sizeof err), -EINVAL);
    if (strncmp(err, "c.json:", 7) != 0 || strstr(err, kw1) == NULL ||
        (kw2 != NULL && strstr(err, kw2) == NULL))
        fail_msg("error \"%s\" lacks \"c.json:\", \"%s\" or \"%s\"", err, kw1,
                 kw2 != NULL ? kw2 : "");
    /* A failed read leaves the init state, not a half-read model. */
    assert_int_equal(c.width, 0);
    assert_int_equal(c.model.degree, 0);
    assert_int_equal(c.has_fit, 0);
}

static void expect_ok(const char *text, struct eigcal_calib *c)
{
    char err[512];
    assert_ok(eigcal_calib_parse(text, strlen(text), "c.json", c, err, sizeof err), err);
}

/* Read tests/data/FILE, failing the test with the reader's message if it does not read. */
static void read_golden(const char *file, struct eigcal_calib *out)
{
    char path[512], err[512];
    tu_data_path(path, sizeof path, file);
    assert_ok(eigcal_calib_read(path, out, err, sizeof err), err);
}

/* The full golden file reads to the values written in it; unknown keys are ignored. */
static void test_read_golden_full(void **state)
{
    static struct eigcal_calib c;

    (void)state;
    read_golden("calib_valid.json", &c);
    assert_int_equal(c.version, EIGCAL_CALIB_VERSION);
    assert_int_equal(c.width, 640);
    assert_int_equal(c.height, 480);
    assert_int_equal(c.model.projection, EIGCAL_PROJ_STEREOGRAPHIC);
    assert_int_equal(c.model.degree, 2);
    assert_true(c.model.f0 == 150.0 && c.model.u0 == 317.875 && c.model.v0 == 239.9);
    assert_true(c.model.f == 146.5 && c.model.a[0] == -0.018 && c.model.a[1] == 0.0093);
    assert_int_equal(c.has_fit, 1);
    assert_string_equal(c.fit.constraints, "cpo");
    assert_int_equal(c.fit.degree, 2);
    assert_int_equal(c.fit.iterations, 14);
    assert_string_equal(c.fit.stop, "converged");
    assert_string_equal(c.fit.weighting, "variance");
    assert_true(c.fit.gamma[0] == 1.5e-3 && c.fit.gamma[1] == 2.0e-2 && c.fit.gamma[2] == 0.25);
    assert_true(c.fit.cost[0] == 1.25e-6 && c.fit.cost[1] == 3.5e-5 && c.fit.cost[2] == 0.0);
    assert_true(c.fit.cost_initial[0] == 0.012 && c.fit.cost_initial[1] == 0.5);
    assert_true(isnan(c.fit.cost_initial[2])); /* null */
    assert_int_equal(c.fit.lines, 120);
    assert_int_equal(c.fit.points, 52000);
    assert_int_equal(c.fit.groups, 8);
    assert_int_equal(c.fit.ortho_pairs, 4);
    assert_int_equal(c.fit.rejected_lines, 3);
    assert_int_equal(c.has_std, 1);
    assert_true(c.std.u0 == 0.21 && c.std.v0 == 0.19 && c.std.f == 0.35);
    assert_true(c.std.a[0] == 0.0004 && isnan(c.std.a[1]));
    assert_int_equal(c.has_coverage, 1);
    assert_true(c.coverage.theta_min_deg == 2.5 && c.coverage.theta_max_deg == 96.0);
    assert_true(c.coverage.valid_theta_max_deg == 112.5 && c.coverage.valid_r_max == 401.25);
    assert_int_equal(c.has_residuals, 1);
    assert_true(c.residuals.rms_px == 0.12 && c.residuals.median_px == 0.09);
    assert_true(c.residuals.max_px == 0.61 && c.residuals.rms_rad == 0.0008);
    assert_int_equal(c.n_r_theta, 3);
    assert_true(c.r_theta[1][0] == 10.0 && c.r_theta[1][1] == 25.5 && c.r_theta[1][2] == 0.01);
    assert_true(isnan(c.r_theta[2][2]));
    assert_int_equal(c.nwarnings, 2);
    assert_string_equal(c.warnings[0], "few lines near the image corners");
    assert_string_equal(c.warnings[1], "J3 not used: \"no ortho pairs\"");
    assert_string_equal(c.tool, "eigcal-calibrate 0.1.0");
    assert_string_equal(c.input, "session/lines.txt");
}

/* The contract alone (format, image, model without "a" or version) is a complete file. */
static void test_read_golden_minimal(void **state)
{
    static struct eigcal_calib c;

    (void)state;
    read_golden("calib_minimal.json", &c);
    assert_int_equal(c.width, 1280);
    assert_int_equal(c.height, 800);
    assert_int_equal(c.model.projection, EIGCAL_PROJ_EQUIDISTANT);
    assert_int_equal(c.model.degree, 0);
    assert_true(c.model.f0 == 300.0 && c.model.u0 == 640.5 && c.model.v0 == 399.5);
    assert_true(c.model.f == 410.0);
    assert_int_equal(c.has_fit + c.has_std + c.has_coverage + c.has_residuals, 0);
    assert_int_equal(c.n_r_theta, 0);
    assert_int_equal(c.nwarnings, 0);
    assert_int_equal(c.fit.lines, -1);
    assert_string_equal(c.tool, "");
}

/* The writer's text for the full golden file is the canonical golden text (layout, key
 * order, 17-digit reals, nulls for NaN, unknown keys dropped). */
static void test_format_golden_canonical(void **state)
{
    static struct eigcal_calib c;
    char path[512], err[512], *got, *want;
    size_t len;

    (void)state;
    tu_data_path(path, sizeof path, "calib_valid.json");
    assert_int_equal(eigcal_calib_read(path, &c, err, sizeof err), 0);
    assert_int_equal(eigcal_calib_format(&c, &got, err, sizeof err), 0);
    tu_data_path(path, sizeof path, "calib_canonical.json");
    want = tu_slurp(path, &len);
    assert_non_null(strstr(got, "\"format\": \"" EIGCAL_CALIB_FORMAT "\""));
    assert_string_equal(got, want);
    free(got);
    free(want);
}

/* Every field survives write -> read through a real file bit for bit; no temporary is left. */
static void test_write_read_roundtrip(void **state)
{
    static struct eigcal_calib c, back;
    char dir[512], path[600], err[512];
    int i, k;

    (void)state;
    eigcal_calib_init(&c);
    c.width = 1920;
    c.height = 1080;
    assert_int_equal(eigcal_model_init(&c.model, EIGCAL_PROJ_EQUISOLID, 400.0, 959.5 + 1.0 / 3.0,
                                       539.5 - 1e-9, 512.0 / 7.0),
                     EIGCAL_OK);
    assert_int_equal(eigcal_model_set_degree(&c.model, EIGCAL_MAX_DEGREE), EIGCAL_OK);
    for (k = 0; k < EIGCAL_MAX_DEGREE; k++)
        c.model.a[k] = (k % 2 ? -1.0 : 1.0) * pow(0.1, (double)k) / 3.0;
    c.has_fit = c.has_std = c.has_coverage = c.has_residuals = 1;
    strcpy(c.fit.constraints, "cp");
    c.fit.degree = EIGCAL_MAX_DEGREE;
    c.fit.iterations = 0;
    strcpy(c.fit.stop, "max_iterations");
    strcpy(c.fit.weighting, "fixed");
    for (k = 0; k < 3; k++) {
        c.fit.gamma[k] = 1.0 / (k + 3.0);
        c.fit.cost[k] = 1e-300 * (k + 1);
        c.fit.cost_initial[k] = 0.1 * (k + 1);
    }
    c.fit.lines = 7;
    c.fit.points = 2000000;
    c.fit.groups = c.fit.ortho_pairs = c.fit.rejected_lines = 0;
    c.std.u0 = 0.1;
    c.std.v0 = NAN; /* could not be estimated: written as null */
    c.std.f = 2.2250738585072014e-308;
    for (k = 0; k < EIGCAL_MAX_DEGREE; k++)
        c.std.a[k] = k * 1e-5;
    /* theta_min_deg, theta_max_deg, valid_theta_max_deg, valid_r_max */
    c.coverage = (struct eigcal_calib_coverage){0.0, 101.23456789012345, 120.0, 1e3};
    /* rms_px, median_px, max_px, rms_rad */
    c.residuals = (struct eigcal_calib_residuals){0.3, 0.2, 4.0, 1e-4};
    c.n_r_theta = EIGCAL_CALIB_MAX_RTHETA;
    for (i = 0; i < c.n_r_theta; i++) {
        c.r_theta[i][0] = i * 0.3;
        c.r_theta[i][1] = sin(i * 0.01) * 700.0;
        c.r_theta[i][2] = i == 5 ? (double)NAN : i * 1e-3;
    }
    for (i = 0; i < EIGCAL_CALIB_MAX_WARNINGS; i++)
        assert_int_equal(eigcal_calib_add_warning(&c, "warning %d: \"quoted\" \\ \xc3\xa9", i), 0);
    strcpy(c.tool, "eigcal-calibrate 0.1.0");
    strcpy(c.input, "/data/caméra 1/session");

    tu_make_tmpdir(dir, sizeof dir, "calib");
    snprintf(path, sizeof path, "%s/calib.json", dir);
    if (eigcal_calib_write(path, &c, err, sizeof err) != 0)
        fail_msg("%s", err);
    assert_int_equal(tu_count_entries(dir), 1);
    if (eigcal_calib_read(path, &back, err, sizeof err) != 0)
        fail_msg("%s", err);
    assert_int_equal(back.width, 1920);
    assert_int_equal(back.height, 1080);
    assert_memory_equal(&back.model, &c.model, sizeof c.model);
    assert_memory_equal(&back.fit, &c.fit, sizeof c.fit);
    assert_true(back.std.u0 == c.std.u0 && isnan(back.std.v0) && back.std.f == c.std.f);
    assert_memory_equal(back.std.a, c.std.a, sizeof c.std.a);
    assert_memory_equal(&back.coverage, &c.coverage, sizeof c.coverage);
    assert_memory_equal(&back.residuals, &c.residuals, sizeof c.residuals);
    assert_int_equal(back.n_r_theta, c.n_r_theta);
    for (i = 0; i < c.n_r_theta; i++)
        for (k = 0; k < 3; k++)
            assert_true(back.r_theta[i][k] == c.r_theta[i][k] ||
                        (isnan(back.r_theta[i][k]) && isnan(c.r_theta[i][k])));
    assert_int_equal(back.nwarnings, EIGCAL_CALIB_MAX_WARNINGS);
    for (i = 0; i < c.nwarnings; i++)
        assert_string_equal(back.warnings[i], c.warnings[i]);
    assert_string_equal(back.tool, c.tool);
    assert_string_equal(back.input, c.input);
    tu_remove_tmpdir(dir);
}

/* An invalid model is refused by the writer and nothing is created. */
static void test_write_invalid_model_refused(void **state)
{
    static struct eigcal_calib c;
    char dir[512], path[600], err[512];

    (void)state;
    eigcal_calib_init(&c);
    c.width = 640;
    c.height = 480;
    assert_int_equal(eigcal_model_init(&c.model, EIGCAL_PROJ_STEREOGRAPHIC, 150, 320, 240, 150),
                     EIGCAL_OK);
    tu_make_tmpdir(dir, sizeof dir, "calib");
    snprintf(path, sizeof path, "%s/calib.json", dir);
    c.model.f = -1.0;
    assert_int_equal(eigcal_calib_write(path, &c, err, sizeof err), -EINVAL);
    assert_non_null(strstr(err, "model"));
    c.model.f = 150.0;
    c.model.u0 = NAN;
    assert_int_equal(eigcal_calib_write(path, &c, err, sizeof err), -EINVAL);
    assert_non_null(strstr(err, "non-finite"));
    c.model.u0 = 320.0;
    c.height = 0;
    assert_int_equal(eigcal_calib_write(path, &c, err, sizeof err), -EINVAL);
    assert_non_null(strstr(err, "positive"));
    assert_int_equal(tu_count_entries(dir), 0);
    /* and the repaired one is written */
    c.height = 480;
    assert_int_equal(eigcal_calib_write(path, &c, err, sizeof err), 0);
    assert_int_equal(tu_count_entries(dir), 1);
    tu_remove_tmpdir(dir);
}

/* Not a calibration file: bad JSON (with line:column), wrong top level, format, version. */
static void test_read_bad_format_and_version(void **state)
{
    (void)state;
    expect_error("{\"format\": \"eigcal-calibration\",\n \"image\": }", "c.json:2:", "JSON");
    expect_error("[1, 2]", "top level", NULL);
    expect_error("{\"image\": {}}", "no \"format\"", NULL);
    expect_error("{\"format\": \"eigcal-lines\"}", "\"eigcal-lines\"", "not an eigcal");
    expect_error("{\"format\": 3}", "not a string", NULL);
    expect_error(HEAD_OK MODEL_OK ", \"version\": 2}", "JSON", "duplicate");
    expect_error("{\"format\": \"eigcal-calibration\", \"version\": 2, "
                 "\"image\": {\"width\": 640, \"height\": 480}, " MODEL_OK "}",
                 "version 2 is newer", "update eigcal");
    expect_error("{\"format\": \"eigcal-calibration\", \"version\": 0}", "version 0", NULL);
    expect_error("{\"format\": \"eigcal-calibration\", \"version\": \"1\"}", "version must be",
                 NULL);
    expect_error(HEAD_OK MODEL_OK "} trailing", "JSON", NULL);
}

/* The image section: missing, not an object, non-positive or non-integer sizes. */
static void test_read_bad_image(void **state)
{
    (void)state;
    expect_error("{\"format\": \"eigcal-calibration\", " MODEL_OK "}", "no \"image\"", NULL);
    expect_error("{\"format\": \"eigcal-calibration\", \"image\": [640, 480]}", "image must be",
                 NULL);
    expect_error("{\"format\": \"eigcal-calibration\", \"image\": {\"height\": 480}}",
                 "image.width is missing", NULL);
    expect_error("{\"format\": \"eigcal-calibration\", \"image\": {\"width\": 0, \"height\": 4}}",
                 "image.width must be a positive integer", NULL);
    expect_error("{\"format\": \"eigcal-calibration\", "
                 "\"image\": {\"width\": 640, \"height\": 480.5}}",
                 "image.height must be a positive integer", NULL);
    expect_error("{\"format\": \"eigcal-calibration\", "
                 "\"image\": {\"width\": 99999999999, \"height\": 480}}",
                 "image.width", NULL);
}

#define M(body) HEAD_OK "\"model\": {" body "}}"
#define P "\"projection\": \"stereographic\", "

/* The model: every key checked, naming the key; degree limit; unknown projection. */
static void test_read_bad_model(void **state)
{
    char big[1024];
    int k;

    (void)state;
    expect_error(HEAD_OK "\"x\": 1}", "no \"model\"", NULL);
    expect_error(HEAD_OK "\"model\": [1]}", "model must be an object", NULL);
    expect_error(M("\"f0\": 150, \"u0\": 1, \"v0\": 1, \"f\": 1"), "model.projection is missing",
                 NULL);
    expect_error(M("\"projection\": \"fisheye\", \"f0\": 150, \"u0\": 1, \"v0\": 1, \"f\": 1"),
                 "\"fisheye\" is unknown", "equidistant");
    expect_error(M("\"projection\": 1"), "model.projection must be a string", NULL);
    expect_error(M(P "\"u0\": 1, \"v0\": 1, \"f\": 1"), "model.f0 is missing", NULL);
    expect_error(M(P "\"f0\": \"150\", \"u0\": 1, \"v0\": 1, \"f\": 1"),
                 "model.f0 must be a positive number", NULL);
    expect_error(M(P "\"f0\": 150, \"u0\": 1, \"v0\": 1, \"f\": -146.5"),
                 "model.f must be a positive number", NULL);
    expect_error(M(P "\"f0\": 150, \"u0\": 1, \"v0\": 1, \"f\": 0"),
                 "model.f must be a positive number", NULL);
    expect_error(M(P "\"f0\": 150, \"u0\": null, \"v0\": 1, \"f\": 1"),
                 "model.u0 must be a finite number", NULL);
    expect_error(M(P "\"f0\": 150, \"u0\": 1, \"f\": 1"), "model.v0 is missing", NULL);
    expect_error(M(P "\"f0\": 150, \"u0\": 1, \"v0\": 1, \"f\": 1, \"a\": 0.1"),
                 "model.a must be an array", NULL);
    expect_error(M(P "\"f0\": 150, \"u0\": 1, \"v0\": 1, \"f\": 1, \"a\": [0.1, \"x\"]"),
                 "model.a[1] must be a finite number", NULL);
    /* JSON cannot hold 1e400: jansson refuses the overflow as a syntax error */
    expect_error(M(P "\"f0\": 150, \"u0\": 1e400, \"v0\": 1, \"f\": 1"), "JSON", NULL);
    /* degree EIGCAL_MAX_DEGREE + 1 */
    k = snprintf(big, sizeof big, "%s", M(P "\"f0\": 150, \"u0\": 1, \"v0\": 1, \"f\": 1, \"a\": ["));
    big[k - 2] = '\0'; /* cut the closing "}}" of M() */
    for (k = 0; k <= EIGCAL_MAX_DEGREE; k++)
        strcat(big, k == 0 ? "0" : ", 0");
    strcat(big, "]}}");
    expect_error(big, "degree too high", "14 coefficients");
}

/* Optional sections: wrong types and values are errors naming the key. */
static void test_read_bad_optional_sections(void **state)
{
    (void)state;
    expect_error(HEAD_OK MODEL_OK ", \"fit\": 3}", "fit must be an object", NULL);
    expect_error(HEAD_OK MODEL_OK ", \"fit\": {\"degree\": -1}}", "fit.degree", "non-negative");
    expect_error(HEAD_OK MODEL_OK ", \"fit\": {\"lines\": 2.5}}", "fit.lines", NULL);
    expect_error(HEAD_OK MODEL_OK ", \"fit\": {\"stop\": 1}}", "fit.stop must be a string", NULL);
    expect_error(HEAD_OK MODEL_OK ", \"fit\": {\"gamma\": [1, 2]}}", "fit.gamma", "3 numbers");
    expect_error(HEAD_OK MODEL_OK ", \"fit\": {\"cost\": {\"J1\": -1}}}", "fit.cost.J1",
                 "non-negative");
    expect_error(HEAD_OK MODEL_OK ", \"fit\": {\"cost_initial\": [1]}}", "fit.cost_initial",
                 NULL);
    expect_error(HEAD_OK MODEL_OK ", \"std\": {\"a\": [0.1, 0.2]}}", "std.a has 2 entries",
                 "model.a has 1");
    expect_error(HEAD_OK MODEL_OK ", \"std\": {\"f\": -0.1}}", "std.f", NULL);
    expect_error(HEAD_OK MODEL_OK ", \"coverage\": {\"theta_max_deg\": \"90\"}}",
                 "coverage.theta_max_deg", NULL);
    expect_error(HEAD_OK MODEL_OK ", \"residuals\": {\"rms_px\": -3}}", "residuals.rms_px",
                 NULL);
    expect_error(HEAD_OK MODEL_OK ", \"r_theta\": [[0, 0, 0], [1, 2]]}", "r_theta[1]", NULL);
    expect_error(HEAD_OK MODEL_OK ", \"r_theta\": {}}", "r_theta must be an array", NULL);
    expect_error(HEAD_OK MODEL_OK ", \"r_theta\": [[0, \"a\", 0]]}", "r_theta[0][1]", NULL);
    expect_error(HEAD_OK MODEL_OK ", \"r_theta\": [[0, 0, 0, 0]]}", "r_theta[0]", NULL);
    expect_error(HEAD_OK MODEL_OK ", \"std_resampled\": {\"u0\": -1}}", "std_resampled.u0", NULL);
    expect_error(HEAD_OK MODEL_OK ", \"consistency\": {\"J3\": 4}}", "consistency.J3", NULL);
    expect_error(HEAD_OK MODEL_OK ", \"bow\": {\"positions\": [{\"position\": \"3\"}]}}",
                 "bow.positions[0].position", NULL);
    expect_error(HEAD_OK MODEL_OK ", \"warnings\": [\"a\", 2]}", "warnings[1]", NULL);
    expect_error(HEAD_OK MODEL_OK ", \"tool\": 1}", "tool must be a string", NULL);
}

/* The sections of the diagnostics: 5-column r_theta rows (null and booleans) beside old
 * 3-column ones, std_resampled, resampled, consistency, bow and the fit's ortho fields. */
static void test_read_diagnostics(void **state)
{
    static struct eigcal_calib c;
    char err[512];
    const char *text = HEAD_OK MODEL_OK ", \"fit\": {\"ortho\": \"common-skew\", \"skew_deg\": 0.19, "
                       "\"skew_se_deg\": 0.015}, \"std_resampled\": {\"u0\": 0.3, \"v0\": null, \"f\": 0.4, "
                       "\"a\": [null]}, \"resampled\": {\"unit\": \"position\", \"n\": 15, \"failed\": 0}, "
                       "\"consistency\": {\"sigma_px\": 0.16, \"J3\": {\"cost\": 2000, \"dof\": 15, "
                       "\"leverage\": 3.5, \"expected\": 11.5, \"ratio\": 174}}, "
                       "\"bow\": {\"positions\": [{\"position\": 3, \"bow_px\": -0.13, \"se_px\": 0.04, "
                       "\"rms_px\": 0.44, \"z\": 20.8}]}, "
                       "\"r_theta\": [[0, 0, 0], [10, 58.5, 0.05, null, false], [90, 501, 0.9, 1.0, true]]}";
    (void)state;
    assert_int_equal(eigcal_calib_parse(text, strlen(text), "d.json", &c, err, sizeof err), 0);
    assert_string_equal(c.fit.ortho, "common-skew");
    assert_true(c.fit.skew_deg == 0.19 && c.fit.skew_se_deg == 0.015);
    assert_true(c.has_std_resampled && c.std_resampled.u0 == 0.3 && isnan(c.std_resampled.v0));
    assert_true(isnan(c.std_resampled.a[0]));
    assert_true(c.has_resampled && c.resampled.n == 15 && c.resampled.failed == 0);
    assert_string_equal(c.resampled.unit, "position");
    assert_true(c.has_consistency && !c.consistency.used[0] && c.consistency.used[2]);
    assert_true(c.consistency.ratio[2] == 174.0 && c.consistency.sigma_px == 0.16);
    assert_int_equal(c.nbow, 1);
    assert_true(c.bow[0].position == 3 && c.bow[0].z == 20.8);
    assert_int_equal(c.n_r_theta, 3);
    assert_int_equal(c.r_theta_columns, 5);
    assert_true(isnan(c.r_theta[0][3]) && isnan(c.r_theta[0][4]));   /* the old row */
    assert_true(isnan(c.r_theta[1][3]) && c.r_theta[1][4] == 0.0);
    assert_true(c.r_theta[2][3] == 1.0 && c.r_theta[2][4] == 1.0);
    /* an old file: 3 columns, and written back with 3 */
    {
        char *out;
        const char *old = HEAD_OK MODEL_OK ", \"r_theta\": [[0, 0, 0], [10, 58.5, null]]}";
        assert_int_equal(eigcal_calib_parse(old, strlen(old), "o.json", &c, err, sizeof err), 0);
        assert_int_equal(c.r_theta_columns, 3);
        assert_true(isnan(c.r_theta[1][2]) && isnan(c.r_theta[1][3]));
        assert_int_equal(eigcal_calib_format(&c, &out, err, sizeof err), 0);
        assert_null(strstr(out, "std_resampled"));
        assert_non_null(strstr(out, "null\n    ]"));
        free(out);
    }
}

/* More r_theta rows than the table holds is an error; more warnings are dropped; long
 * strings are cut to their field. */
static void test_read_limits(void **state)
{
    static struct eigcal_calib c;
    size_t cap = 64 * 1024, n;
    char *t = malloc(cap);
    int i;

    (void)state;
    assert_non_null(t);
    n = (size_t)snprintf(t, cap, "%s%s, \"r_theta\": [", HEAD_OK, MODEL_OK);
    for (i = 0; i <= EIGCAL_CALIB_MAX_RTHETA; i++)
        n += (size_t)snprintf(t + n, cap - n, "%s[%d, 1, 0]", i ? ", " : "", i);
    snprintf(t + n, cap - n, "]}");
    expect_error(t, "401 rows", "at most 400");

    n = (size_t)snprintf(t, cap, "%s%s, \"warnings\": [", HEAD_OK, MODEL_OK);
    for (i = 0; i < 70; i++)
        n += (size_t)snprintf(t + n, cap - n, "%s\"w%d\"", i ? ", " : "", i);
    n += (size_t)snprintf(t + n, cap - n, "], \"tool\": \"");
    for (i = 0; i < 100; i++)
        t[n++] = 'x';
    snprintf(t + n, cap - n, "\"}");
    expect_ok(t, &c);
    assert_int_equal(c.nwarnings, EIGCAL_CALIB_MAX_WARNINGS);
    assert_string_equal(c.warnings[63], "w63");
    assert_int_equal(strlen(c.tool), sizeof c.tool - 1);
    free(t);
}

/* add_warning keeps at most EIGCAL_CALIB_MAX_WARNINGS, each cut to WARNING_LEN - 1 bytes. */
static void test_add_warning_limits(void **state)
{
    static struct eigcal_calib c;
    char longw[2000];
    int i;

    (void)state;
    eigcal_calib_init(&c);
    memset(longw, 'y', sizeof longw - 1);
    longw[sizeof longw - 1] = '\0';
    assert_int_equal(eigcal_calib_add_warning(&c, "%s", longw), 0);
    assert_int_equal(strlen(c.warnings[0]), EIGCAL_CALIB_WARNING_LEN - 1);
    for (i = 1; i < EIGCAL_CALIB_MAX_WARNINGS; i++)
        assert_int_equal(eigcal_calib_add_warning(&c, "w%d", i), 0);
    assert_int_equal(eigcal_calib_add_warning(&c, "one too many"), -ENOSPC);
    assert_int_equal(c.nwarnings, EIGCAL_CALIB_MAX_WARNINGS);
    assert_string_equal(c.warnings[EIGCAL_CALIB_MAX_WARNINGS - 1], "w63");
}

/* A missing file is reported with its path. */
static void test_read_missing_file(void **state)
{
    static struct eigcal_calib c;
    char err[512];

    (void)state;
    assert_int_equal(eigcal_calib_read("/nonexistent/eigcal/calib.json", &c, err, sizeof err),
                     -ENOENT);
    assert_non_null(strstr(err, "/nonexistent/eigcal/calib.json"));
    assert_non_null(strstr(err, "No such file"));
}

/* Calibration files are capped at EIGCAL_CALIB_MAX_BYTES before jansson sees them (it needs
 * about 20 times the text): a valid file padded past the limit with blanks is refused from
 * its size, in memory and on disk, naming the size and the limit; so are a device
 * (/dev/zero would be read forever) and a directory. The same file at the limit reads. */
static void test_read_size_limit(void **state)
{
    static struct eigcal_calib c;
    const char *json = "{\"format\": \"eigcal-calibration\", \"image\": {\"width\": 64, "
                       "\"height\": 48}, \"model\": {\"projection\": \"stereographic\", "
                       "\"f0\": 150, \"u0\": 32, \"v0\": 24, \"f\": 150}}";
    size_t n = EIGCAL_CALIB_MAX_BYTES, k = strlen(json);
    char dir[512], path[600], err[512], want[200];
    char *text = malloc(n + 1);
    FILE *f;

    (void)state;
    assert_non_null(text);
    memset(text, ' ', n + 1);
    memcpy(text, json, k);
    assert_int_equal(eigcal_calib_parse(text, n, "at-limit", &c, err, sizeof err), 0);
    assert_int_equal(c.width, 64);
    assert_int_equal(eigcal_calib_parse(text, n + 1, "big", &c, err, sizeof err), -EINVAL);
    snprintf(want, sizeof want, "big is %zu bytes, more than the limit of %zu bytes", n + 1, n);
    assert_non_null(strstr(err, want));
    tu_make_tmpdir(dir, sizeof dir, "calib");
    snprintf(path, sizeof path, "%s/big.json", dir);
    f = fopen(path, "wb");
    assert_non_null(f);
    assert_int_equal(fwrite(text, 1, n + 1, f), n + 1);
    assert_int_equal(fclose(f), 0);
    free(text);
    assert_int_equal(eigcal_calib_read(path, &c, err, sizeof err), -EFBIG);
    assert_non_null(strstr(err, path));
    assert_non_null(strstr(err, "is 1048577 bytes, more than the limit of 1048576 bytes for a "
                                "calibration file"));
    assert_int_equal(c.width, 0);
    unlink(path);
    assert_int_equal(eigcal_calib_read("/dev/zero", &c, err, sizeof err), -ENODEV);
    assert_non_null(strstr(err, "/dev/zero is a device, not a calibration file"));
    assert_int_equal(eigcal_calib_read(dir, &c, err, sizeof err), -EISDIR);
    assert_non_null(strstr(err, "is a directory, not a calibration file"));
    tu_remove_tmpdir(dir);
}

/* FNV-1a 64 matches the published test vectors; the file hash equals the buffer hash. */
static void test_hash_known_values(void **state)
{
    char path[512];
    uint64_t h = 0;
    char *text;
    size_t len;

    (void)state;
    assert_true(eigcal_calib_hash_bytes("", 0) == UINT64_C(0xcbf29ce484222325));
    assert_true(eigcal_calib_hash_bytes("a", 1) == UINT64_C(0xaf63dc4c8601ec8c));
    assert_true(eigcal_calib_hash_bytes("foobar", 6) == UINT64_C(0x85944171f73967e8));
    tu_data_path(path, sizeof path, "calib_valid.json");
    assert_int_equal(eigcal_calib_hash_file(path, &h), 0);
    text = tu_slurp(path, &len);
    assert_true(h == eigcal_calib_hash_bytes(text, len));
    free(text);
    assert_true(eigcal_calib_hash_file("/nonexistent/x.json", &h) < 0);
    assert_int_equal(eigcal_calib_hash_file("/dev/zero", &h), -ENODEV); /* not hashed for ever */
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_read_golden_full),
        cmocka_unit_test(test_read_golden_minimal),
        cmocka_unit_test(test_format_golden_canonical),
        cmocka_unit_test(test_write_read_roundtrip),
        cmocka_unit_test(test_write_invalid_model_refused),
        cmocka_unit_test(test_read_bad_format_and_version),
        cmocka_unit_test(test_read_bad_image),
        cmocka_unit_test(test_read_bad_model),
        cmocka_unit_test(test_read_bad_optional_sections),
        cmocka_unit_test(test_read_limits),
        cmocka_unit_test(test_read_diagnostics),
        cmocka_unit_test(test_add_warning_limits),
        cmocka_unit_test(test_read_missing_file),
        cmocka_unit_test(test_read_size_limit),
        cmocka_unit_test(test_hash_known_values),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
