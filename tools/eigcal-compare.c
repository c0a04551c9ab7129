/* eigcal-compare: how far two calibrations of one camera differ in the image
 * (host/calib/validate.h). */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "host/calib/tool.h"
#include "host/calib/validate.h"
#include "host/util/cli.h"

#define TOOL "eigcal-compare"
#define VERSION_STRING "eigcal-compare 0.1.0"

static void usage(FILE *f)
{
    fprintf(f,
            "usage: " TOOL " A.json B.json [options]\n"
            "The difference of two calibrations of one camera (two sessions, or a camera against\n"
            "its golden unit) over their common valid field: on a grid over the image, each pixel\n"
            "valid in A is unprojected with A and projected with B, and the pixel distance taken;\n"
            "the same from B to A. Counted where the ray is inside both models' valid theta\n"
            "range and lands in the image. Reported as RMS and max px per theta band (0-30,\n"
            "30-60, 60-90, then every 10 degrees) and overall, with the principal points'\n"
            "difference and r_B(theta) - r_A(theta).\n"
            "options:\n"
            "  --max-px PX       fail (exit 1) when the largest difference exceeds PX\n"
            "  --theta-max DEG   compare only rays up to DEG from the axis\n"
            "  --covered-only    compare only up to the theta the calibrations' data covered\n"
            "                    (the smaller; a file that records no coverage is ignored)\n"
            "  --step PX         grid spacing (default: about 160 samples across the image)\n"
            "  --json FILE       write every number as JSON\n"
            "  --report DIR      write rdiff.png (r difference against theta) and map.png (the\n"
            "                    difference over the image) into DIR (created if missing)\n"
            "  -q, --quiet       accepted by every tool (this one prints only its results)\n"
            "  -h, --help        this help\n"
            "  --version         the version\n"
            "The last line of the output is the verdict: PASS, FAIL or none (no --max-px).\n"
            "Exit status: 0 pass (or no threshold), 1 fail or bad input, 2 usage error.\n");
}

enum { OPT_MAX_PX, OPT_THETA_MAX, OPT_STEP, OPT_COVERED_ONLY, OPT_OUTPUT };

static const struct eigcal_cli_option options[] = {
    {"--max-px", NULL, 1, OPT_MAX_PX, NULL},
    {"--theta-max", NULL, 1, OPT_THETA_MAX, NULL},
    {"--step", NULL, 1, OPT_STEP, NULL},
    {"--covered-only", NULL, 0, OPT_COVERED_ONLY, NULL},
    EIGCAL_TOOL_OUTPUT_OPTIONS(OPT_OUTPUT),
    {NULL, NULL, 0, 0, NULL}};

/* The command line. */
struct request {
    int covered;
    struct eigcal_compare_options o;
    struct eigcal_validate_meta meta;
    const char *files[2], *json, *report;
};

/* One option into the request (user). */
static int take(void *user, int i, const char *arg, const char *v)
{
    struct request *q = user;
    long s;
    switch (i) {
    case OPT_MAX_PX:
        if (eigcal_cli_parse_double(v, &q->meta.max_px) != 0 || !(q->meta.max_px > 0.0))
            return eigcal_cli_usage_errorf(TOOL, "--max-px needs a positive number of px, not '%s'", v ? v : "");
        break;
    case OPT_THETA_MAX:
        if (eigcal_cli_parse_double_range(v, 1e-6, 180.0, &q->o.theta_max_deg) != 0)
            return eigcal_cli_usage_errorf(TOOL, "--theta-max needs degrees in (0, 180], not '%s'", v ? v : "");
        break;
    case OPT_STEP:
        if (eigcal_cli_parse_long(v, 1, 4096, &s) != 0)
            return eigcal_cli_usage_errorf(TOOL, "--step needs a whole number of px in 1..4096, not '%s'", v ? v : "");
        q->o.step = (int)s;
        break;
    case OPT_COVERED_ONLY:
        q->covered = 1;
        break;
    case OPT_OUTPUT:
        if (eigcal_tool_output_option(TOOL, arg, v, &q->json, &q->report)) return 2;
        break;
    }
    return 0;
}

int main(int argc, char **argv)
{
    static struct eigcal_calib ca, cb;
    struct request q = {.files = {NULL, NULL}, .json = NULL, .report = NULL, .covered = 0,
                        .meta = eigcal_validate_meta_default()};
    struct eigcal_compare_result c;
    struct eigcal_cli cli;
    char err[4200], why[256], plots[2][EIGCAL_TOOL_PATH_LEN];
    const char *pa, *pb;
    int k, verdict, rc;

    q.o = eigcal_compare_options_default();
    eigcal_cli_init(&cli, TOOL, argc, argv, options, usage);
    eigcal_cli_operands(&cli, q.files, 2, "more than two calibration files given",
                        "give two calibration files, A and B");
    if ((rc = eigcal_cli_parse(&cli, take, &q)) >= 0)
        return rc;
    pa = q.files[0];
    pb = q.files[1];

    if (eigcal_tool_check_outputs(TOOL, q.json, q.report) != 0 ||
        eigcal_tool_read_calib(TOOL, pa, &ca) != 0 || eigcal_tool_read_calib(TOOL, pb, &cb) != 0)
        return 1;
    if (ca.width != cb.width || ca.height != cb.height) {
        fprintf(stderr, TOOL ": error: %s is for a %dx%d image and %s for %dx%d: compare calibrations of one "
                "camera mode\n", pa, ca.width, ca.height, pb, cb.width, cb.height);
        return 1;
    }
    if (q.covered) {
        /* A golden unit's file may hold only the model: the other file's coverage then
         * decides; with neither, the helper says what is missing. */
        double ta = HUGE_VAL, tb = HUGE_VAL, t;
        int ha = ca.has_coverage && isfinite(ca.coverage.theta_max_deg);
        int hb = cb.has_coverage && isfinite(cb.coverage.theta_max_deg);
        if (!ha && !hb) {
            eigcal_cli_covered_theta(TOOL, &ca, pa, &ta);
            return 1;
        }
        if (ha && eigcal_cli_covered_theta(TOOL, &ca, pa, &ta) != 0) return 1;
        if (hb && eigcal_cli_covered_theta(TOOL, &cb, pb, &tb) != 0) return 1;
        t = (ta < tb ? ta : tb) * 180.0 / EIGCAL_PI;
        if (q.o.theta_max_deg <= 0.0 || t < q.o.theta_max_deg) q.o.theta_max_deg = t;
    }
    if (eigcal_compare_models(&ca.model, &cb.model, ca.width, ca.height, &q.o, &c, err, sizeof err) != 0) {
        fprintf(stderr, TOOL ": error: %s and %s: %s\n", pa, pb, err);
        return 1;
    }

    eigcal_tool_meta(&q.meta, VERSION_STRING, pa, pb, ca.width, ca.height);
    if (eigcal_tool_write_outputs(TOOL, EIGCAL_TOOL_COMPARISON, &c, &q.meta, q.json, q.report, plots)) {
        eigcal_compare_result_free(&c);
        return 1;
    }
    printf(TOOL ": A = %s, B = %s (%dx%d, grid every %d px)\n", pa, pb, ca.width, ca.height, c.map_step);
    printf("principal point: B - A = (%+.3f, %+.3f) px, %.3f px apart\n", c.du0, c.dv0, c.dpp);
    printf("common valid field: theta 0-%.1f deg (A valid to %.1f, B to %.1f); %ld of %ld samples\n",
           c.theta_max_deg, c.theta_limit_a_deg, c.theta_limit_b_deg, c.overall.n, 2 * c.grid_points);
    printf("difference |project_B(ray_A(p)) - p| and back, px:\n");
    printf("  %-18s %8s %8s %8s\n", "", "samples", "rms", "max");
    for (k = 0; k < EIGCAL_VALIDATE_NBANDS; k++) {
        char lab[40];
        if (c.bands[k].n == 0) continue;
        eigcal_tool_band_label(k, lab, sizeof lab);
        printf("  %-18s %8ld %8.3f %8.3f\n", lab, c.bands[k].n, c.bands[k].rms_px, c.bands[k].max_px);
    }
    printf("  %-18s %8ld %8.3f %8.3f\n", "overall", c.overall.n, c.overall.rms_px, c.overall.max_px);
    printf("largest A->B difference at (%.0f, %.0f)\n", c.max_x, c.max_y);
    verdict = eigcal_compare_verdict(&c, &q.meta, why, sizeof why);
    eigcal_compare_result_free(&c);
    return eigcal_tool_finish(q.json, q.report, plots, verdict, why);
}
