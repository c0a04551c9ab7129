/*
 * The capture state machine (host/capture/capture.h). The devices, the clock and the
 * operator come in as interfaces, so every step below runs the same against a V4L2 camera
 * and against the scripted frames of tests/test_capture_run.c.
 */
#include "host/capture/capture.h"

#include "host/extract/extract.h"
#include "host/synth/pattern.h"
#include "host/util/cli.h"

#include <dirent.h>
#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <unistd.h>

#define DAMAGED_IN_ROW 30 /* damaged frames in a row that stop the session */
#define MAX_RETRIES 5     /* times a position is taken again after the screen lost it */

/* The state of one run. */
struct cap {
    const struct eigcal_capture_options *o;
    const struct eigcal_capture_camera *cam;
    const struct eigcal_capture_display *disp;
    const struct eigcal_capture_clock *clk;
    const struct eigcal_capture_events *ev;
    struct eigcal_capture_result *res;
    double period;
    struct eigcal_img8 screen; /* the picture shown (not for a manual display) */
    struct eigcal_img8 cur, last, accepted, prev_stripes;
    struct eigcal_img8 bright; /* a frame of the white screen, for unreferenced black checks */
    int have_prev_stripes, have_bright;
    int display_failed; /* 1: the screen refused a pattern */
    struct eigcal_pattern_refs refs;
};

#define say eigcal_capture_say

void eigcal_capture_say(const struct eigcal_capture_events *ev, int level, const char *fmt, ...)
{
    char text[2048];
    va_list ap;
    if (ev == NULL || ev->message == NULL)
        return;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    ev->message(ev->user, level, text);
}

void eigcal_capture_options_default(struct eigcal_capture_options *o)
{
    memset(o, 0, sizeof *o);
    o->camera_name = "the camera";
    o->display_name = "the screen";
    o->positions = 8;
    o->lock = 1;
    o->feedback = 1;
    o->settle = 2;
    o->nangles = 4;
    o->angles[0] = 0.0;
    o->angles[1] = 45.0;
    o->angles[2] = 90.0;
    o->angles[3] = 135.0;
    o->timeout = 5.0;
    o->stable = 4.0;
    o->white_drift = 0.08;
    o->retakes = 3;
    o->interval = -1.0;
    o->fov = 180.0;
    o->warmup = 1.0;
}

void eigcal_capture_result_free(struct eigcal_capture_result *res)
{
    if (res != NULL)
        eigcal_session_free(&res->session);
}

static double now(const struct cap *c)
{
    return c->clk->now(c->clk->user);
}

/* Ctrl-C: noted in the result, so the run's end says "interrupted". */
static int stopped(const struct cap *c)
{
    const struct eigcal_capture_events *ev = c->ev;
    if (ev->stop_requested != NULL && ev->stop_requested(ev->user)) {
        c->res->interrupted = 1;
        return 1;
    }
    return 0;
}

const char *eigcal_capture_pattern_label(int kind, double angle, char *buf, size_t len)
{
    if (kind == EIGCAL_PATTERN_STRIPES)
        snprintf(buf, len, "stripes at %g degrees", angle);
    else
        snprintf(buf, len, "%s", kind == EIGCAL_PATTERN_WHITE ? "white" : "black");
    return buf;
}

void eigcal_capture_pattern_file(int kind, double angle, char *buf, size_t len)
{
    char tag[32];
    if (kind == EIGCAL_PATTERN_STRIPES) {
        eigcal_cli_angle_tag(angle, tag, sizeof tag);
        snprintf(buf, len, "patterns/%s.png", tag);
    } else {
        snprintf(buf, len, "patterns/%s.png", kind == EIGCAL_PATTERN_WHITE ? "white" : "black");
    }
}

static int copy_img(struct cap *c, struct eigcal_img8 *dst, const struct eigcal_img8 *src)
{
    int y;
    if (dst->data == NULL && eigcal_img8_alloc(dst, src->width, src->height, 1) != 0) {
        say(c->ev, EIGCAL_CAPTURE_ERROR, "out of memory for a %dx%d frame", src->width,
            src->height);
        return -ENOMEM;
    }
    for (y = 0; y < src->height; y++)
        memcpy(dst->data + (size_t)y * dst->stride, src->data + (size_t)y * src->stride,
               (size_t)src->width);
    return 0;
}

/* Show a pattern; *t is the time it is on screen (when show returned). */
static int show(struct cap *c, int kind, double angle, double *t)
{
    int rc;
    const struct eigcal_img8 *pic = NULL;
    if (!c->disp->manual) {
        rc = eigcal_pattern_render(&c->screen, kind, angle, kind == EIGCAL_PATTERN_STRIPES
                                                                ? c->period : 0.0);
        if (rc != 0) {
            say(c->ev, EIGCAL_CAPTURE_ERROR, "cannot draw the pattern: %s", strerror(-rc));
            return rc;
        }
        pic = &c->screen;
    }
    rc = c->disp->show(c->disp->user, kind, angle, pic);
    if (rc == EIGCAL_CAPTURE_STOP) {
        if (!stopped(c))
            c->res->end_of_input = 1;
        return rc;
    }
    if (rc == EIGCAL_CAPTURE_RETRY)
        return rc;
    if (rc != 0) {
        c->display_failed = 1;
        say(c->ev, EIGCAL_CAPTURE_ERROR, "cannot draw on %s: %s", c->o->display_name,
            strerror(-rc));
        return rc;
    }
    *t = now(c);
    return 0;
}

/* Black on a screen the run switches itself, best effort (while the camera moves, at the
 * end): a failure shows at the next pattern. */
static void blank(struct cap *c)
{
    if (!c->disp->manual && c->screen.data != NULL &&
        eigcal_pattern_render(&c->screen, EIGCAL_PATTERN_BLACK, 0.0, 0.0) == 0)
        c->disp->show(c->disp->user, EIGCAL_PATTERN_BLACK, 0.0, &c->screen);
}

/* Describe a capture error and return it. */
static int capture_error(struct cap *c, int rc, const char *what)
{
    if (rc == -ENODEV) {
        c->res->vanished = 1;
        say(c->ev, EIGCAL_CAPTURE_ERROR,
            "the camera %s vanished (unplugged or reset) while waiting for %s; the session so "
            "far is kept", c->o->camera_name, what);
    } else if (rc != EIGCAL_CAPTURE_STOP && rc != EIGCAL_CAPTURE_RETRY) {
        say(c->ev, EIGCAL_CAPTURE_ERROR, "%s: capturing %s: %s", c->o->camera_name, what,
            strerror(-rc));
    }
    return rc;
}

/* The next frame, unless the screen lost its picture (EIGCAL_CAPTURE_RETRY). */
static int grab(struct cap *c, int timeout_ms, double *t)
{
    if (c->disp->lost != NULL && c->disp->lost(c->disp->user))
        return EIGCAL_CAPTURE_RETRY;
    return c->cam->grab(c->cam->user, timeout_ms, &c->cur, t);
}

/* A frame outside a pattern's capture (warm-up, latency): 0, 1 when there is none to use
 * (none yet, or damaged), EIGCAL_CAPTURE_STOP when the run is stopped, or the error after
 * its message. */
static int grab_usable(struct cap *c, int timeout_ms, double *t, const char *what)
{
    int rc;
    if (stopped(c))
        return EIGCAL_CAPTURE_STOP;
    rc = grab(c, timeout_ms, t);
    if (rc == -EIO || rc == -ETIMEDOUT)
        return 1;
    return rc != 0 ? capture_error(c, rc, what) : 0;
}

/* The next usable frame (grab_usable) before the deadline: 0, -ETIMEDOUT when the deadline
 * passed without one (the caller says why), EIGCAL_CAPTURE_STOP, or the error after its
 * message. */
static int grab_until(struct cap *c, double deadline, int timeout_ms, double *t, const char *what)
{
    int rc;
    do {
        if (now(c) > deadline)
            return -ETIMEDOUT;
        rc = grab_usable(c, timeout_ms, t, what);
    } while (rc == 1);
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
 * c->accepted. check: 1 to test the frame against the pattern (needs the references). */
static int capture_pattern(struct cap *c, int kind, double angle, int check)
{
    struct eigcal_capture_result *res = c->res;
    char label[64];
    double t_switch, deadline, t = 0.0, min_ts;
    int rc, agree = 0, damaged_in_row = 0;
    long frames = 0;
    const struct eigcal_img8 *prev = NULL;

    eigcal_capture_pattern_label(kind, angle, label, sizeof label);
    rc = show(c, kind, angle, &t_switch);
    if (rc != 0)
        return rc;
    /* Frames exposed before the switch are of the old picture. Half the measured latency
     * more is safe to skip too; the pattern check catches the rest. */
    min_ts = t_switch + (res->latency > 0.0 ? 0.5 * res->latency : 0.0);
    deadline = t_switch + c->o->timeout;
    if (kind == EIGCAL_PATTERN_STRIPES && c->have_prev_stripes)
        prev = &c->prev_stripes;
    for (;;) {
        int left = (int)((deadline - now(c)) * 1e3);
        if (stopped(c))
            return EIGCAL_CAPTURE_STOP;
        if (left <= 0 && frames == 0) {
            say(c->ev, EIGCAL_CAPTURE_ERROR,
                "position %d: the camera delivered no frame for %g s while waiting for %s "
                "(stalled driver or USB bandwidth; replug it and resume)", res->position,
                c->o->timeout, label);
            return -ETIMEDOUT;
        }
        if (left <= 0) {
            say(c->ev, EIGCAL_CAPTURE_ERROR,
                "position %d: no stable frame showing %s within %g s (%ld frames too early, "
                "%ld not matching); check that the screen is in view, bright enough and not "
                "reflecting, or raise --timeout", res->position, label, c->o->timeout,
                res->stale, res->rejected);
            return -ETIMEDOUT;
        }
        rc = grab(c, left, &t);
        if (rc == -ETIMEDOUT)
            continue;
        if (rc == -EIO) {
            res->damaged++;
            if (++damaged_in_row >= DAMAGED_IN_ROW)
                return capture_error(c, rc, label);
            continue;
        }
        if (rc != 0)
            return capture_error(c, rc, label);
        damaged_in_row = 0;
        frames++;
        if (t <= min_ts) {
            res->stale++;
            agree = 0;
            continue;
        }
        if (!check && kind == EIGCAL_PATTERN_BLACK && c->have_bright &&
            darker_fraction(&c->bright, &c->cur) < EIGCAL_PATTERN_MIN_SCREEN) {
            res->rejected++;
            agree = 0;
            continue;
        }
        if (check && eigcal_pattern_check(&c->refs, &c->cur, kind, prev) != 0) {
            res->rejected++;
            agree = 0;
            continue;
        }
        if (agree > 0 && eigcal_pattern_frame_diff(&c->refs, &c->cur, &c->last) > c->o->stable)
            agree = 0;
        agree++;
        if (copy_img(c, &c->last, &c->cur) != 0)
            return -ENOMEM;
        if (agree >= c->o->settle)
            break;
    }
    return copy_img(c, &c->accepted, &c->cur);
}

/* The white level of a stripes frame against the references (see capture.h): the median of
 * (f - dark) / (white - dark) over the mask pixels above half way, 1 when unmoved; -1 when
 * no pixel is (nothing to judge). A 1/256 histogram over [0.5, 2). */
static double white_level(const struct eigcal_pattern_refs *r, const struct eigcal_img8 *f)
{
    enum { NB = 384 };
    long hist[NB], n = 0, half, acc = 0;
    int x, y, b;
    memset(hist, 0, sizeof hist);
    for (y = 0; y < f->height; y++) {
        const unsigned char *row = f->data + (size_t)y * f->stride;
        for (x = 0; x < f->width; x++) {
            size_t k = (size_t)y * (size_t)r->width + (size_t)x;
            double range, v;
            if (!r->mask[k])
                continue;
            range = (double)r->white[k] - (double)r->dark[k];
            v = ((double)row[x] - (double)r->dark[k]) / range;
            if (v < 0.5)
                continue;
            b = (int)((v - 0.5) * 256.0);
            hist[b < NB ? b : NB - 1]++;
            n++;
        }
    }
    if (n == 0)
        return -1.0;
    half = (n + 1) / 2;
    for (b = 0; b < NB; b++) {
        acc += hist[b];
        if (acc >= half)
            break;
    }
    return 0.5 + ((double)b + 0.5) / 256.0;
}

/* The white screen's median over the screen mask, 0..255 (-1 without mask pixels); at the
 * top of the camera's range (EIGCAL_EXTRACT_WHITE_CEILING, as the extractor judges it) a
 * warning with what to do, while the user can still change the exposure. */
static void warn_white_at_top(struct cap *c, const struct eigcal_img8 *white)
{
    long hist[256], n = 0, acc = 0;
    int x, y, v;
    memset(hist, 0, sizeof hist);
    for (y = 0; y < white->height; y++) {
        const unsigned char *row = white->data + (size_t)y * white->stride;
        for (x = 0; x < white->width; x++)
            if (c->refs.mask[(size_t)y * (size_t)c->refs.width + (size_t)x]) {
                hist[row[x]]++;
                n++;
            }
    }
    if (n == 0)
        return;
    for (v = 0; v < 256 && acc < (n + 1) / 2; v++)
        acc += hist[v];
    v--;
    if ((double)v >= EIGCAL_EXTRACT_WHITE_CEILING * 255.0)
        say(c->ev, EIGCAL_CAPTURE_WARNING,
            "position %d: the white screen reads %d of 255, at the top of the camera's range "
            "(overexposed, or a tone curve that compresses the highlights): lower the exposure "
            "or gain until it reads about 215-240; flicker bands cannot be undone up there",
            c->res->position, v);
}

/* A stripes frame whose white level moved from the position's white frame is taken again
 * (see capture.h); then the accepted frame is in c->accepted. */
static int capture_stripes(struct cap *c, double angle)
{
    char label[64];
    int take, rc;
    double level = 1.0;
    eigcal_capture_pattern_label(EIGCAL_PATTERN_STRIPES, angle, label, sizeof label);
    for (take = 0; take <= c->o->retakes; take++) {
        if (take > 0) {
            c->res->retaken++;
            say(c->ev, EIGCAL_CAPTURE_NOTICE, "position %d: %s: the white level moved to %.0f%% "
                "of the white frame's; taking it again", c->res->position, label,
                100.0 * level);
        }
        rc = capture_pattern(c, EIGCAL_PATTERN_STRIPES, angle, 1);
        if (rc != 0)
            return rc;
        level = white_level(&c->refs, &c->accepted);
        if (level < 0.0 || fabs(level - 1.0) <= c->o->white_drift)
            return 0;
    }
    say(c->ev, EIGCAL_CAPTURE_ERROR, "position %d: %s: the white level is %.0f%% of the "
        "position's white frame (more than %.0f%% off) in %d takes: the camera's exposure, "
        "gain or white balance changes by itself (see the controls that could not be locked; "
        "lock them by hand, e.g. v4l2-ctl -c auto_exposure=1) or the light on the screen "
        "changes; then resume", c->res->position, label, 100.0 * level,
        100.0 * c->o->white_drift, c->o->retakes + 1);
    return -ERANGE;
}

/* Save c->accepted as a frame of the session, then session.txt. */
static int save_frame(struct cap *c, int kind, double angle)
{
    struct eigcal_capture_result *res = c->res;
    char name[64], tag[32], path[8192], err[8400];
    if (kind == EIGCAL_PATTERN_STRIPES) {
        eigcal_cli_angle_tag(angle, tag, sizeof tag);
        snprintf(name, sizeof name, "p%03d_%s.png", res->position, tag);
    } else {
        snprintf(name, sizeof name, "p%03d_%s.png", res->position,
                 kind == EIGCAL_PATTERN_WHITE ? "white" : "black");
    }
    snprintf(path, sizeof path, "%s/%s", c->o->outdir, name);
    if (eigcal_png_write8(path, &c->accepted, err, sizeof err) != 0) {
        say(c->ev, EIGCAL_CAPTURE_ERROR, "%s (disk full?); the session so far is kept", err);
        return -EIO;
    }
    if (eigcal_session_add(&res->session, res->position, kind, angle, name) != 0) {
        say(c->ev, EIGCAL_CAPTURE_ERROR, "out of memory");
        return -ENOMEM;
    }
    if (eigcal_session_write(c->o->outdir, &res->session, err, sizeof err) != 0) {
        res->session.nframes--; /* not on disk: forget it */
        say(c->ev, EIGCAL_CAPTURE_ERROR, "%s; the previous session.txt is kept", err);
        return -EIO;
    }
    return 0;
}

/* A screen reference that could not be stored (out of memory, a frame of another size). */
static int refs_error(struct cap *c, int rc)
{
    say(c->ev, EIGCAL_CAPTURE_ERROR, "position %d: the screen references: %s",
        c->res->position, strerror(-rc));
    return rc;
}

/* The warm-up's frames after t0 (lock_phase 0: at least 5 over the warm-up time; 1: two
 * agreeing frames at the locked exposure), the last left in c->bright; -ETIMEDOUT after
 * limit seconds. */
static int warm_up_frames(struct cap *c, double t0, double limit, int lock_phase)
{
    int rc, n = 0;
    double first = -1.0;
    for (;;) {
        double ts = 0.0;
        rc = grab_until(c, t0 + limit, 2000, &ts, "the first frames");
        if (rc == -ETIMEDOUT) {
            if (lock_phase)
                say(c->ev, EIGCAL_CAPTURE_ERROR, "the picture does not settle after locking "
                    "the exposure; try --no-lock");
            else
                say(c->ev, EIGCAL_CAPTURE_ERROR, "the camera delivered %d frames in %g s: "
                    "check the device and its frame rate", n, now(c) - t0);
            return rc;
        }
        if (rc != 0)
            return rc;
        /* Only frames exposed after the switch (or the lock) count: a queue of old frames
         * arrives first. */
        if (ts <= t0)
            continue;
        if (!lock_phase) {
            /* The warm-up, from the first new frame, must outlast the display latency,
             * not known yet. */
            if (first < 0.0)
                first = ts;
            if (++n >= 5 && ts >= first + c->o->warmup)
                return copy_img(c, &c->bright, &c->cur);
            continue;
        }
        /* The white screen at the locked exposure: two agreeing frames after the lock. */
        if (n > 0 && eigcal_pattern_frame_diff(NULL, &c->cur, &c->bright) > c->o->stable)
            n = 0;
        if (copy_img(c, &c->bright, &c->cur) != 0)
            return -ENOMEM;
        if (++n >= 2)
            return 0;
    }
}

/* Lock the camera's controls; say on stderr what was locked and what could not be. */
static void lock_controls(struct cap *c, const char *note)
{
    char info[512] = "none to lock", failed[512] = "";
    if (c->cam->lock != NULL)
        c->cam->lock(c->cam->user, info, sizeof info, failed, sizeof failed);
    say(c->ev, EIGCAL_CAPTURE_NOTICE, "camera controls: %s%s", info, note);
    if (failed[0] != '\0')
        say(c->ev, EIGCAL_CAPTURE_WARNING, "camera controls not locked: %s; the white level is "
            "checked between the frames of each position (a frame is retaken when it moved)",
            failed);
}

/* At the start: let auto exposure settle on the white screen, lock it, and measure the
 * display-to-camera latency with a black-to-white switch. */
static int warm_up(struct cap *c)
{
    struct eigcal_capture_result *res = c->res;
    double t0, t = 0.0, ts_switch, last_t = -1.0, dt_min = 0.0;
    int rc;

    rc = show(c, EIGCAL_PATTERN_WHITE, 0.0, &t0);
    if (rc != 0)
        return rc;
    rc = warm_up_frames(c, t0, c->o->warmup + c->o->timeout, 0);
    if (rc != 0)
        return rc;
    if (c->o->lock) {
        lock_controls(c, "");
        rc = warm_up_frames(c, now(c), c->o->timeout, 1);
        if (rc != 0)
            return rc;
    }
    c->have_bright = 1;
    /* Dark reference, then the switch to white. */
    rc = capture_pattern(c, EIGCAL_PATTERN_BLACK, 0.0, 0);
    if (rc != 0)
        return rc;
    if ((rc = eigcal_pattern_refs_set_dark(&c->refs, &c->accepted)) != 0)
        return refs_error(c, rc);
    rc = show(c, EIGCAL_PATTERN_WHITE, 0.0, &ts_switch);
    if (rc != 0)
        return rc;
    for (;;) {
        rc = grab_until(c, ts_switch + c->o->timeout, 1000, &t, "the latency measurement");
        if (rc == -ETIMEDOUT) {
            say(c->ev, EIGCAL_CAPTURE_ERROR, "the camera does not see the white screen within "
                "%g s: point it at the screen and check the screen is on", c->o->timeout);
            return rc;
        }
        if (rc != 0)
            return rc;
        /* The frame period: the shortest gap (damaged or dropped frames lengthen others). */
        if (last_t > 0.0 && t > last_t && (dt_min == 0.0 || t - last_t < dt_min))
            dt_min = t - last_t;
        last_t = t;
        if (t > ts_switch &&
            eigcal_pattern_check(&c->refs, &c->cur, EIGCAL_PATTERN_WHITE, NULL) == 0)
            break;
    }
    res->latency = t - ts_switch;
    res->frame_dt = dt_min;
    if (res->frame_dt > 0.0)
        say(c->ev, EIGCAL_CAPTURE_INFO,
            "display-to-camera latency: %.0f ms (%.1f frames at %.1f fps)", 1e3 * res->latency,
            res->latency / res->frame_dt, 1.0 / res->frame_dt);
    else
        say(c->ev, EIGCAL_CAPTURE_INFO, "display-to-camera latency: %.0f ms",
            1e3 * res->latency);
    return 0;
}

/* The mask of white minus black must be big enough to be a screen in view. */
static int check_screen_size(struct cap *c)
{
    if ((double)c->refs.nmask >= EIGCAL_PATTERN_MIN_SCREEN * c->cur.width * c->cur.height)
        return 0;
    say(c->ev, EIGCAL_CAPTURE_ERROR, "position %d: the white screen lights up only %zu pixels; "
        "bring the screen into view (closer) and resume", c->res->position, c->refs.nmask);
    return -EINVAL;
}

/* One position: black (the dark reference), white, black, stripes (blanks between). Every
 * pattern is checked by its content against the dark reference, with every display: a
 * manual one is shown by someone who may press Enter before the screen has changed. */
static int capture_position(struct cap *c)
{
    struct eigcal_img8 white = {0, 0, 0, 0, NULL};
    int rc, i;

    rc = capture_pattern(c, EIGCAL_PATTERN_BLACK, 0.0, 0);
    if (rc != 0)
        return rc;
    if ((rc = eigcal_pattern_refs_set_dark(&c->refs, &c->accepted)) != 0)
        return refs_error(c, rc);
    rc = capture_pattern(c, EIGCAL_PATTERN_WHITE, 0.0, 1);
    if (rc == 0)
        rc = save_frame(c, EIGCAL_PATTERN_WHITE, 0.0);
    if (rc != 0)
        return rc;
    if (copy_img(c, &white, &c->accepted) != 0 || copy_img(c, &c->bright, &c->accepted) != 0) {
        eigcal_img8_free(&white);
        return -ENOMEM;
    }
    c->have_bright = 1;
    rc = eigcal_pattern_refs_set_white(&c->refs, &white);
    if (rc != 0)
        rc = refs_error(c, rc);
    if (rc == 0)
        rc = check_screen_size(c);
    if (rc == 0)
        warn_white_at_top(c, &white);
    if (rc == 0)
        rc = capture_pattern(c, EIGCAL_PATTERN_BLACK, 0.0, 1);
    if (rc == 0)
        rc = save_frame(c, EIGCAL_PATTERN_BLACK, 0.0);
    /* The references for the stripe checks: this position's black and white. */
    if (rc == 0 && ((rc = eigcal_pattern_refs_set_dark(&c->refs, &c->accepted)) != 0 ||
                    (rc = eigcal_pattern_refs_set_white(&c->refs, &white)) != 0))
        rc = refs_error(c, rc);
    eigcal_img8_free(&white);
    if (rc == 0)
        rc = check_screen_size(c);
    if (rc != 0)
        return rc;
    c->have_prev_stripes = 0;
    for (i = 0; i < c->o->nangles; i++) {
        if (i > 0 && !c->disp->manual) {
            rc = capture_pattern(c, EIGCAL_PATTERN_BLACK, 0.0, 1); /* the blank */
            if (rc != 0)
                return rc;
        }
        rc = capture_stripes(c, c->o->angles[i]);
        if (rc == 0)
            rc = save_frame(c, EIGCAL_PATTERN_STRIPES, c->o->angles[i]);
        if (rc != 0)
            return rc;
        if (copy_img(c, &c->prev_stripes, &c->accepted) != 0)
            return -ENOMEM;
        c->have_prev_stripes = 1;
    }
    return 0;
}

/* ---- coverage feedback ------------------------------------------------------------------ */

/* Which cells of the image circle have line points so far, and where to go next. */
static void feedback(struct cap *c)
{
    const struct eigcal_capture_events *ev = c->ev;
    struct eigcal_extract_options eo;
    struct eigcal_extract_report rep;
    struct eigcal_lineset ls;
    struct eigcal_capture_coverage cov;
    struct eigcal_capture_advice adv;
    char err[4200], line[256], aerr[300];
    int i, j;
    size_t n;

    memset(&rep, 0, sizeof rep);
    memset(&cov, 0, sizeof cov);
    eigcal_extract_options_default(&eo);
    if (eigcal_extract_session(c->o->outdir, &eo, &ls, &rep, err, sizeof err) != 0) {
        say(ev, EIGCAL_CAPTURE_INFO, "coverage: no lines yet (%s)", err);
        eigcal_lineset_free(&ls);
        eigcal_extract_report_free(&rep);
        return;
    }
    eigcal_capture_coverage_count(&ls, c->o->fov, &cov);
    cov.position = c->res->position;
    cov.positions = rep.positions;
    say(ev, EIGCAL_CAPTURE_INFO,
        "coverage after position %d: %d lines, %ld points in %d positions (nominal %g-degree "
        "lens; cells of 15 x 45 degrees; points per cell):", cov.position, cov.nlines,
        cov.npoints, cov.positions, cov.fov);
    n = (size_t)snprintf(line, sizeof line, "  theta    ");
    for (j = 0; j < EIGCAL_CAPTURE_SECTORS && n < sizeof line; j++)
        n += (size_t)snprintf(line + n, sizeof line - n, " %6s",
                              j == 0 ? "right" : j == 2 ? "down" : j == 4 ? "left"
                                                 : j == 6 ? "up" : "");
    say(ev, EIGCAL_CAPTURE_INFO, "%s", line);
    for (i = 0; i < EIGCAL_CAPTURE_RINGS; i++) {
        n = (size_t)snprintf(line, sizeof line, "  %3d-%-3d%s ", 15 * i, 15 * (i + 1),
                             i == EIGCAL_CAPTURE_RINGS - 1 ? "+" : " ");
        for (j = 0; j < EIGCAL_CAPTURE_SECTORS && n < sizeof line; j++) {
            if (!cov.inside[i][j])
                n += (size_t)snprintf(line + n, sizeof line - n, " %6s", "");
            else
                n += (size_t)snprintf(line + n, sizeof line - n, " %6ld", cov.count[i][j]);
        }
        say(ev, EIGCAL_CAPTURE_INFO, "%s", line);
    }
    /* (One position cannot determine a fit: the cells advise until there are two, which
     * spares a slow board the pipeline's attempts.) */
    snprintf(aerr, sizeof aerr, "one position: no fit yet");
    if (rep.positions >= 2 && eigcal_capture_advise(&ls, c->o->fov, &adv, aerr, sizeof aerr) == 0) {
        cov.advice = &adv;
        if (adv.sector < 0)
            n = (size_t)snprintf(line, sizeof line, "the centre of the image");
        else
            n = (size_t)snprintf(line, sizeof line, "%s of the image, about %.0f degrees off the axis",
                                 eigcal_capture_sector_name(adv.sector), adv.theta);
        say(ev, EIGCAL_CAPTURE_INFO,
            "next: turn the camera so the screen appears toward the %s (its centre near pixel "
            "%.0f, %.0f): of the %d places inside the image and the lens's field, it is expected "
            "to reduce the fit's image-position uncertainty over 0-%.0f degrees the most, from "
            "%.3g to %.3g px", line, adv.x, adv.y, adv.candidates, adv.theta_eval, adv.now_px,
            adv.next_px);
    } else if (cov.next_ring >= 0) {
        say(ev, EIGCAL_CAPTURE_INFO,
            "next: turn the camera so the screen appears toward the %s of the image, about %d "
            "degrees off the axis (%ld points there so far; by coverage: %s)",
            eigcal_capture_sector_name(cov.next_sector), (int)cov.next_theta,
            cov.count[cov.next_ring][cov.next_sector], aerr);
    }
    if (rep.warning[0] != '\0')
        say(ev, EIGCAL_CAPTURE_INFO, "extraction: %s", rep.warning);
    if (c->o->coverage_png != NULL) {
        if (eigcal_capture_coverage_png(c->o->coverage_png, &ls, &cov, err, sizeof err) != 0)
            say(ev, EIGCAL_CAPTURE_WARNING, "coverage picture not written: %s", err);
        else
            say(ev, EIGCAL_CAPTURE_INFO, "coverage picture: %s", c->o->coverage_png);
    }
    if (ev->feedback != NULL)
        ev->feedback(ev->user, &cov);
    eigcal_lineset_free(&ls);
    eigcal_extract_report_free(&rep);
}

/* ---- the session folder ----------------------------------------------------------------- */

/* Can the session be written in dir? An existing folder gets a probe file; for a new one
 * its parent must be writable. Read-only folders are found before any device is opened. */
static int check_folder(const struct eigcal_capture_events *ev, const char *dir)
{
    struct stat sb;
    char path[8192], parent[8192], *slash;
    size_t n;
    int fd;

    if (stat(dir, &sb) == 0) {
        if (!S_ISDIR(sb.st_mode)) {
            say(ev, EIGCAL_CAPTURE_ERROR, "%s exists and is not a folder; choose another "
                "session folder", dir);
            return -ENOTDIR;
        }
        if ((size_t)snprintf(path, sizeof path, "%s/.eigcal-probe-XXXXXX", dir) >= sizeof path)
            return -ENAMETOOLONG;
        fd = mkstemp(path);
        if (fd < 0) {
            int e = errno;
            say(ev, EIGCAL_CAPTURE_ERROR, "the session folder %s is not writable (%s); choose "
                "a writable folder or fix its permissions", dir, strerror(e));
            return -e;
        }
        close(fd);
        unlink(path);
        return 0;
    }
    if (errno != ENOENT) {
        int e = errno;
        say(ev, EIGCAL_CAPTURE_ERROR, "cannot use the session folder %s: %s", dir, strerror(e));
        return -e;
    }
    n = strlen(dir);
    if (n >= sizeof parent)
        return -ENAMETOOLONG;
    memcpy(parent, dir, n + 1);
    while (n > 1 && parent[n - 1] == '/')
        parent[--n] = '\0';
    slash = strrchr(parent, '/');
    if (slash == NULL)
        snprintf(parent, sizeof parent, ".");
    else if (slash == parent)
        parent[1] = '\0';
    else
        *slash = '\0';
    if (access(parent, W_OK | X_OK) != 0) {
        int e = errno;
        say(ev, EIGCAL_CAPTURE_ERROR, "cannot create the session folder %s: %s is %s; choose "
            "a writable place", dir, parent, e == ENOENT ? "missing" : strerror(e));
        return -e;
    }
    return 0;
}

/* A temporary file of host/util/atomic.h: NAME.tmpXXXXXX. */
static int is_tmp_name(const char *name)
{
    size_t n = strlen(name);
    return n > 10 && strncmp(name + n - 10, ".tmp", 4) == 0;
}

/* Remove the temporary files a killed run left in dir; returns how many. */
static int remove_tmp_files(const char *dir)
{
    DIR *d = opendir(dir);
    struct dirent *e;
    char path[8192];
    int removed = 0;

    if (d == NULL)
        return 0;
    while ((e = readdir(d)) != NULL) {
        struct stat sb;
        if (!is_tmp_name(e->d_name) ||
            (size_t)snprintf(path, sizeof path, "%s/%s", dir, e->d_name) >= sizeof path)
            continue;
        if (lstat(path, &sb) == 0 && S_ISREG(sb.st_mode) && unlink(path) == 0)
            removed++;
    }
    closedir(d);
    return removed;
}

/* Remove the frames of position from s (in memory); returns how many. */
static int forget_position(struct eigcal_session *s, int position)
{
    int k, kept = 0, n = s->nframes;
    for (k = 0; k < s->nframes; k++)
        if (s->frames[k].position != position)
            s->frames[kept++] = s->frames[k];
    s->nframes = kept;
    return n - kept;
}

int eigcal_capture_prepare(const struct eigcal_capture_options *o,
                           const struct eigcal_capture_events *ev,
                           struct eigcal_capture_result *res)
{
    char path[8192], err[8400];
    struct stat sb;
    int rc, npositions, *pos;

    memset(res, 0, sizeof *res);
    eigcal_session_init(&res->session, 0, 0);
    res->latency = -1.0;
    snprintf(path, sizeof path, "%s/%s", o->outdir, EIGCAL_SESSION_FILE);
    if (!o->resume)
        return stat(path, &sb) == 0 ? EIGCAL_CAPTURE_EXISTS : check_folder(ev, o->outdir);
    if (stat(path, &sb) != 0) {
        say(ev, EIGCAL_CAPTURE_ERROR, "--resume: nothing to resume in %s (no %s); run without "
            "--resume to start a session there", o->outdir, EIGCAL_SESSION_FILE);
        return -ENOENT;
    }
    if ((rc = check_folder(ev, o->outdir)) != 0)
        return rc;
    /* A killed run may have left NAME.tmpXXXXXX files (frames, session.txt, patterns). */
    res->removed_tmp = remove_tmp_files(o->outdir);
    snprintf(path, sizeof path, "%s/patterns", o->outdir);
    res->removed_tmp += remove_tmp_files(path);
    if (res->removed_tmp > 0)
        say(ev, EIGCAL_CAPTURE_INFO, "removed %d temporary files left by an interrupted run",
            res->removed_tmp);
    if (eigcal_session_read_partial(o->outdir, &res->session, err, sizeof err) != 0) {
        say(ev, EIGCAL_CAPTURE_ERROR, "--resume: %s", err);
        return -EINVAL;
    }
    npositions = eigcal_session_positions(&res->session, NULL, 0);
    pos = malloc(sizeof(int) * (size_t)(npositions > 0 ? npositions : 1));
    if (pos == NULL) {
        say(ev, EIGCAL_CAPTURE_ERROR, "out of memory");
        return -ENOMEM;
    }
    eigcal_session_positions(&res->session, pos, npositions);
    res->position = npositions > 0 ? pos[npositions - 1] + 1 : 0;
    free(pos);
    /* A capture that stopped before any stripes of its last position leaves only reference
     * frames there: take that position again (its files are replaced). */
    if (res->position > 0) {
        struct eigcal_session *s = &res->session;
        int last = res->position - 1, has_stripes = 0, k;
        for (k = 0; k < s->nframes; k++)
            has_stripes |= s->frames[k].position == last &&
                           s->frames[k].pattern == EIGCAL_PATTERN_STRIPES;
        if (!has_stripes) {
            forget_position(s, last);
            say(ev, EIGCAL_CAPTURE_INFO, "position %d has no stripes frame (the capture "
                "stopped there): taking it again", last);
            res->position = last;
            npositions--;
        }
    }
    res->start_position = res->position;
    say(ev, EIGCAL_CAPTURE_INFO, "resuming %s: %d frames in %d positions; adding positions "
        "%d..%d", o->outdir, res->session.nframes, npositions, res->position,
        res->position + o->positions - 1);
    return 0;
}

/* For a manual display: the patterns, once, in SESSION/patterns/. */
static int write_patterns(struct cap *c)
{
    struct eigcal_img8 pic = {0, 0, 0, 0, NULL};
    char name[64], path[8192], err[8400];
    int i, rc = 0, kinds[2] = {EIGCAL_PATTERN_WHITE, EIGCAL_PATTERN_BLACK};

    snprintf(path, sizeof path, "%s/patterns", c->o->outdir);
    if (mkdir(path, 0777) != 0 && errno != EEXIST) {
        say(c->ev, EIGCAL_CAPTURE_ERROR, "cannot create %s: %s", path, strerror(errno));
        return -errno;
    }
    if (eigcal_img8_alloc(&pic, c->disp->width, c->disp->height, 1) != 0) {
        say(c->ev, EIGCAL_CAPTURE_ERROR, "out of memory for a %dx%d screen", c->disp->width,
            c->disp->height);
        return -ENOMEM;
    }
    for (i = 0; i < 2 + c->o->nangles && rc == 0; i++) {
        int kind = i < 2 ? kinds[i] : EIGCAL_PATTERN_STRIPES;
        double a = i < 2 ? 0.0 : c->o->angles[i - 2];
        eigcal_capture_pattern_file(kind, a, name, sizeof name);
        snprintf(path, sizeof path, "%s/%s", c->o->outdir, name);
        err[0] = '\0';
        if (eigcal_pattern_render(&pic, kind, a, c->period) != 0 ||
            eigcal_png_write8(path, &pic, err, sizeof err) != 0) {
            say(c->ev, EIGCAL_CAPTURE_ERROR, "cannot write the pattern %s: %s", path, err);
            rc = -EIO;
        }
    }
    eigcal_img8_free(&pic);
    if (rc == 0)
        say(c->ev, EIGCAL_CAPTURE_INFO, "patterns for the screen written to %s/patterns/ (%dx%d)",
            c->o->outdir, c->disp->width, c->disp->height);
    return rc;
}

/* Between positions: black on screen, then the operator's Enter or the rig's interval. */
static int wait_position(struct cap *c, int k)
{
    char prompt[128];
    int rc;
    blank(c);
    if (c->o->interval >= 0.0) {
        double until;
        if (k == 0)
            return 0;
        say(c->ev, EIGCAL_CAPTURE_INFO, "position %d in %g s", c->res->position, c->o->interval);
        until = now(c) + c->o->interval;
        while (!stopped(c)) {
            double left = until - now(c);
            if (left <= 0.0)
                return 0;
            c->clk->sleep(c->clk->user, left < 0.05 ? left : 0.05);
        }
        return EIGCAL_CAPTURE_STOP;
    }
    snprintf(prompt, sizeof prompt, "move the camera to position %d, then press Enter",
             c->res->position);
    rc = c->ev->ask(c->ev->user, prompt);
    if (stopped(c))
        return EIGCAL_CAPTURE_STOP;
    if (rc != 0)
        c->res->end_of_input = 1;
    return rc != 0 ? EIGCAL_CAPTURE_STOP : 0;
}

/* The current position's frames leave the session: their files are removed and the list
 * forgets them (session.txt is not rewritten here). Returns how many there were. */
static int remove_position_frames(struct cap *c)
{
    struct eigcal_session *s = &c->res->session;
    char path[8192];
    int k;
    for (k = 0; k < s->nframes; k++)
        if (s->frames[k].position == c->res->position) {
            snprintf(path, sizeof path, "%s/%s", c->o->outdir, s->frames[k].file);
            unlink(path);
        }
    return forget_position(s, c->res->position);
}

/* After the screen failed (a lost DRM master): the position cannot be finished, so its frames
 * leave the session (files and session.txt), which then holds complete positions only. */
static void drop_position(struct cap *c)
{
    struct eigcal_session *s = &c->res->session;
    char path[8192], err[8400];
    int n = remove_position_frames(c);
    if (s->nframes == 0 && !c->o->resume) {
        /* Nothing complete: no session at all (the folder goes if this run made it empty). */
        snprintf(path, sizeof path, "%s/%s", c->o->outdir, EIGCAL_SESSION_FILE);
        unlink(path);
        rmdir(c->o->outdir);
        say(c->ev, EIGCAL_CAPTURE_NOTICE, "position %d was not finished: no session was "
            "written", c->res->position);
        return;
    }
    if (n == 0)
        return;
    if (eigcal_session_write(c->o->outdir, s, err, sizeof err) != 0)
        say(c->ev, EIGCAL_CAPTURE_ERROR, "%s", err);
    else
        say(c->ev, EIGCAL_CAPTURE_NOTICE, "position %d was not finished: its %d frames were "
            "removed; the session holds complete positions only (%d)", c->res->position, n,
            eigcal_session_positions(s, NULL, 0));
}

/* The screen lost its picture during the position (EIGCAL_CAPTURE_RETRY): forget the
 * position's frames (they are taken again under the same names) and say so; -EIO after
 * MAX_RETRIES. */
static int retry_position(struct cap *c, int *tries)
{
    struct eigcal_session *s = &c->res->session;
    char err[8400];
    if (++*tries > MAX_RETRIES) {
        say(c->ev, EIGCAL_CAPTURE_ERROR, "position %d: %s lost the picture %d times; check "
            "the screen and resume", c->res->position, c->o->display_name, MAX_RETRIES);
        return -EIO;
    }
    /* session.txt lists what is kept, and the folder holds nothing else. */
    if (remove_position_frames(c) > 0 &&
        eigcal_session_write(c->o->outdir, s, err, sizeof err) != 0) {
        say(c->ev, EIGCAL_CAPTURE_ERROR, "%s; the previous session.txt is kept", err);
        return -EIO;
    }
    c->res->stale = c->res->rejected = c->res->damaged = 0;
    say(c->ev, EIGCAL_CAPTURE_NOTICE, "position %d: %s lost the picture (page closed or "
        "reloaded); taking the position again", c->res->position, c->o->display_name);
    /* As at the start of a position, the screen is black before the dark reference is
     * taken: what it showed last (white, stripes) must not pass for it. */
    blank(c);
    return 0;
}

static int run_positions(struct cap *c)
{
    const struct eigcal_capture_options *o = c->o;
    struct eigcal_capture_result *res = c->res;
    int k, rc, tries;

    for (k = 0; k < o->positions; k++, res->position++) {
        if (stopped(c))
            return EIGCAL_CAPTURE_STOP;
        if ((rc = wait_position(c, k)) != 0)
            return rc;
        rc = c->cam->start(c->cam->user);
        if (rc != 0)
            return capture_error(c, rc == -EPIPE ? -ENODEV : rc, "the start of streaming");
        tries = 0;
        if (k == 0 && !c->disp->manual) {
            while ((rc = warm_up(c)) == EIGCAL_CAPTURE_RETRY && retry_position(c, &tries) == 0)
                ;
        } else if (k == 0 && o->lock) {
            lock_controls(c, " (display none: latency not measured)");
        }
        res->stale = res->rejected = res->damaged = 0;
        while (rc == 0 && (rc = capture_position(c)) == EIGCAL_CAPTURE_RETRY &&
               (rc = retry_position(c, &tries)) == 0)
            ;
        if (rc == EIGCAL_CAPTURE_RETRY)
            rc = -EIO; /* retry_position said why */
        if (rc != 0) {
            c->cam->stop(c->cam->user);
            if (c->display_failed)
                drop_position(c);
            return rc;
        }
        rc = c->cam->stop(c->cam->user);
        if (rc == -ENODEV)
            return capture_error(c, rc, "the end of the position");
        res->positions_done++;
        say(c->ev, EIGCAL_CAPTURE_INFO, "position %d: %d frames saved (%ld early frames "
            "skipped, %ld not matching, %ld damaged)", res->position, 2 + o->nangles,
            res->stale, res->rejected, res->damaged);
        if (o->feedback)
            feedback(c);
    }
    return 0;
}

int eigcal_capture_run(const struct eigcal_capture_options *o,
                       const struct eigcal_capture_camera *cam,
                       const struct eigcal_capture_display *disp,
                       const struct eigcal_capture_clock *clk,
                       const struct eigcal_capture_events *ev,
                       struct eigcal_capture_result *res)
{
    struct cap c;
    struct eigcal_session *s = &res->session;
    int rc = 0;

    memset(&c, 0, sizeof c);
    c.o = o;
    c.cam = cam;
    c.disp = disp;
    c.clk = clk;
    c.ev = ev;
    c.res = res;
    c.period = o->period > 0.0 ? o->period : disp->width / 8.0;
    eigcal_pattern_refs_init(&c.refs);

    if (o->resume && (s->width != cam->width || s->height != cam->height)) {
        say(ev, EIGCAL_CAPTURE_ERROR, "the session's frames are %dx%d but the camera gives "
            "%dx%d; use --size %dx%d (or the same format)", s->width, s->height, cam->width,
            cam->height, s->width, s->height);
        return -EINVAL;
    }
    if (!o->resume)
        eigcal_session_init(s, cam->width, cam->height);
    if (mkdir(o->outdir, 0777) != 0 && errno != EEXIST) {
        rc = -errno;
        say(ev, EIGCAL_CAPTURE_ERROR, "cannot create %s: %s", o->outdir, strerror(errno));
        return rc;
    }
    if (eigcal_img8_alloc(&c.cur, cam->width, cam->height, 1) != 0 ||
        (!disp->manual && eigcal_img8_alloc(&c.screen, disp->width, disp->height, 1) != 0)) {
        say(ev, EIGCAL_CAPTURE_ERROR, "out of memory");
        rc = -ENOMEM;
    }
    if (rc == 0 && disp->manual)
        rc = write_patterns(&c);
    if (rc == 0)
        rc = run_positions(&c);
    if (rc != 0 && res->interrupted)
        say(ev, EIGCAL_CAPTURE_NOTICE, "interrupted at position %d; the session so far is kept "
            "(add positions with --resume)", res->position);
    else if (rc == EIGCAL_CAPTURE_STOP && res->end_of_input)
        say(ev, EIGCAL_CAPTURE_ERROR, "end of input at position %d (one line per position is "
            "read from stdin; use --interval for unattended runs); the session so far is kept",
            res->position);
    blank(&c);
    eigcal_img8_free(&c.screen);
    eigcal_img8_free(&c.cur);
    eigcal_img8_free(&c.last);
    eigcal_img8_free(&c.accepted);
    eigcal_img8_free(&c.prev_stripes);
    eigcal_img8_free(&c.bright);
    eigcal_pattern_refs_free(&c.refs);
    return rc;
}
