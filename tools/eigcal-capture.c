/*
 * eigcal-capture: film the calibration patterns with a V4L2 camera while a screen shows them,
 * into a session folder (README.md, "File formats"). The state machine is host/capture/capture.h; this is its
 * command line, the devices and the terminal. See docs/capture.md.
 */
#include "host/capture/backends.h"
#include "host/capture/capture.h"
#include "host/capture/capture_args.h"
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
            "Usage: " TOOL " [options] --display fb:/dev/fbN|drm:/dev/dri/cardN|http:ADDR:PORT|none\n"
            "       -o SESSION\n"
            "Film stripe patterns shown on a screen with a V4L2 camera, at several camera\n"
            "positions, into a session folder for eigcal-extract / eigcal-calibrate.\n"
            "\n"
            "Camera:\n"
            "  --device PATH          V4L2 capture device (default /dev/video0)\n"
            "  --size WxH             ask the driver for this size (default: its current one;\n"
            "                         the driver's answer is used and reported)\n"
            "  --pixel-format FOURCC  use this pixel format (default: the first the device\n"
            "                         offers of GREY Y16 YUYV UYVY NV12 MJPG, Bayer 8/10 bit)\n"
            "  --no-lock              leave auto exposure, gain and white balance alone\n"
            "                         (locked by default, and put back at exit)\n"
            "  --mains 50|60          the mains frequency: the camera's power-line filter is\n"
            "                         set to it (default: left as it is)\n"
            "  --warmup SEC           let auto exposure settle on the white screen this long\n"
            "                         before locking it (default 1)\n"
            "Screen:\n"
            "  --display fb:PATH      draw on a Linux framebuffer (16, 24 or 32 bpp)\n"
            "  --display drm:PATH[:CONNECTOR]\n"
            "                         drive a screen through DRM/KMS (/dev/dri/card0): the\n"
            "                         first connected connector, or the one named (HDMI-A-1)\n"
            "                         or numbered, in its preferred mode, page-flipped; run\n"
            "                         from a text console (no compositor holds the screen)\n"
            "  --display http:ADDR:PORT  serve the patterns to a browser: listen on ADDR\n"
            "                         (this machine's address, 127.0.0.1, or 0.0.0.0 for\n"
            "                         all) at PORT (0: any free port) and print a URL with a\n"
            "                         secret token; open it on the screen, full screen (click\n"
            "                         the page or press F11). The page paints each pattern\n"
            "                         pixel for pixel and reports when it is on screen; a\n"
            "                         page closed or reloaded mid-position makes the position\n"
            "                         be taken again once it is back. Requests without the\n"
            "                         token get 403\n"
            "  --wait-browser SEC     how long to wait for the page to be opened (or opened\n"
            "                         again) before giving up (default 60)\n"
            "  --display none         another computer drives the screen: the patterns are\n"
            "                         written once to SESSION/patterns/ and you are asked to\n"
            "                         show each one\n"
            "  --screen WxH           pattern size for --display none (default 1920x1080)\n"
            "                         and http (default: the page's size when it connects)\n"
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
            "  --lens-fov DEG         nominal lens field of view across the shorter image\n"
            "                         side, for the coverage report (default 180)\n"
            "  --coverage PNG         write a coverage picture after each position\n"
            "  --no-feedback          skip the line extraction after each position\n"
            "  -q, --quiet            no progress messages\n"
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
    if (level < EIGCAL_CAPTURE_WARNING && *(const int *)user)
        return; /* -q */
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

/* The screen and the camera, described on stdout: 0, or the -errno of the device that
 * failed with err filled. */
static int open_devices(struct eigcal_capture_args *t, const struct eigcal_capture_options *o,
                        const struct eigcal_capture_events *ev,
                        struct eigcal_capture_display *disp, struct eigcal_v4l2cap *cam,
                        char *err, size_t errlen)
{
    char fcc[5], desc[4400];
    int rc;
    rc = eigcal_capture_screen_open(&t->screen, disp, ev, o->outdir, t->screen_w, t->screen_h,
                                    desc, sizeof desc, err, errlen);
    if (rc != 0)
        return rc;
    if (t->screen.kind != EIGCAL_SCREEN_NONE)
        printf("screen: %s\n", desc);
    fflush(stdout);
    rc = eigcal_v4l2cap_open(cam, t->device, t->req_w, t->req_h, t->fourcc, err, errlen);
    if (rc != 0)
        return rc;
    cam->mains = t->mains;
    printf("camera: %s (%s), %s %dx%d%s, %s\n", t->device, cam->card,
           eigcal_v4l2cap_fourcc_str(cam->fourcc, fcc), cam->width, cam->height,
           (t->req_w > 0 && (t->req_w != cam->width || t->req_h != cam->height))
               ? " (the driver's answer to the size asked)" : "",
           cam->mplane ? "multi-planar" : "single-planar");
    if (cam->out_width != cam->width)
        printf("raw Bayer: frames are binned 2x2 to %dx%d grey\n", cam->out_width, cam->out_height);
    fflush(stdout);
    rc = eigcal_capture_screen_ready(&t->screen, disp, ev, o->interval < 0.0,
                                     t->screen_given ? t->screen_w : 0, t->screen_h, desc,
                                     sizeof desc, err, errlen);
    if (rc == 0 && desc[0] != '\0')
        printf("screen: %s\n", desc);
    return rc;
}

int main(int argc, char **argv)
{
    static struct eigcal_v4l2cap cam;
    static struct eigcal_capture_args t;
    struct eigcal_capture_options o;
    struct eigcal_capture_result res;
    struct eigcal_capture_events ev = {NULL, on_message, on_ask, on_stop, NULL};
    struct eigcal_capture_camera camif;
    struct eigcal_capture_display disp;
    struct eigcal_capture_clock clk;
    struct sigaction sa;
    char err[8400];
    const char *hint;
    int rc, i, status = 1, sigs[3] = {SIGINT, SIGTERM, SIGHUP};

    eigcal_capture_options_default(&o);
    if ((rc = eigcal_capture_args_parse(argc, argv, usage, &o, &t)) >= 0)
        return rc;
    ev.user = &t.quiet;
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
    cam.fd = -1;
    memset(&disp, 0, sizeof disp); /* hooks a backend does not set stay NULL */
    if (open_devices(&t, &o, &ev, &disp, &cam, err, sizeof err) != 0) {
        fprintf(stderr, TOOL ": error: %s\n", err); /* nothing was written */
    } else {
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
    if (status != 0 && (hint = eigcal_capture_screen_hint(&t.screen)) != NULL)
        fprintf(stderr, TOOL ": error: %s: %s\n", o.display_name, hint);
    if (cam.nsaved > 0) {
        int n = cam.nsaved, back = eigcal_v4l2cap_restore_controls(&cam);
        if (back == n)
            fprintf(stderr, TOOL ": camera controls put back as they were (%d)\n", back);
        else
            fprintf(stderr, TOOL ": warning: %d of %d camera controls could not be put back "
                    "(the camera is gone?)\n", n - back, n);
    }
    eigcal_v4l2cap_close(&cam);
    eigcal_capture_screen_close(&t.screen);
    eigcal_capture_result_free(&res);
    return status;
}
