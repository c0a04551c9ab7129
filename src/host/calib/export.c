/*
 * Kannala-Brandt export of an eigcal calibration (see host/calib/export.h).
 *
 * The fit is linear: r = c0 theta + c1 theta^3 + ... + c4 theta^9 with fx = c0 and
 * k_j = c_j / c0, so least squares in r (pixels, the error users see) needs no iteration.
 * The odd-power basis is badly conditioned on [0, pi/2] (about 1e5 after scaling theta to
 * [0, 1]), so the normal equations (condition squared, 1e10) would cost five digits; the
 * rows are folded one at a time into a 5x5 triangle by Givens rotations instead (a QR
 * factorisation without storing the 2000 x 5 matrix), which keeps an exactly equidistant
 * lens at k = 0 to rounding.
 */
#include "host/calib/export.h"

#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "host/calib/export_text.h"
#include "host/util/atomic.h"
#include "host/util/errors.h"

#define DEG (EIGCAL_PI / 180.0)
#define NB 5            /* basis functions theta^1 .. theta^9 */
#define RANGE_STEP 0.05 /* degrees between error samples */

double eigcal_kb_radius(const struct eigcal_kb_fit *fit, double theta)
{
    double t2 = theta * theta;
    double poly = 1.0 + t2 * (fit->k[0] + t2 * (fit->k[1] + t2 * (fit->k[2] + t2 * fit->k[3])));
    return fit->fx * theta * poly;
}

/* d theta_d / d theta. */
static double kb_slope(const struct eigcal_kb_fit *fit, double theta)
{
    double t2 = theta * theta;
    return 1.0 + t2 * (3.0 * fit->k[0] + t2 * (5.0 * fit->k[1]
                 + t2 * (7.0 * fit->k[2] + t2 * 9.0 * fit->k[3])));
}

/* Fold the row (a, b) into the triangle R (row-major NB x NB) and rhs z by Givens rotations. */
static void givens_add(double R[NB * NB], double z[NB], double a[NB], double b)
{
    int i, j;
    for (i = 0; i < NB; i++) {
        double c, s, h, t;
        if (a[i] == 0.0) continue;
        h = hypot(R[i * NB + i], a[i]);
        c = R[i * NB + i] / h;
        s = a[i] / h;
        for (j = i; j < NB; j++) {
            t = R[i * NB + j];
            R[i * NB + j] = c * t + s * a[j];
            a[j] = -s * t + c * a[j];
        }
        t = z[i];
        z[i] = c * t + s * b;
        b = -s * t + c * b;
    }
}

static void measure_range(const struct eigcal_model *m, double r_max,
                          const struct eigcal_kb_fit *fit, double lo, double hi,
                          struct eigcal_kb_range *rg)
{
    double sum2 = 0.0;
    int i, n;
    rg->lo_deg = lo;
    rg->hi_deg = hi;
    rg->max_px = 0.0;
    rg->rms_px = 0.0;
    rg->count = 0;
    if (!(hi > lo)) return;
    n = (int)ceil((hi - lo) / RANGE_STEP);
    for (i = 0; i <= n; i++) {
        double th = (i == n ? hi : lo + RANGE_STEP * i) * DEG, r, e;
        if (eigcal_model_radius_bounded(m, th, r_max, &r) != EIGCAL_OK) continue;
        e = fabs(eigcal_kb_radius(fit, th) - r);
        if (e > rg->max_px) rg->max_px = e;
        sum2 += e * e;
        rg->count++;
    }
    if (rg->count > 0) rg->rms_px = sqrt(sum2 / rg->count);
}

/* The fit with core status codes, as the model routines it calls give them. */
static int fit_kb(const struct eigcal_model *m, double covered_rad, struct eigcal_kb_fit *fit)
{
    double R[NB * NB], z[NB], d[NB], a[NB];
    double theta_lim, r_lim, top, tfit, sum2 = 0.0, maxe = 0.0;
    int i, j, rc;

    if (!m || !fit) return EIGCAL_EINVAL;
    memset(fit, 0, sizeof *fit);
    rc = eigcal_model_check(m);
    if (rc != EIGCAL_OK) return rc;
    rc = eigcal_model_limits(m, &theta_lim, &r_lim);
    if (rc != EIGCAL_OK) return rc;
    top = theta_lim;
    if (covered_rad > 0.0 && covered_rad < top) top = covered_rad;
    tfit = top < EIGCAL_KB_THETA_MAX_DEG * DEG ? top : EIGCAL_KB_THETA_MAX_DEG * DEG;
    if (!(tfit >= 1.0 * DEG)) return EIGCAL_EDATA;

    /* theta = tfit t with t in (0, 1]: unknowns d_j = c_j tfit^(2j+1) */
    memset(R, 0, sizeof R);
    memset(z, 0, sizeof z);
    for (i = 1; i <= EIGCAL_KB_SAMPLES; i++) {
        double t = (double)i / EIGCAL_KB_SAMPLES, r, p = t;
        rc = eigcal_model_radius_bounded(m, t * tfit, r_lim, &r);
        if (rc != EIGCAL_OK) return rc;
        if (!isfinite(r)) return EIGCAL_ENONFINITE;
        for (j = 0; j < NB; j++) {
            a[j] = p;
            p *= t * t;
        }
        givens_add(R, z, a, r);
    }
    for (i = NB - 1; i >= 0; i--) {
        double s = z[i];
        for (j = i + 1; j < NB; j++) s -= R[i * NB + j] * d[j];
        if (!(fabs(R[i * NB + i]) > 0.0)) return EIGCAL_ESINGULAR;
        d[i] = s / R[i * NB + i];
    }
    fit->fx = d[0] / tfit;
    if (!(fit->fx > 0.0) || !isfinite(fit->fx)) return EIGCAL_ENONFINITE;
    for (j = 1; j < NB; j++) fit->k[j - 1] = d[j] / d[0] / pow(tfit, 2.0 * j);
    fit->fy = fit->fx;
    fit->cx = m->u0;
    fit->cy = m->v0;
    fit->theta_fit_deg = tfit / DEG;
    fit->theta_covered_deg = top / DEG;
    for (j = 0; j < 4; j++)
        if (!isfinite(fit->k[j])) return EIGCAL_ENONFINITE;

    for (i = 1; i <= EIGCAL_KB_SAMPLES; i++) {
        double th = tfit * i / EIGCAL_KB_SAMPLES, r, e;
        eigcal_model_radius_bounded(m, th, r_lim, &r);
        e = fabs(eigcal_kb_radius(fit, th) - r);
        if (e > maxe) maxe = e;
        sum2 += e * e;
    }
    fit->max_px = maxe;
    fit->rms_px = sqrt(sum2 / EIGCAL_KB_SAMPLES);

    fit->theta_monotone_deg = 180.0;
    for (i = 1; i * RANGE_STEP <= 180.0; i++)
        if (!(kb_slope(fit, i * RANGE_STEP * DEG) > 0.0)) {
            fit->theta_monotone_deg = i * RANGE_STEP;
            break;
        }

    for (j = 0; j < 3; j++) {
        double lo = 30.0 * j, hi = 30.0 * (j + 1);
        if (hi > fit->theta_covered_deg) hi = fit->theta_covered_deg;
        measure_range(m, r_lim, fit, lo, hi, &fit->range[j]);
        fit->range[j].hi_deg = hi > lo ? hi : 30.0 * (j + 1);
    }
    measure_range(m, r_lim, fit, 90.0, fit->theta_covered_deg, &fit->range[3]);
    return EIGCAL_OK;
}

int eigcal_export_fit_kb(const struct eigcal_model *m, double covered_rad,
                         struct eigcal_kb_fit *fit, char *err, size_t errlen)
{
    int rc = fit_kb(m, covered_rad, fit);

    if (rc != EIGCAL_OK) {
        eigcal_set_err(err, errlen, "the Kannala-Brandt fit failed (%s)", eigcal_strerror(rc));
        return eigcal_host_errno(rc);
    }
    return 0;
}

double eigcal_export_covered(const struct eigcal_calib *c)
{
    if (c && c->has_coverage && isfinite(c->coverage.theta_max_deg)
        && c->coverage.theta_max_deg > 0.0)
        return c->coverage.theta_max_deg * DEG;
    return 0.0;
}

void eigcal_export_report(FILE *out, const struct eigcal_kb_fit *fit, const char *prefix)
{
    const char *p = prefix ? prefix : "";
    int j;
    fprintf(out, "%sKannala-Brandt fit (OpenCV fisheye, ROS equidistant): fx = fy = %.6f px, "
            "cx = %.6f, cy = %.6f\n", p, fit->fx, fit->cx, fit->cy);
    fprintf(out, "%s  k1 = %.9g, k2 = %.9g, k3 = %.9g, k4 = %.9g\n", p, fit->k[0], fit->k[1],
            fit->k[2], fit->k[3]);
    fprintf(out, "%s  fitted to eigcal's r(theta) over theta 0-%.1f deg (%d samples; covered "
            "%.1f deg): max %.4g px, RMS %.4g px\n", p, fit->theta_fit_deg, EIGCAL_KB_SAMPLES,
            fit->theta_covered_deg, fit->max_px, fit->rms_px);
    fprintf(out, "%s  error |r_KB - r_eigcal| by theta range:\n", p);
    for (j = 0; j < 3; j++) {
        const struct eigcal_kb_range *rg = &fit->range[j];
        if (rg->count == 0)
            fprintf(out, "%s    %2.0f-%2.0f deg: not covered\n", p, 30.0 * j, 30.0 * (j + 1));
        else
            fprintf(out, "%s    %2.0f-%2.0f deg: max %.4g px, RMS %.4g px%s\n", p, rg->lo_deg,
                    30.0 * (j + 1), rg->max_px, rg->rms_px,
                    rg->hi_deg < 30.0 * (j + 1) ? " (covered part only)" : "");
    }
    if (fit->range[3].count == 0)
        fprintf(out, "%s    beyond 90 deg: not covered by this calibration\n", p);
    else
        fprintf(out, "%s    beyond 90 deg (90-%.1f deg, polynomial extrapolated): max %.4g px, "
                "RMS %.4g px: NOT USABLE\n", p, fit->range[3].hi_deg, fit->range[3].max_px,
                fit->range[3].rms_px);
    fprintf(out, "%s  validity: this model holds below 90 deg only. OpenCV and ROS project a "
            "ray through\n%s  the pinhole plane (theta = atan(r)), so rays at 90 deg or more "
            "cannot be projected\n%s  or undistorted%s\n", p, p, p,
            fit->theta_covered_deg > 90.0 ? ": the part of this lens's field beyond 90 deg is "
            "lost in this format." : "; this calibration stays within that range.");
    if (fit->theta_monotone_deg < fit->theta_fit_deg)
        fprintf(out, "%s  warning: theta_d stops increasing at %.1f deg, inside the fitted "
                "range: cv::fisheye::undistortPoints is unreliable beyond it\n", p,
                fit->theta_monotone_deg);
}

void eigcal_export_pinhole(double fx, double fy, double cx, double cy, double K[9],
                           double P[12])
{
    memset(K, 0, 9 * sizeof *K);
    memset(P, 0, 12 * sizeof *P);
    K[0] = P[0] = fx;
    K[2] = P[2] = cx;
    K[4] = P[5] = fy;
    K[5] = P[6] = cy;
    K[8] = P[10] = 1.0;
}

/* theta of theta_d by the fit (Newton from theta_d, kept in a bracket by bisection), or -1
 * when theta_d is beyond the fit's monotone part or 90 degrees. */
static double kb_theta(const struct eigcal_kb_fit *fit, double theta_d)
{
    double lo = 0.0, hi = fit->theta_monotone_deg > 0.0 ? fit->theta_monotone_deg * DEG : EIGCAL_PI;
    double t = theta_d;
    int i;
    if (hi > 0.5 * EIGCAL_PI) hi = 0.5 * EIGCAL_PI;
    if (!(eigcal_kb_radius(fit, hi) / fit->fx > theta_d)) return -1.0;
    if (!(t > lo && t < hi)) t = 0.5 * (lo + hi);
    for (i = 0; i < 200; i++) {
        double g = eigcal_kb_radius(fit, t) / fit->fx - theta_d, step;
        if (g > 0.0) hi = t;
        else lo = t;
        step = g / kb_slope(fit, t);
        t -= step;
        if (!(t > lo && t < hi)) t = 0.5 * (lo + hi);
        if (fabs(step) < 1e-15 || hi - lo < 1e-15) break;
    }
    return t;
}

int eigcal_export_ros_projection(const struct eigcal_calib *c, struct eigcal_kb_fit *fit,
                                 double balance, double view_fov_deg, char *err, size_t errlen)
{
    double px[4][2], cn[2] = { 0.0, 0.0 }, f[4], flo, fhi, fb, mnx, mxx, mny, mxy;
    int w, h, i, clamped = 0;

    if (!c || !fit || !(fit->fx > 0.0) || c->width <= 0 || c->height <= 0) {
        eigcal_set_err(err, errlen, "bad arguments");
        return -EINVAL;
    }
    w = c->width;
    h = c->height;
    memset(fit->P, 0, sizeof fit->P);
    fit->P[10] = 1.0;
    if (view_fov_deg != 0.0) {
        if (!(view_fov_deg > 0.0 && view_fov_deg < 180.0)) {
            eigcal_set_err(err, errlen, "the view field of view %g deg is not in (0, 180)",
                           view_fov_deg);
            return -EINVAL;
        }
        fit->P[0] = fit->P[5] = 0.5 * w / tan(0.5 * view_fov_deg * DEG);
        fit->P[2] = 0.5 * (w - 1);
        fit->P[6] = 0.5 * (h - 1);
        return 0;
    }
    if (!(balance >= 0.0 && balance <= 1.0)) {
        eigcal_set_err(err, errlen, "the balance %g is not in [0, 1]", balance);
        return -EINVAL;
    }
    px[0][0] = w / 2; px[0][1] = 0;
    px[1][0] = w;     px[1][1] = h / 2;
    px[2][0] = w / 2; px[2][1] = h;
    px[3][0] = 0;     px[3][1] = h / 2;
    for (i = 0; i < 4; i++) {
        double x = (px[i][0] - fit->cx) / fit->fx, y = (px[i][1] - fit->cy) / fit->fy;
        double td = hypot(x, y), th, s;
        /* cv::fisheye::undistortPoints clamps theta_d to pi/2 (and divides by the clamped
         * value below): done the same way, so that P is the one OpenCV users get */
        if (td > 0.5 * EIGCAL_PI) {
            td = 0.5 * EIGCAL_PI;
            clamped++;
        }
        th = td > 0.0 ? kb_theta(fit, td) : 0.0;
        if (th < 0.0 || th >= 0.5 * EIGCAL_PI - 1e-9) {
            eigcal_set_err(err, errlen, "the image edge midpoint (%g, %g) lies at or beyond 90 "
                           "degrees of the Kannala-Brandt fit, where OpenCV cannot undistort "
                           "it, so --balance has no meaning for this lens; give --view-fov DEG",
                           px[i][0], px[i][1]);
            return -EINVAL;
        }
        s = td > 0.0 ? tan(th) / td : 1.0;
        px[i][0] = x * s;
        px[i][1] = y * s;
        cn[0] += 0.25 * px[i][0];
        cn[1] += 0.25 * px[i][1];
    }
    /* fx = fy: OpenCV's aspect ratio is 1 */
    mnx = mxx = px[0][0];
    mny = mxy = px[0][1];
    for (i = 1; i < 4; i++) {
        mnx = fmin(mnx, px[i][0]); mxx = fmax(mxx, px[i][0]);
        mny = fmin(mny, px[i][1]); mxy = fmax(mxy, px[i][1]);
    }
    f[0] = 0.5 * w / (cn[0] - mnx);
    f[1] = 0.5 * w / (mxx - cn[0]);
    f[2] = 0.5 * h / (cn[1] - mny);
    f[3] = 0.5 * h / (mxy - cn[1]);
    flo = fhi = f[0];
    for (i = 1; i < 4; i++) {
        flo = fmin(flo, f[i]);
        fhi = fmax(fhi, f[i]);
    }
    fb = balance * flo + (1.0 - balance) * fhi;
    if (!(fb > 0.0) || !isfinite(fb)) {
        eigcal_set_err(err, errlen, "the balanced focal length is not finite");
        return -EINVAL;
    }
    fit->P[0] = fit->P[5] = fb;
    fit->P[2] = -cn[0] * fb + 0.5 * w;
    fit->P[6] = -cn[1] * fb + 0.5 * h;
    if (clamped) {
        eigcal_set_err(err, errlen, "%d of the 4 image edge midpoints lie beyond theta_d = pi/2 "
                       "(r > fx pi/2), where OpenCV clamps them to theta_d = pi/2: P is "
                       "OpenCV's, but those midpoints are not where the balance puts them",
                       clamped);
        return 1;
    }
    return 0;
}

void eigcal_export_put_num(FILE *f, double v)
{
    ex_put_num(f, v);
}

void eigcal_export_put_list(FILE *f, const double *v, int n)
{
    ex_put_list(f, v, n, "[ ", " ]\n");
}

static int name_ok(const char *s)
{
    if (!s || !*s) return 0;
    for (; *s; s++)
        if (!((*s >= 'a' && *s <= 'z') || (*s >= 'A' && *s <= 'Z') || (*s >= '0' && *s <= '9')
              || *s == '_' || *s == '-'))
            return 0;
    return 1;
}

/* What the OpenCV and ROS texts are written from. */
struct kb_text {
    const struct eigcal_calib *c;
    const struct eigcal_kb_fit *fit;
    int format;
    const char *camera_name;
};

/* label, then the n numbers as a YAML flow list and a newline. */
static void put_list(FILE *f, const char *label, const double *v, int n)
{
    fputs(label, f);
    ex_put_list(f, v, n, "[ ", " ]\n");
}

static void write_kb(FILE *f, const void *arg)
{
    const struct kb_text *a = arg;
    const struct eigcal_calib *c = a->c;
    const struct eigcal_kb_fit *fit = a->fit;
    double K[9], P[12], Rm[9] = { 1, 0, 0, 0, 1, 0, 0, 0, 1 };

    eigcal_export_pinhole(fit->fx, fit->fy, fit->cx, fit->cy, K, P);
    if (fit->P[10] == 1.0) memcpy(P, fit->P, sizeof P); /* --balance or --view-fov */
    if (a->format == EIGCAL_EXPORT_OPENCV) {
        fputs("%YAML:1.0\n---\n", f);
        fputs("# OpenCV fisheye (cv::fisheye, Kannala-Brandt) camera from an eigcal calibration:\n"
              "#   cv::FileStorage fs(\"cam.yaml\", cv::FileStorage::READ);\n"
              "#   fs[\"camera_matrix\"] >> K; fs[\"distortion_coefficients\"] >> D;\n", f);
    } else {
        fputs("# ROS camera_info (camera_info_manager / camera_calibration_parsers file), "
              "distortion_model\n# equidistant (Kannala-Brandt), from an eigcal calibration. "
              "width, height, D, K, R, P\n# repeat it as the sensor_msgs/CameraInfo fields.\n", f);
    }
    eigcal_export_report(f, fit, "# ");
    fprintf(f, "image_width: %d\nimage_height: %d\n", c->width, c->height);
    if (a->format == EIGCAL_EXPORT_OPENCV) {
        put_list(f, "camera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n"
                 "   data: ", K, 9);
        put_list(f, "distortion_coefficients: !!opencv-matrix\n   rows: 4\n   cols: 1\n   dt: d\n"
                 "   data: ", fit->k, 4);
        fputs("distortion_model: fisheye\n", f);
    } else {
        fprintf(f, "camera_name: %s\n", a->camera_name);
        put_list(f, "camera_matrix:\n  rows: 3\n  cols: 3\n  data: ", K, 9);
        fputs("distortion_model: equidistant\n", f);
        put_list(f, "distortion_coefficients:\n  rows: 1\n  cols: 4\n  data: ", fit->k, 4);
        put_list(f, "rectification_matrix:\n  rows: 3\n  cols: 3\n  data: ", Rm, 9);
        put_list(f, "projection_matrix:\n  rows: 3\n  cols: 4\n  data: ", P, 12);
        fprintf(f, "width: %d\nheight: %d\n", c->width, c->height);
        put_list(f, "D: ", fit->k, 4);
        put_list(f, "K: ", K, 9);
        put_list(f, "R: ", Rm, 9);
        put_list(f, "P: ", P, 12);
    }
    ex_put_labeled(f, "fit_theta_max_deg: ", fit->theta_fit_deg);
    ex_put_labeled(f, "\nfit_max_error_px: ", fit->max_px);
    ex_put_labeled(f, "\nfit_rms_error_px: ", fit->rms_px);
    fputs("\nvalid_theta_max_deg: 90.0\n", f);
}

int eigcal_export_format(const struct eigcal_calib *c, const struct eigcal_kb_fit *fit,
                         int format, const char *camera_name, char **text, char *err,
                         size_t errlen)
{
    struct kb_text a;
    int j;

    if (text) *text = NULL;
    if (!c || !fit || !text) {
        snprintf(err, errlen, "missing argument");
        return -EINVAL;
    }
    if (format != EIGCAL_EXPORT_OPENCV && format != EIGCAL_EXPORT_ROS) {
        snprintf(err, errlen, "unknown export format %d", format);
        return -EINVAL;
    }
    if (!camera_name) camera_name = "eigcal";
    if (!name_ok(camera_name)) {
        snprintf(err, errlen, "camera name must be letters, digits, '_' or '-'");
        return -EINVAL;
    }
    if (!(fit->fx > 0.0) || !isfinite(fit->fx) || !isfinite(fit->cx) || !isfinite(fit->cy)) {
        snprintf(err, errlen, "the fit is not valid (fx %g)", fit->fx);
        return -EINVAL;
    }
    for (j = 0; j < 4; j++)
        if (!isfinite(fit->k[j])) {
            snprintf(err, errlen, "the fit is not valid (k%d is not finite)", j + 1);
            return -EINVAL;
        }
    a.c = c;
    a.fit = fit;
    a.format = format;
    a.camera_name = camera_name;
    return ex_text(write_kb, &a, text, err, errlen);
}

int eigcal_export_write(const char *path, const struct eigcal_calib *c,
                        const struct eigcal_kb_fit *fit, int format, const char *camera_name,
                        char *err, size_t errlen)
{
    char *text = NULL;
    int rc = eigcal_export_format(c, fit, format, camera_name, &text, err, errlen);

    return ex_write_text(path, rc, text, err, errlen);
}
