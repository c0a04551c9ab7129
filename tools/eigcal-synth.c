/*
 * eigcal-synth: render a session folder (DESIGN.md) from a known lens with the virtual
 * camera of host/synth/render.h: a screen showing white, black and stripe patterns at several
 * positions around the camera. The true lens is saved beside the frames as true_lens.json.
 */
#include "eigcal/model.h"
#include "host/io/calib_io.h"
#include "host/util/cli.h"
#include "host/io/png_io.h"
#include "host/synth/render.h"
#include "host/io/session.h"

#include <dirent.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <unistd.h>

#define TOOL "eigcal-synth"
#define MAX_ANGLES 32
#define MAX_POSITIONS 1000

static void usage(FILE *out)
{
    fprintf(out,
            "Usage: " TOOL " [options] -o SESSION\n"
            "Render a calibration session (session.txt + PNG frames) of a virtual fisheye\n"
            "camera filming a screen, and the true lens as SESSION/true_lens.json.\n"
            "\n"
            "Lens (default: stereographic, f0 = f = 150, u0 = 321.3, v0 = 238.2,\n"
            "a = [-0.01, 0.002] for 640x480, scaled with the width for other sizes;\n"
            "216 degrees across the diagonal):\n"
            "  --lens CALIB.json      the model of a calibration file (its image size unless\n"
            "                         --size is given)\n"
            "  --projection NAME      a degree-0 lens: stereographic, equidistant, equisolid,\n"
            "                         orthographic, perspective: a circular fisheye whose\n"
            "                         image circle (95%% of the shorter side, black beyond)\n"
            "                         spans --fov degrees\n"
            "  --fov DEG              field of view across the image circle (default 200;\n"
            "                         at most 180 for orthographic, below 180 perspective)\n"
            "Scene and camera:\n"
            "  --size WxH             image size (default 640x480)\n"
            "  --positions N          screen positions (default 10)\n"
            "  --angles A,B,...       stripe angles in degrees (default 0,45,90,135)\n"
            "  --period PX            stripe period near the screen centre, px (default 30)\n"
            "  --screen-fov DEG       angle the screen subtends (default 60)\n"
            "  --noise S              sensor noise, grey levels of 255 (default 2)\n"
            "  --blur S               optical blur sigma, px (default 0.8)\n"
            "  --gamma G              encoding gamma (default 2.2)\n"
            "  --vignetting V         light falloff 0..1 at the image-circle rim (default 0.3)\n"
            "  --supersample N        samples per pixel per axis (default 4)\n"
            "  --no-clutter           plain grey background instead of a cluttered scene\n"
            "  --seed N               scene and noise seed (default 1)\n"
            "  --bits 8|16            PNG bit depth (default 8)\n"
            "  --no-white-black       leave out the white and black reference frames\n"
            "%s"
            "Output:\n"
            "  -o SESSION             output folder (must not exist or be empty)\n"
            "  --force                replace an existing non-empty SESSION\n"
            "  -h, --help             this help\n"
            "  --version              the version\n"
            "\n"
            "Exit status: 0 success, 1 rendering or writing failed, 2 usage error.\n",
            eigcal_effects_help());
}

/* 1 when dir exists and holds anything, 0 when missing or empty, -1 if unreadable. */
static int dir_nonempty(const char *dir)
{
    DIR *d = opendir(dir);
    struct dirent *e;
    int found = 0;

    if (d == NULL)
        return errno == ENOENT ? 0 : -1;
    while ((e = readdir(d)) != NULL)
        if (strcmp(e->d_name, ".") != 0 && strcmp(e->d_name, "..") != 0) {
            found = 1;
            break;
        }
    closedir(d);
    return found;
}

/* Remove a folder tree we created or were told (--force) to replace; never follows
 * symbolic links. 0, or the -errno of the first failure. */
static int remove_tree(const char *path)
{
    struct stat sb;
    DIR *d;
    struct dirent *e;
    char sub[8192];
    int rc = 0, r;

    if (lstat(path, &sb) != 0)
        return errno == ENOENT ? 0 : -errno;
    if (!S_ISDIR(sb.st_mode))
        return unlink(path) == 0 ? 0 : -errno;
    d = opendir(path);
    if (d == NULL)
        return -errno;
    while ((e = readdir(d)) != NULL) {
        if (strcmp(e->d_name, ".") == 0 || strcmp(e->d_name, "..") == 0)
            continue;
        if ((size_t)snprintf(sub, sizeof sub, "%s/%s", path, e->d_name) >= sizeof sub) {
            rc = -ENAMETOOLONG;
            continue;
        }
        r = remove_tree(sub);
        if (r != 0)
            rc = r;
    }
    closedir(d);
    if (rmdir(path) != 0 && rc == 0)
        rc = -errno;
    return rc;
}

/* The default lens, scaled from the 640x480 design by the image width. */
static int default_lens(int width, int height, struct eigcal_model *m)
{
    double s = width / 640.0;
    int rc = eigcal_model_init(m, EIGCAL_PROJ_STEREOGRAPHIC, 150.0 * s, (width - 1) / 2.0 + 1.8 * s,
                               (height - 1) / 2.0 - 1.3 * s, 150.0 * s);

    if (rc != EIGCAL_OK)
        return rc;
    rc = eigcal_model_set_degree(m, 2);
    m->a[0] = -0.01;
    m->a[1] = 0.002;
    return rc != EIGCAL_OK ? rc : eigcal_model_check(m);
}

static int projection_lens(int proj, double fov, int width, int height, struct eigcal_model *m)
{
    double R = 0.95 * 0.5 * (width < height ? width : height);
    double h = eigcal_projection_h(proj, 0.5 * fov * EIGCAL_PI / 180.0);

    if (!(h > 0.0) || !isfinite(h))
        return EIGCAL_EINVAL;
    return eigcal_model_init(m, proj, eigcal_model_default_f0(width, height), (width - 1) / 2.0,
                             (height - 1) / 2.0, R / h);
}

/* Stripe period in screen units giving about period_px pixels near the screen centre:
 * the image scale there from two projected points a little apart (or, when the centre is
 * beyond the lens's branch, the scale at the axis). */
static double screen_period(const struct eigcal_model *lens, const struct eigcal_screen *scr,
                            double period_px)
{
    double eps = 1e-3 * scr->width, x0, y0, x1, y1, x2, y2, scale;

    if (eigcal_render_project_screen_point(lens, scr, -eps, 0.0, &x0, &y0) == 0 &&
        eigcal_render_project_screen_point(lens, scr, eps, 0.0, &x1, &y1) == 0 &&
        eigcal_render_project_screen_point(lens, scr, 0.0, eps, &x2, &y2) == 0) {
        scale = 0.5 * (hypot(x1 - x0, y1 - y0) / (2.0 * eps) + hypot(x2 - x0, y2 - y0) /
                       hypot(eps, eps));
    } else {
        scale = lens->f;
    }
    return period_px / scale;
}

enum {
    OPT_FORCE, OPT_NO_CLUTTER, OPT_NO_WHITE_BLACK, OPT_O, OPT_LENS, OPT_PROJECTION, OPT_FOV,
    OPT_SIZE, OPT_POSITIONS, OPT_ANGLES, OPT_PERIOD, OPT_SCREEN_FOV, OPT_NOISE, OPT_BLUR,
    OPT_GAMMA, OPT_VIGNETTING, OPT_SUPERSAMPLE, OPT_SEED, OPT_BITS, OPT_EFFECT
};

static const struct eigcal_cli_option options[] = {
    {"--force", NULL, 0, OPT_FORCE, NULL},
    {"--no-clutter", NULL, 0, OPT_NO_CLUTTER, NULL},
    {"--no-white-black", NULL, 0, OPT_NO_WHITE_BLACK, NULL},
    {"-o", NULL, 1, OPT_O, "option %s needs a value"},
    {"--lens", NULL, 1, OPT_LENS, "option %s needs a value"},
    {"--projection", NULL, 1, OPT_PROJECTION, "option %s needs a value"},
    {"--fov", NULL, 1, OPT_FOV, "option %s needs a value"},
    {"--size", NULL, 1, OPT_SIZE, "option %s needs a value"},
    {"--positions", NULL, 1, OPT_POSITIONS, "option %s needs a value"},
    {"--angles", NULL, 1, OPT_ANGLES, "option %s needs a value"},
    {"--period", NULL, 1, OPT_PERIOD, "option %s needs a value"},
    {"--screen-fov", NULL, 1, OPT_SCREEN_FOV, "option %s needs a value"},
    {"--noise", NULL, 1, OPT_NOISE, "option %s needs a value"},
    {"--blur", NULL, 1, OPT_BLUR, "option %s needs a value"},
    {"--gamma", NULL, 1, OPT_GAMMA, "option %s needs a value"},
    {"--vignetting", NULL, 1, OPT_VIGNETTING, "option %s needs a value"},
    {"--supersample", NULL, 1, OPT_SUPERSAMPLE, "option %s needs a value"},
    {"--seed", NULL, 1, OPT_SEED, "option %s needs a value"},
    {"--bits", NULL, 1, OPT_BITS, "option %s needs a value"},
    {"--effect", NULL, 1, OPT_EFFECT, "option %s needs a value"},
    {NULL, NULL, 0, 0, NULL}};

int main(int argc, char **argv)
{
    const char *out = NULL, *lens_path = NULL, *proj_name = NULL;
    int width = 640, height = 480, npos = 10, nangles = 4, force = 0, white_black = 1;
    int have_size = 0, have_fov = 0, i, p, a, rc, status = 1;
    double angles[MAX_ANGLES] = {0.0, 45.0, 90.0, 135.0};
    double fov = 200.0, period_px = 30.0, screen_fov = 60.0, theta_vis;
    struct eigcal_render_options o;
    struct eigcal_model lens;
    struct eigcal_screen *screens = NULL;
    struct eigcal_renderer *renderer = NULL;
    struct eigcal_session sess;
    struct eigcal_grayf img = {0, 0, NULL};
    static struct eigcal_calib calib;
    char outbuf[4096], tmpdir[4200], path[8500], err[8700], name[64], tag[32];
    int made_tmp = 0, nframes = 0, k;
    struct eigcal_cli cli;
    struct eigcal_effects fx;

    eigcal_render_options_default(&o);
    eigcal_effects_default(&fx);
    o.effects = &fx;
    eigcal_session_init(&sess, 0, 0);
    eigcal_cli_init(&cli, TOOL, argc, argv, options, usage);
    cli.unknown_fmt = "unknown option '%s'";
    while ((k = eigcal_cli_next(&cli)) != EIGCAL_CLI_END) {
        const char *val = cli.value;
        double d;
        long l;
        switch (k) {
        case EIGCAL_CLI_EXIT:
            return cli.status;
        case EIGCAL_CLI_OPERAND:
            return eigcal_cli_usage_errorf(
                TOOL, "unexpected argument '%s' (the output folder goes after -o)", cli.arg);
        case OPT_FORCE:
            force = 1;
            break;
        case OPT_NO_CLUTTER:
            o.clutter = 0;
            break;
        case OPT_NO_WHITE_BLACK:
            white_black = 0;
            break;
        case OPT_O:
            out = val;
            break;
        case OPT_LENS:
            lens_path = val;
            break;
        case OPT_PROJECTION:
            if (eigcal_projection_from_name(val) < 0)
                return eigcal_cli_usage_errorf(
                    TOOL, "unknown projection '%s' (stereographic, equidistant, "
                    "equisolid, orthographic, perspective)", val);
            proj_name = val;
            break;
        case OPT_FOV:
            if (eigcal_cli_parse_double_strict(val, &fov) != 0 || !(fov > 0.0) || fov > 360.0)
                return eigcal_cli_usage_errorf(TOOL, "bad --fov '%s': degrees in (0, 360]", val);
            have_fov = 1;
            break;
        case OPT_SIZE: {
            char *x;
            long w, h;
            char buf[64];
            if (strlen(val) >= sizeof buf)
                return eigcal_cli_usage_errorf(TOOL, "bad --size '%s': expected WxH", val);
            strcpy(buf, val);
            x = strchr(buf, 'x');
            if (x == NULL)
                return eigcal_cli_usage_errorf(TOOL, "bad --size '%s': expected WxH", val);
            *x = '\0';
            if (eigcal_cli_parse_long(buf, 16, 8192, &w) != 0
                || eigcal_cli_parse_long(x + 1, 16, 8192, &h) != 0)
                return eigcal_cli_usage_errorf(
                    TOOL, "bad --size '%s': expected WxH, 16..8192 each", val);
            width = (int)w;
            height = (int)h;
            have_size = 1;
            break;
        }
        case OPT_POSITIONS:
            if (eigcal_cli_parse_long(val, 1, MAX_POSITIONS, &l) != 0)
                return eigcal_cli_usage_errorf(
                    TOOL, "bad --positions '%s': an integer 1..1000", val);
            npos = (int)l;
            break;
        case OPT_ANGLES:
            if (eigcal_cli_parse_list(val, angles, MAX_ANGLES, &nangles) != 0)
                return eigcal_cli_usage_errorf(
                    TOOL, "bad --angles '%s': comma-separated degrees (at most 32)",
                    val);
            break;
        case OPT_PERIOD:
            if (eigcal_cli_parse_double_strict(val, &period_px) != 0 || !(period_px >= 2.0))
                return eigcal_cli_usage_errorf(TOOL, "bad --period '%s': pixels, at least 2", val);
            break;
        case OPT_SCREEN_FOV:
            if (eigcal_cli_parse_double_strict(val, &screen_fov) != 0 || !(screen_fov > 1.0)
                || !(screen_fov < 150.0))
                return eigcal_cli_usage_errorf(
                    TOOL, "bad --screen-fov '%s': degrees in (1, 150)", val);
            break;
        case OPT_NOISE:
            if (eigcal_cli_parse_double_strict(val, &d) != 0 || d < 0.0 || d > 255.0)
                return eigcal_cli_usage_errorf(TOOL, "bad --noise '%s': grey levels 0..255", val);
            o.noise_sigma = d;
            break;
        case OPT_BLUR:
            if (eigcal_cli_parse_double_strict(val, &d) != 0 || d < 0.0 || d > 50.0)
                return eigcal_cli_usage_errorf(TOOL, "bad --blur '%s': sigma in px, 0..50", val);
            o.blur_sigma = d;
            break;
        case OPT_GAMMA:
            if (eigcal_cli_parse_double_strict(val, &d) != 0 || !(d >= 0.1) || d > 10.0)
                return eigcal_cli_usage_errorf(TOOL, "bad --gamma '%s': 0.1..10", val);
            o.gamma = d;
            break;
        case OPT_VIGNETTING:
            if (eigcal_cli_parse_double_strict(val, &d) != 0 || d < 0.0 || d > 1.0)
                return eigcal_cli_usage_errorf(TOOL, "bad --vignetting '%s': 0..1", val);
            o.vignetting = d;
            break;
        case OPT_SUPERSAMPLE:
            if (eigcal_cli_parse_long(val, 1, 32, &l) != 0)
                return eigcal_cli_usage_errorf(
                    TOOL, "bad --supersample '%s': an integer 1..32", val);
            o.supersample = (int)l;
            break;
        case OPT_SEED:
            if (eigcal_cli_parse_long(val, 0, 2147483647L, &l) != 0)
                return eigcal_cli_usage_errorf(
                    TOOL, "bad --seed '%s': an integer 0..2147483647", val);
            o.seed = (unsigned long)l;
            break;
        case OPT_BITS:
            if (eigcal_cli_parse_long(val, 8, 16, &l) != 0 || (l != 8 && l != 16))
                return eigcal_cli_usage_errorf(TOOL, "bad --bits '%s': 8 or 16", val);
            o.bits = (int)l;
            break;
        case OPT_EFFECT:
            if (eigcal_effects_parse(&fx, val, err, sizeof err) != 0)
                return eigcal_cli_usage_errorf(TOOL, "bad --effect: %s", err);
            break;
        }
    }
    if (out == NULL)
        return eigcal_cli_usage_errorf(TOOL, "%s", "no output folder: give -o SESSION");
    if (strlen(out) >= sizeof outbuf)
        return eigcal_cli_usage_errorf(TOOL, "%s", "output folder name too long");
    strcpy(outbuf, out);
    for (i = (int)strlen(outbuf); i > 1 && outbuf[i - 1] == '/'; i--)
        outbuf[i - 1] = '\0'; /* "dir/" renders into "dir.tmpXXXXXX", not "dir/.tmp..." */
    out = outbuf;
    if (lens_path != NULL && proj_name != NULL)
        return eigcal_cli_usage_errorf(TOOL, "%s", "give either --lens or --projection, not both");
    if (have_fov && proj_name == NULL)
        return eigcal_cli_usage_errorf(TOOL, "%s", "--fov goes with --projection");
    for (a = 0; a < nangles; a++)
        for (i = 0; i < a; i++) {
            char t1[32], t2[32];
            eigcal_cli_angle_tag(angles[a], t1, sizeof t1);
            eigcal_cli_angle_tag(angles[i], t2, sizeof t2);
            if (strcmp(t1, t2) == 0)
                return eigcal_cli_usage_errorf(TOOL, "angle %s is given twice in --angles", t1 + 1);
        }

    if (lens_path != NULL) {
        if (eigcal_calib_read(lens_path, &calib, err, sizeof err) != 0) {
            fprintf(stderr, TOOL ": error: %s\n", err);
            return 1;
        }
        lens = calib.model;
        if (!have_size) {
            width = calib.width;
            height = calib.height;
        }
    } else if (proj_name != NULL) {
        int proj = eigcal_projection_from_name(proj_name);
        double lim = eigcal_projection_theta_limit(proj) * 360.0 / EIGCAL_PI;
        if (fov > lim || (proj == EIGCAL_PROJ_PERSPECTIVE && fov >= lim))
            return eigcal_cli_usage_errorf(TOOL, "--fov too wide for projection %s", proj_name);
        o.max_theta_deg = 0.5 * fov;
        if (projection_lens(proj, fov, width, height, &lens) != EIGCAL_OK) {
            fprintf(stderr, TOOL ": error: cannot make a %s lens of %g degrees\n", proj_name,
                    fov);
            return 2;
        }
    } else if (default_lens(width, height, &lens) != EIGCAL_OK) {
        fprintf(stderr, TOOL ": error: the default lens is invalid (a bug)\n");
        return 1;
    }

    rc = dir_nonempty(out);
    if (rc < 0) {
        fprintf(stderr, TOOL ": error: %s: cannot read the folder: %s\n", out, strerror(errno));
        return 1;
    }
    if (rc > 0 && !force) {
        fprintf(stderr,
                TOOL ": error: %s exists and is not empty; choose another folder or add "
                     "--force to replace it\n",
                out);
        return 2;
    }

    if (eigcal_render_visible_theta(&lens, width, height, &theta_vis) != 0) {
        fprintf(stderr, TOOL ": error: the lens gives no valid image\n");
        return 1;
    }
    if (o.max_theta_deg > 0.0 && theta_vis > o.max_theta_deg)
        theta_vis = o.max_theta_deg;
    screens = calloc((size_t)npos, sizeof *screens);
    if (screens == NULL) {
        fprintf(stderr, TOOL ": error: out of memory\n");
        return 1;
    }
    if (eigcal_render_positions_upto(&lens, npos, screen_fov, theta_vis, screens) != npos) {
        fprintf(stderr, TOOL ": error: cannot place %d screen positions for this lens\n", npos);
        goto done;
    }
    rc = eigcal_renderer_create(&lens, width, height, &o, &renderer);
    if (rc != 0) {
        fprintf(stderr, TOOL ": error: cannot set up the renderer: %s\n", strerror(-rc));
        goto done;
    }

    /* Render into a fresh folder beside the output, then rename it into place. */
    if ((size_t)snprintf(tmpdir, sizeof tmpdir, "%s.tmpXXXXXX", out) >= sizeof tmpdir) {
        fprintf(stderr, TOOL ": error: output folder name too long\n");
        goto done;
    }
    if (mkdtemp(tmpdir) == NULL) {
        fprintf(stderr, TOOL ": error: cannot create a temporary folder beside %s: %s\n", out,
                strerror(errno));
        goto done;
    }
    made_tmp = 1;
    (void)chmod(tmpdir, 0755);
    eigcal_session_init(&sess, width, height);
    for (p = 0; p < npos; p++) {
        double period = screen_period(&lens, &screens[p], period_px);
        int nf = (white_black ? 2 : 0) + nangles;
        for (i = 0; i < nf; i++) {
            int pattern = white_black && i < 2 ? (i == 0 ? EIGCAL_PATTERN_WHITE
                                                         : EIGCAL_PATTERN_BLACK)
                                               : EIGCAL_PATTERN_STRIPES;
            double angle = pattern == EIGCAL_PATTERN_STRIPES ? angles[i - (white_black ? 2 : 0)]
                                                             : 0.0;
            if (pattern == EIGCAL_PATTERN_STRIPES) {
                eigcal_cli_angle_tag(angle, tag, sizeof tag);
                snprintf(name, sizeof name, "p%03d_%s.png", p, tag);
            } else {
                snprintf(name, sizeof name, "p%03d_%s.png", p,
                         eigcal_session_pattern_name(pattern));
            }
            o.frame = nframes;
            rc = eigcal_renderer_frame(renderer, &screens[p], pattern, angle, period, &o, &img);
            if (rc != 0) {
                fprintf(stderr, TOOL ": error: rendering %s failed: %s\n", name,
                        strerror(-rc));
                goto done;
            }
            snprintf(path, sizeof path, "%s/%s", tmpdir, name);
            rc = o.bits == 16 ? eigcal_png_write_gray16(path, &img, err, sizeof err)
                              : eigcal_png_write_gray8(path, &img, err, sizeof err);
            eigcal_grayf_free(&img);
            if (rc != 0) {
                fprintf(stderr, TOOL ": error: %s\n", err);
                goto done;
            }
            if (eigcal_session_add(&sess, p, pattern, angle, name) != 0) {
                fprintf(stderr, TOOL ": error: out of memory\n");
                goto done;
            }
            nframes++;
        }
    }
    if (eigcal_session_write(tmpdir, &sess, err, sizeof err) != 0) {
        fprintf(stderr, TOOL ": error: %s\n", err);
        goto done;
    }
    eigcal_calib_init(&calib);
    calib.width = width;
    calib.height = height;
    calib.model = lens;
    snprintf(calib.tool, sizeof calib.tool, TOOL);
    snprintf(path, sizeof path, "%s/true_lens.json", tmpdir);
    if (eigcal_calib_write(path, &calib, err, sizeof err) != 0) {
        fprintf(stderr, TOOL ": error: %s\n", err);
        goto done;
    }

    if (dir_nonempty(out) > 0) {
        /* --force: move the old folder aside first so a failure keeps one of the two. */
        char old[4300];
        snprintf(old, sizeof old, "%s.oldXXXXXX", tmpdir);
        if (mkdtemp(old) == NULL || rmdir(old) != 0 || rename(out, old) != 0) {
            fprintf(stderr, TOOL ": error: cannot move the old %s aside: %s\n", out,
                    strerror(errno));
            goto done;
        }
        if (rename(tmpdir, out) != 0) {
            fprintf(stderr, TOOL ": error: cannot rename %s to %s: %s\n", tmpdir, out,
                    strerror(errno));
            (void)rename(old, out);
            goto done;
        }
        made_tmp = 0;
        if (remove_tree(old) != 0)
            fprintf(stderr, TOOL ": warning: could not remove the old session at %s\n", old);
    } else {
        if (rename(tmpdir, out) != 0) {
            fprintf(stderr, TOOL ": error: cannot rename %s to %s: %s\n", tmpdir, out,
                    strerror(errno));
            goto done;
        }
        made_tmp = 0;
    }
    printf(TOOL ": wrote %d frames of %d positions (%dx%d, lens to %.1f deg) to %s\n", nframes,
           npos, width, height, theta_vis, out);
    status = 0;
done:
    if (made_tmp)
        (void)remove_tree(tmpdir);
    eigcal_grayf_free(&img);
    eigcal_renderer_free(renderer);
    eigcal_session_free(&sess);
    free(screens);
    return status;
}
