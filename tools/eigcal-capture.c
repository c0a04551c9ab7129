/*
 * eigcal-capture: film the calibration patterns with a V4L2 camera while a screen shows them,
 * into a session folder (README.md, "File formats"). The state machine is host/capture/capture.h; this is its
 * command line, the devices and the terminal. See docs/capture.md.
 */
#include "host/capture/backends.h"
#include "host/capture/capture.h"
#include "host/capture/fbdisplay.h"
#include "host/capture/v4l2cap.h"
#include "host/util/cli.h"

#include <errno.h>
#include <signal.h>
#include <stdio.h>
#include <string.h>

#define TOOL "eigcal-capture"

static volatile sig_atomic_t stop_flag;

static void on_signal(int sig)
{
    (void)sig;
    stop_flag = 1;
}

static void usage(FILE *out)
{
    fprintf(out,
            "Usage: " TOOL " [options] --display fb:/dev/fbN|none -o SESSION\n"
            "Film stripe patterns shown on a screen with a V4L2 camera, at several camera\n"
            "positions, into a session folder for eigcal-extract / eigcal-calibrate.\n"
            "\n"
            "Camera:\n"
            "  --device PATH          V4L2 capture device (default /dev/video0)\n"
            "  --size WxH             ask the driver for this size (default: its current one;\n"
            "                         the driver's answer is used and reported)\n"
            "  --format FOURCC        use this pixel format (default: the first the device\n"
            "                         offers of GREY Y16 YUYV UYVY NV12 MJPG, Bayer 8/10 bit)\n"
            "  --no-lock              leave auto exposure, gain and white balance alone\n"
            "  --warmup SEC           let auto exposure settle on the white screen this long\n"
            "                         before locking it (default 1)\n"
            "Screen:\n"
            "  --display fb:PATH      draw on a Linux framebuffer (16, 24 or 32 bpp)\n"
            "  --display none         another computer drives the screen: the patterns are\n"
            "                         written once to SESSION/patterns/ and you are asked to\n"
            "                         show each one\n"
            "  --screen WxH           pattern size for --display none (default 1920x1080)\n"
            "  --period PX            stripe period in screen pixels (default: width / 8)\n"
            "  --angles A,B,...       stripe angles, degrees (default 0,45,90,135)\n"
            "Session:\n"
            "  -o SESSION             the session folder (created; must not hold a session\n"
            "                         unless --resume)\n"
            "  --positions N          camera positions to capture (default 8)\n"
            "  --resume               add N positions to the session in SESSION\n"
            "  --interval SEC         unattended rig: wait SEC seconds between positions\n"
            "                         instead of asking to press Enter\n"
            "  --timeout SEC          give up on a pattern not seen within SEC (default 5)\n"
            "  --settle N             consecutive agreeing frames to accept one (default 2)\n"
            "  --stable LEVEL         mean grey difference two agreeing frames may have\n"
            "                         (default 4)\n"
            "Feedback:\n"
            "  --fov DEG              nominal lens field of view across the shorter image\n"
            "                         side, for the coverage report (default 180)\n"
            "  --coverage PNG         write a coverage picture after each position\n"
            "  --no-feedback          skip the line extraction after each position\n"
            "  -h, --help             this help\n"
            "  --version              the version\n"
            "\n"
            "Exit status: 0 success; 1 the capture failed (device vanished, pattern not seen,\n"
            "disk full, interrupted: the session so far stays valid); 2 usage error.\n");
}

/* The terminal side of the run: messages, Enter, Ctrl-C. */
static void on_message(void *user, int level, const char *text)
{
    static const char *const prefix[] = {"", TOOL ": ", TOOL ": warning: ", TOOL ": error: "};
    (void)user;
    if (level == EIGCAL_CAPTURE_INFO) {
        printf("%s\n", text);
        fflush(stdout);
    } else {
        fflush(stdout);
        fprintf(stderr, "%s%s\n", prefix[level], text);
    }
}

/* Ask, then read a line from stdin: 0, EIGCAL_CAPTURE_STOP at end of input or on Ctrl-C. */
static int on_ask(void *user, const char *prompt)
{
    char line[256];
    (void)user;
    printf("%s\n", prompt);
    fflush(stdout);
    for (;;) {
        if (!stop_flag && fgets(line, sizeof line, stdin) != NULL)
            return 0;
        if (stop_flag || !ferror(stdin) || errno != EINTR)
            return EIGCAL_CAPTURE_STOP;
        clearerr(stdin); /* a signal that does not stop the run */
    }
}

static int on_stop(void *user)
{
    (void)user;
    return stop_flag;
}

/* The tool's own settings besides the run's options. */
struct tool {
    const char *device, *fb_path;
    int screen_w, screen_h, req_w, req_h;
    uint32_t fourcc;
};

enum { OPT_RESUME, OPT_NO_LOCK, OPT_NO_FEEDBACK, OPT_DEVICE, OPT_DISPLAY, OPT_O, OPT_POSITIONS,
       OPT_INTERVAL, OPT_TIMEOUT, OPT_WARMUP, OPT_SETTLE, OPT_STABLE, OPT_PERIOD, OPT_ANGLES,
       OPT_SIZE, OPT_FORMAT, OPT_FOV, OPT_COVERAGE };

static const struct eigcal_cli_option options[] = {
    {"--resume", NULL, 0, OPT_RESUME, NULL},
    {"--no-lock", NULL, 0, OPT_NO_LOCK, NULL},
    {"--no-feedback", NULL, 0, OPT_NO_FEEDBACK, NULL},
    {"--device", NULL, 1, OPT_DEVICE, "option %s needs a value"},
    {"--display", NULL, 1, OPT_DISPLAY, "option %s needs a value"},
    {"-o", NULL, 1, OPT_O, "option %s needs a value"},
    {"--output", NULL, 1, OPT_O, "option %s needs a value"},
    {"--positions", NULL, 1, OPT_POSITIONS, "option %s needs a value"},
    {"--interval", NULL, 1, OPT_INTERVAL, "option %s needs a value"},
    {"--timeout", NULL, 1, OPT_TIMEOUT, "option %s needs a value"},
    {"--warmup", NULL, 1, OPT_WARMUP, "option %s needs a value"},
    {"--settle", NULL, 1, OPT_SETTLE, "option %s needs a value"},
    {"--stable", NULL, 1, OPT_STABLE, "option %s needs a value"},
    {"--period", NULL, 1, OPT_PERIOD, "option %s needs a value"},
    {"--angles", NULL, 1, OPT_ANGLES, "option %s needs a value"},
    {"--size", NULL, 1, OPT_SIZE, "option %s needs a value"},
    {"--screen", NULL, 1, OPT_SIZE, "option %s needs a value"},
    {"--format", NULL, 1, OPT_FORMAT, "option %s needs a value"},
    {"--fov", NULL, 1, OPT_FOV, "option %s needs a value"},
    {"--coverage", NULL, 1, OPT_COVERAGE, "option %s needs a value"},
    {NULL, NULL, 0, 0, NULL}};

/* Parse the command line into o and t: -1 to go on, else the exit status. */
static int parse(int argc, char **argv, struct eigcal_capture_options *o, struct tool *t)
{
    struct eigcal_cli cli;
    int k;
    eigcal_cli_init(&cli, TOOL, argc, argv, options, usage);
    cli.unknown_fmt = "unknown option %s";
    while ((k = eigcal_cli_next(&cli)) != EIGCAL_CLI_END) {
        const char *arg = cli.arg, *val = cli.value;
        const char *bad = NULL; /* the usage message for a bad value */
        double d = 0.0;
        long l = 0;
        switch (k) {
        case EIGCAL_CLI_EXIT:
            return cli.status;
        case EIGCAL_CLI_OPERAND:
            return eigcal_cli_usage_errorf(TOOL, "unexpected argument '%s'", arg);
        case OPT_RESUME:
            o->resume = 1;
            break;
        case OPT_NO_LOCK:
            o->lock = 0;
            break;
        case OPT_NO_FEEDBACK:
            o->feedback = 0;
            break;
        case OPT_DEVICE:
            t->device = o->camera_name = val;
            break;
        case OPT_DISPLAY:
            if (strncmp(val, "fb:", 3) == 0 && val[3] != '\0')
                t->fb_path = o->display_name = val + 3;
            else if (strcmp(val, "none") == 0)
                t->fb_path = NULL, o->display_name = val;
            else
                bad = "--display wants fb:/dev/fbN or none, not '%s'";
            break;
        case OPT_O:
            o->outdir = val;
            break;
        case OPT_POSITIONS:
            if (eigcal_cli_parse_long(val, 1, 1000, &l) != 0)
                bad = "--positions wants a count 1..1000, not '%s'";
            o->positions = (int)l;
            break;
        case OPT_INTERVAL:
            if (eigcal_cli_parse_double_strict(val, &d) != 0 || d < 0.0 || d > 86400.0)
                bad = "--interval wants seconds >= 0, not '%s'";
            o->interval = d;
            break;
        case OPT_TIMEOUT:
            if (eigcal_cli_parse_double_strict(val, &d) != 0 || d <= 0.0 || d > 3600.0)
                bad = "--timeout wants seconds > 0, not '%s'";
            o->timeout = d;
            break;
        case OPT_WARMUP:
            if (eigcal_cli_parse_double_strict(val, &d) != 0 || d < 0.0 || d > 60.0)
                bad = "--warmup wants seconds 0..60, not '%s'";
            o->warmup = d;
            break;
        case OPT_SETTLE:
            if (eigcal_cli_parse_long(val, 1, 100, &l) != 0)
                bad = "--settle wants a count 1..100, not '%s'";
            o->settle = (int)l;
            break;
        case OPT_STABLE:
            if (eigcal_cli_parse_double_strict(val, &d) != 0 || d <= 0.0 || d > 255.0)
                bad = "--stable wants a grey level difference in (0, 255], not '%s'";
            o->stable = d;
            break;
        case OPT_PERIOD:
            if (eigcal_cli_parse_double_strict(val, &d) != 0 || d < 4.0)
                bad = "--period wants screen pixels >= 4, not '%s'";
            o->period = d;
            break;
        case OPT_ANGLES:
            if (eigcal_cli_parse_list(val, o->angles, EIGCAL_CAPTURE_MAX_ANGLES, &o->nangles) != 0)
                bad = "--angles wants degrees A,B,... (at most 32), not '%s'";
            break;
        case OPT_SIZE: {
            int scr = arg[3] == 'c';
            /* A lowercase x only, as this tool has always read WxH. */
            if (strchr(val, 'X') != NULL ||
                eigcal_cli_parse_size(val, 16, 32768, scr ? &t->screen_w : &t->req_w,
                                      scr ? &t->screen_h : &t->req_h) != 0)
                bad = scr ? "--screen wants WxH, not '%s'" : "--size wants WxH, not '%s'";
            break;
        }
        case OPT_FORMAT:
            t->fourcc = eigcal_v4l2cap_fourcc_parse(val);
            if (t->fourcc == 0 || !eigcal_v4l2cap_supported(t->fourcc, 2, 2, NULL, NULL))
                bad = "--format wants one of GREY Y16 YUYV UYVY NV12 NM12 MJPG "
                    "JPEG BA81 GBRG GRBG RGGB BG10 GB10 BA10 RG10, not '%s'";
            break;
        case OPT_FOV:
            if (eigcal_cli_parse_double_strict(val, &d) != 0 || d <= 0.0 || d > 360.0)
                bad = "--fov wants degrees in (0, 360], not '%s'";
            o->fov = d;
            break;
        case OPT_COVERAGE:
            o->coverage_png = val;
            break;
        }
        if (bad != NULL)
            return eigcal_cli_usage_errorf(TOOL, bad, val);
    }
    if (o->outdir == NULL)
        return eigcal_cli_usage_errorf(TOOL, "%s", "no session folder: give -o SESSION");
    if (o->display_name == NULL)
        return eigcal_cli_usage_errorf(
            TOOL, "%s", "no screen: give --display fb:/dev/fbN or --display none");
    if (t->fb_path == NULL && o->interval >= 0.0)
        return eigcal_cli_usage_errorf(
            TOOL, "%s", "--interval needs --display fb:... (with --display none someone "
            "shows each pattern)");
    return -1;
}

/* The screen and the camera, described on stdout: 0, or the -errno of the device that
 * failed with err filled. */
static int open_devices(const struct tool *t, struct eigcal_fbdisplay *fb,
                        struct eigcal_v4l2cap *cam, char *err, size_t errlen)
{
    char fcc[5];
    int rc;
    if (t->fb_path != NULL) {
        if ((rc = eigcal_fbdisplay_open(fb, t->fb_path, err, errlen)) != 0)
            return rc;
        printf("screen: %s, %dx%d, %d bits per pixel\n", t->fb_path, fb->xres, fb->yres,
               fb->bpp);
    }
    rc = eigcal_v4l2cap_open(cam, t->device, t->req_w, t->req_h, t->fourcc, err, errlen);
    if (rc != 0)
        return rc;
    printf("camera: %s (%s), %s %dx%d%s, %s\n", t->device, cam->card,
           eigcal_v4l2cap_fourcc_str(cam->fourcc, fcc), cam->width, cam->height,
           (t->req_w > 0 && (t->req_w != cam->width || t->req_h != cam->height))
               ? " (the driver's answer to the size asked)" : "",
           cam->mplane ? "multi-planar" : "single-planar");
    if (cam->out_width != cam->width)
        printf("raw Bayer: frames are binned 2x2 to %dx%d grey\n", cam->out_width, cam->out_height);
    return 0;
}

int main(int argc, char **argv)
{
    static struct eigcal_v4l2cap cam;
    static struct eigcal_fbdisplay fb;
    struct eigcal_capture_options o;
    struct eigcal_capture_result res;
    struct eigcal_capture_events ev = {NULL, on_message, on_ask, on_stop, NULL};
    struct eigcal_capture_camera camif;
    struct eigcal_capture_display disp;
    struct eigcal_capture_manual manual;
    struct eigcal_capture_clock clk;
    struct tool t = {"/dev/video0", NULL, 1920, 1080, 0, 0, 0};
    struct sigaction sa;
    char err[8400];
    int rc, i, status = 1, sigs[3] = {SIGINT, SIGTERM, SIGHUP};

    eigcal_capture_options_default(&o);
    o.camera_name = t.device;
    o.display_name = NULL; /* required */
    if ((rc = parse(argc, argv, &o, &t)) >= 0)
        return rc;
    /* The session folder first: a read-only one is found before any device is touched. */
    rc = eigcal_capture_prepare(&o, &ev, &res);
    if (rc == EIGCAL_CAPTURE_EXISTS)
        return eigcal_cli_usage_errorf(TOOL, "%s already holds a session; add --resume to add "
                                       "positions to it, or choose another folder", o.outdir);
    if (rc != 0) {
        eigcal_capture_result_free(&res);
        return 1;
    }
    /* Ctrl-C and kill stop at the next frame; what is written stays valid. */
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    sigemptyset(&sa.sa_mask);
    sa.sa_flags = 0; /* no SA_RESTART: a read of stdin returns at once */
    for (i = 0; i < 3; i++)
        sigaction(sigs[i], &sa, NULL);
    cam.fd = fb.fd = -1;
    if (open_devices(&t, &fb, &cam, err, sizeof err) != 0) {
        fprintf(stderr, TOOL ": error: %s\n", err); /* nothing was written */
    } else {
        if (t.fb_path != NULL)
            eigcal_capture_display_fb(&disp, &fb);
        else
            eigcal_capture_display_manual(&disp, &manual, &ev, o.outdir, t.screen_w, t.screen_h);
        eigcal_capture_camera_v4l2(&camif, &cam);
        eigcal_capture_clock_monotonic(&clk);
        status = eigcal_capture_run(&o, &camif, &disp, &clk, &ev, &res) == 0 ? 0 : 1;
    }
    if (res.session.nframes > 0)
        printf("session %s: %d frames; next: eigcal-calibrate %s -o calib.json\n", o.outdir,
               res.session.nframes, o.outdir);
    if (status != 0 && res.vanished)
        fprintf(stderr, TOOL ": the camera is gone; reconnect it and add positions with "
                "--resume\n");
    eigcal_v4l2cap_close(&cam);
    eigcal_fbdisplay_close(&fb);
    eigcal_capture_result_free(&res);
    return status;
}
