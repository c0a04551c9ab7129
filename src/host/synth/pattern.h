/*
 * host/synth/pattern.h: the images eigcal-capture shows on the screen (white, black, stripes)
 * and the checks that a camera frame really shows the pattern it should.
 *
 *   struct eigcal_img8 scr;                       (grey, screen size)
 *   eigcal_img8_alloc(&scr, 800, 480, 1);
 *   eigcal_pattern_render(&scr, EIGCAL_PATTERN_STRIPES, 45.0, 40.0);
 *
 *   struct eigcal_pattern_refs refs;              (per camera position)
 *   eigcal_pattern_refs_init(&refs);
 *   ... white frame W and black frame B captured ...
 *   eigcal_pattern_refs_set(&refs, &W, &B);
 *   if (eigcal_pattern_check(&refs, &frame, EIGCAL_PATTERN_STRIPES, prev_stripes) == 0) ...
 *   eigcal_pattern_refs_free(&refs);
 *
 * Stripes: "angle" (degrees) is the direction the stripes run on the screen, measured in
 * screen pixel coordinates (x right, y down) from the x axis toward the y axis, so angle 0
 * gives horizontal stripes (the brightness changes along y) and 90 vertical ones. One
 * period is one white and one black stripe of equal width; the edges are antialiased by a
 * one-pixel box filter so oblique stripes do not alias on the screen
 * (eigcal_pattern_edge_level). The stripe with phase 0 starts white at the screen centre.
 *
 * Pattern kinds are the session's EIGCAL_PATTERN_WHITE / _BLACK / _STRIPES (host/io/session.h).
 * Functions returning int give 0 on success and a negative errno value on failure.
 */
#ifndef EIGCAL_HOST_PATTERN_H
#define EIGCAL_HOST_PATTERN_H

#include <stddef.h>
#include "host/io/png_io.h"

/* Levels (0..255) below which a pixel's white-minus-black difference does not count as
 * screen: the screen mask is where W - B exceeds this. */
#define EIGCAL_PATTERN_MASK_LEVEL 24
/* A mask must cover at least this fraction of the frame to count as "screen in view". */
#define EIGCAL_PATTERN_MIN_SCREEN 0.005

/* The display gamma the stripes' antialiasing is encoded for: a screen turns level l into
 * light (l / 255)^2.2 (sRGB-like), so a pixel a fraction v of which the white stripe covers
 * gets level 255 v^(1 / 2.2) and emits v of the white's light. */
#define EIGCAL_PATTERN_GAMMA 2.2

/* The level (0..255) of a screen pixel whose centre lies d pixels from the nearest stripe
 * edge (positive on the white side): the coverage v = 0.5 + d of a one-pixel box filter
 * across the edge, clamped to 0..1, encoded for the display gamma gamma (1: level 255 v,
 * linear in the level; EIGCAL_PATTERN_GAMMA: linear in light). */
int eigcal_pattern_edge_level(double d, double gamma);

/* Fill img (channels must be 1) with the pattern: 255 for white, 0 for black, stripes of
 * the given angle (degrees) and period (screen pixels, >= 2). -EINVAL for bad arguments. */
int eigcal_pattern_render(struct eigcal_img8 *img, int kind, double angle_deg, double period);

/* The screen references of one camera position: the dark frame, the white frame and the
 * mask derived from them. Owned buffers. */
struct eigcal_pattern_refs {
    int width, height;
    unsigned char *dark;  /* the black (or blank) frame, NULL until set */
    unsigned char *white; /* the white frame, NULL until set */
    unsigned char *mask;  /* 1 where white - dark > EIGCAL_PATTERN_MASK_LEVEL */
    size_t nmask;         /* pixels in the mask */
};

void eigcal_pattern_refs_init(struct eigcal_pattern_refs *r);
void eigcal_pattern_refs_free(struct eigcal_pattern_refs *r);

/* Store the dark reference (a frame of the black screen before white was shown). */
int eigcal_pattern_refs_set_dark(struct eigcal_pattern_refs *r, const struct eigcal_img8 *dark);
/* Store the white reference and derive the mask (dark must be set, same size). */
int eigcal_pattern_refs_set_white(struct eigcal_pattern_refs *r, const struct eigcal_img8 *white);

/* Does frame look like pattern `kind`?
 * - WHITE (needs dark): at least EIGCAL_PATTERN_MIN_SCREEN of the frame is brighter than
 *   the dark reference by the mask level.
 * - BLACK (needs white): at most 3% of the mask is brighter than half way between the
 *   references.
 * - STRIPES (needs both): inside the mask, between 15% and 85% of the pixels are in the
 *   upper third of the white-black range and as many again in the lower third (a
 *   two-level picture, not white, black or a grey in between); and if prev (the previous
 *   stripe frame of another angle) is not NULL, at least 10% of the mask differs from it
 *   by half the range (it is not the old pattern still on screen).
 * Returns 0 when it does, -EAGAIN when it does not (yet), -EINVAL for missing references
 * or mismatched sizes. */
int eigcal_pattern_check(const struct eigcal_pattern_refs *r, const struct eigcal_img8 *frame,
                         int kind, const struct eigcal_img8 *prev);

/* The mean absolute difference (grey levels) between two frames of the same size, over the
 * mask of r if it has one (else the whole frame). A negative value for mismatched sizes. */
double eigcal_pattern_frame_diff(const struct eigcal_pattern_refs *r, const struct eigcal_img8 *a,
                                 const struct eigcal_img8 *b);

/* The fraction of the frame brighter than the dark reference by the mask level (0 when no
 * dark reference): how much of the picture the white screen lights up. */
double eigcal_pattern_lit_fraction(const struct eigcal_pattern_refs *r,
                                   const struct eigcal_img8 *frame);

#endif
