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

#endif
