/* eigcal-validate: check a calibration on lines it never saw (host/calib/validate.h). */
#include <stdio.h>

#include "host/calib/validate.h"
#include "host/calib/tool.h"
#include "host/calib/validate_report.h"
#include "host/util/cli.h"

#define TOOL "eigcal-validate"
#define VERSION_STRING "eigcal-validate 0.1.0"

static void usage(FILE *f)
{
    fprintf(f,
            "usage: " TOOL " CALIB.json INPUT [options]\n"
            "Check a calibration on data it never saw. INPUT is a lines file (eigcal-lines 1) or a\n"
            "session folder (its lines are extracted as eigcal-calibrate does); use positions that\n"
            "were not in the calibration. For each line: its straightness through the calibration,\n"
            "the distance in px of its points from the line's great circle of best fit, projected\n"
            "back into the image (about the point noise when the lens is right; a wrong lens bends\n"
            "the lines). Reported per camera position, per theta band (0-30, 30-60, 60-90, then\n"
            "every 10 degrees) and overall as RMS and max; for each parallel group the angle of its\n"
            "lines' planes to the group's common direction, for each orthogonal pair the error\n"
            "from 90 degrees.\n"
            "options:\n"
            "  --max-rms PX    fail (exit 1) when the overall RMS straightness exceeds PX\n"
            "  --max-px PX     fail (exit 1) when the largest point distance exceeds PX\n"
            "  --json FILE     write every number (and each line's) as JSON\n"
            "  --report DIR    write straightness_theta.png and straightness_position.png into DIR\n"
            "                  (created if missing; its parent must exist)\n"
            "  -q, --quiet     no progress messages on stderr\n"
            "  -h, --help      this help\n"
            "  --version       the version\n"
            "The last line of the output is the verdict: PASS, FAIL or none (no threshold given).\n"
            "Exit status: 0 pass (or no threshold), 1 fail or bad input, 2 usage error.\n");
}

/* A positive number of px for option opt; 0, or 2 after a usage error. */
static int parse_px(const char *opt, const char *v, double *out)
{
    char msg[96];
    if (eigcal_cli_parse_double(v, out) == 0 && *out > 0.0) return 0;
    snprintf(msg, sizeof msg, "%s needs a positive number of px, not '%%s'", opt);
    return eigcal_cli_usage_errorf(TOOL, msg, v ? v : "");
}

static void print_stat(const char *label, const struct eigcal_validate_stat *s)
{
    printf("  %-18s %6d %8ld %8.3f %8.3f\n", label, s->nlines, s->npoints, s->rms_px, s->max_px);
}

enum { OPT_MAX_RMS, OPT_MAX_PX, OPT_OUTPUT };

static const struct eigcal_cli_option options[] = {
    {"--max-rms", NULL, 1, OPT_MAX_RMS, NULL},
    {"--max-px", NULL, 1, OPT_MAX_PX, NULL},
    EIGCAL_TOOL_OUTPUT_OPTIONS(OPT_OUTPUT),
    {NULL, NULL, 0, 0, NULL}};

/* The command line. */
struct request {
    struct eigcal_validate_meta meta;
    const char *args[2], *json, *report;
};

/* One option into the request (user). */
static int take(void *user, int i, const char *arg, const char *v)
{
    struct request *q = user;
    if (i == OPT_OUTPUT)
        return eigcal_tool_output_option(TOOL, arg, v, &q->json, &q->report) ? 2 : 0;
    return parse_px(arg, v, i == OPT_MAX_PX ? &q->meta.max_px : &q->meta.max_rms_px) ? 2 : 0;
}

int main(int argc, char **argv)
{
    static struct eigcal_calib calib;
    struct eigcal_lineset ls;
    struct eigcal_validate_result v;
    struct request q = {.args = {NULL, NULL}, .json = NULL, .report = NULL,
                        .meta = eigcal_validate_meta_default()};
    struct eigcal_cli cli;
    char err[4200], why[256], plots[2][EIGCAL_TOOL_PATH_LEN];
    const char *calib_path, *input;
    int k, verdict, quiet, rc;

    eigcal_cli_init(&cli, TOOL, argc, argv, options, usage);
    eigcal_cli_operands(&cli, q.args, 2, "more than two arguments given",
                        "give a calibration file and a lines file or session folder");
    if ((rc = eigcal_cli_parse(&cli, take, &q)) >= 0)
        return rc;
    quiet = cli.quiet;
    calib_path = q.args[0];
    input = q.args[1];

    /* Outputs first: nothing is worth computing that cannot be written. */
    if (eigcal_tool_check_outputs(TOOL, q.json, q.report) != 0 ||
        eigcal_tool_read_calib(TOOL, calib_path, &calib) != 0 ||
        eigcal_tool_read_lines(TOOL, input, quiet, &ls) != 0)
        return 1;
    if (ls.width != calib.width || ls.height != calib.height) {
        fprintf(stderr, TOOL ": error: %s is %dx%d but %s is a calibration of a %dx%d image: "
                "validate with data of the same camera and mode\n",
                input, ls.width, ls.height, calib_path, calib.width, calib.height);
        eigcal_lineset_free(&ls);
        return 1;
    }
    if (eigcal_validate_lines(&calib.model, &ls, &v, err, sizeof err) != 0) {
        fprintf(stderr, TOOL ": error: %s: %s\n", input, err);
        eigcal_lineset_free(&ls);
        return 1;
    }

    eigcal_tool_meta(&q.meta, VERSION_STRING, calib_path, input, calib.width, calib.height);
    if (eigcal_tool_write_outputs(TOOL, EIGCAL_TOOL_VALIDATION, &v, &q.meta, q.json, q.report, plots)) {
        eigcal_validate_result_free(&v);
        eigcal_lineset_free(&ls);
        return 1;
    }
    printf(TOOL ": calibration %s, input %s (%dx%d)\n", calib_path, input, calib.width, calib.height);
    printf("lines: %d of %d used, %ld points; %ld points outside the calibration's valid field\n", v.lines_valid,
           v.nlines, v.overall.npoints, v.points_outside);
    printf("straightness (distance of each point from its line's great circle through the calibration, px):\n");
    printf("  %-18s %6s %8s %8s %8s\n", "", "lines", "points", "rms", "max");
    for (k = 0; k < v.npositions; k++) {
        char lab[40];
        if (v.positions[k].position < 0) snprintf(lab, sizeof lab, "no position");
        else snprintf(lab, sizeof lab, "position %d", v.positions[k].position);
        print_stat(lab, &v.positions[k].s);
    }
    for (k = 0; k < EIGCAL_VALIDATE_NBANDS; k++) {
        char lab[40];
        if (v.bands[k].npoints == 0) continue;
        eigcal_tool_band_label(k, lab, sizeof lab);
        print_stat(lab, &v.bands[k]);
    }
    print_stat("overall", &v.overall);
    if (v.groups_valid > 0)
        printf("parallel groups: %d; angle of each line's plane to its group's direction: rms %.4f deg, max %.4f deg\n",
               v.groups_valid, v.parallel_rms_deg, v.parallel_max_deg);
    else
        printf("parallel groups: none with 2 valid lines\n");
    if (v.pairs_valid > 0)
        printf("orthogonal pairs: %d; error of their directions from 90 deg: rms %.4f deg, max %.4f deg\n",
               v.pairs_valid, v.ortho_rms_deg, v.ortho_max_deg);
    else
        printf("orthogonal pairs: none\n");
    verdict = eigcal_validate_verdict(&v, &q.meta, why, sizeof why);
    eigcal_validate_result_free(&v);
    eigcal_lineset_free(&ls);
    return eigcal_tool_finish(q.json, q.report, plots, verdict, why);
}
