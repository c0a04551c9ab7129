#include "host/calib/plot.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>

#include "host/util/atomic.h"

cairo_t *eigcal_plot_canvas(int w, int h, cairo_surface_t **s)
{
    cairo_t *cr;
    *s = cairo_image_surface_create(CAIRO_FORMAT_RGB24, w, h);
    cr = cairo_create(*s);
    cairo_set_source_rgb(cr, 1.0, 1.0, 1.0);
    cairo_paint(cr);
    return cr;
}

static cairo_status_t to_stream(void *closure, const unsigned char *data, unsigned int length)
{
    return fwrite(data, 1, length, (FILE *)closure) == length ? CAIRO_STATUS_SUCCESS
                                                              : CAIRO_STATUS_WRITE_ERROR;
}

int eigcal_plot_png(cairo_t *cr, cairo_surface_t *s, unsigned char **data, size_t *len, char *err,
                    size_t errlen)
{
    cairo_status_t st = cairo_status(cr);
    char *buf = NULL;
    size_t n = 0;

    *data = NULL;
    *len = 0;
    cairo_destroy(cr);
    if (st == CAIRO_STATUS_SUCCESS) st = cairo_surface_status(s);
    if (st == CAIRO_STATUS_SUCCESS) {
        FILE *f = open_memstream(&buf, &n);
        int bad;
        if (!f) {
            cairo_surface_destroy(s);
            eigcal_set_err(err, errlen, "out of memory");
            return -ENOMEM;
        }
        st = cairo_surface_write_to_png_stream(s, to_stream, f);
        bad = ferror(f);
        if (fclose(f) != 0 || bad) {
            free(buf);
            cairo_surface_destroy(s);
            eigcal_set_err(err, errlen, "out of memory");
            return -ENOMEM;
        }
    }
    cairo_surface_destroy(s);
    if (st != CAIRO_STATUS_SUCCESS) {
        free(buf);
        eigcal_set_err(err, errlen, "cairo: %s", cairo_status_to_string(st));
        return st == CAIRO_STATUS_NO_MEMORY ? -ENOMEM : -EIO;
    }
    *data = (unsigned char *)buf;
    *len = n;
    return 0;
}

void eigcal_plot_ramp(const double stop[5][3], double t, double rgb[3])
{
    double u;
    int i, k;
    if (!(t > 0.0)) t = 0.0;
    if (t > 1.0) t = 1.0;
    u = t * 4.0;
    i = (int)u;
    if (i > 3) i = 3;
    u -= i;
    for (k = 0; k < 3; k++) rgb[k] = stop[i][k] + u * (stop[i + 1][k] - stop[i][k]);
}

void eigcal_plot_cross(cairo_t *cr, double x, double y, double h)
{
    cairo_move_to(cr, x - h, y);
    cairo_line_to(cr, x + h, y);
    cairo_move_to(cr, x, y - h);
    cairo_line_to(cr, x, y + h);
    cairo_stroke(cr);
}
