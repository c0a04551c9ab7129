/*
 * Private to src/host/calib (report.c, validate_report.c): the canvas both reports draw on
 * and its encoding as PNG bytes.
 *
 *   cairo_surface_t *s;
 *   cairo_t *cr = eigcal_plot_canvas(900, 600, &s);
 *   ... draw ...
 *   rc = eigcal_plot_png(cr, s, &data, &len, err, errlen);    (destroys cr and s)
 */
#ifndef EIGCAL_HOST_PLOT_H
#define EIGCAL_HOST_PLOT_H

#include <stddef.h>

#include <cairo.h>

/* A w x h RGB24 surface in *s painted white, and a context drawing on it. */
cairo_t *eigcal_plot_canvas(int w, int h, cairo_surface_t **s);

/* Check the drawing (the context's and the surface's status) and encode the surface as PNG
 * into a malloc'ed *data of *len bytes (free with free()); destroys cr and s either way.
 * Returns 0, or -ENOMEM (no memory, cairo's or ours) or -EIO (another cairo error) with err
 * filled ("cairo: REASON" or "out of memory") and *data NULL. */
int eigcal_plot_png(cairo_t *cr, cairo_surface_t *s, unsigned char **data, size_t *len, char *err,
                    size_t errlen);

/* The colour at t in [0, 1] (clamped) of a scale through five evenly spaced stops, linear
 * between them. */
void eigcal_plot_ramp(const double stop[5][3], double t, double rgb[3]);

/* A "+" of half-width h at (x, y), stroked in the current colour and width. */
void eigcal_plot_cross(cairo_t *cr, double x, double y, double h);

#endif
