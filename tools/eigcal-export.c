/*
 * eigcal-export: a calibration as an OpenCV fisheye or ROS equidistant camera (the
 * Kannala-Brandt model fitted to eigcal's r(theta), host/calib/export.h), with the fit error per
 * theta range and where that model stops being valid.
 */
#include "host/io/calib_io.h"
#include "host/util/cli.h"
#include "host/calib/export.h"

#include <stdio.h>
#include <string.h>

#define TOOL "eigcal-export"

static void usage(FILE *out)
{
    fprintf(out,
            "Usage: " TOOL " CALIB.json --format opencv|ros -o OUT.yaml\n"
            "Export a calibration to the Kannala-Brandt (4-coefficient) model other tools use:\n"
            "  theta_d = theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6 + k4 theta^8),\n"
            "  r = fx theta_d,\n"
            "fitted by least squares to eigcal's r(theta) for theta up to min(90 deg, the\n"
            "covered range). Prints the fit error per theta range (0-30, 30-60, 60-90 deg,\n"
            "beyond) and writes the same report as comments into the YAML. The model cannot\n"
            "represent rays at 90 degrees or more: that part of a wider lens is lost.\n"
            "\n"
            "Options:\n"
            "  --format F          opencv  OpenCV FileStorage YAML (%%YAML:1.0, camera_matrix\n"
            "                              and distortion_coefficients as opencv-matrix) for\n"
            "                              cv::fisheye\n"
            "                      ros     ROS camera_info YAML (distortion_model: equidistant,\n"
            "                              D: [k1, k2, k3, k4]) for camera_info_manager\n"
            "  --camera-name NAME  camera_name of the ROS file (default eigcal)\n"
            "  -o OUT.yaml         the output (written atomically)\n"
            "  -h, --help          this help\n"
            "\n"
            "Exit status: 0 success, 1 reading, fitting or writing failed, 2 usage error.\n");
}

int main(int argc, char **argv)
{
    static struct eigcal_calib calib;
    struct eigcal_kb_fit fit;
    const char *calib_path = NULL, *out_path = NULL, *camera_name = NULL;
    char err[1024];
    int i, format = -1, rc;

    for (i = 1; i < argc; i++) {
        const char *a = argv[i];
        const char *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (strcmp(a, "-h") == 0 || strcmp(a, "--help") == 0) {
            usage(stdout);
            return 0;
        } else if (strcmp(a, "--format") == 0) {
            if (v && strcmp(v, "opencv") == 0) format = EIGCAL_EXPORT_OPENCV;
            else if (v && strcmp(v, "ros") == 0) format = EIGCAL_EXPORT_ROS;
            else return eigcal_cli_usage_error(TOOL, "--format must be opencv or ros", v);
            i++;
        } else if (strcmp(a, "--camera-name") == 0) {
            if (!v || !*v) return eigcal_cli_usage_error(TOOL, "--camera-name needs a name", NULL);
            camera_name = v;
            i++;
        } else if (strcmp(a, "-o") == 0) {
            if (!v) return eigcal_cli_usage_error(TOOL, "-o needs a file name", NULL);
            out_path = v;
            i++;
        } else if (a[0] == '-' && a[1] != '\0') {
            return eigcal_cli_usage_error(TOOL, "unknown option", a);
        } else {
            if (calib_path)
                return eigcal_cli_usage_error(TOOL, "more than one calibration file", a);
            calib_path = a;
        }
    }
    if (!calib_path) return eigcal_cli_usage_error(TOOL, "no calibration file given", NULL);
    if (format < 0) return eigcal_cli_usage_error(TOOL, "no --format given (opencv or ros)", NULL);
    if (!out_path) return eigcal_cli_usage_error(TOOL, "no output given (-o OUT.yaml)", NULL);
    if (camera_name && format != EIGCAL_EXPORT_ROS)
        return eigcal_cli_usage_error(TOOL, "--camera-name is for --format ros only", NULL);

    if (eigcal_calib_read(calib_path, &calib, err, sizeof err) != 0) {
        fprintf(stderr, TOOL ": error: %s\n", err);
        return 1;
    }
    rc = eigcal_export_fit_kb(&calib.model, eigcal_export_covered(&calib), &fit);
    if (rc != EIGCAL_OK) {
        fprintf(stderr, TOOL ": error: %s: the Kannala-Brandt fit failed (%s); check the "
                "model in the file\n", calib_path, eigcal_strerror(rc));
        return 1;
    }
    if (eigcal_export_write(out_path, &calib, &fit, format, camera_name, err, sizeof err) != 0) {
        fprintf(stderr, TOOL ": error: %s\n", err);
        return 1;
    }
    eigcal_export_report(stdout, &fit, "");
    printf("wrote %s (%s)\n", out_path,
           format == EIGCAL_EXPORT_OPENCV ? "OpenCV FileStorage YAML, cv::fisheye"
                                          : "ROS camera_info YAML, equidistant");
    return 0;
}
