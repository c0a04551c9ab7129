#include "host/synth/pattern.h"

#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "host/io/session.h"

#define PATTERN_PI 3.14159265358979323846

int eigcal_pattern_edge_level(double d, double gamma)
{
    double v = 0.5 + d;

    if (!(v > 0.0))
        return 0;
    if (v >= 1.0)
        return 255;
    return (int)lrint(255.0 * (gamma == 1.0 ? v : pow(v, 1.0 / gamma)));
}

int eigcal_pattern_render(struct eigcal_img8 *img, int kind, double angle_deg, double period)
{
    int x, y;
    double a, nx, ny, cx, cy;

    if (img == NULL || img->data == NULL || img->channels != 1 || img->width <= 0 ||
        img->height <= 0)
        return -EINVAL;
    if (kind == EIGCAL_PATTERN_WHITE || kind == EIGCAL_PATTERN_BLACK) {
        for (y = 0; y < img->height; y++)
            memset(img->data + (size_t)y * img->stride,
                   kind == EIGCAL_PATTERN_WHITE ? 255 : 0, (size_t)img->width);
        return 0;
    }
    if (kind != EIGCAL_PATTERN_STRIPES || !isfinite(angle_deg) || !(period >= 2.0) ||
        !isfinite(period))
        return -EINVAL;
    a = angle_deg * (PATTERN_PI / 180.0);
    /* The brightness changes along the normal of the stripe direction (cos a, sin a). */
    nx = -sin(a);
    ny = cos(a);
    cx = 0.5 * (img->width - 1);
    cy = 0.5 * (img->height - 1);
    for (y = 0; y < img->height; y++) {
        unsigned char *row = img->data + (size_t)y * img->stride;
        for (x = 0; x < img->width; x++) {
            /* Position within the period in pixels, 0..period: white on [0, period/2); the
             * signed distance to the nearest edge. */
            double s = (x - cx) * nx + (y - cy) * ny;
            double p = s - period * floor(s / period);
            double h = 0.5 * period;
            double d = p < h ? fmin(p, h - p) : -fmin(p - h, period - p);
            row[x] = (unsigned char)eigcal_pattern_edge_level(d, EIGCAL_PATTERN_GAMMA);
        }
    }
    return 0;
}

void eigcal_pattern_refs_init(struct eigcal_pattern_refs *r)
{
    memset(r, 0, sizeof *r);
}

void eigcal_pattern_refs_free(struct eigcal_pattern_refs *r)
{
    if (r == NULL)
        return;
    free(r->dark);
    free(r->white);
    free(r->mask);
    eigcal_pattern_refs_init(r);
}

/* Copy a grey frame into a packed width*height buffer. */
static int copy_plane(unsigned char **dst, const struct eigcal_img8 *src)
{
    int y;
    size_t n = (size_t)src->width * (size_t)src->height;
    unsigned char *p = *dst;

    if (p == NULL) {
        p = malloc(n);
        if (p == NULL)
            return -ENOMEM;
        *dst = p;
    }
    for (y = 0; y < src->height; y++)
        memcpy(p + (size_t)y * (size_t)src->width, src->data + (size_t)y * src->stride,
               (size_t)src->width);
    return 0;
}

static int grey_ok(const struct eigcal_img8 *f)
{
    return f != NULL && f->data != NULL && f->channels == 1 && f->width > 0 && f->height > 0;
}

int eigcal_pattern_refs_set_dark(struct eigcal_pattern_refs *r, const struct eigcal_img8 *dark)
{
    if (r == NULL || !grey_ok(dark))
        return -EINVAL;
    if (r->dark != NULL && (r->width != dark->width || r->height != dark->height)) {
        eigcal_pattern_refs_free(r);
    }
    r->width = dark->width;
    r->height = dark->height;
    free(r->white);
    free(r->mask);
    r->white = NULL;
    r->mask = NULL;
    r->nmask = 0;
    return copy_plane(&r->dark, dark);
}

int eigcal_pattern_refs_set_white(struct eigcal_pattern_refs *r, const struct eigcal_img8 *white)
{
    size_t i, n;
    int rc;

    if (r == NULL || !grey_ok(white) || r->dark == NULL || white->width != r->width ||
        white->height != r->height)
        return -EINVAL;
    rc = copy_plane(&r->white, white);
    if (rc != 0)
        return rc;
    n = (size_t)r->width * (size_t)r->height;
    if (r->mask == NULL) {
        r->mask = malloc(n);
        if (r->mask == NULL)
            return -ENOMEM;
    }
    r->nmask = 0;
    for (i = 0; i < n; i++) {
        r->mask[i] = (int)r->white[i] - (int)r->dark[i] > EIGCAL_PATTERN_MASK_LEVEL;
        r->nmask += r->mask[i];
    }
    return 0;
}

double eigcal_pattern_lit_fraction(const struct eigcal_pattern_refs *r,
                                   const struct eigcal_img8 *frame)
{
    int x, y;
    size_t lit = 0;

    if (r == NULL || r->dark == NULL || !grey_ok(frame) || frame->width != r->width ||
        frame->height != r->height)
        return 0.0;
    for (y = 0; y < frame->height; y++) {
        const unsigned char *row = frame->data + (size_t)y * frame->stride;
        const unsigned char *d = r->dark + (size_t)y * (size_t)r->width;
        for (x = 0; x < frame->width; x++)
            lit += (int)row[x] - (int)d[x] > EIGCAL_PATTERN_MASK_LEVEL;
    }
    return (double)lit / ((double)frame->width * (double)frame->height);
}

int eigcal_pattern_check(const struct eigcal_pattern_refs *r, const struct eigcal_img8 *frame,
                         int kind, const struct eigcal_img8 *prev)
{
    int x, y;
    size_t hi = 0, lo = 0, changed = 0;

    if (r == NULL || !grey_ok(frame) || r->dark == NULL || frame->width != r->width ||
        frame->height != r->height)
        return -EINVAL;
    if (kind == EIGCAL_PATTERN_WHITE)
        return eigcal_pattern_lit_fraction(r, frame) >= EIGCAL_PATTERN_MIN_SCREEN ? 0 : -EAGAIN;
    if (r->white == NULL || r->mask == NULL || r->nmask == 0)
        return -EINVAL;
    if (prev != NULL && (!grey_ok(prev) || prev->width != r->width || prev->height != r->height))
        return -EINVAL;
    for (y = 0; y < frame->height; y++) {
        const unsigned char *row = frame->data + (size_t)y * frame->stride;
        const unsigned char *pr = prev != NULL ? prev->data + (size_t)y * prev->stride : NULL;
        size_t o = (size_t)y * (size_t)r->width;
        for (x = 0; x < frame->width; x++) {
            int d, w, v;
            if (!r->mask[o + (size_t)x])
                continue;
            d = r->dark[o + (size_t)x];
            w = r->white[o + (size_t)x];
            v = row[x];
            /* Compare in integers: 3 (v - d) against the range (w - d). */
            if (3 * (v - d) > 2 * (w - d))
                hi++;
            else if (3 * (v - d) < (w - d))
                lo++;
            if (kind == EIGCAL_PATTERN_BLACK) {
                changed += 2 * (v - d) > w - d; /* above half way: still lit */
                continue;
            }
            if (pr != NULL && 2 * abs(v - (int)pr[x]) > w - d)
                changed++;
        }
    }
    if (kind == EIGCAL_PATTERN_BLACK)
        return (double)changed <= 0.03 * (double)r->nmask ? 0 : -EAGAIN;
    if (kind != EIGCAL_PATTERN_STRIPES)
        return -EINVAL;
    {
        double fh = (double)hi / (double)r->nmask;
        double fl = (double)lo / (double)r->nmask;
        if (fh < 0.15 || fh > 0.85 || fl < 0.15 || fl > 0.85)
            return -EAGAIN;
        if (prev != NULL && (double)changed < 0.10 * (double)r->nmask)
            return -EAGAIN;
    }
    return 0;
}

double eigcal_pattern_frame_diff(const struct eigcal_pattern_refs *r, const struct eigcal_img8 *a,
                                 const struct eigcal_img8 *b)
{
    int x, y;
    double sum = 0.0;
    size_t n = 0;
    int use_mask;

    if (!grey_ok(a) || !grey_ok(b) || a->width != b->width || a->height != b->height)
        return -1.0;
    use_mask = r != NULL && r->mask != NULL && r->nmask > 0 && r->width == a->width &&
               r->height == a->height;
    for (y = 0; y < a->height; y++) {
        const unsigned char *ra = a->data + (size_t)y * a->stride;
        const unsigned char *rb = b->data + (size_t)y * b->stride;
        const unsigned char *m = use_mask ? r->mask + (size_t)y * (size_t)r->width : NULL;
        for (x = 0; x < a->width; x++) {
            if (m != NULL && !m[x])
                continue;
            sum += abs((int)ra[x] - (int)rb[x]);
            n++;
        }
    }
    return n > 0 ? sum / (double)n : 0.0;
}
