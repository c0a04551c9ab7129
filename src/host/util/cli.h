/*
 * host/util/cli.h: command-line helpers shared by the tools in tools/ (usage errors, number,
 * size and list arguments, the view options of eigcal-lut and eigcal-rectify).
 *
 *   double d;
 *   if (eigcal_cli_parse_double(v, &d) != 0 || !(d > 0.0))
 *       return eigcal_cli_usage_error(TOOL, "--fov must be a positive number of degrees", v);
 *
 * The parsers read the whole string: trailing characters, an empty string or NULL (a
 * missing option value) fail with -EINVAL and leave nothing to free. On failure the output may
 * have been overwritten; callers give up on the argument then. Messages go to stderr; the
 * usage-error functions return 2, the exit status of a usage error (DESIGN.md).
 */
#ifndef EIGCAL_HOST_CLI_H
#define EIGCAL_HOST_CLI_H

#include "host/io/calib_io.h"
#include "host/io/lut_io.h"

/* Print "TOOL: error: MSG: ARG" (or "TOOL: error: MSG" when arg is NULL) and
 * "Try 'TOOL --help'." on stderr. Returns 2. */
int eigcal_cli_usage_error(const char *tool, const char *msg, const char *arg);

/* The same with MSG a printf format holding at most one %s, which takes arg:
 * eigcal_cli_usage_errorf(TOOL, "bad --noise '%s': grey levels 0..255", v). Returns 2. */
int eigcal_cli_usage_errorf(const char *tool, const char *fmt, const char *arg);

/* s as a finite double (strtod, the whole string). A value that underflows is taken as
 * strtod rounds it. Returns 0 or -EINVAL. */
int eigcal_cli_parse_double(const char *s, double *v);

/* The same, but also -EINVAL when strtod reports ERANGE (a value that underflows). */
int eigcal_cli_parse_double_strict(const char *s, double *v);

/* s as a finite double in [lo, hi] (eigcal_cli_parse_double). *v is set only on success.
 * Returns 0 or -EINVAL. */
int eigcal_cli_parse_double_range(const char *s, double lo, double hi, double *v);

/* s as a base-10 integer in [lo, hi] (strtol, the whole string, no ERANGE). Returns 0 or
 * -EINVAL. */
int eigcal_cli_parse_long(const char *s, long lo, long hi, long *v);

/* "WxH" (or "WXH") with both numbers base-10 integers in [lo, hi]: *w, *h set only on
 * success. Returns 0 or -EINVAL. */
int eigcal_cli_parse_size(const char *s, int lo, int hi, int *w, int *h);

/* A comma-separated list of doubles (eigcal_cli_parse_double_strict each, empty items
 * skipped) of 1..max values, shorter than 1024 bytes: "0,45,90,135". Sets *n to the count
 * read. Returns 0 or -EINVAL. */
int eigcal_cli_parse_list(const char *s, double *vals, int max, int *n);

/* The view options of eigcal-lut and eigcal-rectify, a the option and v its value (NULL if
 * none): --view LIST, --yaw/--pitch/--roll DEG, --projection KIND, --size WxH (1..32767),
 * --fov DEG, --focal PX, filled into req. Returns 1 when a was one of them (v is taken:
 * skip it), 0 when it was not, 2 after printing a usage error. */
int eigcal_cli_view_option(const char *tool, const char *a, const char *v,
                           struct eigcal_view_request *req);

/* After the options: 0 when req is consistent, else 2 after printing a usage error (both
 * --fov and --focal, or named views together with a rotation). */
int eigcal_cli_view_check(const char *tool, const struct eigcal_view_request *req);

/* For --covered-only: the covered theta (radians) of a calibration read from path into
 * *theta. Returns 0, or 1 after printing an error when the file records no coverage. */
int eigcal_cli_covered_theta(const char *tool, const struct eigcal_calib *c, const char *path,
                             double *theta);

/* The file name part of a stripe angle: "a045" for whole degrees in [0, 1000), otherwise
 * the decimals with '.' written 'p' and a leading 'm' for negative values ("a022p5",
 * "am010"): the convention of host/io/session.h. */
void eigcal_cli_angle_tag(double a, char *buf, size_t len);

#endif
