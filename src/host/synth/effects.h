/*
 * host/synth/effects.h: what real cameras and real screens do to the frames, for the virtual
 * camera of host/synth/render.h (docs/effects.md). Every effect is off by default.
 *
 *   struct eigcal_effects fx;
 *   struct eigcal_render_options o;
 *   char err[256];
 *   eigcal_effects_default(&fx);
 *   if (eigcal_effects_parse(&fx, "jpeg=60", err, sizeof err) != 0) ...   (--effect NAME[=S])
 *   eigcal_render_options_default(&o);
 *   o.effects = &fx;                       (NULL: none)
 *   eigcal_renderer_frame(r, &scr, pattern, angle, period, &o, &img);
 *
 * Effects, in the order the renderer applies them (names for eigcal_effects_parse):
 *   curved[=MM]     the screen is a cylinder of radius MM (default 1500) about an axis along
 *                   its t (ey) direction, concave towards the camera, for a screen
 *                   screen_mm (600) wide: its s lines (along ex) are arcs in space.
 *   grid[=FILL]     the screen's own pixels: grid_pixels (1920) across its width, square,
 *                   each lit over a square aperture of area fraction FILL (default 0.7),
 *                   dark between; each pixel shows the level eigcal_pattern_render gives a
 *                   pixel there (host/synth/pattern.h: whole pixels, a 45 degree edge a
 *                   staircase, antialiased across the edge), turned into light by the
 *                   display gamma. subpixels: with colour, each pixel is three vertical
 *                   R, G, B stripes (implies grid).
 *   display=G       the screen's gamma G (default 2.2): level l lights (l / 255)^G of the
 *                   white (implies grid; eigcal_pattern_render encodes its antialiasing
 *                   for EIGCAL_PATTERN_GAMMA).
 *   viewangle[=S]   LCD viewing angle: at angle phi from the screen normal the light is
 *                   (1 - 0.5 S (1 - cos phi)) L + 0.04 S (1 - cos phi) white (brightness
 *                   falls and black rises; S = 1 a TN panel, default 1).
 *   chroma[=PX]     lateral chromatic aberration: red imaged PX (default 1) farther out and
 *                   blue PX farther in at the image-circle rim, in proportion to the radius.
 *   fieldblur[=PX]  extra blur growing with the squared radius: PX (default 1) more sigma
 *                   at the image-circle rim.
 *   bayer           an RGGB Bayer mosaic, demosaiced bilinearly, then converted to grey.
 *   exposure[=REL]  automatic exposure: each frame's gain differs by up to +-REL (default
 *                   0.05) from the nominal one.
 *   flicker[=AMP]   PWM backlight or refresh seen through a rolling shutter: each frame's
 *                   light times 1 + AMP sin(2 pi (y / flicker_rows + phase)), the phase
 *                   random per frame (AMP default 0.1, flicker_rows 120).
 *   response[=S]    a camera response that is not a pure gamma: the gamma curve blended by S
 *                   (default 1) with a filmic S curve (3 e^2 - 2 e^3 of the gamma value e).
 *   jpeg[=Q]        JPEG (MJPEG) compression at quality Q (default 60), 8x8 blocks.
 *   all             every effect above at its default but curved (the calibration must
 *                   absorb none of them; a curved screen it must detect instead).
 * Colour: chroma, bayer and subpixels render three linear planes, converted to grey at the
 * end (0.299 R + 0.587 G + 0.114 B), or one of them kept (channel). The truth is the green
 * plane's lens: chroma magnifies red and shrinks blue about it.
 *
 * Status: 0, or -EINVAL with a message in err (err may be NULL).
 */
#ifndef EIGCAL_HOST_EFFECTS_H
#define EIGCAL_HOST_EFFECTS_H

#include <stddef.h>
#include "eigcal/model.h"

struct eigcal_screen;

/* A stripe frame of host/synth/render.h: cos and sin of its angle, its phase and 2 / period
 * (screen units). */
struct eigcal_stripes {
    double ca, sa, phase, inv_half;
};

/* 1 when screen point (s, t) lies in a white stripe of st, 0 in a black one; *dist its
 * distance across the stripes to the nearest edge (screen units). The stripe index by a
 * cast (floor() is a library call at -O2), so |s| + |t| + |phase| must keep it in range. */
static inline int eigcal_stripes_at(const struct eigcal_stripes *st, double s, double t,
                                    double *dist)
{
    double m = ((-st->sa * s + st->ca * t) - st->phase) * st->inv_half, f;
    long long li = (long long)m;
    li -= (double)li > m;
    f = m - (double)li;
    *dist = (f < 0.5 ? f : 1.0 - f) / st->inv_half;
    return li % 2 == 0;
}

struct eigcal_effects {
    double curve_mm;     /* cylinder radius, mm; 0 = flat (default) */
    double screen_mm;    /* screen width, mm, for curve_mm (default 600) */
    int grid;            /* 1: screen pixels (default 0) */
    double grid_pixels;  /* screen pixels across the width (default 1920) */
    double grid_fill;    /* lit area fraction of a screen pixel, (0, 1] (default 0.7) */
    double display_gamma; /* the screen's gamma, with grid (default 2.2) */
    int subpixels;       /* 1: R, G, B subpixel stripes (default 0) */
    double viewangle;    /* 0 = off; 1 = a TN panel */
    double chroma_px;    /* lateral CA at the rim, px; 0 = off */
    double fieldblur_px; /* extra sigma at the rim, px; 0 = off */
    int bayer;           /* 1: Bayer mosaic + bilinear demosaic */
    double exposure;     /* relative gain change between frames; 0 = off */
    double flicker;      /* banding amplitude; 0 = off */
    double flicker_rows; /* band period, rows (default 120) */
    double response;     /* 0..1 blend with an S curve; 0 = pure gamma */
    int jpeg_quality;    /* 1..100; 0 = off */
    int channel;         /* what a colour render's frame holds: -1 = the grey of the planes
                            (default), 0, 1, 2 = the red, green or blue plane alone, as an
                            extractor reading one channel of a colour camera's frame sees it
                            (the camera's stages after it, JPEG included, act on that plane) */
};

/* Every effect off, the secondary parameters at the defaults above. */
void eigcal_effects_default(struct eigcal_effects *e);

/* Turn on one effect from "NAME" or "NAME=STRENGTH" (names above). */
int eigcal_effects_parse(struct eigcal_effects *e, const char *arg, char *err, size_t errlen);

/* 1 when any effect is on. */
int eigcal_effects_any(const struct eigcal_effects *e);

/* 1 when the renderer must shade three colour planes (chroma, bayer or subpixels). */
int eigcal_effects_colour(const struct eigcal_effects *e);

/* The usage text of --effect (for a tool's --help): lines of at most 80 columns. */
const char *eigcal_effects_help(void);

/* The screen's radius in its own units (its width is scr->width), 0 when flat. */
double eigcal_effects_radius(const struct eigcal_effects *e, const struct eigcal_screen *scr);

/* The camera-frame point of screen coordinates (s, t): on the plane (e NULL or flat) or on
 * the cylinder (s is arc length along it). */
void eigcal_effects_screen_point(const struct eigcal_effects *e, const struct eigcal_screen *scr,
                                 double s, double t, double X[3]);

/* Where ray d (from the camera centre, any length) first meets the screen surface in front
 * (k > 0): its screen coordinates (s, t) and the cosine of the angle between the ray and
 * the surface normal (for the viewing angle). 1 on a hit, 0 on none. */
int eigcal_effects_hit(const struct eigcal_effects *e, const struct eigcal_screen *scr,
                       const double d[3], double *s, double *t, double *cos_view);

/* With the pixel grid: move (s, t) to the centre of its screen pixel (the pattern is drawn
 * there) and return the aperture of the sample in ap[3] (R, G, B weights, mean 1 over a
 * pixel: 0 in the gaps), box-filtered over the sample's footprint foot (s and t extent,
 * screen units; 0 = a point sample) so that a grid finer than the samples averages out as
 * a camera pixel averages it instead of aliasing. Without the grid (s, t) stay, ap = 1. */
void eigcal_effects_pixel(const struct eigcal_effects *e, const struct eigcal_screen *scr,
                          double *s, double *t, const double foot[2], double ap[3]);

/* The screen pixel pitch in screen units with the pixel grid, else 0. */
double eigcal_effects_pitch(const struct eigcal_effects *e, const struct eigcal_screen *scr);

/* With the pixel grid: the light (EIGCAL_RENDER_BLACK..EIGCAL_RENDER_WHITE) of a stripe
 * frame's screen pixel whose centre lies d pixels from the nearest edge (positive on the
 * white side), as eigcal_pattern_render's level for it is lit at the display gamma. */
double eigcal_effects_stripe_light(const struct eigcal_effects *e, double d);

/* With the pixel grid, a sample at (s, t) of stripe frame st with footprint foot (as for
 * eigcal_effects_pixel): ap[3] as eigcal_effects_pixel gives it, and lv[3] the mean light
 * (before the viewing angle) that each colour's apertures in the footprint emit, every
 * screen pixel lit at eigcal_effects_stripe_light of its centre's distance to the nearest
 * edge: the footprint integrates the antialiased staircase as a camera pixel does instead
 * of point-sampling it. A point sample (foot 0) sees its own pixel. */
void eigcal_effects_stripe_sample(const struct eigcal_effects *e, const struct eigcal_screen *scr,
                                  const struct eigcal_stripes *st, double s, double t,
                                  const double foot[2], double ap[3], double lv[3]);

/* The light leaving a lit screen sample of pattern level L, seen at cos_view. */
double eigcal_effects_view(const struct eigcal_effects *e, double level, double cos_view);

/* The linear-light stages on a rendered frame (after the optical blur): field-dependent
 * blur, lateral CA, Bayer mosaic and demosaic, and the conversion of the colour planes
 * (NULL when grey) to grey into out. u0, v0, r_max: the image centre and the image-circle
 * radius. 0, -ENOMEM. */
int eigcal_effects_linear(const struct eigcal_effects *e, float *out, float *rgb[3], int width,
                          int height, double u0, double v0, double r_max);

/* The gain of frame `frame` (seed) at row y: exposure and flicker. */
double eigcal_effects_gain(const struct eigcal_effects *e, unsigned long seed, int frame, int y);

/* The camera's encoding of linear light v in 0..1 at gamma (pure gamma when response is 0). */
double eigcal_effects_encode(const struct eigcal_effects *e, double v, double gamma);

/* JPEG compression and decompression of the quantised grey frame in place (levels of 255
 * or 65535 by bits; a 16-bit frame goes through 8 bits). 0, -ENOMEM, -EIO. */
int eigcal_effects_jpeg(const struct eigcal_effects *e, float *img, int width, int height,
                        int bits);

/* Signed distances (positive towards the white side) of image points xy[2n] to the true
 * image, through lens, of the nearest stripe edge (angle, period, phase) of screen scr
 * (curved when e says so): each point is cast back onto the screen, the nearest edge found
 * there, and the distance taken to the tangent of its projection at the foot of the point.
 * Added to sum, sum2 and *count; points that miss the active screen add to *outside. */
void eigcal_effects_edge_offsets(const struct eigcal_model *lens, const struct eigcal_screen *scr,
                                 const struct eigcal_effects *e, double angle_deg, double period,
                                 double phase, const double *xy, int n, double *sum,
                                 double *sum2, long *count, long *outside);

#endif
