/*
 * eigcal/view.h: virtual views of a calibrated fisheye camera (Kanatani 2013, eqs. 44-49).
 *
 * A view is a virtual camera that shares the fisheye camera's centre: for each output pixel
 * (x, y) it gives a unit ray in the fisheye camera frame, and the lens model
 * (eigcal_model_project) turns that ray into the fisheye image point to sample. Three kinds:
 *
 *   EIGCAL_VIEW_PERSPECTIVE   ray ~ R (x - cx, y - cy, focal)                  (eqs. 48-49)
 *   EIGCAL_VIEW_CYLINDRICAL   phi = (x - cx) / focal, ray ~ R (sin phi, (y - cy) / focal, cos phi)
 *   EIGCAL_VIEW_EQUIRECT      phi = (x - cx) / focal, lat = (y - cy) / focal,
 *                             ray = R (cos lat sin phi, sin lat, cos lat cos phi)
 *
 * focal is in pixels (perspective) or pixels per radian (cylindrical, equirectangular).
 * A perspective view cannot hold 180 degrees or more; use the panoramas for that.
 *
 * Frames and pixels: the camera frame has X right, Y down, Z along the optical axis, and
 * output pixels follow the project convention (x right, y down, origin at the centre of the
 * top-left pixel; the default centre is ((width-1)/2, (height-1)/2)). R (row-major, R[3*i+j])
 * maps a ray of the view frame into the camera frame: ray_camera = R ray_view.
 *
 * Rotation (eigcal_view_rotate): R = Ry(yaw) Rx(pitch) Rz(roll), angles in degrees.
 *   yaw   > 0 turns the view to the right (towards +X): front (0,0,1) -> (sin yaw, 0, cos yaw);
 *   pitch > 0 tilts it up (towards -Y):                 front -> (0, -sin pitch, cos pitch);
 *   roll  > 0 turns the virtual camera clockwise about its axis as seen from behind it
 *         (its x axis goes towards +Y), so the scene appears turned counter-clockwise.
 * Named directions (the paper's Fig. 11): front (0,0,0), left (yaw -90), right (yaw +90),
 * up (pitch +90), down (pitch -90).
 *
 * Validity: an output pixel is valid when its ray projects (theta within the lens's valid
 * branch, eigcal_model_limits), its theta is within the optional theta_max (e.g. the range
 * the calibration data covered) and its image point lies in [0, width-1] x [0, height-1] of
 * the source image, so that all four bilinear neighbours exist.
 *
 *   struct eigcal_view v;
 *   struct eigcal_view_bounds b;
 *   double sx, sy;
 *   eigcal_view_init_perspective(&v, 640, 480, 90.0);        90 degrees across the width
 *   eigcal_view_set_direction(&v, EIGCAL_DIR_LEFT);          or eigcal_view_rotate(&v, -90, 0, 0)
 *   eigcal_view_bounds_init(&b, &model, 1280, 800, 0.0);     lens limit and image only
 *   if (eigcal_view_source(&model, &v, &b, 10.0, 20.0, &sx, &sy) == EIGCAL_OK) ... sample (sx, sy)
 *
 * All functions are pure: no heap, no stdio, no globals.
 */
#ifndef EIGCAL_VIEW_H
#define EIGCAL_VIEW_H

#include "eigcal/model.h"
#include "eigcal/status.h"

#ifdef __cplusplus
extern "C" {
#endif

enum eigcal_view_kind {
    EIGCAL_VIEW_PERSPECTIVE = 0,
    EIGCAL_VIEW_CYLINDRICAL = 1,
    EIGCAL_VIEW_EQUIRECT = 2,
    EIGCAL_VIEW_KIND_COUNT = 3
};

/* Named view directions (Fig. 11 of the paper). */
enum eigcal_view_dir {
    EIGCAL_DIR_FRONT = 0,
    EIGCAL_DIR_LEFT = 1,
    EIGCAL_DIR_RIGHT = 2,
    EIGCAL_DIR_UP = 3,
    EIGCAL_DIR_DOWN = 4,
    EIGCAL_DIR_COUNT = 5
};

/* A virtual view: plain value, copy freely. */
struct eigcal_view {
    int kind;          /* enum eigcal_view_kind */
    int width, height; /* output size, px (> 0) */
    double focal;      /* px (perspective) or px per radian (panoramas), > 0 */
    double cx, cy;     /* output pixel of the view axis, px */
    double R[9];       /* view frame -> camera frame, row-major, orthonormal */
};

/* Where the source pixels may come from. Fill with eigcal_view_bounds_init. */
struct eigcal_view_bounds {
    int width, height; /* source (fisheye) image size, px; 0 means no image bound */
    double theta_max;  /* rays with theta above this (radians) are invalid: the smaller of the
                        * lens limit and the optional coverage limit */
    double theta_lens; /* the lens limit alone (eigcal_model_limits), radians */
    double r_lens;     /* its image radius, px: brackets the fast inverse r(theta) */
};

/* "perspective", "cylindrical", "equirect"; NULL for an unknown kind. */
const char *eigcal_view_kind_name(int kind);
/* The enum value for a name above, or -1. Host only: not in the firmware configuration
 * (-DEIGCAL_SMALL, eigcal/eigcal.h). */
int eigcal_view_kind_from_name(const char *name);
/* "front", "left", "right", "up", "down"; NULL for an unknown value. */
const char *eigcal_view_dir_name(int dir);
/* The enum value for a name above, or -1. Host only, as above. */
int eigcal_view_dir_from_name(const char *name);

/* A view of the given kind, size and focal length (see the top for its units), centred,
 * unrotated (R = identity). EIGCAL_EINVAL for an unknown kind, non-positive size or focal,
 * EIGCAL_ENONFINITE for NaN. */
int eigcal_view_init(struct eigcal_view *v, int kind, int width, int height, double focal);
/* A centred perspective view whose horizontal field of view across the whole width (pixel
 * edges, not centres) is fov_deg: focal = (width / 2) / tan(fov / 2). EIGCAL_EINVAL unless
 * 0 < fov_deg < 180. */
int eigcal_view_init_perspective(struct eigcal_view *v, int width, int height, double fov_deg);
/* A centred panorama (EIGCAL_VIEW_CYLINDRICAL or EIGCAL_VIEW_EQUIRECT) whose horizontal
 * field of view across the width is fov_deg: focal = width / fov (px per radian).
 * EIGCAL_EINVAL unless 0 < fov_deg <= 360. */
int eigcal_view_init_panorama(struct eigcal_view *v, int kind, int width, int height,
                              double fov_deg);
/* The focal length giving a horizontal field of view of fov_deg across width for the kind,
 * as the two initialisers above use it; 0 on bad input. */
double eigcal_view_focal_for_fov(int kind, int width, double fov_deg);

/* Set R = Ry(yaw) Rx(pitch) Rz(roll) (degrees; see the top for the signs). Replaces any
 * earlier rotation. EIGCAL_ENONFINITE for NaN. */
int eigcal_view_rotate(struct eigcal_view *v, double yaw_deg, double pitch_deg, double roll_deg);
/* Set R for a named direction. EIGCAL_EINVAL for an unknown direction. */
int eigcal_view_set_direction(struct eigcal_view *v, int dir);
/* The yaw, pitch, roll (degrees) of a named direction; EIGCAL_EINVAL for an unknown one. */
int eigcal_view_dir_angles(int dir, double *yaw_deg, double *pitch_deg, double *roll_deg);

/* The unit ray (camera frame) of output pixel (x, y); x, y may be fractional or outside the
 * view. EIGCAL_EDOMAIN for an equirectangular latitude beyond +-90 degrees,
 * EIGCAL_ENONFINITE for NaN. */
int eigcal_view_ray(const struct eigcal_view *v, double x, double y, double ray[3]);
/* The inverse: the output pixel of a camera-frame direction X (any length > 0).
 * EIGCAL_EDOMAIN when the view cannot show it (behind a perspective view, at the poles of a
 * cylinder, the zero vector). Host only: not in the firmware configuration (-DEIGCAL_SMALL,
 * eigcal/eigcal.h). */
int eigcal_view_pixel(const struct eigcal_view *v, const double X[3], double *x, double *y);

/* Bounds for source images of width x height with model m: theta_max is the lens limit
 * (eigcal_model_limits), lowered to covered_theta_max when 0 < covered_theta_max (radians,
 * the calibration's coverage) is smaller. width = height = 0 disables the image bound.
 * Returns the status of eigcal_model_limits, or EIGCAL_EINVAL for negative sizes. */
int eigcal_view_bounds_init(struct eigcal_view_bounds *b, const struct eigcal_model *m,
                            int width, int height, double covered_theta_max);

/* The fisheye image point (sx, sy) to sample for output pixel (x, y) of view v (eqs. 45, 49):
 * eigcal_model_project of eigcal_view_ray. With bounds the lens is inverted by a bracketed
 * Newton solve on [0, b->r_lens] (agrees with eigcal_model_project to about 1e-12 px, and
 * is far faster: the limit is not searched again). b may be NULL: then only the lens limit
 * applies (computed on each call: slow; prefer bounds made once). Returns EIGCAL_OK for a valid
 * pixel, EIGCAL_EDOMAIN for an invalid one (see Validity above): then (sx, sy) is still the
 * projected point when the ray projects (it may lie outside the image), or (-1, -1) when it
 * does not. Other codes for bad arguments. */
int eigcal_view_source(const struct eigcal_model *m, const struct eigcal_view *v,
                       const struct eigcal_view_bounds *b, double x, double y, double *sx,
                       double *sy);

#ifdef __cplusplus
}
#endif
#endif
