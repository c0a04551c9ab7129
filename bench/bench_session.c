/* bench session: the whole job on a rendered 10-position 640x480 session: extraction and
 * fit through the library (the extraction on every core, its default; the fit on one), and
 * the eigcal-calibrate command with its defaults (automatic degree, rejection, report off).
 * The session is rendered by eigcal-synth. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "eigcal/lm.h"
#include "host/extract/extract.h"
#include "host/io/lines_io.h"

static double now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

int main(void)
{
    char dir[] = "/tmp/eigcal-bench-session-XXXXXX", cmd[512], err[4400];
    struct eigcal_extract_options eo;
    struct eigcal_lineset ls;
    struct eigcal_lines L;
    struct eigcal_model m;
    struct eigcal_lm_options o = eigcal_lm_options_default();
    struct eigcal_lm_report rep;
    double t0, t_ex, t_fit, t_cmd, *work;
    size_t n;
    const int K = 2;

    if (!mkdtemp(dir)) return 1;
    snprintf(cmd, sizeof cmd, "build/bin/eigcal-synth --seed 1 --force -o %s/s > /dev/null 2>&1", dir);
    if (system(cmd) != 0) { fprintf(stderr, "bench session: eigcal-synth failed (run from the source tree after make)\n"); return 1; }
    snprintf(cmd, sizeof cmd, "%s/s", dir);
    eigcal_extract_options_default(&eo);
    t0 = now();
    if (eigcal_extract_session(cmd, &eo, &ls, NULL, err, sizeof err) != 0) { fprintf(stderr, "%s\n", err); return 1; }
    t_ex = now() - t0;
    eigcal_lineset_prune_groups(&ls, 2);
    L = eigcal_lineset_view(&ls);
    n = eigcal_lm_work_doubles(K + 3, L.nlines);
    work = malloc(n * sizeof *work);
    t0 = now();
    eigcal_guess(&m, EIGCAL_PROJ_STEREOGRAPHIC, ls.width, ls.height, &L, NULL, 0.0);
    if (eigcal_calibrate(&m, &L, K, &o, &rep, work, n) != EIGCAL_OK) { fprintf(stderr, "fit failed\n"); return 1; }
    t_fit = now() - t0;
    snprintf(cmd, sizeof cmd, "build/bin/eigcal-calibrate %s/s -o %s/c.json --quiet 2>/dev/null", dir, dir);
    t0 = now();
    if (system(cmd) != 0) { fprintf(stderr, "eigcal-calibrate failed\n"); return 1; }
    t_cmd = now() - t0;
    printf("# %d lines, %d points from 60 frames; fit K=%d: %d iterations\n", ls.nlines, ls.npoints, K, rep.total_iterations);
    printf("bench session 10 positions 640x480: %.2f s (extraction %.2f s + fit %.2f s) vs target 5 s (%.1fx under)\n",
           t_ex + t_fit, t_ex, t_fit, 5.0 / (t_ex + t_fit));
    printf("bench session eigcal-calibrate defaults: %.2f s (automatic degree) vs target 5 s (%.1fx under)\n", t_cmd, 5.0 / t_cmd);
    free(work);
    eigcal_lineset_free(&ls);
    snprintf(cmd, sizeof cmd, "rm -rf %s", dir);
    return system(cmd) == 0 ? 0 : 1;
}
