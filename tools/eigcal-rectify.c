/*
 * eigcal-rectify: perspective (or panoramic) views of a fisheye PNG through a calibration,
 * with virtual rotations (Kanatani 2013, section 8, Fig. 11). Exact map, bilinear, rounded.
 */
#include "eigcal/remap.h"
#include "eigcal/view.h"
#include "host/calib/viewcam.h"
#include "host/capture/jpeg_write.h"
#include "host/io/calib_io.h"
#include "host/util/atomic.h"
#include "host/calib/tool.h"
#include "host/util/cli.h"
#include "host/io/lut_check.h"
#include "host/io/lut_io.h"
#include "host/io/png_io.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>

#define TOOL "eigcal-rectify"

static void usage(FILE *out)
{
    fprintf(out,
            "Usage: " TOOL " [options] CALIB.json IN.png OUT.png|OUT.jpg\n"
            "Rectify a fisheye image into perspective views (or panoramas) through the lens\n"
            "of a calibration file, by the exact map and bilinear interpolation. Grey stays\n"
            "grey and colour colour (alpha is dropped); the output has 8 bits per sample\n"
            "(16-bit PNGs are reduced to 8 bits, round(v / 257)). OUT ending in .png is a\n"
            "PNG, in .jpg or .jpeg a JPEG; other names are refused.\n"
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
            "  --quality Q            JPEG quality 1..100 (default 90; JPEG outputs only)\n"
            "  --camera-out FILE      also write each view's camera (K, R, P, size; the\n"
            "                         panoramas' focal, centre and ranges) as YAML, one file\n"
            "                         per view with the suffixes above (docs/views.md)\n"
            "  --camera-format F      opencv (FileStorage YAML, default) or ros (camera_info,\n"
            "                         perspective views only)\n"
            "  --max-bytes N          memory budget of the input and all views together,\n"
            "                         checked before the views are allocated (default 512M;\n"
            "                         K, M, G suffixes)\n"
            "  -q, --quiet            accepted by every tool (this one prints only its results)\n"
            "  -h, --help             this help\n"
            "  --version              the version\n"
            "\n"
            "Pixels whose ray falls outside the image or beyond the lens model's valid range\n"
            "are filled, not extrapolated. Several views are all or nothing: when one fails, none\n"
            "of the files is written.\n"
            "Exit status: 0 success, 1 reading, rectifying or writing failed, 2 usage error.\n");
}

#define PATH_LEN 4096

/* 1 for a JPEG output name, 0 for a PNG one, -1 for any other. */
static int out_kind(const char *out)
{
    const char *slash = strrchr(out, '/'), *dot = strrchr(slash ? slash + 1 : out, '.');
    if (dot && strcasecmp(dot, ".png") == 0) return 0;
    if (dot && (strcasecmp(dot, ".jpg") == 0 || strcasecmp(dot, ".jpeg") == 0)) return 1;
    return -1;
}

/* Whether the input (width x height of the given channels) and the nviews views fit the
 * memory budget, and no output name is a directory: 1, or 0 with the message printed. */
static int within_budget(int width, int height, int channels,
                         const struct eigcal_named_view *views, int nviews, const char *out,
                         size_t max_bytes)
{
    char path[PATH_LEN];
    size_t need = (size_t)width * (size_t)height * (size_t)channels;
    for (int i = 0; i < nviews; i++) {
        struct stat st;
        const struct eigcal_view *v = &views[i].view;
        size_t bytes = (size_t)v->width * (size_t)v->height * (size_t)channels;
        eigcal_viewcam_path(out, views[i].name, nviews, path, sizeof path);
        if (stat(path, &st) == 0 && S_ISDIR(st.st_mode)) {
            fprintf(stderr, TOOL ": error: %s is a directory; give another output name\n", path);
            return 0;
        }
        need = need > (size_t)-1 - bytes ? (size_t)-1 : need + bytes;
    }
    if (need > max_bytes) {
        fprintf(stderr, TOOL ": error: the input and %d view%s of %dx%d take %zu bytes, more "
                        "than the memory budget of %zu bytes (--max-bytes); use a smaller "
                        "--size, fewer views, or raise --max-bytes\n", nviews,
                nviews > 1 ? "s" : "", views[0].view.width, views[0].view.height, need,
                max_bytes);
        return 0;
    }
    return 1;
}

/* Render every view of in into memory, write them to temporary files beside their outputs,
 * and rename them only when all are written. Returns the exit status (0 or 1, with the
 * message printed). */
static int render_and_write(const struct eigcal_calib *calib, const struct eigcal_img8 *in,
                            const struct eigcal_named_view *views, int nviews,
                            const struct eigcal_view_bounds *bounds, const char *out,
                            uint8_t fill, int quality)
{
    static char paths[EIGCAL_LUT_MAX_VIEWS][PATH_LEN], tmps[EIGCAL_LUT_MAX_VIEWS][PATH_LEN + 16];
    struct eigcal_img8 imgs[EIGCAL_LUT_MAX_VIEWS];
    char err[1024];
    int i, k, status = 1, ntmp = 0, done = 0;
    memset(imgs, 0, sizeof imgs);
    for (i = 0; i < nviews; i++)
        eigcal_viewcam_path(out, views[i].name, nviews, paths[i], sizeof paths[i]);
    for (i = 0; i < nviews; i++) {
        struct eigcal_image8 s, d;
        const struct eigcal_view *v = &views[i].view;
        int rc;
        if (eigcal_img8_alloc(&imgs[i], v->width, v->height, in->channels) != 0) {
            fprintf(stderr, TOOL ": error: no memory for a %dx%d view\n", v->width, v->height);
            goto out;
        }
        s = eigcal_img8_view(in);
        d = eigcal_img8_view(&imgs[i]);
        rc = eigcal_remap_exact_u8(&calib->model, v, bounds, &s, &d, fill);
        if (rc) {
            fprintf(stderr, TOOL ": error: view %s: %s\n", views[i].name, eigcal_strerror(rc));
            goto out;
        }
    }
    for (i = 0; i < nviews; i++) {
        FILE *f = eigcal_atomic_open(paths[i], tmps[i], sizeof tmps[i]);
        if (!f) {
            fprintf(stderr, TOOL ": error: %s: cannot create: %s\n", paths[i], strerror(errno));
            goto out;
        }
        fclose(f);
        ntmp = i + 1;
        if ((out_kind(out) ? eigcal_jpeg_write8(tmps[i], &imgs[i], quality, err, sizeof err)
                           : eigcal_png_write8(tmps[i], &imgs[i], err, sizeof err)) != 0) {
            fprintf(stderr, TOOL ": error: %s: %s\n", paths[i], err);
            goto out;
        }
    }
    for (i = 0; i < nviews; i++) {
        if (rename(tmps[i], paths[i]) != 0) {
            fprintf(stderr, TOOL ": error: %s: %s\n", paths[i], strerror(errno));
            for (k = 0; k < done; k++) remove(paths[k]);
            goto out;
        }
        done = i + 1;
    }
    for (i = 0; i < nviews; i++)
        printf("%s: view %s, %s %dx%d, focal %.2f px%s, cx %.2f, cy %.2f\n", paths[i],
               views[i].name, eigcal_view_kind_name(views[i].view.kind), views[i].view.width,
               views[i].view.height, views[i].view.focal,
               views[i].view.kind == EIGCAL_VIEW_PERSPECTIVE ? "" : " per radian",
               views[i].view.cx, views[i].view.cy);
    status = 0;
out:
    for (k = done; k < ntmp; k++) remove(tmps[k]);
    for (i = 0; i < nviews; i++) eigcal_img8_free(&imgs[i]);
    return status;
}

enum { OPT_VIEW, OPT_FILL, OPT_MAX_BYTES, OPT_COVERED_ONLY, OPT_GREY, OPT_QUALITY,
       OPT_CAMERA };

static const struct eigcal_cli_option options[] = {
    EIGCAL_CLI_VIEW_OPTIONS(OPT_VIEW),
    {"--fill", NULL, 1, OPT_FILL, NULL},
    {"--max-bytes", NULL, 1, OPT_MAX_BYTES, NULL},
    {"--covered-only", NULL, 0, OPT_COVERED_ONLY, NULL},
    {"--grey", "--gray", 0, OPT_GREY, NULL},
    {"--quality", NULL, 1, OPT_QUALITY, NULL},
    EIGCAL_VIEWCAM_CLI_OPTIONS(OPT_CAMERA),
    {NULL, NULL, 0, 0, NULL}};

/* The command line. */
struct request {
    struct eigcal_view_request req;
    const char *pos[3];
    int fill, quality;
    size_t max_bytes;
    int covered_only, grey;
    struct eigcal_viewcam_request cam;
};

/* One option into the request (user). */
static int take(void *user, int i, const char *arg, const char *v)
{
    struct request *q = user;
    const struct eigcal_cli_number numbers[] = {
        {OPT_FILL, 0.0, 255.0, NULL, &q->fill, "--fill must be an integer 0..255", 0},
        {OPT_QUALITY, 1.0, 100.0, NULL, &q->quality, "--quality must be an integer 1..100",
         EIGCAL_CLI_STRICT},
        {0, 0.0, 0.0, NULL, NULL, NULL, 0}};
    if (i == OPT_VIEW)
        return eigcal_cli_view_option(TOOL, arg, v, &q->req) == 2 ? 2 : 0;
    if (i == OPT_MAX_BYTES)
        return eigcal_tool_max_bytes(TOOL, v, &q->max_bytes) ? 2 : 0;
    if (i == OPT_CAMERA)
        return eigcal_viewcam_cli_option(TOOL, arg, v, &q->cam) != 0 ? 2 : 0;
    q->covered_only |= i == OPT_COVERED_ONLY;
    q->grey |= i == OPT_GREY;
    return eigcal_cli_number_option(TOOL, numbers, i, v) == 2 ? 2 : 0;
}

int main(int argc, char **argv)
{
    static struct eigcal_calib calib;
    struct eigcal_named_view views[EIGCAL_LUT_MAX_VIEWS];
    struct eigcal_view_bounds bounds;
    struct eigcal_img8 in;
    struct request q = {.pos = {NULL, NULL, NULL}, .fill = 0,
                        .max_bytes = EIGCAL_LUT_DEFAULT_MAX_BYTES, .covered_only = 0,
                        .grey = 0, .quality = -1, .cam = {NULL, -1}};
    char err[1024];
    double covered = 0.0;
    int nviews, rc, status, iw, ih, colour;
    struct eigcal_cli cli;

    q.req.kind = EIGCAL_VIEW_PERSPECTIVE;
    eigcal_cli_init(&cli, TOOL, argc, argv, options, usage);
    eigcal_cli_operands(&cli, q.pos, 3, "too many arguments", "expected CALIB.json IN.png OUT.png");
    if ((rc = eigcal_cli_parse(&cli, take, &q)) >= 0)
        return rc;
    if (eigcal_cli_view_check(TOOL, &q.req) != 0)
        return 2;
    if (out_kind(q.pos[2]) < 0)
        return eigcal_cli_usage_error(TOOL, "OUT must end in .png, .jpg or .jpeg", q.pos[2]);
    if (q.quality >= 0 && out_kind(q.pos[2]) != 1)
        return eigcal_cli_usage_error(TOOL, "--quality is for JPEG outputs (.jpg, .jpeg)", NULL);
    if (eigcal_viewcam_cli_check(TOOL, &q.cam, q.req.kind) != 0)
        return 2;

    if (eigcal_tool_read_calib(TOOL, q.pos[0], &calib) != 0)
        return 1;
    if (q.covered_only && eigcal_cli_covered_theta(TOOL, &calib, q.pos[0], &covered) != 0)
        return 1;
    /* The input's size and the memory budget from its header, before it is decoded. */
    if (eigcal_png_size(q.pos[1], &iw, &ih, &colour, err, sizeof err) != 0) {
        fprintf(stderr, TOOL ": error: %s\n", err);
        return 1;
    }
    if (iw != calib.width || ih != calib.height) {
        fprintf(stderr, TOOL ": error: %s is %dx%d but %s was calibrated for %dx%d; rectify "
                        "images of the calibrated camera at its full resolution\n", q.pos[1],
                iw, ih, q.pos[0], calib.width, calib.height);
        return 1;
    }
    nviews = eigcal_view_request_build(&q.req, iw, ih, views, EIGCAL_LUT_MAX_VIEWS, err,
                                       sizeof err);
    if (nviews < 0)
        return eigcal_cli_usage_error(TOOL, err, NULL);
    if (!within_budget(iw, ih, q.grey || !colour ? 1 : 3, views, nviews, q.pos[2], q.max_bytes))
        return 1;
    if (eigcal_png_read8(q.pos[1], q.grey ? 1 : 0, &in, err, sizeof err) != 0) {
        fprintf(stderr, TOOL ": error: %s\n", err);
        return 1;
    }
    rc = eigcal_view_bounds_init(&bounds, &calib.model, in.width, in.height, covered);
    if (rc) {
        fprintf(stderr, TOOL ": error: %s: the lens model has no valid range (%s)\n", q.pos[0],
                eigcal_strerror(rc));
        eigcal_img8_free(&in);
        return 1;
    }
    /* all views are rendered, then written under temporary names, then renamed: a failure
     * anywhere leaves none of them */
    if (eigcal_viewcam_cli_write(TOOL, &q.cam, views, nviews) != 0) {
        eigcal_img8_free(&in);
        return 1;
    }
    status = render_and_write(&calib, &in, views, nviews, &bounds, q.pos[2], (uint8_t)q.fill,
                              q.quality < 0 ? EIGCAL_JPEG_DEFAULT_QUALITY : q.quality);
    if (status != 0 && q.cam.path) eigcal_viewcam_remove(q.cam.path, views, nviews);
    eigcal_img8_free(&in);
    return status;
}

