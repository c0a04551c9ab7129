/*
 * eigcal-rectify: perspective (or panoramic) views of a fisheye PNG through a calibration,
 * with virtual rotations (Kanatani 2013, section 8, Fig. 11). Exact map, bilinear, rounded.
 */
#include "eigcal/remap.h"
#include "eigcal/view.h"
#include "host/io/calib_io.h"
#include "host/util/cli.h"
#include "host/io/lut_io.h"
#include "host/io/png_io.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define TOOL "eigcal-rectify"

static void usage(FILE *out)
{
    fprintf(out,
            "Usage: " TOOL " [options] CALIB.json IN.png OUT.png\n"
            "Rectify a fisheye image into perspective views (or panoramas) through the lens\n"
            "of a calibration file, by the exact map and bilinear interpolation. Grey and\n"
            "colour PNGs are kept as they are (alpha is dropped).\n"
            "\n"
            "Views:\n"
            "  --view LIST            named views, comma-separated: front, left, right, up,\n"
            "                         down (default front). With several views each goes to\n"
            "                         OUT with a suffix: out.png -> out_front.png,\n"
            "                         out_left.png, ...\n"
            "  --yaw DEG, --pitch DEG, --roll DEG\n"
            "                         one explicit rotation instead (yaw > 0 turns right,\n"
            "                         pitch > 0 up, roll > 0 clockwise); written to OUT\n"
            "  --projection KIND      perspective (default), cylindrical or equirect\n"
            "  --size WxH             output size (default: the input size)\n"
            "  --fov DEG              horizontal field of view (default 90; 180 for panoramas)\n"
            "  --focal PX             focal length instead (px, or px per radian)\n"
            "  --covered-only         also blank rays beyond the theta range the calibration\n"
            "                         data covered (needs the file's coverage section)\n"
            "  --fill V               grey level of invalid pixels (default 0)\n"
            "  --grey                 convert the input to grey first\n"
            "  -h, --help             this help\n"
            "\n"
            "Pixels whose ray falls outside the image or beyond the lens model's valid range\n"
            "are filled, not extrapolated.\n"
            "Exit status: 0 success, 1 reading, rectifying or writing failed, 2 usage error.\n");
}

/* OUT with _NAME before its .png extension (or at the end). */
static void suffixed(const char *out, const char *name, char *buf, size_t len)
{
    size_t n = strlen(out);
    if (n >= 4 && strcmp(out + n - 4, ".png") == 0)
        snprintf(buf, len, "%.*s_%s.png", (int)(n - 4), out, name);
    else
        snprintf(buf, len, "%s_%s", out, name);
}

int main(int argc, char **argv)
{
    static struct eigcal_calib calib;
    struct eigcal_view_request req;
    struct eigcal_named_view views[EIGCAL_LUT_MAX_VIEWS];
    struct eigcal_view_bounds bounds;
    struct eigcal_img8 in, out;
    const char *pos[3];
    char err[1024];
    double covered = 0.0, fill = 0.0;
    int npos = 0, i, nviews, covered_only = 0, grey = 0, rc;

    memset(&req, 0, sizeof req);
    req.kind = EIGCAL_VIEW_PERSPECTIVE;
    for (i = 1; i < argc; i++) {
        const char *a = argv[i];
        const char *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (strcmp(a, "-h") == 0 || strcmp(a, "--help") == 0) {
            usage(stdout);
            return 0;
        } else if ((rc = eigcal_cli_view_option(TOOL, a, v, &req)) != 0) {
            if (rc == 2) return 2;
            i++;
        } else if (strcmp(a, "--fill") == 0) {
            if (eigcal_cli_parse_double(v, &fill) || fill < 0.0 || fill > 255.0
                || fill != floor(fill))
                return eigcal_cli_usage_error(TOOL, "--fill must be an integer 0..255", v);
            i++;
        } else if (strcmp(a, "--covered-only") == 0) {
            covered_only = 1;
        } else if (strcmp(a, "--grey") == 0 || strcmp(a, "--gray") == 0) {
            grey = 1;
        } else if (a[0] == '-' && a[1] != '\0') {
            return eigcal_cli_usage_error(TOOL, "unknown option", a);
        } else {
            if (npos == 3) return eigcal_cli_usage_error(TOOL, "too many arguments", a);
            pos[npos++] = a;
        }
    }
    if (npos != 3) return eigcal_cli_usage_error(TOOL, "expected CALIB.json IN.png OUT.png", NULL);
    if (eigcal_cli_view_check(TOOL, &req) != 0)
        return 2;

    if (eigcal_calib_read(pos[0], &calib, err, sizeof err) != 0) {
        fprintf(stderr, TOOL ": error: %s\n", err);
        return 1;
    }
    if (covered_only && eigcal_cli_covered_theta(TOOL, &calib, pos[0], &covered) != 0)
        return 1;
    if (eigcal_png_read8(pos[1], grey ? 1 : 0, &in, err, sizeof err) != 0) {
        fprintf(stderr, TOOL ": error: %s\n", err);
        return 1;
    }
    if (in.width != calib.width || in.height != calib.height) {
        fprintf(stderr, TOOL ": error: %s is %dx%d but %s was calibrated for %dx%d; rectify "
                        "images of the calibrated camera at its full resolution\n", pos[1],
                in.width, in.height, pos[0], calib.width, calib.height);
        eigcal_img8_free(&in);
        return 1;
    }
    nviews = eigcal_view_request_build(&req, in.width, in.height, views, EIGCAL_LUT_MAX_VIEWS,
                                       err, sizeof err);
    if (nviews < 0) {
        eigcal_img8_free(&in);
        return eigcal_cli_usage_error(TOOL, err, NULL);
    }
    rc = eigcal_view_bounds_init(&bounds, &calib.model, in.width, in.height, covered);
    if (rc) {
        fprintf(stderr, TOOL ": error: %s: the lens model has no valid range (%s)\n", pos[0],
                eigcal_strerror(rc));
        eigcal_img8_free(&in);
        return 1;
    }
    for (i = 0; i < nviews; i++) {
        char path[4096];
        struct eigcal_image8 s, d;
        const struct eigcal_view *v = &views[i].view;
        if (eigcal_img8_alloc(&out, v->width, v->height, in.channels) != 0) {
            fprintf(stderr, TOOL ": error: no memory for a %dx%d view\n", v->width, v->height);
            eigcal_img8_free(&in);
            return 1;
        }
        s.width = in.width;
        s.height = in.height;
        s.channels = in.channels;
        s.stride = (ptrdiff_t)in.stride;
        s.data = in.data;
        d.width = out.width;
        d.height = out.height;
        d.channels = out.channels;
        d.stride = (ptrdiff_t)out.stride;
        d.data = out.data;
        rc = eigcal_remap_exact_u8(&calib.model, v, &bounds, &s, &d, (uint8_t)fill);
        if (rc) {
            fprintf(stderr, TOOL ": error: view %s: %s\n", views[i].name, eigcal_strerror(rc));
            eigcal_img8_free(&out);
            eigcal_img8_free(&in);
            return 1;
        }
        if (nviews > 1) suffixed(pos[2], views[i].name, path, sizeof path);
        else snprintf(path, sizeof path, "%s", pos[2]);
        if (eigcal_png_write8(path, &out, err, sizeof err) != 0) {
            fprintf(stderr, TOOL ": error: %s\n", err);
            eigcal_img8_free(&out);
            eigcal_img8_free(&in);
            return 1;
        }
        printf("%s: view %s, %s %dx%d, focal %.2f px\n", path, views[i].name,
               eigcal_view_kind_name(v->kind), v->width, v->height, v->focal);
        eigcal_img8_free(&out);
    }
    eigcal_img8_free(&in);
    return 0;
}
