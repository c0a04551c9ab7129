/*
 * eigcal-effects: what one set of rendering effects (host/synth/effects.h) does to the
 * extracted edges and to the calibration. Renders a session of the eigcal-synth default
 * lens in memory, extracts every stripe frame as eigcal-extract does (frames the extractor
 * refuses are left out and counted), measures each edge point against the true image of
 * its stripe edge, calibrates the lines as eigcal-calibrate does and compares the result
 * with the true lens over 0-90 degrees (eigcal-compare). Prints one line:
 *   mean_px rms_px calib_max_px frames_left_out warnings screen
 * (warnings: the codes the calibration named, comma-separated, or "-"; screen: "curved" when
 * the calibration said the screen looks curved, else "flat"). scripts/effects-table.sh
 * makes the README's table from it.
 */
#include "eigcal/model.h"
#include "host/calib/pipeline.h"
#include "host/calib/validate.h"
#include "host/extract/extract.h"
#include "host/synth/effects.h"
#include "host/synth/render.h"
#include "host/util/cli.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define TOOL "eigcal-effects"
#define PERIOD 0.2 /* screen units: about 30 px near the axis */

static void usage(FILE *out)
{
    fprintf(out,
            "Usage: " TOOL " [--effect NAME[=S]]... [--positions N] [--seed N] [--verbose]\n"
            "Render a session of the eigcal-synth default lens (640x480) through the given\n"
            "effects, extract, calibrate, and print: mean and RMS edge offset from the true\n"
            "edges (px, positive towards white), the calibration's largest difference from\n"
            "the true lens over 0-90 degrees (px), the stripe frames the extractor left out,\n"
            "the calibration's warning codes, and \"curved\" when it found the screen curved\n"
            "(else \"flat\").\n"
            "\n"
            "%s"
            "  --channel green|luma   what the extractor takes of a colour render (chroma,\n"
            "                         bayer, subpixels): its green plane (default, as\n"
            "                         eigcal-extract reads a colour PNG) or its luma\n"
            "  --positions N          screen positions (default 10)\n"
            "  --seed N               scene and noise seed (default 1)\n"
            "  --verbose              the extractor's and calibration's messages on stderr\n"
            "  -q, --quiet            accepted for the tools' convention: without --verbose\n"
            "                         only the result line and errors are printed anyway\n"
            "  -h, --help             this help\n"
            "  --version              the version\n",
            eigcal_effects_help());
}

enum { OPT_EFFECT, OPT_POSITIONS, OPT_SEED, OPT_VERBOSE, OPT_CHANNEL };

static const struct eigcal_cli_option options[] = {
    {"--effect", NULL, 1, OPT_EFFECT, "option %s needs a value"},
    {"--positions", NULL, 1, OPT_POSITIONS, "option %s needs a value"},
    {"--seed", NULL, 1, OPT_SEED, "option %s needs a value"},
    {"--channel", NULL, 1, OPT_CHANNEL, "option %s needs a value"},
    {"--verbose", NULL, 0, OPT_VERBOSE, NULL},
    {NULL, NULL, 0, 0, NULL}};

struct tally {
    double sum, sum2;
    long n, outside;
    int left_out;
    int at_top, top_first; /* positions with the white at the camera's ceiling, the first */
    double top_max;        /* their largest white median (fraction of full scale) */
};

/* Extract the stripe frames f[2..5] of one position against references from f[0], f[1],
 * add their lines to ls (groups and orthogonal pairs as eigcal_extract_session declares
 * them) and measure their points. */
static int position(const struct eigcal_model *lens, const struct eigcal_screen *sc,
                    const struct eigcal_effects *fx, int p, struct eigcal_grayf *f,
                    const double *angles, struct eigcal_lineset *ls, struct tally *t, int verbose)
{
    struct eigcal_extract_options eo;
    struct eigcal_extract_refs *refs = malloc(sizeof *refs);
    const struct eigcal_grayf *sp[4] = {&f[2], &f[3], &f[4], &f[5]};
    int gidx[4], rc = 0;
    char err[512];

    if (refs == NULL)
        return -1;
    eigcal_extract_options_default(&eo);
    if (eigcal_extract_refs_build(refs, &f[0], &f[1], sp, 4, &eo, err, sizeof err) != 0) {
        fprintf(stderr, TOOL ": error: position %d: %s\n", p, err);
        free(refs);
        return -1;
    }
    if (verbose)
        fprintf(stderr, TOOL ": position %d gamma %.4f white %.1f%%\n", p, refs->gamma,
                100.0 * refs->white_top);
    if (refs->white_top >= EIGCAL_EXTRACT_WHITE_CEILING) {
        if (t->at_top++ == 0)
            t->top_first = p;
        t->top_max = refs->white_top > t->top_max ? refs->white_top : t->top_max;
    }
    for (int k = 0; k < 4 && rc == 0; k++) {
        struct eigcal_chains ch;
        char why[256], attrs[64];
        gidx[k] = -1;
        if (eigcal_extract_frame_check(refs, &f[2 + k], why, sizeof why) != 0) {
            if (verbose)
                fprintf(stderr, TOOL ": position %d angle %g left out: %s\n", p, angles[k], why);
            t->left_out++;
            continue;
        }
        eigcal_chains_init(&ch);
        if (eigcal_extract_frame(refs, &f[2 + k], &eo, &ch, NULL, NULL, err, sizeof err) != 0) {
            fprintf(stderr, TOOL ": error: position %d: %s\n", p, err);
            rc = -1;
        }
        int usable = 0;
        for (int c = 0; c < ch.nchains; c++)
            usable += ch.start[c + 1] - ch.start[c] >= EIGCAL_LINES_MIN_POINTS;
        snprintf(attrs, sizeof attrs, "position=%d angle=%g", p, angles[k]);
        if (rc == 0 && usable >= 2)
            gidx[k] = eigcal_lineset_add_group(ls, 100 * p + k, attrs);
        double s0 = t->sum, q0 = t->sum2;
        long n0 = t->n;
        for (int c = 0; c < ch.nchains && rc == 0; c++) {
            int np = ch.start[c + 1] - ch.start[c];
            if (np < EIGCAL_LINES_MIN_POINTS)
                continue;
            if (eigcal_lineset_add_line(ls, gidx[k], np, ch.xy + 2 * (size_t)ch.start[c]) < 0)
                rc = -1;
            eigcal_effects_edge_offsets(lens, sc, fx, angles[k], PERIOD, 0.0,
                                        ch.xy + 2 * (size_t)ch.start[c], np, &t->sum, &t->sum2,
                                        &t->n, &t->outside);
        }
        if (verbose && t->n > n0)
            fprintf(stderr, TOOL ": position %d angle %g: %ld points, mean %.4f rms %.4f px\n", p,
                    angles[k], t->n - n0, (t->sum - s0) / (double)(t->n - n0),
                    sqrt((t->sum2 - q0) / (double)(t->n - n0)));
        eigcal_chains_free(&ch);
    }
    for (int a = 0; a < 2; a++)
        if (gidx[a] >= 0 && gidx[a + 2] >= 0)
            (void)eigcal_lineset_add_ortho(ls, gidx[a], gidx[a + 2]);
    eigcal_extract_refs_free(refs);
    free(refs);
    return rc;
}

/* The command line. */
struct request {
    struct eigcal_effects fx;
    struct eigcal_render_options o;
    int npos, verbose, channel; /* channel: 1 green, -1 luma (eigcal-effects --channel) */
};

/* One option or operand into the request (user). */
static int take(void *user, int k, const char *arg, const char *v)
{
    struct request *q = user;
    char err[512];
    long l;
    switch (k) {
    case EIGCAL_CLI_OPERAND:
        return eigcal_cli_usage_errorf(TOOL, "unexpected argument '%s'", arg);
    case OPT_EFFECT:
        if (eigcal_effects_parse(&q->fx, v, err, sizeof err) != 0)
            return eigcal_cli_usage_errorf(TOOL, "bad --effect: %s", err);
        break;
    case OPT_POSITIONS:
        if (eigcal_cli_parse_long(v, 2, 100, &l) != 0)
            return eigcal_cli_usage_errorf(TOOL, "bad --positions '%s': 2..100", v);
        q->npos = (int)l;
        break;
    case OPT_SEED:
        if (eigcal_cli_parse_long(v, 0, 2147483647L, &l) != 0)
            return eigcal_cli_usage_errorf(TOOL, "bad --seed '%s'", v);
        q->o.seed = (unsigned long)l;
        break;
    case OPT_VERBOSE:
        q->verbose = 1;
        break;
    case OPT_CHANNEL:
        if (strcmp(v, "green") != 0 && strcmp(v, "luma") != 0)
            return eigcal_cli_usage_errorf(TOOL, "bad --channel '%s': green or luma", v);
        q->channel = strcmp(v, "green") == 0 ? 1 : -1;
        break;
    }
    return 0;
}

int main(int argc, char **argv)
{
    static const double angles[4] = {0.0, 45.0, 90.0, 135.0};
    struct request q = {.npos = 10, .verbose = 0, .channel = 1};
    struct eigcal_model lens;
    struct eigcal_screen *scr = NULL;
    struct eigcal_renderer *r = NULL;
    struct eigcal_lineset ls;
    struct eigcal_pipeline_options po = eigcal_pipeline_options_default();
    struct eigcal_pipeline_result res;
    struct eigcal_compare_options co = eigcal_compare_options_default();
    struct eigcal_compare_result cmp;
    struct tally t = {0.0, 0.0, 0, 0, 0, 0, -1, 0.0};
    struct eigcal_cli cli;
    int status = 1, rc;
    char err[512];
    double theta_vis;

    eigcal_effects_default(&q.fx);
    eigcal_render_options_default(&q.o);
    eigcal_cli_init(&cli, TOOL, argc, argv, options, usage);
    if ((rc = eigcal_cli_parse(&cli, take, &q)) >= 0)
        return rc;
    q.fx.channel = q.channel;
    q.o.effects = &q.fx;
    /* The eigcal-synth default lens at 640x480: stereographic, 216 degrees diagonal. */
    if (eigcal_model_init(&lens, EIGCAL_PROJ_STEREOGRAPHIC, 150.0, 321.3, 238.2, 150.0) != 0 ||
        eigcal_model_set_degree(&lens, 2) != 0)
        return 1;
    lens.a[0] = -0.01;
    lens.a[1] = 0.002;
    eigcal_lineset_init(&ls, 640, 480);
    memset(&res, 0, sizeof res);
    scr = calloc((size_t)q.npos, sizeof *scr);
    if (scr == NULL || eigcal_render_visible_theta(&lens, 640, 480, &theta_vis) != 0 ||
        eigcal_render_positions_upto(&lens, q.npos, 60.0, theta_vis, scr) != q.npos ||
        eigcal_renderer_create(&lens, 640, 480, &q.o, &r) != 0) {
        fprintf(stderr, TOOL ": error: cannot set up the renderer\n");
        goto done;
    }
    for (int p = 0; p < q.npos; p++) {
        struct eigcal_grayf f[6];
        int ok = 1;
        memset(f, 0, sizeof f);
        for (int i = 0; i < 6 && ok; i++) {
            int pat = i == 0 ? EIGCAL_PATTERN_WHITE : i == 1 ? EIGCAL_PATTERN_BLACK
                                                             : EIGCAL_PATTERN_STRIPES;
            q.o.frame = 6 * p + i;
            ok = eigcal_renderer_frame(r, &scr[p], pat, i < 2 ? 0.0 : angles[i - 2], PERIOD, &q.o,
                                       &f[i]) == 0;
        }
        if (ok)
            ok = position(&lens, &scr[p], &q.fx, p, f, angles, &ls, &t, q.verbose) == 0;
        for (int i = 0; i < 6; i++)
            eigcal_grayf_free(&f[i]);
        if (!ok) {
            fprintf(stderr, TOOL ": error: position %d failed\n", p);
            goto done;
        }
    }
    char bands[600], top[400] = "";
    if (t.at_top > 0)
        eigcal_extract_ceiling_advice(t.at_top, q.npos, t.top_first, t.top_max, top, sizeof top);
    if (eigcal_extract_bands_verdict(t.left_out, 4 * q.npos, bands, sizeof bands)) {
        fprintf(stderr, TOOL ": error: %s%s%s\n", bands, top[0] ? "; " : "", top);
        goto done;
    }
    if (top[0] != '\0' && q.verbose)
        fprintf(stderr, TOOL ": warning: %s\n", top);
    if (eigcal_pipeline_run(&ls, &po, &res) != 0) {
        fprintf(stderr, TOOL ": error: calibration failed: %s%s%s\n", res.error,
                bands[0] ? "; " : "", bands);
        goto done;
    }
    co.theta_max_deg = 90.0;
    if (eigcal_compare_models(&lens, &res.model, 640, 480, &co, &cmp, err, sizeof err) != 0) {
        fprintf(stderr, TOOL ": error: %s\n", err);
        goto done;
    }
    printf("%.4f %.4f %.4f %d ", t.n ? t.sum / (double)t.n : (double)NAN,
           t.n ? sqrt(t.sum2 / (double)t.n) : (double)NAN,
           cmp.overall.max_px, t.left_out);
    for (int w = 0; w < res.nwarnings; w++) {
        printf("%s%d", w ? "," : "", res.warnings[w].code);
        if (q.verbose)
            fprintf(stderr, TOOL ": calibration warning: %s\n", res.warnings[w].text);
    }
    int curved = 0;
    for (int w = 0; w < res.nwarnings; w++)
        curved |= strstr(res.warnings[w].text, "screen looks curved") != NULL;
    printf("%s %s\n", res.nwarnings ? "" : "-", curved ? "curved" : "flat");
    eigcal_compare_result_free(&cmp);
    status = 0;
done:
    eigcal_pipeline_result_free(&res);
    eigcal_lineset_free(&ls);
    eigcal_renderer_free(r);
    free(scr);
    return status;
}
