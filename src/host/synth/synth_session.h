/*
 * host/synth/synth_session.h: a whole synthetic calibration session (the session folder of the README's "File formats") rendered
 * into a folder, the work of eigcal-synth: the lens presets, the screen positions, one frame
 * per pattern and position, session.txt and the true lens as true_lens.json.
 *
 *   struct eigcal_synth_options o;
 *   struct eigcal_synth_result res;
 *   struct eigcal_model lens;
 *   char err[512];
 *   eigcal_synth_options_default(&o);
 *   eigcal_synth_default_lens(640, 480, &lens);
 *   if (eigcal_synth_session_write("sess", &lens, 640, 480, &o, &res, err, sizeof err) != 0)
 *       fprintf(stderr, "%s\n", err);
 *
 * The folder appears whole or not at all: the frames are rendered into a fresh folder beside
 * it, which is renamed into place (with force, an old folder is moved aside first and
 * removed only after the rename).
 */
#ifndef EIGCAL_HOST_SYNTH_SESSION_H
#define EIGCAL_HOST_SYNTH_SESSION_H

#include <stddef.h>

#include "eigcal/model.h"
#include "host/synth/render.h"

#define EIGCAL_SYNTH_MAX_ANGLES 32
#define EIGCAL_SYNTH_MAX_POSITIONS 1000

struct eigcal_synth_options {
    int positions;                           /* screen positions, 1..1000; default 10 */
    int nangles;                             /* stripe angles; default 4 */
    double angles[EIGCAL_SYNTH_MAX_ANGLES];  /* degrees; default 0, 45, 90, 135 */
    double period_px;    /* stripe period near the screen centre, px; default 30 */
    double screen_fov;   /* angle the screen subtends, degrees; default 60 */
    int white_black;     /* 1: a white and a black reference frame per position; default 1 */
    int force;           /* 1: replace a non-empty folder; default 0 */
    const char *tool;    /* recorded as the tool of true_lens.json; default "eigcal-synth" */
    struct eigcal_render_options render; /* eigcal_render_options_default */
};

struct eigcal_synth_result {
    int frames;        /* frames written */
    double theta_deg;  /* the largest incidence angle the positions reach for */
    int old_left;      /* 1: with force, the old folder could not be removed (err says where) */
};

void eigcal_synth_options_default(struct eigcal_synth_options *o);

/* The default lens of eigcal-synth, scaled from its 640x480 design by the width:
 * stereographic, f0 = f = 150 s, centre 1.8 s right of and 1.3 s above the image centre,
 * a = [-0.01, 0.002]. Returns 0 or a negative errno (-EINVAL: a bad size). */
int eigcal_synth_default_lens(int width, int height, struct eigcal_model *m);

/* A degree-0 circular fisheye of base projection proj whose image circle (95% of the shorter
 * side) spans fov_deg degrees, centred. Returns 0, or -EINVAL when the base
 * cannot reach half of fov_deg (or a bad size). */
int eigcal_synth_circle_lens(int proj, double fov_deg, int width, int height,
                             struct eigcal_model *m);

/* 0 when the n angles (degrees) name distinct frames (eigcal_cli_angle_tag), else -EINVAL
 * with the angle given twice in err. */
int eigcal_synth_check_angles(const double *angles, int n, char *err, size_t errlen);

/* Render the session of lens (an image of width x height) into folder out. Returns 0;
 * -EEXIST when out exists, is not empty and o->force is 0 (a usage error); -EINVAL when the
 * lens gives no image or the positions do not fit it; -ENOMEM; or the -errno of the failed
 * file operation. Every failure fills err and leaves out as it was. */
int eigcal_synth_session_write(const char *out, const struct eigcal_model *lens, int width,
                               int height, const struct eigcal_synth_options *o,
                               struct eigcal_synth_result *res, char *err, size_t errlen);

#endif
