/* bench extract: a session's work per stripe frame (frames rendered in memory by
 * host/synth/render.h), done as eigcal_extract_session does it: references built once per
 * position and shared by its four stripe frames, rebuilt in place from one position to the
 * next, the gamma estimated at the first position and given to the others (here the first
 * position is estimated at each of its repetitions: a third of the builds, against a tenth
 * in a 10-position session), each frame checked and traced (eigcal_extract_frame_checked),
 * at 640x480 and 1280x800 (best of the repetitions of each position), and
 * eigcal_extract_session over a 10-position 640x480 session folder (PNG decoding included).
 * The per-frame times are CPU time of this process on one core, so a busy machine does not
 * inflate them; the session runs on one thread and on all cores in turn (wall time, best of
 * five each, interleaved). */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <dirent.h>
#include <sys/stat.h>
#include <unistd.h>

#include "eigcal/model.h"
#include "host/extract/extract.h"
#include "host/io/png_io.h"
#include "host/synth/render.h"
#include "host/io/session.h"
#include "fsutil.h"

#define NANGLES 4
#define PERIOD 0.1

static double wall_now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static double cpu_now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

/* The eigcal-synth default lens, scaled to the image width. */
static int make_lens(int w, int h, struct eigcal_model *m)
{
    double s = (double)w / 640.0;
    if (eigcal_model_init(m, EIGCAL_PROJ_STEREOGRAPHIC, 150.0 * s, 321.3 * s,
                          238.2 * (double)h / 480.0, 150.0 * s) != EIGCAL_OK ||
        eigcal_model_set_degree(m, 2) != EIGCAL_OK)
        return -1;
    m->a[0] = -0.01;
    m->a[1] = 0.002;
    return 0;
}

static const double angles[NANGLES] = {0.0, 45.0, 90.0, 135.0};

/* Render white, black and the stripes of screen sc into f[0..NANGLES+1]. */
static int render_position(struct eigcal_renderer *r, const struct eigcal_screen *sc,
                           const struct eigcal_render_options *base, struct eigcal_grayf *f)
{
    struct eigcal_render_options o = *base;
    o.frame = 1;
    if (eigcal_renderer_frame(r, sc, EIGCAL_PATTERN_WHITE, 0.0, PERIOD, &o, &f[0]) != EIGCAL_OK)
        return -1;
    o.frame = 2;
    if (eigcal_renderer_frame(r, sc, EIGCAL_PATTERN_BLACK, 0.0, PERIOD, &o, &f[1]) != EIGCAL_OK)
        return -1;
    for (int k = 0; k < NANGLES; k++) {
        o.frame = 3 + k;
        if (eigcal_renderer_frame(r, sc, EIGCAL_PATTERN_STRIPES, angles[k], PERIOD, &o,
                                  &f[2 + k]) != EIGCAL_OK)
            return -1;
    }
    return 0;
}

/* ms per stripe frame (references included, shared by the position's frames) over the
 * positions pos[0..npos), each the best of reps repetitions (the machine is shared). */
static int bench_frames(int w, int h, const int *pos, int npos, int reps, double *ms_frame,
                        double *ms_refs, double *ms_edges, long *lines)
{
    struct eigcal_model lens;
    struct eigcal_screen scr[10];
    struct eigcal_render_options ro;
    struct eigcal_renderer *r = NULL;
    struct eigcal_extract_options o;
    struct eigcal_extract_refs *refs = malloc(sizeof *refs);
    char err[512];
    double t_refs = 0.0, t_frames = 0.0, gamma = 0.0;
    long nframes = 0, nlines = 0;
    if (refs == NULL || make_lens(w, h, &lens) != 0 ||
        eigcal_render_positions(&lens, 10, 60.0, scr) != 10)
        return -1;
    eigcal_render_options_default(&ro);
    eigcal_extract_options_default(&o);
    if (eigcal_renderer_create(&lens, w, h, &ro, &r) != EIGCAL_OK)
        return -1;
    for (int i = 0; i < npos; i++) {
        struct eigcal_grayf f[2 + NANGLES];
        const struct eigcal_grayf *sp[NANGLES];
        memset(f, 0, sizeof f);
        if (render_position(r, &scr[pos[i]], &ro, f) != 0)
            return -1;
        for (int k = 0; k < NANGLES; k++)
            sp[k] = &f[2 + k];
        double best_refs = 0.0, best_frames = 0.0;
        for (int rep = 0; rep < reps; rep++) {
            double t0 = cpu_now();
            int (*build)(struct eigcal_extract_refs *, const struct eigcal_grayf *,
                         const struct eigcal_grayf *, const struct eigcal_grayf *const *, int,
                         const struct eigcal_extract_options *, char *, size_t) =
                i == 0 && rep == 0 ? eigcal_extract_refs_build : eigcal_extract_refs_rebuild;
            o.gamma = i == 0 ? 0.0 : gamma;
            if (build(refs, &f[0], &f[1], sp, NANGLES, &o, err, sizeof err) != 0) {
                fprintf(stderr, "bench extract: %s\n", err);
                return -1;
            }
            if (i == 0)
                gamma = refs->gamma;
            double t1 = cpu_now();
            for (int k = 0; k < NANGLES; k++) {
                struct eigcal_chains ch;
                eigcal_chains_init(&ch);
                char why[300];
                int rc = eigcal_extract_frame_checked(refs, &f[2 + k], &o, &ch, NULL, why,
                                                      sizeof why, err, sizeof err);
                if (rc < 0) {
                    fprintf(stderr, "bench extract: %s\n", err);
                    return -1;
                }
                if (rc == 1 && rep == 0)
                    fprintf(stderr, "bench extract: %dx%d position %d angle %d left out: %s\n",
                            w, h, pos[i], k, why);
                if (rep == 0)
                    nlines += ch.nchains;
                eigcal_chains_free(&ch);
            }
            double t2 = cpu_now();
            if (rep == 0 || t2 - t0 < best_refs + best_frames) {
                best_refs = t1 - t0;
                best_frames = t2 - t1;
            }
        }
        t_refs += best_refs;
        t_frames += best_frames;
        nframes += NANGLES;
        for (int k = 0; k < 2 + NANGLES; k++)
            eigcal_grayf_free(&f[k]);
    }
    eigcal_renderer_free(r);
    eigcal_extract_refs_free(refs);
    free(refs);
    *ms_frame = 1e3 * (t_refs + t_frames) / (double)nframes;
    *ms_refs = 1e3 * t_refs / (double)npos;
    *ms_edges = 1e3 * t_frames / (double)nframes;
    *lines = nlines;
    return 0;
}

/* A 10-position 640x480 session folder, then eigcal_extract_session over it. */
static int bench_session(double *seconds, double wall[2], int *nlines, long *npoints)
{
    struct eigcal_model lens;
    struct eigcal_screen scr[10];
    struct eigcal_render_options ro;
    struct eigcal_renderer *r = NULL;
    struct eigcal_session s;
    char dir[64] = "/tmp/eigcal-bench-extract-XXXXXX", err[4200], file[64], path[4200];
    if (mkdtemp(dir) == NULL || make_lens(640, 480, &lens) != 0 ||
        eigcal_render_positions(&lens, 10, 60.0, scr) != 10)
        return -1;
    eigcal_render_options_default(&ro);
    if (eigcal_renderer_create(&lens, 640, 480, &ro, &r) != EIGCAL_OK)
        return -1;
    eigcal_session_init(&s, 640, 480);
    for (int p = 0; p < 10; p++) {
        struct eigcal_grayf f[2 + NANGLES];
        memset(f, 0, sizeof f);
        if (render_position(r, &scr[p], &ro, f) != 0)
            return -1;
        for (int k = 0; k < 2 + NANGLES; k++) {
            if (k < 2)
                snprintf(file, sizeof file, "p%03d_%s.png", p, k == 0 ? "white" : "black");
            else
                snprintf(file, sizeof file, "p%03d_a%03d.png", p, (int)angles[k - 2]);
            snprintf(path, sizeof path, "%s/%s", dir, file);
            if (eigcal_png_write_gray8(path, &f[k], err, sizeof err) != 0 ||
                eigcal_session_add(&s, p, k == 0 ? EIGCAL_PATTERN_WHITE
                                          : k == 1 ? EIGCAL_PATTERN_BLACK
                                                   : EIGCAL_PATTERN_STRIPES,
                                   k < 2 ? 0.0 : angles[k - 2], file) != 0) {
                fprintf(stderr, "bench extract: %s\n", err);
                return -1;
            }
            eigcal_grayf_free(&f[k]);
        }
    }
    eigcal_renderer_free(r);
    if (eigcal_session_write(dir, &s, err, sizeof err) != 0)
        return -1;
    eigcal_session_free(&s);

    struct eigcal_extract_options o;
    struct eigcal_lineset ls;
    eigcal_extract_options_default(&o);
    int rc = 0;
    wall[0] = wall[1] = 1e30;
    for (int rep = 0; rep < 5 && rc == 0; rep++)
        for (int t = 0; t < 2 && rc == 0; t++) {
            o.jobs = t == 0 ? 1 : 0;
            double c0 = cpu_now(), w0 = wall_now();
            rc = eigcal_extract_session(dir, &o, &ls, NULL, err, sizeof err);
            double dw = wall_now() - w0;
            if (t == 0 && rep == 0)
                *seconds = cpu_now() - c0;
            wall[t] = dw < wall[t] ? dw : wall[t];
            if (rc != 0)
                fprintf(stderr, "bench extract: %s\n", err);
            *nlines = ls.nlines;
            *npoints = ls.npoints;
            eigcal_lineset_free(&ls);
        }
    tu_remove_tree(dir);
    return rc;
}

int main(void)
{
    static const int pos[3] = {0, 2, 4};
    double ms, ms_refs, ms_edges, sec;
    long lines, points;
    int nl;
    if (bench_frames(640, 480, pos, 3, 5, &ms, &ms_refs, &ms_edges, &lines) != 0)
        return 1;
    printf("bench extract 640x480: %.2f ms/frame (edges %.2f ms per stripe frame + references "
           "and gamma %.2f ms per position of %d stripe frames; %ld lines; one core) vs "
           "target 3.00 ms/frame (%.2fx)\n", ms, ms_edges, ms_refs, NANGLES, lines, 3.0 / ms);
    if (bench_frames(1280, 800, pos, 3, 3, &ms, &ms_refs, &ms_edges, &lines) != 0)
        return 1;
    printf("bench extract 1280x800: %.2f ms/frame (edges %.2f ms per stripe frame + references "
           "and gamma %.2f ms per position of %d stripe frames; %ld lines; one core)\n",
           ms, ms_edges, ms_refs, NANGLES, lines);
    double wall[2];
    if (bench_session(&sec, wall, &nl, &points) != 0)
        return 1;
    printf("bench session 10 positions 640x480: %.3f s (60 PNG frames read, %d lines, %ld "
           "points; CPU time, one thread)\n", sec, nl, points);
    long cores = sysconf(_SC_NPROCESSORS_ONLN);
    printf("bench extract-session 10 positions 640x480: %.3f s (%ld threads, wall) vs 1 thread "
           "%.3f s (%.2fx)\n", wall[1], cores > 10 ? 10 : cores, wall[0], wall[0] / wall[1]);
    return 0;
}
