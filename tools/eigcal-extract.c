/*
 * eigcal-extract: the lines of a session folder (README.md, "File formats"), written as a lines file.
 * All the work is eigcal_extract_session (host/extract/extract.h); this is arguments and messages.
 */
#include "host/util/cli.h"
#include "host/extract/extract.h"
#include "host/io/lines_io.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define TOOL "eigcal-extract"

static void usage(FILE *out)
{
    fprintf(out,
            "Usage: " TOOL " SESSION -o LINES [options]\n"
            "Find the stripe edges of every stripe frame of a session folder (session.txt and\n"
            "its PNG frames) and write them as a lines file: one group per stripe frame\n"
            "(position=P angle=A), 'ortho A B' for two frames of one position whose angles\n"
            "differ by 90 degrees.\n"
            "\n"
            "Options:\n"
            "  -o LINES               output lines file (written atomically)\n"
            "  --debug DIR            write DIR/<frame>_edges.png (the chains over the frame,\n"
            "                         outside the screen mask tinted blue) and\n"
            "                         DIR/pPPP_mask.png per position\n"
            "  --gamma G              the camera's encoding gamma (1 = linear camera);\n"
            "                         default: estimated from the edges of each position\n"
            "  --channel green|luma   what a colour PNG gives (a grey PNG is read as it is):\n"
            "                         green (default: lateral chromatic aberration images red\n"
            "                         and blue at other radii, and the calibration is the\n"
            "                         green lens) or luma (0.299 R + 0.587 G + 0.114 B)\n"
            "  --sigma PX             smoothing before the edge contour (default 1.0)\n"
            "  --min-length PX        drop chains shorter than this (default 20)\n"
            "  --spacing PX           point spacing along a line (default 3)\n"
            "  --margin PX            erosion of the screen mask (default: automatic)\n"
            "  --mask-threshold F     screen where white - black exceeds F times its 99th\n"
            "                         percentile (default 0.25)\n"
            "  --ref-radius PX        without white/black frames: the spread of the\n"
            "                         references taken from the stripes, at least half a\n"
            "                         stripe period (default: min(width, height) / 40)\n"
            "  --jobs N               threads over the positions (default: $EIGCAL_JOBS,\n"
            "                         else one per core; the output is the same for every N)\n"
            "  -q, --quiet            no summary on standard output\n"
            "  -h, --help             this help\n"
            "  --version              the version\n"
            "\n"
            "Exit status: 0 success, 1 the extraction failed (bad or missing frames, no\n"
            "lines), 2 usage error.\n");
}

enum { OPT_OUT, OPT_DEBUG, OPT_GAMMA, OPT_SIGMA, OPT_MIN_LENGTH, OPT_SPACING,
       OPT_MARGIN, OPT_MASK_THRESHOLD, OPT_REF_RADIUS, OPT_JOBS, OPT_CHANNEL };

static const struct eigcal_cli_option options[] = {
    {"-o", NULL, 1, OPT_OUT, "-o needs a file name"},
    {"--debug", NULL, 1, OPT_DEBUG, "--debug needs a folder"},
    {"--gamma", NULL, 1, OPT_GAMMA, NULL},
    {"--sigma", NULL, 1, OPT_SIGMA, NULL},
    {"--min-length", NULL, 1, OPT_MIN_LENGTH, NULL},
    {"--spacing", NULL, 1, OPT_SPACING, NULL},
    {"--margin", NULL, 1, OPT_MARGIN, NULL},
    {"--mask-threshold", NULL, 1, OPT_MASK_THRESHOLD, NULL},
    {"--ref-radius", NULL, 1, OPT_REF_RADIUS, NULL},
    {"--jobs", NULL, 1, OPT_JOBS, NULL},
    {"--channel", NULL, 1, OPT_CHANNEL, "--channel needs green or luma"},
    {NULL, NULL, 0, 0, NULL}};

/* The command line: the options and the session, the output. */
struct request {
    struct eigcal_extract_options o;
    const char *session, *output;
};

/* One option into the request (user). */
static int take(void *user, int id, const char *arg, const char *v)
{
    struct request *q = user;
    const struct eigcal_cli_number numbers[] = {
        {OPT_GAMMA, 0.1, 10.0, &q->o.gamma, NULL, "--gamma needs a number in 0.1..10", 0},
        {OPT_SIGMA, 0.0, 10.0, &q->o.edge.sigma, NULL, "--sigma needs a number in 0..10 (px)", 0},
        {OPT_MIN_LENGTH, 3.0, 1e6, &q->o.edge.min_length, NULL,
         "--min-length needs a length of 3 px or more", 0},
        {OPT_SPACING, 0.25, 1000.0, &q->o.edge.spacing, NULL,
         "--spacing needs a length in 0.25..1000 px", 0},
        {OPT_MARGIN, 0.0, 1000.0, NULL, &q->o.mask_margin,
         "--margin needs a whole number of pixels (0..1000)", 0},
        {OPT_MASK_THRESHOLD, 0.01, 0.99, &q->o.mask_threshold, NULL,
         "--mask-threshold needs a fraction in 0.01..0.99", 0},
        {OPT_REF_RADIUS, 1.0, 1000.0, NULL, &q->o.ref_radius,
         "--ref-radius needs a whole number of pixels (1..1000)", 0},
        {OPT_JOBS, 1.0, 1024.0, NULL, &q->o.jobs, "--jobs needs a whole number of threads (1..1024)",
         0},
        {0, 0.0, 0.0, NULL, NULL, NULL, 0}};
    (void)arg;
    if (id == OPT_OUT)
        q->output = v;
    else if (id == OPT_DEBUG)
        q->o.debug_dir = v;
    else if (id == OPT_CHANNEL && strcmp(v, "green") == 0)
        q->o.channel = 1;
    else if (id == OPT_CHANNEL && strcmp(v, "luma") == 0)
        q->o.channel = EIGCAL_PNG_LUMA;
    else if (id == OPT_CHANNEL)
        return eigcal_cli_usage_errorf(TOOL, "bad --channel '%s': green or luma", v);
    else if (eigcal_cli_number_option(TOOL, numbers, id, v) == 2)
        return 2;
    return 0;
}

int main(int argc, char **argv)
{
    struct request q = {.session = NULL, .output = NULL};
    struct eigcal_cli cli;
    int quiet, rc;
    eigcal_extract_options_default(&q.o);
    eigcal_cli_init(&cli, TOOL, argc, argv, options, usage);
    eigcal_cli_operands(&cli, &q.session, 1, "more than one session folder given",
                        "no session folder given");
    if ((rc = eigcal_cli_parse(&cli, take, &q)) >= 0)
        return rc;
    quiet = cli.quiet;
    if (q.output == NULL)
        return eigcal_cli_usage_error(TOOL, "no output given (-o LINES)", NULL);

    struct eigcal_lineset ls;
    struct eigcal_extract_report rep;
    char err[8192];
    if (eigcal_extract_session(q.session, &q.o, &ls, &rep, err, sizeof err) != 0) {
        if (rep.warning[0] != '\0') /* the frames left out, named */
            fprintf(stderr, TOOL ": warning: %s\n", rep.warning);
        fprintf(stderr, TOOL ": error: %s\n", err);
        eigcal_lineset_free(&ls);
        eigcal_extract_report_free(&rep);
        return 1;
    }
    if (rep.warning[0] != '\0')
        fprintf(stderr, TOOL ": warning: %s\n", rep.warning);
    if (eigcal_lineset_write(q.output, &ls, err, sizeof err) != 0) {
        fprintf(stderr, TOOL ": error: %s\n", err);
        eigcal_lineset_free(&ls);
        eigcal_extract_report_free(&rep);
        return 1;
    }
    if (!quiet) {
        printf("%s: %d positions, %d frames read (%d stripe frames): %d groups, %d orthogonal "
               "pairs, %d lines, %ld points\n",
               q.output, rep.positions, rep.frames_read, rep.stripe_frames, rep.groups,
               rep.ortho_pairs, rep.lines, rep.points);
        for (int p = 0; p < rep.positions; p++) {
            const struct eigcal_extract_position *pp = &rep.per_position[p];
            printf("  position %d: %d stripe frames, %s, gamma %.2f, mask %ld px, %d lines "
                   "(%d chains: %d short, %d closed, %d corner splits)\n",
                   pp->position, pp->stripe_frames,
                   pp->has_refs ? "white/black references" : "references from the stripes",
                   pp->gamma, pp->mask_pixels, pp->lines, pp->edges.chains,
                   pp->edges.short_dropped, pp->edges.closed, pp->edges.corner_splits);
        }
    }
    eigcal_lineset_free(&ls);
    eigcal_extract_report_free(&rep);
    return 0;
}
