/* host/cli.c: argument helpers of the tools (host/util/cli.h). */
#include "host/util/cli.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>


int eigcal_cli_usage_error(const char *tool, const char *msg, const char *arg)
{
    fprintf(stderr, "%s: error: %s%s%s\nTry '%s --help'.\n", tool, msg, arg ? ": " : "",
            arg ? arg : "", tool);
    return 2;
}

int eigcal_cli_usage_errorf(const char *tool, const char *fmt, const char *arg)
{
    fprintf(stderr, "%s: error: ", tool);
    fprintf(stderr, fmt, arg);
    fprintf(stderr, "\nTry '%s --help'.\n", tool);
    return 2;
}

int eigcal_cli_parse_double(const char *s, double *v)
{
    char *end;
    if (s == NULL || *s == '\0')
        return -EINVAL;
    *v = strtod(s, &end);
    return (*end != '\0' || !isfinite(*v)) ? -EINVAL : 0;
}

int eigcal_cli_parse_double_strict(const char *s, double *v)
{
    char *end;
    if (s == NULL || *s == '\0')
        return -EINVAL;
    errno = 0;
    *v = strtod(s, &end);
    return (*end != '\0' || errno == ERANGE || !isfinite(*v)) ? -EINVAL : 0;
}

/* v as the number entry t asks for, into *d (0 when it does not parse): 0 or -EINVAL. */
static int number_parse(const struct eigcal_cli_number *t, const char *v, double *d)
{
    long l = 0;
    *d = 0.0;
    if (!(t->flags & EIGCAL_CLI_STRICT))
        return eigcal_cli_parse_double_range(v, t->lo, t->hi, d) != 0
                       || (t->whole != NULL && *d != floor(*d)) ? -EINVAL : 0;
    if (t->whole != NULL) {
        int rc = eigcal_cli_parse_long(v, (long)t->lo, (long)t->hi, &l);
        *d = (double)l;
        return rc;
    }
    if (eigcal_cli_parse_double_strict(v, d) != 0 || *d < t->lo || *d > t->hi
        || ((t->flags & EIGCAL_CLI_OPEN_LO) && *d == t->lo))
        return -EINVAL;
    return 0;
}

double eigcal_cli_real_in(const char *v, double lo, double hi, int open_lo, const char **bad,
                          const char *msg)
{
    double d;
    const struct eigcal_cli_number t = {0, lo, hi, &d, NULL, msg,
                                        EIGCAL_CLI_STRICT | (open_lo ? EIGCAL_CLI_OPEN_LO : 0)};
    if (number_parse(&t, v, &d) != 0)
        *bad = msg;
    return d;
}

long eigcal_cli_int_in(const char *v, long lo, long hi, const char **bad, const char *msg)
{
    long l = 0;
    if (eigcal_cli_parse_long(v, lo, hi, &l) != 0)
        *bad = msg;
    return l;
}

int eigcal_cli_parse_double_range(const char *s, double lo, double hi, double *v)
{
    double d;
    if (eigcal_cli_parse_double(s, &d) != 0 || d < lo || d > hi)
        return -EINVAL;
    *v = d;
    return 0;
}

int eigcal_cli_parse_long(const char *s, long lo, long hi, long *v)
{
    char *end;
    if (s == NULL || *s == '\0')
        return -EINVAL;
    errno = 0;
    *v = strtol(s, &end, 10);
    return (*end != '\0' || errno != 0 || *v < lo || *v > hi) ? -EINVAL : 0;
}

int eigcal_cli_parse_size(const char *s, int lo, int hi, int *w, int *h)
{
    char *end;
    long a, b;
    if (s == NULL)
        return -EINVAL;
    a = strtol(s, &end, 10);
    if (end == s || (*end != 'x' && *end != 'X'))
        return -EINVAL;
    s = end + 1;
    b = strtol(s, &end, 10);
    if (end == s || *end != '\0' || a < lo || b < lo || a > hi || b > hi)
        return -EINVAL;
    *w = (int)a;
    *h = (int)b;
    return 0;
}

int eigcal_cli_parse_list(const char *s, double *vals, int max, int *n)
{
    char buf[1024], *tok, *save = NULL;
    if (s == NULL || strlen(s) >= sizeof buf)
        return -EINVAL;
    strcpy(buf, s);
    *n = 0;
    for (tok = strtok_r(buf, ",", &save); tok != NULL; tok = strtok_r(NULL, ",", &save)) {
        if (*n == max || eigcal_cli_parse_double_strict(tok, &vals[*n]) != 0)
            return -EINVAL;
        (*n)++;
    }
    return *n > 0 ? 0 : -EINVAL;
}

int eigcal_cli_view_option(const char *tool, const char *a, const char *v,
                           struct eigcal_view_request *req)
{
    if (strcmp(a, "--view") == 0) {
        if (!v) return eigcal_cli_usage_error(tool, "--view needs a list", NULL);
        req->names = v;
    } else if (strcmp(a, "--yaw") == 0 || strcmp(a, "--pitch") == 0
               || strcmp(a, "--roll") == 0) {
        double d;
        if (eigcal_cli_parse_double(v, &d)) return eigcal_cli_usage_error(tool, "bad angle for", a);
        if (a[2] == 'y') req->yaw = d;
        else if (a[2] == 'p') req->pitch = d;
        else req->roll = d;
        req->has_rotation = 1;
    } else if (strcmp(a, "--projection") == 0) {
        req->kind = eigcal_view_kind_from_name(v);
        if (req->kind < 0)
            return eigcal_cli_usage_error(
                tool, "--projection must be perspective, cylindrical or equirect", v);
    } else if (strcmp(a, "--size") == 0) {
        if (eigcal_cli_parse_size(v, 1, 32767, &req->width, &req->height))
            return eigcal_cli_usage_error(tool, "--size must be WxH, e.g. 640x480", v);
    } else if (strcmp(a, "--fov") == 0) {
        if (eigcal_cli_parse_double(v, &req->fov_deg) || !(req->fov_deg > 0.0))
            return eigcal_cli_usage_error(tool, "--fov must be a positive number of degrees", v);
    } else if (strcmp(a, "--focal") == 0) {
        if (eigcal_cli_parse_double(v, &req->focal) || !(req->focal > 0.0))
            return eigcal_cli_usage_error(tool, "--focal must be a positive number of pixels", v);
    } else {
        return 0;
    }
    return 1;
}

int eigcal_cli_view_check(const char *tool, const struct eigcal_view_request *req)
{
    if (req->fov_deg > 0.0 && req->focal > 0.0)
        return eigcal_cli_usage_error(tool, "give --fov or --focal, not both", NULL);
    if (req->has_rotation && req->names)
        return eigcal_cli_usage_error(tool, "give --view or --yaw/--pitch/--roll, not both", NULL);
    return 0;
}

int eigcal_cli_number_option(const char *tool, const struct eigcal_cli_number *t, int id,
                             const char *v)
{
    double d;
    for (; t->msg != NULL; t++) {
        if (t->id != id)
            continue;
        if (number_parse(t, v, &d) != 0) {
            if (strstr(t->msg, "%s") != NULL)
                return eigcal_cli_usage_errorf(tool, t->msg, v ? v : "");
            return eigcal_cli_usage_error(tool, t->msg, v);
        }
        if (t->whole != NULL) *t->whole = (int)d;
        else *t->real = d;
        return 1;
    }
    return 0;
}

int eigcal_cli_covered_theta(const char *tool, const struct eigcal_calib *c, const char *path,
                             double *theta)
{
    if (!c->has_coverage || !isfinite(c->coverage.theta_max_deg)) {
        fprintf(stderr, "%s: error: %s records no coverage (theta_max_deg); drop "
                        "--covered-only or recalibrate with eigcal-calibrate\n", tool, path);
        return 1;
    }
    *theta = c->coverage.theta_max_deg * EIGCAL_PI / 180.0;
    return 0;
}

void eigcal_cli_angle_tag(double a, char *buf, size_t len)
{
    if (a >= 0.0 && a < 1000.0 && a == floor(a)) {
        snprintf(buf, len, "a%03d", (int)a);
    } else {
        char *p;
        snprintf(buf, len, "a%s%g", a < 0.0 ? "m" : "", fabs(a));
        while ((p = strchr(buf, '.')) != NULL)
            *p = 'p';
    }
}

#ifndef EIGCAL_VERSION
#define EIGCAL_VERSION "unknown" /* the Makefile passes -DEIGCAL_VERSION="\"$(VERSION)\"" */
#endif

int eigcal_cli_text(const char *tool, const char *opt, const char *v, const char *what,
                    const char **out)
{
    char msg[128];
    if (v != NULL && *v != '\0') {
        *out = v;
        return 0;
    }
    snprintf(msg, sizeof msg, "%s needs %s", opt, what);
    return eigcal_cli_usage_error(tool, msg, NULL);
}

int eigcal_cli_operand(const char *tool, const char **slots, int n, const char *arg,
                       const char *too_many)
{
    int i;
    for (i = 0; i < n; i++)
        if (slots[i] == NULL) {
            slots[i] = arg;
            return 0;
        }
    return eigcal_cli_usage_error(tool, too_many, arg);
}

int eigcal_cli_mode_error(const char *tool, const char *opt, const char *mode)
{
    fprintf(stderr, "%s: error: %s does not apply to %s\nTry '%s --help'.\n", tool, opt, mode,
            tool);
    return 2;
}

const char *eigcal_cli_version(void)
{
    return EIGCAL_VERSION;
}

void eigcal_cli_init(struct eigcal_cli *c, const char *tool, int argc, char **argv,
                     const struct eigcal_cli_option *opts, void (*usage)(FILE *))
{
    memset(c, 0, sizeof *c);
    c->tool = tool;
    c->argc = argc;
    c->argv = argv;
    c->next = 1;
    c->opts = opts;
    c->usage = usage;
}

static const struct eigcal_cli_option *find_option(const struct eigcal_cli_option *opts,
                                                   const char *name)
{
    for (; opts != NULL && opts->name != NULL; opts++)
        if (strcmp(opts->name, name) == 0 || (opts->alias && strcmp(opts->alias, name) == 0))
            return opts;
    return NULL;
}

static int cli_exit(struct eigcal_cli *c, int status)
{
    c->status = status;
    return EIGCAL_CLI_EXIT;
}

void eigcal_cli_operands(struct eigcal_cli *c, const char **slots, int n, const char *too_many,
                         const char *too_few)
{
    c->operands = slots;
    c->noperands = n;
    c->too_many = too_many;
    c->too_few = too_few;
}

int eigcal_cli_parse(struct eigcal_cli *c, eigcal_cli_take_fn take, void *user)
{
    int k, rc;
    while ((k = eigcal_cli_next(c)) != EIGCAL_CLI_END) {
        if (k == EIGCAL_CLI_EXIT)
            return c->status;
        if (k == EIGCAL_CLI_OPERAND && c->operands != NULL)
            rc = eigcal_cli_operand(c->tool, c->operands, c->noperands, c->arg, c->too_many);
        else
            rc = take(user, k, c->arg, c->value);
        if (rc != 0)
            return rc;
    }
    if (c->operands != NULL && c->noperands > 0 && c->operands[c->noperands - 1] == NULL)
        return eigcal_cli_usage_error(c->tool, c->too_few, NULL);
    return -1;
}

int eigcal_cli_next(struct eigcal_cli *c)
{
    const struct eigcal_cli_option *o;
    const char *a, *eq = NULL;

    c->arg = c->value = NULL;
    if (c->next >= c->argc)
        return EIGCAL_CLI_END;
    a = c->argv[c->next++];
    if (c->operands_only || a[0] != '-' || a[1] == '\0') {
        c->arg = a;
        return EIGCAL_CLI_OPERAND;
    }
    if (strcmp(a, "--") == 0) {
        c->operands_only = 1;
        return eigcal_cli_next(c);
    }
    if (a[1] == '-' && (eq = strchr(a, '=')) != NULL) {
        size_t n = (size_t)(eq - a);
        if (n >= sizeof c->name)
            return cli_exit(c, eigcal_cli_usage_error(c->tool, "unknown option", a));
        memcpy(c->name, a, n);
        c->name[n] = '\0';
        a = c->name;
    }
    if (c->renamed != NULL) {
        const struct eigcal_cli_rename *r;
        for (r = c->renamed; r->old_name != NULL; r++)
            if (strcmp(r->old_name, a) == 0) {
                fprintf(stderr, "%s: warning: %s is deprecated; use %s\n", c->tool, a,
                        r->new_name);
                a = r->new_name;
                break;
            }
    }
    o = find_option(c->opts, a);
    if (o == NULL && eq == NULL && (strcmp(a, "-q") == 0 || strcmp(a, "--quiet") == 0)) {
        c->quiet = 1;
        return eigcal_cli_next(c);
    }
    if (o == NULL) {
        if (eq == NULL && (strcmp(a, "-h") == 0 || strcmp(a, "--help") == 0)) {
            if (c->usage == NULL)
                return EIGCAL_CLI_HELP;
            c->usage(stdout);
            return cli_exit(c, 0);
        }
        if (eq == NULL && strcmp(a, "--version") == 0) {
            printf("%s %s\n", c->tool, eigcal_cli_version());
            return cli_exit(c, 0);
        }
        if (c->unknown_fmt != NULL)
            return cli_exit(c, eigcal_cli_usage_errorf(c->tool, c->unknown_fmt,
                                                       c->argv[c->next - 1]));
        return cli_exit(c, eigcal_cli_usage_error(c->tool, "unknown option",
                                                  c->argv[c->next - 1]));
    }
    c->arg = o->name;
    if (!o->takes_value) {
        if (eq != NULL)
            return cli_exit(c, eigcal_cli_usage_error(c->tool, "this option takes no value",
                                                      c->argv[c->next - 1]));
        return o->id;
    }
    if (eq != NULL)
        c->value = eq + 1;
    else if (c->next < c->argc)
        c->value = c->argv[c->next++];
    else if (o->missing != NULL && strstr(o->missing, "%s") != NULL)
        return cli_exit(c, eigcal_cli_usage_errorf(c->tool, o->missing, o->name));
    else if (o->missing != NULL)
        return cli_exit(c, eigcal_cli_usage_error(c->tool, o->missing, NULL));
    return o->id;
}
