/*
 * Coverage of the image circle by line points (host/capture/coverage.h): the feedback
 * eigcal-capture gives after each position.
 */
#include "host/capture/coverage.h"
#include "host/io/png_io.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <string.h>


static const char *const sector_names[EIGCAL_CAPTURE_SECTORS] = {
    "right", "lower right", "bottom", "lower left", "left", "upper left", "top", "upper right"};

const char *eigcal_capture_sector_name(int sector)
{
    return sector >= 0 && sector < EIGCAL_CAPTURE_SECTORS ? sector_names[sector] : "?";
}

void eigcal_capture_cell(int width, int height, double fov, double x, double y, double *theta,
                         int *ring, int *sector)
{
    double cx = 0.5 * (width - 1), cy = 0.5 * (height - 1);
    double rr = hypot(x - cx, y - cy), half = 0.5 * (width < height ? width : height);
    double az = atan2(y - cy, x - cx) * 180.0 / EIGCAL_PI; /* 0 right, 90 down (y is down) */
    *theta = rr / half * 0.5 * fov;
    *ring = (int)(*theta / 15.0);
    if (*ring >= EIGCAL_CAPTURE_RINGS)
        *ring = EIGCAL_CAPTURE_RINGS - 1;
    if (az < 0.0)
        az += 360.0;
    *sector = (int)floor((az + 22.5) / 45.0) % EIGCAL_CAPTURE_SECTORS;
}

void eigcal_capture_coverage_count(const struct eigcal_lineset *ls, double fov,
                                   struct eigcal_capture_coverage *cov)
{
    int i, j, w = ls->width, h = ls->height;
    long best = -1;

    memset(cov->count, 0, sizeof cov->count);
    memset(cov->inside, 0, sizeof cov->inside);
    cov->fov = fov;
    cov->nlines = ls->nlines;
    cov->npoints = ls->npoints;
    cov->next_ring = cov->next_sector = -1;
    cov->next_theta = 0.0;
    for (i = 0; i < ls->npoints; i++) {
        double th;
        int ring, sect;
        eigcal_capture_cell(w, h, fov, ls->xy[2 * i], ls->xy[2 * i + 1], &th, &ring, &sect);
        cov->count[ring][sect]++;
    }
    /* A cell is worth asking for if part of it is in the frame. */
    for (j = 0; j < h; j += 4)
        for (i = 0; i < w; i += 4) {
            double th;
            int ring, sect;
            eigcal_capture_cell(w, h, fov, i, j, &th, &ring, &sect);
            cov->inside[ring][sect] = 1;
        }
    /* The next position: the emptiest cell, the inner rings first among equals (the
     * coverage grows outward from what the screen already reached). */
    for (i = 0; i < EIGCAL_CAPTURE_RINGS; i++)
        for (j = 0; j < EIGCAL_CAPTURE_SECTORS; j++)
            if (cov->inside[i][j] && (best < 0 || cov->count[i][j] < best)) {
                best = cov->count[i][j];
                cov->next_ring = i;
                cov->next_sector = j;
            }
    if (cov->next_ring >= 0)
        cov->next_theta = 15.0 * cov->next_ring + 7.0;
}

int eigcal_capture_coverage_png(const char *path, const struct eigcal_lineset *ls,
                                const struct eigcal_capture_coverage *cov, char *err,
                                size_t errlen)
{
    struct eigcal_img8 img = {0, 0, 0, 0, NULL};
    int x, y, i, rc, w = ls->width, h = ls->height;
    long maxc = 1;

    if (eigcal_img8_alloc(&img, w, h, 3) != 0) {
        snprintf(err, errlen, "out of memory for a %dx%d picture", w, h);
        return -ENOMEM;
    }
    for (i = 0; i < EIGCAL_CAPTURE_RINGS * EIGCAL_CAPTURE_SECTORS; i++)
        if (cov->count[i / EIGCAL_CAPTURE_SECTORS][i % EIGCAL_CAPTURE_SECTORS] > maxc)
            maxc = cov->count[i / EIGCAL_CAPTURE_SECTORS][i % EIGCAL_CAPTURE_SECTORS];
    for (y = 0; y < h; y++)
        for (x = 0; x < w; x++) {
            double th, v;
            int ring, sect, ring2, sect2;
            unsigned char *p = img.data + (size_t)y * img.stride + 3 * (size_t)x;
            eigcal_capture_cell(w, h, cov->fov, x, y, &th, &ring, &sect);
            v = log1p((double)cov->count[ring][sect]) / log1p((double)maxc);
            p[0] = 40;
            p[1] = (unsigned char)(40 + 160 * v);
            p[2] = (unsigned char)(40 + 40 * v);
            /* Cell borders. */
            if (x + 1 < w) {
                eigcal_capture_cell(w, h, cov->fov, x + 1, y, &th, &ring2, &sect2);
                if (ring2 != ring || sect2 != sect)
                    p[0] = p[1] = p[2] = 140;
            }
            if (y + 1 < h) {
                eigcal_capture_cell(w, h, cov->fov, x, y + 1, &th, &ring2, &sect2);
                if (ring2 != ring || sect2 != sect)
                    p[0] = p[1] = p[2] = 140;
            }
        }
    for (i = 0; i < ls->npoints; i++) {
        int px = (int)lrint(ls->xy[2 * i]), py = (int)lrint(ls->xy[2 * i + 1]);
        if (px >= 0 && px < w && py >= 0 && py < h) {
            unsigned char *p = img.data + (size_t)py * img.stride + 3 * (size_t)px;
            p[0] = 255;
            p[1] = 60;
            p[2] = 40;
        }
    }
    rc = eigcal_png_write8(path, &img, err, errlen);
    eigcal_img8_free(&img);
    return rc;
}
