/*
 * host/capture/backends.h: the real devices as the interfaces of host/capture/capture.h: a
 * V4L2 camera, a Linux framebuffer, a screen someone else drives (--display none) and
 * CLOCK_MONOTONIC (the clock V4L2 stamps frames with).
 *
 *   struct eigcal_capture_camera camif;
 *   struct eigcal_capture_display disp;
 *   struct eigcal_capture_clock clk;
 *   eigcal_capture_camera_v4l2(&camif, &cam);        (cam opened by eigcal_v4l2cap_open)
 *   eigcal_capture_display_fb(&disp, &fb);           (fb opened by eigcal_fbdisplay_open)
 *   eigcal_capture_clock_monotonic(&clk);
 *   eigcal_capture_run(&o, &camif, &disp, &clk, &ev, &res);
 *
 * The structs keep pointers to cam, fb and state: those must outlive the run.
 *
 * The screen a tool's --display names (fb:PATH, drm:PATH[:CONNECTOR], none) is opened through
 * struct eigcal_capture_screen: parse the option, open, run, close. A new kind of screen is
 * one more entry in the table of backends.c and one more case in open, show and close.
 */
#ifndef EIGCAL_HOST_BACKENDS_H
#define EIGCAL_HOST_BACKENDS_H

#include "host/capture/capture.h"

#include "host/capture/drmdisplay.h"
#include "host/capture/fbdisplay.h"
#include "host/capture/httpdisplay.h"

struct eigcal_v4l2cap;

/* A V4L2 camera (host/capture/v4l2cap.h, opened) as a frame source: grey out_width x
 * out_height frames. */
void eigcal_capture_camera_v4l2(struct eigcal_capture_camera *c, struct eigcal_v4l2cap *cam);

/* A framebuffer (host/capture/fbdisplay.h, opened) as the screen. */
void eigcal_capture_display_fb(struct eigcal_capture_display *d, struct eigcal_fbdisplay *fb);

/* A screen driven by someone else (--display none) of width x height: show asks through
 * ev->ask "show SESSION/patterns/NAME.png (LABEL) full screen, then press Enter". state is
 * the caller's storage for the lifetime of d. */
struct eigcal_capture_manual {
    const struct eigcal_capture_events *ev;
    const char *outdir;
};
void eigcal_capture_display_manual(struct eigcal_capture_display *d,
                                   struct eigcal_capture_manual *state,
                                   const struct eigcal_capture_events *ev, const char *outdir,
                                   int width, int height);

/* A DRM/KMS display (host/capture/drmdisplay.h, opened) as the screen. */
void eigcal_capture_display_drm(struct eigcal_capture_display *d, struct eigcal_drmdisplay *drm);

/* The kinds of screen --display names. */
enum {
    EIGCAL_SCREEN_NONE = 0, /* "none": someone else shows the patterns */
    EIGCAL_SCREEN_FB = 1,   /* "fb:/dev/fbN" */
    EIGCAL_SCREEN_DRM = 2,  /* "drm:/dev/dri/cardN[:CONNECTOR]" */
    EIGCAL_SCREEN_HTTP = 3  /* "http:ADDR:PORT" (ADDR may be [IPv6]) */
};

/* The screen behind a display, with the storage of each kind. */
struct eigcal_capture_screen {
    int kind;
    char path[4096];           /* the device */
    char connector[64];        /* DRM: the connector's id or name, "" for the first connected */
    char http_port[16];        /* http: the port; path holds the address */
    double wait_browser;       /* http: s to wait for the page to be opened (default 60) */
    struct eigcal_fbdisplay fb;
    struct eigcal_httpdisplay http;
    struct eigcal_drmdisplay drm;
    struct eigcal_capture_manual manual;
};

/* Parse a --display value into s (nothing opened). Returns 0, or -EINVAL when spec is none of
 * the forms above. */
int eigcal_capture_screen_parse(struct eigcal_capture_screen *s, const char *spec);

/* Open the screen and fill d. width x height: the pattern size of a manual screen. desc gets
 * a one-line description for the user ("/dev/fb0, 800x480, 32 bits per pixel"). Returns 0 or
 * -errno with err filled (what is wrong and what to do). */
int eigcal_capture_screen_open(struct eigcal_capture_screen *s, struct eigcal_capture_display *d,
                               const struct eigcal_capture_events *ev, const char *outdir,
                               int width, int height, char *desc, size_t desclen, char *err,
                               size_t errlen);

/* Make the screen ready once it is open: for a browser's page (http), wait for the page to
 * be opened at the URL desc printed by eigcal_capture_screen_open, and when attended (someone
 * presses Enter through ev->ask) and width is 0, ask for it to be made full screen; the
 * patterns take the page's size, or width x height when not 0; then fill d. Other kinds:
 * nothing to do. desc gets a line for the user ("" when nothing). 0, EIGCAL_CAPTURE_STOP or
 * -errno with err filled. */
int eigcal_capture_screen_ready(struct eigcal_capture_screen *s, struct eigcal_capture_display *d,
                                const struct eigcal_capture_events *ev, int attended, int width,
                                int height, char *desc, size_t desclen, char *err, size_t errlen);

/* After a failed run: what the user should know about the screen (a lost DRM master), or
 * NULL. */
const char *eigcal_capture_screen_hint(const struct eigcal_capture_screen *s);

/* Close the screen (a DRM display gets its previous picture back). Safe when not open. */
void eigcal_capture_screen_close(struct eigcal_capture_screen *s);

/* CLOCK_MONOTONIC and nanosleep. */
void eigcal_capture_clock_monotonic(struct eigcal_capture_clock *c);

#endif
