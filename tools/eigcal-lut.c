/*
 * eigcal-lut: remap tables for firmware from a calibration file, as a C header or a binary
 * pack (docs/remap-formats.md), with each table's interpolation error against the exact map.
 */
#include "eigcal/remap.h"
#include "eigcal/view.h"
#include "host/calib/viewcam.h"
#include "host/io/calib_io.h"
#include "host/util/cli.h"
#include "host/io/lut_check.h"
#include "host/io/lut_io.h"

#include <errno.h>
#include <inttypes.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define TOOL "eigcal-lut"

static void usage(FILE *out)
{
    fprintf(out,
            "Usage: " TOOL " CALIB.json [options] -o OUT\n"
            "Remap tables of rectified views for firmware: a C header (default) or a binary\n"
            "pack with the same descriptor, several views in one file. Prints each table's\n"
            "interpolation error against the exact map (max and RMS, px) and its size.\n"
            "\n"
            "Tables:\n"
            "  --format F             float | opencv | mesh | mesh-cubic | ti-ldc | dw100\n"
            "                         (default mesh)\n"
            "                         float   float x,y per pixel (CV_32FC2)\n"
            "                         opencv  int16 x,y (CV_16SC2) + uint16 (fy<<5)|fx\n"
            "                                 (CV_16UC1): cv::remap takes them as they are\n"
            "                         mesh    int32 Q.8 nodes every 2^m px, for\n"
            "                                 eigcal_remap_u8 on small ECUs\n"
            "                         ti-ldc  TI LDC S16Q3 offsets, 2^m subsampled, rows\n"
            "                                 padded to 16 bytes\n"
            "                         dw100   NXP DW100 16x16-block vertices, UQ12.4\n"
            "  --mesh-log2 M          node step 2^M px for mesh and ti-ldc, 0..7 (default 4)\n"
            "  --mask KIND            how invalid pixels are marked: bits (a bit per pixel,\n"
            "                         default), spans (the valid runs of each row, 4 bytes\n"
            "                         per run and row: far smaller) or none\n"
            "  --binary               write a binary pack instead of a C header\n"
            "  --name PREFIX          C symbol prefix of the header (default eigcal_lut)\n"
            "Views:\n"
            "  --view LIST            front, left, right, up, down, comma-separated (default\n"
            "                         front)\n"
            "  --yaw DEG, --pitch DEG, --roll DEG   one explicit rotation instead\n"
            "  --projection KIND      perspective (default), cylindrical or equirect\n"
            "  --size WxH             output size (default: the calibrated image size)\n"
            "  --fov DEG | --focal PX field of view (default 90; 180 for panoramas) or focal\n"
            "  --covered-only         mark rays beyond the calibration data's theta range\n"
            "                         invalid too\n"
            "Checks:\n"
            "  --max-error PX         every valid pixel of every table is compared with the\n"
            "                         exact model; pixels off by more than PX (default 0.25)\n"
            "                         are masked invalid, or with --mask none the table is\n"
            "                         refused\n"
            "  --max-bytes N          memory budget of all tables together, checked before\n"
            "                         anything is allocated (default 512M; K, M, G suffixes)\n"
            "  dw100 and ti-ldc check their device's size limits (DW100: 176x144 to\n"
            "  4096x3072 in steps of 8; TI LDC: up to 16383 px a side, rows up to 65535\n"
            "  bytes). A lens model with non-finite or absurd numbers is refused.\n"
            "Output:\n"
            "  -o OUT                 the header or pack (written atomically); -o - writes the\n"
            "                         header to stdout (the messages go to stderr then)\n"
            "  --camera-out FILE      also write each view's camera (K, R, P, size; the\n"
            "                         panoramas' focal, centre and ranges) as YAML, one file\n"
            "                         per view: cam.yaml -> cam_front.yaml, ... when there\n"
            "                         are several (docs/views.md)\n"
            "  --camera-format F      opencv (FileStorage YAML, default) or ros (camera_info,\n"
            "                         perspective views only)\n"
            "  -h, --help             this help\n"
            "  --version              the version\n"
            "\n"
            "Exit status: 0 success, 1 reading, building or writing failed, 2 usage error.\n");
}

enum { OPT_FORMAT, OPT_MESH_LOG2, OPT_MASK, OPT_MAX_ERROR, OPT_MAX_BYTES, OPT_BINARY, OPT_NAME,
       OPT_VIEW, OPT_COVERED_ONLY, OPT_OUT, OPT_CAMERA };

static const struct eigcal_cli_option options[] = {
    {"--format", NULL, 1, OPT_FORMAT, NULL},
    {"--mesh-log2", NULL, 1, OPT_MESH_LOG2, NULL},
    {"--mask", NULL, 1, OPT_MASK, NULL},
    {"--max-error", NULL, 1, OPT_MAX_ERROR, NULL},
    {"--max-bytes", NULL, 1, OPT_MAX_BYTES, NULL},
    {"--binary", NULL, 0, OPT_BINARY, NULL},
    {"--name", NULL, 1, OPT_NAME, NULL},
    EIGCAL_CLI_VIEW_OPTIONS(OPT_VIEW),
    {"--covered-only", NULL, 0, OPT_COVERED_ONLY, NULL},
    {"-o", NULL, 1, OPT_OUT, "-o needs a file name"},
    EIGCAL_VIEWCAM_CLI_OPTIONS(OPT_CAMERA),
    {NULL, NULL, 0, 0, NULL}};

int main(int argc, char **argv)
{
    static struct eigcal_calib calib;
    struct eigcal_view_request req;
    struct eigcal_named_view views[EIGCAL_LUT_MAX_VIEWS];
    struct eigcal_remap_table tables[EIGCAL_LUT_MAX_VIEWS];
    struct eigcal_lut_view lv[EIGCAL_LUT_MAX_VIEWS];
    void *maps[EIGCAL_LUT_MAX_VIEWS];
    uint16_t *fracs[EIGCAL_LUT_MAX_VIEWS];
    uint8_t *masks[EIGCAL_LUT_MAX_VIEWS];
    struct eigcal_lut_check checks[EIGCAL_LUT_MAX_VIEWS];
    struct eigcal_view_bounds bounds;
    struct eigcal_lut_info info;
    double max_error = EIGCAL_LUT_DEFAULT_MAX_ERROR;
    size_t max_bytes = EIGCAL_LUT_DEFAULT_MAX_BYTES, need = 0;
    const char *calib_path = NULL, *out_path = NULL, *prefix = "eigcal_lut";
    struct eigcal_viewcam_request cam = { NULL, -1 };
    FILE *msg = stdout; /* stderr when the header goes to stdout */
    char err[1024], command[2048];
    double covered = 0.0;
    int i, nviews, format = EIGCAL_REMAP_MESH, mesh_log2 = 4, binary = 0, covered_only = 0;
    int mask_kind = 0; /* 0 bits, 1 spans, 2 none */
    uint16_t *spans[EIGCAL_LUT_MAX_VIEWS];
    int rc, status = 0;
    uint64_t hash;
    struct eigcal_cli cli;

    memset(&req, 0, sizeof req);
    req.kind = EIGCAL_VIEW_PERSPECTIVE;
    eigcal_cli_init(&cli, TOOL, argc, argv, options, usage);
    while ((i = eigcal_cli_next(&cli)) != EIGCAL_CLI_END) {
        const char *v = cli.value;
        switch (i) {
        case EIGCAL_CLI_EXIT:
            return cli.status;
        case OPT_FORMAT:
            format = eigcal_remap_format_from_name(v);
            if (format < 0)
                return eigcal_cli_usage_error(
                    TOOL, "--format must be float, opencv, mesh, mesh-cubic, ti-ldc or dw100", v);
            break;
        case OPT_MESH_LOG2: {
            char *end;
            long m = v ? strtol(v, &end, 10) : -1;
            if (!v || *end || m < 0 || m > EIGCAL_MESH_MAX_LOG2)
                return eigcal_cli_usage_error(TOOL, "--mesh-log2 must be an integer 0..7", v);
            mesh_log2 = (int)m;
            break;
        }
        case OPT_MASK:
            if (v && strcmp(v, "bits") == 0) mask_kind = 0;
            else if (v && strcmp(v, "spans") == 0) mask_kind = 1;
            else if (v && strcmp(v, "none") == 0) mask_kind = 2;
            else return eigcal_cli_usage_error(TOOL, "--mask must be bits, spans or none", v);
            break;
        case OPT_MAX_ERROR:
            if (eigcal_cli_parse_double_range(v, 0.0, 1e6, &max_error) != 0)
                return eigcal_cli_usage_error(TOOL, "--max-error must be a number of pixels "
                                                    ">= 0", v);
            break;
        case OPT_MAX_BYTES:
            if (eigcal_lut_parse_bytes(v, &max_bytes) != 0)
                return eigcal_cli_usage_error(TOOL, "--max-bytes must be a positive byte "
                                                    "count (e.g. 67108864 or 64M)", v);
            break;
        case OPT_BINARY:
            binary = 1;
            break;
        case OPT_NAME:
            if (!v || !eigcal_lut_is_identifier(v))
                return eigcal_cli_usage_error(TOOL, "--name must be a C identifier", v);
            prefix = v;
            break;
        case OPT_VIEW:
            if (eigcal_cli_view_option(TOOL, cli.arg, v, &req) == 2) return 2;
            break;
        case OPT_COVERED_ONLY:
            covered_only = 1;
            break;
        case OPT_OUT:
            out_path = v;
            break;
        case OPT_CAMERA:
            if (eigcal_viewcam_cli_option(TOOL, cli.arg, v, &cam) != 0) return 2;
            break;
        case EIGCAL_CLI_OPERAND:
            if (calib_path)
                return eigcal_cli_usage_error(TOOL, "more than one calibration file", cli.arg);
            calib_path = cli.arg;
            break;
        }
    }
    if (!calib_path) return eigcal_cli_usage_error(TOOL, "no calibration file given", NULL);
    if (!out_path) return eigcal_cli_usage_error(TOOL, "no output given (-o lut.h)", NULL);
    if (eigcal_cli_view_check(TOOL, &req) != 0)
        return 2;
    if (strcmp(out_path, "-") == 0 && binary)
        return eigcal_cli_usage_error(TOOL, "-o - is for C headers; write a --binary pack to "
                                            "a file", NULL);
    if (strcmp(out_path, "-") == 0) msg = stderr;
    if (eigcal_viewcam_cli_check(TOOL, &cam, req.kind) != 0)
        return 2;

    eigcal_lut_sanitize_command(argc, argv, command, sizeof command);

    if (eigcal_calib_read(calib_path, &calib, err, sizeof err) != 0) {
        fprintf(stderr, TOOL ": error: %s\n", err);
        return 1;
    }
    rc = eigcal_calib_hash_file(calib_path, &hash);
    if (rc) {
        fprintf(stderr, TOOL ": error: %s: cannot hash: %s\n", calib_path, strerror(-rc));
        return 1;
    }
    if (eigcal_lut_check_model(&calib.model, calib.width, calib.height, err, sizeof err)) {
        fprintf(stderr, TOOL ": error: %s: the lens model is not usable: %s; check the file "
                        "or recalibrate\n", calib_path, err);
        return 1;
    }
    if (covered_only && eigcal_cli_covered_theta(TOOL, &calib, calib_path, &covered) != 0)
        return 1;
    nviews = eigcal_view_request_build(&req, calib.width, calib.height, views,
                                       EIGCAL_LUT_MAX_VIEWS, err, sizeof err);
    if (nviews < 0) return eigcal_cli_usage_error(TOOL, err, NULL);
    rc = eigcal_view_bounds_init(&bounds, &calib.model, calib.width, calib.height, covered);
    if (rc) {
        fprintf(stderr, TOOL ": error: %s: the lens model has no valid range (%s)\n",
                calib_path, eigcal_strerror(rc));
        return 1;
    }

    memset(maps, 0, sizeof maps);
    memset(fracs, 0, sizeof fracs);
    memset(masks, 0, sizeof masks);
    memset(spans, 0, sizeof spans);
    /* every size is checked, against the device and the budget, before anything is
     * allocated */
    for (i = 0; i < nviews; i++) {
        const struct eigcal_view *v = &views[i].view;
        size_t bytes;
        rc = eigcal_remap_layout(&tables[i], format, v->width, v->height, mesh_log2);
        if (rc) {
            fprintf(stderr, TOOL ": error: a %s table cannot hold a %dx%d view\n",
                    eigcal_remap_format_name(format), v->width, v->height);
            return 1;
        }
        if (eigcal_lut_check_device(format, v->width, v->height, calib.width, calib.height,
                                    mesh_log2, err, sizeof err)) {
            fprintf(stderr, TOOL ": error: view %s: %s\n", views[i].name, err);
            return 1;
        }
        bytes = eigcal_lut_table_bytes(format, v->width, v->height, mesh_log2);
        need = bytes == 0 || need > (size_t)-1 - bytes ? (size_t)-1 : need + bytes;
    }
    if (need > max_bytes) {
        fprintf(stderr, TOOL ": error: %d %s table%s of %dx%d take %zu bytes to build, more "
                        "than the memory budget of %zu bytes (--max-bytes); use a smaller "
                        "--size, a mesh format, fewer views, or raise --max-bytes\n", nviews,
                eigcal_remap_format_name(format), nviews > 1 ? "s" : "", views[0].view.width,
                views[0].view.height, need, max_bytes);
        return 1;
    }
    for (i = 0; i < nviews && status == 0; i++) {
        struct eigcal_remap_table *t = &tables[i];
        const struct eigcal_view *v = &views[i].view;
        /* zeroed: the TI LDC row padding the build does not write stays 0 */
        maps[i] = calloc(1, t->map_bytes);
        fracs[i] = t->frac_bytes ? calloc(1, t->frac_bytes) : NULL;
        masks[i] = calloc(1, t->mask_bytes);
        if (!maps[i] || !masks[i] || (t->frac_bytes && !fracs[i])) {
            fprintf(stderr, TOOL ": error: no memory for the %s view's table\n", views[i].name);
            status = 1;
            break;
        }
        rc = eigcal_remap_build(t, &calib.model, v, &bounds, maps[i], fracs[i], masks[i]);
        if (rc) {
            fprintf(stderr, TOOL ": error: view %s: %s\n", views[i].name, eigcal_strerror(rc));
            status = 1;
            break;
        }
        rc = eigcal_lut_check_table(t, masks[i], &calib.model, v, &bounds, max_error,
                                    mask_kind != 2, &checks[i]);
        if (rc) {
            fprintf(stderr, TOOL ": error: view %s: cannot check the table against the model: "
                            "%s\n", views[i].name, rc == -EINVAL ? "a NaN in the model or the "
                            "table" : strerror(-rc));
            status = 1;
            break;
        }
        if (mask_kind == 2 && checks[i].over > 0) {
            fprintf(stderr, TOOL ": error: view %s: %ld valid px of the %s table are more than "
                            "--max-error %g px from the exact model (max %.4g px), and --mask "
                            "none cannot mark them invalid; use --mask bits or spans, a smaller "
                            "--mesh-log2 or view, or a larger --max-error\n", views[i].name,
                    checks[i].over, eigcal_remap_format_name(format), max_error,
                    checks[i].before.max_px);
            status = 1;
            break;
        }
        lv[i].error = checks[i].after;
        if (mask_kind == 1) {
            int k;
            rc = EIGCAL_EFORMAT;
            spans[i] = malloc(EIGCAL_SPANS_BYTES(v->height, EIGCAL_MAX_SPAN_RUNS));
            if (!spans[i]) {
                fprintf(stderr, TOOL ": error: no memory for the %s view's spans\n",
                        views[i].name);
                status = 1;
                break;
            }
            for (k = 1; k <= EIGCAL_MAX_SPAN_RUNS && rc == EIGCAL_EFORMAT; k++)
                rc = eigcal_remap_build_spans(t, k, spans[i]);
            if (rc) {
                fprintf(stderr, TOOL ": error: view %s: some row has more than %d valid runs;"
                                " use --mask bits\n", views[i].name, EIGCAL_MAX_SPAN_RUNS);
                status = 1;
                break;
            }
            t->mask = NULL;
        } else if (mask_kind == 2) {
            t->mask = NULL;
        }
        lv[i].name = views[i].name;
        lv[i].view = v;
        lv[i].table = t;
        fprintf(msg, "view %s: %s %dx%d, f %.2f px%s, cx %.2f, cy %.2f, format %s",
                views[i].name, eigcal_view_kind_name(v->kind), v->width, v->height, v->focal,
                v->kind == EIGCAL_VIEW_PERSPECTIVE ? "" : " per radian", v->cx, v->cy,
                eigcal_remap_format_name(format));
        if (format >= EIGCAL_REMAP_MESH) fprintf(msg, " (step %d px)", 1 << t->mesh_log2);
        fprintf(msg, "\n  checked every valid pixel against the exact model: max %.4g px; %ld px "
                "over --max-error %g px, %ld of them masked\n",
                checks[i].before.max_px, checks[i].over, max_error, checks[i].masked);
        fprintf(msg, "  error vs exact map: max %.4g px, RMS %.4g px over %ld valid px\n",
                lv[i].error.max_px, lv[i].error.rms_px, lv[i].error.count);
        {
            size_t mb = t->mask ? t->mask_bytes : 0u;
            size_t sb = t->spans && !t->mask ? EIGCAL_SPANS_BYTES(t->height, t->span_runs) : 0u;
            fprintf(msg, "  memory: map %zu + frac %zu + mask %zu + spans %zu = %zu bytes",
                    t->map_bytes, t->frac_bytes, mb, sb, t->map_bytes + t->frac_bytes + mb + sb);
            if (sb)
                fprintf(msg, " (%d run%s per row)", t->span_runs, t->span_runs > 1 ? "s" : "");
            fprintf(msg, "\n");
        }
        if (checks[i].masked > 0 && checks[i].masked * 100 > checks[i].before.count)
            fprintf(stderr, TOOL ": warning: view %s: %ld of %ld valid px (%.1f%%) were masked "
                            "for being more than %g px off; a smaller --mesh-log2 or view keeps "
                            "more of them\n", views[i].name, checks[i].masked,
                    checks[i].before.count,
                    100.0 * (double)checks[i].masked / (double)checks[i].before.count, max_error);
        if (lv[i].error.count == 0)
            fprintf(stderr, TOOL ": warning: view %s has no valid pixel (is it pointing "
                            "outside the lens?)\n", views[i].name);
    }
    if (status == 0 && eigcal_viewcam_cli_write(TOOL, &cam, views, nviews) != 0) status = 1;
    if (status == 0) {
        info.calib_path = calib_path;
        info.calib_hash = hash;
        info.src_width = calib.width;
        info.src_height = calib.height;
        info.prefix = prefix;
        info.command = command[0] ? command : NULL;
        rc = binary ? eigcal_lut_write_binary_checked(out_path, &info, lv, checks, nviews, err,
                                                      sizeof err)
                    : eigcal_lut_write_header_checked(out_path, &info, lv, checks, nviews, err,
                                                      sizeof err);
        if (rc) {
            fprintf(stderr, TOOL ": error: %s\n", err);
            if (cam.path) eigcal_viewcam_remove(cam.path, views, nviews);
            status = 1;
        } else {
            fprintf(msg, "wrote %s (%s, %d view%s, calibration hash 0x%016" PRIx64 ")\n",
                    out_path, binary ? "binary pack" : "C header", nviews, nviews > 1 ? "s" : "",
                    hash);
        }
    }
    for (i = 0; i < EIGCAL_LUT_MAX_VIEWS; i++) {
        free(maps[i]);
        free(fracs[i]);
        free(masks[i]);
        free(spans[i]);
    }
    return status;
}
