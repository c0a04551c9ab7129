/*
 * host/util/vec3.h: the 3-vector helpers of the host code (rendering, synthetic lines), so
 * that each file does not write its own. Private to src/host; never installed.
 */
#ifndef EIGCAL_HOST_VEC3_H
#define EIGCAL_HOST_VEC3_H

#include <errno.h>
#include <math.h>

static inline double eigcal_dot3(const double a[3], const double b[3])
{
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

/* c = a x b (c must not alias a or b). */
static inline void eigcal_cross3(const double a[3], const double b[3], double c[3])
{
    c[0] = a[1] * b[2] - a[2] * b[1];
    c[1] = a[2] * b[0] - a[0] * b[2];
    c[2] = a[0] * b[1] - a[1] * b[0];
}

/* a scaled to unit length: 0, or -EINVAL (a left as it was) when its length is 0 or not
 * finite. */
static inline int eigcal_normalize3(double a[3])
{
    double n = sqrt(eigcal_dot3(a, a));

    if (!(n > 0.0) || !isfinite(n))
        return -EINVAL;
    a[0] /= n;
    a[1] /= n;
    a[2] /= n;
    return 0;
}

/* The frame of a screen seen in unit direction u (its centre), turned by roll radians about
 * u: ex, ey orthonormal and perpendicular to u. Before the roll, ex is perpendicular to the
 * y axis (to the x axis when |u_y| > 0.9) and ey = u x ex. Returns 0, or -EINVAL when u is
 * zero, not finite or along the axis used. Shared by the renderer and the fake camera, so
 * that both place a screen alike. */
static inline int eigcal_screen_frame(const double u[3], double roll, double ex[3], double ey[3])
{
    double a[3] = {0.0, 1.0, 0.0}, e0[3], e1[3];
    const double cr = cos(roll), sr = sin(roll);
    int k;

    if (fabs(u[1]) > 0.9) {
        a[0] = 1.0;
        a[1] = 0.0;
    }
    eigcal_cross3(a, u, e0);
    if (eigcal_normalize3(e0) != 0)
        return -EINVAL;
    eigcal_cross3(u, e0, e1);
    for (k = 0; k < 3; k++) {
        ex[k] = cr * e0[k] + sr * e1[k];
        ey[k] = -sr * e0[k] + cr * e1[k];
    }
    return 0;
}

#endif
