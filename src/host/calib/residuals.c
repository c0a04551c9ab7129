#include <math.h>

#include "eigcal/eig3.h"
#include "host/calib/residuals.h"

int eigcal_line_residuals(const struct eigcal_model *m, const struct eigcal_lines *L,
                          double *line_rms, double *pts)
{
    int k, bad = 0;
    for (k = 0; k < L->nlines; k++) {
        double S[9] = {0}, ev[3], V[9], nrm[3], acc = 0.0;
        int i, a, b, ok = 1, i0 = L->line_start[k], i1 = L->line_start[k + 1];
        for (i = i0; i < i1 && ok; i++) {
            double r[3], w;
            if (eigcal_model_ray(m, L->xy[2 * i], L->xy[2 * i + 1], r, NULL) != EIGCAL_OK ||
                eigcal_model_ray_weight(m, L->xy[2 * i], L->xy[2 * i + 1], &w, NULL) != EIGCAL_OK)
                ok = 0;
            else
                for (a = 0; a < 3; a++)
                    for (b = 0; b < 3; b++) S[3 * a + b] += w * r[a] * r[b];
        }
        if (ok && eigcal_eig3_sym(S, ev, V) != EIGCAL_OK) ok = 0;
        if (!ok || i1 <= i0) {
            line_rms[k] = NAN;
            if (pts)
                for (i = i0; i < i1; i++) pts[i] = NAN;
            bad++;
            continue;
        }
        nrm[0] = V[0];
        nrm[1] = V[3];
        nrm[2] = V[6];
        for (i = i0; i < i1; i++) {
            double r[3], w, d;
            eigcal_model_ray(m, L->xy[2 * i], L->xy[2 * i + 1], r, NULL);
            eigcal_model_ray_weight(m, L->xy[2 * i], L->xy[2 * i + 1], &w, NULL);
            d = sqrt(w) * fabs(r[0] * nrm[0] + r[1] * nrm[1] + r[2] * nrm[2]);
            if (pts) pts[i] = d;
            acc += d * d;
        }
        line_rms[k] = sqrt(acc / (double)(i1 - i0));
    }
    return bad;
}
