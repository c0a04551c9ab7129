/*
 * eigcal-lut: remap tables for firmware from a calibration file, as a C header or a binary
 * pack (docs/remap-formats.md), with each table's interpolation error against the exact map.
 */
#include "eigcal/remap.h"
#include "eigcal/view.h"
#include "host/calib/viewcam.h"
#include "host/io/calib_io.h"
#include "host/calib/tool.h"
#include "host/util/cli.h"
#include "host/calib/lut_build.h"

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
            "  -q, --quiet            no \"wrote\" line (the tables' errors still print)\n"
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

/* The options besides the views. */
struct request {
    struct eigcal_lut_build_options b;
    const char *calib_path, *out_path, *prefix, *mesh_opt, *name_opt;
    int binary, covered_only, quiet;
    struct eigcal_viewcam_request cam;
    FILE *msg; /* stdout, or stderr when the header goes to stdout */
    struct eigcal_view_request req;
};

/* One option into the request (user). */
static int take(void *user, int i, const char *arg, const char *v)
{
    struct request *q = user;
    long m;
    switch (i) {
    case OPT_FORMAT:
        q->b.format = eigcal_remap_format_from_name(v);
        if (q->b.format < 0)
            return eigcal_cli_usage_error(
                TOOL, "--format must be float, opencv, mesh, mesh-cubic, ti-ldc or dw100", v);
        break;
    case OPT_MESH_LOG2:
        if (eigcal_cli_parse_long(v, 0, EIGCAL_MESH_MAX_LOG2, &m) != 0)
            return eigcal_cli_usage_error(TOOL, "--mesh-log2 must be an integer 0..7", v);
        q->b.mesh_log2 = (int)m;
        q->mesh_opt = arg;
        break;
    case OPT_MASK:
        if ((q->b.mask = eigcal_lut_mask_from_name(v)) < 0)
            return eigcal_cli_usage_error(TOOL, "--mask must be bits, spans or none", v);
        break;
    case OPT_MAX_ERROR:
        if (eigcal_cli_parse_double_range(v, 0.0, 1e6, &q->b.max_error) != 0)
            return eigcal_cli_usage_error(TOOL, "--max-error must be a number of pixels >= 0", v);
        break;
    case OPT_MAX_BYTES:
        if (eigcal_tool_max_bytes(TOOL, v, &q->b.max_bytes)) return 2;
        break;
    case OPT_BINARY: q->binary = 1; break;
    case OPT_NAME:
        if (!v || !eigcal_lut_is_identifier(v))
            return eigcal_cli_usage_error(TOOL, "--name must be a C identifier", v);
        q->prefix = q->name_opt = v;
        break;
    case OPT_VIEW:
        if (eigcal_cli_view_option(TOOL, arg, v, &q->req) == 2) return 2;
        break;
    case OPT_COVERED_ONLY: q->covered_only = 1; break;
    case OPT_OUT: q->out_path = v; break;
    case OPT_CAMERA:
        if (eigcal_viewcam_cli_option(TOOL, arg, v, &q->cam) != 0) return 2;
        break;
    }
    return 0;
}

/* Parse argv into q: -1 to go on, else the exit status. */
static int parse(int argc, char **argv, struct request *q)
{
    struct eigcal_cli cli;
    int rc;
    eigcal_cli_init(&cli, TOOL, argc, argv, options, usage);
    eigcal_cli_operands(&cli, &q->calib_path, 1, "more than one calibration file",
                        "no calibration file given");
    if ((rc = eigcal_cli_parse(&cli, take, q)) >= 0)
        return rc;
    q->quiet = cli.quiet;
    if (!q->out_path) return eigcal_cli_usage_error(TOOL, "no output given (-o lut.h)", NULL);
    if (q->mesh_opt && q->b.format != EIGCAL_REMAP_MESH && q->b.format != EIGCAL_REMAP_MESH_CUBIC
        && q->b.format != EIGCAL_REMAP_TI_LDC) {
        char mode[64];
        snprintf(mode, sizeof mode, "--format %s (its step is fixed)",
                 eigcal_remap_format_name(q->b.format));
        return eigcal_cli_mode_error(TOOL, "--mesh-log2", mode);
    }
    if (q->name_opt && q->binary)
        return eigcal_cli_mode_error(TOOL, "--name", "--binary (a pack has no C symbols)");
    if (strcmp(q->out_path, "-") == 0 && q->binary)
        return eigcal_cli_usage_error(TOOL, "-o - is for C headers; write a --binary pack to "
                                            "a file", NULL);
    q->msg = strcmp(q->out_path, "-") == 0 ? stderr : stdout;
    if (eigcal_cli_view_check(TOOL, &q->req) != 0)
        return 2;
    return eigcal_viewcam_cli_check(TOOL, &q->cam, q->req.kind) != 0 ? 2 : -1;
}

/* What the check of table i found, on stdout (and a warning for a view mostly masked or
 * empty). */
static void print_view(const struct request *q, const struct eigcal_lut_set *s, int i)
{
    const struct eigcal_remap_table *t = &s->tables[i];
    const struct eigcal_view *v = s->lv[i].view;
    const struct eigcal_lut_check *c = &s->checks[i];
    const struct eigcal_remap_error *e = &s->lv[i].error;
    size_t mb = t->mask ? t->mask_bytes : 0u;
    size_t sb = t->spans && !t->mask ? EIGCAL_SPANS_BYTES(t->height, t->span_runs) : 0u;
    FILE *out = q->msg;
    fprintf(out, "view %s: %s %dx%d, f %.2f px%s, cx %.2f, cy %.2f, format %s", s->lv[i].name,
            eigcal_view_kind_name(v->kind), v->width, v->height, v->focal,
            v->kind == EIGCAL_VIEW_PERSPECTIVE ? "" : " per radian", v->cx, v->cy,
            eigcal_remap_format_name(q->b.format));
    if (q->b.format >= EIGCAL_REMAP_MESH) fprintf(out, " (step %d px)", 1 << t->mesh_log2);
    fprintf(out, "\n  checked every valid pixel against the exact model: max %.4g px; %ld px "
           "over --max-error %g px, %ld of them masked\n",
           c->before.max_px, c->over, q->b.max_error, c->masked);
    fprintf(out, "  error vs exact map: max %.4g px, RMS %.4g px over %ld valid px\n", e->max_px,
           e->rms_px, e->count);
    fprintf(out, "  memory: map %zu + frac %zu + mask %zu + spans %zu = %zu bytes", t->map_bytes,
           t->frac_bytes, mb, sb, t->map_bytes + t->frac_bytes + mb + sb);
    if (sb) fprintf(out, " (%d run%s per row)", t->span_runs, t->span_runs > 1 ? "s" : "");
    fprintf(out, "\n");
    if (c->masked > 0 && c->masked * 100 > c->before.count)
        fprintf(stderr, TOOL ": warning: view %s: %ld of %ld valid px (%.1f%%) were masked "
                        "for being more than %g px off; a smaller --mesh-log2 or view keeps "
                        "more of them\n", s->lv[i].name, c->masked, c->before.count,
                100.0 * (double)c->masked / (double)c->before.count, q->b.max_error);
    if (e->count == 0)
        fprintf(stderr, TOOL ": warning: view %s has no valid pixel (is it pointing "
                        "outside the lens?)\n", s->lv[i].name);
}

int main(int argc, char **argv)
{
    static struct eigcal_calib calib;
    static struct eigcal_lut_set set;
    struct request q;
    struct eigcal_named_view views[EIGCAL_LUT_MAX_VIEWS];
    struct eigcal_view_bounds bounds;
    struct eigcal_lut_info info;
    char err[1024], command[2048];
    double covered = 0.0;
    int i, nviews, rc, status = 0;
    uint64_t hash;

    memset(&q, 0, sizeof q);
    q.cam.format = -1;
    q.b = eigcal_lut_build_options_default();
    q.prefix = "eigcal_lut";
    q.req.kind = EIGCAL_VIEW_PERSPECTIVE;
    if ((rc = parse(argc, argv, &q)) >= 0)
        return rc;
    eigcal_lut_sanitize_command(argc, argv, command, sizeof command);

    if (eigcal_tool_read_calib(TOOL, q.calib_path, &calib) != 0)
        return 1;
    rc = eigcal_calib_hash_file(q.calib_path, &hash);
    if (rc) {
        fprintf(stderr, TOOL ": error: %s: cannot hash: %s\n", q.calib_path, strerror(-rc));
        return 1;
    }
    if (eigcal_lut_check_model(&calib.model, calib.width, calib.height, err, sizeof err)) {
        fprintf(stderr, TOOL ": error: %s: the lens model is not usable: %s; check the file "
                        "or recalibrate\n", q.calib_path, err);
        return 1;
    }
    if (q.covered_only && eigcal_cli_covered_theta(TOOL, &calib, q.calib_path, &covered) != 0)
        return 1;
    nviews = eigcal_view_request_build(&q.req, calib.width, calib.height, views,
                                       EIGCAL_LUT_MAX_VIEWS, err, sizeof err);
    if (nviews < 0) return eigcal_cli_usage_error(TOOL, err, NULL);
    rc = eigcal_view_bounds_init(&bounds, &calib.model, calib.width, calib.height, covered);
    if (rc) {
        fprintf(stderr, TOOL ": error: %s: the lens model has no valid range (%s)\n",
                q.calib_path, eigcal_strerror(rc));
        return 1;
    }
    if (eigcal_lut_set_build(&set, &q.b, &calib.model, calib.width, calib.height, views, nviews,
                             &bounds, err, sizeof err) != 0) {
        fprintf(stderr, TOOL ": error: %s\n", err);
        eigcal_lut_set_free(&set);
        return 1;
    }
    for (i = 0; i < nviews; i++)
        print_view(&q, &set, i);
    if (eigcal_viewcam_cli_write(TOOL, &q.cam, views, nviews) != 0) {
        eigcal_lut_set_free(&set);
        return 1;
    }
    info = (struct eigcal_lut_info){.calib_path = q.calib_path, .calib_hash = hash,
                                    .src_width = calib.width, .src_height = calib.height,
                                    .prefix = q.prefix, .command = command[0] ? command : NULL};
    rc = q.binary ? eigcal_lut_write_binary(q.out_path, &info, set.lv, set.checks, nviews, err,
                                            sizeof err)
                  : eigcal_lut_write_header(q.out_path, &info, set.lv, set.checks, nviews, err,
                                            sizeof err);
    if (rc) {
        fprintf(stderr, TOOL ": error: %s\n", err);
        if (q.cam.path) eigcal_viewcam_remove(q.cam.path, views, nviews);
        status = 1;
    } else if (!q.quiet) {
        fprintf(q.msg, "wrote %s (%s, %d view%s, calibration hash 0x%016" PRIx64 ")\n", q.out_path,
               q.binary ? "binary pack" : "C header", nviews, nviews > 1 ? "s" : "", hash);
    }
    eigcal_lut_set_free(&set);
    return status;
}
