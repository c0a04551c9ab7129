/*
 * host/capture/fbdisplay.h: show grey pictures full-screen on a Linux framebuffer (fbdev).
 *
 *   struct eigcal_fbdisplay fb;
 *   char err[512];
 *   if (eigcal_fbdisplay_open(&fb, "/dev/fb0", err, sizeof err) != 0) ...
 *   struct eigcal_img8 pic;  eigcal_img8_alloc(&pic, fb.xres, fb.yres, 1);
 *   eigcal_pattern_render(&pic, EIGCAL_PATTERN_WHITE, 0.0, 0.0);
 *   eigcal_fbdisplay_show(&fb, &pic);
 *   eigcal_fbdisplay_close(&fb);
 *
 * The visible area is xres x yres at (xoffset, yoffset) of the virtual screen; rows are
 * line_length bytes apart (never assumed to be xres * bytes per pixel). 16, 24 and 32 bits
 * per pixel in true colour are supported, with the red/green/blue bit fields the driver
 * reports (RGB565, BGR888, XRGB8888, ...), and 8-bit grey framebuffers. After drawing, show
 * asks the driver to pan to the visible area (FBIOPAN_DISPLAY; a driver without panning
 * refuses and that is fine) so double-buffered drivers flip to the new picture. The cursor
 * and console are not touched: run from a terminal that does not draw on the framebuffer
 * (or switch the console to graphics mode) while capturing.
 *
 * Functions returning int give 0 or -errno.
 */
#ifndef EIGCAL_HOST_FBDISPLAY_H
#define EIGCAL_HOST_FBDISPLAY_H

#include <stddef.h>
#include <stdint.h>
#include "host/io/png_io.h"

struct eigcal_fbdisplay {
    int fd;                  /* -1 when closed */
    unsigned char *mem;      /* the mapping of smem_len bytes */
    size_t memlen;
    int xres, yres;          /* visible size, px */
    int xres_virtual, yres_virtual;
    int xoffset, yoffset;    /* visible area in the virtual screen */
    int bpp;                 /* bits per pixel: 8, 16, 24, 32 */
    int grayscale;           /* the driver's grayscale flag */
    size_t line_length;      /* bytes per row */
    int red_off, red_len, green_off, green_len, blue_off, blue_len; /* bit fields */
};

/* Open and map the framebuffer. err says what is wrong (no such device, not a
 * framebuffer, unsupported depth or a non-true-colour visual). */
int eigcal_fbdisplay_open(struct eigcal_fbdisplay *fb, const char *path, char *err,
                          size_t errlen);

/* The pixel value for grey level v (0..255) in fb's format. */
uint32_t eigcal_fbdisplay_pack(const struct eigcal_fbdisplay *fb, unsigned v);

/* Draw pic (grey, xres x yres; a smaller or larger picture is centred and cropped, the
 * rest black) on the visible area and pan to it. */
int eigcal_fbdisplay_show(struct eigcal_fbdisplay *fb, const struct eigcal_img8 *pic);

/* Only the drawing of show, into fb->mem (no ioctl; fb->fd is not used): pic must be grey
 * and fb->mem set. host/capture/drmdisplay.c draws its dumb buffers with it. */
void eigcal_fbdisplay_draw(const struct eigcal_fbdisplay *fb, const struct eigcal_img8 *pic);

/* Unmap and close (the picture stays on screen). Safe on a closed fb. */
void eigcal_fbdisplay_close(struct eigcal_fbdisplay *fb);

#endif
