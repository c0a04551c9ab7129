/*
 * eigcal-capture: film the calibration patterns with a V4L2 camera while a screen (a Linux
 * framebuffer, or a screen driven by another computer) shows them, into a session folder
 * (DESIGN.md). Per camera position: white, black, then each stripe angle with a blank
 * (black) screen between two angles. After each switch, frames exposed before it are
 * discarded (by their timestamps); a frame is accepted once it is stable and checked to
 * show the pattern (host/synth/pattern.h). Frames and session.txt are written atomically as they
 * arrive, so an interruption at any point leaves a valid session. See docs/capture.md.
 */
#include "eigcal/model.h"
#include "host/util/cli.h"
#include "host/extract/extract.h"
#include "host/capture/fbdisplay.h"
#include "host/io/lines_io.h"
#include "host/synth/pattern.h"
#include "host/io/png_io.h"
#include "host/io/session.h"
#include "host/capture/v4l2cap.h"

#include <errno.h>
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <time.h>
#include <unistd.h>

#define TOOL "eigcal-capture"
#define MAX_ANGLES 32
#define PI 3.14159265358979323846
#define NRINGS 7   /* coverage rings of 15 degrees */
#define NSECT 8    /* coverage sectors of 45 degrees */

static volatile sig_atomic_t stop_requested;

static void on_signal(int sig)
{
    (void)sig;
    stop_requested = 1;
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
            "\n"
            "Exit status: 0 success; 1 the capture failed (device vanished, pattern not seen,\n"
            "disk full, interrupted: the session so far stays valid); 2 usage error.\n");
}

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* ---- the run --------------------------------------------------------------------------- */

struct run {
    /* options */
    const char *device, *display, *outdir, *coverage_png;
    int use_fb, lock, feedback, settle, nangles, interval_set;
    int screen_w, screen_h, req_w, req_h;
    uint32_t fourcc;
    double period, timeout, stable, interval, fov, warmup;
    double angles[MAX_ANGLES];
    /* devices */
    struct eigcal_v4l2cap cam;
    struct eigcal_fbdisplay fb;
    struct eigcal_img8 screen; /* the picture being shown */
    /* frames */
    struct eigcal_img8 cur, last, accepted, prev_stripes;
    struct eigcal_img8 bright; /* a frame of the white screen, for unreferenced black checks */
    int have_prev_stripes, have_bright;
    struct eigcal_pattern_refs refs;
    /* session */
    struct eigcal_session sess;
    int position;
    double latency;   /* s, -1 until measured */
    double frame_dt;  /* s between frames, from timestamps */
    long stale, rejected, damaged;
    int vanished;
};

/* Outcomes of the capture steps besides 0. */
#define RUN_STOP (-1000)   /* Ctrl-C or end of input */

static const char *pattern_label(int kind, double angle, char *buf, size_t len)
{
    if (kind == EIGCAL_PATTERN_STRIPES)
        snprintf(buf, len, "stripes at %g degrees", angle);
    else
        snprintf(buf, len, "%s", kind == EIGCAL_PATTERN_WHITE ? "white" : "black");
    return buf;
}

/* Read a line from stdin: 0, RUN_STOP at end of input or on Ctrl-C. */
static int wait_enter(void)
{
    char line[256];
    fflush(stdout);
    for (;;) {
        if (stop_requested)
            return RUN_STOP;
        if (fgets(line, sizeof line, stdin) != NULL)
            return 0;
        if (ferror(stdin) && errno == EINTR && !stop_requested) {
            clearerr(stdin);
            continue;
        }
        return RUN_STOP;
    }
}

static void pattern_file(int kind, double angle, char *buf, size_t len)
{
    char tag[32];
    if (kind == EIGCAL_PATTERN_STRIPES) {
        eigcal_cli_angle_tag(angle, tag, sizeof tag);
        snprintf(buf, len, "patterns/%s.png", tag);
    } else {
        snprintf(buf, len, "patterns/%s.png", kind == EIGCAL_PATTERN_WHITE ? "white" : "black");
    }
}

/* Show a pattern; returns the time it is on screen (after the switch) in *t. */
static int show(struct run *r, int kind, double angle, double *t)
{
    int rc;
    if (r->use_fb) {
        rc = eigcal_pattern_render(&r->screen, kind, angle, r->period);
        if (rc == 0)
            rc = eigcal_fbdisplay_show(&r->fb, &r->screen);
        if (rc != 0) {
            fprintf(stderr, TOOL ": error: cannot draw on %s: %s\n", r->display, strerror(-rc));
            return rc;
        }
        *t = now_s();
        return 0;
    } else {
        char name[64], label[64];
        pattern_file(kind, angle, name, sizeof name);
        printf("show %s/%s (%s) full screen, then press Enter\n", r->outdir, name,
               pattern_label(kind, angle, label, sizeof label));
        rc = wait_enter();
        *t = now_s();
        return rc;
    }
}

static int copy_img(struct eigcal_img8 *dst, const struct eigcal_img8 *src)
{
    int y;
    if (dst->data == NULL && eigcal_img8_alloc(dst, src->width, src->height, 1) != 0)
        return -ENOMEM;
    for (y = 0; y < src->height; y++)
        memcpy(dst->data + (size_t)y * dst->stride, src->data + (size_t)y * src->stride,
               (size_t)src->width);
    return 0;
}

/* Describe a capture error and return it. */
static int capture_error(struct run *r, int rc, const char *what)
{
    if (rc == -ENODEV) {
        r->vanished = 1;
        fprintf(stderr,
                TOOL ": error: the camera %s vanished (unplugged or reset) while waiting for "
                "%s; the session so far is kept\n",
                r->device, what);
    } else if (rc != RUN_STOP) {
        fprintf(stderr, TOOL ": error: %s: capturing %s: %s\n", r->device, what, strerror(-rc));
    }
    return rc;
}

/* The fraction of pixels at least the mask level darker in frame than in bright: a black
 * screen after a white one, before there are references. */
static double darker_fraction(const struct eigcal_img8 *bright, const struct eigcal_img8 *frame)
{
    int x, y;
    size_t n = 0;
    for (y = 0; y < frame->height; y++) {
        const unsigned char *a = bright->data + (size_t)y * bright->stride;
        const unsigned char *b = frame->data + (size_t)y * frame->stride;
        for (x = 0; x < frame->width; x++)
            n += (int)a[x] - (int)b[x] > EIGCAL_PATTERN_MASK_LEVEL;
    }
    return (double)n / ((double)frame->width * (double)frame->height);
}

/* Switch the screen to the pattern and wait for an accepted frame of it, left in
 * r->accepted. check: 1 to test the frame against the pattern (needs the references). */
static int capture_pattern(struct run *r, int kind, double angle, int check)
{
    char label[64];
    double t_switch, deadline, t, min_ts;
    int rc, agree = 0, damaged_in_row = 0;
    long frames = 0;
    const struct eigcal_img8 *prev = NULL;

    pattern_label(kind, angle, label, sizeof label);
    rc = show(r, kind, angle, &t_switch);
    if (rc != 0)
        return rc;
    /* Frames exposed before the switch are of the old picture. Half the measured latency
     * more is safe to skip too; the pattern check catches the rest. */
    min_ts = t_switch + (r->latency > 0.0 ? 0.5 * r->latency : 0.0);
    deadline = t_switch + r->timeout;
    if (kind == EIGCAL_PATTERN_STRIPES && r->have_prev_stripes)
        prev = &r->prev_stripes;
    for (;;) {
        int left = (int)((deadline - now_s()) * 1e3);
        if (stop_requested)
            return RUN_STOP;
        if (left <= 0 && frames == 0) {
            fprintf(stderr, TOOL ": error: position %d: the camera delivered no frame for %g s "
                    "while waiting for %s (stalled driver or USB bandwidth; replug it and "
                    "resume)\n", r->position, r->timeout, label);
            return -ETIMEDOUT;
        }
        if (left <= 0) {
            fprintf(stderr,
                    TOOL ": error: position %d: no stable frame showing %s within %g s "
                    "(%ld frames too early, %ld not matching); check that the screen is in "
                    "view, bright enough and not reflecting, or raise --timeout\n",
                    r->position, label, r->timeout, r->stale, r->rejected);
            return -ETIMEDOUT;
        }
        rc = eigcal_v4l2cap_grab(&r->cam, left, &r->cur, &t, NULL);
        if (rc == -ETIMEDOUT)
            continue;
        if (rc == -EIO) {
            r->damaged++;
            if (++damaged_in_row >= 30)
                return capture_error(r, rc, label);
            continue;
        }
        if (rc != 0)
            return capture_error(r, rc, label);
        damaged_in_row = 0;
        frames++;
        if (t <= min_ts) {
            r->stale++;
            agree = 0;
            continue;
        }
        if (!check && kind == EIGCAL_PATTERN_BLACK && r->have_bright &&
            darker_fraction(&r->bright, &r->cur) < EIGCAL_PATTERN_MIN_SCREEN) {
            r->rejected++;
            agree = 0;
            continue;
        }
        if (check) {
            int c = eigcal_pattern_check(&r->refs, &r->cur, kind, prev);
            if (c != 0) {
                r->rejected++;
                agree = 0;
                continue;
            }
        }
        if (agree > 0 && eigcal_pattern_frame_diff(&r->refs, &r->cur, &r->last) > r->stable)
            agree = 0;
        agree++;
        if (copy_img(&r->last, &r->cur) != 0)
            return -ENOMEM;
        if (agree >= r->settle)
            break;
    }
    return copy_img(&r->accepted, &r->cur);
}

/* Save r->accepted as a frame of the session, then session.txt. */
static int save_frame(struct run *r, int kind, double angle)
{
    char name[64], tag[32], path[8192], err[8400];
    if (kind == EIGCAL_PATTERN_STRIPES) {
        eigcal_cli_angle_tag(angle, tag, sizeof tag);
        snprintf(name, sizeof name, "p%03d_%s.png", r->position, tag);
    } else {
        snprintf(name, sizeof name, "p%03d_%s.png", r->position,
                 kind == EIGCAL_PATTERN_WHITE ? "white" : "black");
    }
    snprintf(path, sizeof path, "%s/%s", r->outdir, name);
    if (eigcal_png_write8(path, &r->accepted, err, sizeof err) != 0) {
        fprintf(stderr, TOOL ": error: %s (disk full?); the session so far is kept\n", err);
        return -EIO;
    }
    if (eigcal_session_add(&r->sess, r->position, kind, angle, name) != 0) {
        fprintf(stderr, TOOL ": error: out of memory\n");
        return -ENOMEM;
    }
    if (eigcal_session_write(r->outdir, &r->sess, err, sizeof err) != 0) {
        r->sess.nframes--; /* not on disk: forget it */
        fprintf(stderr, TOOL ": error: %s; the previous session.txt is kept\n", err);
        return -EIO;
    }
    return 0;
}

/* At the start: let auto exposure settle on the white screen, lock it, and measure the
 * display-to-camera latency with a black-to-white switch. */
static int warm_up(struct run *r)
{
    char info[256];
    double t0, t, ts_switch;
    int rc, n = 0;

    rc = show(r, EIGCAL_PATTERN_WHITE, 0.0, &t0);
    if (rc != 0)
        return rc;
    /* Only frames exposed after the switch count (a queue of old frames arrives first); the
     * warm-up, from the first of them, must outlast the display latency, not known yet. */
    {
        double first = -1.0;
        for (;;) {
            double ts = 0.0;
            t = now_s();
            if (stop_requested)
                return RUN_STOP;
            if (t > t0 + r->warmup + r->timeout) {
                fprintf(stderr, TOOL ": error: the camera delivered %d frames in %g s: check "
                        "the device and its frame rate\n", n, t - t0);
                return -ETIMEDOUT;
            }
            rc = eigcal_v4l2cap_grab(&r->cam, 2000, &r->cur, &ts, NULL);
            if (rc == -EIO || rc == -ETIMEDOUT)
                continue;
            if (rc != 0)
                return capture_error(r, rc, "the first frames");
            if (ts <= t0)
                continue;
            if (first < 0.0)
                first = ts;
            if (++n >= 5 && ts >= first + r->warmup)
                break;
        }
    }
    if (r->lock) {
        double tl;
        eigcal_v4l2cap_lock_controls(&r->cam, info, sizeof info);
        printf("camera controls: %s\n", info);
        tl = now_s();
        /* The white screen at the locked exposure: two agreeing frames after the lock. */
        for (n = 0; n < 2;) {
            double ts = 0.0;
            if (stop_requested)
                return RUN_STOP;
            if (now_s() > tl + r->timeout) {
                fprintf(stderr, TOOL ": error: the picture does not settle after locking the "
                        "exposure; try --no-lock\n");
                return -ETIMEDOUT;
            }
            rc = eigcal_v4l2cap_grab(&r->cam, 2000, &r->cur, &ts, NULL);
            if (rc == -EIO || rc == -ETIMEDOUT)
                continue;
            if (rc != 0)
                return capture_error(r, rc, "the first frames");
            if (ts <= tl)
                continue;
            if (n > 0 && eigcal_pattern_frame_diff(NULL, &r->cur, &r->bright) > r->stable)
                n = 0;
            if (copy_img(&r->bright, &r->cur) != 0)
                return -ENOMEM;
            n++;
        }
    } else if (copy_img(&r->bright, &r->cur) != 0) {
        return -ENOMEM;
    }
    r->have_bright = 1;
    /* Dark reference, then the switch to white. */
    rc = capture_pattern(r, EIGCAL_PATTERN_BLACK, 0.0, 0);
    if (rc != 0)
        return rc;
    if ((rc = eigcal_pattern_refs_set_dark(&r->refs, &r->accepted)) != 0)
        return rc;
    rc = show(r, EIGCAL_PATTERN_WHITE, 0.0, &ts_switch);
    if (rc != 0)
        return rc;
    {
        double last_t = -1.0, dt_min = 0.0;
        for (;;) {
            if (stop_requested)
                return RUN_STOP;
            if (now_s() > ts_switch + r->timeout) {
                fprintf(stderr, TOOL ": error: the camera does not see the white screen within "
                        "%g s: point it at the screen and check the screen is on\n", r->timeout);
                return -ETIMEDOUT;
            }
            rc = eigcal_v4l2cap_grab(&r->cam, 1000, &r->cur, &t, NULL);
            if (rc == -EIO || rc == -ETIMEDOUT)
                continue;
            if (rc != 0)
                return capture_error(r, rc, "the latency measurement");
            /* The frame period: the shortest gap (damaged or dropped frames lengthen
             * others). */
            if (last_t > 0.0 && t > last_t && (dt_min == 0.0 || t - last_t < dt_min))
                dt_min = t - last_t;
            last_t = t;
            if (t > ts_switch &&
                eigcal_pattern_check(&r->refs, &r->cur, EIGCAL_PATTERN_WHITE, NULL) == 0)
                break;
        }
        r->latency = t - ts_switch;
        r->frame_dt = dt_min;
    }
    if (r->frame_dt > 0.0)
        printf("display-to-camera latency: %.0f ms (%.1f frames at %.1f fps)\n",
               1e3 * r->latency, r->latency / r->frame_dt, 1.0 / r->frame_dt);
    else
        printf("display-to-camera latency: %.0f ms\n", 1e3 * r->latency);
    return 0;
}

/* One position: white, black, stripes with blanks between. */
static int capture_position(struct run *r)
{
    int rc, i;

    /* The dark reference the white check compares with (fb only: with --display none
     * the white frame is accepted when stable and the mask is made from white and black). */
    if (r->use_fb) {
        rc = capture_pattern(r, EIGCAL_PATTERN_BLACK, 0.0, 0);
        if (rc != 0)
            return rc;
        if ((rc = eigcal_pattern_refs_set_dark(&r->refs, &r->accepted)) != 0)
            return rc;
    }
    rc = capture_pattern(r, EIGCAL_PATTERN_WHITE, 0.0, r->use_fb);
    if (rc == 0)
        rc = save_frame(r, EIGCAL_PATTERN_WHITE, 0.0);
    if (rc != 0)
        return rc;
    {
        struct eigcal_img8 white = {0, 0, 0, 0, NULL};
        if (copy_img(&white, &r->accepted) != 0 || copy_img(&r->bright, &r->accepted) != 0)
            return -ENOMEM;
        r->have_bright = 1;
        if (r->use_fb) {
            rc = eigcal_pattern_refs_set_white(&r->refs, &white);
            if (rc == 0 && (double)r->refs.nmask <
                               EIGCAL_PATTERN_MIN_SCREEN * r->cur.width * r->cur.height)
                rc = -EINVAL;
            if (rc == 0)
                rc = capture_pattern(r, EIGCAL_PATTERN_BLACK, 0.0, 1);
        } else {
            rc = capture_pattern(r, EIGCAL_PATTERN_BLACK, 0.0, 0);
        }
        if (rc == 0)
            rc = save_frame(r, EIGCAL_PATTERN_BLACK, 0.0);
        /* The references for the stripe checks: this position's black and white. */
        if (rc == 0)
            rc = eigcal_pattern_refs_set_dark(&r->refs, &r->accepted);
        if (rc == 0)
            rc = eigcal_pattern_refs_set_white(&r->refs, &white);
        eigcal_img8_free(&white);
        if (rc == 0 && (double)r->refs.nmask <
                           EIGCAL_PATTERN_MIN_SCREEN * r->cur.width * r->cur.height) {
            fprintf(stderr, TOOL ": error: position %d: the white screen lights up only %zu "
                    "pixels; bring the screen into view (closer) and resume\n", r->position,
                    r->refs.nmask);
            return -EINVAL;
        }
        if (rc != 0)
            return rc;
    }
    r->have_prev_stripes = 0;
    for (i = 0; i < r->nangles; i++) {
        if (i > 0 && r->use_fb) {
            rc = capture_pattern(r, EIGCAL_PATTERN_BLACK, 0.0, 1); /* the blank */
            if (rc != 0)
                return rc;
        }
        rc = capture_pattern(r, EIGCAL_PATTERN_STRIPES, r->angles[i], 1);
        if (rc == 0)
            rc = save_frame(r, EIGCAL_PATTERN_STRIPES, r->angles[i]);
        if (rc != 0)
            return rc;
        if (copy_img(&r->prev_stripes, &r->accepted) != 0)
            return -ENOMEM;
        r->have_prev_stripes = 1;
    }
    return 0;
}

/* ---- coverage feedback ------------------------------------------------------------------ */

static const char *sector_name[NSECT] = {"right", "lower right", "bottom", "lower left",
                                         "left", "upper left", "top", "upper right"};

/* Nominal theta (degrees) and azimuth sector of an image point: an equidistant lens
 * centred in the image whose shorter side spans fov degrees. */
static void nominal_cell(const struct run *r, int w, int h, double x, double y, double *theta,
                         int *ring, int *sect)
{
    double cx = 0.5 * (w - 1), cy = 0.5 * (h - 1);
    double rr = hypot(x - cx, y - cy), half = 0.5 * (w < h ? w : h);
    double az = atan2(y - cy, x - cx) * 180.0 / PI; /* 0 right, 90 down (y is down) */
    *theta = rr / half * 0.5 * r->fov;
    *ring = (int)(*theta / 15.0);
    if (*ring >= NRINGS)
        *ring = NRINGS - 1;
    if (az < 0.0)
        az += 360.0;
    *sect = (int)floor((az + 22.5) / 45.0) % NSECT;
}

static void write_coverage_png(const struct run *r, const struct eigcal_lineset *ls,
                               const long count[NRINGS][NSECT])
{
    struct eigcal_img8 img = {0, 0, 0, 0, NULL};
    char err[8400];
    int x, y, i;
    long maxc = 1;
    int w = ls->width, h = ls->height;

    if (eigcal_img8_alloc(&img, w, h, 3) != 0)
        return;
    for (i = 0; i < NRINGS * NSECT; i++)
        if (count[i / NSECT][i % NSECT] > maxc)
            maxc = count[i / NSECT][i % NSECT];
    for (y = 0; y < h; y++)
        for (x = 0; x < w; x++) {
            double th;
            int ring, sect, ring2, sect2;
            unsigned char *p = img.data + (size_t)y * img.stride + 3 * (size_t)x;
            double c;
            nominal_cell(r, w, h, x, y, &th, &ring, &sect);
            c = log1p((double)count[ring][sect]) / log1p((double)maxc);
            p[0] = (unsigned char)(40 + 0 * c);
            p[1] = (unsigned char)(40 + 160 * c);
            p[2] = (unsigned char)(40 + 40 * c);
            /* Cell borders. */
            if (x + 1 < w) {
                double th2;
                nominal_cell(r, w, h, x + 1, y, &th2, &ring2, &sect2);
                if (ring2 != ring || sect2 != sect)
                    p[0] = p[1] = p[2] = 140;
            }
            if (y + 1 < h) {
                double th2;
                nominal_cell(r, w, h, x, y + 1, &th2, &ring2, &sect2);
                if (ring2 != ring || sect2 != sect)
                    p[0] = p[1] = p[2] = 140;
            }
        }
    for (i = 0; i < ls->npoints; i++) {
        int px = (int)lrint(ls->xy[2 * i]), py = (int)lrint(ls->xy[2 * i + 1]);
        if (px >= 0 && px < w && py >= 0 && py < h) {
            unsigned char *p = img.data + (size_t)py * img.stride + 3 * (size_t)px;
            p[0] = 255;
            p[1] = 60;
            p[2] = 40;
        }
    }
    if (eigcal_png_write8(r->coverage_png, &img, err, sizeof err) != 0)
        fprintf(stderr, TOOL ": warning: coverage picture not written: %s\n", err);
    else
        printf("coverage picture: %s\n", r->coverage_png);
    eigcal_img8_free(&img);
}

/* Which cells of the image circle have line points so far, and where to go next. */
static void feedback(struct run *r)
{
    struct eigcal_extract_options o;
    struct eigcal_extract_report rep;
    struct eigcal_lineset ls;
    char err[4200];
    long count[NRINGS][NSECT];
    int inside[NRINGS][NSECT];
    int i, j, best_r = -1, best_s = -1;
    long best = -1;
    int w = r->sess.width, h = r->sess.height;

    memset(count, 0, sizeof count);
    memset(inside, 0, sizeof inside);
    memset(&rep, 0, sizeof rep);
    eigcal_extract_options_default(&o);
    if (eigcal_extract_session(r->outdir, &o, &ls, &rep, err, sizeof err) != 0) {
        printf("coverage: no lines yet (%s)\n", err);
        eigcal_lineset_free(&ls);
        eigcal_extract_report_free(&rep);
        return;
    }
    for (i = 0; i < ls.npoints; i++) {
        double th;
        int ring, sect;
        nominal_cell(r, w, h, ls.xy[2 * i], ls.xy[2 * i + 1], &th, &ring, &sect);
        count[ring][sect]++;
    }
    /* A cell is worth asking for if part of it is in the frame. */
    for (j = 0; j < h; j += 4)
        for (i = 0; i < w; i += 4) {
            double th;
            int ring, sect;
            nominal_cell(r, w, h, i, j, &th, &ring, &sect);
            inside[ring][sect] = 1;
        }
    printf("coverage after position %d: %d lines, %ld points in %d positions (nominal "
           "%g-degree lens; cells of 15 x 45 degrees; points per cell):\n",
           r->position, ls.nlines, (long)ls.npoints, rep.positions, r->fov);
    printf("  theta    ");
    for (j = 0; j < NSECT; j++)
        printf(" %6s", j == 0 ? "right" : j == 2 ? "down" : j == 4 ? "left" : j == 6 ? "up" : "");
    printf("\n");
    for (i = 0; i < NRINGS; i++) {
        printf("  %3d-%-3d%s ", 15 * i, 15 * (i + 1), i == NRINGS - 1 ? "+" : " ");
        for (j = 0; j < NSECT; j++) {
            if (!inside[i][j])
                printf(" %6s", "");
            else
                printf(" %6ld", count[i][j]);
            /* The next position: the emptiest cell, the inner rings first among equals
             * (the coverage grows outward from what the screen already reached). */
            if (inside[i][j] && (best < 0 || count[i][j] < best)) {
                best = count[i][j];
                best_r = i;
                best_s = j;
            }
        }
        printf("\n");
    }
    if (best_r >= 0)
        printf("next: turn the camera so the screen appears toward the %s of the image, about %d "
               "degrees off the axis (%ld points there so far)\n",
               sector_name[best_s], 15 * best_r + 7, best);
    if (rep.warning[0] != '\0')
        printf("extraction: %s\n", rep.warning);
    if (r->coverage_png != NULL)
        write_coverage_png(r, &ls, (const long(*)[NSECT])count);
    eigcal_lineset_free(&ls);
    eigcal_extract_report_free(&rep);
}

/* ---- main ------------------------------------------------------------------------------- */

static int write_patterns(struct run *r)
{
    char name[64], path[8192], err[8400];
    int i, kinds[2] = {EIGCAL_PATTERN_WHITE, EIGCAL_PATTERN_BLACK};
    snprintf(path, sizeof path, "%s/patterns", r->outdir);
    if (mkdir(path, 0777) != 0 && errno != EEXIST) {
        fprintf(stderr, TOOL ": error: cannot create %s: %s\n", path, strerror(errno));
        return -1;
    }
    for (i = 0; i < 2 + r->nangles; i++) {
        int kind = i < 2 ? kinds[i] : EIGCAL_PATTERN_STRIPES;
        double a = i < 2 ? 0.0 : r->angles[i - 2];
        pattern_file(kind, a, name, sizeof name);
        snprintf(path, sizeof path, "%s/%s", r->outdir, name);
        if (eigcal_pattern_render(&r->screen, kind, a, r->period) != 0 ||
            eigcal_png_write8(path, &r->screen, err, sizeof err) != 0) {
            fprintf(stderr, TOOL ": error: cannot write the pattern %s: %s\n", path, err);
            return -1;
        }
    }
    printf("patterns for the screen written to %s/patterns/ (%dx%d)\n", r->outdir, r->screen_w,
           r->screen_h);
    return 0;
}

int main(int argc, char **argv)
{
    static struct run r;
    int npos = 8, resume = 0, i, k, rc = 0, status = 1, first;
    struct sigaction sa;
    char err[8400], fcc[5];

    memset(&r, 0, sizeof r);
    r.device = "/dev/video0";
    r.lock = 1;
    r.feedback = 1;
    r.settle = 2;
    r.timeout = 5.0;
    r.stable = 4.0;
    r.fov = 180.0;
    r.warmup = 1.0;
    r.screen_w = 1920;
    r.screen_h = 1080;
    r.nangles = 4;
    r.angles[0] = 0.0;
    r.angles[1] = 45.0;
    r.angles[2] = 90.0;
    r.angles[3] = 135.0;
    r.latency = -1.0;
    r.cam.fd = -1;
    r.fb.fd = -1;
    eigcal_session_init(&r.sess, 0, 0);
    eigcal_pattern_refs_init(&r.refs);

    for (i = 1; i < argc; i++) {
        const char *arg = argv[i];
        const char *val = i + 1 < argc ? argv[i + 1] : NULL;
        double d;
        long l;
        if (strcmp(arg, "-h") == 0 || strcmp(arg, "--help") == 0) {
            usage(stdout);
            return 0;
        } else if (strcmp(arg, "--resume") == 0) {
            resume = 1;
            continue;
        } else if (strcmp(arg, "--no-lock") == 0) {
            r.lock = 0;
            continue;
        } else if (strcmp(arg, "--no-feedback") == 0) {
            r.feedback = 0;
            continue;
        }
        if (arg[0] != '-' || val == NULL)
            return eigcal_cli_usage_errorf(TOOL, arg[0] != '-' ? "unexpected argument '%s'"
                                                       : "option %s needs a value", arg);
        i++;
        if (strcmp(arg, "--device") == 0) {
            r.device = val;
        } else if (strcmp(arg, "--display") == 0) {
            if (strncmp(val, "fb:", 3) == 0 && val[3] != '\0') {
                r.use_fb = 1;
                r.display = val + 3;
            } else if (strcmp(val, "none") == 0) {
                r.use_fb = 0;
                r.display = val;
            } else {
                return eigcal_cli_usage_errorf(
                    TOOL, "--display wants fb:/dev/fbN or none, not '%s'", val);
            }
        } else if (strcmp(arg, "-o") == 0 || strcmp(arg, "--output") == 0) {
            r.outdir = val;
        } else if (strcmp(arg, "--positions") == 0) {
            if (eigcal_cli_parse_long(val, 1, 1000, &l) != 0)
                return eigcal_cli_usage_errorf(
                    TOOL, "--positions wants a count 1..1000, not '%s'", val);
            npos = (int)l;
        } else if (strcmp(arg, "--interval") == 0) {
            if (eigcal_cli_parse_double_strict(val, &d) != 0 || d < 0.0 || d > 86400.0)
                return eigcal_cli_usage_errorf(
                    TOOL, "--interval wants seconds >= 0, not '%s'", val);
            r.interval = d;
            r.interval_set = 1;
        } else if (strcmp(arg, "--timeout") == 0) {
            if (eigcal_cli_parse_double_strict(val, &d) != 0 || d <= 0.0 || d > 3600.0)
                return eigcal_cli_usage_errorf(TOOL, "--timeout wants seconds > 0, not '%s'", val);
            r.timeout = d;
        } else if (strcmp(arg, "--warmup") == 0) {
            if (eigcal_cli_parse_double_strict(val, &d) != 0 || d < 0.0 || d > 60.0)
                return eigcal_cli_usage_errorf(TOOL, "--warmup wants seconds 0..60, not '%s'", val);
            r.warmup = d;
        } else if (strcmp(arg, "--settle") == 0) {
            if (eigcal_cli_parse_long(val, 1, 100, &l) != 0)
                return eigcal_cli_usage_errorf(
                    TOOL, "--settle wants a count 1..100, not '%s'", val);
            r.settle = (int)l;
        } else if (strcmp(arg, "--stable") == 0) {
            if (eigcal_cli_parse_double_strict(val, &d) != 0 || d <= 0.0 || d > 255.0)
                return eigcal_cli_usage_errorf(
                    TOOL, "--stable wants a grey level difference in (0, 255], not "
                    "'%s'", val);
            r.stable = d;
        } else if (strcmp(arg, "--period") == 0) {
            if (eigcal_cli_parse_double_strict(val, &d) != 0 || d < 4.0)
                return eigcal_cli_usage_errorf(
                    TOOL, "--period wants screen pixels >= 4, not '%s'", val);
            r.period = d;
        } else if (strcmp(arg, "--angles") == 0) {
            if (eigcal_cli_parse_list(val, r.angles, MAX_ANGLES, &r.nangles) != 0)
                return eigcal_cli_usage_errorf(
                    TOOL, "--angles wants degrees A,B,... (at most 32), not '%s'", val);
        } else if (strcmp(arg, "--size") == 0) {
            /* A lowercase x only, as this tool has always read WxH. */
            if (strchr(val, 'X') != NULL
                || eigcal_cli_parse_size(val, 16, 32768, &r.req_w, &r.req_h) != 0)
                return eigcal_cli_usage_errorf(TOOL, "--size wants WxH, not '%s'", val);
        } else if (strcmp(arg, "--screen") == 0) {
            if (strchr(val, 'X') != NULL
                || eigcal_cli_parse_size(val, 16, 32768, &r.screen_w, &r.screen_h) != 0)
                return eigcal_cli_usage_errorf(TOOL, "--screen wants WxH, not '%s'", val);
        } else if (strcmp(arg, "--format") == 0) {
            r.fourcc = eigcal_v4l2cap_fourcc_parse(val);
            if (r.fourcc == 0 || !eigcal_v4l2cap_supported(r.fourcc, 2, 2, NULL, NULL))
                return eigcal_cli_usage_errorf(
                    TOOL, "--format wants one of GREY Y16 YUYV UYVY NV12 NM12 MJPG "
                    "JPEG BA81 GBRG GRBG RGGB BG10 GB10 BA10 RG10, not '%s'", val);
        } else if (strcmp(arg, "--fov") == 0) {
            if (eigcal_cli_parse_double_strict(val, &d) != 0 || d <= 0.0 || d > 360.0)
                return eigcal_cli_usage_errorf(
                    TOOL, "--fov wants degrees in (0, 360], not '%s'", val);
            r.fov = d;
        } else if (strcmp(arg, "--coverage") == 0) {
            r.coverage_png = val;
        } else {
            return eigcal_cli_usage_errorf(TOOL, "unknown option %s", arg);
        }
    }
    if (r.outdir == NULL)
        return eigcal_cli_usage_errorf(TOOL, "%s", "no session folder: give -o SESSION");
    if (r.display == NULL)
        return eigcal_cli_usage_errorf(
            TOOL, "%s", "no screen: give --display fb:/dev/fbN or --display none");
    if (!r.use_fb && r.interval_set)
        return eigcal_cli_usage_errorf(
            TOOL, "%s", "--interval needs --display fb:... (with --display none "
            "someone shows each pattern)");

    /* The session folder. */
    {
        char path[8192];
        struct stat sb;
        snprintf(path, sizeof path, "%s/%s", r.outdir, EIGCAL_SESSION_FILE);
        if (resume) {
            int npositions, *pos;
            if (stat(path, &sb) != 0) {
                fprintf(stderr, TOOL ": error: --resume: nothing to resume in %s (no %s); run "
                        "without --resume to start a session there\n", r.outdir,
                        EIGCAL_SESSION_FILE);
                return 1;
            }
            if (eigcal_session_read_partial(r.outdir, &r.sess, err, sizeof err) != 0) {
                fprintf(stderr, TOOL ": error: --resume: %s\n", err);
                return 1;
            }
            npositions = eigcal_session_positions(&r.sess, NULL, 0);
            pos = malloc(sizeof(int) * (size_t)(npositions > 0 ? npositions : 1));
            if (pos == NULL)
                return 1;
            eigcal_session_positions(&r.sess, pos, npositions);
            r.position = npositions > 0 ? pos[npositions - 1] + 1 : 0;
            free(pos);
            /* A capture that stopped before any stripes of its last position leaves only
             * reference frames there: take that position again (its files are replaced). */
            if (r.position > 0) {
                int last = r.position - 1, has_stripes = 0, k2, kept = 0;
                for (k2 = 0; k2 < r.sess.nframes; k2++)
                    has_stripes |= r.sess.frames[k2].position == last
                                   && r.sess.frames[k2].pattern == EIGCAL_PATTERN_STRIPES;
                if (!has_stripes) {
                    for (k2 = 0; k2 < r.sess.nframes; k2++)
                        if (r.sess.frames[k2].position != last)
                            r.sess.frames[kept++] = r.sess.frames[k2];
                    printf("position %d has no stripes frame (the capture stopped there): "
                           "taking it again\n", last);
                    r.sess.nframes = kept;
                    r.position = last;
                }
            }
            printf("resuming %s: %d frames in %d positions; adding positions %d..%d\n",
                   r.outdir, r.sess.nframes, npositions, r.position, r.position + npos - 1);
        } else {
            if (stat(path, &sb) == 0)
                return eigcal_cli_usage_errorf(
                    TOOL, "%s already holds a session; add --resume to add positions "
                    "to it, or choose another folder", r.outdir);
            if (mkdir(r.outdir, 0777) != 0 && errno != EEXIST) {
                fprintf(stderr, TOOL ": error: cannot create %s: %s\n", r.outdir,
                        strerror(errno));
                return 1;
            }
        }
    }

    /* Ctrl-C and kill stop at the next frame; what is written stays valid. */
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    sigemptyset(&sa.sa_mask);
    sa.sa_flags = 0; /* no SA_RESTART: a read of stdin returns at once */
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);
    sigaction(SIGHUP, &sa, NULL);

    /* The screen. */
    if (r.use_fb) {
        if (eigcal_fbdisplay_open(&r.fb, r.display, err, sizeof err) != 0) {
            fprintf(stderr, TOOL ": error: %s\n", err);
            goto done;
        }
        r.screen_w = r.fb.xres;
        r.screen_h = r.fb.yres;
        printf("screen: %s, %dx%d, %d bits per pixel\n", r.display, r.fb.xres, r.fb.yres,
               r.fb.bpp);
    }
    if (r.period == 0.0)
        r.period = r.screen_w / 8.0;
    if (eigcal_img8_alloc(&r.screen, r.screen_w, r.screen_h, 1) != 0) {
        fprintf(stderr, TOOL ": error: out of memory for a %dx%d screen\n", r.screen_w,
                r.screen_h);
        goto done;
    }
    if (!r.use_fb && write_patterns(&r) != 0)
        goto done;

    /* The camera. */
    if (eigcal_v4l2cap_open(&r.cam, r.device, r.req_w, r.req_h, r.fourcc, err, sizeof err) != 0) {
        fprintf(stderr, TOOL ": error: %s\n", err);
        goto done;
    }
    printf("camera: %s (%s), %s %dx%d%s, %s\n", r.device, r.cam.card,
           eigcal_v4l2cap_fourcc_str(r.cam.fourcc, fcc), r.cam.width, r.cam.height,
           (r.req_w > 0 && (r.req_w != r.cam.width || r.req_h != r.cam.height))
               ? " (the driver's answer to the size asked)" : "",
           r.cam.mplane ? "multi-planar" : "single-planar");
    if (r.cam.out_width != r.cam.width)
        printf("raw Bayer: frames are binned 2x2 to %dx%d grey\n", r.cam.out_width,
               r.cam.out_height);
    if (resume && (r.sess.width != r.cam.out_width || r.sess.height != r.cam.out_height)) {
        fprintf(stderr, TOOL ": error: the session's frames are %dx%d but the camera gives "
                "%dx%d; use --size %dx%d (or the same format)\n", r.sess.width, r.sess.height,
                r.cam.out_width, r.cam.out_height, r.sess.width, r.sess.height);
        goto done;
    }
    if (!resume)
        eigcal_session_init(&r.sess, r.cam.out_width, r.cam.out_height);
    if (eigcal_img8_alloc(&r.cur, r.cam.out_width, r.cam.out_height, 1) != 0) {
        fprintf(stderr, TOOL ": error: out of memory\n");
        goto done;
    }

    for (k = 0, first = 1; k < npos; k++, r.position++) {
        if (stop_requested)
            break;
        if (r.use_fb) {
            /* Black while the camera is moved. */
            struct eigcal_img8 *s = &r.screen;
            eigcal_pattern_render(s, EIGCAL_PATTERN_BLACK, 0.0, 0.0);
            eigcal_fbdisplay_show(&r.fb, s);
        }
        if (r.interval_set) {
            if (k > 0) {
                double until = now_s() + r.interval;
                printf("position %d in %g s\n", r.position, r.interval);
                fflush(stdout);
                while (!stop_requested && now_s() < until) {
                    struct timespec ts = {0, 50000000};
                    nanosleep(&ts, NULL);
                }
            }
        } else {
            printf("move the camera to position %d, then press Enter\n", r.position);
            if ((rc = wait_enter()) != 0)
                break;
        }
        if (stop_requested)
            break;
        rc = eigcal_v4l2cap_start(&r.cam);
        if (rc != 0) {
            capture_error(&r, rc == -EPIPE ? -ENODEV : rc, "the start of streaming");
            goto done;
        }
        if (first && r.use_fb) {
            rc = warm_up(&r);
            if (rc != 0)
                break;
        } else if (first && r.lock) {
            char info[256];
            eigcal_v4l2cap_lock_controls(&r.cam, info, sizeof info);
            printf("camera controls: %s (display none: latency not measured)\n", info);
        }
        first = 0;
        r.stale = r.rejected = r.damaged = 0;
        rc = capture_position(&r);
        if (rc != 0)
            break;
        rc = eigcal_v4l2cap_stop(&r.cam);
        if (rc == -ENODEV) {
            capture_error(&r, rc, "the end of the position");
            goto done;
        }
        rc = 0;
        printf("position %d: %d frames saved (%ld early frames skipped, %ld not matching, %ld "
               "damaged)\n", r.position, 2 + r.nangles, r.stale, r.rejected, r.damaged);
        if (r.feedback)
            feedback(&r);
        fflush(stdout);
    }
    if (rc == 0 && !stop_requested)
        status = 0;
    else if (stop_requested)
        fprintf(stderr, TOOL ": interrupted at position %d; the session so far is kept (add "
                "positions with --resume)\n", r.position);
    else if (rc == RUN_STOP)
        fprintf(stderr, TOOL ": error: end of input at position %d (one line per position is "
                "read from stdin; use --interval for unattended runs); the session so far is "
                "kept\n", r.position);
done:
    if (r.sess.nframes > 0)
        printf("session %s: %d frames; next: eigcal-calibrate %s -o calib.json\n", r.outdir,
               r.sess.nframes, r.outdir);
    if (status != 0 && r.vanished)
        fprintf(stderr, TOOL ": the camera is gone; reconnect it and add positions with "
                "--resume\n");
    if (r.use_fb && r.fb.fd >= 0) {
        eigcal_pattern_render(&r.screen, EIGCAL_PATTERN_BLACK, 0.0, 0.0);
        eigcal_fbdisplay_show(&r.fb, &r.screen);
    }
    eigcal_v4l2cap_close(&r.cam);
    eigcal_fbdisplay_close(&r.fb);
    eigcal_img8_free(&r.screen);
    eigcal_img8_free(&r.cur);
    eigcal_img8_free(&r.last);
    eigcal_img8_free(&r.accepted);
    eigcal_img8_free(&r.prev_stripes);
    eigcal_img8_free(&r.bright);
    eigcal_pattern_refs_free(&r.refs);
    eigcal_session_free(&r.sess);
    return status;
}
