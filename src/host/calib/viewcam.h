/*
 * host/calib/viewcam.h: the camera of a rectified view (eigcal/view.h) as a file other
 * programs read, written by `eigcal-rectify --camera-out` and `eigcal-lut --camera-out`.
 * docs/views.md defines the views and every field.
 *
 * EIGCAL_VIEWCAM_OPENCV (default): an OpenCV FileStorage YAML ("%YAML:1.0") that
 * cv::FileStorage reads. For a perspective view:
 *
 *     camera_matrix            K = [f 0 cx; 0 f cy; 0 0 1]
 *     distortion_coefficients  1x5 zeros (the view is rectified)
 *     rectification_matrix     Rr = R^T, the rotation from the fisheye camera frame to the
 *                              view frame (R of struct eigcal_view maps view -> camera)
 *     projection_matrix        P = [K | 0]
 *     image_width, image_height
 *
 * so that a ray X of the fisheye camera frame appears at pixel ~ K Rr X, and
 * cv::fisheye::initUndistortRectifyMap(K_fisheye, D_fisheye, Rr, K, size, ...) with an
 * `eigcal-export --format opencv` file rebuilds the same view (below 90 degrees).
 * For a cylindrical or equirectangular view: kind, focal_px_per_rad, cx, cy, the angular
 * ranges over the pixel edges (azimuth_min/max_deg; elevation_min/max_deg, positive
 * downwards, towards +Y) and rectification_matrix Rr as above (docs/views.md gives the
 * formulas).
 *
 * EIGCAL_VIEWCAM_ROS: a ROS camera_info YAML (camera_calibration_parsers) for the rectified
 * image itself, perspective views only: distortion_model plumb_bob with D = 0, K, R =
 * identity (the image is already rectified), P = [K | 0]; the view's Rr is written beside
 * them as eigcal_rectification_matrix.
 *
 * One file per view: with several views each goes to PATH with _NAME before the extension
 * of its last component (cam.yaml -> cam_front.yaml, cam_left.yaml; eigcal_viewcam_path).
 * Numbers are written with 17 significant digits.
 *
 *   char err[512];
 *   if (eigcal_viewcam_write("cam.yaml", views, n, EIGCAL_VIEWCAM_OPENCV, err, sizeof err))
 *       ... print err
 *
 * Functions return 0 or a negative errno value with err filled (-EINVAL for a bad view or a
 * ROS file of a panorama, -ENOMEM, or the write's -errno).
 */
#ifndef EIGCAL_HOST_VIEWCAM_H
#define EIGCAL_HOST_VIEWCAM_H

#include <stddef.h>
#include "host/io/lut_io.h"

enum eigcal_viewcam_format {
    EIGCAL_VIEWCAM_OPENCV = 0, /* OpenCV FileStorage YAML */
    EIGCAL_VIEWCAM_ROS = 1     /* ROS camera_info YAML (perspective only) */
};

/* "opencv" or "ros" to the enum value, or -EINVAL. */
int eigcal_viewcam_format_from_name(const char *name);

/* PATH for view NAME of n views: PATH itself when n == 1, else with "_NAME" inserted before
 * the extension of PATH's last component (or appended when it has none). */
void eigcal_viewcam_path(const char *path, const char *name, int n, char *buf, size_t len);

/* The text of one view's file, malloc'ed into *text. */
int eigcal_viewcam_format(const struct eigcal_named_view *v, int format, char **text,
                          char *err, size_t errlen);

/* Write the files of n views (one per view, eigcal_viewcam_path), all or none. */
int eigcal_viewcam_write(const char *path, const struct eigcal_named_view *views, int n,
                         int format, char *err, size_t errlen);

/* Remove the files eigcal_viewcam_write wrote (when a later output of the tool failed). */
void eigcal_viewcam_remove(const char *path, const struct eigcal_named_view *views, int n);

/* ---- The tools' options: --camera-out FILE and --camera-format opencv|ros ---- */

struct eigcal_viewcam_request {
    const char *path; /* --camera-out, NULL: none */
    int format;       /* --camera-format, -1: not given (opencv) */
};

/* The option table entries, both with id ID (see host/util/cli.h). */
#define EIGCAL_VIEWCAM_CLI_OPTIONS(ID)                                                       \
    {"--camera-out", NULL, 1, (ID), "--camera-out needs a file name"},                       \
    {"--camera-format", NULL, 1, (ID), NULL}

/* Take option a (one of the two above) with value v into r. Returns 0, or 2 after printing
 * a usage error. */
int eigcal_viewcam_cli_option(const char *tool, const char *a, const char *v,
                              struct eigcal_viewcam_request *r);

/* After the options, for views of the given kind: 0 when r is consistent, else 2 after a
 * usage error (--camera-format without --camera-out; ros for a panorama). */
int eigcal_viewcam_cli_check(const char *tool, const struct eigcal_viewcam_request *r,
                             int kind);

/* Write r's files for the views (nothing without --camera-out). Returns 0, or 1 after
 * printing "TOOL: error: ..." */
int eigcal_viewcam_cli_write(const char *tool, const struct eigcal_viewcam_request *r,
                             const struct eigcal_named_view *views, int n);

#endif
