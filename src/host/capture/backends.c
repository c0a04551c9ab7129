/*
 * The real devices as capture interfaces (host/capture/backends.h).
 */
#include "host/capture/backends.h"

#include "host/capture/fbdisplay.h"
#include "host/capture/v4l2cap.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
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

static int v4l2_lock(void *user, char *info, size_t infolen, char *failed, size_t failedlen)
{
    return eigcal_v4l2cap_lock_controls(user, info, infolen, failed, failedlen);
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

/* A screen of width x height shown through show(user, ...); manual 0: the run switches it
 * itself, 1: a person does when asked. No lost hook. */
static void set_display(struct eigcal_capture_display *d, void *user, int width, int height,
                        int manual, int (*show)(void *, int, double, const struct eigcal_img8 *))
{
    const struct eigcal_capture_display z = {user, width, height, manual, show, NULL};
    *d = z;
}

void eigcal_capture_display_fb(struct eigcal_capture_display *d, struct eigcal_fbdisplay *fb)
{
    set_display(d, fb, fb->xres, fb->yres, 0, fb_show);
}

static int drm_show(void *user, int kind, double angle, const struct eigcal_img8 *picture)
{
    (void)kind;
    (void)angle;
    return eigcal_drmdisplay_show(user, picture);
}

void eigcal_capture_display_drm(struct eigcal_capture_display *d, struct eigcal_drmdisplay *drm)
{
    set_display(d, drm, drm->width, drm->height, 0, drm_show);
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
    set_display(d, state, width, height, 1, manual_show);
}

/* The --display forms: a prefix and the device after it, or a word alone. */
static const struct {
    const char *prefix;
    int kind;
    int has_device;
} screen_kinds[] = {
    {"fb:", EIGCAL_SCREEN_FB, 1},
    {"drm:", EIGCAL_SCREEN_DRM, 1},
    {"http:", EIGCAL_SCREEN_HTTP, 1},
    {"none", EIGCAL_SCREEN_NONE, 0},
};

/* ADDR:PORT of http: (ADDR may be [IPv6]) into s->path and s->http_port: 0 or -EINVAL. */
static int parse_http(struct eigcal_capture_screen *s, const char *a)
{
    const char *colon = strrchr(a, ':');
    size_t n;
    long port;
    char *end;
    if (colon == NULL || colon == a || colon[1] == '\0')
        return -EINVAL;
    port = strtol(colon + 1, &end, 10);
    if (*end != '\0' || port < 0 || port > 65535)
        return -EINVAL;
    n = (size_t)(colon - a);
    if (a[0] == '[' && n >= 2 && a[n - 1] == ']') {
        a++;
        n -= 2;
    }
    if (n == 0 || n >= sizeof s->path)
        return -EINVAL;
    memcpy(s->path, a, n);
    s->path[n] = '\0';
    snprintf(s->http_port, sizeof s->http_port, "%ld", port);
    s->kind = EIGCAL_SCREEN_HTTP;
    return 0;
}

int eigcal_capture_screen_parse(struct eigcal_capture_screen *s, const char *spec)
{
    size_t i;
    memset(s, 0, sizeof *s);
    s->kind = -1;
    s->fb.fd = s->drm.fd = s->http.lfd = -1;
    s->wait_browser = 60.0;
    for (i = 0; i < sizeof screen_kinds / sizeof screen_kinds[0]; i++) {
        size_t n = strlen(screen_kinds[i].prefix);
        const char *rest = spec + n, *colon;
        if (!screen_kinds[i].has_device) {
            if (strcmp(spec, screen_kinds[i].prefix) != 0)
                continue;
            s->kind = screen_kinds[i].kind;
            return 0;
        }
        if (strncmp(spec, screen_kinds[i].prefix, n) != 0 || rest[0] == '\0')
            continue;
        if (screen_kinds[i].kind == EIGCAL_SCREEN_HTTP)
            return parse_http(s, rest);
        /* drm:PATH:CONNECTOR; device paths have no colon. */
        colon = screen_kinds[i].kind == EIGCAL_SCREEN_DRM ? strchr(rest, ':') : NULL;
        if (colon != NULL && (colon == rest || colon[1] == '\0' ||
                              strlen(colon + 1) >= sizeof s->connector))
            return -EINVAL;
        n = colon != NULL ? (size_t)(colon - rest) : strlen(rest);
        if (n >= sizeof s->path)
            return -EINVAL;
        memcpy(s->path, rest, n);
        s->path[n] = '\0';
        if (colon != NULL)
            snprintf(s->connector, sizeof s->connector, "%s", colon + 1);
        s->kind = screen_kinds[i].kind;
        return 0;
    }
    return -EINVAL;
}

int eigcal_capture_screen_open(struct eigcal_capture_screen *s, struct eigcal_capture_display *d,
                               const struct eigcal_capture_events *ev, const char *outdir,
                               int width, int height, char *desc, size_t desclen, char *err,
                               size_t errlen)
{
    int rc;
    switch (s->kind) {
    case EIGCAL_SCREEN_FB:
        if ((rc = eigcal_fbdisplay_open(&s->fb, s->path, err, errlen)) != 0)
            return rc;
        eigcal_capture_display_fb(d, &s->fb);
        snprintf(desc, desclen, "%s, %dx%d, %d bits per pixel", s->path, s->fb.xres, s->fb.yres,
                 s->fb.bpp);
        return 0;
    case EIGCAL_SCREEN_DRM:
        rc = eigcal_drmdisplay_open(&s->drm, s->path, s->connector[0] ? s->connector : NULL,
                                    err, errlen);
        if (rc != 0)
            return rc;
        eigcal_capture_display_drm(d, &s->drm);
        snprintf(desc, desclen, "%s connector %s (id %u), %dx%d at %.0f Hz, page flips", s->path,
                 s->drm.connector, s->drm.connector_id, s->drm.width, s->drm.height,
                 s->drm.refresh);
        return 0;
    case EIGCAL_SCREEN_HTTP:
        if ((rc = eigcal_httpdisplay_open(&s->http, s->path, s->http_port, err, errlen)) != 0)
            return rc;
        s->http.wait = s->wait_browser;
        s->http.ev = ev;
        snprintf(desc, desclen, "open %s in a browser on the screen (listening on %s only)",
                 s->http.url, s->path);
        return 0; /* d is filled by eigcal_capture_screen_ready once the page is there */
    default:
        eigcal_capture_display_manual(d, &s->manual, ev, outdir, width, height);
        snprintf(desc, desclen, "shown by someone else, patterns %dx%d", width, height);
        return 0;
    }
}

int eigcal_capture_screen_ready(struct eigcal_capture_screen *s, struct eigcal_capture_display *d,
                                const struct eigcal_capture_events *ev, int attended, int width,
                                int height, char *desc, size_t desclen, char *err, size_t errlen)
{
    struct eigcal_httpdisplay *h = &s->http;
    int rc;
    desc[0] = '\0';
    if (s->kind != EIGCAL_SCREEN_HTTP)
        return 0;
    rc = eigcal_httpdisplay_wait_page(h, s->wait_browser, err, errlen);
    if (rc == EIGCAL_CAPTURE_STOP)
        snprintf(err, errlen, "interrupted while waiting for the browser");
    if (rc != 0)
        return rc;
    if (attended && width == 0) {
        if (ev->ask == NULL ||
            ev->ask(ev->user, "make the page full screen on the screen (click it or press "
                    "F11), then press Enter") != 0) {
            snprintf(err, errlen, "end of input while waiting for the full-screen page");
            return EIGCAL_CAPTURE_STOP;
        }
        (void)eigcal_httpdisplay_serve(h, 300); /* a resize asks again with the new size */
        if (h->pid[0] == '\0' &&
            (rc = eigcal_httpdisplay_wait_page(h, s->wait_browser, err, errlen)) != 0)
            return rc;
    }
    h->screen_w = width > 0 ? width : h->page_w;
    h->screen_h = width > 0 ? height : h->page_h;
    eigcal_capture_display_http(d, h);
    snprintf(desc, desclen, "the browser's page, patterns of %dx%d pixels (page %dx%d device "
             "pixels, devicePixelRatio %g)", h->screen_w, h->screen_h, h->page_w, h->page_h,
             h->dpr);
    return 0;
}

const char *eigcal_capture_screen_hint(const struct eigcal_capture_screen *s)
{
    if (s->kind == EIGCAL_SCREEN_DRM && s->drm.lost_master)
        return "another program took over the screen (it became DRM master: a compositor "
               "or login screen started, or the virtual terminal was switched); stop it or "
               "switch back, then run again (with --resume to add to a session that was kept)";
    return NULL;
}

void eigcal_capture_screen_close(struct eigcal_capture_screen *s)
{
    if (s->kind == EIGCAL_SCREEN_FB)
        eigcal_fbdisplay_close(&s->fb);
    else if (s->kind == EIGCAL_SCREEN_DRM)
        eigcal_drmdisplay_close(&s->drm);
    else if (s->kind == EIGCAL_SCREEN_HTTP)
        eigcal_httpdisplay_close(&s->http);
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
