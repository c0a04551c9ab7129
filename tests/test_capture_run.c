/* Tests of the capture state machine (host/capture/capture.h) driven frame by frame: a
 * scripted camera films a scripted screen on a scripted clock (no devices, no wall clock, no
 * sleeps). The frame at timestamp t shows what the screen showed at t - latency, pasted into
 * a rectangle of the frame; faults (damaged frames, a stall, a vanishing camera, a dimmed
 * room, flicker) are switched on by frame number. */
#include "host/capture/backends.h"
#include "host/capture/capture.h"
#include "host/io/png_io.h"
#include "host/io/session.h"
#include "host/synth/pattern.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

#include "tmpdir.h"

#define FW 160 /* frame */
#define FH 120
#define SX 40  /* the screen's rectangle in the frame, 1:1 with the display */
#define SY 30
#define SW 80
#define SH 60
#define BG 12  /* outside the screen */
#define BLACK 20
#define WHITE 220
#define PERIOD 16.0
#define MAXSHOWS 400

struct shown {
    double t; /* on screen from */
    int kind;
    double angle;
    double gain; /* the fraction of the white-black range the camera films it at (1) */
    unsigned char pic[SW * SH];
};

struct sim {
    double t, dt, latency;
    int manual;           /* 1: a manual display (the run passes no picture) */
    double manual_delay;  /* manual: the screen changes this long after Enter */
    int nshows;
    struct shown shows[MAXSHOWS];
    long frames;          /* frames delivered (grab calls that gave one) */
    long grabs;           /* grab calls */
    double seen;          /* the screen time the last frame showed */
    long vanish_after;    /* > 0: -ENODEV after this many frames */
    long eio_every;       /* > 0: every Nth grab is a damaged frame */
    long eio_from;        /* > 0: every grab from this frame on is damaged */
    long stall_from;      /* > 0: no frames after this many; -1: none at all */
    long flicker_every;   /* > 0: every Nth frame the screen is a flat grey */
    int no_stripes;       /* 1: stripes never reach the screen (it stays black) */
    int dim_white;        /* > 0: the white level (a dim screen) */
    int late_black;       /* > 0: blacks after the first white of a position are this bright */
    double latency_after_warmup; /* > 0: the latency becomes this after the first position */
    long stop_after;      /* > 0: Ctrl-C after this many frames */
    int ask_limit;        /* > 0: the input ends at this ask */
    int lose_at, losses;  /* > 0: the screen loses its picture after show lose_at, losses times */
    int asks, starts, stops, locks;
    const char *lock_failed; /* what lock reports it could not lock (NULL: nothing) */
    int drift_takes;      /* > 0: the first this many stripes shows are filmed at ... */
    double drift_gain;    /* ... this fraction of the white-black range (an exposure that moved) */
    int stripes_shows;    /* stripes patterns shown so far */
    int show_fail_after;  /* > 0: show fails with -EACCES after this many (a lost master) */
    int nfeedback, feedback_pos[16];
    long feedback_points[16];
    char log[65536];
    size_t loglen;
};

static unsigned noise(struct sim *s, int x, int y)
{
    unsigned h = (unsigned)(s->frames * 7919 + x * 31 + y * 17);
    h ^= h >> 7;
    h *= 2654435761u;
    return (h >> 13) % 3; /* 0..2 grey levels */
}

/* What is on screen at time t: the last show at or before t. */
static const struct shown *on_screen(const struct sim *s, double t)
{
    int i;
    for (i = s->nshows - 1; i >= 0; i--)
        if (s->shows[i].t <= t)
            return &s->shows[i];
    return NULL; /* black before the first show */
}

static int sim_grab(void *user, int timeout_ms, struct eigcal_img8 *frame, double *ts)
{
    struct sim *s = user;
    const struct shown *sh;
    int x, y, firstwhite_seen = 0, i;
    double seen;
    assert_int_equal(frame->width, FW);
    assert_true(timeout_ms > 0);
    if (s->vanish_after > 0 && s->frames >= s->vanish_after)
        return -ENODEV;
    if (s->stall_from != 0 && s->frames >= s->stall_from) {
        s->t += timeout_ms * 1e-3;
        return -ETIMEDOUT;
    }
    s->t += s->dt;
    if ((s->eio_every > 0 && ++s->grabs % s->eio_every == 0) ||
        (s->eio_from > 0 && s->frames >= s->eio_from)) {
        s->frames += s->eio_from > 0; /* a stream of damaged frames still advances */
        return -EIO;
    }
    s->frames++;
    if (s->stop_after > 0 && s->frames >= s->stop_after)
        s->stop_after = -1; /* the flag is raised; this frame still arrives */
    /* latency_after_warmup: from the second position on (after the run measured it); the
     * picture freezes while the longer pipeline fills (it never goes back in time). */
    seen = s->t - (s->latency_after_warmup > 0.0 && s->starts >= 2 ? s->latency_after_warmup
                                                                    : s->latency);
    if (seen < s->seen)
        seen = s->seen;
    s->seen = seen;
    sh = on_screen(s, seen);
    /* late_black: a black shown after the position's white is brighter (a light came on). */
    if (sh != NULL && sh->kind == EIGCAL_PATTERN_BLACK && s->late_black > 0)
        for (i = 0; i < s->nshows && &s->shows[i] != sh; i++) {
            if (s->shows[i].kind == EIGCAL_PATTERN_WHITE)
                firstwhite_seen = 1;
        }
    for (y = 0; y < FH; y++)
        for (x = 0; x < FW; x++) {
            int v = BG;
            if (x >= SX && x < SX + SW && y >= SY && y < SY + SH) {
                int p = sh != NULL ? sh->pic[(y - SY) * SW + (x - SX)] : 0;
                int lo = firstwhite_seen ? s->late_black : BLACK;
                int hi = s->dim_white > 0 ? s->dim_white : WHITE;
                if (sh != NULL)
                    hi = lo + (int)lrint((hi - lo) * sh->gain);
                v = lo + (hi - lo) * p / 255;
                if (s->flicker_every > 0 && s->frames % s->flicker_every == 0)
                    v = 120;
            }
            frame->data[(size_t)y * frame->stride + (size_t)x] =
                (unsigned char)(v + (int)noise(s, x, y));
        }
    *ts = s->t;
    if (getenv("EIGCAL_TEST_TRACE") != NULL)
        fprintf(stderr, "frame %ld t %.3f shows %d %g\n", s->frames, s->t, sh ? sh->kind : -1,
                sh ? sh->angle : 0.0);
    return 0;
}

static int sim_start(void *user)
{
    ((struct sim *)user)->starts++;
    return 0;
}

static int sim_stop(void *user)
{
    ((struct sim *)user)->stops++;
    return 0;
}

static int sim_lock(void *user, char *info, size_t len, char *failed, size_t flen)
{
    struct sim *s = user;
    s->locks++;
    snprintf(info, len, "exposure locked");
    snprintf(failed, flen, "%s", s->lock_failed != NULL ? s->lock_failed : "");
    return 1;
}

static int sim_show(void *user, int kind, double angle, const struct eigcal_img8 *pic)
{
    struct sim *s = user;
    struct shown *sh;
    int y;
    if (s->show_fail_after > 0 && s->nshows >= s->show_fail_after)
        return -EACCES;
    assert_true(s->nshows < MAXSHOWS);
    sh = &s->shows[s->nshows++];
    sh->kind = kind;
    sh->angle = angle;
    sh->t = s->t + (s->manual ? s->manual_delay : 0.0);
    sh->gain = 1.0;
    if (kind == EIGCAL_PATTERN_STRIPES && ++s->stripes_shows <= s->drift_takes)
        sh->gain = s->drift_gain;
    if (getenv("EIGCAL_TEST_TRACE") != NULL)
        fprintf(stderr, "show %d %g at %.3f\n", kind, angle, sh->t);
    if (s->manual) {
        struct eigcal_img8 img;
        assert_null(pic);
        if (kind == EIGCAL_PATTERN_STRIPES && s->no_stripes)
            kind = EIGCAL_PATTERN_BLACK;
        assert_int_equal(eigcal_img8_alloc(&img, SW, SH, 1), 0);
        assert_int_equal(eigcal_pattern_render(&img, kind, angle, PERIOD), 0);
        for (y = 0; y < SH; y++)
            memcpy(sh->pic + y * SW, img.data + (size_t)y * img.stride, SW);
        eigcal_img8_free(&img);
        s->asks++;
        return s->ask_limit > 0 && s->asks >= s->ask_limit ? EIGCAL_CAPTURE_STOP : 0;
    }
    assert_non_null(pic);
    assert_int_equal(pic->width, SW);
    assert_int_equal(pic->height, SH);
    for (y = 0; y < SH; y++)
        memcpy(sh->pic + y * SW, pic->data + (size_t)y * pic->stride, SW);
    if (kind == EIGCAL_PATTERN_STRIPES && s->no_stripes)
        memset(sh->pic, 0, sizeof sh->pic);
    return 0;
}

/* A screen that loses its picture (a browser page closed) once lose_at shows were made,
 * losses times (one show apart). */
static int sim_lost(void *user)
{
    struct sim *s = user;
    if (s->lose_at <= 0 || s->losses <= 0 || s->nshows < s->lose_at)
        return 0;
    s->losses--;
    s->lose_at = s->nshows + 1;
    return 1;
}

static double sim_now(void *user)
{
    return ((struct sim *)user)->t;
}

static void sim_sleep(void *user, double sec)
{
    assert_true(sec > 0.0);
    ((struct sim *)user)->t += sec;
}

static void sim_message(void *user, int level, const char *text)
{
    static const char tag[] = "INWE";
    struct sim *s = user;
    int n = snprintf(s->log + s->loglen, sizeof s->log - s->loglen, "%c %s\n", tag[level], text);
    if (n > 0 && s->loglen + (size_t)n < sizeof s->log)
        s->loglen += (size_t)n;
}

static int sim_ask(void *user, const char *prompt)
{
    struct sim *s = user;
    sim_message(user, EIGCAL_CAPTURE_INFO, prompt);
    s->asks++;
    return s->ask_limit > 0 && s->asks >= s->ask_limit ? EIGCAL_CAPTURE_STOP : 0;
}

static int sim_stop_requested(void *user)
{
    return ((struct sim *)user)->stop_after < 0;
}

static void sim_feedback(void *user, const struct eigcal_capture_coverage *cov)
{
    struct sim *s = user;
    assert_true(s->nfeedback < 16);
    s->feedback_pos[s->nfeedback] = cov->position;
    s->feedback_points[s->nfeedback++] = cov->npoints;
}

/* The whole harness of one test. */
struct rig {
    struct sim *s;
    char dir[512], out[600];
    struct eigcal_capture_options o;
    struct eigcal_capture_result res;
    struct eigcal_capture_camera cam;
    struct eigcal_capture_display disp;
    struct eigcal_capture_clock clk;
    struct eigcal_capture_events ev;
};

static void rig_init(struct rig *r, int manual)
{
    struct sim *s = calloc(1, sizeof *s);
    assert_non_null(s);
    memset(r, 0, sizeof *r);
    r->s = s;
    s->t = 100.0;
    s->dt = 1.0 / 30.0;
    s->latency = 0.1; /* 3 frames */
    s->manual = manual;
    tu_make_tmpdir(r->dir, sizeof r->dir, "caprun");
    snprintf(r->out, sizeof r->out, "%s/s", r->dir);
    eigcal_capture_options_default(&r->o);
    r->o.outdir = r->out;
    r->o.camera_name = "/dev/videoX";
    r->o.positions = 2;
    r->o.nangles = 2;
    r->o.angles[0] = 0.0;
    r->o.angles[1] = 90.0;
    r->o.period = PERIOD;
    r->o.timeout = 1.0;
    r->o.warmup = 0.2;
    r->o.feedback = 0;
    r->cam = (struct eigcal_capture_camera){s, FW, FH, sim_start, sim_stop, sim_grab, sim_lock};
    r->disp = (struct eigcal_capture_display){s, SW, SH, manual, sim_show, NULL};
    r->clk = (struct eigcal_capture_clock){s, sim_now, sim_sleep};
    r->ev = (struct eigcal_capture_events){s, sim_message, sim_ask, sim_stop_requested,
                                           sim_feedback};
}

static int rig_run(struct rig *r)
{
    int rc = eigcal_capture_prepare(&r->o, &r->ev, &r->res);
    if (rc != 0)
        return rc;
    rc = eigcal_capture_run(&r->o, &r->cam, &r->disp, &r->clk, &r->ev, &r->res);
    if (getenv("EIGCAL_TEST_LOG") != NULL) /* the run's messages, for a failing case */
        fputs(r->s->log, stderr);
    return rc;
}

static void rig_free(struct rig *r)
{
    eigcal_capture_result_free(&r->res);
    tu_remove_tree(r->dir);
    free(r->s);
}

/* A test's rig again, fresh (for a second run in one test). */
static void rig_again(struct rig *r, int manual)
{
    rig_free(r);
    rig_init(r, manual);
}

/* The group's fixtures: a rig on a switched screen (framebuffer) or a manual display. */
static int rig_setup_with(void **state, int manual)
{
    struct rig *r = calloc(1, sizeof *r);
    if (r == NULL)
        return -1;
    rig_init(r, manual);
    *state = r;
    return 0;
}

static int rig_setup(void **state)
{
    return rig_setup_with(state, 0);
}

static int rig_setup_manual(void **state)
{
    return rig_setup_with(state, 1);
}

static int rig_teardown(void **state)
{
    rig_free(*state);
    free(*state);
    return 0;
}

static int logged(const struct rig *r, const char *text)
{
    return strstr(r->s->log, text) != NULL;
}

/* The grey level of a saved frame at (x, y). */
static int frame_px(const struct rig *r, const char *file, int x, int y)
{
    struct eigcal_img8 img;
    char path[800], err[512];
    int v;
    snprintf(path, sizeof path, "%s/%s", r->out, file);
    assert_int_equal(eigcal_png_read8(path, 1, &img, err, sizeof err), 0);
    assert_int_equal(img.width, FW);
    v = img.data[(size_t)y * img.stride + (size_t)x];
    eigcal_img8_free(&img);
    return v;
}

/* session.txt on disk lists exactly res.session's frames, every one a file; no temporary
 * file is left. */
static void assert_session_on_disk(const struct rig *r, int nframes)
{
    struct eigcal_session s;
    char err[4200];
    int i, n;
    assert_int_equal(r->res.session.nframes, nframes);
    assert_int_equal(eigcal_session_read_partial(r->out, &s, err, sizeof err), 0);
    assert_int_equal(s.nframes, nframes);
    for (i = 0; i < nframes; i++)
        assert_string_equal(s.frames[i].file, r->res.session.frames[i].file);
    eigcal_session_free(&s);
    n = tu_count_entries(r->out);
    assert_int_equal(n, nframes + 1 + (r->disp.manual ? 1 : 0)); /* + session.txt, patterns */
}

/* Frames of the screen centre: white, black and two-level stripes. */
static void assert_frames_right(const struct rig *r, int position)
{
    char f[64];
    int lo = 255, hi = 0, x;
    snprintf(f, sizeof f, "p%03d_white.png", position);
    assert_true(frame_px(r, f, SX + 5, SY + 5) > WHITE - 5);
    assert_true(frame_px(r, f, SX + SW / 2, SY + SH / 2) > WHITE - 5);
    assert_true(frame_px(r, f, 5, 5) < BG + 5);
    snprintf(f, sizeof f, "p%03d_black.png", position);
    assert_true(frame_px(r, f, SX + SW / 2, SY + SH / 2) < BLACK + 5);
    snprintf(f, sizeof f, "p%03d_a000.png", position);
    for (x = 0; x < SH; x += 2) {
        int v = frame_px(r, f, SX + SW / 2, SY + x);
        lo = v < lo ? v : lo;
        hi = v > hi ? v : hi;
    }
    assert_true(lo < BLACK + 10 && hi > WHITE - 10);
}

/* Framebuffer mode, two positions: warm-up on white, lock, the latency from a black-to-white
 * switch, then per position black, white, black, stripes with a blank between the angles;
 * the frames saved show what they claim. */
static void test_run_fb_warmup_latency_and_sequence(void **state)
{
    struct rig *r = *state;
    int i, n = 0, want[] = {EIGCAL_PATTERN_BLACK, EIGCAL_PATTERN_BLACK, EIGCAL_PATTERN_WHITE,
                            EIGCAL_PATTERN_BLACK, EIGCAL_PATTERN_STRIPES,
                            EIGCAL_PATTERN_BLACK, EIGCAL_PATTERN_STRIPES};
    assert_int_equal(rig_run(r), 0);
    assert_int_equal(r->res.positions_done, 2);
    assert_session_on_disk(r, 8);
    assert_frames_right(r, 0);
    assert_frames_right(r, 1);
    /* 3 frames of latency: the first frame showing white is 3..4 periods after the switch. */
    assert_true(r->res.latency >= 0.1 - 1e-9 && r->res.latency < 0.1 + r->s->dt + 1e-9);
    assert_true(fabs(r->res.frame_dt - r->s->dt) < 1e-9);
    assert_true(logged(r, "I display-to-camera latency: 1"));
    assert_true(logged(r, "frames at 30.0 fps)"));
    assert_true(logged(r, "N camera controls: exposure locked\n"));
    assert_false(logged(r, "camera controls not locked"));
    assert_int_equal(r->s->locks, 1);
    assert_int_equal(r->s->starts, 2);
    assert_int_equal(r->s->stops, 2);
    assert_int_equal(r->s->asks, 2); /* "move the camera" twice */
    assert_true(logged(r, "I move the camera to position 1, then press Enter"));
    assert_true(logged(r, "I position 1: 4 frames saved ("));
    /* The warm-up's shows: white, black (dark), white; the second position's sequence. */
    assert_int_equal(r->s->shows[0].kind, EIGCAL_PATTERN_BLACK); /* while moving */
    assert_int_equal(r->s->shows[1].kind, EIGCAL_PATTERN_WHITE);
    assert_int_equal(r->s->shows[2].kind, EIGCAL_PATTERN_BLACK);
    assert_int_equal(r->s->shows[3].kind, EIGCAL_PATTERN_WHITE);
    for (i = 0; i < r->s->nshows; i++)
        if (i > 3 && r->s->shows[i].kind == EIGCAL_PATTERN_STRIPES)
            n++;
    assert_int_equal(n, 4);
    for (i = 0; i < 7; i++)
        assert_int_equal(r->s->shows[r->s->nshows - 8 + i].kind, want[i]);
    assert_int_equal(r->s->shows[r->s->nshows - 1].kind, EIGCAL_PATTERN_BLACK); /* at the end */
    /* Frames exposed before a switch were skipped by their timestamps. */
    assert_true(r->res.stale > 0);
}

/* The latency triples after the warm-up (a display that starts buffering): frames after
 * the switch still show the old pattern; they are rejected by content, never saved. */
static void test_run_fb_stale_frames_rejected_by_content(void **state)
{
    struct rig *r = *state;
    r->s->latency_after_warmup = 0.3; /* 9 frames; the run measured 3 */
    r->o.timeout = 2.0;
    assert_int_equal(rig_run(r), 0);
    assert_true(r->res.latency < 0.2);
    assert_session_on_disk(r, 8);
    assert_frames_right(r, 1);
    assert_true(r->res.rejected > 0);
}

/* --display none: Enter comes before the screen has changed (the operator is quicker than
 * the other computer's display): the old stripes are still filmed after the prompt, and are
 * never saved as the white reference; every pattern is checked against a dark reference. */
static void test_run_manual_enter_before_screen_changes(void **state)
{
    struct rig *r = *state;
    int i, nblack = 0;
    r->s->manual_delay = 0.3; /* 9 frames after Enter */
    assert_int_equal(rig_run(r), 0);
    assert_session_on_disk(r, 8);
    assert_frames_right(r, 0);
    assert_frames_right(r, 1);
    assert_true(r->res.rejected > 0);
    assert_int_equal(r->s->locks, 1);
    assert_true(logged(r, "N camera controls: exposure locked (display none: latency not measured)"));
    assert_true(logged(r, "I patterns for the screen written to "));
    assert_true(r->res.latency < 0.0);
    /* Per position: a dark reference, white, black, two stripes (no blank between them). */
    for (i = 0; i < r->s->nshows; i++)
        nblack += r->s->shows[i].kind == EIGCAL_PATTERN_BLACK;
    assert_int_equal(r->s->nshows, 10);
    assert_int_equal(nblack, 4);
    assert_int_equal(r->s->shows[5].kind, EIGCAL_PATTERN_BLACK);
    assert_int_equal(r->s->shows[6].kind, EIGCAL_PATTERN_WHITE);
}

/* The manual display through its real implementation: the prompts name the pattern files,
 * which exist; the end of input in the middle of a position stops the run with a message. */
static void test_run_manual_prompts_and_end_of_input(void **state)
{
    struct rig *r = *state;
    struct eigcal_capture_manual m;
    char path[700];
    struct stat sb;
    eigcal_capture_display_manual(&r->disp, &m, &r->ev, r->out, SW, SH);
    r->s->ask_limit = 3; /* move, black, then the input ends at the white prompt */
    assert_int_equal(rig_run(r), EIGCAL_CAPTURE_STOP);
    assert_int_equal(r->res.end_of_input, 1);
    assert_int_equal(r->res.interrupted, 0);
    assert_true(logged(r, "I move the camera to position 0, then press Enter\n"));
    snprintf(path, sizeof path, "I show %s/patterns/white.png (white) full screen, then press "
             "Enter\n", r->out);
    assert_true(logged(r, path));
    assert_true(logged(r, "E end of input at position 0 (one line per position"));
    snprintf(path, sizeof path, "%s/patterns/a090.png", r->out);
    assert_int_equal(stat(path, &sb), 0);
}

/* Damaged frames (-EIO) and flickering frames are skipped and counted; the session is right. */
static void test_run_damaged_and_flickering_frames_retried(void **state)
{
    struct rig *r = *state;
    r->s->eio_every = 5;
    r->s->flicker_every = 7;
    assert_int_equal(rig_run(r), 0);
    assert_session_on_disk(r, 8);
    assert_frames_right(r, 1);
    assert_true(r->res.damaged > 0);
    assert_true(r->res.rejected > 0);
    assert_true(logged(r, " damaged)"));
}

/* One position on a switched screen whose first takes stripes shows are filmed at gain times
 * the white-black range. */
static void rig_drift(struct rig *r, int takes, double gain)
{
    r->o.positions = 1;
    r->s->drift_takes = takes;
    r->s->drift_gain = gain;
}

/* A stripes frame filmed at 80% of the position's white level (the exposure moved) is
 * retaken, once, and the frame kept is the one at the white level; one at 105% is kept as
 * it is (within the 8% allowed). Controls the camera could not lock are reported as a
 * warning. */
static void test_run_white_level_moved_frame_retaken(void **state)
{
    struct rig *r = *state;
    rig_drift(r, 1, 0.8);
    r->s->lock_failed = "gain (no control)";
    assert_int_equal(rig_run(r), 0);
    assert_int_equal(r->res.retaken, 1);
    assert_true(logged(r, "N position 0: stripes at 0 degrees: the white level moved to 80% of "
                           "the white frame's; taking it again"));
    assert_true(logged(r, "W camera controls not locked: gain (no control); the white level is "
                           "checked"));
    assert_session_on_disk(r, 4);
    assert_frames_right(r, 0); /* the a000 frame reaches the white level */

    rig_again(r, 0);
    rig_drift(r, 1, 1.05);
    assert_int_equal(rig_run(r), 0);
    assert_int_equal(r->res.retaken, 0);
    assert_false(logged(r, "taking it again"));
    assert_false(logged(r, "camera controls not locked"));
}

/* The screen refuses a pattern (a lost DRM master) in position 1: the run stops, position
 * 1's frames leave the session (files and session.txt) and position 0 stays; in position 0,
 * nothing is left, not even the folder. */
static void test_run_display_lost_drops_the_position(void **state)
{
    struct rig *r = *state;
    struct stat sb;
    r->s->show_fail_after = 16; /* 3 (warm-up) + 6 per position (2 angles): in position 1 */
    assert_int_equal(rig_run(r), -EACCES);
    assert_true(logged(r, "E cannot draw on the screen: Permission denied"));
    assert_true(logged(r, "N position 1 was not finished: its "));
    assert_session_on_disk(r, 4);
    assert_int_equal(r->res.session.frames[3].position, 0);

    rig_again(r, 0);
    r->s->show_fail_after = 5; /* after the white of position 0 */
    assert_int_equal(rig_run(r), -EACCES);
    assert_true(logged(r, "N position 0 was not finished: no session was written"));
    assert_int_equal(r->res.session.nframes, 0);
    assert_int_not_equal(stat(r->out, &sb), 0);
}

/* A white level that stays off (an exposure that cannot be locked): retakes up to
 * o.retakes, then a clear error; the frames before stay in the session. */
static void test_run_white_level_keeps_moving_error(void **state)
{
    struct rig *r = *state;
    rig_drift(r, 100, 0.7);
    r->o.retakes = 2;
    assert_int_equal(rig_run(r), -ERANGE);
    assert_int_equal(r->res.retaken, 2);
    assert_true(logged(r, "E position 0: stripes at 0 degrees: the white level is 70% of the "
                           "position's white frame (more than 8% off) in 3 takes: the camera's "
                           "exposure, gain or white balance changes by itself"));
    assert_session_on_disk(r, 2); /* white and black of position 0 */
    assert_int_equal(r->s->stops, r->s->starts);
}

/* 30 damaged frames in a row stop the session with a message; what was saved stays. */
static void test_run_damaged_in_a_row_stop(void **state)
{
    struct rig *r = *state;
    r->s->eio_from = 60; /* in the second position */
    r->o.timeout = 2.0;  /* more than 30 frames */
    assert_int_equal(rig_run(r), -EIO);
    assert_true(logged(r, "E /dev/videoX: capturing "));
    assert_session_on_disk(r, r->res.session.nframes);
    assert_int_equal(r->s->stops, r->s->starts);
}

/* A pattern that never reaches the screen: the run stops after --timeout with what it saw;
 * a camera that stops delivering says so instead. */
static void test_run_pattern_not_seen_and_stalled_camera(void **state)
{
    struct rig *r = *state;
    r->s->no_stripes = 1;
    assert_int_equal(rig_run(r), -ETIMEDOUT);
    assert_true(logged(r, "E position 0: no stable frame showing stripes at 0 degrees within 1 s ("));
    assert_true(logged(r, " not matching); check that the screen is in view"));
    assert_session_on_disk(r, 2); /* white and black of position 0 */

    rig_again(r, 1);
    r->s->stall_from = -1;
    assert_int_equal(rig_run(r), -ETIMEDOUT);
    assert_true(logged(r, "E position 0: the camera delivered no frame for 1 s while waiting for"));
}

/* The camera vanishes in the middle of position 1: -ENODEV, a message naming it, and a valid
 * session of the frames saved before (position 0 complete, part of position 1). */
static void test_run_camera_vanishes_mid_position(void **state)
{
    struct rig *r = *state;
    long at;
    r->o.positions = 1;
    assert_int_equal(rig_run(r), 0);
    at = r->s->frames;

    rig_again(r, 0);
    r->s->vanish_after = at + 12; /* in position 1: after its white, before its last stripes */
    assert_int_equal(rig_run(r), -ENODEV);
    assert_int_equal(r->res.vanished, 1);
    assert_true(logged(r, "E the camera /dev/videoX vanished (unplugged or reset) while waiting "
                           "for "));
    assert_true(logged(r, "; the session so far is kept"));
    assert_true(r->res.session.nframes > 4 && r->res.session.nframes < 8);
    assert_session_on_disk(r, r->res.session.nframes);
    assert_int_equal(r->res.positions_done, 1);
    assert_int_equal(r->res.position, 1);
}

static void copy_file(const char *from, const char *to)
{
    size_t n;
    char *buf = tu_slurp(from, &n);
    FILE *f = fopen(to, "wb");
    assert_non_null(f);
    assert_int_equal(fwrite(buf, 1, n, f), n);
    fclose(f);
    free(buf);
}

/* A session stopped in position 1 after its white frame, by a run killed while writing (its
 * temporary files left): --resume removes them, takes position 1 again and reports the
 * counts after dropping it; the camera must give the session's size. */
static void test_resume_after_partial_session(void **state)
{
    struct rig *r = *state;
    char a[800], b[800];
    FILE *f;
    struct stat sb;
    r->o.positions = 1;
    assert_int_equal(rig_run(r), 0);
    eigcal_capture_result_free(&r->res);
    snprintf(a, sizeof a, "%s/p000_white.png", r->out);
    snprintf(b, sizeof b, "%s/p001_white.png", r->out);
    copy_file(a, b);
    snprintf(a, sizeof a, "%s/session.txt", r->out);
    f = fopen(a, "a");
    assert_non_null(f);
    fputs("frame position=1 pattern=white file=p001_white.png\n", f);
    fclose(f);
    snprintf(a, sizeof a, "%s/p001_black.png.tmpAb12Cd", r->out);
    copy_file(b, a);
    snprintf(a, sizeof a, "%s/session.txt.tmpXy34Zw", r->out);
    copy_file(b, a);

    r->o.resume = 1;
    r->o.positions = 2;
    memset(r->s->log, 0, sizeof r->s->log);
    r->s->loglen = 0;
    assert_int_equal(eigcal_capture_prepare(&r->o, &r->ev, &r->res), 0);
    assert_int_equal(r->res.removed_tmp, 2);
    assert_int_equal(stat(a, &sb), -1);
    assert_true(logged(r, "I removed 2 temporary files left by an interrupted run\n"));
    assert_true(logged(r, "I position 1 has no stripes frame (the capture stopped there): "
                           "taking it again\n"));
    snprintf(a, sizeof a, "I resuming %s: 4 frames in 1 positions; adding positions 1..2\n",
             r->out);
    assert_true(logged(r, a));
    assert_int_equal(r->res.start_position, 1);

    /* A camera of another size is refused. */
    r->cam.width = FW / 2;
    assert_int_equal(eigcal_capture_run(&r->o, &r->cam, &r->disp, &r->clk, &r->ev, &r->res), -EINVAL);
    assert_true(logged(r, "E the session's frames are 160x120 but the camera gives 80x120"));
    r->cam.width = FW;
    assert_int_equal(eigcal_capture_run(&r->o, &r->cam, &r->disp, &r->clk, &r->ev, &r->res), 0);
    assert_session_on_disk(r, 12);
    assert_string_equal(r->res.session.frames[4].file, "p001_white.png");
    assert_string_equal(r->res.session.frames[11].file, "p002_a090.png");
    assert_frames_right(r, 1);
    assert_frames_right(r, 2);
}

/* --resume of a folder without session.txt, and a new run into an existing session. */
static void test_prepare_nothing_to_resume_or_existing(void **state)
{
    struct rig *r = *state;
    assert_int_equal(mkdir(r->out, 0777), 0);
    r->o.resume = 1;
    assert_int_equal(eigcal_capture_prepare(&r->o, &r->ev, &r->res), -ENOENT);
    assert_true(logged(r, "E --resume: nothing to resume in "));
    eigcal_capture_result_free(&r->res);
    r->o.resume = 0;
    r->o.positions = 1;
    assert_int_equal(rig_run(r), 0);
    eigcal_capture_result_free(&r->res);
    assert_int_equal(eigcal_capture_prepare(&r->o, &r->ev, &r->res), EIGCAL_CAPTURE_EXISTS);
}

/* Run check() with the permissions of an ordinary user: root writes anywhere. */
static void as_user(void (*check)(const char *), const char *dir)
{
    pid_t pid;
    int st;
    if (geteuid() != 0) {
        check(dir);
        return;
    }
    assert_int_equal(chmod(dir, 0755), 0);
    pid = fork();
    assert_true(pid >= 0);
    if (pid == 0) {
        if (setgid(65534) != 0 || setuid(65534) != 0)
            _exit(3);
        check(dir);
        _exit(0);
    }
    assert_int_equal(waitpid(pid, &st, 0), pid);
    assert_true(WIFEXITED(st));
    assert_int_equal(WEXITSTATUS(st), 0);
}

static void check_readonly(const char *dir)
{
    struct rig r;
    struct sim *s = calloc(1, sizeof *s);
    char ro[600], sub[700];
    struct stat sb;
    if (s == NULL)
        _exit(4);
    memset(&r, 0, sizeof r);
    r.ev = (struct eigcal_capture_events){s, sim_message, sim_ask, NULL, NULL};
    r.s = s;
    eigcal_capture_options_default(&r.o);
    /* An existing read-only folder. */
    snprintf(ro, sizeof ro, "%s/ro", dir);
    r.o.outdir = ro;
    if (eigcal_capture_prepare(&r.o, &r.ev, &r.res) != -EACCES || !logged(&r, "E the session "
        "folder ") || !logged(&r, " is not writable (Permission denied); choose a writable "
        "folder") || logged(&r, "disk full"))
        _exit(5);
    /* A new folder in it: not created, the message says where. */
    snprintf(sub, sizeof sub, "%s/ro/new", dir);
    r.o.outdir = sub;
    if (eigcal_capture_prepare(&r.o, &r.ev, &r.res) != -EACCES ||
        !logged(&r, "E cannot create the session folder ") || stat(sub, &sb) == 0)
        _exit(6);
    eigcal_capture_result_free(&r.res);
    free(s);
}

/* A read-only folder is found before any device is opened, with a clear message (not "disk
 * full?"); a new folder is not created by prepare (a camera that then fails to open leaves
 * nothing behind) but by the run. */
static void test_prepare_checks_writability_first(void **state)
{
    struct rig *r = *state;
    char ro[600];
    struct stat sb;
    snprintf(ro, sizeof ro, "%s/ro", r->dir);
    assert_int_equal(mkdir(ro, 0555), 0);
    as_user(check_readonly, r->dir);
    assert_int_equal(chmod(ro, 0755), 0);

    r->o.positions = 1;
    assert_int_equal(eigcal_capture_prepare(&r->o, &r->ev, &r->res), 0);
    assert_int_equal(stat(r->out, &sb), -1); /* not yet */
    assert_int_equal(eigcal_capture_run(&r->o, &r->cam, &r->disp, &r->clk, &r->ev, &r->res), 0);
    assert_int_equal(stat(r->out, &sb), 0);
    assert_session_on_disk(r, 4);
}

/* A dim screen (white only 40 levels above black) whose black brightens after the white (a
 * light came on): the mask of white minus the saved black is too small, and the run says so. */
static void test_run_screen_too_small_says_why(void **state)
{
    struct rig *r = *state;
    r->s->dim_white = 60;
    r->s->late_black = 38;
    r->o.positions = 1;
    assert_int_equal(rig_run(r), -EINVAL);
    assert_true(logged(r, "E position 0: the white screen lights up only "));
    assert_true(logged(r, " pixels; bring the screen into view (closer) and resume\n"));
}

/* Ctrl-C in the middle of a position stops at the next frame, with a notice; the session is
 * valid. */
static void test_run_interrupted(void **state)
{
    struct rig *r = *state;
    r->s->stop_after = 60;
    assert_int_equal(rig_run(r), EIGCAL_CAPTURE_STOP);
    assert_int_equal(r->res.interrupted, 1);
    assert_true(logged(r, "N interrupted at position "));
    assert_true(logged(r, "; the session so far is kept (add positions with --resume)\n"));
    assert_session_on_disk(r, r->res.session.nframes);
}

/* An unattended rig (--interval): no Enter is asked, the clock waits the interval between
 * positions. */
static void test_run_interval_waits_on_the_clock(void **state)
{
    struct rig *r = *state;
    int i;
    double t_white0 = -1.0, t_black1 = -1.0;
    r->o.interval = 5.0;
    assert_int_equal(rig_run(r), 0);
    assert_int_equal(r->s->asks, 0);
    assert_true(logged(r, "I position 1 in 5 s\n"));
    /* The last stripes of position 0, then black while moving, then 5 s until the next. */
    for (i = 1; i < r->s->nshows; i++)
        if (r->s->shows[i - 1].kind == EIGCAL_PATTERN_STRIPES && r->s->shows[i - 1].angle == 90.0 &&
            r->s->shows[i].kind == EIGCAL_PATTERN_BLACK && t_black1 < 0.0) {
            t_black1 = r->s->shows[i].t;
            t_white0 = r->s->shows[i + 1].t;
        }
    assert_true(t_white0 - t_black1 >= 5.0);
    assert_session_on_disk(r, 8);
}

/* The coverage feedback after each position: the lines of the session so far, counted per
 * cell, the advice and the picture. */
static void test_run_feedback_after_each_position(void **state)
{
    struct rig *r = *state;
    char png[700];
    struct stat sb;
    r->o.feedback = 1;
    snprintf(png, sizeof png, "%s/cov.png", r->dir);
    r->o.coverage_png = png;
    assert_int_equal(rig_run(r), 0);
    assert_int_equal(r->s->nfeedback, 2);
    assert_int_equal(r->s->feedback_pos[0], 0);
    assert_int_equal(r->s->feedback_pos[1], 1);
    assert_true(r->s->feedback_points[0] > 0);
    assert_true(r->s->feedback_points[1] > r->s->feedback_points[0]);
    assert_true(logged(r, "I coverage after position 0: "));
    assert_true(logged(r, "I coverage after position 1: "));
    assert_true(logged(r, "I next: turn the camera so the screen appears toward the "));
    assert_true(logged(r, "I coverage picture: "));
    assert_int_equal(stat(png, &sb), 0);
}

/* The cells: the centre is ring 0, a point right of it sector 0, below it sector 2; points
 * are counted per cell and the advice is the emptiest cell in the frame, inner first. */
/* The screen loses its picture in the middle of position 1 (after its first stripes): the
 * position is taken again on the same stream, its frames replaced; a screen that keeps
 * losing it stops the run after 5 retries with a message. */
static void test_run_lost_picture_retakes_position(void **state)
{
    struct rig *r = *state;
    r->disp.lost = sim_lost;
    /* Shows of position 0: warm-up 3, then black white black stripes black stripes; the
     * blank; position 1: black white black stripes (14). */
    r->s->lose_at = 14;
    r->s->losses = 1;
    assert_int_equal(rig_run(r), 0);
    assert_int_equal(r->res.positions_done, 2);
    assert_session_on_disk(r, 8);
    assert_frames_right(r, 0);
    assert_frames_right(r, 1);
    assert_true(logged(r, "N position 1: the screen lost the picture (page closed or reloaded); "
                           "taking the position again"));
    assert_int_equal(r->s->starts, 2); /* the camera kept streaming */
    assert_true(logged(r, "I position 1: 4 frames saved ("));

    /* Lost after position 1's white and black were saved: session.txt drops them at once. */
    rig_again(r, 0);
    r->disp.lost = sim_lost;
    r->o.positions = 2;
    r->s->lose_at = 14;
    r->s->losses = 100;
    assert_int_equal(rig_run(r), -EIO);
    assert_int_equal(r->res.positions_done, 1);
    assert_session_on_disk(r, 4);

    rig_again(r, 0);
    r->disp.lost = sim_lost;
    r->s->lose_at = 5;
    r->s->losses = 100;
    assert_int_equal(rig_run(r), -EIO);
    assert_true(logged(r, "E position 0: the screen lost the picture 5 times; check the "
                           "screen and resume"));
    assert_int_equal(r->res.positions_done, 0);
    assert_int_equal(r->res.session.nframes, 0); /* what a retry saved was dropped */
}

static void test_coverage_count_cells(void **state)
{
    struct eigcal_lineset ls;
    struct eigcal_capture_coverage cov;
    double xy[8], th;
    int ring, sect, i, j;
    (void)state;
    eigcal_capture_cell(641, 481, 180.0, 320.0, 240.0, &th, &ring, &sect);
    assert_true(fabs(th) < 1e-12);
    assert_int_equal(ring, 0);
    eigcal_capture_cell(641, 481, 180.0, 320.0 + 120.0, 240.0, &th, &ring, &sect);
    assert_true(fabs(th - 90.0 * 120.0 / 240.5) < 1e-9); /* 120 px of the 240.5 half side */
    assert_int_equal(ring, 2);
    assert_int_equal(sect, 0);
    eigcal_capture_cell(641, 481, 180.0, 320.0, 240.0 + 200.0, &th, &ring, &sect);
    assert_int_equal(sect, 2);
    assert_string_equal(eigcal_capture_sector_name(2), "bottom");
    assert_string_equal(eigcal_capture_sector_name(6), "top");

    memset(&ls, 0, sizeof ls);
    ls.width = 641;
    ls.height = 481;
    xy[0] = 320.0; xy[1] = 240.0;          /* ring 0 */
    xy[2] = 330.0; xy[3] = 240.0;          /* ring 0, sector 0 */
    xy[4] = 440.0; xy[5] = 240.0;          /* ring 2, sector 0 */
    xy[6] = 320.0; xy[7] = 440.0;          /* ring 4, bottom */
    ls.xy = xy;
    ls.npoints = 4;
    ls.nlines = 1;
    eigcal_capture_coverage_count(&ls, 180.0, &cov);
    assert_int_equal(cov.count[0][0], 2);
    assert_int_equal(cov.count[2][0], 1);
    assert_int_equal(cov.count[4][2], 1);
    for (i = 0; i < EIGCAL_CAPTURE_RINGS; i++)
        for (j = 0; j < EIGCAL_CAPTURE_SECTORS; j++)
            if (i < 2)
                assert_int_equal(cov.inside[i][j], 1);
    /* The first empty cell in ring order: ring 0, sector 1. */
    assert_int_equal(cov.next_ring, 0);
    assert_int_equal(cov.next_sector, 1);
    assert_true(fabs(cov.next_theta - 7.0) < 1e-12);
    /* A 60-degree lens: the corners reach 50 degrees (ring 3, lower right), the sides less. */
    eigcal_capture_coverage_count(&ls, 60.0, &cov);
    for (j = 0; j < EIGCAL_CAPTURE_SECTORS; j++)
        assert_int_equal(cov.inside[4][j], 0);
    assert_int_equal(cov.inside[3][1], 1);
    assert_int_equal(cov.inside[3][0], 0);
    assert_int_equal(cov.count[0][0], 3); /* 440, 240: 14.97 degrees now */
    assert_int_equal(cov.count[1][2], 1);
}

/* A case that gets a fresh rig in *state (on a switched screen, or a manual display). */
#define rig_test(f) cmocka_unit_test_setup_teardown(f, rig_setup, rig_teardown)
#define rig_test_manual(f) cmocka_unit_test_setup_teardown(f, rig_setup_manual, rig_teardown)

int main(void)
{
    const struct CMUnitTest tests[] = {
        rig_test(test_run_fb_warmup_latency_and_sequence),
        rig_test(test_run_fb_stale_frames_rejected_by_content),
        rig_test_manual(test_run_manual_enter_before_screen_changes),
        rig_test_manual(test_run_manual_prompts_and_end_of_input),
        rig_test(test_run_damaged_and_flickering_frames_retried),
        rig_test(test_run_damaged_in_a_row_stop),
        rig_test(test_run_pattern_not_seen_and_stalled_camera),
        rig_test(test_run_camera_vanishes_mid_position),
        rig_test(test_resume_after_partial_session),
        rig_test(test_prepare_nothing_to_resume_or_existing),
        rig_test(test_prepare_checks_writability_first),
        rig_test_manual(test_run_screen_too_small_says_why),
        rig_test(test_run_interrupted),
        rig_test(test_run_interval_waits_on_the_clock),
        rig_test(test_run_white_level_moved_frame_retaken),
        rig_test(test_run_white_level_keeps_moving_error),
        rig_test(test_run_display_lost_drops_the_position),
        rig_test(test_run_feedback_after_each_position),
        rig_test(test_run_lost_picture_retakes_position),
        cmocka_unit_test(test_coverage_count_cells),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
