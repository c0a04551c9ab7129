/*
 * host/extract/extract.h: from a session folder of stripe frames to a lines file (host only).
 *
 *   struct eigcal_extract_options o;
 *   struct eigcal_extract_report rep;
 *   struct eigcal_lineset ls;
 *   char err[4200];
 *   eigcal_extract_options_default(&o);
 *   o.debug_dir = "debug";                       (or NULL)
 *   if (eigcal_extract_session("capture1", &o, &ls, &rep, err, sizeof err) != 0) {
 *       fprintf(stderr, "eigcal-extract: error: %s\n", err);
 *       return 1;
 *   }
 *   if (rep.warning[0]) fprintf(stderr, "eigcal-extract: warning: %s\n", rep.warning);
 *   eigcal_lineset_write("lines.txt", &ls, err, sizeof err);
 *   eigcal_lineset_free(&ls);
 *   eigcal_extract_report_free(&rep);
 *
 * What it does, per camera position:
 * 1. References. The white and black frames W and B (averaged when there are several);
 *    without them, estimates from the stripe frames themselves: the per-pixel maximum and
 *    minimum over the position's (lightly smoothed) stripe frames, spread by a box maximum
 *    / minimum of ref_radius px so that a pixel black (or white) in every frame still gets
 *    a value.
 * 2. Linear light. Cameras encode light with a gamma (value = light^(1/gamma)); the half
 *    level of an edge lies half way in LIGHT, not in encoded value (at gamma 2.2 the
 *    difference is half the blur width). Unless given, gamma is estimated from the stripes
 *    (eigcal_extract_estimate_gamma: the one at which black and white stripes are equally
 *    wide), by eigcal_extract_session once, at the first position that allows it, and used
 *    for every position. Frames are then linearised (a table over the 16-bit range) and
 *    normalised: N = (I - B) / (W - B) in linear light.
 * 3. Screen mask: W - B above mask_threshold times its 99th percentile (without references:
 *    the per-pixel range over the stripe frames, closed over ref_radius px, so that the
 *    static background never counts; from a single stripe frame, its local range over
 *    ref_radius px above at least half the percentile, where textured background can still
 *    pass, with a warning), its large connected components only, eroded by
 *    mask_margin px (the smoothing, the camera blur and the screen border: the bezel and the
 *    background never give a point).
 * 4. Edges (host/extract/edges.h): the N = 0.5 contour of each stripe frame inside the mask, linked,
 *    split, filtered and resampled. Each stripe frame gives one parallel group; two frames
 *    of one position whose angles differ by 90 degrees (mod 180) an orthogonal pair.
 * Groups are declared in order of position, then of the frames in session.txt, with ID k
 * for the k-th stripe frame in that order and the attributes "position=P angle=A". A frame
 * that gives fewer than 2 lines declares no group (a family needs two lines for its
 * direction); its single line, if any, goes in with group -1, and the report counts it.
 *
 * Functions returning int give 0 on success and a negative errno on failure
 * (host/util/errors.h): -EINVAL for bad frames or arguments and for a session that gives too
 * few lines, -ENOMEM, or the code of the session or PNG reader (-ENOENT for a missing
 * session.txt or frame), with a message in err (err may be NULL) naming the file and what
 * to do.
 */
#ifndef EIGCAL_HOST_EXTRACT_H
#define EIGCAL_HOST_EXTRACT_H

#include <stddef.h>
#include "host/extract/edges.h"
#include "host/io/lines_io.h"
#include "host/io/png_io.h"

struct eigcal_extract_options {
    const char *debug_dir;    /* write edge and mask images here (created if missing); NULL */
    struct eigcal_edge_options edge; /* contour, chain and resampling options */
    double gamma;             /* the camera's encoding gamma; 0 = estimate it (default) */
    double mask_threshold;    /* fraction of the 99th percentile of W - B (0.25) */
    int mask_margin;          /* erosion of the mask, px; -1 = automatic (default):
                                 ceil(3 sigma) + 4, plus ref_radius / 2 without references */
    int ref_radius;           /* spread of the references estimated from stripes, px;
                                 0 = automatic (min(width, height) / 40, at least 4) */
    int jobs;                 /* threads eigcal_extract_session spreads the positions over;
                                 0 = eigcal_extract_default_jobs() (default). The output is
                                 the same for every count. */
    int channel;              /* what a colour PNG gives (host/io/png_io.h): 1 = its green
                                 samples (default), EIGCAL_PNG_LUMA = its luminance; 0, 2 =
                                 red, blue. Green because lateral chromatic aberration images
                                 red and blue at other radii (their mean in the luminance is
                                 a lens for white light, not one colour's), and a Bayer
                                 sensor has twice as many green sites as red or blue. A grey
                                 PNG gives its grey whatever the channel. */
};

/* The thread count jobs = 0 means: the environment variable EIGCAL_JOBS when it holds a
 * whole number 1..1024, else the online cores. (EIGCAL_JOBS=1 where threads cannot be
 * created: Debian 12's qemu-user hangs or crashes in any guest pthread_create, so
 * make test-cross-linux runs the board tools with it.) */
long eigcal_extract_default_jobs(void);

/* The defaults above. */
void eigcal_extract_options_default(struct eigcal_extract_options *o);

/* What one position gave. */
struct eigcal_extract_position {
    int position;
    int stripe_frames;
    int has_refs;             /* 1 when white and black frames were given */
    double gamma;             /* the gamma used (estimated or given) */
    long mask_pixels;         /* pixels in the eroded mask */
    int lines;                /* lines kept */
    long points;              /* points in them */
    struct eigcal_edge_stats edges;
};

struct eigcal_extract_report {
    int frames_read;
    int stripe_frames;
    int positions;
    int groups, ortho_pairs, lines;
    int frames_without_group;                 /* stripe frames with fewer than 2 lines */
    int frames_left_out;                      /* stripe frames eigcal_extract_frame_check
                                                 refused (each named in warning) */
    long points;
    struct eigcal_edge_stats edges;           /* totals over all frames */
    double gamma;                             /* given, or estimated (0: neither) */
    int gamma_position;                       /* where it was estimated (-1: given, none) */
    struct eigcal_extract_position *per_position; /* positions entries, owned */
    char warning[4096];                       /* "" or warnings, "; "-separated; with
                                                 frames left out, the advice on flicker
                                                 (eigcal_extract_bands_verdict) first */
};

/* Release per_position and zero the report. NULL is fine. */
void eigcal_extract_report_free(struct eigcal_extract_report *r);

/* Extract the lines of session folder dir into out (initialised here with the session's
 * image size; free with eigcal_lineset_free, also after a failure). rep (may be NULL) is
 * filled (free with eigcal_extract_report_free). Errors: the session reader's, a missing,
 * corrupt or truncated frame (named), a frame whose size differs from the session's image
 * size, debug images that cannot be written, no lines at all (check exposure and focus).
 * A session of one position succeeds with a warning in rep (weak calibration). */
int eigcal_extract_session(const char *dir, const struct eigcal_extract_options *o,
                           struct eigcal_lineset *out, struct eigcal_extract_report *rep,
                           char *err, size_t errlen);

/* What to tell the user when left_out of stripe_frames frames were left out for brightness
 * bands (eigcal_extract_frame_check): a sentence in msg (naming the cause and what to do:
 * lock the exposure, the power-line filter), "" when none were. Returns 1 when more than
 * half were left out (refuse the session: what is left is too weak and too biased to
 * calibrate), else 0. */
int eigcal_extract_bands_verdict(int left_out, int stripe_frames, char *msg, size_t msglen);

/* ---- One position from frames in memory (the steps above; for tests and benchmarks) ---- */

/* The references of one position: linear-light white and black, the eroded mask. About
 * 256 KB with the table: allocate it on the heap. */
struct eigcal_extract_refs {
    int width, height;
    double gamma;             /* the gamma used */
    int gamma_estimated;      /* 1 when it was estimated here (0: given, or the fallback 1) */
    float *white, *black;     /* linear light, width * height */
    unsigned char *mask;      /* eroded mask, nonzero inside */
    long mask_pixels;
    double white_top;         /* the white reference's median over the mask, encoded, as a
                                 fraction of full scale (0 with an empty mask) */
    float *scratch;           /* work memory kept for eigcal_extract_refs_rebuild */
    size_t cap;               /* pixels white, black and mask (and scratch / 5) can hold */
    double lut_gamma;         /* the gamma lut holds (0: none yet); a rebuild at the same
                                 gamma keeps it */
    float lut[65536];         /* encoded value (16-bit index) -> linear light */
};

/* Build the references of a position from white and black (both NULL to estimate them from
 * the stripes) and its nstripes stripe frames (all of one size; needed for the gamma
 * estimate and when there are no references). refs is overwritten. 0, or -EINVAL
 * or -ENOMEM with err. */
int eigcal_extract_refs_build(struct eigcal_extract_refs *refs, const struct eigcal_grayf *white,
                              const struct eigcal_grayf *black,
                              const struct eigcal_grayf *const *stripes, int nstripes,
                              const struct eigcal_extract_options *o, char *err, size_t errlen);

/* The same on a refs that eigcal_extract_refs_build (or this) filled before: its memory is
 * reused (a session's positions share one image size; fresh pages cost more than the pass
 * that fills them). Free it with eigcal_extract_refs_free, also after a failure. */
int eigcal_extract_refs_rebuild(struct eigcal_extract_refs *refs, const struct eigcal_grayf *white,
                                const struct eigcal_grayf *black,
                                const struct eigcal_grayf *const *stripes, int nstripes,
                                const struct eigcal_extract_options *o, char *err, size_t errlen);

/* Release the buffers of refs. NULL is fine. */
void eigcal_extract_refs_free(struct eigcal_extract_refs *refs);

/* The chains of one stripe frame, APPENDED to out; st (may be NULL) is added to. norm (may be
 * NULL) receives the normalised image (width * height floats) for debugging. 0, or -EINVAL
 * or -ENOMEM with err. */
int eigcal_extract_frame(const struct eigcal_extract_refs *refs, const struct eigcal_grayf *stripe,
                         const struct eigcal_extract_options *o, struct eigcal_chains *out,
                         struct eigcal_edge_stats *st, float *norm, char *err, size_t errlen);

/* A white reference whose median (eigcal_extract_refs.white_top) is at least this fraction
 * of full scale (253 of 255) is at the top of the camera's range: clipped, or on the
 * shoulder of a tone curve, where the white stripes keep their level whatever the light.
 * Flicker bands cannot be measured there (eigcal_extract_frame_check leaves such frames out
 * when they have bands). eigcal-synth's response curve (strength 1) puts its white at 254,
 * where 10% flicker moves the white stripes by about one code value and the edges by up to
 * 0.2 px (calibration 0.06-0.24 px over seeds 1-3, the flat screen named curved); the same
 * session with its white at 218 gives 0.010-0.038. Without effects the white is at 245,
 * under 10% flicker 247, with 5% more exposure 250. */
#define EIGCAL_EXTRACT_WHITE_CEILING (252.5 / 255.0)

/* The advice for at_top of positions positions (the first of them first) whose white
 * reference is at the top of the camera's range (the largest median top_max, a fraction of
 * full scale), as a sentence in msg: what it means and what to do. */
void eigcal_extract_ceiling_advice(int at_top, int positions, int first, double top_max,
                                   char *msg, size_t msglen);

/* Whether stripe frame can be used with refs: 0 when it can, 1 when it is spoiled (its
 * light differs from the references' row by row so much that some rows keep less than 40%
 * of the contrast: a flickering backlight or the refresh seen through a rolling shutter),
 * with the reason in why; -EINVAL, -ENOMEM. Smaller differences (flicker bands, an exposure
 * that changed between the frames) eigcal_extract_frame undoes: it renormalises each row of
 * N to the white and black stripe levels of that row (trimmed means of its plateau pixels,
 * fitted across the rows by a local quadratic) when they differ from 1 and 0 by more than
 * 0.02, and then leaves out the edges of rows farther than 4 rows from rows with white, or
 * with black, plateau pixels of their own (their levels are carried too far to hold). A
 * frame with such differences whose white reference is at the top of the camera's range
 * (EIGCAL_EXTRACT_WHITE_CEILING) is spoiled too: its bands cannot be measured. */
int eigcal_extract_frame_check(const struct eigcal_extract_refs *refs,
                               const struct eigcal_grayf *stripe, char *why, size_t whylen);

/* eigcal_extract_frame_check, then (when it passes) eigcal_extract_frame, on one
 * normalisation: 1 with the reason in why when the frame is spoiled (out untouched), 0 with
 * the chains appended, or -EINVAL / -ENOMEM with err. What eigcal_extract_session does per
 * stripe frame. */
int eigcal_extract_frame_checked(const struct eigcal_extract_refs *refs,
                                 const struct eigcal_grayf *stripe,
                                 const struct eigcal_extract_options *o, struct eigcal_chains *out,
                                 struct eigcal_edge_stats *st, char *why, size_t whylen, char *err,
                                 size_t errlen);

/* The encoding gamma of the camera, from the stripes themselves: stripes of a screen pattern
 * are as wide black as white, and the half level of light is the only one at which they
 * look so in every blur (any other level, or the half level of a wrongly linearised frame,
 * sits on one side of every edge and makes one colour wider). white and black are the
 * encoded references, mask the usable pixels (required), sigma the smoothing the edges are
 * traced with. Uses the first two stripe frames; searched over 0.4..4. Returns the
 * estimate, or 0 when there are too few stripe triples to tell (fewer than 100). */
double eigcal_extract_estimate_gamma(const struct eigcal_grayf *white, const struct eigcal_grayf *black,
                                     const unsigned char *mask,
                                     const struct eigcal_grayf *const *stripes, int nstripes,
                                     double sigma);

#endif
