/*
 * host/edges.c: iso-contour edges with subpixel points, chains, and mask morphology.
 *
 * Why the half-level contour and not the peak of the gradient: the parabola through three
 * samples of the gradient magnitude is biased towards the nearer pixel (the "pixel
 * locking" of peak interpolation, up to several hundredths of a pixel for a blur near one
 * pixel), and non-maximum suppression along a quantised direction adds its own error on
 * slanted edges. The blurred step is odd-symmetric about the edge, so the level 0.5 is met
 * exactly on it; linear interpolation of that level between two samples errs only through
 * the third derivative of the profile (below 0.01 px for a total blur of 1.2 px or more).
 * The Gaussian smoothing (sigma 1 px) keeps that true on sharp frames and keeps noise
 * from breaking a contour into loops.
 */
#include "host/extract/edges.h"

#include <errno.h>
#include <float.h>
#include <limits.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

void eigcal_edge_options_default(struct eigcal_edge_options *o)
{
    o->sigma = 1.0;
    o->level = 0.5;
    o->min_gradient = 0.04;
    o->min_length = 20.0;
    o->spacing = 3.0;
    o->max_turn_deg = 30.0;
    o->turn_span = 9.0;
}

void eigcal_chains_init(struct eigcal_chains *c)
{
    memset(c, 0, sizeof *c);
}

void eigcal_chains_free(struct eigcal_chains *c)
{
    if (c == NULL)
        return;
    free(c->xy);
    free(c->start);
    eigcal_chains_init(c);
}

int eigcal_chains_append(struct eigcal_chains *c, int n, const double *xy)
{
    if (n < 0 || (n > 0 && xy == NULL) || n > INT_MAX - c->npoints)
        return -EINVAL;
    if ((size_t)c->nchains + 2 > c->cap_chains) {
        size_t cap = c->cap_chains ? 2 * c->cap_chains : 64;
        int *s = realloc(c->start, cap * sizeof *s);
        if (s == NULL)
            return -ENOMEM;
        c->start = s;
        c->cap_chains = cap;
        if (c->nchains == 0)
            c->start[0] = 0;
    }
    if ((size_t)c->npoints + (size_t)n > c->cap_points) {
        size_t cap = c->cap_points ? 2 * c->cap_points : 1024;
        while (cap < (size_t)c->npoints + (size_t)n)
            cap *= 2;
        double *p = realloc(c->xy, 2 * cap * sizeof *p);
        if (p == NULL)
            return -ENOMEM;
        c->xy = p;
        c->cap_points = cap;
    }
    if (n > 0)
        memcpy(c->xy + 2 * (size_t)c->npoints, xy, 2 * (size_t)n * sizeof *xy);
    c->npoints += n;
    c->nchains++;
    c->start[c->nchains] = c->npoints;
    return 0;
}

/* ---- Gaussian smoothing ---------------------------------------------------------------- */

/* The passes run in blocks of GAUSS_BLOCK pixels, a count the vectoriser of GCC's -O2 takes
 * (its cheap cost model refuses loops of unknown length); each output is still the sum
 * 0 + k[0] p[0] + k[1] p[1] + ... in that order, so the bytes do not change. */
#define GAUSS_BLOCK 8

/* out[x] = sum of k[i] line[x + i], i = 0..2r, for x in [0, w). */
static void gauss_row(const float *restrict line, float *restrict out, int w,
                      const float *restrict k, int r)
{
    int x = 0;
    for (; x + GAUSS_BLOCK <= w; x += GAUSS_BLOCK) {
        float acc[GAUSS_BLOCK];
        for (int j = 0; j < GAUSS_BLOCK; j++)
            acc[j] = 0.0f;
        for (int i = 0; i <= 2 * r; i++) {
            float kk = k[i];
            for (int j = 0; j < GAUSS_BLOCK; j++)
                acc[j] += kk * line[x + i + j];
        }
        for (int j = 0; j < GAUSS_BLOCK; j++)
            out[x + j] = acc[j];
    }
    for (; x < w; x++) {
        float acc = 0.0f;
        for (int i = 0; i <= 2 * r; i++)
            acc += k[i] * line[x + i];
        out[x] = acc;
    }
}

/* out[x] += kk src[x] for x in [0, w). */
static void gauss_acc(float *restrict out, const float *restrict src, float kk, int w)
{
    int x = 0;
    for (; x + GAUSS_BLOCK <= w; x += GAUSS_BLOCK)
        for (int j = 0; j < GAUSS_BLOCK; j++)
            out[x + j] += kk * src[x + j];
    for (; x < w; x++)
        out[x] += kk * src[x];
}

int eigcal_edges_gauss(float *img, int w, int h, double sigma)
{
    if (w <= 0 || h <= 0 || img == NULL)
        return -EINVAL;
    if (!(sigma > 0.0))
        return 0;
    int r = (int)ceil(3.0 * sigma);
    if (r > 64)
        r = 64;
    float k[129];
    double sum = 0.0;
    for (int i = -r; i <= r; i++) {
        double v = exp(-0.5 * (double)(i * i) / (sigma * sigma));
        k[i + r] = (float)v;
        sum += v;
    }
    for (int i = 0; i <= 2 * r; i++)
        k[i] = (float)((double)k[i] / sum);

    size_t n = (size_t)w * (size_t)h;
    int len = (w > h ? w : h) + 2 * r;
    float *line = malloc((size_t)len * sizeof *line);
    float *tmp = malloc(n * sizeof *tmp);
    if (line == NULL || tmp == NULL) {
        free(line);
        free(tmp);
        return -ENOMEM;
    }
    /* Rows: into tmp, through a padded copy of the row (borders replicated). */
    for (int y = 0; y < h; y++) {
        const float *row = img + (size_t)y * (size_t)w;
        for (int i = 0; i < r; i++) {
            line[i] = row[0];
            line[r + w + i] = row[w - 1];
        }
        memcpy(line + r, row, (size_t)w * sizeof *row);
        gauss_row(line, tmp + (size_t)y * (size_t)w, w, k, r);
    }
    /* Columns: accumulate whole rows (cache friendly), from tmp back into img. */
    for (int y = 0; y < h; y++) {
        float *out = img + (size_t)y * (size_t)w;
        for (int x = 0; x < w; x++)
            out[x] = 0.0f;
        for (int i = -r; i <= r; i++) {
            int yy = y + i;
            yy = yy < 0 ? 0 : (yy >= h ? h - 1 : yy);
            gauss_acc(out, tmp + (size_t)yy * (size_t)w, k[i + r], w);
        }
    }
    free(line);
    free(tmp);
    return 0;
}

/* ---- Box maximum / minimum (van Herk / Gil-Werman) ----------------------------------- */

/* out[x] = max (or min) of in[x - r .. x + r] clipped to [0, n). g and hh hold n + 2r. */
static void vhgw_line(const float *in, float *out, int n, int r, int want_max, float *p,
                      float *g, float *hh)
{
    int m = n + 2 * r, k = 2 * r + 1;
    float pad = want_max ? -FLT_MAX : FLT_MAX;
    for (int j = 0; j < m; j++)
        p[j] = (j < r || j >= r + n) ? pad : in[j - r];
    for (int j = 0; j < m; j++) {
        if (j % k == 0)
            g[j] = p[j];
        else
            g[j] = want_max ? fmaxf(g[j - 1], p[j]) : fminf(g[j - 1], p[j]);
    }
    for (int j = m - 1; j >= 0; j--) {
        if (j == m - 1 || j % k == k - 1)
            hh[j] = p[j];
        else
            hh[j] = want_max ? fmaxf(hh[j + 1], p[j]) : fminf(hh[j + 1], p[j]);
    }
    for (int x = 0; x < n; x++)
        out[x] = want_max ? fmaxf(hh[x], g[x + 2 * r]) : fminf(hh[x], g[x + 2 * r]);
}

static int box_filter(const float *in, int w, int h, int r, int want_max, float *out)
{
    int len = (w > h ? w : h);
    size_t plen = (size_t)len + 2 * (size_t)r;
    float *buf = malloc((5 * plen) * sizeof *buf);
    if (buf == NULL)
        return -ENOMEM;
    float *p = buf, *g = buf + plen, *hh = buf + 2 * plen, *col = buf + 3 * plen,
          *colout = buf + 4 * plen;
    for (int y = 0; y < h; y++)
        vhgw_line(in + (size_t)y * (size_t)w, out + (size_t)y * (size_t)w, w, r, want_max, p,
                  g, hh);
    for (int x = 0; x < w; x++) {
        for (int y = 0; y < h; y++)
            col[y] = out[(size_t)y * (size_t)w + (size_t)x];
        vhgw_line(col, colout, h, r, want_max, p, g, hh);
        for (int y = 0; y < h; y++)
            out[(size_t)y * (size_t)w + (size_t)x] = colout[y];
    }
    free(buf);
    return 0;
}

int eigcal_edges_maxmin(const float *in, int w, int h, int r, float *out_max, float *out_min)
{
    if (in == NULL || w <= 0 || h <= 0 || r < 0 || r > 1 << 20)
        return -EINVAL;
    int rc = 0;
    if (out_max != NULL)
        rc = box_filter(in, w, h, r, 1, out_max);
    if (rc == 0 && out_min != NULL)
        rc = box_filter(in, w, h, r, 0, out_min);
    return rc;
}

/* ---- Mask morphology ------------------------------------------------------------------ */

/* The square erosion runs row by row: each pass keeps, per line, the count of inside samples
 * in a row up to the one read, and a sample r behind it stays inside when that count covers
 * its whole window of 2r + 1 (the vertical pass does all columns at once, reading the mask
 * in memory order). Outside the image counts as outside. */
static void erode_row(unsigned char *m, int n, int r)
{
    int cnt = 0;
    for (int j = 0; j < n; j++) {
        cnt = m[j] ? cnt + 1 : 0;
        if (j >= 2 * r)
            m[j - r] = (unsigned char)(cnt >= 2 * r + 1);
    }
    for (int i = 0; i < n && i < r; i++)
        m[i] = 0;
    for (int i = n - r > 0 ? n - r : 0; i < n; i++)
        m[i] = 0;
}

int eigcal_edges_mask_empty(const unsigned char *m, size_t n)
{
    size_t i = 0;
    for (; i + 8 <= n; i += 8) {
        uint64_t v;
        memcpy(&v, m + i, sizeof v);
        if (v != 0)
            return 0;
    }
    for (; i < n; i++)
        if (m[i])
            return 0;
    return 1;
}

int eigcal_edges_erode(unsigned char *mask, int w, int h, int r)
{
    if (mask == NULL || w <= 0 || h <= 0 || r < 0)
        return -EINVAL;
    if (r == 0)
        return 0;
    /* Only the band of rows [y0, y1] holds inside pixels; the empty rows around it stay
     * empty and count as outside, like the image border, so the band alone is eroded. */
    int y0 = 0, y1 = h - 1;
    while (y0 <= y1 && eigcal_edges_mask_empty(mask + (size_t)y0 * (size_t)w, (size_t)w))
        y0++;
    while (y1 >= y0 && eigcal_edges_mask_empty(mask + (size_t)y1 * (size_t)w, (size_t)w))
        y1--;
    if (y0 > y1)
        return 0;
    unsigned char *band = mask + (size_t)y0 * (size_t)w;
    int bh = y1 - y0 + 1;
    int *cnt = calloc((size_t)w, sizeof *cnt);
    if (cnt == NULL)
        return -ENOMEM;
    for (int y = 0; y < bh; y++)
        erode_row(band + (size_t)y * (size_t)w, w, r);
    for (int j = 0; j < bh; j++) {
        const unsigned char *in = band + (size_t)j * (size_t)w;
        int x = 0;
        for (; x + 16 <= w; x += 16)
            for (int k = 0; k < 16; k++)
                cnt[x + k] = in[x + k] ? cnt[x + k] + 1 : 0;
        for (; x < w; x++)
            cnt[x] = in[x] ? cnt[x] + 1 : 0;
        if (j >= 2 * r) {
            unsigned char *out = band + (size_t)(j - r) * (size_t)w;
            for (x = 0; x + 16 <= w; x += 16)
                for (int k = 0; k < 16; k++)
                    out[x + k] = (unsigned char)(cnt[x + k] >= 2 * r + 1);
            for (; x < w; x++)
                out[x] = (unsigned char)(cnt[x] >= 2 * r + 1);
        }
    }
    for (int y = 0; y < bh; y++)
        if (y < r || y >= bh - r)
            memset(band + (size_t)y * (size_t)w, 0, (size_t)w);
    free(cnt);
    return 0;
}

int eigcal_edges_dilate(unsigned char *mask, int w, int h, int r)
{
    if (mask == NULL || w <= 0 || h <= 0 || r < 0)
        return -EINVAL;
    size_t n = (size_t)w * (size_t)h;
    for (size_t i = 0; i < n; i++)
        mask[i] = (unsigned char)!mask[i];
    int rc = eigcal_edges_erode(mask, w, h, r);
    for (size_t i = 0; i < n; i++)
        mask[i] = (unsigned char)!mask[i];
    return rc;
}

/* A run of inside pixels [x0, x1) of one row, and its union-find parent (a run index). */
struct mask_run {
    int x0, x1, parent;
    long area; /* the component's, at its root */
};

static int run_root(struct mask_run *r, int i)
{
    int root = i;
    while (r[root].parent != root)
        root = r[root].parent;
    while (r[i].parent != root) {
        int next = r[i].parent;
        r[i].parent = root;
        i = next;
    }
    return root;
}

/* The components are found on runs, not pixels (a screen mask has a few runs per row): each
 * run is joined to the runs of the row above that share a column with it. */
long eigcal_edges_keep_large(unsigned char *mask, int w, int h, double frac)
{
    if (mask == NULL || w <= 0 || h <= 0)
        return -EINVAL;
    int *row_start = malloc(((size_t)h + 1) * sizeof *row_start);
    size_t nrun = 0;
    if (row_start == NULL)
        return -ENOMEM;
    /* Count the runs of each row first, then fill them in. */
    for (int y = 0; y < h; y++) {
        const unsigned char *m = mask + (size_t)y * (size_t)w;
        row_start[y] = nrun < (size_t)INT_MAX ? (int)nrun : INT_MAX;
        for (int x = 0; x < w; x++)
            nrun += m[x] && (x == 0 || !m[x - 1]);
    }
    struct mask_run *run = nrun < (size_t)INT_MAX ? malloc((nrun ? nrun : 1) * sizeof *run) : NULL;
    if (run == NULL) {
        free(row_start);
        return -ENOMEM;
    }
    nrun = 0;
    for (int y = 0; y < h; y++) {
        const unsigned char *m = mask + (size_t)y * (size_t)w;
        for (int x = 0; x < w;) {
            if (!m[x]) {
                x++;
                continue;
            }
            int x0 = x;
            while (x < w && m[x])
                x++;
            run[nrun].x0 = x0;
            run[nrun].x1 = x;
            run[nrun].parent = (int)nrun;
            run[nrun].area = 0;
            nrun++;
        }
    }
    row_start[h] = (int)nrun;
    for (int y = 1; y < h; y++) {
        int a = row_start[y - 1], ae = row_start[y], b = row_start[y], be = row_start[y + 1];
        while (a < ae && b < be) {
            if (run[a].x1 > run[b].x0 && run[b].x1 > run[a].x0) {
                int ra = run_root(run, a), rb = run_root(run, b);
                if (ra != rb)
                    run[ra > rb ? ra : rb].parent = ra < rb ? ra : rb;
            }
            if (run[a].x1 < run[b].x1)
                a++;
            else
                b++;
        }
    }
    long best = 0, kept = 0;
    for (size_t i = 0; i < nrun; i++)
        run[run_root(run, (int)i)].area += run[i].x1 - run[i].x0;
    for (size_t i = 0; i < nrun; i++)
        if (run[i].parent == (int)i && run[i].area > best)
            best = run[i].area;
    for (int y = 0; y < h; y++)
        for (int i = row_start[y]; i < row_start[y + 1]; i++) {
            if ((double)run[run_root(run, i)].area >= frac * (double)best)
                kept += run[i].x1 - run[i].x0;
            else
                memset(mask + (size_t)y * (size_t)w + (size_t)run[i].x0, 0,
                       (size_t)(run[i].x1 - run[i].x0));
        }
    free(run);
    free(row_start);
    return kept;
}

/* ---- Contour tracing -------------------------------------------------------------------- */

struct crossing {
    double x, y;
    int link[2];
};

struct tracer {
    struct crossing *c;
    size_t n, cap;
};

static int add_crossing(struct tracer *t, double x, double y)
{
    if (t->n == t->cap) {
        size_t cap = t->cap ? 2 * t->cap : 4096;
        struct crossing *p = realloc(t->c, cap * sizeof *p);
        if (p == NULL)
            return -3;
        t->c = p;
        t->cap = cap;
    }
    if (t->n >= (size_t)INT_MAX)
        return -3;
    t->c[t->n].x = x;
    t->c[t->n].y = y;
    t->c[t->n].link[0] = t->c[t->n].link[1] = -1;
    return (int)t->n++;
}

static void link_pair(struct tracer *t, int a, int b)
{
    if (a < 0 || b < 0 || a == b)
        return;
    struct crossing *ca = &t->c[a], *cb = &t->c[b];
    if (ca->link[0] < 0)
        ca->link[0] = b;
    else if (ca->link[1] < 0)
        ca->link[1] = b;
    if (cb->link[0] < 0)
        cb->link[0] = a;
    else if (cb->link[1] < 0)
        cb->link[1] = a;
}

/* |grad| by central differences at pixel (x, y), clamped to the image. */
static void grad_at(const float *s, int w, int h, int x, int y, double *gx, double *gy)
{
    int x0 = x > 0 ? x - 1 : x, x1 = x < w - 1 ? x + 1 : x;
    int y0 = y > 0 ? y - 1 : y, y1 = y < h - 1 ? y + 1 : y;
    size_t row = (size_t)y * (size_t)w;
    *gx = ((double)s[row + (size_t)x1] - (double)s[row + (size_t)x0]) / (double)(x1 - x0 > 0 ? x1 - x0 : 1);
    *gy = ((double)s[(size_t)y1 * (size_t)w + (size_t)x] - (double)s[(size_t)y0 * (size_t)w + (size_t)x]) /
          (double)(y1 - y0 > 0 ? y1 - y0 : 1);
}

/* The crossing of the level on the grid edge from pixel (x0, y0) to its neighbour (x1, y1),
 * -1 (no crossing there or a weak gradient) or -3 (no memory). */
static int edge_crossing(struct tracer *t, const float *s, int w, int h, int x0, int y0, int x1,
                         int y1, double level, double gmin2, struct eigcal_edge_stats *st)
{
    double v0 = (double)s[(size_t)y0 * (size_t)w + (size_t)x0];
    double v1 = (double)s[(size_t)y1 * (size_t)w + (size_t)x1];
    if ((v0 >= level) == (v1 >= level))
        return -1;
    double tt = (level - v0) / (v1 - v0);
    double gx0, gy0, gx1, gy1;
    grad_at(s, w, h, x0, y0, &gx0, &gy0);
    grad_at(s, w, h, x1, y1, &gx1, &gy1);
    double gx = gx0 + tt * (gx1 - gx0), gy = gy0 + tt * (gy1 - gy0);
    if (gx * gx + gy * gy < gmin2) {
        st->weak++;
        return -1;
    }
    st->points++;
    return add_crossing(t, (double)x0 + tt * (double)(x1 - x0), (double)y0 + tt * (double)(y1 - y0));
}

/* Arc length of a polyline of n points. */
static double arc_length(const double *p, int n)
{
    double L = 0.0;
    for (int i = 1; i < n; i++)
        L += hypot(p[2 * i] - p[2 * i - 2], p[2 * i + 1] - p[2 * i - 1]);
    return L;
}

/* Resample the polyline p (n points, length L > 0) at nseg + 1 evenly spaced points into q. */
static void resample(const double *p, int n, double L, int nseg, double *q)
{
    double step = L / (double)nseg, acc = 0.0;
    int seg = 0;
    double seglen = n > 1 ? hypot(p[2] - p[0], p[3] - p[1]) : 0.0;
    q[0] = p[0];
    q[1] = p[1];
    for (int k = 1; k < nseg; k++) {
        double target = step * (double)k;
        while (seg < n - 2 && acc + seglen < target) {
            acc += seglen;
            seg++;
            seglen = hypot(p[2 * seg + 2] - p[2 * seg], p[2 * seg + 3] - p[2 * seg + 1]);
        }
        double u = seglen > 0.0 ? (target - acc) / seglen : 0.0;
        u = u < 0.0 ? 0.0 : (u > 1.0 ? 1.0 : u);
        q[2 * k] = p[2 * seg] + u * (p[2 * seg + 2] - p[2 * seg]);
        q[2 * k + 1] = p[2 * seg + 1] + u * (p[2 * seg + 3] - p[2 * seg + 1]);
    }
    q[2 * nseg] = p[2 * (n - 1)];
    q[2 * nseg + 1] = p[2 * (n - 1) + 1];
}

/* Append the evenly spaced piece q[a..b] if long enough. */
static int emit_piece(const double *q, int a, int b, double step, const struct eigcal_edge_options *o,
                      struct eigcal_chains *out, struct eigcal_edge_stats *st)
{
    int n = b - a + 1;
    if (n < 3 || (double)(n - 1) * step < o->min_length) {
        st->short_dropped++;
        return 0;
    }
    if (eigcal_chains_append(out, n, q + 2 * a) != 0)
        return -ENOMEM;
    st->kept++;
    st->samples += n;
    return 0;
}

/* Length filter, resampling and splitting at sharp turns of one traced chain. */
static int finish_chain(const double *p, int n, const struct eigcal_edge_options *o,
                        double **qbuf, size_t *qcap, struct eigcal_chains *out,
                        struct eigcal_edge_stats *st)
{
    double L = arc_length(p, n);
    if (n < 2 || L < o->min_length) {
        st->short_dropped++;
        return 0;
    }
    int nseg = (int)floor(L / o->spacing + 0.5);
    if (nseg < 2)
        nseg = 2;
    if ((size_t)nseg + 1 > *qcap) {
        size_t cap = (size_t)nseg + 1;
        double *q = realloc(*qbuf, 2 * cap * sizeof *q);
        if (q == NULL)
            return -ENOMEM;
        *qbuf = q;
        *qcap = cap;
    }
    double *q = *qbuf;
    resample(p, n, L, nseg, q);
    double step = L / (double)nseg;
    int m = nseg + 1;
    int k = (int)floor(o->turn_span / step + 0.5);
    if (k < 1)
        k = 1;
    /* Around a corner the smoothing rounds the contour over about 2 sigma: drop that. */
    int drop = (int)ceil((2.0 * o->sigma + 1.0) / step);
    double cos_thr = cos(o->max_turn_deg * 3.14159265358979323846 / 180.0);
    int a = 0;
    int i = k;
    while (i < m - k) {
        double ax = q[2 * i] - q[2 * (i - k)], ay = q[2 * i + 1] - q[2 * (i - k) + 1];
        double bx = q[2 * (i + k)] - q[2 * i], by = q[2 * (i + k) + 1] - q[2 * i + 1];
        double na = hypot(ax, ay), nb = hypot(bx, by);
        double c = (na > 0.0 && nb > 0.0) ? (ax * bx + ay * by) / (na * nb) : 1.0;
        if (c >= cos_thr) {
            i++;
            continue;
        }
        /* A run of sharp turns: split at its sharpest point. */
        int best = i;
        double bestc = c;
        while (i < m - k) {
            ax = q[2 * i] - q[2 * (i - k)];
            ay = q[2 * i + 1] - q[2 * (i - k) + 1];
            bx = q[2 * (i + k)] - q[2 * i];
            by = q[2 * (i + k) + 1] - q[2 * i + 1];
            na = hypot(ax, ay);
            nb = hypot(bx, by);
            c = (na > 0.0 && nb > 0.0) ? (ax * bx + ay * by) / (na * nb) : 1.0;
            if (c >= cos_thr)
                break;
            if (c < bestc) {
                bestc = c;
                best = i;
            }
            i++;
        }
        st->corner_splits++;
        if (best - drop > a && emit_piece(q, a, best - drop, step, o, out, st) != 0)
            return -ENOMEM;
        a = best + drop;
        if (i < a)
            i = a;
        if (i < k)
            i = k;
    }
    if (a < m - 1 && emit_piece(q, a, m - 1, step, o, out, st) != 0)
        return -ENOMEM;
    return 0;
}

int eigcal_edges_find(const float *img, int w, int h, const unsigned char *mask,
                      const struct eigcal_edge_options *o, struct eigcal_chains *out,
                      struct eigcal_edge_stats *stats)
{
    if (img == NULL || o == NULL || out == NULL || w < 3 || h < 3 ||
        (size_t)w * (size_t)h > (size_t)INT_MAX / 2 || !(o->spacing > 0.0) ||
        !(o->min_length >= 0.0) || !(o->sigma >= 0.0) || !isfinite(o->level) ||
        !(o->turn_span > 0.0))
        return -EINVAL;
    struct eigcal_edge_stats st;
    memset(&st, 0, sizeof st);
    size_t n = (size_t)w * (size_t)h;
    float *s = malloc(n * sizeof *s);
    int *hid = malloc(n * sizeof *hid); /* crossing on the edge (x,y)-(x+1,y) */
    int *vid = malloc(n * sizeof *vid); /* crossing on the edge (x,y)-(x,y+1) */
    unsigned char *in = malloc(n);
    struct tracer t = {NULL, 0, 0};
    double *pbuf = NULL, *qbuf = NULL;
    size_t pcap = 0, qcap = 0;
    int rc = -ENOMEM;
    if (s == NULL || hid == NULL || vid == NULL || in == NULL)
        goto done;
    memcpy(s, img, n * sizeof *s);
    if (eigcal_edges_gauss(s, w, h, o->sigma) != 0)
        goto done;
    /* The usable pixels: the mask without the image's outer frame (central differences). */
    for (int y = 0; y < h; y++)
        for (int x = 0; x < w; x++) {
            size_t i = (size_t)y * (size_t)w + (size_t)x;
            in[i] = (unsigned char)((mask == NULL || mask[i]) && x > 0 && y > 0 && x < w - 1 &&
                                    y < h - 1 && isfinite(s[i]));
        }
    double gmin2 = o->min_gradient * o->min_gradient;
    for (int y = 0; y < h; y++)
        for (int x = 0; x < w; x++) {
            size_t i = (size_t)y * (size_t)w + (size_t)x;
            hid[i] = vid[i] = -1;
            if (!in[i])
                continue;
            if (x + 1 < w && in[i + 1]) {
                hid[i] = edge_crossing(&t, s, w, h, x, y, x + 1, y, o->level, gmin2, &st);
                if (hid[i] < -1)
                    goto done;
            }
            if (y + 1 < h && in[i + (size_t)w]) {
                vid[i] = edge_crossing(&t, s, w, h, x, y, x, y + 1, o->level, gmin2, &st);
                if (vid[i] < -1)
                    goto done;
            }
        }
    /* Marching squares: link the crossings of each cell whose four corners are usable. */
    for (int y = 0; y + 1 < h; y++)
        for (int x = 0; x + 1 < w; x++) {
            size_t a = (size_t)y * (size_t)w + (size_t)x, b = a + 1, d = a + (size_t)w, c = d + 1;
            if (!in[a] || !in[b] || !in[c] || !in[d])
                continue;
            int ba = (double)s[a] >= o->level, bb = (double)s[b] >= o->level;
            int bc = (double)s[c] >= o->level, bd = (double)s[d] >= o->level;
            int code = ba | bb << 1 | bc << 2 | bd << 3;
            if (code == 0 || code == 15)
                continue;
            int top = (ba != bb) ? hid[a] : -2, right = (bb != bc) ? vid[b] : -2;
            int bottom = (bc != bd) ? hid[d] : -2, left = (bd != ba) ? vid[a] : -2;
            if (code == 5 || code == 10) {
                double mid = 0.25 * ((double)s[a] + (double)s[b] + (double)s[c] + (double)s[d]);
                if ((mid >= o->level) == ba) {
                    link_pair(&t, top, right);
                    link_pair(&t, bottom, left);
                } else {
                    link_pair(&t, top, left);
                    link_pair(&t, right, bottom);
                }
                continue;
            }
            int e[2], k = 0;
            int all[4] = {top, right, bottom, left};
            for (int j = 0; j < 4; j++)
                if (all[j] != -2 && k < 2)
                    e[k++] = all[j];
            if (k == 2)
                link_pair(&t, e[0], e[1]);
        }
    /* Walk open chains from their ends, then mark the closed loops. */
    unsigned char *seen = calloc(t.n ? t.n : 1, 1);
    if (seen == NULL)
        goto done;
    for (int pass = 0; pass < 2; pass++)
        for (size_t i0 = 0; i0 < t.n; i0++) {
            struct crossing *c0 = &t.c[i0];
            int deg = (c0->link[0] >= 0) + (c0->link[1] >= 0);
            if (seen[i0] || deg == 0 || (pass == 0 && deg != 1))
                continue;
            int np = 0, prev = -1, cur = (int)i0;
            while (cur >= 0 && !seen[cur]) {
                seen[cur] = 1;
                if ((size_t)np + 1 > pcap) {
                    size_t cap = pcap ? 2 * pcap : 1024;
                    double *p = realloc(pbuf, 2 * cap * sizeof *p);
                    if (p == NULL) {
                        free(seen);
                        goto done;
                    }
                    pbuf = p;
                    pcap = cap;
                }
                pbuf[2 * np] = t.c[cur].x;
                pbuf[2 * np + 1] = t.c[cur].y;
                np++;
                int next = t.c[cur].link[0] == prev ? t.c[cur].link[1] : t.c[cur].link[0];
                prev = cur;
                cur = next;
            }
            if (pass == 1) {
                st.closed++;
                continue;
            }
            st.chains++;
            if (finish_chain(pbuf, np, o, &qbuf, &qcap, out, &st) != 0) {
                free(seen);
                goto done;
            }
        }
    free(seen);
    rc = 0;
done:
    if (stats != NULL) {
        stats->points += st.points;
        stats->weak += st.weak;
        stats->chains += st.chains;
        stats->closed += st.closed;
        stats->short_dropped += st.short_dropped;
        stats->corner_splits += st.corner_splits;
        stats->kept += st.kept;
        stats->samples += st.samples;
    }
    free(s);
    free(hid);
    free(vid);
    free(in);
    free(t.c);
    free(pbuf);
    free(qbuf);
    return rc;
}
