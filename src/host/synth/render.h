/*
 * host/synth/render.h: a virtual fisheye camera filming a flat screen (tests, the demo, fake
 * cameras).
 *
 *   struct eigcal_model lens;            (any valid model, e.g. stereographic, > 180 deg)
 *   struct eigcal_screen scr[10];
 *   struct eigcal_render_options o;
 *   struct eigcal_grayf img;
 *   char err[512];
 *   eigcal_render_positions(&lens, 10, 60.0, scr);
 *   eigcal_render_options_default(&o);
 *   o.seed = 7;
 *   if (eigcal_render_frame(&lens, 640, 480, &scr[0], EIGCAL_PATTERN_STRIPES, 45.0, 0.1,
 *                           &o, &img) == 0)
 *       eigcal_png_write_gray8("p000_a045.png", &img, err, sizeof err);
 *   eigcal_grayf_free(&img);
 *
 * To render many frames of one lens, make a renderer once (the incident rays of every
 * supersample are computed once and reused; that is most of the work):
 *
 *   struct eigcal_renderer *r;
 *   eigcal_renderer_create(&lens, 640, 480, &o, &r);
 *   eigcal_renderer_frame(r, &scr[i], pattern, angle, period, &o, &img);  (repeatedly)
 *   eigcal_renderer_free(r);
 *
 * Geometry. The camera frame: X right, Y down, Z along the optical axis (the model's). The
 * screen is a plane rectangle: a point of it is  P(s, t) = center + s ex + t ey  with ex, ey
 * orthonormal; the active (lit) area is |s| <= width/2, |t| <= height/2, surrounded by a
 * dark bezel band of the given width; units are arbitrary (only ratios matter). The screen
 * is seen from whichever side faces the camera. Each supersample's ray (eigcal_model_ray)
 * is followed FORWARD (P = k ray, k > 0) to the screen plane, so a screen at the side or
 * behind the camera (theta > 90 degrees) is seen by a lens wider than 180 degrees. Rays
 * that miss the screen see the background. Samples beyond the lens's valid radius
 * (eigcal_model_limits), or beyond o->max_theta_deg when that is set, are black: the image
 * circle. o->max_theta_deg is fixed when the renderer is created.
 *
 * Patterns (the session.h enum): EIGCAL_PATTERN_WHITE, EIGCAL_PATTERN_BLACK, and
 * EIGCAL_PATTERN_STRIPES at angle A: with  d = cos A ex + sin A ey  (the stripe direction)
 * and  w = -sin A s + cos A t  (the coordinate across the stripes), the screen is white
 * where floor((w - phase) / (period / 2)) is even and black where odd. The stripe edges are
 * the straight lines w = phase + k period / 2 (k any integer): hard edges, antialiased only
 * by supersampling (with the effects' pixel grid, the screen's pixels show the antialiased
 * levels of eigcal_pattern_render instead: host/synth/effects.h).
 *
 * Radiometry (linear light, 0..1): white EIGCAL_RENDER_WHITE, screen black
 * EIGCAL_RENDER_BLACK, bezel EIGCAL_RENDER_BEZEL, plain background o->background; with
 * o->clutter, a background of random rectangles and gradients (fixed by o->seed) on a cube
 * around the camera, full of edges of its own. Pipeline per frame: shade each of the
 * supersample x supersample samples of a pixel (a regular grid, sample (i, j) of pixel
 * (x, y) at x - 0.5 + (i + 0.5) / S), average them (the pixel area), Gaussian blur of
 * blur_sigma px (separable, clamped at the border), vignetting
 * (1 - vignetting (r / r_max)^2 with r_max the image-circle radius), the camera's encoding
 * gamma (value = light^(1 / gamma), the output of a camera made for a display of this
 * gamma; 1 keeps it linear), additive Gaussian noise of noise_sigma / 255 (a PRNG of this
 * module seeded by o->seed and o->frame: equal options give identical frames), clamp to
 * 0..1 and quantise to 2^bits - 1 levels. out holds the quantised values as floats in
 * 0..1 (write it with eigcal_png_write_gray8 or _gray16 for bits 8 or 16 without further
 * rounding).
 *
 * Status (host/util/errors.h): 0, -EINVAL (bad size, option, screen or pattern), -ENOMEM,
 * -EDOM (the lens gives no valid image, or a point beyond its branch).
 */
#ifndef EIGCAL_HOST_RENDER_H
#define EIGCAL_HOST_RENDER_H

#include "eigcal/model.h"
#include "host/io/png_io.h"
#include "host/io/session.h"
#include "host/synth/effects.h"

/* Linear light levels of the screen. */
#define EIGCAL_RENDER_WHITE 0.92
#define EIGCAL_RENDER_BLACK 0.03
#define EIGCAL_RENDER_BEZEL 0.01

struct eigcal_screen {
    double center[3];      /* camera frame */
    double ex[3], ey[3];   /* unit, orthogonal in-plane axes (s and t directions) */
    double width, height;  /* active area, same units as center */
    double bezel;          /* width of the dark border around the active area (>= 0) */
};

struct eigcal_render_options {
    int supersample;     /* samples per pixel along each axis, 1..32; default 4 */
    double blur_sigma;   /* Gaussian blur, px; 0 = none; default 0.8 */
    double noise_sigma;  /* Gaussian noise, grey levels of 255; 0 = none; default 2 */
    double gamma;        /* encoding gamma (> 0); default 2.2 */
    double vignetting;   /* 0..1 light falloff at the image-circle rim; default 0.3 */
    int clutter;         /* 1: cluttered background with edges; 0: plain; default 1 */
    unsigned long seed;  /* noise and clutter seed; default 1 */
    int bits;            /* output quantisation, 8 or 16; default 8 */
    double phase;        /* stripe phase, screen units (see above); default 0 */
    double background;   /* linear light of the plain background; default 0.18 */
    int frame;           /* mixed into the noise seed only: frames of one scene (same seed,
                            same clutter) get independent noise; default 0 */
    double max_theta_deg; /* field stop: incidence angles beyond it are black (a circular
                             fisheye's image circle); 0 = the lens's own limit; default 0 */
    const struct eigcal_effects *effects; /* real camera and screen effects
                                             (host/synth/effects.h); NULL = none (default) */
};

/* The defaults listed above. */
void eigcal_render_options_default(struct eigcal_render_options *o);

/* Opaque: the rays of every supersample of one lens and image size, plus cached clutter. */
struct eigcal_renderer;

/* Precompute the rays of lens for a width x height image at o->supersample. *out receives
 * the renderer (NULL on failure). Memory: about 13 S^2 bytes per pixel, 17 S^2 once a
 * cluttered frame was rendered (84 MB for 640x480 at S = 4). Frames skip, exactly, the
 * 8x8 pixel blocks whose cone of rays cannot meet the screen. */
int eigcal_renderer_create(const struct eigcal_model *lens, int width, int height,
                           const struct eigcal_render_options *o, struct eigcal_renderer **out);

/* Render one frame into out (allocated here; overwritten, not freed first; empty on
 * failure). o->supersample is ignored (the renderer's is used). pattern is an
 * EIGCAL_PATTERN_* other than OTHER; angle_deg and period (screen units, > 0) matter only
 * for stripes. */
int eigcal_renderer_frame(struct eigcal_renderer *r, const struct eigcal_screen *scr,
                          int pattern, double angle_deg, double period,
                          const struct eigcal_render_options *o, struct eigcal_grayf *out);

/* Separable Gaussian blur of sigma px of a width x height image in place, borders clamped.
 * 0 or -ENOMEM. */
int eigcal_render_blur(float *img, int width, int height, double sigma);

/* Release a renderer; NULL is fine. */
void eigcal_renderer_free(struct eigcal_renderer *r);

/* eigcal_renderer_create + eigcal_renderer_frame + eigcal_renderer_free. */
int eigcal_render_frame(const struct eigcal_model *lens, int width, int height,
                        const struct eigcal_screen *scr, int pattern, double angle_deg,
                        double period, const struct eigcal_render_options *o,
                        struct eigcal_grayf *out);

/* n screen placements spread over the lens's sphere of directions: screen centres at
 * distance 1 along directions on a golden-angle spiral over theta from 0 to
 * theta_max - 5 degrees (equal solid angle per position; theta_max from
 * eigcal_model_limits, capped at 180 degrees), each screen facing the camera, 16:10, of
 * width 2 tan(fov_deg / 2) (so it subtends fov_deg horizontally), with a bezel of 3% of its
 * width and an in-plane roll that varies with the position. Position 0 is on the axis.
 * Returns n (>= 1), or -EINVAL (n < 1, fov_deg outside (0, 150)) / -EDOM. */
int eigcal_render_positions(const struct eigcal_model *lens, int n, double fov_deg,
                            struct eigcal_screen *out);

/* The same with the spiral ending at theta_cap_deg - 5 degrees instead (when that is
 * below the lens's own limit): use eigcal_render_visible_theta so that no screen is placed
 * where the image does not reach. */
int eigcal_render_positions_upto(const struct eigcal_model *lens, int n, double fov_deg,
                                 double theta_cap_deg, struct eigcal_screen *out);

/* The largest incidence angle (degrees) seen anywhere in a width x height image: at the
 * farthest image corner, or the image-circle rim when that lies inside the frame. */
int eigcal_render_visible_theta(const struct eigcal_model *lens, int width, int height,
                                double *theta_deg);

/* The camera-frame point P(s, t) of the screen. */
void eigcal_render_screen_point(const struct eigcal_screen *scr, double s, double t,
                                double X[3]);

/* The exact image point (eigcal_model_project) of screen point P(s, t). -EDOM
 * when it lies beyond the lens's branch. */
int eigcal_render_project_screen_point(const struct eigcal_model *lens,
                                       const struct eigcal_screen *scr, double s, double t,
                                       double *x, double *y);

/* The screen coordinates (s, t) of the point at signed distance u along stripe edge k
 * (the line w = phase + k period / 2 above, u measured along d from the foot of the
 * perpendicular from the screen centre). */
void eigcal_render_stripe_edge_st(double angle_deg, double period, double phase, int k,
                                  double u, double *s, double *t);

/* Where the image of stripe edge k crosses image row y: the x of the crossing nearest
 * x_hint, over the part of the edge inside the active area. Found by scanning the edge
 * (2000 steps) and bisection on eigcal_model_project (to ~1e-12 px). -EDOM if the
 * edge's image does not cross that row. This is the exact answer a subpixel edge detector
 * should find on a frame rendered with the same screen, angle, period and o->phase. */
int eigcal_render_stripe_edge_at_row(const struct eigcal_model *lens,
                                     const struct eigcal_screen *scr, double angle_deg,
                                     double period, double phase, int k, double y,
                                     double x_hint, double *x);

/* The same for image column x (for edges closer to horizontal): the y of the crossing
 * nearest y_hint. */
int eigcal_render_stripe_edge_at_col(const struct eigcal_model *lens,
                                     const struct eigcal_screen *scr, double angle_deg,
                                     double period, double phase, int k, double x,
                                     double y_hint, double *y);

#endif
