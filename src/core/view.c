/*
 * Virtual views (Kanatani 2013, section 8, eqs. 44-49).
 *
 * The paper builds a perspective view by sending each output pixel (xb, yb) to the sphere
 * point R (xb, yb, fbar) / |.| (eq. 49, R = the virtual camera rotation) and projecting it
 * with the lens (eqs. 44-45). The same holds for any view that assigns a ray to each pixel,
 * which is how the cylindrical and equirectangular panoramas are added here.
 *
 * eigcal_model_project recomputes the lens limit on every call (a scan of the branch), far
 * too slow for a per-pixel map; with bounds made once, eigcal_view_source instead solves the
 * lens polynomial P(rho) = f h(theta) / f0 by the model's own bracketed Newton iteration in
 * [0, r_lens] (eigcal_model_radius_in; P is increasing there by construction of the limit),
 * which gives the same point.
 */
#include <math.h>
#include <string.h>

#include "eigcal/view.h"
#include "core/model_internal.h"
#include "core/view_internal.h"

#define DEG (EIGCAL_PI / 180.0)

static const char *const kind_names[EIGCAL_VIEW_KIND_COUNT] = {
    "perspective", "cylindrical", "equirect"
};
static const char *const dir_names[EIGCAL_DIR_COUNT] = {
    "front", "left", "right", "up", "down"
};
/* yaw, pitch, roll per named direction, in degrees (whole numbers: exact as doubles) */
static const signed char dir_angles[EIGCAL_DIR_COUNT][3] = {
    { 0, 0, 0 }, { -90, 0, 0 }, { 90, 0, 0 }, { 0, 90, 0 }, { 0, -90, 0 }
};

#ifndef EIGCAL_SMALL /* the parsers of names, for the host tools (see eigcal/eigcal.h) */
static int str_eq(const char *a, const char *b)
{
    return a && b && strcmp(a, b) == 0;
}

/* The index of name in names[0..n), or -1. */
static int name_index(const char *const *names, int n, const char *name)
{
    int i;
    for (i = 0; i < n; i++)
        if (str_eq(name, names[i])) return i;
    return -1;
}

int eigcal_view_kind_from_name(const char *name)
{
    return name_index(kind_names, EIGCAL_VIEW_KIND_COUNT, name);
}

int eigcal_view_dir_from_name(const char *name)
{
    return name_index(dir_names, EIGCAL_DIR_COUNT, name);
}
#endif /* !EIGCAL_SMALL */

const char *eigcal_view_kind_name(int kind)
{
    return kind >= 0 && kind < EIGCAL_VIEW_KIND_COUNT ? kind_names[kind] : NULL;
}

const char *eigcal_view_dir_name(int dir)
{
    return dir >= 0 && dir < EIGCAL_DIR_COUNT ? dir_names[dir] : NULL;
}

static void identity3(double R[9])
{
    int i;
    for (i = 0; i < 9; i++) R[i] = (i % 4 == 0) ? 1.0 : 0.0;
}

int eigcal_view_init(struct eigcal_view *v, int kind, int width, int height, double focal)
{
    if (!v) return EIGCAL_EINVAL;
    if (!isfinite(focal)) return EIGCAL_ENONFINITE;
    if (kind < 0 || kind >= EIGCAL_VIEW_KIND_COUNT || width <= 0 || height <= 0 || !(focal > 0.0))
        return EIGCAL_EINVAL;
    v->kind = kind;
    v->width = width;
    v->height = height;
    v->focal = focal;
    v->cx = 0.5 * (double)(width - 1);
    v->cy = 0.5 * (double)(height - 1);
    identity3(v->R);
    return EIGCAL_OK;
}

double eigcal_view_focal_for_fov(int kind, int width, double fov_deg)
{
    if (width <= 0 || !isfinite(fov_deg) || !(fov_deg > 0.0)) return 0.0;
    if (kind == EIGCAL_VIEW_PERSPECTIVE) {
        if (!(fov_deg < 180.0)) return 0.0;
        return 0.5 * (double)width / tan(0.5 * fov_deg * DEG);
    }
    if (kind == EIGCAL_VIEW_CYLINDRICAL || kind == EIGCAL_VIEW_EQUIRECT) {
        if (fov_deg > 360.0) return 0.0;
        return (double)width / (fov_deg * DEG);
    }
    return 0.0;
}

int eigcal_view_init_perspective(struct eigcal_view *v, int width, int height, double fov_deg)
{
    double f;
    if (!isfinite(fov_deg)) return EIGCAL_ENONFINITE;
    f = eigcal_view_focal_for_fov(EIGCAL_VIEW_PERSPECTIVE, width, fov_deg);
    if (!(f > 0.0)) return EIGCAL_EINVAL;
    return eigcal_view_init(v, EIGCAL_VIEW_PERSPECTIVE, width, height, f);
}

int eigcal_view_init_panorama(struct eigcal_view *v, int kind, int width, int height,
                              double fov_deg)
{
    double f;
    if (!isfinite(fov_deg)) return EIGCAL_ENONFINITE;
    if (kind != EIGCAL_VIEW_CYLINDRICAL && kind != EIGCAL_VIEW_EQUIRECT) return EIGCAL_EINVAL;
    f = eigcal_view_focal_for_fov(kind, width, fov_deg);
    if (!(f > 0.0)) return EIGCAL_EINVAL;
    return eigcal_view_init(v, kind, width, height, f);
}

static void mat_mul(const double A[9], const double B[9], double C[9])
{
    int i, j;
    for (i = 0; i < 3; i++)
        for (j = 0; j < 3; j++)
            C[3 * i + j] = A[3 * i] * B[j] + A[3 * i + 1] * B[3 + j] + A[3 * i + 2] * B[6 + j];
}

/* The rotation by deg about coordinate axis a (0 = x, 1 = y, 2 = z), right-handed: with
 * (p, q) the next two axes in cyclic order, R_pp = R_qq = cos, R_pq = -sin, R_qp = sin. */
static void axis_rotation(int a, double deg, double R[9])
{
    const int p = (a + 1) % 3, q = (a + 2) % 3;
    const double c = cos(deg * DEG), s = sin(deg * DEG);
    identity3(R);
    R[3 * p + p] = c;
    R[3 * p + q] = -s;
    R[3 * q + p] = s;
    R[3 * q + q] = c;
}

int eigcal_view_rotate(struct eigcal_view *v, double yaw_deg, double pitch_deg, double roll_deg)
{
    double Ry[9], Rx[9], Rz[9], T[9];
    if (!v) return EIGCAL_EINVAL;
    if (!isfinite(yaw_deg) || !isfinite(pitch_deg) || !isfinite(roll_deg))
        return EIGCAL_ENONFINITE;
    /* Ry (0,0,1) = (sin yaw, 0, cos yaw): turns right. Rx (0,0,1) = (0, -sin p, cos p): up
     * (Y points down). Rz (1,0,0) = (cos r, sin r, 0): the view's x axis tilts downwards. */
    axis_rotation(1, yaw_deg, Ry);
    axis_rotation(0, pitch_deg, Rx);
    axis_rotation(2, roll_deg, Rz);
    mat_mul(Ry, Rx, T);
    mat_mul(T, Rz, v->R);
    return EIGCAL_OK;
}

int eigcal_view_dir_angles(int dir, double *yaw_deg, double *pitch_deg, double *roll_deg)
{
    if (dir < 0 || dir >= EIGCAL_DIR_COUNT) return EIGCAL_EINVAL;
    if (yaw_deg) *yaw_deg = dir_angles[dir][0];
    if (pitch_deg) *pitch_deg = dir_angles[dir][1];
    if (roll_deg) *roll_deg = dir_angles[dir][2];
    return EIGCAL_OK;
}

int eigcal_view_set_direction(struct eigcal_view *v, int dir)
{
    if (dir < 0 || dir >= EIGCAL_DIR_COUNT) return EIGCAL_EINVAL;
    return eigcal_view_rotate(v, dir_angles[dir][0], dir_angles[dir][1], dir_angles[dir][2]);
}

int eigcal_view_ray(const struct eigcal_view *v, double x, double y, double ray[3])
{
    double d[3], n, a, b;
    if (!isfinite(x) || !isfinite(y)) return EIGCAL_ENONFINITE;
    a = (x - v->cx) / v->focal;
    b = (y - v->cy) / v->focal;
    switch (v->kind) {
    case EIGCAL_VIEW_PERSPECTIVE: /* eq. 48: (xb, yb, fbar) scaled by 1/fbar */
        d[0] = a;
        d[1] = b;
        d[2] = 1.0;
        break;
    case EIGCAL_VIEW_CYLINDRICAL:
        d[0] = sin(a);
        d[1] = b;
        d[2] = cos(a);
        break;
    case EIGCAL_VIEW_EQUIRECT:
        if (fabs(b) > 0.5 * EIGCAL_PI + 1e-12) return EIGCAL_EDOMAIN;
        d[0] = cos(b) * sin(a);
        d[1] = sin(b);
        d[2] = cos(b) * cos(a);
        break;
    default:
        return EIGCAL_EINVAL;
    }
    n = sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    d[0] /= n;
    d[1] /= n;
    d[2] /= n;
    /* eq. 49: the ray of the rotated camera in the original camera frame */
    ray[0] = v->R[0] * d[0] + v->R[1] * d[1] + v->R[2] * d[2];
    ray[1] = v->R[3] * d[0] + v->R[4] * d[1] + v->R[5] * d[2];
    ray[2] = v->R[6] * d[0] + v->R[7] * d[1] + v->R[8] * d[2];
    return EIGCAL_OK;
}

#ifndef EIGCAL_SMALL /* the inverse of eigcal_view_ray, for the host (see eigcal/eigcal.h) */
int eigcal_view_pixel(const struct eigcal_view *v, const double X[3], double *x, double *y)
{
    double d[3], n, q;
    if (!isfinite(X[0]) || !isfinite(X[1]) || !isfinite(X[2])) return EIGCAL_ENONFINITE;
    /* R is orthonormal: the view-frame direction is R^T X */
    d[0] = v->R[0] * X[0] + v->R[3] * X[1] + v->R[6] * X[2];
    d[1] = v->R[1] * X[0] + v->R[4] * X[1] + v->R[7] * X[2];
    d[2] = v->R[2] * X[0] + v->R[5] * X[1] + v->R[8] * X[2];
    n = sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    if (!(n > 0.0)) return EIGCAL_EDOMAIN;
    switch (v->kind) {
    case EIGCAL_VIEW_PERSPECTIVE:
        if (!(d[2] > 0.0)) return EIGCAL_EDOMAIN;
        *x = v->cx + v->focal * d[0] / d[2];
        *y = v->cy + v->focal * d[1] / d[2];
        return EIGCAL_OK;
    case EIGCAL_VIEW_CYLINDRICAL:
        q = sqrt(d[0] * d[0] + d[2] * d[2]);
        if (!(q > 0.0)) return EIGCAL_EDOMAIN;
        *x = v->cx + v->focal * atan2(d[0], d[2]);
        *y = v->cy + v->focal * d[1] / q;
        return EIGCAL_OK;
    case EIGCAL_VIEW_EQUIRECT:
        *x = v->cx + v->focal * atan2(d[0], d[2]);
        *y = v->cy + v->focal * asin(d[1] / n);
        return EIGCAL_OK;
    default:
        return EIGCAL_EINVAL;
    }
}
#endif /* !EIGCAL_SMALL */

int eigcal_view_bounds_init(struct eigcal_view_bounds *b, const struct eigcal_model *m,
                            int width, int height, double covered_theta_max)
{
    double t, r;
    int rc;
    if (!b || !m || width < 0 || height < 0) return EIGCAL_EINVAL;
    rc = eigcal_model_limits(m, &t, &r);
    if (rc) return rc;
    b->width = width;
    b->height = height;
    b->theta_lens = t;
    b->r_lens = r;
    b->theta_max = t;
    if (isfinite(covered_theta_max) && covered_theta_max > 0.0 && covered_theta_max < t)
        b->theta_max = covered_theta_max;
    return EIGCAL_OK;
}

/* The image point of unit ray X with theta clipped to the lens limit (a continuous
 * extension past the edge of the valid branch); *theta gets the unclipped angle. */
static void project_clipped(const struct eigcal_model *m, const struct eigcal_view_bounds *b,
                            const double X[3], double *theta, double *sx, double *sy)
{
    const double q = sqrt(X[0] * X[0] + X[1] * X[1]);
    double t = atan2(q, X[2]), r;
    *theta = t;
    if (q == 0.0) {
        /* on the axis; straight behind the camera the direction is arbitrary: take +x */
        r = t > 0.0 ? (t > b->theta_lens ? b->r_lens : eigcal_model_radius_in(m, t, b->r_lens)) : 0.0;
        *sx = m->u0 + r;
        *sy = m->v0;
        return;
    }
    if (t >= b->theta_lens) {
        /* past the lens limit, continued along the tangent of r(theta) (slope 0 at a branch
         * end): the mesh nodes out there then join the valid part smoothly, which keeps
         * interpolation next to the limit accurate (a cubic mesh overshoots at a kink) */
        const double h = 1e-4;
        const double slope = (b->r_lens - eigcal_model_radius_in(m, b->theta_lens - h, b->r_lens)) / h;
        r = b->r_lens + (slope > 0.0 ? slope : 0.0) * (t - b->theta_lens);
    } else {
        r = eigcal_model_radius_in(m, t, b->r_lens);
    }
    *sx = m->u0 + r * X[0] / q;
    *sy = m->v0 + r * X[1] / q;
}

int eigcal_view_source_ext(const struct eigcal_model *m, const struct eigcal_view *v,
                           const struct eigcal_view_bounds *b, double x, double y, double *sx,
                           double *sy)
{
    double ray[3], theta;
    int rc = eigcal_view_ray(v, x, y, ray);
    if (rc) return rc;
    project_clipped(m, b, ray, &theta, sx, sy);
    if (!isfinite(*sx) || !isfinite(*sy)) return EIGCAL_ENONFINITE;
    if (theta > b->theta_max) return EIGCAL_EDOMAIN;
    if (b->width > 0 && b->height > 0
        && !(*sx >= 0.0 && *sx <= (double)(b->width - 1) && *sy >= 0.0
             && *sy <= (double)(b->height - 1)))
        return EIGCAL_EDOMAIN;
    return EIGCAL_OK;
}

int eigcal_view_source(const struct eigcal_model *m, const struct eigcal_view *v,
                       const struct eigcal_view_bounds *b, double x, double y, double *sx,
                       double *sy)
{
    struct eigcal_view_bounds own;
    double ray[3], theta, q;
    int rc;
    if (!m || !v || !sx || !sy) return EIGCAL_EINVAL;
    if (!b) {
        rc = eigcal_view_bounds_init(&own, m, 0, 0, 0.0);
        if (rc) return rc;
        b = &own;
    }
    rc = eigcal_view_ray(v, x, y, ray);
    if (rc == EIGCAL_EDOMAIN) {
        *sx = -1.0;
        *sy = -1.0;
    }
    if (rc) return rc;
    q = sqrt(ray[0] * ray[0] + ray[1] * ray[1]);
    theta = atan2(q, ray[2]);
    if (theta > b->theta_lens) {
        *sx = -1.0;
        *sy = -1.0;
        return EIGCAL_EDOMAIN;
    }
    return eigcal_view_source_ext(m, v, b, x, y, sx, sy);
}
