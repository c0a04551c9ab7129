/*
 * The real devices as capture interfaces (host/capture/backends.h).
 */
#include "host/capture/backends.h"

#include "host/capture/fbdisplay.h"
#include "host/capture/v4l2cap.h"

#include <stdio.h>
#include <time.h>

static int v4l2_start(void *user)
{
    return eigcal_v4l2cap_start(user);
}

static int v4l2_stop(void *user)
{
    return eigcal_v4l2cap_stop(user);
}

static int v4l2_grab(void *user, int timeout_ms, struct eigcal_img8 *frame, double *t)
{
    return eigcal_v4l2cap_grab(user, timeout_ms, frame, t, NULL);
}

static int v4l2_lock(void *user, char *info, size_t infolen)
{
    return eigcal_v4l2cap_lock_controls(user, info, infolen);
}

void eigcal_capture_camera_v4l2(struct eigcal_capture_camera *c, struct eigcal_v4l2cap *cam)
{
    c->user = cam;
    c->width = cam->out_width;
    c->height = cam->out_height;
    c->start = v4l2_start;
    c->stop = v4l2_stop;
    c->grab = v4l2_grab;
    c->lock = v4l2_lock;
}

static int fb_show(void *user, int kind, double angle, const struct eigcal_img8 *picture)
{
    (void)kind;
    (void)angle;
    return eigcal_fbdisplay_show(user, picture);
}

void eigcal_capture_display_fb(struct eigcal_capture_display *d, struct eigcal_fbdisplay *fb)
{
    d->user = fb;
    d->width = fb->xres;
    d->height = fb->yres;
    d->manual = 0;
    d->show = fb_show;
    d->lost = NULL;
}

static int manual_show(void *user, int kind, double angle, const struct eigcal_img8 *picture)
{
    const struct eigcal_capture_manual *m = user;
    char name[64], label[64], prompt[8400];
    (void)picture;
    eigcal_capture_pattern_file(kind, angle, name, sizeof name);
    snprintf(prompt, sizeof prompt, "show %s/%s (%s) full screen, then press Enter", m->outdir,
             name, eigcal_capture_pattern_label(kind, angle, label, sizeof label));
    return m->ev->ask(m->ev->user, prompt) != 0 ? EIGCAL_CAPTURE_STOP : 0;
}

void eigcal_capture_display_manual(struct eigcal_capture_display *d,
                                   struct eigcal_capture_manual *state,
                                   const struct eigcal_capture_events *ev, const char *outdir,
                                   int width, int height)
{
    state->ev = ev;
    state->outdir = outdir;
    d->user = state;
    d->width = width;
    d->height = height;
    d->manual = 1;
    d->show = manual_show;
    d->lost = NULL;
}

static double mono_now(void *user)
{
    struct timespec ts;
    (void)user;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static void mono_sleep(void *user, double s)
{
    struct timespec ts;
    (void)user;
    if (!(s > 0.0))
        return;
    ts.tv_sec = (time_t)s;
    ts.tv_nsec = (long)((s - (double)ts.tv_sec) * 1e9);
    nanosleep(&ts, NULL);
}

void eigcal_capture_clock_monotonic(struct eigcal_capture_clock *c)
{
    c->user = NULL;
    c->now = mono_now;
    c->sleep = mono_sleep;
}
