/*
 * eigcal-extract: the lines of a session folder (DESIGN.md), written as a lines file.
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
            "  --sigma PX             smoothing before the edge contour (default 1.0)\n"
            "  --min-length PX        drop chains shorter than this (default 20)\n"
            "  --spacing PX           point spacing along a line (default 3)\n"
            "  --margin PX            erosion of the screen mask (default: automatic)\n"
            "  --mask-threshold F     screen where white - black exceeds F times its 99th\n"
            "                         percentile (default 0.25)\n"
            "  --ref-radius PX        without white/black frames: the spread of the\n"
            "                         references taken from the stripes, at least half a\n"
            "                         stripe period (default: min(width, height) / 40)\n"
            "  -q, --quiet            no summary on standard output\n"
            "  -h, --help             this help\n"
            "\n"
            "Exit status: 0 success, 1 the extraction failed (bad or missing frames, no\n"
            "lines), 2 usage error.\n");
}

int main(int argc, char **argv)
{
    struct eigcal_extract_options o;
    const char *session = NULL, *output = NULL;
    int quiet = 0;
    eigcal_extract_options_default(&o);
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        const char *val = i + 1 < argc ? argv[i + 1] : NULL;
        double d;
        if (strcmp(a, "-h") == 0 || strcmp(a, "--help") == 0) {
            usage(stdout);
            return 0;
        } else if (strcmp(a, "-q") == 0 || strcmp(a, "--quiet") == 0) {
            quiet = 1;
        } else if (strcmp(a, "-o") == 0) {
            if (val == NULL)
                return eigcal_cli_usage_error(TOOL, "-o needs a file name", NULL);
            output = val;
            i++;
        } else if (strcmp(a, "--debug") == 0) {
            if (val == NULL)
                return eigcal_cli_usage_error(TOOL, "--debug needs a folder", NULL);
            o.debug_dir = val;
            i++;
        } else if (strcmp(a, "--gamma") == 0) {
            if (eigcal_cli_parse_double_range(val, 0.1, 10.0, &d) != 0)
                return eigcal_cli_usage_error(TOOL, "--gamma needs a number in 0.1..10", val);
            o.gamma = d;
            i++;
        } else if (strcmp(a, "--sigma") == 0) {
            if (eigcal_cli_parse_double_range(val, 0.0, 10.0, &d) != 0)
                return eigcal_cli_usage_error(TOOL, "--sigma needs a number in 0..10 (px)", val);
            o.edge.sigma = d;
            i++;
        } else if (strcmp(a, "--min-length") == 0) {
            if (eigcal_cli_parse_double_range(val, 3.0, 1e6, &d) != 0)
                return eigcal_cli_usage_error(
                    TOOL, "--min-length needs a length of 3 px or more", val);
            o.edge.min_length = d;
            i++;
        } else if (strcmp(a, "--spacing") == 0) {
            if (eigcal_cli_parse_double_range(val, 0.25, 1000.0, &d) != 0)
                return eigcal_cli_usage_error(
                    TOOL, "--spacing needs a length in 0.25..1000 px", val);
            o.edge.spacing = d;
            i++;
        } else if (strcmp(a, "--margin") == 0) {
            if (eigcal_cli_parse_double_range(val, 0.0, 1000.0, &d) != 0 || d != floor(d))
                return eigcal_cli_usage_error(
                    TOOL, "--margin needs a whole number of pixels (0..1000)", val);
            o.mask_margin = (int)d;
            i++;
        } else if (strcmp(a, "--mask-threshold") == 0) {
            if (eigcal_cli_parse_double_range(val, 0.01, 0.99, &d) != 0)
                return eigcal_cli_usage_error(
                    TOOL, "--mask-threshold needs a fraction in 0.01..0.99", val);
            o.mask_threshold = d;
            i++;
        } else if (strcmp(a, "--ref-radius") == 0) {
            if (eigcal_cli_parse_double_range(val, 1.0, 1000.0, &d) != 0 || d != floor(d))
                return eigcal_cli_usage_error(
                    TOOL, "--ref-radius needs a whole number of pixels (1..1000)", val);
            o.ref_radius = (int)d;
            i++;
        } else if (a[0] == '-' && a[1] != '\0') {
            return eigcal_cli_usage_error(TOOL, "unknown option", a);
        } else if (session == NULL) {
            session = a;
        } else {
            return eigcal_cli_usage_error(TOOL, "more than one session folder given", a);
        }
    }
    if (session == NULL)
        return eigcal_cli_usage_error(TOOL, "no session folder given", NULL);
    if (output == NULL)
        return eigcal_cli_usage_error(TOOL, "no output given (-o LINES)", NULL);

    struct eigcal_lineset ls;
    struct eigcal_extract_report rep;
    char err[8192];
    if (eigcal_extract_session(session, &o, &ls, &rep, err, sizeof err) != 0) {
        fprintf(stderr, TOOL ": error: %s\n", err);
        eigcal_lineset_free(&ls);
        eigcal_extract_report_free(&rep);
        return 1;
    }
    if (rep.warning[0] != '\0')
        fprintf(stderr, TOOL ": warning: %s\n", rep.warning);
    if (eigcal_lineset_write(output, &ls, err, sizeof err) != 0) {
        fprintf(stderr, TOOL ": error: %s\n", err);
        eigcal_lineset_free(&ls);
        eigcal_extract_report_free(&rep);
        return 1;
    }
    if (!quiet) {
        printf("%s: %d positions, %d frames read (%d stripe frames): %d groups, %d orthogonal "
               "pairs, %d lines, %ld points\n",
               output, rep.positions, rep.frames_read, rep.stripe_frames, rep.groups,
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
