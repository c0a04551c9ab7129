/*
 * eigcal-synth: render a session folder (README.md, "File formats") from a known lens with the virtual
 * camera of host/synth/render.h: a screen showing white, black and stripe patterns at several
 * positions around the camera. The true lens is saved beside the frames as true_lens.json.
 */
#include "eigcal/model.h"
#include "host/io/calib_io.h"
#include "host/synth/effects.h"
#include "host/synth/synth_session.h"
#include "host/util/cli.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

#define TOOL "eigcal-synth"

static void usage(FILE *out)
{
    fprintf(out,
            "Usage: " TOOL " [options] -o SESSION\n"
            "Render a calibration session (session.txt + PNG frames) of a virtual fisheye\n"
            "camera filming a screen, and the true lens as SESSION/true_lens.json.\n"
            "\n"
            "Lens (default: stereographic, f0 = f = 150, u0 = 321.3, v0 = 238.2,\n"
            "a = [-0.01, 0.002] for 640x480, scaled with the width for other sizes;\n"
            "216 degrees across the diagonal):\n"
            "  --lens CALIB.json      the model of a calibration file (its image size unless\n"
            "                         --size is given)\n"
            "  --base NAME            a degree-0 lens: stereographic, equidistant, equisolid,\n"
            "                         orthographic, perspective: a circular fisheye whose\n"
            "                         image circle (95%% of the shorter side, black beyond)\n"
            "                         spans --circle-fov degrees\n"
            "  --circle-fov DEG       field of view across the image circle (default 200;\n"
            "                         at most 180 for orthographic, below 180 perspective)\n"
            "Scene and camera:\n"
            "  --size WxH             image size (default 640x480)\n"
            "  --positions N          screen positions (default 10)\n"
            "  --angles A,B,...       stripe angles in degrees (default 0,45,90,135)\n"
            "  --period PX            stripe period near the screen centre, px (default 30)\n"
            "  --screen-fov DEG       angle the screen subtends (default 60)\n"
            "  --noise S              sensor noise, grey levels of 255 (default 2)\n"
            "  --blur S               optical blur sigma, px (default 0.8)\n"
            "  --gamma G              encoding gamma (default 2.2)\n"
            "  --vignetting V         light falloff 0..1 at the image-circle rim (default 0.3)\n"
            "  --supersample N        samples per pixel per axis (default 4)\n"
            "  --no-clutter           plain grey background instead of a cluttered scene\n"
            "  --seed N               scene and noise seed (default 1)\n"
            "  --bits 8|16            PNG bit depth (default 8)\n"
            "  --no-white-black       leave out the white and black reference frames\n"
            "%s"
            "Output:\n"
            "  -o SESSION             output folder (must not exist or be empty)\n"
            "  --force                replace an existing non-empty SESSION\n"
            "  -q, --quiet            no summary on standard output\n"
            "  -h, --help             this help\n"
            "  --version              the version\n"
            "\n"
            "Exit status: 0 success, 1 rendering or writing failed, 2 usage error.\n",
            eigcal_effects_help());
}

enum {
    OPT_FORCE, OPT_NO_CLUTTER, OPT_NO_WHITE_BLACK, OPT_O, OPT_LENS, OPT_BASE, OPT_CIRCLE_FOV,
    OPT_SIZE, OPT_POSITIONS, OPT_ANGLES, OPT_PERIOD, OPT_SCREEN_FOV, OPT_NOISE, OPT_BLUR,
    OPT_GAMMA, OPT_VIGNETTING, OPT_SUPERSAMPLE, OPT_SEED, OPT_BITS, OPT_EFFECT
};

#define NEEDS "option %s needs a value"
static const struct eigcal_cli_option options[] = {
    /* lens */
    {"--lens", NULL, 1, OPT_LENS, NEEDS}, {"--base", NULL, 1, OPT_BASE, NEEDS},
    {"--circle-fov", NULL, 1, OPT_CIRCLE_FOV, NEEDS},
    /* scene and camera */
    {"--size", NULL, 1, OPT_SIZE, NEEDS}, {"--positions", NULL, 1, OPT_POSITIONS, NEEDS},
    {"--angles", NULL, 1, OPT_ANGLES, NEEDS}, {"--period", NULL, 1, OPT_PERIOD, NEEDS},
    {"--screen-fov", NULL, 1, OPT_SCREEN_FOV, NEEDS},
    {"--noise", NULL, 1, OPT_NOISE, NEEDS}, {"--blur", NULL, 1, OPT_BLUR, NEEDS},
    {"--gamma", NULL, 1, OPT_GAMMA, NEEDS}, {"--vignetting", NULL, 1, OPT_VIGNETTING, NEEDS},
    {"--supersample", NULL, 1, OPT_SUPERSAMPLE, NEEDS}, {"--seed", NULL, 1, OPT_SEED, NEEDS},
    {"--bits", NULL, 1, OPT_BITS, NEEDS}, {"--no-clutter", NULL, 0, OPT_NO_CLUTTER, NULL},
    {"--no-white-black", NULL, 0, OPT_NO_WHITE_BLACK, NULL},
    {"--effect", NULL, 1, OPT_EFFECT, NEEDS},
    /* output */
    {"-o", NULL, 1, OPT_O, NEEDS}, {"--force", NULL, 0, OPT_FORCE, NULL},
    {NULL, NULL, 0, 0, NULL}};

static const struct eigcal_cli_rename renamed[] = {
    {"--projection", "--base"}, {"--fov", "--circle-fov"}, {NULL, NULL}};

/* What the command line asks for besides the session options. */
struct request {
    const char *out, *lens_path, *base;
    int width, height, have_size, have_fov, quiet;
    double fov;
    struct eigcal_effects *fx; /* --effect, rendered through o->render.effects */
    struct eigcal_synth_options *o;
};

/* One option or operand into the request (user) and its session options. */
static int take(void *user, int k, const char *arg, const char *v)
{
    struct request *q = user;
    struct eigcal_render_options *ro = &q->o->render;
    const char *bad = NULL;
    char err[256];
    int rc;
    const struct eigcal_cli_number numbers[] = {
        {OPT_POSITIONS, 1, EIGCAL_SYNTH_MAX_POSITIONS, NULL, &q->o->positions,
         "bad --positions '%s': an integer 1..1000", EIGCAL_CLI_STRICT},
        {OPT_PERIOD, 2.0, HUGE_VAL, &q->o->period_px, NULL, "bad --period '%s': pixels, at least 2",
         EIGCAL_CLI_STRICT},
        {OPT_NOISE, 0.0, 255.0, &ro->noise_sigma, NULL, "bad --noise '%s': grey levels 0..255",
         EIGCAL_CLI_STRICT},
        {OPT_BLUR, 0.0, 50.0, &ro->blur_sigma, NULL, "bad --blur '%s': sigma in px, 0..50",
         EIGCAL_CLI_STRICT},
        {OPT_GAMMA, 0.1, 10.0, &ro->gamma, NULL, "bad --gamma '%s': 0.1..10", EIGCAL_CLI_STRICT},
        {OPT_VIGNETTING, 0.0, 1.0, &ro->vignetting, NULL, "bad --vignetting '%s': 0..1",
         EIGCAL_CLI_STRICT},
        {OPT_SUPERSAMPLE, 1, 32, NULL, &ro->supersample, "bad --supersample '%s': an integer 1..32",
         EIGCAL_CLI_STRICT},
        {0, 0.0, 0.0, NULL, NULL, NULL, 0}};
    if ((rc = eigcal_cli_number_option(TOOL, numbers, k, v)) != 0)
        return rc == 2 ? 2 : 0;
    switch (k) {
    case EIGCAL_CLI_OPERAND:
        return eigcal_cli_usage_errorf(
            TOOL, "unexpected argument '%s' (the output folder goes after -o)", arg);
    case OPT_FORCE: q->o->force = 1; break;
    case OPT_NO_CLUTTER: ro->clutter = 0; break;
    case OPT_NO_WHITE_BLACK: q->o->white_black = 0; break;
    case OPT_O: q->out = v; break;
    case OPT_LENS: q->lens_path = v; break;
    case OPT_BASE:
        if (eigcal_projection_from_name(v) < 0)
            bad = "unknown base projection '%s' (stereographic, equidistant, equisolid, "
                  "orthographic, perspective)";
        q->base = v;
        break;
    case OPT_CIRCLE_FOV:
        q->fov = eigcal_cli_real_in(v, 0.0, 360.0, 1, &bad,
                                    "bad --circle-fov '%s': degrees in (0, 360]");
        q->have_fov = 1;
        break;
    case OPT_SIZE:
        /* A lowercase x only, as this tool has always read WxH. */
        if (strchr(v, 'X') != NULL
            || eigcal_cli_parse_size(v, 16, 8192, &q->width, &q->height) != 0)
            bad = "bad --size '%s': expected WxH, 16..8192 each";
        q->have_size = 1;
        break;
    case OPT_ANGLES:
        if (eigcal_cli_parse_list(v, q->o->angles, EIGCAL_SYNTH_MAX_ANGLES, &q->o->nangles) != 0)
            bad = "bad --angles '%s': comma-separated degrees (at most 32)";
        break;
    case OPT_SCREEN_FOV:
        q->o->screen_fov = eigcal_cli_real_in(v, 1.0, 150.0, 0, &bad,
                                           "bad --screen-fov '%s': degrees in (1, 150)");
        if (q->o->screen_fov == 1.0 || q->o->screen_fov == 150.0)
            bad = "bad --screen-fov '%s': degrees in (1, 150)";
        break;
    case OPT_SEED:
        ro->seed = (unsigned long)eigcal_cli_int_in(v, 0, 2147483647L, &bad,
                                         "bad --seed '%s': an integer 0..2147483647");
        break;
    case OPT_BITS:
        ro->bits = (int)eigcal_cli_int_in(v, 8, 16, &bad, "bad --bits '%s': 8 or 16");
        if (ro->bits != 8 && ro->bits != 16) bad = "bad --bits '%s': 8 or 16";
        break;
    case OPT_EFFECT:
        if (eigcal_effects_parse(q->fx, v, err, sizeof err) != 0)
            return eigcal_cli_usage_errorf(TOOL, "bad --effect: %s", err);
        break;
    }
    if (bad != NULL)
        return eigcal_cli_usage_errorf(TOOL, bad, v);
    return 0;
}

/* Parse argv into o and q: -1 to go on, else the exit status. */
static int parse(int argc, char **argv, struct eigcal_synth_options *o, struct request *q)
{
    struct eigcal_cli cli;
    char err[256];
    int rc;

    eigcal_cli_init(&cli, TOOL, argc, argv, options, usage);
    cli.unknown_fmt = "unknown option '%s'";
    cli.renamed = renamed;
    q->o = o;
    if ((rc = eigcal_cli_parse(&cli, take, q)) >= 0)
        return rc;
    q->quiet = cli.quiet;
    if (q->out == NULL)
        return eigcal_cli_usage_errorf(TOOL, "%s", "no output folder: give -o SESSION");
    if (q->lens_path != NULL && q->base != NULL)
        return eigcal_cli_usage_errorf(TOOL, "%s", "give either --lens or --base, not both");
    if (q->have_fov && q->base == NULL)
        return eigcal_cli_mode_error(TOOL, "--circle-fov", "the default lens or --lens (it "
                                     "goes with --base)");
    if (eigcal_synth_check_angles(o->angles, o->nangles, err, sizeof err) != 0)
        return eigcal_cli_usage_errorf(TOOL, "%s", err);
    return -1;
}

/* The lens of q into lens (and the field stop into o): 0, or the exit status. */
static int make_lens(struct request *q, struct eigcal_synth_options *o, struct eigcal_model *lens)
{
    static struct eigcal_calib calib;
    char err[4200];
    if (q->lens_path != NULL) {
        if (eigcal_calib_read(q->lens_path, &calib, err, sizeof err) != 0) {
            fprintf(stderr, TOOL ": error: %s\n", err);
            return 1;
        }
        *lens = calib.model;
        if (!q->have_size) {
            q->width = calib.width;
            q->height = calib.height;
        }
    } else if (q->base != NULL) {
        int proj = eigcal_projection_from_name(q->base);
        double lim = eigcal_projection_theta_limit(proj) * 360.0 / EIGCAL_PI;
        if (q->fov > lim || (proj == EIGCAL_PROJ_PERSPECTIVE && q->fov >= lim))
            return eigcal_cli_usage_errorf(TOOL, "--circle-fov too wide for base %s", q->base);
        o->render.max_theta_deg = 0.5 * q->fov;
        if (eigcal_synth_circle_lens(proj, q->fov, q->width, q->height, lens) != 0) {
            fprintf(stderr, TOOL ": error: cannot make a %s lens of %g degrees\n", q->base,
                    q->fov);
            return 2;
        }
    } else if (eigcal_synth_default_lens(q->width, q->height, lens) != 0) {
        fprintf(stderr, TOOL ": error: the default lens is invalid (a bug)\n");
        return 1;
    }
    return 0;
}

int main(int argc, char **argv)
{
    static struct eigcal_effects fx;
    struct request q = {NULL, NULL, NULL, 640, 480, 0, 0, 0, 200.0, &fx, NULL};
    struct eigcal_synth_options o;
    struct eigcal_synth_result res;
    struct eigcal_model lens;
    char outbuf[4096], err[8700];
    int i, rc;

    eigcal_synth_options_default(&o);
    eigcal_effects_default(&fx);
    o.render.effects = &fx;
    o.tool = TOOL;
    if ((rc = parse(argc, argv, &o, &q)) >= 0)
        return rc;
    if (strlen(q.out) >= sizeof outbuf)
        return eigcal_cli_usage_errorf(TOOL, "%s", "output folder name too long");
    strcpy(outbuf, q.out);
    for (i = (int)strlen(outbuf); i > 1 && outbuf[i - 1] == '/'; i--)
        outbuf[i - 1] = '\0'; /* "dir/" renders into "dir.tmpXXXXXX", not "dir/.tmp..." */
    if ((rc = make_lens(&q, &o, &lens)) != 0)
        return rc;
    rc = eigcal_synth_session_write(outbuf, &lens, q.width, q.height, &o, &res, err, sizeof err);
    if (rc != 0) {
        fprintf(stderr, TOOL ": error: %s\n", err);
        return rc == -EEXIST ? 2 : 1;
    }
    if (res.old_left)
        fprintf(stderr, TOOL ": warning: %s\n", err);
    if (!q.quiet)
        printf(TOOL ": wrote %d frames of %d positions (%dx%d, lens to %.1f deg) to %s\n",
               res.frames, o.positions, q.width, q.height, res.theta_deg, outbuf);
    return 0;
}
