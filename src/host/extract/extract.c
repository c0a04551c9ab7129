/*
 * host/extract.c: session folder -> lines (references, gamma, mask, edges, groups).
 *
 * Why linear light matters: the blur of the lens and the pixel area act on light, and the
 * camera encodes afterwards. The blurred step B + (W - B) Phi(d / s) is point-symmetric
 * about the edge (d = 0) in light; after an encoding v = L^(1/gamma) the half level of the
 * ENCODED range lies at Phi = 0.31 for gamma 2.2 and the screen's contrast, half a blur
 * width (0.4-0.6 px here) into the dark side. So the frames are linearised before the
 * normalisation, with a gamma taken from the frames themselves when not given.
 *
 * How gamma is found: the screen's stripes are as wide black as white. Traced at the half
 * level of a wrongly linearised frame every edge moves towards the same side (the dark one
 * when gamma is too low), so one colour looks wider than the other by twice that shift,
 * whatever the blur; at the right gamma they balance. The imbalance is measured along rows
 * and columns over runs of three stripes (the middle one against the mean of its two
 * neighbours, which cancels the change of scale across the image to first order) and its
 * root found by regula falsi. Two things tried first and dropped: the symmetry of the edge
 * profiles by interpolation (biased by the interpolation itself on sharp frames) and the
 * skewness of the edge spread (biased by noise, which is larger on the bright side in
 * light, through the estimated centre).
 */
#include "host/extract/extract.h"
#include "host/util/atomic.h"

#include <errno.h>
#include <limits.h>
#include <math.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <pthread.h>
#include <unistd.h>
#include <cairo/cairo.h>

#include "host/io/session.h"

#define GAMMA_MAX_FRAMES 2 /* stripe frames used for the gamma estimate */

void eigcal_extract_options_default(struct eigcal_extract_options *o)
{
    memset(o, 0, sizeof *o);
    o->debug_dir = NULL;
    eigcal_edge_options_default(&o->edge);
    o->gamma = 0.0;
    o->mask_threshold = 0.25;
    o->mask_margin = -1;
    o->ref_radius = 0;
    o->channel = 1;
}

void eigcal_extract_report_free(struct eigcal_extract_report *r)
{
    if (r == NULL)
        return;
    free(r->per_position);
    memset(r, 0, sizeof *r);
}

void eigcal_extract_refs_free(struct eigcal_extract_refs *refs)
{
    if (refs == NULL)
        return;
    free(refs->white);
    free(refs->black);
    free(refs->mask);
    free(refs->scratch);
    refs->white = refs->black = refs->scratch = NULL;
    refs->mask = NULL;
    refs->cap = 0;
}

static int idx16(float v)
{
    double d = (double)v * 65535.0 + 0.5;
    if (!(d > 0.0))
        return 0;
    if (d >= 65535.0)
        return 65535;
    return (int)d;
}

/* out[i] = lut[idx16(in[i])] for i in [0, n), the indices in blocks of 8 (vectorised). */
static void linearise(const float *lut, const float *in, float *out, size_t n)
{
    size_t i = 0;
    for (; i + 8 <= n; i += 8) {
        int k[8];
        for (int j = 0; j < 8; j++) {
            double d = (double)in[i + j] * 65535.0 + 0.5;
            d = d > 0.0 ? d : 0.0; /* (NaN too) */
            d = d < 65535.0 ? d : 65535.0;
            k[j] = (int)d;
        }
        for (int j = 0; j < 8; j++)
            out[i + j] = lut[k[j]];
    }
    for (; i < n; i++)
        out[i] = lut[idx16(in[i])];
}

/* The bounding box of the mask grown by pad px (clipped to the image); empty when the mask
 * is. Everything per frame is done inside it: the screen is often a tenth of the view. */
struct bbox {
    int x0, y0, w, h;
};

static struct bbox mask_bbox(const unsigned char *mask, int w, int h, int pad)
{
    int x0 = w, y0 = h, x1 = -1, y1 = -1;
    for (int y = 0; y < h; y++) {
        const unsigned char *row = mask + (size_t)y * (size_t)w;
        if (eigcal_edges_mask_empty(row, (size_t)w))
            continue; /* (most rows of a mask are) */
        int a = 0, b = w - 1;
        while (!row[a])
            a++;
        while (!row[b])
            b--;
        x0 = a < x0 ? a : x0;
        x1 = b > x1 ? b : x1;
        if (y < y0)
            y0 = y;
        y1 = y;
    }
    struct bbox b = {0, 0, 0, 0};
    if (x1 < 0)
        return b;
    b.x0 = x0 - pad > 0 ? x0 - pad : 0;
    b.y0 = y0 - pad > 0 ? y0 - pad : 0;
    b.w = (x1 + pad < w - 1 ? x1 + pad : w - 1) - b.x0 + 1;
    b.h = (y1 + pad < h - 1 ? y1 + pad : h - 1) - b.y0 + 1;
    return b;
}

/* ---- gamma from the balance of stripe widths --------------------------------------- */

static void fill_lut(float *lut, double g)
{
    for (int i = 0; i < 65536; i++)
        lut[i] = (float)pow((double)i / 65535.0, g);
}

struct width_sum {
    double sum; /* sum of (black - white) width differences, px along the scan */
    long n;
};

/* Scan the lines of N (rows, or columns when transpose) for runs of four consecutive half
 * level crossings inside the mask; each run holds a stripe between two of the other colour:
 * add (black - white) = +-(middle - mean of the outer two), which cancels the first-order
 * change of the image scale across the stripes. */
static void scan_widths(const float *N, const unsigned char *mask, int w, int h, int transpose,
                        struct width_sum *ws)
{
    int nl = transpose ? w : h, len = transpose ? h : w;
    size_t step = transpose ? (size_t)w : 1, across = transpose ? 1 : (size_t)w;
    for (int l = 1; l + 1 < nl; l++) {
        size_t base = transpose ? (size_t)l : (size_t)l * (size_t)w;
        double c[4];
        int rising[4], nc = 0;
        for (int k = 1; k + 2 < len; k++) {
            size_t i = base + (size_t)k * step;
            if (!mask[i] || !mask[i + step]) {
                nc = 0;
                continue;
            }
            float v0 = N[i], v1 = N[i + step];
            if ((v0 >= 0.5f) == (v1 >= 0.5f))
                continue;
            double ga = (double)v1 - (double)v0;
            double gb = 0.5 * ((double)N[i + across] - (double)N[i - across]);
            if (fabs(ga) < 0.05 || fabs(ga) < 1.2 * fabs(gb)) {
                nc = 0; /* an edge this scan crosses too obliquely, or a weak one */
                continue;
            }
            double pos = (double)k + (0.5 - (double)v0) / ga;
            int r = ga > 0.0;
            if (nc > 0 && (r == rising[nc - 1] || pos - c[nc - 1] < 1.5)) {
                nc = 0; /* noise: two crossings of one polarity, or a sliver */
                continue;
            }
            if (nc == 4) {
                memmove(c, c + 1, 3 * sizeof *c);
                memmove(rising, rising + 1, 3 * sizeof *rising);
                nc = 3;
            }
            c[nc] = pos;
            rising[nc] = r;
            nc++;
            if (nc == 4) {
                double i0 = c[1] - c[0], i1 = c[2] - c[1], i2 = c[3] - c[2];
                /* the middle interval is white when it starts with a rising crossing */
                double d = i1 - 0.5 * (i0 + i2);
                ws->sum += rising[1] ? -d : d;
                ws->n++;
            }
        }
    }
}

/* Where row_levels finds the references' black to contrast of a row (see there). */
struct beta_src {
    const struct eigcal_extract_refs *refs;
    struct bbox bb;             /* the box the rows are numbered in */
    const unsigned char *cmask; /* the mask over it */
};

static float kth_smallest(float *a, int n, int k);

/* The references' black / (white - black) in linear light at row y of bs's box: the median
 * over the row's mask pixels (work: bb.w floats), 0 for a row without them. Asked only for
 * the rare rows without white, so computed on demand. */
static double row_beta(const struct beta_src *bs, int y, float *work)
{
    const struct eigcal_extract_refs *refs = bs->refs;
    size_t r0 = (size_t)(y + bs->bb.y0) * (size_t)refs->width + (size_t)bs->bb.x0;
    int n = 0;
    for (int x = 0; x < bs->bb.w; x++) {
        size_t i = r0 + (size_t)x;
        float c = refs->white[i] - refs->black[i];
        if (bs->cmask[(size_t)y * (size_t)bs->bb.w + (size_t)x] && c > 1e-4f)
            work[n++] = refs->black[i] / c;
    }
    return n > 0 ? (double)kth_smallest(work, n, n / 2) : 0.0;
}

static int row_levels(const float *N, const unsigned char *m, int w, int h, float *wl, float *bl,
                      double *dev, double *cmin, int *cmin_row, double *cmax, int *cmax_row,
                      unsigned char *own, const struct beta_src *bs);
static void renormalise_rows(float *N, int w, int h, const float *wl, const float *bl);

/* Row levels closer than this to 1 and 0 are left alone: clean frames stay untouched (their
 * levels' noise: no frame of the effects table's clean session reaches 0.015), yet a small
 * change of the light is undone (a frame lit 3% more, its half level 1.5% of the contrast
 * off, had its edges 0.05 px off when the bound was 0.04). */
#define ROW_DEV_MIN 0.02

/* The mean (black - white) width imbalance of the frames linearised with gamma g, inside the
 * box of cn pixels and bw columns (cmask: the mask cropped to it, one per frame, cn each; N:
 * cn floats of work; lv: 2 bh floats of work). The
 * frames come as 16-bit indices over the box (ix: white, black, then nf stripe frames, cn
 * each), computed once for the whole search. */
static double width_imbalance(const unsigned short *ix, int nf, int bw, int bh,
                              const unsigned char *cmask, double sigma, double g, float *lut,
                              float *N, float *lv, long *count)
{
    struct width_sum ws = {0.0, 0};
    size_t cn = (size_t)bw * (size_t)bh;
    /* lut[65536 ...] lists the indices in use (count first): 256 of them for 8-bit frames. */
    const float *used = lut + 65536;
    int nused = (int)used[0];
    for (int k = 1; k <= nused; k++) {
        int i = (int)used[k];
        lut[i] = (float)pow((double)i / 65535.0, g);
    }
    for (int f = 0; f < nf; f++) {
        const unsigned short *iw = ix, *ib = ix + cn, *ie = ix + (size_t)(2 + f) * cn;
        for (size_t i = 0; i < cn; i++) {
            float wl = lut[iw[i]], bl = lut[ib[i]], c = wl - bl;
            float v = c > 1e-4f ? (lut[ie[i]] - bl) / c : 0.5f;
            N[i] = v < -0.5f ? -0.5f : (v > 1.5f ? 1.5f : v);
        }
        /* A frame lit otherwise than its references (flicker bands, an exposure that
         * moved) has its half level elsewhere than 0.5 in N: the frame's stripes of one
         * colour would look wider whatever the gamma (estimates of 1.85 to 2.63 for a true
         * 2.2 under 10% flicker). Renormalised by rows as for the edges, the bands go. */
        double dev, cmin, cmax;
        int cmin_row, cmax_row;
        const unsigned char *fm = cmask + (size_t)f * cn;
        if (row_levels(N, fm, bw, bh, lv, lv + bh, &dev, &cmin, &cmin_row, &cmax, &cmax_row,
                       NULL, NULL) > 0 &&
            dev > ROW_DEV_MIN)
            renormalise_rows(N, bw, bh, lv, lv + bh);
        if (eigcal_edges_gauss(N, bw, bh, sigma) != 0)
            break;
        scan_widths(N, fm, bw, bh, 0, &ws);
        scan_widths(N, fm, bw, bh, 1, &ws);
    }
    *count = ws.n;
    return ws.n ? ws.sum / (double)ws.n : 0.0;
}

/* The masks of the nf frames of the gamma search (cmask: nf masks of cn = bw bh, then the
 * screen's) from the 16-bit indices ix (white, black, then the frames): the screen's, and
 * with clipped_out without the pixels within 3 sigma + 1 of a clipped pixel of the white or
 * of the frame (a bright flicker band, an exposure that rose, over a white near the top of
 * the range): a white stripe's top cut off (or a white reference's) moves the half level,
 * and the balance would answer with another gamma (2.46 for 2.2 on the axis under 10%
 * flicker). clip: cn bytes of work. 0 or -ENOMEM. */
static int gamma_masks(unsigned char *cmask, const unsigned short *ix, int nf, int bw, int bh,
                       int clipped_out, double sigma, unsigned char *clip)
{
    size_t cn = (size_t)bw * (size_t)bh;
    const unsigned char *screen = cmask + (size_t)nf * cn;
    for (int f = 0; f < nf; f++) {
        const unsigned short *ie = ix + (size_t)(2 + f) * cn;
        unsigned char *fm = cmask + (size_t)f * cn;
        if (!clipped_out) {
            memcpy(fm, screen, cn);
            continue;
        }
        for (size_t i = 0; i < cn; i++)
            clip[i] = (unsigned char)(ix[i] == 65535 || ie[i] == 65535);
        if (eigcal_edges_dilate(clip, bw, bh, (int)ceil(3.0 * sigma) + 1) != 0)
            return -ENOMEM;
        for (size_t i = 0; i < cn; i++)
            fm[i] = (unsigned char)(screen[i] && !clip[i]);
    }
    return 0;
}

/* The gamma at which the frames' width imbalance changes sign, 0 when too few runs of
 * stripes tell (the arguments as for width_imbalance). */
static double gamma_search(const unsigned short *ix, int nf, int bw, int bh,
                           const unsigned char *cmask, double sigma, float *lut, float *N,
                           float *lv)
{
    /* The imbalance grows with gamma (too low a gamma leaves the half level on the dark side
     * of every edge: white stripes look wider). Regula falsi (Illinois) on 0.4..4. */
    double a = 1.0, b = 3.0;
    long cnt = 0;
    double fa = width_imbalance(ix, nf, bw, bh, cmask, sigma, a, lut, N, lv, &cnt);
    if (cnt < 100)
        return 0.0;
    double fb = width_imbalance(ix, nf, bw, bh, cmask, sigma, b, lut, N, lv, &cnt);
    if (cnt < 100)
        return 0.0;
    if ((fa < 0.0) == (fb < 0.0)) {
        /* Outside the usual range: widen the bracket on the side the imbalance points to. */
        if (fa < 0.0) {
            a = b;
            fa = fb;
            b = 4.0;
            fb = width_imbalance(ix, nf, bw, bh, cmask, sigma, b, lut, N, lv, &cnt);
        } else {
            b = a;
            fb = fa;
            a = 0.4;
            fa = width_imbalance(ix, nf, bw, bh, cmask, sigma, a, lut, N, lv, &cnt);
        }
        if (cnt < 100 || (fa < 0.0) == (fb < 0.0))
            return 0.0;
    }
    int side = 0;
    double prev = 0.0;
    for (int it = 0; it < 30 && b - a > 0.004; it++) {
        double m = (a * fb - b * fa) / (fb - fa);
        if (!(m > a && m < b))
            m = 0.5 * (a + b);
        double fm = width_imbalance(ix, nf, bw, bh, cmask, sigma, m, lut, N, lv, &cnt);
        if ((fm < 0.0) == (fa < 0.0)) {
            a = m;
            fa = fm;
            if (side == -1)
                fb *= 0.5;
            side = -1;
        } else {
            b = m;
            fb = fm;
            if (side == 1)
                fa *= 0.5;
            side = 1;
        }
        if (fabs(fm) < 1e-4 || (it > 0 && fabs(m - prev) < 0.002)) {
            a = b = m;
            break;
        }
        prev = m;
    }
    return 0.5 * (a + b);
}

double eigcal_extract_estimate_gamma(const struct eigcal_grayf *white, const struct eigcal_grayf *black,
                                     const unsigned char *mask,
                                     const struct eigcal_grayf *const *stripes, int nstripes,
                                     double sigma)
{
    if (white == NULL || black == NULL || mask == NULL || stripes == NULL || nstripes < 1 ||
        white->width != black->width || white->height != black->height || white->width < 16 ||
        white->height < 16)
        return 0.0;
    int w = white->width, h = white->height;
    for (int f = 0; f < nstripes; f++)
        if (stripes[f] == NULL || stripes[f]->width != w || stripes[f]->height != h)
            return 0.0;
    struct bbox bb = mask_bbox(mask, w, h, (int)ceil(3.0 * sigma) + 2);
    if (bb.w < 8 || bb.h < 8)
        return 0.0;
    size_t cn = (size_t)bb.w * (size_t)bb.h;
    int nf = nstripes < GAMMA_MAX_FRAMES ? nstripes : GAMMA_MAX_FRAMES;
    float *lut = malloc(2 * 65536 * sizeof *lut + sizeof *lut);
    float *N = malloc(cn * sizeof *N);
    unsigned char *cmask = malloc((size_t)(nf + 1) * cn);
    unsigned short *ix = malloc((size_t)(2 + nf) * cn * sizeof *ix);
    float *lv = malloc(2 * (size_t)bb.h * sizeof *lv); /* row levels: white, then black */
    double g = 0.0;
    if (lut == NULL || N == NULL || cmask == NULL || ix == NULL || lv == NULL)
        goto done;
    {
        /* The encoded values that occur (references and the frames used), so that each
         * trial gamma needs only their powers. */
        unsigned char *seen = calloc(65536, 1);
        if (seen == NULL)
            goto done;
        for (int f = 0; f < 2 + nf; f++) {
            const float *src = f == 0 ? white->data : f == 1 ? black->data : stripes[f - 2]->data;
            unsigned short *dst = ix + (size_t)f * cn;
            for (int y = 0; y < bb.h; y++) {
                const float *row = src + (size_t)(y + bb.y0) * (size_t)w + (size_t)bb.x0;
                for (int x = 0; x < bb.w; x++) {
                    int k = idx16(row[x]);
                    seen[k] = 1;
                    *dst++ = (unsigned short)k;
                }
            }
        }
        int nu = 0;
        for (int i = 0; i < 65536; i++)
            if (seen[i])
                lut[65536 + 1 + nu++] = (float)i;
        lut[65536] = (float)nu;
        free(seen);
    }
    for (int y = 0; y < bb.h; y++)
        memcpy(cmask + (size_t)nf * cn + (size_t)y * (size_t)bb.w,
               mask + (size_t)(y + bb.y0) * (size_t)w + (size_t)bb.x0, (size_t)bb.w);
    /* Clipped pixels left out, and when too few stripes are left so, kept. */
    for (int clipped_out = 1; clipped_out >= 0 && !(g > 0.0); clipped_out--) {
        /* (N as the work bytes: cn floats) */
        if (gamma_masks(cmask, ix, nf, bb.w, bb.h, clipped_out, sigma,
                        (unsigned char *)(void *)N) != 0)
            goto done;
        g = gamma_search(ix, nf, bb.w, bb.h, cmask, sigma, lut, N, lv);
    }
done:
    free(lut);
    free(N);
    free(cmask);
    free(ix);
    free(lv);
    return g;
}

/* ---- references and mask --------------------------------------------------------------- */

/* The q-quantile (0..1) of the positive values of a - b (b NULL: of a; n of them), by a
 * histogram over 0..1. */
static double positive_quantile(const float *a, const float *b, size_t n, double q)
{
    enum { NB = 4096 };
    static const int nb = NB;
    long hist[NB];
    long total = 0;
    memset(hist, 0, sizeof hist);
    for (size_t i = 0; i < n; i++) {
        float c = b != NULL ? a[i] - b[i] : a[i];
        if (!(c > 0.0f))
            continue;
        int k = (int)((double)c * (double)nb);
        if (k >= nb)
            k = nb - 1;
        hist[k]++;
        total++;
    }
    if (total == 0)
        return 0.0;
    long target = (long)(q * (double)total), acc = 0;
    for (int k = 0; k < nb; k++) {
        acc += hist[k];
        if (acc > target)
            return ((double)k + 0.5) / (double)nb;
    }
    return 1.0;
}

int eigcal_extract_refs_build(struct eigcal_extract_refs *refs, const struct eigcal_grayf *white,
                              const struct eigcal_grayf *black,
                              const struct eigcal_grayf *const *stripes, int nstripes,
                              const struct eigcal_extract_options *o, char *err, size_t errlen)
{
    memset(refs, 0, offsetof(struct eigcal_extract_refs, lut));
    return eigcal_extract_refs_rebuild(refs, white, black, stripes, nstripes, o, err, errlen);
}

/* White, black, mask and (with scratch) five frames of work for n pixels in refs, kept from
 * an earlier build when large enough. 0 or -ENOMEM. */
static int refs_reserve(struct eigcal_extract_refs *refs, size_t n, int scratch)
{
    if (refs->cap < n) {
        eigcal_extract_refs_free(refs);
        refs->white = malloc(n * sizeof *refs->white);
        refs->black = malloc(n * sizeof *refs->black);
        refs->mask = malloc(n);
        if (refs->white == NULL || refs->black == NULL || refs->mask == NULL)
            return -ENOMEM;
        refs->cap = n;
    }
    if (scratch && refs->scratch == NULL) {
        refs->scratch = malloc(5 * refs->cap * sizeof *refs->scratch);
        if (refs->scratch == NULL)
            return -ENOMEM;
    }
    return 0;
}

/* refs->white_top: the median of the encoded white we[n] over the mask (refs->mask_pixels
 * of them). 0, or -ENOMEM. */
static int white_median(struct eigcal_extract_refs *refs, const float *we,
                        const unsigned char *mask, size_t n)
{
    refs->white_top = 0.0;
    if (refs->mask_pixels <= 0 || refs->mask_pixels > INT_MAX)
        return 0;
    float *v = malloc((size_t)refs->mask_pixels * sizeof *v);
    if (v == NULL)
        return -ENOMEM;
    int k = 0;
    for (size_t i = 0; i < n; i++)
        if (mask[i])
            v[k++] = we[i];
    refs->white_top = (double)kth_smallest(v, k, k / 2);
    free(v);
    return 0;
}

int eigcal_extract_refs_rebuild(struct eigcal_extract_refs *refs, const struct eigcal_grayf *white,
                                const struct eigcal_grayf *black,
                                const struct eigcal_grayf *const *stripes, int nstripes,
                                const struct eigcal_extract_options *o, char *err, size_t errlen)
{
    refs->width = refs->height = 0;
    refs->gamma = 0.0;
    refs->gamma_estimated = 0;
    refs->mask_pixels = 0;
    refs->white_top = 0.0;
    if (o == NULL || nstripes < 0 || (nstripes > 0 && stripes == NULL) ||
        ((white == NULL) != (black == NULL)) || (white == NULL && nstripes < 1)) {
        eigcal_set_err(err, errlen, "extract: bad arguments (no references and no stripes)");
        return -EINVAL;
    }
    const struct eigcal_grayf *first = white != NULL ? white : stripes[0];
    int w = first->width, h = first->height;
    if (w < 16 || h < 16 || first->data == NULL) {
        eigcal_set_err(err, errlen, "extract: a frame of %dx%d is too small (16x16 at least)", w,
                       h);
        return -EINVAL;
    }
    if (black != NULL && (black->width != w || black->height != h)) {
        eigcal_set_err(err, errlen,
                       "the black frame (%dx%d) and the white one (%dx%d) differ in size",
                       black->width, black->height, w, h);
        return -EINVAL;
    }
    for (int f = 0; f < nstripes; f++)
        if (stripes[f] == NULL || stripes[f]->width != w || stripes[f]->height != h) {
            eigcal_set_err(err, errlen,
                           "stripe frame %d of the position differs in size from the first frame",
                           f);
            return -EINVAL;
        }
    size_t n = (size_t)w * (size_t)h;
    int has_refs = white != NULL;
    int rr = o->ref_radius > 0 ? o->ref_radius : ((w < h ? w : h) / 40 > 4 ? (w < h ? w : h) / 40 : 4);
    float *we, *be;
    if (refs_reserve(refs, n, !has_refs) != 0)
        goto nomem;
    unsigned char *mask = refs->mask;
    if (has_refs) {
        we = white->data;
        be = black->data;
    } else {
        /* Estimates: per-pixel extremes over the stripes, spread over rr px. */
        float *mx = refs->scratch, *mn = mx + n, *wes = mn + n, *bes = wes + n, *c = bes + n;
        we = wes;
        be = bes;
        /* Extremes of lightly smoothed frames: the maximum of raw noisy samples would sit
         * three noise deviations above the white. */
        int rc = 0;
        for (int f = 0; f < nstripes && rc == 0; f++) {
            memcpy(c, stripes[f]->data, n * sizeof *c);
            rc = eigcal_edges_gauss(c, w, h, 1.0);
            for (size_t i = 0; i < n && rc == 0; i++) {
                mx[i] = (f == 0 || c[i] > mx[i]) ? c[i] : mx[i];
                mn[i] = (f == 0 || c[i] < mn[i]) ? c[i] : mn[i];
            }
        }
        /* The mask from what changes between the frames (the background does not, however
         * much it contrasts in itself), closed over rr px to fill the spots of one colour
         * in every frame. A single frame changes nowhere: then its local range has to do,
         * which the background's own edges can pass (the session reports it). */
        if (nstripes == 1 && rc == 0) {
            rc = eigcal_edges_maxmin(mx, w, h, rr, wes, NULL);
            if (rc == 0)
                rc = eigcal_edges_maxmin(mn, w, h, rr, NULL, bes);
            for (size_t i = 0; i < n && rc == 0; i++)
                c[i] = we[i] - be[i];
        } else {
            for (size_t i = 0; i < n; i++)
                c[i] = mx[i] - mn[i];
        }
        /* (From one frame, at least half the screen's contrast: the background's local
         * range comes close to a quarter of it.) */
        double frac = nstripes == 1 && o->mask_threshold < 0.5 ? 0.5 : o->mask_threshold;
        double thr0 = frac * positive_quantile(c, NULL, n, 0.99);
        if (thr0 < 4.0 / 255.0)
            thr0 = 4.0 / 255.0;
        for (size_t i = 0; i < n; i++)
            mask[i] = (unsigned char)((double)c[i] > thr0);
        if (rc == 0 && nstripes > 1)
            rc = eigcal_edges_dilate(mask, w, h, rr);
        if (rc == 0 && nstripes > 1)
            rc = eigcal_edges_erode(mask, w, h, rr);
        if (rc == 0 && nstripes > 1)
            rc = eigcal_edges_maxmin(mx, w, h, rr, wes, NULL);
        if (rc == 0 && nstripes > 1)
            rc = eigcal_edges_maxmin(mn, w, h, rr, NULL, bes);
        if (rc != 0)
            goto nomem;
    }
    if (has_refs) {
        double thr = o->mask_threshold * positive_quantile(we, be, n, 0.99);
        if (thr < 4.0 / 255.0)
            thr = 4.0 / 255.0;
        for (size_t i = 0; i < n; i++)
            mask[i] = (unsigned char)((double)(we[i] - be[i]) > thr);
    }
    if (eigcal_edges_keep_large(mask, w, h, 0.2) < 0)
        goto nomem;
    int margin = o->mask_margin >= 0 ? o->mask_margin
                                     : (int)ceil(3.0 * o->edge.sigma) + 4 +
                                           (has_refs ? 0 : (nstripes == 1 ? rr : rr / 2));
    if (eigcal_edges_erode(mask, w, h, margin) != 0)
        goto nomem;
    double g = o->gamma;
    if (!(g > 0.0) && nstripes > 0) {
        struct eigcal_grayf W = {w, h, we}, B = {w, h, be};
        g = eigcal_extract_estimate_gamma(&W, &B, mask, stripes, nstripes, o->edge.sigma);
        refs->gamma_estimated = g > 0.0;
    }
    if (!(g > 0.0))
        g = 1.0; /* too few edges to tell: the caller sees the gamma in the report */
    refs->gamma = g;
    if (refs->lut_gamma != g) {
        fill_lut(refs->lut, g);
        refs->lut_gamma = g;
    }
    for (size_t i = 0; i < n; i++)
        refs->mask_pixels += mask[i] != 0;
    if (white_median(refs, we, mask, n) != 0)
        goto nomem;
    linearise(refs->lut, we, refs->white, n);
    linearise(refs->lut, be, refs->black, n);
    refs->width = w;
    refs->height = h;
    return 0;
nomem:
    eigcal_extract_refs_free(refs);
    eigcal_set_err(err, errlen, "out of memory for a %dx%d frame", w, h);
    return -ENOMEM;
}

/* The normalised frame N = (I - B) / (W - B) in linear light over the bounding box bb, and
 * the mask there. */
static void normalise(const struct eigcal_extract_refs *refs, const struct eigcal_grayf *stripe,
                      struct bbox bb, float *N, unsigned char *cmask, float *norm)
{
    int w = refs->width;

    for (int y = 0; y < bb.h; y++) {
        size_t row = (size_t)(y + bb.y0) * (size_t)w + (size_t)bb.x0;
        float *nr = N + (size_t)y * (size_t)bb.w;
        memcpy(cmask + (size_t)y * (size_t)bb.w, refs->mask + row, (size_t)bb.w);
        for (int x = 0; x < bb.w; x++) {
            size_t i = row + (size_t)x;
            float c = refs->white[i] - refs->black[i];
            float v = 0.5f;
            if (c > 1e-4f)
                v = (refs->lut[idx16(stripe->data[i])] - refs->black[i]) / c;
            nr[x] = v < -0.5f ? -0.5f : (v > 1.5f ? 1.5f : v);
        }
        if (norm != NULL)
            memcpy(norm + row, nr, (size_t)bb.w * sizeof *nr);
    }
}

/* The k-th smallest of a[0..n) (a is reordered): the value a sort would put at a[k], in
 * linear time (Hoare's selection). N holds no NaN and no negative zero (its differences of
 * equal non-negative values are +0), so equal keys are equal bytes and the choice among
 * them cannot show. */
static float kth_smallest(float *a, int n, int k)
{
    int lo = 0, hi = n - 1;
    while (lo < hi) {
        float pivot = a[lo + (hi - lo) / 2];
        int i = lo, j = hi;
        while (i <= j) {
            while (a[i] < pivot)
                i++;
            while (a[j] > pivot)
                j--;
            if (i <= j) {
                float t = a[i];
                a[i++] = a[j];
                a[j--] = t;
            }
        }
        if (k <= j)
            hi = j;
        else if (k >= i)
            lo = i;
        else
            break;
    }
    return a[k];
}

#define ROW_MIN_SAMPLES 8   /* plateau pixels a row needs for its own level */
#define ROW_ENVELOPE 12     /* rows either side a black row looks for white (see below) */
#define ROW_LIT_MIN 0.1     /* a row whose brightest is below this has no white stripe */
#define ROW_BETA_MIN 0.005  /* the least black (to the contrast) by which a row in a black
                               stripe is told from one in a deep band (see row_levels) */
#define ROW_FIT 12          /* half window of the fit of the row levels, rows (see below) */
#define ROW_TRIM 0.2        /* fraction trimmed at each end of a row's plateau values */
#define ROW_CONTRAST_MIN 0.4 /* a frame with rows below this fraction of the contrast is
                                spoiled: noise would move the half level there */
#define ROW_BRIGHT_MAX 1.4   /* ... or with rows lit more than this many times the white
                                reference (N clips at 1.5) */
#define WHITE_CEILING EIGCAL_EXTRACT_WHITE_CEILING

/* The light of the white and of the black stripes row by row, as fractions of the
 * references' (1 and 0 when the frame was lit like them): the trimmed means of N over the
 * masked plateau pixels of a row, then a local quadratic fit across the rows
 * (local_quadratic) that also fills the rows without enough of them. A flickering backlight
 * seen through a rolling shutter, or an exposure that changed between the frames, makes
 * them differ from row to row or from (1, 0) in all rows. Returns the number of rows with
 * levels (0: none), the largest deviation from (1, 0) in *dev and the smallest contrast
 * wl - bl in *cmin (the row in *cmin_row). */
#define PLATEAU_GAP 3 /* a plateau pixel's neighbours this far away are on it too */

/* White (black) plateau: above 3/4 (below 1/4) of the row's white envelope e. */
static int on_plateau(float v, int black, float e)
{
    return black ? v < 0.25f * e : v > 0.75f * e;
}

/* The mean of v[n] without its lowest and highest ROW_TRIM (by value: v is reordered, two
 * selections put the kept order statistics in v[lo..hi)): robust to the odd pixel of an
 * edge or of dirt, yet not stuck on the quantisation steps a median of 8-bit frames falls on
 * (one step of 255 is 0.9% of the contrast at white in linear light, and the median of
 * every row jumped by it: an error correlated along the rows). */
static double trimmed_mean(float *v, int n)
{
    int lo = (int)(ROW_TRIM * n), hi = n - lo;
    double acc = 0.0;

    if (lo > 0) {
        (void)kth_smallest(v, n, lo);
        (void)kth_smallest(v + lo, n - lo, hi - lo);
    }
    for (int i = lo; i < hi; i++)
        acc += (double)v[i];
    return acc / (hi - lo);
}

/* The level at row y of the row levels lv[h] (NAN where a row had none) weighted by their
 * sample counts c[h]: a weighted quadratic fit over ROW_FIT rows either side (tricube
 * weights), the window widened by 4 rows at a time (up to 4 ROW_FIT) until it holds at
 * least 2 rows with levels on each side of y. A band of flicker is smooth over tens of
 * rows; rows inside a stripe parallel to them have no plateau of the other level and take
 * the fit across the gap, and the fit averages the noise of single rows down without the
 * bias of a moving mean on a curved band. NAN when no window has rows on both sides (the
 * ends of the screen: the caller copies the nearest fitted row) or the fit is singular. */
static double local_quadratic(const float *lv, const float *c, int h, int y)
{
    for (int half = ROW_FIT; half <= 4 * ROW_FIT; half += 4) {
        double S[5] = {0.0, 0.0, 0.0, 0.0, 0.0}, T[3] = {0.0, 0.0, 0.0};
        int below = 0, above = 0;
        for (int d = -half; d <= half; d++) {
            int r = y + d;
            if (r < 0 || r >= h || isnan(lv[r]))
                continue;
            double u = (double)d / (half + 1), k = 1.0 - fabs(u * u * u);
            double wgt = (double)c[r] * k * k * k, p = 1.0;
            for (int j = 0; j < 5; j++, p *= u)
                S[j] += wgt * p;
            T[0] += wgt * (double)lv[r];
            T[1] += wgt * u * (double)lv[r];
            T[2] += wgt * u * u * (double)lv[r];
            below += d <= 0;
            above += d >= 0;
        }
        if (below < 2 || above < 2)
            continue;
        /* The constant term of the 3x3 normal equations (Cramer's rule). */
        double det = S[0] * (S[2] * S[4] - S[3] * S[3]) - S[1] * (S[1] * S[4] - S[3] * S[2]) +
                     S[2] * (S[1] * S[3] - S[2] * S[2]);
        if (!(fabs(det) > 1e-9 * S[0] * S[0] * S[0]))
            return NAN;
        return (T[0] * (S[2] * S[4] - S[3] * S[3]) - S[1] * (T[1] * S[4] - S[3] * T[2]) +
                S[2] * (T[1] * S[3] - S[2] * T[2])) /
               det;
    }
    return NAN;
}

static int row_levels(const float *N, const unsigned char *m, int w, int h, float *wl, float *bl,
                      double *dev, double *cmin, int *cmin_row, double *cmax, int *cmax_row,
                      unsigned char *own, const struct beta_src *bs)
{
    /* one block: buf[w] (a row's samples), then tmp, envl, cnt and med, h each */
    float *buf = malloc(sizeof *buf * ((size_t)w + 4 * (size_t)h));
    float *tmp = buf ? buf + w : NULL, *envl = buf ? tmp + h : NULL, *cnt = buf ? envl + h : NULL;
    float *med = buf ? cnt + h : NULL;
    int rows = 0;

    *dev = 0.0;
    *cmin = 1.0;
    *cmin_row = -1;
    *cmax = 0.0;
    *cmax_row = -1;
    if (buf == NULL)
        return -ENOMEM;
    if (own != NULL)
        memset(own, 0, (size_t)h);
    /* The brightest of each row (its 95th percentile of N), then the largest over
     * ROW_ENVELOPE rows either side (a row inside a black stripe parallel to the rows has
     * white stripes that near): a row band that even so stays dark was not lit. */
    for (int y = 0; y < h; y++) {
        int n = 0;
        for (int x = 0; x < w; x++)
            if (m[(size_t)y * (size_t)w + (size_t)x])
                buf[n++] = N[(size_t)y * (size_t)w + (size_t)x];
        tmp[y] = NAN;
        if (n < 2 * ROW_MIN_SAMPLES)
            continue;
        tmp[y] = kth_smallest(buf, n, (n * 95) / 100);
        /* the median only where it is asked for: rows without white (below) */
        med[y] = (double)tmp[y] < ROW_LIT_MIN ? kth_smallest(buf, n, n / 2) : 0.0f;
        rows++;
    }
    for (int y = 0; y < h; y++) {
        double env = -1.0;
        envl[y] = 1.0f;
        if (isnan(tmp[y]))
            continue;
        /* A row without any white (inside a black stripe parallel to the rows, taller than
         * the window at high resolutions: a clean 1280x800 frame was left out as a band
         * keeping 1% of the contrast) says nothing about the light, but neither does its
         * brightness tell it from a row in a deep band (test_extract_refs_rebuild_same_as_build:
         * bands at 3% of the light). The black does: a deep band dims the screen's black
         * too, which puts N near -beta (beta = black / (white - black) of the references),
         * where a black stripe lit as the references keeps it near 0. Such a row, with a
         * black of at least ROW_BETA_MIN to tell by and its median above -beta / 2, is not
         * tested, nor gives the envelope; one with no other row in reach keeps 1. */
        int exempt = 0;
        if (bs != NULL && (double)tmp[y] < ROW_LIT_MIN) {
            double beta = row_beta(bs, y, buf);
            exempt = beta >= ROW_BETA_MIN && (double)med[y] >= -0.5 * beta;
        }
        for (int d = -ROW_ENVELOPE; d <= ROW_ENVELOPE; d++)
            if (y + d >= 0 && y + d < h && !isnan(tmp[y + d]) &&
                (!exempt || (double)tmp[y + d] >= ROW_LIT_MIN) && (double)tmp[y + d] > env)
                env = (double)tmp[y + d];
        if (env < 0.0)
            continue;
        envl[y] = (float)env;
        if (exempt)
            continue;
        if (env < *cmin) {
            *cmin = env;
            *cmin_row = y;
        }
        if ((double)tmp[y] > *cmax) {
            *cmax = (double)tmp[y];
            *cmax_row = y;
        }
    }
    for (int pass = 0; pass < 2; pass++) {
        float *lv = pass == 0 ? wl : bl;
        int any = 0;
        for (int y = 0; y < h; y++) {
            int n = 0;
            for (int x = PLATEAU_GAP; x < w - PLATEAU_GAP && y >= PLATEAU_GAP &&
                                      y < h - PLATEAU_GAP; x++) {
                size_t i = (size_t)y * (size_t)w + (size_t)x, dy = (size_t)PLATEAU_GAP * (size_t)w;
                float v = N[i];
                float e = envl[y];
                if (m[i] && on_plateau(v, pass, e) && on_plateau(N[i - PLATEAU_GAP], pass, e) &&
                    on_plateau(N[i + PLATEAU_GAP], pass, e) && on_plateau(N[i - dy], pass, e) &&
                    on_plateau(N[i + dy], pass, e))
                    buf[n++] = v;
            }
            lv[y] = NAN;
            cnt[y] = 0.0f;
            if (n < ROW_MIN_SAMPLES)
                continue;
            lv[y] = (float)trimmed_mean(buf, n);
            cnt[y] = (float)n;
            if (own != NULL)
                own[y] |= (unsigned char)(1 << pass);
            any = 1;
        }
        if (!any) {
            free(buf);
            return 0;
        }
        int last = -1;
        for (int y = 0; y < h; y++) {
            tmp[y] = (float)local_quadratic(lv, cnt, h, y);
            if (isnan(tmp[y]))
                continue;
            for (int g = last + 1; g < y; g++)
                tmp[g] = last < 0 || y - g < g - last ? tmp[y] : tmp[last];
            last = y;
        }
        if (last < 0) { /* too few rows for any fit: their mean */
            double acc = 0.0, cw = 0.0;
            for (int r = 0; r < h; r++)
                if (!isnan(lv[r])) {
                    acc += (double)cnt[r] * (double)lv[r];
                    cw += (double)cnt[r];
                }
            for (int y = 0; y < h; y++)
                tmp[y] = (float)(acc / cw);
        }
        for (int g = last + 1; g < h && last >= 0; g++)
            tmp[g] = tmp[last];
        memcpy(lv, tmp, sizeof *lv * (size_t)h);
        /* The deviation over the rows with levels of their own (not the filled ends). */
        for (int y = 0; y < h; y++)
            if (cnt[y] > 0.0f) {
                double dv = fabs((double)lv[y] - (pass == 0 ? 1.0 : 0.0));
                *dev = dv > *dev ? dv : *dev;
            }
    }
    free(buf);
    return rows;
}

/* Each row y of N[w * h] renormalised to its own white wl[y] and black bl[y]. */
static void renormalise_rows(float *N, int w, int h, const float *wl, const float *bl)
{
    for (int y = 0; y < h; y++) {
        float *nr = N + (size_t)y * (size_t)w, b = bl[y];
        float c = wl[y] - b;
        for (int x = 0; x < w; x++) {
            float v = (nr[x] - b) / c;
            nr[x] = v < -0.5f ? -0.5f : (v > 1.5f ? 1.5f : v);
        }
    }
}

/* The normalised frame and its row levels; NULL levels when there is no screen. */
struct normed {
    struct bbox bb;
    float *N, *wl, *bl;
    unsigned char *cmask, *own;
    int rows;
    double dev, cmin, cmax;
    int cmin_row, cmax_row;
};

static void normed_free(struct normed *nm)
{
    free(nm->N);
    free(nm->wl);
    free(nm->bl);
    free(nm->cmask);
    free(nm->own);
}

static int normed_make(const struct eigcal_extract_refs *refs, const struct eigcal_grayf *stripe,
                       double sigma, float *norm, struct normed *nm)
{
    memset(nm, 0, sizeof *nm);
    nm->bb = mask_bbox(refs->mask, refs->width, refs->height, (int)ceil(3.0 * sigma) + 2);
    if (nm->bb.w < 3 || nm->bb.h < 3)
        return 0;
    size_t cn = (size_t)nm->bb.w * (size_t)nm->bb.h;
    nm->N = malloc(cn * sizeof *nm->N);
    nm->cmask = malloc(cn);
    nm->wl = malloc((size_t)nm->bb.h * sizeof *nm->wl);
    nm->bl = malloc((size_t)nm->bb.h * sizeof *nm->bl);
    nm->own = malloc((size_t)nm->bb.h);
    if (nm->N == NULL || nm->cmask == NULL || nm->wl == NULL || nm->bl == NULL || nm->own == NULL) {
        normed_free(nm);
        return -ENOMEM;
    }
    normalise(refs, stripe, nm->bb, nm->N, nm->cmask, norm);
    struct beta_src bs = {refs, nm->bb, nm->cmask};
    nm->rows = row_levels(nm->N, nm->cmask, nm->bb.w, nm->bb.h, nm->wl, nm->bl, &nm->dev,
                          &nm->cmin, &nm->cmin_row, &nm->cmax, &nm->cmax_row, nm->own, &bs);
    if (nm->rows < 0) {
        normed_free(nm);
        return -ENOMEM;
    }
    return 0;
}

static int check_frame(const struct eigcal_extract_refs *refs, const struct normed *nm,
                       char *why, size_t whylen)
{
    /* Bands need the white plateau to show them: at the top of the camera's range (clipped,
     * or a tone curve's shoulder) the white stripes keep their level whatever the light,
     * while the edges between them move with it, and no renormalisation can follow. */
    if (nm->rows > 0 && nm->dev > ROW_DEV_MIN && refs->white_top >= WHITE_CEILING) {
        eigcal_set_err(why, whylen,
                       "brightness bands across the rows that cannot be measured with the "
                       "white reference at the top of the camera's range (median %.1f%% of "
                       "full scale)",
                       100.0 * refs->white_top);
        return 1;
    }
    if (nm->rows > 0 && nm->cmin < ROW_CONTRAST_MIN) {
        eigcal_set_err(why, whylen,
                       "brightness bands across the rows (a flickering backlight or the "
                       "refresh through a rolling shutter): row %d keeps %.0f%% of the "
                       "screen's contrast in the references (%.0f%% needed)",
                       nm->cmin_row + nm->bb.y0, 100.0 * nm->cmin, 100.0 * ROW_CONTRAST_MIN);
        return 1;
    }
    /* N is clipped at 1.5 (normalise): a row whose bright pixels reach it was lit far more
     * than in the white reference, whose own band there leaves the contrast to noise. */
    if (nm->rows > 0 && nm->cmax > ROW_BRIGHT_MAX) {
        eigcal_set_err(why, whylen,
                       "brightness bands across the rows (a flickering backlight or the "
                       "refresh through a rolling shutter): row %d is lit more than %.1f "
                       "times as much as in the white reference (a dark band there)",
                       nm->cmax_row + nm->bb.y0, ROW_BRIGHT_MAX);
        return 1;
    }
    return 0;
}

int eigcal_extract_frame_check(const struct eigcal_extract_refs *refs,
                               const struct eigcal_grayf *stripe, char *why, size_t whylen)
{
    struct normed nm;
    int rc;

    if (refs == NULL || refs->mask == NULL || stripe == NULL || stripe->data == NULL ||
        stripe->width != refs->width || stripe->height != refs->height)
        return -EINVAL;
    if ((rc = normed_make(refs, stripe, 1.0, NULL, &nm)) != 0)
        return rc;
    rc = check_frame(refs, &nm, why, whylen);
    normed_free(&nm);
    return rc;
}

static int frame_edges(struct normed *nm, const struct eigcal_extract_options *o,
                       struct eigcal_chains *out, struct eigcal_edge_stats *st, char *err,
                       size_t errlen);

static int frame_args_ok(const struct eigcal_extract_refs *refs,
                         const struct eigcal_grayf *stripe, char *err, size_t errlen)
{
    if (refs == NULL || refs->mask == NULL || stripe == NULL || stripe->data == NULL ||
        stripe->width != refs->width || stripe->height != refs->height) {
        eigcal_set_err(err, errlen, "the stripe frame size %dx%d does not match the references",
                       stripe ? stripe->width : 0, stripe ? stripe->height : 0);
        return 0;
    }
    return 1;
}

int eigcal_extract_bands_verdict(int left_out, int stripe_frames, char *msg, size_t msglen)
{
    if (left_out <= 0 || stripe_frames <= 0) {
        eigcal_set_err(msg, msglen, "%s", "");
        return 0;
    }
    int refuse = 2 * left_out > stripe_frames;
    eigcal_set_err(msg, msglen,
                   "%d of %d stripe frames left out for brightness bands across the rows: the "
                   "screen's light flickered during the exposure%s; lock the camera's exposure "
                   "to a multiple of the mains period (10 ms at 50 Hz, 8.3 ms at 60 Hz) or set "
                   "its power-line frequency filter, set the screen to full brightness (no "
                   "backlight PWM), and capture again",
                   left_out, stripe_frames,
                   refuse ? " (more than half: the rest would give a weak and biased "
                            "calibration)" : "");
    return refuse;
}

void eigcal_extract_ceiling_advice(int at_top, int positions, int first, double top_max,
                                   char *msg, size_t msglen)
{
    eigcal_set_err(msg, msglen,
                   "%d of %d positions (position %d first) have their white reference at the "
                   "top of the camera's range (median up to %.1f%% of full scale: overexposed, "
                   "or a tone curve that compresses the highlights): lower the exposure or gain "
                   "until the white screen reads about 85-95%% of full scale",
                   at_top, positions, first, 100.0 * top_max);
}

int eigcal_extract_frame(const struct eigcal_extract_refs *refs, const struct eigcal_grayf *stripe,
                         const struct eigcal_extract_options *o, struct eigcal_chains *out,
                         struct eigcal_edge_stats *st, float *norm, char *err, size_t errlen)
{
    struct normed nm;
    int rc;

    if (!frame_args_ok(refs, stripe, err, errlen))
        return -EINVAL;
    if (norm != NULL)
        for (size_t i = 0; i < (size_t)refs->width * (size_t)refs->height; i++)
            norm[i] = 0.5f;
    if ((rc = normed_make(refs, stripe, o->edge.sigma, norm, &nm)) != 0) {
        eigcal_set_err(err, errlen, "out of memory for a %dx%d frame", refs->width, refs->height);
        return rc;
    }
    return frame_edges(&nm, o, out, st, err, errlen);
}

/* (The check reads only the masked pixels' row levels, which do not depend on how far the
 * box around the mask reaches: one normalisation serves both.) */
int eigcal_extract_frame_checked(const struct eigcal_extract_refs *refs,
                                 const struct eigcal_grayf *stripe,
                                 const struct eigcal_extract_options *o, struct eigcal_chains *out,
                                 struct eigcal_edge_stats *st, char *why, size_t whylen, char *err,
                                 size_t errlen)
{
    struct normed nm;
    int rc;

    if (!frame_args_ok(refs, stripe, err, errlen))
        return -EINVAL;
    if ((rc = normed_make(refs, stripe, o->edge.sigma, NULL, &nm)) != 0) {
        eigcal_set_err(err, errlen, "out of memory for a %dx%d frame", refs->width, refs->height);
        return rc;
    }
    if (check_frame(refs, &nm, why, whylen) == 1) {
        normed_free(&nm);
        return 1;
    }
    return frame_edges(&nm, o, out, st, err, errlen);
}

/* Rows farther than this from any row with white plateau pixels of its own, or from any row
 * with black ones, take the levels the fit carried across from rows beyond (local_quadratic)
 * or copied from the last fitted row at the ends of the screen. Under flicker bands a level
 * carried that far is off by up to 0.1 of the contrast (a half level 0.05 off: edges 0.2 px
 * off), and the frames of stripes parallel to the rows have such rows at both ends of the
 * screen and inside wide stripes. Measured on the effects table's flicker sessions (24
 * positions, seeds 1-6, calibration error over 0-90 degrees): all rows kept 0.058 px mean;
 * rows within 3, 4, 5 and 6 rows of levels kept 0.031, 0.029, 0.030 and 0.032 (seeds 1-3
 * within 2: 0.068, against 0.059 for all kept: too few edges left). */
#define ROW_REACH 4

/* The mask rows of the renormalised frame nm whose white or black level lies more than
 * ROW_REACH rows from a row with levels of its own (nm->own) cleared: their edges are left
 * out rather than put where a carried level says. */
static void unlevelled_rows_out(struct normed *nm)
{
    int h = nm->bb.h;
    for (int y = 0; y < h; y++) {
        int ok = 1;
        for (int pass = 0; pass < 2 && ok; pass++) {
            int found = 0;
            for (int d = 0; d <= ROW_REACH && !found; d++)
                found = (y - d >= 0 && (nm->own[y - d] >> pass & 1)) ||
                        (y + d < h && (nm->own[y + d] >> pass & 1));
            ok = found;
        }
        if (!ok)
            memset(nm->cmask + (size_t)y * (size_t)nm->bb.w, 0, (size_t)nm->bb.w);
    }
}

/* The chains of the normalised frame nm (released here), appended to out. */
static int frame_edges(struct normed *nmp, const struct eigcal_extract_options *o,
                       struct eigcal_chains *out, struct eigcal_edge_stats *st, char *err,
                       size_t errlen)
{
    struct normed nm = *nmp;
    int rc;

    if (nm.N == NULL)
        return 0; /* no screen: no edges */
    /* Light that changed between this frame and the references (flicker bands, an
     * automatic exposure): each row renormalised to its own white and black. */
    if (nm.rows > 0 && nm.dev > ROW_DEV_MIN) {
        renormalise_rows(nm.N, nm.bb.w, nm.bb.h, nm.wl, nm.bl);
        unlevelled_rows_out(&nm);
    }
    int first = out->nchains;
    rc = eigcal_edges_find(nm.N, nm.bb.w, nm.bb.h, nm.cmask, &o->edge, out, st);
    struct bbox bb = nm.bb;
    normed_free(&nm);
    if (rc != 0) {
        eigcal_set_err(err, errlen, "edge tracing failed: %s", strerror(-rc));
        return rc;
    }
    /* Back to frame coordinates. */
    if (out->nchains > first)
        for (int i = out->start[first]; i < out->npoints; i++) {
            out->xy[2 * i] += (double)bb.x0;
            out->xy[2 * i + 1] += (double)bb.y0;
        }
    return 0;
}

/* ---- debug images ----------------------------------------------------------------------- */

/* The frame in grey, dimmed and tinted blue outside the mask, the chains in colour. */
static int debug_edges(const char *path, const struct eigcal_grayf *frame, const unsigned char *mask,
                       const struct eigcal_chains *ch, char *err, size_t errlen)
{
    int w = frame->width, h = frame->height;
    cairo_surface_t *s = cairo_image_surface_create(CAIRO_FORMAT_RGB24, w, h);
    if (cairo_surface_status(s) != CAIRO_STATUS_SUCCESS) {
        cairo_surface_destroy(s);
        eigcal_set_err(err, errlen, "%s: cannot make the debug image (%dx%d)", path, w, h);
        return -EINVAL;
    }
    cairo_surface_flush(s);
    unsigned char *d = cairo_image_surface_get_data(s);
    int stride = cairo_image_surface_get_stride(s);
    for (int y = 0; y < h; y++) {
        unsigned int *row = (unsigned int *)(void *)(d + (size_t)y * (size_t)stride);
        for (int x = 0; x < w; x++) {
            size_t i = (size_t)y * (size_t)w + (size_t)x;
            double v = (double)frame->data[i];
            int g = (int)(255.0 * (v < 0.0 ? 0.0 : (v > 1.0 ? 1.0 : v)) + 0.5);
            unsigned int r = (unsigned int)g, gg = (unsigned int)g, b = (unsigned int)g;
            if (mask != NULL && !mask[i]) {
                r = (unsigned int)g / 3;
                gg = (unsigned int)g / 3;
                b = (unsigned int)g / 3 + 70;
            }
            row[x] = (r << 16) | (gg << 8) | b;
        }
    }
    cairo_surface_mark_dirty(s);
    cairo_t *cr = cairo_create(s);
    cairo_set_line_width(cr, 1.0);
    static const double col[6][3] = {{1, 0.2, 0.2}, {0.2, 1, 0.2}, {1, 0.8, 0}, {0, 0.9, 1},
                                      {1, 0.3, 1}, {1, 0.55, 0}};
    for (int k = 0; k < ch->nchains; k++) {
        cairo_set_source_rgb(cr, col[k % 6][0], col[k % 6][1], col[k % 6][2]);
        /* cairo puts pixel centres at +0.5; the project at integers. */
        for (int i = ch->start[k]; i < ch->start[k + 1]; i++) {
            double x = ch->xy[2 * i] + 0.5, y = ch->xy[2 * i + 1] + 0.5;
            if (i == ch->start[k])
                cairo_move_to(cr, x, y);
            else
                cairo_line_to(cr, x, y);
        }
        cairo_stroke(cr);
        int i0 = ch->start[k];
        cairo_arc(cr, ch->xy[2 * i0] + 0.5, ch->xy[2 * i0 + 1] + 0.5, 1.5, 0, 6.283185307179586);
        cairo_fill(cr);
    }
    cairo_destroy(cr);
    cairo_surface_flush(s);
    struct eigcal_img8 im;
    int rc = -ENOMEM;
    if (eigcal_img8_alloc(&im, w, h, 3) == 0) {
        for (int y = 0; y < h; y++) {
            const unsigned int *row = (const unsigned int *)(const void *)(d + (size_t)y * (size_t)stride);
            unsigned char *o8 = im.data + (size_t)y * im.stride;
            for (int x = 0; x < w; x++) {
                o8[3 * x] = (unsigned char)(row[x] >> 16);
                o8[3 * x + 1] = (unsigned char)(row[x] >> 8);
                o8[3 * x + 2] = (unsigned char)row[x];
            }
        }
        rc = eigcal_png_write8(path, &im, err, errlen);
        eigcal_img8_free(&im);
    } else {
        eigcal_set_err(err, errlen, "%s: out of memory for the debug image", path);
    }
    cairo_surface_destroy(s);
    return rc;
}

static int debug_mask(const char *path, const unsigned char *mask, int w, int h, char *err,
                      size_t errlen)
{
    struct eigcal_img8 im;
    if (eigcal_img8_alloc(&im, w, h, 1) != 0) {
        eigcal_set_err(err, errlen, "%s: out of memory for the debug image", path);
        return -ENOMEM;
    }
    for (int y = 0; y < h; y++)
        for (int x = 0; x < w; x++)
            im.data[(size_t)y * im.stride + (size_t)x] = mask[(size_t)y * (size_t)w + (size_t)x] ? 255 : 0;
    int rc = eigcal_png_write8(path, &im, err, errlen);
    eigcal_img8_free(&im);
    return rc;
}

/* ---- the session ------------------------------------------------------------------------ */

static void add_warning(struct eigcal_extract_report *rep, const char *text)
{
    size_t len = strlen(rep->warning);
    if (len + 3 >= sizeof rep->warning)
        return;
    snprintf(rep->warning + len, sizeof rep->warning - len, "%s%s", len ? "; " : "", text);
}

/* Shortest %g form of an angle that reads back exactly. */
static void format_angle(char *buf, size_t len, double a)
{
    for (int prec = 6; prec <= 17; prec++) {
        snprintf(buf, len, "%.*g", prec, a);
        if (strtod(buf, NULL) == a)
            return;
    }
}

static int read_frame(const struct eigcal_session *s, const char *dir, int idx, int channel,
                      struct eigcal_grayf *img, char *err, size_t errlen)
{
    char path[8192];
    snprintf(path, sizeof path, "%s/%s", dir, s->frames[idx].file);
    int rc = eigcal_png_read_channel(path, channel, img, NULL, err, errlen);
    if (rc != 0)
        return rc;
    if (img->width != s->width || img->height != s->height) {
        if (err != NULL && errlen > 0)
            snprintf(err, errlen,
                     "%s: frame is %dx%d but session.txt says image %d %d: re-capture it or fix "
                     "the image line",
                     path, img->width, img->height, s->width, s->height);
        eigcal_grayf_free(img);
        return -EINVAL;
    }
    return 0;
}

/* Debug image name: the frame's file name with '/' replaced, without ".png", plus suffix. */
static void debug_name(char *buf, size_t len, const char *ddir, const char *file, const char *suffix)
{
    char base[300];
    snprintf(base, sizeof base, "%s", file);
    for (char *p = base; *p; p++)
        if (*p == '/')
            *p = '_';
    size_t bl = strlen(base);
    if (bl > 4 && strcmp(base + bl - 4, ".png") == 0)
        base[bl - 4] = '\0';
    snprintf(buf, len, "%s/%s%s", ddir, base, suffix);
}

/* ---- the session: positions spread over threads, results put together in order ------- */

/* What one stripe frame gave. */
struct frame_out {
    struct eigcal_chains ch;
    struct eigcal_edge_stats st;
    int left_out; /* eigcal_extract_frame_check refused it (the reason is a warning) */
};

/* What one position gave, filled by the thread that ran it. The session is put together
 * from these in the order of the positions afterwards, by the calling thread, so that the
 * lines file, the report and the first error are those of a run in order, whatever the
 * number of threads. */
struct pos_job {
    int rc;                 /* 0, or the position's first error (message in err) */
    char *err;              /* errlen bytes, or NULL */
    int frames_read, ns;
    int done;               /* stripe frames finished (the ones before the error) */
    int refs_built, refs_given, gamma_estimated;
    double gamma;
    long mask_pixels;
    double white_top;       /* the references' white_top */
    int *fidx;              /* session frame of each stripe frame */
    struct frame_out *fr;
    char **warn;            /* warnings in the order a run in order adds them */
    int nwarn;
};

struct session_run {
    const char *dir;
    const struct eigcal_session *s;
    const struct eigcal_extract_options *o;
    const int *pos;
    int npos;
    size_t errlen;
    struct pos_job *jobs;
    pthread_mutex_t lock;
    pthread_cond_t cond;
    int next;               /* the next position to take */
    int stop;               /* positions from here on need not run (one before failed) */
    int resolved;           /* positions [0, resolved) know their gamma */
    unsigned char *gamma_done; /* per position: its gamma is settled */
    double gamma;           /* given, or the first estimate in position order (0: none yet) */
};

static void stats_add(struct eigcal_edge_stats *to, const struct eigcal_edge_stats *from)
{
    to->points += from->points;
    to->weak += from->weak;
    to->chains += from->chains;
    to->closed += from->closed;
    to->short_dropped += from->short_dropped;
    to->corner_splits += from->corner_splits;
    to->kept += from->kept;
    to->samples += from->samples;
}

static int job_warn(struct pos_job *j, const char *text)
{
    char **w = realloc(j->warn, (size_t)(j->nwarn + 1) * sizeof *w);
    if (w == NULL)
        return -ENOMEM;
    j->warn = w;
    w[j->nwarn] = malloc(strlen(text) + 1);
    if (w[j->nwarn] == NULL)
        return -ENOMEM;
    strcpy(w[j->nwarn++], text);
    return 0;
}

static void job_free(struct pos_job *j)
{
    free(j->err);
    free(j->fidx);
    if (j->fr != NULL)
        for (int k = 0; k < j->ns; k++)
            eigcal_chains_free(&j->fr[k].ch);
    free(j->fr);
    for (int i = 0; i < j->nwarn; i++)
        free(j->warn[i]);
    free(j->warn);
}

/* Position pi's gamma is settled (estimated, not estimable, or the position failed). */
static void gamma_settle(struct session_run *r, int pi, double estimate)
{
    pthread_mutex_lock(&r->lock);
    if (!(r->gamma > 0.0) && estimate > 0.0)
        r->gamma = estimate;
    r->gamma_done[pi] = 1;
    while (r->resolved < r->npos && r->gamma_done[r->resolved])
        r->resolved++;
    pthread_cond_broadcast(&r->cond);
    pthread_mutex_unlock(&r->lock);
}

/* The gamma position pi is to use: that of the first earlier position that estimated one,
 * once all earlier positions are settled (0: none, estimate it here). */
static double gamma_wait(struct session_run *r, int pi)
{
    pthread_mutex_lock(&r->lock);
    while (r->resolved < pi)
        pthread_cond_wait(&r->cond, &r->lock);
    double g = r->gamma;
    pthread_mutex_unlock(&r->lock);
    return g;
}

/* Read, reference and trace the frames of position pi into its job; imgs (nframes + 2) and
 * sp (nframes) are the thread's, refs its references (rebuilt in place). */
static int run_position(struct session_run *r, int pi, struct eigcal_grayf *imgs,
                        const struct eigcal_grayf **sp, struct eigcal_extract_refs *refs)
{
    const struct eigcal_session *s = r->s;
    const struct eigcal_extract_options *o = r->o;
    struct pos_job *j = &r->jobs[pi];
    char *err = j->err;
    size_t errlen = r->errlen;
    int p = r->pos[pi], nw = 0, nb = 0, ns = 0, rc;
    int settled = 0;
    char msg[400];
    j->fidx = malloc((size_t)(s->nframes > 0 ? s->nframes : 1) * sizeof *j->fidx);
    if (j->fidx == NULL) {
        eigcal_set_err(err, errlen, "%s: out of memory", r->dir);
        rc = -ENOMEM;
        goto done;
    }
    /* imgs[0] = white (mean), imgs[1] = black (mean), imgs[2..] = stripes. */
    for (int i = 0; i < s->nframes; i++) {
        const struct eigcal_session_frame *f = &s->frames[i];
        if (f->position != p || f->pattern == EIGCAL_PATTERN_OTHER)
            continue;
        if (f->pattern == EIGCAL_PATTERN_STRIPES) {
            if ((rc = read_frame(s, r->dir, i, o->channel, &imgs[2 + ns], err, errlen)) != 0)
                goto done;
            j->fidx[ns++] = i;
        } else {
            int slot = f->pattern == EIGCAL_PATTERN_WHITE ? 0 : 1;
            struct eigcal_grayf tmp;
            if ((rc = read_frame(s, r->dir, i, o->channel, &tmp, err, errlen)) != 0)
                goto done;
            if (imgs[slot].data == NULL) {
                imgs[slot] = tmp;
            } else {
                size_t n = (size_t)tmp.width * (size_t)tmp.height;
                for (size_t k = 0; k < n; k++)
                    imgs[slot].data[k] += tmp.data[k];
                eigcal_grayf_free(&tmp);
            }
            if (slot == 0)
                nw++;
            else
                nb++;
        }
        j->frames_read++;
    }
    for (int slot = 0; slot < 2; slot++) {
        int cnt = slot == 0 ? nw : nb;
        if (cnt > 1) {
            size_t n = (size_t)imgs[slot].width * (size_t)imgs[slot].height;
            for (size_t k = 0; k < n; k++)
                imgs[slot].data[k] /= (float)cnt;
        }
    }
    j->ns = ns;
    rc = -ENOMEM;
    if (ns == 0) {
        snprintf(msg, sizeof msg, "position %d has no stripe frame (ignored)", p);
        if (job_warn(j, msg) != 0)
            goto nomem;
        rc = 0;
        goto done;
    }
    j->fr = calloc((size_t)ns, sizeof *j->fr);
    if (j->fr == NULL)
        goto nomem;
    if ((nw > 0) != (nb > 0)) {
        snprintf(msg, sizeof msg,
                 "position %d has a %s frame but no %s one: references estimated from the "
                 "stripes", p, nw ? "white" : "black", nw ? "black" : "white");
        if (job_warn(j, msg) != 0)
            goto nomem;
    }
    int refs_given = nw > 0 && nb > 0;
    if (!refs_given && ns == 1) {
        snprintf(msg, sizeof msg,
                 "position %d has one stripe frame and no white/black frames: its screen "
                 "mask comes from that frame alone and may let background edges in", p);
        if (job_warn(j, msg) != 0)
            goto nomem;
    }
    for (int k = 0; k < ns; k++)
        sp[k] = &imgs[2 + k];
    /* The camera's gamma does not change with the position: the first estimate serves all
     * later positions. */
    struct eigcal_extract_options oo = *o;
    if (!(oo.gamma > 0.0))
        oo.gamma = gamma_wait(r, pi);
    rc = eigcal_extract_refs_rebuild(refs, refs_given ? &imgs[0] : NULL,
                                     refs_given ? &imgs[1] : NULL, sp, ns, &oo, err, errlen);
    if (rc != 0)
        goto done;
    j->refs_built = 1;
    j->gamma_estimated = refs->gamma_estimated;
    gamma_settle(r, pi, refs->gamma_estimated ? refs->gamma : 0.0);
    settled = 1;
    j->refs_given = refs_given;
    j->gamma = refs->gamma;
    j->mask_pixels = refs->mask_pixels;
    j->white_top = refs->white_top;
    if (o->debug_dir != NULL) {
        char path[8192];
        snprintf(path, sizeof path, "%s/p%03d_mask.png", o->debug_dir, p);
        if ((rc = debug_mask(path, refs->mask, refs->width, refs->height, err, errlen)) != 0)
            goto done;
    }
    for (int k = 0; k < ns; k++) {
        const struct eigcal_session_frame *f = &s->frames[j->fidx[k]];
        struct frame_out *fo = &j->fr[k];
        char why[300];
        eigcal_chains_init(&fo->ch);
        rc = eigcal_extract_frame_checked(refs, &imgs[2 + k], &oo, &fo->ch, &fo->st, why,
                                          sizeof why, err, errlen);
        if (rc < 0)
            goto done;
        if (rc == 1) {
            snprintf(msg, sizeof msg, "%.60s left out: %.300s", f->file, why);
            if (job_warn(j, msg) != 0)
                goto nomem;
            fo->left_out = 1;
            j->done++;
            continue;
        }
        if (o->debug_dir != NULL) {
            char path[8192];
            debug_name(path, sizeof path, o->debug_dir, f->file, "_edges.png");
            if ((rc = debug_edges(path, &imgs[2 + k], refs->mask, &fo->ch, err, errlen)) != 0)
                goto done;
        }
        j->done++;
    }
    rc = 0;
    goto done;
nomem:
    eigcal_set_err(err, errlen, "%s: out of memory", r->dir);
    rc = -ENOMEM;
done:
    if (!settled)
        gamma_settle(r, pi, 0.0);
    for (int k = 0; k < s->nframes + 2; k++)
        eigcal_grayf_free(&imgs[k]);
    j->rc = rc;
    return rc;
}

/* One thread: positions in increasing order until none is left or one before failed. */
static void *session_worker(void *arg)
{
    struct session_run *r = arg;
    size_t nf = (size_t)r->s->nframes;
    struct eigcal_grayf *imgs = calloc(nf + 2, sizeof *imgs);
    const struct eigcal_grayf **sp = malloc((nf > 0 ? nf : 1) * sizeof *sp);
    struct eigcal_extract_refs *refs = malloc(sizeof *refs);
    if (refs != NULL)
        memset(refs, 0, offsetof(struct eigcal_extract_refs, lut));
    for (;;) {
        pthread_mutex_lock(&r->lock);
        int pi = r->next < r->stop ? r->next++ : -1;
        pthread_mutex_unlock(&r->lock);
        if (pi < 0)
            break;
        if (imgs == NULL || sp == NULL || refs == NULL) {
            eigcal_set_err(r->jobs[pi].err, r->errlen, "%s: out of memory", r->dir);
            r->jobs[pi].rc = -ENOMEM;
            gamma_settle(r, pi, 0.0);
        } else if (run_position(r, pi, imgs, sp, refs) == 0) {
            continue;
        }
        pthread_mutex_lock(&r->lock);
        if (pi < r->stop)
            r->stop = pi;
        pthread_mutex_unlock(&r->lock);
    }
    free(imgs);
    free(sp);
    eigcal_extract_refs_free(refs);
    free(refs);
    return NULL;
}

long eigcal_extract_default_jobs(void)
{
    const char *e = getenv("EIGCAL_JOBS");
    if (e != NULL && *e != '\0') {
        char *end;
        long v = strtol(e, &end, 10);
        if (*end == '\0' && v >= 1 && v <= 1024)
            return v;
    }
    return sysconf(_SC_NPROCESSORS_ONLN);
}

/* The threads a session uses: o->jobs, or the default above; at most one per position. */
static int session_threads(const struct eigcal_extract_options *o, int npos)
{
    long n = o->jobs > 0 ? (long)o->jobs : eigcal_extract_default_jobs();
    if (n < 1)
        n = 1;
    if (n > npos)
        n = npos;
    return n < 1 ? 1 : (int)n;
}

/* Run the positions of r over nt threads, the calling one among them (with fewer when the
 * system refuses more: the calling thread alone still runs them all). */
static void session_run_all(struct session_run *r, int nt)
{
    pthread_t *th = nt > 1 ? malloc((size_t)(nt - 1) * sizeof *th) : NULL;
    int started = 0;
    if (th != NULL)
        for (; started < nt - 1; started++)
            if (pthread_create(&th[started], NULL, session_worker, r) != 0)
                break;
    session_worker(r);
    for (int i = 0; i < started; i++)
        pthread_join(th[i], NULL);
    free(th);
}

int eigcal_extract_session(const char *dir, const struct eigcal_extract_options *o,
                           struct eigcal_lineset *out, struct eigcal_extract_report *rep,
                           char *err, size_t errlen)
{
    struct eigcal_extract_report local;
    struct eigcal_session s;
    struct eigcal_extract_options def;
    struct session_run run;
    if (rep == NULL)
        rep = &local;
    memset(rep, 0, sizeof *rep);
    memset(&run, 0, sizeof run);
    eigcal_lineset_init(out, 0, 0);
    if (o == NULL) {
        eigcal_extract_options_default(&def);
        o = &def;
    }
    int rc = eigcal_session_read(dir, &s, err, errlen);
    if (rc != 0) {
        if (rep == &local)
            eigcal_extract_report_free(rep);
        return rc;
    }
    eigcal_lineset_init(out, s.width, s.height);
    int npos = eigcal_session_positions(&s, NULL, 0);
    int *pos = malloc((size_t)(npos > 0 ? npos : 1) * sizeof *pos);
    int *gidx = malloc((size_t)(s.nframes > 0 ? s.nframes : 1) * sizeof *gidx);
    struct pos_job *jobs = calloc((size_t)(npos > 0 ? npos : 1), sizeof *jobs);
    unsigned char *gdone = calloc((size_t)(npos > 0 ? npos : 1), 1);
    int locks = 0;
    rep->per_position = calloc((size_t)(npos > 0 ? npos : 1), sizeof *rep->per_position);
    rc = -EINVAL;
    if (pos == NULL || gidx == NULL || jobs == NULL || gdone == NULL || rep->per_position == NULL) {
        eigcal_set_err(err, errlen, "%s: out of memory", dir);
        rc = -ENOMEM;
        goto done;
    }
    for (int pi = 0; pi < npos && err != NULL && errlen > 0; pi++)
        if ((jobs[pi].err = calloc(errlen, 1)) == NULL) {
            eigcal_set_err(err, errlen, "%s: out of memory", dir);
            rc = -ENOMEM;
            goto done;
        }
    eigcal_session_positions(&s, pos, npos);
    rep->positions = npos;
    struct eigcal_extract_options oo = *o;
    rep->gamma = o->gamma > 0.0 ? o->gamma : 0.0;
    rep->gamma_position = -1;
    if (npos == 1)
        add_warning(rep, "the session has one camera position only: the calibration will be "
                         "weak (film the screen from several positions across the view)");
    if (o->debug_dir != NULL && mkdir(o->debug_dir, 0777) != 0 && errno != EEXIST) {
        rc = -errno;
        if (err != NULL && errlen > 0)
            snprintf(err, errlen, "%s: cannot create the debug folder: %s", o->debug_dir,
                     strerror(-rc));
        goto done;
    }
    if (pthread_mutex_init(&run.lock, NULL) != 0) {
        eigcal_set_err(err, errlen, "%s: cannot make a lock", dir);
        rc = -EAGAIN;
        goto done;
    }
    if (pthread_cond_init(&run.cond, NULL) != 0) {
        pthread_mutex_destroy(&run.lock);
        eigcal_set_err(err, errlen, "%s: cannot make a condition variable", dir);
        rc = -EAGAIN;
        goto done;
    }
    locks = 1;
    run.dir = dir;
    run.s = &s;
    run.o = o;
    run.pos = pos;
    run.npos = npos;
    run.errlen = err != NULL ? errlen : 0;
    run.jobs = jobs;
    run.stop = npos;
    run.gamma_done = gdone;
    run.gamma = o->gamma > 0.0 ? o->gamma : 0.0;
    session_run_all(&run, session_threads(o, npos));

    int next_gid = 0, ceiling = 0, ceiling_first = -1;
    double ceiling_max = 0.0;
    for (int pi = 0; pi < npos; pi++) {
        int p = pos[pi];
        struct pos_job *j = &jobs[pi];
        struct eigcal_extract_position *pr = &rep->per_position[pi];
        int ns = j->ns;
        pr->position = p;
        rep->frames_read += j->frames_read;
        pr->stripe_frames = ns;
        rep->stripe_frames += ns;
        for (int i = 0; i < j->nwarn; i++)
            add_warning(rep, j->warn[i]);
        if (ns == 0 && j->rc == 0)
            continue;
        if (j->refs_built && !(oo.gamma > 0.0) && j->gamma_estimated) {
            oo.gamma = j->gamma;
            rep->gamma = j->gamma;
            rep->gamma_position = p;
        }
        pr->has_refs = j->refs_given;
        pr->gamma = j->gamma;
        pr->mask_pixels = j->mask_pixels;
        if (j->refs_built && j->white_top >= WHITE_CEILING) {
            if (ceiling++ == 0)
                ceiling_first = p;
            ceiling_max = j->white_top > ceiling_max ? j->white_top : ceiling_max;
        }
        for (int k = 0; k < j->done; k++) {
            const struct eigcal_session_frame *f = &s.frames[j->fidx[k]];
            struct frame_out *fo = &j->fr[k];
            struct eigcal_chains *ch = &fo->ch;
            char attrs[128], ang[40];
            format_angle(ang, sizeof ang, f->angle);
            snprintf(attrs, sizeof attrs, "position=%d angle=%s", p, ang);
            int gid = next_gid++;
            if (fo->left_out) {
                rep->frames_left_out++;
                gidx[k] = -1;
                continue;
            }
            int usable = 0;
            for (int c = 0; c < ch->nchains; c++)
                usable += ch->start[c + 1] - ch->start[c] >= EIGCAL_LINES_MIN_POINTS;
            /* A family needs two lines for a direction: with fewer the frame gives no group
             * (its one line, if any, still counts for collinearity). */
            int g = -1;
            gidx[k] = -1;
            if (usable >= 2) {
                g = eigcal_lineset_add_group(out, gid, attrs);
                if (g < 0) {
                    eigcal_set_err(err, errlen, "%s: cannot add a group: %s", dir, strerror(-g));
                    rc = g;
                    goto done;
                }
                gidx[k] = g;
                rep->groups++;
            } else {
                rep->frames_without_group++;
            }
            for (int c = 0; c < ch->nchains; c++) {
                int np = ch->start[c + 1] - ch->start[c];
                if (np < EIGCAL_LINES_MIN_POINTS)
                    continue;
                if (eigcal_lineset_add_line(out, g, np, ch->xy + 2 * (size_t)ch->start[c]) < 0) {
                    eigcal_set_err(err, errlen, "%s: cannot add a line (out of memory)", dir);
                    rc = -ENOMEM;
                    goto done;
                }
                pr->lines++;
                pr->points += np;
            }
            stats_add(&pr->edges, &fo->st);
        }
        if (j->rc != 0) {
            if (err != NULL && errlen > 0)
                memcpy(err, j->err, errlen);
            rc = j->rc;
            goto done;
        }
        /* Orthogonal pairs: angles 90 degrees apart (mod 180). */
        for (int a = 0; a < ns; a++)
            for (int b = a + 1; b < ns; b++) {
                double d = fmod(fabs(s.frames[j->fidx[a]].angle - s.frames[j->fidx[b]].angle),
                                180.0);
                if (gidx[a] >= 0 && gidx[b] >= 0 && fabs(d - 90.0) < 1e-6 &&
                    eigcal_lineset_add_ortho(out, gidx[a], gidx[b]) == 0)
                    rep->ortho_pairs++;
            }
        rep->lines += pr->lines;
        rep->points += pr->points;
        stats_add(&rep->edges, &pr->edges);
    }
    if (rep->frames_without_group > 0) {
        char msg[200];
        snprintf(msg, sizeof msg,
                 "%d stripe frame%s gave fewer than 2 lines and no group (the screen barely in "
                 "view?)", rep->frames_without_group, rep->frames_without_group > 1 ? "s" : "");
        add_warning(rep, msg);
    }
    if (!(oo.gamma > 0.0))
        add_warning(rep, "the camera's gamma could not be estimated (too few stripes): frames "
                         "taken as linear; give --gamma if the camera encodes light");
    /* More than half of the stripe frames spoiled by bands, or too few lines left without
     * them: refused with what to do (eigcal-calibrate on a session refuses too). */
    char bands[900];
    int refuse = eigcal_extract_bands_verdict(rep->frames_left_out, rep->stripe_frames, bands,
                                              sizeof bands);
    if (ceiling > 0) {
        /* The white at the top of the range: said once, with the bands' advice when frames
         * were left out (their bands could not be measured there). */
        char top[400];
        size_t bl = strlen(bands);
        eigcal_extract_ceiling_advice(ceiling, npos, ceiling_first, ceiling_max, top, sizeof top);
        snprintf(bands + bl, sizeof bands - bl, "%s%s", bl > 0 ? "; " : "", top);
    }
    if (refuse ||
        (rep->lines < EIGCAL_LINES_MIN_LINES && rep->frames_left_out > 0)) {
        eigcal_set_err(err, errlen, "%s: %s", dir, bands);
        rc = -EINVAL;
        goto done;
    }
    /* Some left out: the advice once, in the report the tools print, before the frames it
     * sums up (they may fill the rest). */
    if (bands[0] != '\0') {
        char named[sizeof rep->warning];
        memcpy(named, rep->warning, sizeof named);
        rep->warning[0] = '\0';
        add_warning(rep, bands);
        if (named[0] != '\0')
            add_warning(rep, named);
    }
    if (rep->lines < EIGCAL_LINES_MIN_LINES) {
        if (err != NULL && errlen > 0)
            snprintf(err, errlen,
                     "%s: %s in %d stripe frames (%d found, %d needed): check the exposure (the "
                     "white and black screens must differ clearly), the focus, and that the "
                     "screen fills a good part of the view",
                     dir, rep->lines ? "too few lines" : "no lines found", rep->stripe_frames,
                     rep->lines, EIGCAL_LINES_MIN_LINES);
        rc = -EINVAL;
        goto done;
    }
    rc = 0;
done:
    if (locks) {
        pthread_mutex_destroy(&run.lock);
        pthread_cond_destroy(&run.cond);
    }
    if (jobs != NULL)
        for (int pi = 0; pi < npos; pi++)
            job_free(&jobs[pi]);
    free(jobs);
    free(gdone);
    free(pos);
    free(gidx);
    eigcal_session_free(&s);
    if (rep == &local)
        eigcal_extract_report_free(rep);
    return rc;
}
