/* host/capture/capture_args.c: eigcal-capture's command line (host/capture/capture_args.h). */
#include "host/capture/capture_args.h"

#include "host/capture/v4l2cap.h"
#include "host/util/cli.h"

#include <string.h>

#define TOOL "eigcal-capture"

enum { OPT_RESUME, OPT_NO_LOCK, OPT_NO_FEEDBACK, OPT_DEVICE, OPT_DISPLAY, OPT_O, OPT_POSITIONS,
       OPT_INTERVAL, OPT_TIMEOUT, OPT_WARMUP, OPT_SETTLE, OPT_STABLE, OPT_PERIOD, OPT_ANGLES,
       OPT_SIZE, OPT_PIXEL_FORMAT, OPT_LENS_FOV, OPT_MAINS, OPT_WAIT_BROWSER, OPT_COVERAGE };

#define NEEDS "option %s needs a value"
static const struct eigcal_cli_option options[] = {
    /* camera */
    {"--device", NULL, 1, OPT_DEVICE, NEEDS}, {"--size", NULL, 1, OPT_SIZE, NEEDS},
    {"--pixel-format", NULL, 1, OPT_PIXEL_FORMAT, NEEDS}, {"--no-lock", NULL, 0, OPT_NO_LOCK, NULL},
    {"--warmup", NULL, 1, OPT_WARMUP, NEEDS}, {"--mains", NULL, 1, OPT_MAINS, NEEDS},
    /* screen */
    {"--display", NULL, 1, OPT_DISPLAY, NEEDS}, {"--screen", NULL, 1, OPT_SIZE, NEEDS},
    {"--wait-browser", NULL, 1, OPT_WAIT_BROWSER, NEEDS}, {"--period", NULL, 1, OPT_PERIOD, NEEDS}, {"--angles", NULL, 1, OPT_ANGLES, NEEDS},
    /* session */
    {"-o", "--output", 1, OPT_O, NEEDS}, {"--positions", NULL, 1, OPT_POSITIONS, NEEDS},
    {"--resume", NULL, 0, OPT_RESUME, NULL}, {"--interval", NULL, 1, OPT_INTERVAL, NEEDS},
    {"--timeout", NULL, 1, OPT_TIMEOUT, NEEDS}, {"--settle", NULL, 1, OPT_SETTLE, NEEDS},
    {"--stable", NULL, 1, OPT_STABLE, NEEDS},
    /* feedback */
    {"--lens-fov", NULL, 1, OPT_LENS_FOV, NEEDS}, {"--coverage", NULL, 1, OPT_COVERAGE, NEEDS},
    {"--no-feedback", NULL, 0, OPT_NO_FEEDBACK, NULL}, {NULL, NULL, 0, 0, NULL}};

static const struct eigcal_cli_rename renamed[] = {
    {"--fov", "--lens-fov"}, {"--format", "--pixel-format"}, {NULL, NULL}};

/* One option with a value into o or a: NULL, or the usage message for a bad value. */
static const char *take(int k, const char *arg, const char *val,
                        struct eigcal_capture_options *o, struct eigcal_capture_args *a)
{
    const char *bad = NULL;
    int scr;
    switch (k) {
    case OPT_DEVICE: a->device = o->camera_name = val; break;
    case OPT_DISPLAY:
        if (eigcal_capture_screen_parse(&a->screen, val) != 0)
            bad = strncmp(val, "http:", 5) == 0
                      ? "--display http wants http:ADDR:PORT (e.g. http:0.0.0.0:8080, "
                        "http:[::1]:8080), not '%s'"
                      : "--display wants fb:/dev/fbN, drm:/dev/dri/cardN[:CONNECTOR], "
                        "http:ADDR:PORT or none, not '%s'";
        o->display_name = a->screen.kind == EIGCAL_SCREEN_NONE   ? val
                          : a->screen.kind == EIGCAL_SCREEN_HTTP ? "the browser's page"
                                                                 : a->screen.path;
        break;
    case OPT_MAINS:
        a->mains = (int)eigcal_cli_int_in(val, 50, 60, &bad,
                                          "--mains wants 50 or 60 (Hz), not '%s'");
        if (a->mains != 50 && a->mains != 60)
            bad = "--mains wants 50 or 60 (Hz), not '%s'";
        break;
    case OPT_O: o->outdir = val; break;
    case OPT_ANGLES:
        bad = eigcal_cli_parse_list(val, o->angles, EIGCAL_CAPTURE_MAX_ANGLES, &o->nangles) == 0
                  ? NULL : "--angles wants degrees A,B,... (at most 32), not '%s'";
        break;
    case OPT_SIZE:
        scr = arg[3] == 'c';
        /* A lowercase x only, as this tool has always read WxH. */
        if (strchr(val, 'X') != NULL ||
            eigcal_cli_parse_size(val, 16, 32768, scr ? &a->screen_w : &a->req_w,
                                  scr ? &a->screen_h : &a->req_h) != 0)
            bad = scr ? "--screen wants WxH, not '%s'" : "--size wants WxH, not '%s'";
        break;
    case OPT_PIXEL_FORMAT:
        a->fourcc = eigcal_v4l2cap_fourcc_parse(val);
        if (a->fourcc == 0 || !eigcal_v4l2cap_supported(a->fourcc, 2, 2, NULL, NULL))
            bad = "--pixel-format wants one of GREY Y16 YUYV UYVY NV12 NM12 MJPG "
                  "JPEG BA81 GBRG GRBG RGGB BG10 GB10 BA10 RG10, not '%s'";
        break;
    case OPT_COVERAGE: o->coverage_png = val; break;
    }
    return bad;
}

/* The parse's state: where the options go and which were given. */
struct parse_state {
    struct eigcal_capture_options *o;
    struct eigcal_capture_args *a;
    const struct eigcal_cli_number *numbers;
    const char *given[OPT_COVERAGE + 1];
    int screen;
};

/* One argument of the loop (eigcal_cli_take_fn). */
static int take_arg(void *user, int k, const char *arg, const char *val)
{
    struct parse_state *p = user;
    const char *bad = NULL;
    int rc;
    if (k == EIGCAL_CLI_OPERAND)
        return eigcal_cli_usage_errorf(TOOL, "unexpected argument '%s'", arg);
    if (k < 0)
        return 0;
    p->given[k] = arg;
    p->screen |= k == OPT_SIZE && strcmp(arg, "--screen") == 0;
    if (k == OPT_RESUME) p->o->resume = 1;
    else if (k == OPT_NO_LOCK) p->o->lock = 0;
    else if (k == OPT_NO_FEEDBACK) p->o->feedback = 0;
    else if ((rc = eigcal_cli_number_option(TOOL, p->numbers, k, val)) == 2) return 2;
    else if (rc == 0) bad = take(k, arg, val, p->o, p->a);
    return bad != NULL ? eigcal_cli_usage_errorf(TOOL, bad, val) : 0;
}

int eigcal_capture_args_parse(int argc, char **argv, void (*usage)(FILE *),
                              struct eigcal_capture_options *o, struct eigcal_capture_args *a)
{
    struct eigcal_cli cli;
    struct parse_state p;
    int rc;
    const int S = EIGCAL_CLI_STRICT, SO = EIGCAL_CLI_STRICT | EIGCAL_CLI_OPEN_LO;
    const struct eigcal_cli_number numbers[] = {
        {OPT_WAIT_BROWSER, 0.0, 86400.0, &a->wait_browser, NULL,
         "--wait-browser wants seconds > 0, not '%s'", SO},
        {OPT_POSITIONS, 1, 1000, NULL, &o->positions, "--positions wants a count 1..1000, not '%s'", S},
        {OPT_INTERVAL, 0.0, 86400.0, &o->interval, NULL, "--interval wants seconds >= 0, not '%s'", S},
        {OPT_TIMEOUT, 0.0, 3600.0, &o->timeout, NULL, "--timeout wants seconds > 0, not '%s'", SO},
        {OPT_WARMUP, 0.0, 60.0, &o->warmup, NULL, "--warmup wants seconds 0..60, not '%s'", S},
        {OPT_SETTLE, 1, 100, NULL, &o->settle, "--settle wants a count 1..100, not '%s'", S},
        {OPT_STABLE, 0.0, 255.0, &o->stable, NULL,
         "--stable wants a grey level difference in (0, 255], not '%s'", SO},
        {OPT_PERIOD, 4.0, 1e300, &o->period, NULL, "--period wants screen pixels >= 4, not '%s'", S},
        {OPT_LENS_FOV, 0.0, 360.0, &o->fov, NULL, "--lens-fov wants degrees in (0, 360], not '%s'", SO},
        {0, 0.0, 0.0, NULL, NULL, NULL, 0}};
    memset(a, 0, sizeof *a);
    memset(&p, 0, sizeof p);
    p.o = o;
    p.a = a;
    p.numbers = numbers;
    a->device = "/dev/video0";
    a->screen_w = 1920;
    a->screen_h = 1080;
    eigcal_capture_screen_parse(&a->screen, "none");
    a->wait_browser = 60.0;
    o->camera_name = a->device;
    o->display_name = NULL; /* required */
    eigcal_cli_init(&cli, TOOL, argc, argv, options, usage);
    cli.unknown_fmt = "unknown option %s";
    cli.renamed = renamed;
    if ((rc = eigcal_cli_parse(&cli, take_arg, &p)) >= 0)
        return rc;
    a->quiet = cli.quiet;
    if (o->outdir == NULL)
        return eigcal_cli_usage_errorf(TOOL, "%s", "no session folder: give -o SESSION");
    if (o->display_name == NULL)
        return eigcal_cli_usage_errorf(
            TOOL, "%s", "no screen: give --display fb:/dev/fbN, drm:/dev/dri/cardN, "
            "http:ADDR:PORT or none");
    if (a->screen.kind == EIGCAL_SCREEN_NONE && o->interval >= 0.0)
        return eigcal_cli_usage_errorf(
            TOOL, "%s", "--interval needs a screen the tool drives (with --display none someone "
            "shows each pattern)");
    a->screen_given = p.screen;
    a->screen.wait_browser = a->wait_browser;
    if (p.given[OPT_WAIT_BROWSER] && a->screen.kind != EIGCAL_SCREEN_HTTP)
        return eigcal_cli_mode_error(TOOL, "--wait-browser", "a --display other than http:");
    if ((a->screen.kind == EIGCAL_SCREEN_FB || a->screen.kind == EIGCAL_SCREEN_DRM) && p.screen)
        return eigcal_cli_mode_error(TOOL, "--screen", "--display fb: or drm: (the screen's "
                                     "own size is used)");
    if (!o->feedback && (p.given[OPT_COVERAGE] || p.given[OPT_LENS_FOV]))
        return eigcal_cli_mode_error(TOOL, p.given[OPT_COVERAGE] ? "--coverage" : "--lens-fov",
                                     "--no-feedback (no coverage is measured)");
    return -1;
}
