/*
 * The camera files of rectified views (host/calib/viewcam.h).
 *
 * Why the transpose: struct eigcal_view's R maps a ray of the view frame into the fisheye
 * camera frame (eigcal/view.h), while OpenCV's and ROS's rectification matrix maps the
 * camera frame into the rectified one (x_rect ~ P R X in cv::fisheye::initUndistortRectifyMap
 * and in sensor_msgs/CameraInfo). The panoramas' ranges are over pixel edges, -0.5 and
 * width - 0.5, as eigcal_view_init_perspective counts a field of view.
 */
#include "host/calib/viewcam.h"

#include "host/calib/export.h"
#include "host/util/atomic.h"
#include "host/util/cli.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define VC_PI 3.14159265358979323846
#define VC_PATH_LEN 4200

int eigcal_viewcam_format_from_name(const char *name)
{
    if (name && strcmp(name, "opencv") == 0) return EIGCAL_VIEWCAM_OPENCV;
    if (name && strcmp(name, "ros") == 0) return EIGCAL_VIEWCAM_ROS;
    return -EINVAL;
}

void eigcal_viewcam_path(const char *path, const char *name, int n, char *buf, size_t len)
{
    const char *slash, *dot;
    if (n <= 1) {
        snprintf(buf, len, "%s", path);
        return;
    }
    slash = strrchr(path, '/');
    dot = strrchr(slash ? slash + 1 : path, '.');
    if (dot && dot != (slash ? slash + 1 : path))
        snprintf(buf, len, "%.*s_%s%s", (int)(dot - path), path, name, dot);
    else
        snprintf(buf, len, "%s_%s", path, name);
}

/* A 3x3 or 3x4 matrix as an OpenCV FileStorage node. */
static void put_cv_matrix(FILE *f, const char *key, const double *m, int rows, int cols)
{
    fprintf(f, "%s: !!opencv-matrix\n   rows: %d\n   cols: %d\n   dt: d\n   data: ", key, rows,
            cols);
    eigcal_export_put_list(f, m, rows * cols);
}

/* The same as a ROS camera_info node. */
static void put_ros_matrix(FILE *f, const char *key, const double *m, int rows, int cols)
{
    fprintf(f, "%s:\n  rows: %d\n  cols: %d\n  data: ", key, rows, cols);
    eigcal_export_put_list(f, m, rows * cols);
}

static void put_key_num(FILE *f, const char *key, double v)
{
    fprintf(f, "%s: ", key);
    eigcal_export_put_num(f, v);
    fputc('\n', f);
}

static int view_ok(const struct eigcal_view *v)
{
    int i;
    if (v->kind < 0 || v->kind >= EIGCAL_VIEW_KIND_COUNT || v->width <= 0 || v->height <= 0
        || !(v->focal > 0.0) || !isfinite(v->focal) || !isfinite(v->cx) || !isfinite(v->cy))
        return 0;
    for (i = 0; i < 9; i++)
        if (!isfinite(v->R[i])) return 0;
    return 1;
}

/* The OpenCV FileStorage text of view nv (K, P, Rr as in eigcal_viewcam_format). */
static void put_opencv(FILE *f, const struct eigcal_named_view *nv, const double K[9],
                       const double P[12], const double Rr[9])
{
    const struct eigcal_view *v = &nv->view;
    const double D[5] = { 0, 0, 0, 0, 0 };
    fputs("%YAML:1.0\n---\n", f);
    fprintf(f, "# The %s view \"%s\" of an eigcal rectification (docs/views.md).\n",
            eigcal_view_kind_name(v->kind), nv->name);
    fputs("# rectification_matrix Rr takes a ray X of the fisheye camera frame (X right, "
          "Y down,\n# Z along the optical axis) into the view frame: Xv = Rr X.\n", f);
    if (v->kind == EIGCAL_VIEW_PERSPECTIVE)
        fputs("# The view is a pinhole camera without distortion: pixel ~ K Xv = P [Xv; 1]."
              "\n", f);
    else if (v->kind == EIGCAL_VIEW_CYLINDRICAL)
        fputs("# Xv ~ (sin a, (y - cy) / f, cos a), a = (x - cx) / f: pixel x = cx + f "
              "atan2(Xv0, Xv2),\n# y = cy + f Xv1 / hypot(Xv0, Xv2); f in px per radian. "
              "elevation is positive downwards.\n", f);
    else
        fputs("# Xv = (cos e sin a, sin e, cos e cos a), a = (x - cx) / f, e = (y - cy) / "
              "f: pixel\n# x = cx + f atan2(Xv0, Xv2), y = cy + f asin(Xv1 / |Xv|); f in "
              "px per radian. elevation\n# is positive downwards.\n", f);
    fprintf(f, "view_name: %s\nview_kind: %s\nimage_width: %d\nimage_height: %d\n",
            nv->name, eigcal_view_kind_name(v->kind), v->width, v->height);
    if (v->kind == EIGCAL_VIEW_PERSPECTIVE) {
        put_cv_matrix(f, "camera_matrix", K, 3, 3);
        put_cv_matrix(f, "distortion_coefficients", D, 1, 5);
        put_cv_matrix(f, "rectification_matrix", Rr, 3, 3);
        put_cv_matrix(f, "projection_matrix", P, 3, 4);
        put_key_num(f, "horizontal_fov_deg",
                    2.0 * atan(0.5 * v->width / v->focal) * 180.0 / VC_PI);
    } else {
        double e0 = (-0.5 - v->cy) / v->focal, e1 = (v->height - 0.5 - v->cy) / v->focal;
        if (v->kind == EIGCAL_VIEW_CYLINDRICAL) {
            e0 = atan(e0);
            e1 = atan(e1);
        }
        put_key_num(f, "focal_px_per_rad", v->focal);
        put_key_num(f, "cx", v->cx);
        put_key_num(f, "cy", v->cy);
        put_key_num(f, "azimuth_min_deg", (-0.5 - v->cx) / v->focal * 180.0 / VC_PI);
        put_key_num(f, "azimuth_max_deg", (v->width - 0.5 - v->cx) / v->focal * 180.0 / VC_PI);
        put_key_num(f, "elevation_min_deg", e0 * 180.0 / VC_PI);
        put_key_num(f, "elevation_max_deg", e1 * 180.0 / VC_PI);
        put_cv_matrix(f, "rectification_matrix", Rr, 3, 3);
    }
}

/* The ROS camera_info text of the perspective view nv. */
static void put_ros(FILE *f, const struct eigcal_named_view *nv, const double K[9],
                    const double P[12], const double Rr[9])
{
    const struct eigcal_view *v = &nv->view;
    const double I[9] = { 1, 0, 0, 0, 1, 0, 0, 0, 1 }, D[5] = { 0, 0, 0, 0, 0 };
    fprintf(f, "# ROS camera_info of the rectified perspective view \"%s\" of an eigcal "
            "rectification\n# (docs/views.md): the image is already rectified, so D = 0 "
            "and R = identity.\n# eigcal_rectification_matrix takes a ray of the fisheye "
            "camera frame into this\n# view's frame.\n", nv->name);
    fprintf(f, "image_width: %d\nimage_height: %d\ncamera_name: %s\n", v->width,
            v->height, nv->name);
    put_ros_matrix(f, "camera_matrix", K, 3, 3);
    fputs("distortion_model: plumb_bob\n", f);
    put_ros_matrix(f, "distortion_coefficients", D, 1, 5);
    put_ros_matrix(f, "rectification_matrix", I, 3, 3);
    put_ros_matrix(f, "projection_matrix", P, 3, 4);
    put_ros_matrix(f, "eigcal_rectification_matrix", Rr, 3, 3);
}

int eigcal_viewcam_format(const struct eigcal_named_view *nv, int format, char **text,
                          char *err, size_t errlen)
{
    const struct eigcal_view *v;
    double K[9], P[12], Rr[9];
    char *buf = NULL;
    size_t len = 0;
    FILE *f;
    int i, j, bad = 0;

    if (text) *text = NULL;
    if (!nv || !text || (format != EIGCAL_VIEWCAM_OPENCV && format != EIGCAL_VIEWCAM_ROS)) {
        eigcal_set_err(err, errlen, "bad arguments");
        return -EINVAL;
    }
    v = &nv->view;
    if (!view_ok(v)) {
        eigcal_set_err(err, errlen, "view %s is not valid", nv->name);
        return -EINVAL;
    }
    if (format == EIGCAL_VIEWCAM_ROS && v->kind != EIGCAL_VIEW_PERSPECTIVE) {
        eigcal_set_err(err, errlen, "view %s is %s: a ROS camera_info describes perspective "
                       "views only; use the OpenCV format", nv->name,
                       eigcal_view_kind_name(v->kind));
        return -EINVAL;
    }
    for (i = 0; i < 3; i++)
        for (j = 0; j < 3; j++) Rr[3 * i + j] = v->R[3 * j + i];
    eigcal_export_pinhole(v->focal, v->focal, v->cx, v->cy, K, P);

    f = open_memstream(&buf, &len);
    if (f) {
        (format == EIGCAL_VIEWCAM_OPENCV ? put_opencv : put_ros)(f, nv, K, P, Rr);
        bad = ferror(f) != 0;
        bad |= fclose(f) != 0;
    }
    if (!f || bad) {
        free(buf);
        eigcal_set_err(err, errlen, "out of memory");
        return -ENOMEM;
    }
    *text = buf;
    return 0;
}

/* Remove the files of the first k of n views. */
static void remove_first(const char *path, const struct eigcal_named_view *views, int n, int k)
{
    char p[VC_PATH_LEN];
    int i;
    for (i = 0; i < k; i++) {
        eigcal_viewcam_path(path, views[i].name, n, p, sizeof p);
        remove(p);
    }
}

void eigcal_viewcam_remove(const char *path, const struct eigcal_named_view *views, int n)
{
    if (path && strcmp(path, EIGCAL_ATOMIC_STDOUT) != 0) remove_first(path, views, n, n);
}

int eigcal_viewcam_write(const char *path, const struct eigcal_named_view *views, int n,
                         int format, char *err, size_t errlen)
{
    char *texts[EIGCAL_LUT_MAX_VIEWS];
    char p[VC_PATH_LEN];
    int i, rc = 0, written = 0;

    if (!path || !views || n < 1 || n > EIGCAL_LUT_MAX_VIEWS) {
        eigcal_set_err(err, errlen, "bad arguments");
        return -EINVAL;
    }
    memset(texts, 0, sizeof texts);
    /* every text first: the only failures left are the writes' */
    for (i = 0; i < n && rc == 0; i++)
        rc = eigcal_viewcam_format(&views[i], format, &texts[i], err, errlen);
    for (i = 0; i < n && rc == 0; i++) {
        eigcal_viewcam_path(path, views[i].name, n, p, sizeof p);
        rc = eigcal_atomic_write_buffer(p, texts[i], strlen(texts[i]), err, errlen);
        if (rc == 0) written = i + 1;
    }
    if (rc != 0 && written > 0) remove_first(path, views, n, written);
    for (i = 0; i < n; i++) free(texts[i]);
    return rc;
}

int eigcal_viewcam_cli_option(const char *tool, const char *a, const char *v,
                              struct eigcal_viewcam_request *r)
{
    if (strcmp(a, "--camera-out") == 0) {
        /* Not stdout: the tools print their own lines there, and a file per view. */
        if (strcmp(v, "-") == 0)
            return eigcal_cli_usage_error(tool, "--camera-out needs a file name (the cameras "
                                                "are one file per view, not stdout)", v);
        r->path = v;
        return 0;
    }
    r->format = eigcal_viewcam_format_from_name(v);
    if (r->format < 0)
        return eigcal_cli_usage_error(tool, "--camera-format must be opencv or ros", v);
    return 0;
}

int eigcal_viewcam_cli_check(const char *tool, const struct eigcal_viewcam_request *r,
                             int kind)
{
    if (r->format >= 0 && !r->path)
        return eigcal_cli_usage_error(tool, "--camera-format needs --camera-out FILE", NULL);
    if (r->format == EIGCAL_VIEWCAM_ROS && kind != EIGCAL_VIEW_PERSPECTIVE)
        return eigcal_cli_usage_error(tool, "--camera-format ros describes perspective views "
                                            "only; use opencv for panoramas", NULL);
    return 0;
}

int eigcal_viewcam_cli_write(const char *tool, const struct eigcal_viewcam_request *r,
                             const struct eigcal_named_view *views, int n)
{
    char err[1024];
    if (!r->path) return 0;
    if (eigcal_viewcam_write(r->path, views, n,
                             r->format < 0 ? EIGCAL_VIEWCAM_OPENCV : r->format, err,
                             sizeof err) != 0) {
        fprintf(stderr, "%s: error: %s\n", tool, err);
        return 1;
    }
    return 0;
}
