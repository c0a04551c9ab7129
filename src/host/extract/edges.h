/*
 * host/extract/edges.h: subpixel edges of a normalised stripe image, linked into chains, and the
 * small image operations the screen mask needs (host only).
 *
 * The stripe frames eigcal-extract reads are binary patterns: once normalised by the white
 * and black references, N = (I - B) / (W - B) is 0 on black stripes and 1 on white ones,
 * and the blurred image of a stripe edge crosses N = 0.5 on the edge itself (the blur is
 * symmetric, so the half level of a straight edge does not move, whatever the blur). The
 * detector therefore traces the iso-contour N = level (0.5) of the slightly smoothed
 * image by marching squares: each contour point is the linear interpolation of the level
 * between two neighbouring pixels, and the cells of the grid link the points into chains
 * without any junction to resolve (two iso-contours never cross). A point counts only where
 * both pixels lie in the mask and the gradient is strong enough; chains stop where the mask
 * ends, closed contours are dropped, chains are split where they turn sharply, and what is
 * left is resampled at an even spacing.
 *
 *   struct eigcal_edge_options o;
 *   eigcal_edge_options_default(&o);
 *   struct eigcal_chains ch;
 *   eigcal_chains_init(&ch);
 *   if (eigcal_edges_find(norm, w, h, mask, &o, &ch, NULL) == 0)
 *       for (int k = 0; k < ch.nchains; k++)
 *           ... points ch.xy[2*i], ch.xy[2*i+1] for i in [ch.start[k], ch.start[k+1]) ...
 *   eigcal_chains_free(&ch);
 *
 * Images are row-major float arrays with stride = width, pixel (x, y) at [y * width + x],
 * with the project's convention (the centre of the top-left pixel is (0, 0)). Masks are
 * unsigned char arrays of the same layout, nonzero = inside.
 *
 * Functions returning int give 0 (or a count where stated) on success and a negative errno
 * value on failure (-EINVAL for bad arguments, -ENOMEM).
 */
#ifndef EIGCAL_HOST_EDGES_H
#define EIGCAL_HOST_EDGES_H

#include <stddef.h>

struct eigcal_edge_options {
    double sigma;        /* Gaussian smoothing before the contour, px (1.0; 0 = none) */
    double level;        /* the iso level of the normalised image (0.5) */
    double min_gradient; /* least |grad N| of the smoothed image at a point, 1/px (0.04) */
    double min_length;   /* chains (and pieces) with a shorter arc length are dropped, px (20) */
    double spacing;      /* resampling step along a chain, px (3) */
    double max_turn_deg; /* split where the direction turns more than this ... (30) */
    double turn_span;    /* ... between chords of this length on either side, px (9) */
};

/* The defaults above. */
void eigcal_edge_options_default(struct eigcal_edge_options *o);

/* What one call of eigcal_edges_find saw (all counts add up over calls if not reset). */
struct eigcal_edge_stats {
    long points;        /* contour points found inside the mask */
    long weak;          /* level crossings refused for a weak gradient */
    int chains;         /* open chains linked, before filtering */
    int closed;         /* closed contours dropped (no straight line images as a loop) */
    int short_dropped;  /* chains or pieces dropped as shorter than min_length */
    int corner_splits;  /* splits at a sharp turn */
    int kept;           /* chains appended to the output */
    long samples;       /* resampled points appended to the output */
};

/* An owning list of chains: chain k has the points xy[2*i], xy[2*i+1] for i in
 * [start[k], start[k+1]). */
struct eigcal_chains {
    int nchains, npoints;
    double *xy;    /* 2 * npoints */
    int *start;    /* nchains + 1 entries (NULL while empty) */
    size_t cap_points, cap_chains;
};

/* An empty list (allocates nothing). */
void eigcal_chains_init(struct eigcal_chains *c);
/* Release and leave empty. NULL is fine. */
void eigcal_chains_free(struct eigcal_chains *c);
/* Append a chain of n points. 0 or -ENOMEM. */
int eigcal_chains_append(struct eigcal_chains *c, int n, const double *xy);

/* Trace the chains of the normalised image img (w x h) inside mask (NULL = everywhere but
 * a one-pixel frame) and APPEND them to out. st (may be NULL) is ADDED to. img is not
 * modified. Returns 0, -EINVAL (bad sizes or options) or -ENOMEM. */
int eigcal_edges_find(const float *img, int w, int h, const unsigned char *mask,
                      const struct eigcal_edge_options *o, struct eigcal_chains *out,
                      struct eigcal_edge_stats *st);

/* Smooth img (w x h) in place with a Gaussian of standard deviation sigma px (radius
 * ceil(3 sigma), borders replicated). sigma <= 0 leaves it alone. 0 or -ENOMEM. */
int eigcal_edges_gauss(float *img, int w, int h, double sigma);

/* Box maximum and minimum over the (2r+1) x (2r+1) square around each pixel (the part inside
 * the image), by the van Herk / Gil-Werman algorithm (three comparisons per pixel, whatever
 * r). Either output may be NULL; outputs must not alias in. 0, -EINVAL or -ENOMEM. */
int eigcal_edges_maxmin(const float *in, int w, int h, int r, float *out_max, float *out_min);

/* Erode mask in place by the (2r+1) x (2r+1) square: a pixel stays inside when every
 * pixel within r of it (in x and y) is inside; outside the image counts as outside. */
int eigcal_edges_erode(unsigned char *mask, int w, int h, int r);

/* Dilate mask in place by the (2r+1) x (2r+1) square (the complement eroded; next to the
 * image border the mask grows towards it). */
int eigcal_edges_dilate(unsigned char *mask, int w, int h, int r);

/* Whether the n bytes of mask m are all zero (read eight at a time). */
int eigcal_edges_mask_empty(const unsigned char *m, size_t n);

/* Keep only the 4-connected components of mask whose area is at least frac times the area
 * of the largest one (frac 1 keeps the largest only). Returns the pixels kept, or a
 * negative errno value. */
long eigcal_edges_keep_large(unsigned char *mask, int w, int h, double frac);

#endif
