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
 */
#ifndef EIGCAL_HOST_BACKENDS_H
#define EIGCAL_HOST_BACKENDS_H

#include "host/capture/capture.h"

struct eigcal_v4l2cap;
struct eigcal_fbdisplay;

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

/* CLOCK_MONOTONIC and nanosleep. */
void eigcal_capture_clock_monotonic(struct eigcal_capture_clock *c);

#endif
