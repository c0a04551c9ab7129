/* host/synth/synth_session.c: a rendered session folder (host/synth/synth_session.h). */
#include "host/synth/synth_session.h"

#include "host/io/calib_io.h"
#include "host/io/png_io.h"
#include "host/io/session.h"
#include "host/util/cli.h"
#include "host/util/errors.h"

#include <dirent.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <unistd.h>

void eigcal_synth_options_default(struct eigcal_synth_options *o)
{
    static const double angles[4] = {0.0, 45.0, 90.0, 135.0};
    memset(o, 0, sizeof *o);
    o->positions = 10;
    o->nangles = 4;
    memcpy(o->angles, angles, sizeof angles);
    o->period_px = 30.0;
    o->screen_fov = 60.0;
    o->white_black = 1;
    o->tool = "eigcal-synth";
    eigcal_render_options_default(&o->render);
}

int eigcal_synth_default_lens(int width, int height, struct eigcal_model *m)
{
    double s = width / 640.0;
    int rc = eigcal_model_init(m, EIGCAL_PROJ_STEREOGRAPHIC, 150.0 * s, (width - 1) / 2.0 + 1.8 * s,
                               (height - 1) / 2.0 - 1.3 * s, 150.0 * s);

    if (rc != EIGCAL_OK)
        return eigcal_host_errno(rc);
    rc = eigcal_model_set_degree(m, 2);
    m->a[0] = -0.01;
    m->a[1] = 0.002;
    return eigcal_host_errno(rc != EIGCAL_OK ? rc : eigcal_model_check(m));
}

int eigcal_synth_circle_lens(int proj, double fov_deg, int width, int height,
                             struct eigcal_model *m)
{
    double R = 0.95 * 0.5 * (width < height ? width : height);
    double h = eigcal_projection_h(proj, 0.5 * fov_deg * EIGCAL_PI / 180.0);

    if (!(h > 0.0) || !isfinite(h))
        return -EINVAL;
    return eigcal_host_errno(eigcal_model_init(m, proj, eigcal_model_default_f0(width, height),
                                               (width - 1) / 2.0, (height - 1) / 2.0, R / h));
}

int eigcal_synth_check_angles(const double *angles, int n, char *err, size_t errlen)
{
    int a, i;
    for (a = 0; a < n; a++)
        for (i = 0; i < a; i++) {
            char t1[32], t2[32];
            eigcal_cli_angle_tag(angles[a], t1, sizeof t1);
            eigcal_cli_angle_tag(angles[i], t2, sizeof t2);
            if (strcmp(t1, t2) == 0) {
                snprintf(err, errlen, "angle %s is given twice in --angles", t1 + 1);
                return -EINVAL;
            }
        }
    return 0;
}

/* 1 when dir exists and holds anything, 0 when missing or empty, -errno if unreadable. */
static int dir_nonempty(const char *dir)
{
    DIR *d = opendir(dir);
    struct dirent *e;
    int found = 0;

    if (d == NULL)
        return errno == ENOENT ? 0 : -errno;
    while ((e = readdir(d)) != NULL)
        if (strcmp(e->d_name, ".") != 0 && strcmp(e->d_name, "..") != 0) {
            found = 1;
            break;
        }
    closedir(d);
    return found;
}

/* Remove a folder tree we created or were told (force) to replace; never follows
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

/* One frame rendered and written as the PNG at path (name for messages). colour: the frame
 * of a colour camera, its red, green and blue planes each rendered as the camera's stages
 * after the colour planes see it (effects.h: channel; JPEG then acts on each plane alone,
 * and the planes share the frame's noise), written as an RGB PNG; else one grey plane. */
static int write_frame(struct eigcal_renderer *renderer, const struct eigcal_screen *scr,
                       int pattern, double angle, double period,
                       const struct eigcal_render_options *ro, int colour, const char *path,
                       const char *name, char *err, size_t errlen)
{
    struct eigcal_grayf planes[3] = {{0, 0, NULL}, {0, 0, NULL}, {0, 0, NULL}};
    struct eigcal_render_options rp = *ro;
    struct eigcal_effects fx;
    int c, rc = 0, np = colour ? 3 : 1;
    if (colour) {
        fx = *ro->effects;
        rp.effects = &fx;
    }
    for (c = 0; c < np && rc == 0; c++) {
        if (colour) fx.channel = c;
        rc = eigcal_renderer_frame(renderer, scr, pattern, angle, period, &rp, &planes[c]);
        if (rc != 0)
            snprintf(err, errlen, "rendering %s failed: %s", name, strerror(-rc));
    }
    if (rc == 0)
        rc = colour ? eigcal_png_write_rgbf(path, planes, ro->bits == 16 ? 16 : 8, err, errlen)
             : ro->bits == 16 ? eigcal_png_write_gray16(path, &planes[0], err, errlen)
                              : eigcal_png_write_gray8(path, &planes[0], err, errlen);
    for (c = 0; c < np; c++) eigcal_grayf_free(&planes[c]);
    return rc;
}

/* The frames, session.txt and true_lens.json into the existing folder dir. */
static int render_into(const char *dir, const struct eigcal_model *lens, int width, int height,
                       const struct eigcal_synth_options *o, const struct eigcal_screen *screens,
                       struct eigcal_synth_result *res, char *err, size_t errlen)
{
    struct eigcal_render_options ro = o->render;
    struct eigcal_calib *calib;
    struct eigcal_renderer *renderer = NULL;
    struct eigcal_session sess;
    char path[8500], name[64], tag[32];
    int p, i, rc, nf = (o->white_black ? 2 : 0) + o->nangles;
    /* colour effects without a chosen channel: the frames of a colour camera */
    int colour = ro.effects != NULL && eigcal_effects_colour(ro.effects) && ro.effects->channel < 0;

    rc = eigcal_renderer_create(lens, width, height, &ro, &renderer);
    if (rc != 0) {
        snprintf(err, errlen, "cannot set up the renderer: %s", strerror(-rc));
        return rc;
    }
    eigcal_session_init(&sess, width, height);
    for (p = 0; p < o->positions && rc == 0; p++) {
        double period = screen_period(lens, &screens[p], o->period_px);
        for (i = 0; i < nf && rc == 0; i++) {
            int pattern = o->white_black && i < 2 ? (i == 0 ? EIGCAL_PATTERN_WHITE
                                                            : EIGCAL_PATTERN_BLACK)
                                                  : EIGCAL_PATTERN_STRIPES;
            double angle = pattern == EIGCAL_PATTERN_STRIPES
                               ? o->angles[i - (o->white_black ? 2 : 0)] : 0.0;
            if (pattern == EIGCAL_PATTERN_STRIPES)
                eigcal_cli_angle_tag(angle, tag, sizeof tag);
            else
                snprintf(tag, sizeof tag, "%s", eigcal_session_pattern_name(pattern));
            snprintf(name, sizeof name, "p%03d_%s.png", p, tag);
            ro.frame = res->frames;
            snprintf(path, sizeof path, "%s/%s", dir, name);
            rc = write_frame(renderer, &screens[p], pattern, angle, period, &ro, colour, path,
                             name, err, errlen);
            if (rc == 0 && eigcal_session_add(&sess, p, pattern, angle, name) != 0) {
                snprintf(err, errlen, "out of memory");
                rc = -ENOMEM;
            }
            res->frames += rc == 0;
        }
    }
    eigcal_renderer_free(renderer);
    if (rc == 0 && eigcal_session_write(dir, &sess, err, errlen) != 0)
        rc = -EIO;
    eigcal_session_free(&sess);
    if (rc != 0)
        return rc < 0 ? rc : -EIO;
    calib = malloc(sizeof *calib); /* large: not on the stack */
    if (calib == NULL) {
        snprintf(err, errlen, "out of memory");
        return -ENOMEM;
    }
    eigcal_calib_init(calib);
    calib->width = width;
    calib->height = height;
    calib->model = *lens;
    snprintf(calib->tool, sizeof calib->tool, "%s", o->tool);
    snprintf(path, sizeof path, "%s/true_lens.json", dir);
    rc = eigcal_calib_write(path, calib, err, errlen) != 0 ? -EIO : 0;
    free(calib);
    return rc;
}

/* Rename the finished folder tmp to out; an old non-empty out is moved aside first so that a
 * failure keeps one of the two. */
static int put_in_place(const char *tmp, const char *out, struct eigcal_synth_result *res,
                        char *err, size_t errlen)
{
    char old[8300];
    int e;
    if (dir_nonempty(out) > 0) {
        snprintf(old, sizeof old, "%s.oldXXXXXX", tmp);
        if (mkdtemp(old) == NULL || rmdir(old) != 0 || rename(out, old) != 0) {
            e = errno;
            snprintf(err, errlen, "cannot move the old %s aside: %s", out, strerror(e));
            return -e;
        }
        if (rename(tmp, out) != 0) {
            e = errno;
            snprintf(err, errlen, "cannot rename %s to %s: %s", tmp, out, strerror(e));
            (void)rename(old, out);
            return -e;
        }
        if (remove_tree(old) != 0) {
            snprintf(err, errlen, "could not remove the old session at %s", old);
            res->old_left = 1;
        }
        return 0;
    }
    if (rename(tmp, out) != 0) {
        e = errno;
        snprintf(err, errlen, "cannot rename %s to %s: %s", tmp, out, strerror(e));
        return -e;
    }
    return 0;
}

int eigcal_synth_session_write(const char *out, const struct eigcal_model *lens, int width,
                               int height, const struct eigcal_synth_options *o,
                               struct eigcal_synth_result *res, char *err, size_t errlen)
{
    struct eigcal_screen *screens;
    char tmpdir[8200];
    int rc;

    memset(res, 0, sizeof *res);
    rc = dir_nonempty(out);
    if (rc < 0) {
        snprintf(err, errlen, "%s: cannot read the folder: %s", out, strerror(-rc));
        return rc;
    }
    if (rc > 0 && !o->force) {
        snprintf(err, errlen, "%s exists and is not empty; choose another folder or add "
                              "--force to replace it", out);
        return -EEXIST;
    }
    if (eigcal_render_visible_theta(lens, width, height, &res->theta_deg) != 0) {
        snprintf(err, errlen, "the lens gives no valid image");
        return -EINVAL;
    }
    if (o->render.max_theta_deg > 0.0 && res->theta_deg > o->render.max_theta_deg)
        res->theta_deg = o->render.max_theta_deg;
    screens = calloc((size_t)o->positions, sizeof *screens);
    if (screens == NULL) {
        snprintf(err, errlen, "out of memory");
        return -ENOMEM;
    }
    if (eigcal_render_positions_upto(lens, o->positions, o->screen_fov, res->theta_deg,
                                     screens) != o->positions) {
        snprintf(err, errlen, "cannot place %d screen positions for this lens", o->positions);
        free(screens);
        return -EINVAL;
    }
    if ((size_t)snprintf(tmpdir, sizeof tmpdir, "%s.tmpXXXXXX", out) >= sizeof tmpdir) {
        snprintf(err, errlen, "output folder name too long");
        free(screens);
        return -ENAMETOOLONG;
    }
    if (mkdtemp(tmpdir) == NULL) {
        rc = -errno;
        snprintf(err, errlen, "cannot create a temporary folder beside %s: %s", out,
                 strerror(-rc));
        free(screens);
        return rc;
    }
    (void)chmod(tmpdir, 0755);
    rc = render_into(tmpdir, lens, width, height, o, screens, res, err, errlen);
    free(screens);
    if (rc == 0)
        rc = put_in_place(tmpdir, out, res, err, errlen);
    if (rc != 0)
        (void)remove_tree(tmpdir);
    return rc;
}
