/*
 * host/capture/capture.h: the capture state machine of eigcal-capture (docs/capture.md), with
 * the camera, the screen, the clock and the operator injected, so a program (or a test,
 * frame by frame) drives it with any frame source.
 *
 *   struct eigcal_capture_options o;
 *   struct eigcal_capture_result res;
 *   eigcal_capture_options_default(&o);
 *   o.outdir = "capture1";
 *   o.positions = 6;
 *   if (eigcal_capture_prepare(&o, &ev, &res) != 0) ...       (before opening any device)
 *   ... open the devices, fill cam / disp / clk (host/capture/backends.h) ...
 *   rc = eigcal_capture_run(&o, &cam, &disp, &clk, &ev, &res);
 *   ... res.session lists the frames on disk ...
 *   eigcal_capture_result_free(&res);
 *
 * Per position: black (a dark reference, not saved), white, black, then each stripe angle
 * (with a black blank between two angles when the run switches the screen itself). After a
 * switch, frames stamped before it (plus half the measured latency) are discarded; a frame
 * is accepted when it is checked to show the pattern (host/synth/pattern.h) and --settle
 * consecutive accepted frames agree. Frames and session.txt are written atomically as they
 * arrive. The first position of a run that switches the screen itself warms the camera up
 * on white, locks its controls and measures the display-to-camera latency.
 *
 * The white level of every stripes frame is checked against the position's white frame: over
 * the screen mask, the median of (frame - black) / (white - black) among the pixels above half
 * way (the white stripes) must lie within 1 +- white_drift (0.08: 8% of the white-black
 * range, about 16 grey levels on a 200-level screen, twice what noise and the stripes' edges
 * move it). A frame outside is retaken (up to retakes times, then an error): the camera's
 * exposure, gain or white balance moved (not locked, or it cannot be), or the light did.
 *
 * Nothing is printed: every message goes through ev->message, one line each, without the
 * tool's name (the caller adds "TOOL: error: " to EIGCAL_CAPTURE_ERROR lines and so on).
 * Functions returning int give 0, EIGCAL_CAPTURE_STOP (interrupted or the operator's input
 * ended) or -errno; every failure has sent an EIGCAL_CAPTURE_ERROR message first.
 */
#ifndef EIGCAL_HOST_CAPTURE_H
#define EIGCAL_HOST_CAPTURE_H

#include <stddef.h>
#include "host/io/png_io.h"
#include "host/io/session.h"
#include "host/capture/coverage.h"

#define EIGCAL_CAPTURE_MAX_ANGLES 32
/* Returned when the run was interrupted (ev->stop_requested) or the operator's input ended. */
#define EIGCAL_CAPTURE_STOP (-1000)
/* Returned by eigcal_capture_prepare: the folder already holds a session (no resume). */
#define EIGCAL_CAPTURE_EXISTS (-1001)
/* Returned by a display's show or lost: the screen lost the picture (a browser page closed
 * or reloaded); the run takes the position again. */
#define EIGCAL_CAPTURE_RETRY (-1002)

/* Message levels: INFO and PROMPT are for the user's terminal (stdout), NOTICE, WARNING and
 * ERROR for stderr ("TOOL: ", "TOOL: warning: ", "TOOL: error: "). */
enum {
    EIGCAL_CAPTURE_INFO = 0,
    EIGCAL_CAPTURE_NOTICE = 1,
    EIGCAL_CAPTURE_WARNING = 2,
    EIGCAL_CAPTURE_ERROR = 3
};

/* A frame source. grab waits up to timeout_ms for the next frame, converts it into frame
 * (grey, width x height, allocated by the run) and gives its timestamp in *t (seconds on
 * the clock of struct eigcal_capture_clock). grab returns 0, -ETIMEDOUT (no frame yet),
 * -EIO (a damaged frame: skipped), -ENODEV (the camera is gone) or another -errno. start
 * and stop bracket each position (streaming on and off; -EPIPE from start also means the
 * camera is gone). lock (may be NULL: nothing to lock) switches exposure, gain, white
 * balance (and the power-line filter) to manual, summarises what it locked in info and what
 * it could not in failed ("" when nothing failed). */
struct eigcal_capture_camera {
    void *user;
    int width, height;
    int (*start)(void *user);
    int (*stop)(void *user);
    int (*grab)(void *user, int timeout_ms, struct eigcal_img8 *frame, double *t);
    int (*lock)(void *user, char *info, size_t infolen, char *failed, size_t failedlen);
};

/* A screen. show puts pattern kind (EIGCAL_PATTERN_WHITE, _BLACK, _STRIPES at angle
 * degrees) on screen and returns once it is (0, EIGCAL_CAPTURE_STOP or -errno). picture is
 * the pattern rendered at width x height, or NULL when manual is 1. manual: someone else
 * shows each pattern when show asks them (--display none): the patterns are then written
 * to SESSION/patterns/ once, there is no black screen while the camera moves, no warm-up,
 * no latency measurement and no blank between angles. show may also return
 * EIGCAL_CAPTURE_RETRY (the previous picture was lost since). lost (may be NULL: a screen
 * that keeps its picture) is asked before every camera frame: 1 once the picture of the
 * last show is no longer on screen; the run then drops the position's frames (files
 * removed, session.txt rewritten) and takes it again after a black screen, the camera
 * streaming on (at most 5 times, then -EIO). */
struct eigcal_capture_display {
    void *user;
    int width, height;
    int manual;
    int (*show)(void *user, int kind, double angle, const struct eigcal_img8 *picture);
    int (*lost)(void *user);
};

/* Time: now in seconds on the camera's timestamp clock (CLOCK_MONOTONIC for V4L2); sleep
 * (between positions of an --interval rig) at most s seconds. */
struct eigcal_capture_clock {
    void *user;
    double (*now)(void *user);
    void (*sleep)(void *user, double s);
};

/* The caller's side. message: one line of output (may be NULL). ask: show prompt and wait
 * for the operator's Enter; 0, or EIGCAL_CAPTURE_STOP at the end of input (used between
 * positions without an interval, and by the manual display: required then). stop_requested (may be NULL): nonzero stops the run at
 * the next frame (Ctrl-C). feedback (may be NULL): the coverage after each position. */
struct eigcal_capture_events {
    void *user;
    void (*message)(void *user, int level, const char *text);
    int (*ask)(void *user, const char *prompt);
    int (*stop_requested)(void *user);
    void (*feedback)(void *user, const struct eigcal_capture_coverage *cov);
};

struct eigcal_capture_options {
    const char *outdir;        /* the session folder (required) */
    const char *camera_name;   /* for messages ("/dev/video0") */
    const char *display_name;  /* for messages ("/dev/fb0") */
    int positions;             /* positions to capture (8) */
    int resume;                /* 1: add positions to the session in outdir (0) */
    int lock;                  /* lock exposure, gain and white balance (1) */
    int feedback;              /* extract lines and report the coverage after each (1) */
    int settle;                /* consecutive agreeing frames to accept one (2) */
    int nangles;               /* stripe angles (4: 0 45 90 135) */
    double angles[EIGCAL_CAPTURE_MAX_ANGLES];
    double period;             /* stripe period in screen px; 0: screen width / 8 (0) */
    double timeout;            /* s to see a pattern (5) */
    double stable;             /* grey levels two agreeing frames may differ by (4) */
    double interval;           /* s between positions; < 0: ask (-1) */
    double fov;                /* nominal field of view for the coverage cells (180) */
    double warmup;             /* s of auto exposure on white before locking (1) */
    double white_drift;        /* the white level a stripes frame may move by (0.08 of the
                                  white reference) before it is retaken */
    int retakes;               /* retakes of a frame whose white level moved (3) */
    const char *coverage_png;  /* write the coverage picture here after each position */
};

void eigcal_capture_options_default(struct eigcal_capture_options *o);

/* One line (printf format) through ev->message at level; nothing when ev or its message is
 * NULL. For the backends' messages too. */
#if defined(__GNUC__)
__attribute__((format(printf, 3, 4)))
#endif
void eigcal_capture_say(const struct eigcal_capture_events *ev, int level, const char *fmt, ...);

/* What a run did. counts are of the last position taken. */
struct eigcal_capture_result {
    struct eigcal_session session; /* the frames on disk (session.txt as written), owned */
    int start_position;  /* the first position of this run */
    int position;        /* the position being (or last) captured */
    int positions_done;  /* positions completed by this run */
    double latency;      /* display-to-camera latency, s; -1 when not measured */
    double frame_dt;     /* frame period from timestamps, s; 0 when not measured */
    long stale, rejected, damaged; /* frames too early / not matching / damaged */
    long retaken;        /* frames retaken because the white level moved (the whole run) */
    int vanished;        /* 1: the camera disappeared */
    int interrupted;     /* 1: ev->stop_requested stopped the run */
    int end_of_input;    /* 1: ev->ask reported the end of input */
    int removed_tmp;     /* temporary files of a killed run removed by prepare */
};

void eigcal_capture_result_free(struct eigcal_capture_result *res);

/* Before any device is opened: check that outdir can hold the session (an existing folder
 * is written to by a probe file; a new one's parent must be writable), and with o->resume
 * read the session there, drop a last position without stripes (it is taken again), remove
 * the temporary files a killed run left (NAME.tmpXXXXXX) and say where the run goes on.
 * res is initialised here. Returns 0; EIGCAL_CAPTURE_EXISTS (no message) when outdir holds
 * a session and o->resume is 0; -errno after an error message. */
int eigcal_capture_prepare(const struct eigcal_capture_options *o,
                           const struct eigcal_capture_events *ev,
                           struct eigcal_capture_result *res);

/* Capture o->positions positions into outdir (created if missing) after prepare. Returns
 * 0 when all were captured, EIGCAL_CAPTURE_STOP (res->interrupted or res->end_of_input;
 * a message said so), or -errno after an error message; the session on disk is valid in
 * every case. */
int eigcal_capture_run(const struct eigcal_capture_options *o,
                       const struct eigcal_capture_camera *cam,
                       const struct eigcal_capture_display *disp,
                       const struct eigcal_capture_clock *clk,
                       const struct eigcal_capture_events *ev,
                       struct eigcal_capture_result *res);

/* The file a pattern is written to for a manual display, relative to the session folder:
 * "patterns/white.png", "patterns/a045.png", ... */
void eigcal_capture_pattern_file(int kind, double angle, char *buf, size_t len);

/* "white", "black", "stripes at 45 degrees" into buf; returns buf. */
const char *eigcal_capture_pattern_label(int kind, double angle, char *buf, size_t len);

#endif
