#include "host/io/calib_io.h"

#include <errno.h>
#include <limits.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <jansson.h>

#include "host/util/atomic.h"

/* Copy s (at most smax bytes of it: a struct field need not hold a NUL) into dst (size n),
 * cutting it at a UTF-8 character boundary if it is too long. */
static void copy_cut(char *dst, size_t n, const char *s, size_t smax)
{
    size_t len = strnlen(s, smax);

    if (len >= n) {
        len = n - 1;
        while (len > 0 && ((unsigned char)s[len] & 0xC0) == 0x80)
            len--;
    }
    memcpy(dst, s, len);
    dst[len] = '\0';
}

void eigcal_calib_init(struct eigcal_calib *c)
{
    int k;

    memset(c, 0, sizeof *c);
    c->version = EIGCAL_CALIB_VERSION;
    c->model.projection = EIGCAL_PROJ_STEREOGRAPHIC;
    c->fit.degree = -1;
    c->fit.iterations = -1;
    c->fit.lines = c->fit.points = c->fit.groups = -1;
    c->fit.ortho_pairs = c->fit.rejected_lines = -1;
    for (k = 0; k < 3; k++)
        c->fit.gamma[k] = c->fit.cost[k] = c->fit.cost_initial[k] = NAN;
    c->std.u0 = c->std.v0 = c->std.f = NAN;
    for (k = 0; k < EIGCAL_MAX_DEGREE; k++)
        c->std.a[k] = NAN;
    c->coverage.theta_min_deg = c->coverage.theta_max_deg = NAN;
    c->coverage.valid_theta_max_deg = c->coverage.valid_r_max = NAN;
    c->residuals.rms_px = c->residuals.median_px = c->residuals.max_px = NAN;
    c->residuals.rms_rad = NAN;
    c->fit.skew_deg = c->fit.skew_se_deg = NAN;
    c->consistency.sigma_px = NAN;
    for (k = 0; k < 3; k++)
        c->consistency.cost[k] = c->consistency.dof[k] = c->consistency.leverage[k] =
            c->consistency.expected[k] = c->consistency.ratio[k] = NAN;
    c->std_resampled.u0 = c->std_resampled.v0 = c->std_resampled.f = NAN;
    for (k = 0; k < EIGCAL_MAX_DEGREE; k++)
        c->std_resampled.a[k] = NAN;
    c->resampled.n = c->resampled.failed = -1;
    c->r_theta_columns = 3;
    for (k = 0; k < EIGCAL_CALIB_MAX_RTHETA; k++)
        c->r_theta[k][3] = c->r_theta[k][4] = NAN;
}

int eigcal_calib_add_warning(struct eigcal_calib *c, const char *fmt, ...)
{
    char buf[EIGCAL_CALIB_WARNING_LEN * 2];
    va_list ap;

    if (c->nwarnings >= EIGCAL_CALIB_MAX_WARNINGS)
        return -ENOSPC;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    copy_cut(c->warnings[c->nwarnings], EIGCAL_CALIB_WARNING_LEN, buf, sizeof buf);
    c->nwarnings++;
    return 0;
}

/* ---- reader ---- */

struct rd {
    const char *name;
    char *err;
    size_t errlen;
};

/* "NAME: MSG" into the reader's err; -EINVAL. */
#define rerr(r, ...) eigcal_err_input((r)->err, (r)->errlen, (r)->name, 0, __VA_ARGS__)

enum {
    REQUIRED = 1,  /* the key must be there */
    POSITIVE = 2,  /* > 0 */
    NONNEG = 4,    /* >= 0 */
    NULL_NAN = 8   /* null reads as NaN (optional sections: "could not be estimated") */
};

/* The size of v, the array at sec.key (sec NULL: top level), into *n; anything but an array
 * is refused: it "must be what". */
static int get_array(struct rd *r, const json_t *v, const char *sec, const char *key,
                     const char *what, size_t *n)
{
    *n = json_array_size(v); /* 0 for anything but an array */
    if (!json_is_array(v))
        return rerr(r, "%s%s%s must be %s", sec != NULL ? sec : "", sec != NULL ? "." : "", key,
                    what);
    return 0;
}

/* A number at sec.key (sec NULL: top level). Missing and not REQUIRED: *out is untouched. */
static int get_real(struct rd *r, const json_t *obj, const char *sec, const char *key,
                    int flags, double *out)
{
    const json_t *v = json_object_get(obj, key);
    const char *dot = sec != NULL ? "." : "";
    const char *what = flags & POSITIVE ? "a positive number"
                       : flags & NONNEG ? "a non-negative number" : "a finite number";
    double x;

    if (sec == NULL)
        sec = "";
    if (v == NULL) {
        if (flags & REQUIRED)
            return rerr(r, "%s%s%s is missing: it must be %s", sec, dot, key, what);
        return 0;
    }
    if (json_is_null(v) && (flags & NULL_NAN)) {
        *out = NAN;
        return 0;
    }
    if (!json_is_number(v))
        return rerr(r, "%s%s%s must be %s", sec, dot, key, what);
    x = json_number_value(v);
    if (!isfinite(x) || ((flags & POSITIVE) && !(x > 0.0)) || ((flags & NONNEG) && x < 0.0))
        return rerr(r, "%s%s%s must be %s", sec, dot, key, what);
    *out = x;
    return 0;
}

/* An integer at sec.key in [lo, INT_MAX]. */
static int get_int(struct rd *r, const json_t *obj, const char *sec, const char *key,
                   int required, int lo, int *out)
{
    const json_t *v = json_object_get(obj, key);
    const char *what = lo > 0 ? "a positive integer" : lo == 0 ? "a non-negative integer"
                                                               : "an integer";
    json_int_t x;

    if (v == NULL) {
        if (required)
            return rerr(r, "%s.%s is missing: it must be %s", sec, key, what);
        return 0;
    }
    if (!json_is_integer(v))
        return rerr(r, "%s.%s must be %s", sec, key, what);
    x = json_integer_value(v);
    if (x < lo || x > INT_MAX)
        return rerr(r, "%s.%s must be %s (not %lld)", sec, key, what, (long long)x);
    *out = (int)x;
    return 0;
}

/* An optional informational string at sec.key, cut to fit. */
static int get_str(struct rd *r, const json_t *obj, const char *sec, const char *key, char *dst,
                   size_t n)
{
    const json_t *v = json_object_get(obj, key);

    if (v == NULL)
        return 0;
    if (!json_is_string(v))
        return rerr(r, "%s%s%s must be a string", sec != NULL ? sec : "", sec != NULL ? "." : "",
                    key);
    copy_cut(dst, n, json_string_value(v), SIZE_MAX);
    return 0;
}

/* An optional object section; *out NULL when it is absent. */
static int get_section(struct rd *r, const json_t *root, const char *key, json_t **out)
{
    json_t *v = json_object_get(root, key);

    *out = NULL;
    if (v == NULL)
        return 0;
    if (!json_is_object(v))
        return rerr(r, "%s must be an object", key);
    *out = v;
    return 0;
}

/* The members of the coverage and residuals sections, in the order of their structs (the
 * reader and the writer). */
static const char *const coverage_key[4] = {"theta_min_deg", "theta_max_deg",
                                            "valid_theta_max_deg", "valid_r_max"};
static const char *const residuals_key[4] = {"rms_px", "median_px", "max_px", "rms_rad"};

/* The optional section sec of root: n numbers key[i] (flags as get_real) into *out[i], in
 * order (the reader's put_nums); *has: whether the section is there. */
static int get_nums_section(struct rd *r, const json_t *root, const char *sec,
                            const char *const *key, int flags, double *const *out, int n,
                            int *has)
{
    json_t *s;
    int i;

    if (get_section(r, root, sec, &s) != 0)
        return -EINVAL;
    *has = s != NULL;
    for (i = 0; s != NULL && i < n; i++)
        if (get_real(r, s, sec, key[i], flags, out[i]) != 0)
            return -EINVAL;
    return 0;
}

/* The array sec.key of exactly n numbers (null allowed as NaN). */
static int get_triple(struct rd *r, const json_t *obj, const char *sec, const char *key,
                      double *out)
{
    const json_t *v = json_object_get(obj, key);
    size_t i;

    if (v == NULL)
        return 0;
    if (!json_is_array(v) || json_array_size(v) != 3)
        return rerr(r, "%s.%s must be an array of 3 numbers", sec, key);
    for (i = 0; i < 3; i++) {
        const json_t *e = json_array_get(v, i);
        if (json_is_null(e))
            out[i] = NAN;
        else if (json_is_number(e) && isfinite(json_number_value(e)))
            out[i] = json_number_value(e);
        else
            return rerr(r, "%s.%s[%zu] must be a finite number", sec, key, i);
    }
    return 0;
}

/* {"J1": .., "J2": .., "J3": ..} at fit.key. */
static int get_costs(struct rd *r, const json_t *fit, const char *key, double *out)
{
    static const char *names[3] = {"J1", "J2", "J3"};
    const json_t *v = json_object_get(fit, key);
    char sec[32];
    int k;

    if (v == NULL)
        return 0;
    snprintf(sec, sizeof sec, "fit.%s", key);
    if (!json_is_object(v))
        return rerr(r, "%s must be an object {\"J1\", \"J2\", \"J3\"}", sec);
    for (k = 0; k < 3; k++)
        if (get_real(r, v, sec, names[k], NONNEG | NULL_NAN, &out[k]) != 0)
            return -EINVAL;
    return 0;
}

static int read_model(struct rd *r, const json_t *root, struct eigcal_calib *c)
{
    const json_t *m = json_object_get(root, "model"), *v, *a;
    struct eigcal_model *mod = &c->model;
    size_t k, na;
    int proj;

    if (m == NULL)
        return rerr(r, "no \"model\" object: this file holds no lens model");
    if (!json_is_object(m))
        return rerr(r, "model must be an object");
    v = json_object_get(m, "projection");
    if (v == NULL)
        return rerr(r, "model.projection is missing: it must name the base projection "
                       "(stereographic, equidistant, equisolid, orthographic, perspective)");
    if (!json_is_string(v))
        return rerr(r, "model.projection must be a string");
    proj = eigcal_projection_from_name(json_string_value(v));
    if (proj < 0)
        return rerr(r, "model.projection \"%s\" is unknown: use stereographic, equidistant, "
                       "equisolid, orthographic or perspective",
                    json_string_value(v));
    mod->projection = proj;
    if (get_real(r, m, "model", "f0", REQUIRED | POSITIVE, &mod->f0) != 0 ||
        get_real(r, m, "model", "u0", REQUIRED, &mod->u0) != 0 ||
        get_real(r, m, "model", "v0", REQUIRED, &mod->v0) != 0 ||
        get_real(r, m, "model", "f", REQUIRED | POSITIVE, &mod->f) != 0)
        return -EINVAL;
    a = json_object_get(m, "a");
    na = 0;
    if (a != NULL) {
        if (get_array(r, a, "model", "a", "an array of numbers (may be empty)", &na) != 0)
            return -EINVAL;
        if (na > EIGCAL_MAX_DEGREE)
            return rerr(r, "model.a has %zu coefficients: degree too high (this eigcal supports "
                           "at most %d)",
                        na, EIGCAL_MAX_DEGREE);
        for (k = 0; k < na; k++) {
            const json_t *e = json_array_get(a, k);
            if (!json_is_number(e) || !isfinite(json_number_value(e)))
                return rerr(r, "model.a[%zu] must be a finite number", k);
            mod->a[k] = json_number_value(e);
        }
    }
    mod->degree = (int)na;
    if (eigcal_model_check(mod) != EIGCAL_OK)
        return rerr(r, "model is not a valid lens model (%s)",
                    eigcal_strerror(eigcal_model_check(mod)));
    return 0;
}

static int read_fit(struct rd *r, const json_t *s, struct eigcal_calib *c)
{
    struct eigcal_calib_fit *f = &c->fit;

    c->has_fit = 1;
    if (get_str(r, s, "fit", "constraints", f->constraints, sizeof f->constraints) != 0 ||
        get_int(r, s, "fit", "degree", 0, 0, &f->degree) != 0 ||
        get_int(r, s, "fit", "iterations", 0, 0, &f->iterations) != 0 ||
        get_str(r, s, "fit", "stop", f->stop, sizeof f->stop) != 0 ||
        get_str(r, s, "fit", "weighting", f->weighting, sizeof f->weighting) != 0 ||
        get_triple(r, s, "fit", "gamma", f->gamma) != 0 ||
        get_costs(r, s, "cost", f->cost) != 0 ||
        get_costs(r, s, "cost_initial", f->cost_initial) != 0 ||
        get_int(r, s, "fit", "lines", 0, 0, &f->lines) != 0 ||
        get_int(r, s, "fit", "points", 0, 0, &f->points) != 0 ||
        get_int(r, s, "fit", "groups", 0, 0, &f->groups) != 0 ||
        get_int(r, s, "fit", "ortho_pairs", 0, 0, &f->ortho_pairs) != 0 ||
        get_int(r, s, "fit", "rejected_lines", 0, 0, &f->rejected_lines) != 0 ||
        get_str(r, s, "fit", "degenerate_reason", f->degenerate_reason, sizeof f->degenerate_reason) != 0 ||
        get_str(r, s, "fit", "ortho", f->ortho, sizeof f->ortho) != 0 ||
        get_real(r, s, "fit", "skew_deg", NULL_NAN, &f->skew_deg) != 0 ||
        get_real(r, s, "fit", "skew_se_deg", NONNEG | NULL_NAN, &f->skew_se_deg) != 0)
        return -EINVAL;
    {
        const json_t *d = json_object_get(s, "degenerate");
        if (d != NULL && !json_is_boolean(d)) return rerr(r, "fit.degenerate must be true or false");
        f->degenerate = d != NULL && json_is_true(d);
    }
    return 0;
}

/* "std" or "std_resampled" (sec) into st. */
static int read_std(struct rd *r, const json_t *s, const char *sec, const struct eigcal_calib *c,
                    struct eigcal_calib_std *st)
{
    const json_t *a;
    size_t k, na;

    if (get_real(r, s, sec, "u0", NONNEG | NULL_NAN, &st->u0) != 0 ||
        get_real(r, s, sec, "v0", NONNEG | NULL_NAN, &st->v0) != 0 ||
        get_real(r, s, sec, "f", NONNEG | NULL_NAN, &st->f) != 0)
        return -EINVAL;
    a = json_object_get(s, "a");
    if (a == NULL)
        return 0;
    if (get_array(r, a, sec, "a", "an array of numbers", &na) != 0)
        return -EINVAL;
    if (na != (size_t)c->model.degree)
        return rerr(r, "%s.a has %zu entries but model.a has %d: they must match", sec, na,
                    c->model.degree);
    for (k = 0; k < na; k++) {
        const json_t *e = json_array_get(a, k);
        if (json_is_null(e))
            st->a[k] = NAN;
        else if (json_is_number(e) && json_number_value(e) >= 0.0)
            st->a[k] = json_number_value(e);
        else
            return rerr(r, "%s.a[%zu] must be a non-negative number", sec, k);
    }
    return 0;
}

static int read_consistency(struct rd *r, const json_t *s, struct eigcal_calib *c)
{
    static const char *names[3] = {"J1", "J2", "J3"};
    struct eigcal_calib_consistency *cs = &c->consistency;
    char sec[32];
    int k;

    c->has_consistency = 1;
    if (get_real(r, s, "consistency", "sigma_px", NONNEG | NULL_NAN, &cs->sigma_px) != 0)
        return -EINVAL;
    for (k = 0; k < 3; k++) {
        const json_t *t = json_object_get(s, names[k]);
        if (t == NULL)
            continue;
        snprintf(sec, sizeof sec, "consistency.%s", names[k]);
        if (!json_is_object(t))
            return rerr(r, "%s must be an object", sec);
        cs->used[k] = 1;
        if (get_real(r, t, sec, "cost", NONNEG | NULL_NAN, &cs->cost[k]) != 0 ||
            get_real(r, t, sec, "dof", NULL_NAN, &cs->dof[k]) != 0 ||
            get_real(r, t, sec, "leverage", NULL_NAN, &cs->leverage[k]) != 0 ||
            get_real(r, t, sec, "expected", NULL_NAN, &cs->expected[k]) != 0 ||
            get_real(r, t, sec, "ratio", NULL_NAN, &cs->ratio[k]) != 0)
            return -EINVAL;
    }
    return 0;
}

static int read_bow(struct rd *r, const json_t *s, struct eigcal_calib *c)
{
    const json_t *p = json_object_get(s, "positions");
    size_t i, n;
    char sec[48];

    if (p == NULL)
        return 0;
    if (get_array(r, p, "bow", "positions", "an array of objects", &n) != 0)
        return -EINVAL;
    for (i = 0; i < n; i++) {
        const json_t *e = json_array_get(p, i);
        struct eigcal_calib_bow b;
        snprintf(sec, sizeof sec, "bow.positions[%zu]", i);
        if (!json_is_object(e))
            return rerr(r, "%s must be an object", sec);
        b.position = -1;
        b.bow_px = b.se_px = b.rms_px = b.z = NAN;
        if (get_int(r, e, sec, "position", 0, 0, &b.position) != 0 ||
            get_real(r, e, sec, "bow_px", NULL_NAN, &b.bow_px) != 0 ||
            get_real(r, e, sec, "se_px", NONNEG | NULL_NAN, &b.se_px) != 0 ||
            get_real(r, e, sec, "rms_px", NONNEG | NULL_NAN, &b.rms_px) != 0 ||
            get_real(r, e, sec, "z", NULL_NAN, &b.z) != 0)
            return -EINVAL;
        if (c->nbow < EIGCAL_CALIB_MAX_BOW)
            c->bow[c->nbow++] = b;
    }
    return 0;
}

static int read_rtheta(struct rd *r, const json_t *v, struct eigcal_calib *c)
{
    size_t i, n, j;

    if (get_array(r, v, NULL, "r_theta", "an array of [theta_deg, r_px, r_std_px] rows",
                  &n) != 0)
        return -EINVAL;
    if (n > EIGCAL_CALIB_MAX_RTHETA)
        return rerr(r, "r_theta has %zu rows: at most %d are supported", n,
                    EIGCAL_CALIB_MAX_RTHETA);
    for (i = 0; i < n; i++) {
        const json_t *row = json_array_get(v, i);
        size_t nc = json_is_array(row) ? json_array_size(row) : 0;
        if (nc != 3 && nc != 5)
            return rerr(r, "r_theta[%zu] must be [theta_deg, r_px, r_std_px] or [theta_deg, r_px, "
                           "r_std_px, r_std_resampled_px, extrapolated]",
                        i);
        if (nc == 5)
            c->r_theta_columns = 5;
        for (j = 0; j < nc; j++) {
            const json_t *e = json_array_get(row, j);
            if (json_is_null(e))
                c->r_theta[i][j] = NAN;
            else if (j == 4 && json_is_boolean(e))
                c->r_theta[i][j] = json_is_true(e) ? 1.0 : 0.0;
            else if (json_is_number(e))
                c->r_theta[i][j] = json_number_value(e);
            else
                return rerr(r, "r_theta[%zu][%zu] must be a number", i, j);
        }
    }
    c->n_r_theta = (int)n;
    return 0;
}

static int read_warnings(struct rd *r, const json_t *v, struct eigcal_calib *c)
{
    size_t i, n;

    if (get_array(r, v, NULL, "warnings", "an array of strings", &n) != 0)
        return -EINVAL;
    for (i = 0; i < n; i++) {
        const json_t *e = json_array_get(v, i);
        if (!json_is_string(e))
            return rerr(r, "warnings[%zu] must be a string", i);
        if (c->nwarnings < EIGCAL_CALIB_MAX_WARNINGS)
            copy_cut(c->warnings[c->nwarnings++], EIGCAL_CALIB_WARNING_LEN,
                     json_string_value(e), SIZE_MAX);
    }
    return 0;
}

static int read_root(struct rd *r, const json_t *root, struct eigcal_calib *c)
{
    const json_t *v, *img;
    json_t *s;

    if (!json_is_object(root))
        return rerr(r, "the top level must be a JSON object: not a calibration file");
    v = json_object_get(root, "format");
    if (v == NULL)
        return rerr(r, "no \"format\" key: not an eigcal calibration file");
    if (!json_is_string(v) || strcmp(json_string_value(v), EIGCAL_CALIB_FORMAT) != 0)
        return rerr(r, "format is %s%s%s, not \"%s\": not an eigcal calibration file",
                    json_is_string(v) ? "\"" : "",
                    json_is_string(v) ? json_string_value(v) : "not a string",
                    json_is_string(v) ? "\"" : "", EIGCAL_CALIB_FORMAT);
    v = json_object_get(root, "version");
    if (v != NULL) {
        json_int_t ver;
        if (!json_is_integer(v))
            return rerr(r, "version must be an integer");
        ver = json_integer_value(v);
        if (ver > EIGCAL_CALIB_VERSION)
            return rerr(r, "calibration format version %lld is newer than this eigcal reads (%d): "
                           "update eigcal to read it",
                        (long long)ver, EIGCAL_CALIB_VERSION);
        if (ver < 1)
            return rerr(r, "version %lld is not valid (the first version is 1)", (long long)ver);
        c->version = (int)ver;
    }
    img = json_object_get(root, "image");
    if (img == NULL)
        return rerr(r, "no \"image\" object: the image size is part of the calibration");
    if (!json_is_object(img))
        return rerr(r, "image must be an object {\"width\", \"height\"}");
    if (get_int(r, img, "image", "width", 1, 1, &c->width) != 0 ||
        get_int(r, img, "image", "height", 1, 1, &c->height) != 0)
        return -EINVAL;
    if (read_model(r, root, c) != 0)
        return -EINVAL;

    if (get_section(r, root, "fit", &s) != 0 || (s != NULL && read_fit(r, s, c) != 0))
        return -EINVAL;
    if (get_section(r, root, "std", &s) != 0 || (s != NULL && read_std(r, s, "std", c, &c->std) != 0))
        return -EINVAL;
    c->has_std = s != NULL;
    if (get_section(r, root, "std_resampled", &s) != 0 ||
        (s != NULL && read_std(r, s, "std_resampled", c, &c->std_resampled) != 0))
        return -EINVAL;
    c->has_std_resampled = s != NULL;
    if (get_section(r, root, "resampled", &s) != 0)
        return -EINVAL;
    if (s != NULL) {
        c->has_resampled = 1;
        if (get_str(r, s, "resampled", "unit", c->resampled.unit, sizeof c->resampled.unit) != 0 ||
            get_int(r, s, "resampled", "n", 0, 0, &c->resampled.n) != 0 ||
            get_int(r, s, "resampled", "failed", 0, 0, &c->resampled.failed) != 0)
            return -EINVAL;
    }
    if (get_section(r, root, "consistency", &s) != 0 || (s != NULL && read_consistency(r, s, c) != 0))
        return -EINVAL;
    if (get_section(r, root, "bow", &s) != 0 || (s != NULL && read_bow(r, s, c) != 0))
        return -EINVAL;
    {
        struct eigcal_calib_coverage *cv = &c->coverage;
        struct eigcal_calib_residuals *rs = &c->residuals;
        double *const cov[4] = {&cv->theta_min_deg, &cv->theta_max_deg, &cv->valid_theta_max_deg,
                                &cv->valid_r_max};
        double *const res[4] = {&rs->rms_px, &rs->median_px, &rs->max_px, &rs->rms_rad};
        if (get_nums_section(r, root, "coverage", coverage_key, NULL_NAN, cov, 4,
                             &c->has_coverage) != 0 ||
            get_nums_section(r, root, "residuals", residuals_key, NONNEG | NULL_NAN, res, 4,
                             &c->has_residuals) != 0)
            return -EINVAL;
    }
    v = json_object_get(root, "r_theta");
    if (v != NULL && read_rtheta(r, v, c) != 0)
        return -EINVAL;
    v = json_object_get(root, "warnings");
    if (v != NULL && read_warnings(r, v, c) != 0)
        return -EINVAL;
    if (get_str(r, root, NULL, "tool", c->tool, sizeof c->tool) != 0 ||
        get_str(r, root, NULL, "input", c->input, sizeof c->input) != 0)
        return -EINVAL;
    return 0;
}

/* eigcal_calib_parse as an eigcal_file_parser. */
static int parse_file(const char *text, size_t len, const char *name, void *c, char *err,
                      size_t errlen)
{
    return eigcal_calib_parse(text, len, name, c, err, errlen);
}

int eigcal_calib_parse(const char *text, size_t len, const char *name, struct eigcal_calib *c,
                       char *err, size_t errlen)
{
    struct rd r;
    json_error_t jerr;
    json_t *root;
    int rc;

    r.name = name != NULL ? name : "calibration";
    r.err = err;
    r.errlen = errlen;
    eigcal_calib_init(c);
    if (text == NULL)
        return rerr(&r, "no text");
    /* jansson keeps every value as a separate node: an array of small numbers costs about
     * 20 times its text (measured: 28 MB of "0," took 548 MB, 1 MiB took 22 MB), hence the
     * limit before parsing. */
    if (len > EIGCAL_CALIB_MAX_BYTES) {
        eigcal_set_err(err, errlen, "%s is %zu bytes, more than the limit of %zu bytes for a "
                       "calibration file", r.name, len, (size_t)EIGCAL_CALIB_MAX_BYTES);
        return -EINVAL;
    }
    root = json_loadb(text, len, JSON_REJECT_DUPLICATES, &jerr);
    if (root == NULL) {
        eigcal_set_err(err, errlen, "%s:%d:%d: not valid JSON: %s", r.name, jerr.line, jerr.column,
                       jerr.text);
        return -EINVAL;
    }
    rc = read_root(&r, root, c);
    json_decref(root);
    if (rc != 0)
        eigcal_calib_init(c);
    return rc;
}

int eigcal_calib_read(const char *path, struct eigcal_calib *c, char *err, size_t errlen)
{
    eigcal_calib_init(c);
    return eigcal_file_parse_max(path, EIGCAL_CALIB_MAX_BYTES, "calibration file", parse_file, c,
                                 err, errlen);
}

/* ---- writer ---- */

/* Everything the writer adds goes through these; one failed allocation makes `ok` 0 and
 * the tree is thrown away at the end (jansson's set_new/append_new free the value then). */
struct wr {
    int ok;
};

static json_t *jnum(double x)
{
    return isfinite(x) ? json_real(x) : json_null();
}

/* A string that jansson accepts: it refuses invalid UTF-8, which a file path may hold, so
 * such bytes are replaced by '?' rather than losing the field. */
static json_t *jstr(const char *s)
{
    json_t *v = json_string(s);
    char *copy;
    size_t i;

    if (v != NULL)
        return v;
    copy = malloc(strlen(s) + 1);
    if (copy == NULL)
        return NULL;
    for (i = 0; s[i] != '\0'; i++)
        copy[i] = (unsigned char)s[i] < 0x80 ? s[i] : '?';
    copy[i] = '\0';
    v = json_string(copy);
    free(copy);
    return v;
}

static void put(struct wr *w, json_t *obj, const char *key, json_t *v)
{
    if (obj == NULL || v == NULL || json_object_set_new(obj, key, v) != 0) {
        if (obj == NULL && v != NULL)
            json_decref(v);
        w->ok = 0;
    }
}

static void append(struct wr *w, json_t *arr, json_t *v)
{
    if (arr == NULL || v == NULL || json_array_append_new(arr, v) != 0) {
        if (arr == NULL && v != NULL)
            json_decref(v);
        w->ok = 0;
    }
}

static void put_count(struct wr *w, json_t *obj, const char *key, int n)
{
    if (n >= 0)
        put(w, obj, key, json_integer(n));
}

static void put_str(struct wr *w, json_t *obj, const char *key, const char *s, size_t n)
{
    char buf[4096];

    copy_cut(buf, sizeof buf, s, n);
    if (buf[0] != '\0')
        put(w, obj, key, jstr(buf));
}

/* n members key[i]: v[i] (jnum) added to obj in order. */
static void put_nums(struct wr *w, json_t *obj, const char *const *key, const double *v, int n)
{
    int i;

    for (i = 0; i < n; i++)
        put(w, obj, key[i], jnum(v[i]));
}

static json_t *costs(struct wr *w, const double *j)
{
    static const char *const key[3] = {"J1", "J2", "J3"};
    json_t *o = json_object();

    put_nums(w, o, key, j, 3);
    return o;
}

static json_t *std_obj(struct wr *w, const struct eigcal_calib_std *st, int degree)
{
    json_t *o = json_object(), *a = json_array();
    int k;

    put(w, o, "u0", jnum(st->u0));
    put(w, o, "v0", jnum(st->v0));
    put(w, o, "f", jnum(st->f));
    for (k = 0; k < degree; k++)
        append(w, a, jnum(st->a[k]));
    put(w, o, "a", a);
    return o;
}

static json_t *build(const struct eigcal_calib *c, struct wr *w)
{
    json_t *root = json_object(), *o, *a, *row;
    const struct eigcal_model *m = &c->model;
    int k, i;

    put(w, root, "format", json_string(EIGCAL_CALIB_FORMAT));
    put(w, root, "version", json_integer(EIGCAL_CALIB_VERSION));
    o = json_object();
    put(w, o, "width", json_integer(c->width));
    put(w, o, "height", json_integer(c->height));
    put(w, root, "image", o);

    o = json_object();
    put(w, o, "projection", json_string(eigcal_projection_name(m->projection)));
    put(w, o, "f0", json_real(m->f0));
    put(w, o, "u0", json_real(m->u0));
    put(w, o, "v0", json_real(m->v0));
    put(w, o, "f", json_real(m->f));
    a = json_array();
    for (k = 0; k < m->degree; k++)
        append(w, a, json_real(m->a[k]));
    put(w, o, "a", a);
    put(w, root, "model", o);

    if (c->has_fit) {
        const struct eigcal_calib_fit *f = &c->fit;
        o = json_object();
        put_str(w, o, "constraints", f->constraints, sizeof f->constraints);
        put_count(w, o, "degree", f->degree);
        put_count(w, o, "iterations", f->iterations);
        put_str(w, o, "stop", f->stop, sizeof f->stop);
        put_str(w, o, "weighting", f->weighting, sizeof f->weighting);
        a = json_array();
        for (k = 0; k < 3; k++)
            append(w, a, jnum(f->gamma[k]));
        put(w, o, "gamma", a);
        put(w, o, "cost", costs(w, f->cost));
        put(w, o, "cost_initial", costs(w, f->cost_initial));
        put_count(w, o, "lines", f->lines);
        put_count(w, o, "points", f->points);
        put_count(w, o, "groups", f->groups);
        put_count(w, o, "ortho_pairs", f->ortho_pairs);
        put_count(w, o, "rejected_lines", f->rejected_lines);
        if (f->degenerate) {
            put(w, o, "degenerate", json_true());
            put_str(w, o, "degenerate_reason", f->degenerate_reason, sizeof f->degenerate_reason);
        }
        put_str(w, o, "ortho", f->ortho, sizeof f->ortho);
        if (f->ortho[0] != '\0' || isfinite(f->skew_deg)) {
            put(w, o, "skew_deg", jnum(f->skew_deg));
            put(w, o, "skew_se_deg", jnum(f->skew_se_deg));
        }
        put(w, root, "fit", o);
    }
    if (c->has_std)
        put(w, root, "std", std_obj(w, &c->std, m->degree));
    if (c->has_std_resampled)
        put(w, root, "std_resampled", std_obj(w, &c->std_resampled, m->degree));
    if (c->has_resampled) {
        o = json_object();
        put_str(w, o, "unit", c->resampled.unit, sizeof c->resampled.unit);
        put_count(w, o, "n", c->resampled.n);
        put_count(w, o, "failed", c->resampled.failed);
        put(w, root, "resampled", o);
    }
    if (c->has_consistency) {
        static const char *names[3] = {"J1", "J2", "J3"};
        const struct eigcal_calib_consistency *cs = &c->consistency;
        o = json_object();
        put(w, o, "sigma_px", jnum(cs->sigma_px));
        for (k = 0; k < 3; k++) {
            json_t *t;
            if (!cs->used[k])
                continue;
            static const char *const key[5] = {"cost", "dof", "leverage", "expected", "ratio"};
            const double v[5] = {cs->cost[k], cs->dof[k], cs->leverage[k], cs->expected[k],
                                 cs->ratio[k]};
            t = json_object();
            put_nums(w, t, key, v, 5);
            put(w, o, names[k], t);
        }
        put(w, root, "consistency", o);
    }
    if (c->nbow > 0) {
        o = json_object();
        a = json_array();
        for (i = 0; i < c->nbow && i < EIGCAL_CALIB_MAX_BOW; i++) {
            static const char *const key[4] = {"bow_px", "se_px", "rms_px", "z"};
            const struct eigcal_calib_bow *b = &c->bow[i];
            const double v[4] = {b->bow_px, b->se_px, b->rms_px, b->z};
            json_t *e = json_object();
            put(w, e, "position", json_integer(b->position));
            put_nums(w, e, key, v, 4);
            append(w, a, e);
        }
        put(w, o, "positions", a);
        put(w, root, "bow", o);
    }
    if (c->has_coverage) {
        const struct eigcal_calib_coverage *cv = &c->coverage;
        const double v[4] = {cv->theta_min_deg, cv->theta_max_deg, cv->valid_theta_max_deg,
                             cv->valid_r_max};
        o = json_object();
        put_nums(w, o, coverage_key, v, 4);
        put(w, root, "coverage", o);
    }
    if (c->has_residuals) {
        const struct eigcal_calib_residuals *rs = &c->residuals;
        const double v[4] = {rs->rms_px, rs->median_px, rs->max_px, rs->rms_rad};
        o = json_object();
        put_nums(w, o, residuals_key, v, 4);
        put(w, root, "residuals", o);
    }
    if (c->n_r_theta > 0) {
        a = json_array();
        for (i = 0; i < c->n_r_theta; i++) {
            row = json_array();
            for (k = 0; k < 4 && k < c->r_theta_columns; k++)
                append(w, row, jnum(c->r_theta[i][k]));
            if (c->r_theta_columns >= 5)
                append(w, row, isfinite(c->r_theta[i][4]) ? json_boolean(c->r_theta[i][4] != 0.0)
                                                            : json_null());
            append(w, a, row);
        }
        put(w, root, "r_theta", a);
    }
    if (c->nwarnings > 0) {
        a = json_array();
        for (i = 0; i < c->nwarnings; i++) {
            char buf[EIGCAL_CALIB_WARNING_LEN];
            copy_cut(buf, sizeof buf, c->warnings[i], sizeof c->warnings[i]);
            append(w, a, jstr(buf));
        }
        put(w, root, "warnings", a);
    }
    put_str(w, root, "tool", c->tool, sizeof c->tool);
    put_str(w, root, "input", c->input, sizeof c->input);
    return root;
}

int eigcal_calib_format(const struct eigcal_calib *c, char **text, char *err, size_t errlen)
{
    struct wr w;
    json_t *root;
    char *s, *q;
    size_t n;
    int rc;

    *text = NULL;
    if (c->width <= 0 || c->height <= 0) {
        eigcal_set_err(err, errlen, "image size %d x %d: width and height must be positive",
                       c->width, c->height);
        return -EINVAL;
    }
    rc = eigcal_model_check(&c->model);
    if (rc != EIGCAL_OK) {
        eigcal_set_err(err, errlen, "the model is not valid (%s): nothing written",
                       eigcal_strerror(rc));
        return -EINVAL;
    }
    if (c->r_theta_columns != 3 && c->r_theta_columns != 5) {
        eigcal_set_err(err, errlen, "r_theta columns %d: must be 3 or 5", c->r_theta_columns);
        return -EINVAL;
    }
    if (c->n_r_theta < 0 || c->n_r_theta > EIGCAL_CALIB_MAX_RTHETA || c->nwarnings < 0 ||
        c->nwarnings > EIGCAL_CALIB_MAX_WARNINGS) {
        eigcal_set_err(err, errlen, "r_theta rows (%d) or warnings (%d) out of range", c->n_r_theta,
                       c->nwarnings);
        return -EINVAL;
    }
    w.ok = 1;
    root = build(c, &w);
    if (root == NULL || !w.ok) {
        json_decref(root);
        eigcal_set_err(err, errlen, "out of memory building the calibration JSON");
        return -ENOMEM;
    }
    s = json_dumps(root, JSON_INDENT(2) | JSON_REAL_PRECISION(17) | JSON_PRESERVE_ORDER);
    json_decref(root);
    if (s == NULL) {
        eigcal_set_err(err, errlen, "out of memory formatting the calibration JSON");
        return -ENOMEM;
    }
    n = strlen(s);
    q = realloc(s, n + 2);
    if (q == NULL) {
        free(s);
        eigcal_set_err(err, errlen, "out of memory formatting the calibration JSON");
        return -ENOMEM;
    }
    q[n] = '\n';
    q[n + 1] = '\0';
    *text = q;
    return 0;
}

int eigcal_calib_write(const char *path, const struct eigcal_calib *c, char *err,
                       size_t errlen)
{
    char *text;
    int rc;

    rc = eigcal_calib_format(c, &text, err, errlen);
    if (rc != 0)
        return rc;
    rc = eigcal_atomic_write_buffer(path, text, strlen(text), err, errlen);
    free(text);
    return rc;
}

/* ---- hash ---- */

#define FNV_OFFSET 0xcbf29ce484222325ull
#define FNV_PRIME 0x100000001b3ull

static uint64_t fnv1a(uint64_t h, const unsigned char *p, size_t n)
{
    size_t i;

    for (i = 0; i < n; i++) {
        h ^= p[i];
        h *= FNV_PRIME;
    }
    return h;
}

uint64_t eigcal_calib_hash_bytes(const void *data, size_t len)
{
    return fnv1a(FNV_OFFSET, data, len);
}

int eigcal_calib_hash_file(const char *path, uint64_t *hash)
{
    /* Through the capped reader: a device such as /dev/zero would otherwise be hashed for
     * ever. */
    char *text;
    size_t len;
    int rc = eigcal_file_read_all(path, &text, &len);

    if (rc != 0)
        return rc;
    if (len > EIGCAL_CALIB_MAX_BYTES) {
        free(text);
        return -EFBIG;
    }
    *hash = eigcal_calib_hash_bytes(text, len);
    free(text);
    return 0;
}
