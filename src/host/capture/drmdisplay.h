/*
 * host/capture/drmdisplay.h: show grey pictures full-screen through the kernel's DRM/KMS
 * interface (/dev/dri/cardN), for boards without fbdev.
 *
 *   struct eigcal_drmdisplay d;
 *   char err[1024];
 *   if (eigcal_drmdisplay_open(&d, "/dev/dri/card0", NULL, err, sizeof err) != 0) ...
 *   struct eigcal_img8 pic;  eigcal_img8_alloc(&pic, d.width, d.height, 1);
 *   eigcal_pattern_render(&pic, EIGCAL_PATTERN_WHITE, 0.0, 0.0);
 *   rc = eigcal_drmdisplay_show(&d, &pic);    (returns when the flip has completed)
 *   eigcal_drmdisplay_close(&d);              (the previous picture comes back)
 *
 * The ioctls of linux/drm.h and drm_mode.h are called directly (libdrm's headers, not its
 * library). open becomes DRM master, picks the connector (the first connected one, or the one
 * named: its id "42" or its name "HDMI-A-1"), its preferred mode, a CRTC its encoder can
 * drive, creates two XRGB8888 dumb buffers and sets the mode on the first (black). show draws
 * into the other buffer, asks for a page flip with DRM_MODE_PAGE_FLIP_EVENT and reads the fd
 * until the flip-complete event arrives: the picture is then on screen (scanned out from the
 * next vblank on). close restores the CRTC as it was (the console or the compositor's
 * picture), drops master and frees the buffers.
 *
 * Functions returning int give 0 or -errno. -EACCES or -EPERM from show: the display is no
 * longer ours (another program became DRM master: a compositor or login screen started, or a
 * switch of virtual terminal); lost_master is then 1.
 */
#ifndef EIGCAL_HOST_DRMDISPLAY_H
#define EIGCAL_HOST_DRMDISPLAY_H

#include <stddef.h>
#include <stdint.h>
#include "host/io/png_io.h"

struct eigcal_drmdisplay_buffer {
    uint32_t handle, fb_id, pitch;
    uint64_t size;
    unsigned char *mem; /* the mapping, NULL when none */
};

struct eigcal_drmdisplay {
    int fd;                   /* -1 when closed */
    int width, height;        /* the mode, px */
    double refresh;           /* Hz */
    uint32_t connector_id, crtc_id;
    char connector[32];       /* "HDMI-A-1" */
    struct eigcal_drmdisplay_buffer buf[2];
    int front;                /* the buffer on screen */
    int mode_set;             /* 1 once our mode is set: close restores */
    int lost_master;          /* 1: an ioctl said we are no longer master */
    uint32_t flips;           /* flips completed */
    /* The CRTC as it was before open (restored by close). */
    uint32_t saved_fb, saved_x, saved_y;
    int saved_mode_valid;
    unsigned char saved_mode[68]; /* struct drm_mode_modeinfo */
};

/* Open path, take master and set the mode. connector: NULL for the first connected one, a
 * connector id or name. err says what is wrong and what to do (no such device, not a DRM
 * device, another program is master, no connected connector, the connector named does not
 * exist (with the list), no mode, no CRTC). */
int eigcal_drmdisplay_open(struct eigcal_drmdisplay *d, const char *path, const char *connector,
                           char *err, size_t errlen);

/* Draw pic (grey; centred and cropped like host/capture/fbdisplay.h) into the back buffer,
 * flip to it and wait (up to 1 s) for the flip to complete. */
int eigcal_drmdisplay_show(struct eigcal_drmdisplay *d, const struct eigcal_img8 *pic);

/* Restore the previous CRTC, drop master, free the buffers and close. Safe on a closed d. */
void eigcal_drmdisplay_close(struct eigcal_drmdisplay *d);

/* The kernel's name of connector type t ("HDMI-A", "DP", "eDP", ...; "Unknown" beyond). */
const char *eigcal_drmdisplay_type_name(uint32_t t);

#endif
