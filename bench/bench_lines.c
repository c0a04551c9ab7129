/* bench lines: a large lines file, read and calibrated as eigcal-calibrate does it (guess,
 * f scan, degree ladder to K = 3 with statistical weights, uncertainty).
 *
 *   bench_lines [NLINES [--write FILE]]
 *
 * NLINES (default 100000) lines of exactly 20 points each: exact projections through a
 * stereographic lens with odd deviations of degree 3 (tests/support testutil lens 0) of stripe edges on
 * screens at NLINES / 36 random positions (4 stripe families of 9 lines each per position: a
 * group per family, the two orthogonal pairs per position). The text is formatted in memory, then the timed part parses it
 * (eigcal_lineset_parse, what eigcal_lineset_read does after reading the file) and
 * calibrates to the lens's degree. Prints
 *
 *   bench lines-read: T ms for N lines of 20 points (R ns/point; C ms CPU)
 *   bench lines-calibrate: T s for N lines of 20 points (C s CPU, I iterations, r(theta)
 *                          E px from the truth to 90 deg)
 *
 * with progress on stderr. Issue 9 asks for 10^5 lines of 20 points within 60 s. --write FILE
 * only writes the lines file (for timing eigcal-calibrate itself) and exits. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "eigcal/lm.h"
#include "host/io/lines_io.h"
#include "host/synth/synthlines.h"
#include "testutil.h"

#define POINTS 20

/* CPU seconds of this process: the machine the bench runs on may be shared. */
static double cpu_now(void)
{
    return (double)clock() / (double)CLOCKS_PER_SEC;
}

static double now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

/* Stripe edges on discs on screens at random positions, as host/synth/synthlines.c lays them
 * out but with POINTS points per line spread evenly over the line's run across the screen
 * (that generator samples 3000 steps per line, too slow for 10^5 lines). Screen centres
 * stay within 55 degrees of the axis and the screen spans +-25 degrees, so every point
 * lies well inside the lens's 95-degree image circle. */
static int make_lines(const struct tu_lens *lens, int nlines, struct eigcal_lineset *ls)
{
    const double h = tan(25.0 * EIGCAL_PI / 180.0), tcmax = 55.0 * EIGCAL_PI / 180.0;
    const double angles[4] = {0.0, 45.0, 90.0, 135.0};
    unsigned long long rng = 12345;
    double xy[2 * POINTS];
    int p, a, j, i, q;

    eigcal_lineset_init(ls, lens->width, lens->height);
    for (p = 0; ls->nlines < nlines; p++) {
        double tc = tcmax * sqrt(eigcal_rand_uniform(&rng)), ph = 2.0 * EIGCAL_PI * eigcal_rand_uniform(&rng);
        double roll = 2.0 * EIGCAL_PI * eigcal_rand_uniform(&rng), d[3], ex[3], ey[3], nrm;
        int g[4];
        d[0] = sin(tc) * cos(ph);
        d[1] = sin(tc) * sin(ph);
        d[2] = cos(tc);
        /* ex: horizontal unit vector across d, ey = d x ex, then the screen's roll */
        ex[0] = d[2];
        ex[1] = 0.0;
        ex[2] = -d[0];
        nrm = sqrt(ex[0] * ex[0] + ex[2] * ex[2]);
        ex[0] /= nrm;
        ex[2] /= nrm;
        ey[0] = d[1] * ex[2] - d[2] * ex[1];
        ey[1] = d[2] * ex[0] - d[0] * ex[2];
        ey[2] = d[0] * ex[1] - d[1] * ex[0];
        for (a = 0; a < 4; a++) {
            char attrs[64];
            snprintf(attrs, sizeof attrs, "position=%d angle=%g", p, angles[a]);
            g[a] = eigcal_lineset_add_group(ls, 1000 * p + (int)angles[a], attrs);
            if (g[a] < 0)
                goto nomem;
        }
        if (eigcal_lineset_add_ortho(ls, g[0], g[2]) != 0 || eigcal_lineset_add_ortho(ls, g[1], g[3]) != 0)
            goto nomem;
        for (a = 0; a < 4 && ls->nlines < nlines; a++) {
            double al = angles[a] * EIGCAL_PI / 180.0 + roll, u[3], w[3];
            for (q = 0; q < 3; q++) {
                u[q] = cos(al) * ex[q] + sin(al) * ey[q];
                w[q] = -sin(al) * ex[q] + cos(al) * ey[q];
            }
            for (j = 0; j < 9 && ls->nlines < nlines; j++) {
                /* offset t along w; the run s in [-s1, s1] keeps |t w + s u| inside a disc of
                 * radius h on the screen */
                double t = h * (-0.8 + 1.6 * (double)j / 8.0), s1 = sqrt(h * h - t * t);
                int ok = 1;
                for (i = 0; i < POINTS && ok; i++) {
                    double s = -s1 + 2.0 * s1 * (double)i / (double)(POINTS - 1), X[3];
                    for (q = 0; q < 3; q++)
                        X[q] = d[q] + t * w[q] + s * u[q];
                    ok = eigcal_model_project(&lens->model, X, &xy[2 * i], &xy[2 * i + 1]) == EIGCAL_OK;
                }
                if (ok && eigcal_lineset_add_line(ls, g[a], POINTS, xy) < 0)
                    goto nomem;
            }
        }
    }
    if (eigcal_lineset_prune_groups(ls, 2) < 0)
        goto nomem;
    return 0;
nomem:
    eigcal_lineset_free(ls);
    fprintf(stderr, "bench lines: out of memory\n");
    return -1;
}

static void progress(void *user, const struct eigcal_lm_iter *it)
{
    double t0 = *(const double *)user;
    fprintf(stderr, "\rbench lines: degree %d iteration %d (%s) J = %.6g, %.1f s   ", it->degree,
            it->iteration, it->accepted ? "accepted" : "rejected", it->total, now() - t0);
}

int main(int argc, char **argv)
{
    struct tu_lens lens;
    struct eigcal_lineset src, ls;
    struct eigcal_lines L;
    struct eigcal_model m;
    struct eigcal_lm_options o = eigcal_lm_options_default();
    struct eigcal_lm_report rep;
    char *text, err[512];
    size_t len, n;
    double *work, *lw, *ow, t0, c0, t_read, t_cal, c_read, c_cal, cov[36], sd[6];
    int nlines = argc > 1 ? atoi(argv[1]) : 100000, rc;

    if (nlines < 36) {
        fprintf(stderr, "usage: bench_lines [NLINES >= 36 [--write FILE]]\n");
        return 2;
    }
    tu_lens(0, &lens);
    fprintf(stderr, "bench lines: generating %d lines of %d points\n", nlines, POINTS);
    if (make_lines(&lens, nlines, &src) != 0)
        return 1;
    if (eigcal_lineset_format(&src, &text, &len, err, sizeof err) != 0) {
        fprintf(stderr, "bench lines: %s\n", err);
        return 1;
    }
    eigcal_lineset_free(&src);
    if (argc > 3 && strcmp(argv[2], "--write") == 0) {
        FILE *f = fopen(argv[3], "wb");
        rc = f != NULL && fwrite(text, 1, len, f) == len;
        if (f != NULL && fclose(f) != 0)
            rc = 0;
        free(text);
        if (!rc) {
            fprintf(stderr, "bench lines: cannot write %s\n", argv[3]);
            return 1;
        }
        return 0;
    }

    t0 = now();
    c0 = cpu_now();
    if (eigcal_lineset_parse(text, len, "bench", &ls, err, sizeof err) != 0) {
        fprintf(stderr, "bench lines: %s\n", err);
        return 1;
    }
    t_read = now() - t0;
    c_read = cpu_now() - c0;
    free(text);

    L = eigcal_lineset_view(&ls);
    n = eigcal_lm_work_doubles(6, L.nlines);
    work = malloc(n * sizeof *work);
    lw = malloc(sizeof *lw * (size_t)(L.nlines + 1));
    ow = malloc(sizeof *ow * (size_t)(L.northo + 1));
    if (work == NULL || lw == NULL || ow == NULL) {
        fprintf(stderr, "bench lines: out of memory\n");
        return 1;
    }
    o.line_weight_out = lw;
    o.ortho_weight_out = ow;
    o.progress = progress;
    o.user = &t0;
    t0 = now();
    c0 = cpu_now();
    rc = eigcal_guess(&m, EIGCAL_PROJ_STEREOGRAPHIC, ls.width, ls.height, &L, NULL, 0.0);
    if (rc == EIGCAL_OK) {
        fprintf(stderr, "bench lines: scanning the starting f (%.1f s)\n", now() - t0);
        eigcal_guess_scan(&m, &L, work, n);
        fprintf(stderr, "bench lines: degree ladder (%.1f s)\n", now() - t0);
        rc = eigcal_calibrate(&m, &L, 3, &o, &rep, work, n);
    }
    if (rc == EIGCAL_OK || rc == EIGCAL_ENOCONV) {
        struct eigcal_lines Lw = L;
        Lw.line_weight = lw;
        Lw.ortho_weight = ow;
        fprintf(stderr, "\nbench lines: uncertainty (%.1f s)\n", now() - t0);
        (void)eigcal_uncertainty(&m, &Lw, &o, &rep, cov, sd, work, n);
    }
    t_cal = now() - t0;
    c_cal = cpu_now() - c0;
    fprintf(stderr, "\n");
    if (rc != EIGCAL_OK && rc != EIGCAL_ENOCONV) {
        fprintf(stderr, "bench lines: calibration failed: %s\n", eigcal_strerror(rc));
        return 1;
    }
    printf("bench lines-read: %.1f ms for %d lines of %d points (%.1f ns/point; %.1f ms CPU)\n",
           1e3 * t_read, ls.nlines, POINTS, 1e9 * t_read / (double)ls.npoints, 1e3 * c_read);
    printf("bench lines-calibrate: %.2f s for %d lines of %d points (%.2f s CPU, %d iterations, "
           "r(theta) %.3g px from the truth to 90 deg; issue 9 target: 60 s for 100000)\n",
           t_cal, ls.nlines, POINTS, c_cal, rep.total_iterations,
           tu_rtheta_error(&m, &lens.model, 90.0));
    free(work);
    free(lw);
    free(ow);
    eigcal_lineset_free(&ls);
    return 0;
}
