/*
 * eigcal-export: a calibration in the camera models other tools read, each fitted to eigcal's
 * model: OpenCV fisheye and ROS equidistant (Kannala-Brandt, below 90 degrees;
 * host/calib/export.h) and five models that keep the field beyond 90 degrees (cv::omnidir,
 * double sphere and extended unified for Kalibr and Basalt, OCamCalib, mrcal;
 * host/calib/export_wide.h), with the fit error per theta band and where the export stops
 * being valid.
 */
#include "host/io/calib_io.h"
#include "host/calib/tool.h"
#include "host/util/cli.h"
#include "host/calib/export.h"
#include "host/calib/export_wide.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static const struct {
    const char *name;
    int format;
    const char *what;
} formats[] = {
    { "opencv", EIGCAL_EXPORT_OPENCV, "OpenCV FileStorage YAML, cv::fisheye" },
    { "ros", EIGCAL_EXPORT_ROS, "ROS camera_info YAML, equidistant" },
    { "omnidir", EIGCAL_EXPORT_OMNIDIR, "OpenCV FileStorage YAML, cv::omnidir" },
    { "ds-kalibr", EIGCAL_EXPORT_DS_KALIBR, "Kalibr camchain YAML, camera_model ds" },
    { "ds-basalt", EIGCAL_EXPORT_DS_BASALT, "Basalt calibration JSON, camera_type ds" },
    { "eucm-kalibr", EIGCAL_EXPORT_EUCM_KALIBR, "Kalibr camchain YAML, camera_model eucm" },
    { "eucm-basalt", EIGCAL_EXPORT_EUCM_BASALT, "Basalt calibration JSON, camera_type eucm" },
    { "ocamcalib", EIGCAL_EXPORT_OCAMCALIB, "OCamCalib calib_results.txt" },
    { "mrcal", EIGCAL_EXPORT_MRCAL, "mrcal .cameramodel, LENSMODEL_SPLINED_STEREOGRAPHIC" },
};
#define NFORMATS (int)(sizeof formats / sizeof formats[0])

#define TOOL "eigcal-export"

static void usage(FILE *out)
{
    fprintf(out,
            "Usage: " TOOL " CALIB.json --format F -o OUT\n"
            "Export a calibration to a camera model other tools read, fitted to eigcal's model.\n"
            "Prints the fit error per theta band and the theta beyond which the export is not\n"
            "valid, and writes the same report beside the parameters in the file.\n"
            "\n"
            "Below 90 degrees only (Kannala-Brandt, theta_d = theta (1 + k1 theta^2 + ... +\n"
            "k4 theta^8), r = fx theta_d, fitted to r(theta) up to min(90 deg, covered)):\n"
            "  --format opencv     OpenCV FileStorage YAML for cv::fisheye\n"
            "  --format ros        ROS camera_info YAML (distortion_model: equidistant)\n"
            "The whole valid field (theta up to the calibration's covered theta, all\n"
            "azimuths; principal point kept, fx = fy):\n"
            "  --format omnidir    OpenCV FileStorage YAML for cv::omnidir (camera_matrix,\n"
            "                      distortion_coefficients k1 k2 p1 p2 with p = 0, xi)\n"
            "  --format ds-kalibr  double sphere, Kalibr camchain YAML (intrinsics\n"
            "                      [xi, alpha, fu, fv, pu, pv], distortion_model none)\n"
            "  --format ds-basalt  double sphere, Basalt calibration JSON (camera_type ds)\n"
            "  --format eucm-kalibr, eucm-basalt\n"
            "                      extended unified (intrinsics [alpha, beta, fu, fv, pu, pv])\n"
            "  --format ocamcalib  OCamCalib calib_results.txt (ss, invpol, centre row and\n"
            "                      column from 0, affine 1 0 0, height width)\n"
            "  --format mrcal      mrcal .cameramodel, LENSMODEL_SPLINED_STEREOGRAPHIC_order=3\n"
            "See docs/exports.md for the formulas and the measured errors.\n"
            "\n"
            "Options:\n"
            "  --format F          one of the formats above\n"
            "  --camera-name NAME  camera_name of the ROS file (default eigcal)\n"
            "  --balance B         ROS only: the projection matrix P as\n"
            "                      cv::fisheye::estimateNewCameraMatrixForUndistortRectify\n"
            "                      gives it for balance B in [0, 1] (R = I, same size)\n"
            "  --view-fov DEG      ROS only: P with that horizontal field of view across the\n"
            "                      width, centred (default without either: P = [K | 0])\n"
            "  -o OUT              the output (written atomically); -o - writes it to stdout\n"
            "                      (the report goes to stderr then)\n"
            "  -q, --quiet         no \"wrote\" line (the fit report still prints)\n"
            "  -h, --help          this help\n"
            "  --version           the version\n"
            "\n"
            "Exit status: 0 success, 1 reading, fitting or writing failed, 2 usage error.\n");
}

enum { OPT_FORMAT, OPT_CAMERA_NAME, OPT_OUT, OPT_BALANCE, OPT_VIEW_FOV };

static const struct eigcal_cli_option options[] = {
    {"--format", NULL, 1, OPT_FORMAT, NULL},
    {"--camera-name", NULL, 1, OPT_CAMERA_NAME, "--camera-name needs a name"},
    {"-o", NULL, 1, OPT_OUT, "-o needs a file name"},
    {"--balance", NULL, 1, OPT_BALANCE, NULL},
    {"--view-fov", NULL, 1, OPT_VIEW_FOV, NULL},
    {NULL, NULL, 0, 0, NULL}};

/* The command line. */
struct request {
    const char *calib_path, *out_path, *camera_name;
    int format;
    double balance, view_fov;
};

/* One option into the request (user). */
static int take(void *user, int opt, const char *arg, const char *v)
{
    struct request *q = user;
    int i;
    switch (opt) {
    case OPT_FORMAT:
        for (i = 0; v && i < NFORMATS; i++)
            if (strcmp(v, formats[i].name) == 0) q->format = formats[i].format;
        if (q->format < 0)
            return eigcal_cli_usage_error(TOOL, "--format must be opencv, ros, omnidir, "
                                          "ds-kalibr, ds-basalt, eucm-kalibr, eucm-basalt, "
                                          "ocamcalib or mrcal", v);
        break;
    case OPT_CAMERA_NAME:
        if (eigcal_cli_text(TOOL, arg, v, "a name", &q->camera_name)) return 2;
        break;
    case OPT_OUT:
        q->out_path = v;
        break;
    case OPT_BALANCE:
        if (eigcal_cli_parse_double_range(v, 0.0, 1.0, &q->balance) != 0)
            return eigcal_cli_usage_error(TOOL, "--balance must be a number in [0, 1]", v);
        break;
    case OPT_VIEW_FOV:
        if (eigcal_cli_parse_double(v, &q->view_fov) != 0 || !(q->view_fov > 0.0)
            || !(q->view_fov < 180.0))
            return eigcal_cli_usage_error(TOOL, "--view-fov must be degrees in (0, 180)", v);
        break;
    }
    return 0;
}

int main(int argc, char **argv)
{
    static struct eigcal_calib calib;
    struct eigcal_kb_fit fit;
    struct eigcal_wide_fit *wide;
    struct eigcal_cli cli;
    struct request q = {NULL, NULL, NULL, -1, -1.0, 0.0};
    char err[1024];
    int i, rc;
    FILE *msg = stdout; /* stderr when the output goes to stdout */

    eigcal_cli_init(&cli, TOOL, argc, argv, options, usage);
    eigcal_cli_operands(&cli, &q.calib_path, 1, "more than one calibration file",
                        "no calibration file given");
    if ((rc = eigcal_cli_parse(&cli, take, &q)) >= 0)
        return rc;
    if (q.format < 0) return eigcal_cli_usage_error(TOOL, "no --format given (see --help)", NULL);
    if (!q.out_path) return eigcal_cli_usage_error(TOOL, "no output given (-o OUT)", NULL);
    if (q.camera_name && q.format != EIGCAL_EXPORT_ROS)
        return eigcal_cli_usage_error(TOOL, "--camera-name is for --format ros only", NULL);
    if ((q.balance >= 0.0 || q.view_fov > 0.0) && q.format != EIGCAL_EXPORT_ROS)
        return eigcal_cli_usage_error(TOOL, "--balance and --view-fov are for --format ros "
                                            "only", NULL);
    if (q.balance >= 0.0 && q.view_fov > 0.0)
        return eigcal_cli_usage_error(TOOL, "give --balance or --view-fov, not both", NULL);
    if (strcmp(q.out_path, "-") == 0) msg = stderr;

    if (eigcal_tool_read_calib(TOOL, q.calib_path, &calib) != 0)
        return 1;
    if (eigcal_export_check_model(&calib, err, sizeof err) != 0) {
        fprintf(stderr, TOOL ": error: %s: %s; nothing written\n", q.calib_path, err);
        return 1;
    }
    if (eigcal_export_format_kind(q.format) >= 0) {
        wide = malloc(sizeof *wide);
        if (!wide) {
            fprintf(stderr, TOOL ": error: out of memory\n");
            return 1;
        }
        if (eigcal_export_fit_wide(&calib, eigcal_export_format_kind(q.format), wide, err,
                                   sizeof err) != 0) {
            fprintf(stderr, TOOL ": error: %s: the fit failed: %s\n", q.calib_path, err);
            free(wide);
            return 1;
        }
        if (eigcal_export_wide_write(q.out_path, &calib, wide, q.format, err, sizeof err) != 0) {
            fprintf(stderr, TOOL ": error: %s\n", err);
            free(wide);
            return 1;
        }
        eigcal_wide_report(msg, wide, "");
        free(wide);
        for (i = 0; i < NFORMATS && !cli.quiet; i++)
            if (formats[i].format == q.format)
                fprintf(msg, "wrote %s (%s)\n", q.out_path, formats[i].what);
        return 0;
    }
    rc = eigcal_export_fit_kb(&calib.model, eigcal_export_covered(&calib), &fit, err, sizeof err);
    if (rc != 0) {
        fprintf(stderr, TOOL ": error: %s: %s; check the model in the file\n", q.calib_path, err);
        return 1;
    }
    rc = q.balance >= 0.0 || q.view_fov > 0.0
             ? eigcal_export_ros_projection(&calib, &fit, q.balance < 0.0 ? 0.0 : q.balance,
                                            q.view_fov, err, sizeof err) : 0;
    if (rc < 0) {
        fprintf(stderr, TOOL ": error: %s: %s; nothing written\n", q.calib_path, err);
        return 1;
    }
    if (rc > 0) fprintf(stderr, TOOL ": warning: --balance: %s\n", err);
    if (eigcal_export_write(q.out_path, &calib, &fit, q.format, q.camera_name, err, sizeof err) != 0) {
        fprintf(stderr, TOOL ": error: %s\n", err);
        return 1;
    }
    eigcal_export_report(msg, &fit, "");
    if (fit.P[10] == 1.0)
        fprintf(msg, "projection matrix P: f %.4f px, cx %.4f, cy %.4f (%s)\n", fit.P[0],
                fit.P[2], fit.P[6], q.view_fov > 0.0 ? "--view-fov" : "--balance");
    if (!cli.quiet)
        fprintf(msg, "wrote %s (%s)\n", q.out_path,
           q.format == EIGCAL_EXPORT_OPENCV ? "OpenCV FileStorage YAML, cv::fisheye"
                                          : "ROS camera_info YAML, equidistant");
    return 0;
}
