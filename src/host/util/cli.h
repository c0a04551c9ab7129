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
 * usage-error functions return 2, the exit status of a usage error (README.md).
 */
#ifndef EIGCAL_HOST_CLI_H
#define EIGCAL_HOST_CLI_H

#include <stdio.h>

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

/* The table entries of those options for the option loop below, all with id ID: pass
 * cli.arg and cli.value to eigcal_cli_view_option when eigcal_cli_next returns ID. */
#define EIGCAL_CLI_VIEW_OPTIONS(ID)                                                          \
    {"--view", NULL, 1, (ID), NULL}, {"--yaw", NULL, 1, (ID), NULL},                         \
    {"--pitch", NULL, 1, (ID), NULL}, {"--roll", NULL, 1, (ID), NULL},                       \
    {"--projection", NULL, 1, (ID), NULL}, {"--size", NULL, 1, (ID), NULL},                  \
    {"--fov", NULL, 1, (ID), NULL}, {"--focal", NULL, 1, (ID), NULL}

/* After the options: 0 when req is consistent, else 2 after printing a usage error (both
 * --fov and --focal, or named views together with a rotation). */
int eigcal_cli_view_check(const char *tool, const struct eigcal_view_request *req);

/* A number option of a tool, for a table ended by a NULL msg: its id, the range [lo, hi]
 * accepted, where the value goes (exactly one of real and whole non-NULL; whole takes only
 * whole numbers), the usage error "TOOL: error: MSG: VALUE" (MSG alone when the value is
 * missing; a MSG holding %s is a format for the value instead) and flags: 0 reads the value
 * as eigcal_cli_parse_double_range (a whole number may be written 1e2),
 * EIGCAL_CLI_STRICT as eigcal_cli_real_in (eigcal_cli_int_in for whole: digits only),
 * EIGCAL_CLI_OPEN_LO with it refuses lo itself. */
struct eigcal_cli_number {
    int id;
    double lo, hi;
    double *real;
    int *whole;
    const char *msg;
    int flags;
};

enum { EIGCAL_CLI_STRICT = 1, EIGCAL_CLI_OPEN_LO = 2 };

/* When id is an entry of table t: its value v (eigcal_cli_parse_double_range) into the
 * entry's place. Returns 1 when taken, 0 when id is not in t, 2 after printing the usage
 * error. */
int eigcal_cli_number_option(const char *tool, const struct eigcal_cli_number *t, int id,
                             const char *v);

/* The value of a number option inside an option loop: v parsed strictly (finite, nothing
 * after it) and in [lo, hi] (lo excluded when open_lo), else *bad = msg (a usage message
 * with one %s for the value; *bad is left alone when the value is good). Returns the value
 * parsed (0 when it did not parse). */
double eigcal_cli_real_in(const char *v, double lo, double hi, int open_lo, const char **bad,
                          const char *msg);

/* The same for an integer in [lo, hi] (eigcal_cli_parse_long). */
long eigcal_cli_int_in(const char *v, long lo, long hi, const char **bad, const char *msg);

/* For --covered-only: the covered theta (radians) of a calibration read from path into
 * *theta. Returns 0, or 1 after printing an error when the file records no coverage. */
int eigcal_cli_covered_theta(const char *tool, const struct eigcal_calib *c, const char *path,
                             double *theta);

/* The file name part of a stripe angle: "a045" for whole degrees in [0, 1000), otherwise
 * the decimals with '.' written 'p' and a leading 'm' for negative values ("a022p5",
 * "am010"): the convention of host/io/session.h. */
void eigcal_cli_angle_tag(double a, char *buf, size_t len);

/* ---- The option loop ------------------------------------------------------------------- *
 *
 * A tool lists its options in a table ended by {NULL}, and takes them one at a time:
 *
 *   enum { OPT_OUT, OPT_GAMMA, OPT_QUIET };
 *   static const struct eigcal_cli_option opts[] = {
 *       {"-o", NULL, 1, OPT_OUT, "-o needs a file name"},
 *       {"--gamma", NULL, 1, OPT_GAMMA, NULL},        (NULL: the value may be NULL, see below)
 *       {"--quiet", "-q", 0, OPT_QUIET, NULL},
 *       {NULL, NULL, 0, 0, NULL}};
 *   struct eigcal_cli c;
 *   int k;
 *   eigcal_cli_init(&c, TOOL, argc, argv, opts, usage);     (usage(FILE *) prints the help)
 *   while ((k = eigcal_cli_next(&c)) != EIGCAL_CLI_END) {
 *       switch (k) {
 *       case EIGCAL_CLI_EXIT: return c.status;      (--help, --version, or a usage error)
 *       case EIGCAL_CLI_OPERAND: ... c.arg ...; break;
 *       case OPT_GAMMA: ... c.value ...; break;
 *       ...
 *       }
 *   }
 *
 * Spellings: "--name VALUE" and "--name=VALUE" for a long option that takes a value, the
 * next argument for a short one ("-o FILE"); a flag given "=VALUE" is a usage error. "--"
 * ends the options (what follows are operands, even when they begin with '-'); "-" alone is
 * an operand. "-h"/"--help" (unless the table names them) print usage(stdout) and give
 * EIGCAL_CLI_EXIT with status 0 (EIGCAL_CLI_HELP when usage is NULL), "--version"
 * prints "TOOL VERSION" (EIGCAL_VERSION) on stdout and gives EIGCAL_CLI_EXIT with status 0.
 * An unknown option prints "TOOL: error: unknown option: ARG" (the usage-error format) and
 * gives EIGCAL_CLI_EXIT with status 2. "-q"/"--quiet" (unless the table names them) set
 * quiet and are not returned: every tool takes them, and then prints no progress or
 * information on stderr (errors and warnings still go there).
 *
 * Renamed options: set renamed after init to a table of {old, new} spellings ended by
 * {NULL, NULL}. An old spelling is taken as the new one (its value too) after one line
 * "TOOL: warning: OLD is deprecated; use NEW" on stderr, so that scripts keep working for one
 * release; the help names only the new spelling.
 *
 * The value of an option that takes one is the next argument whatever it looks like
 * ("--yaw -30"). When it is missing (the option is the last argument): with a `missing`
 * message, that message is printed as a usage error (EIGCAL_CLI_EXIT, status 2; a %s in it
 * takes the option's name); without
 * one, the option's id is returned with value NULL so that the tool's own check (the
 * parsers above fail on NULL) says what the option wants. */

/* An old spelling of an option and the name that replaced it. */
struct eigcal_cli_rename {
    const char *old_name;
    const char *new_name;
};

/* One option of a tool. name is "--long" or "-s"; alias (may be NULL) another spelling. */
struct eigcal_cli_option {
    const char *name;
    const char *alias;
    int takes_value;     /* 1: takes a value, 0: a flag */
    int id;              /* what eigcal_cli_next returns for it: >= 0 */
    const char *missing; /* usage error when the value is missing; NULL: give value NULL */
};

enum {
    EIGCAL_CLI_END = -1,     /* no more arguments */
    EIGCAL_CLI_OPERAND = -2, /* an operand, in arg */
    EIGCAL_CLI_HELP = -3,    /* -h or --help without a usage function: print it, exit 0 */
    EIGCAL_CLI_EXIT = -4     /* exit with status (0 after --version, 2 after a usage error) */
};

/* The state of the loop; read arg, value and status, do not change the rest. */
struct eigcal_cli {
    const char *tool;
    int argc;
    char **argv;
    int next;                              /* index of the next argument */
    int operands_only;                     /* after "--" */
    const struct eigcal_cli_option *opts;
    const char *arg;   /* the option as its table name spells it, or the operand */
    const char *value; /* the option's value (NULL for a flag or a missing value) */
    int status;        /* with EIGCAL_CLI_EXIT: the exit status */
    char name[64];     /* the long name of "--name=VALUE" */
    void (*usage)(FILE *);   /* prints the help (may be NULL) */
    const char *unknown_fmt; /* set after init to word the unknown-option error: a format
                              * with one %s for the argument; NULL: "unknown option: ARG" */
    const struct eigcal_cli_rename *renamed; /* set after init: old spellings (may be NULL) */
    int quiet;                               /* 1 after -q or --quiet */
    const char **operands; /* eigcal_cli_operands: where eigcal_cli_parse puts operands */
    int noperands;
    const char *too_many, *too_few;
};

/* Start the loop over argv[1..argc-1] with the options of table opts (ended by a NULL name);
 * usage (may be NULL) prints the tool's help for -h and --help. */
void eigcal_cli_init(struct eigcal_cli *c, const char *tool, int argc, char **argv,
                     const struct eigcal_cli_option *opts, void (*usage)(FILE *));

/* The next argument: an option's id, or one of the EIGCAL_CLI_ codes above. */
int eigcal_cli_next(struct eigcal_cli *c);

/* What eigcal_cli_parse hands each argument to: id is the option's id, EIGCAL_CLI_OPERAND
 * (when c->operands is NULL) or EIGCAL_CLI_HELP, arg and value are c->arg and c->value of
 * the loop above. Returns 0 to go on, else the exit status that ends the parse (2 after a
 * usage error). */
typedef int (*eigcal_cli_take_fn)(void *user, int id, const char *arg, const char *value);

/* The whole loop over c (after eigcal_cli_init): every option, and every operand unless
 * c->operands is set, to take(user, id, arg, value). Returns -1 when all were taken
 * (c->quiet then says whether -q was given), else the exit status: after --help or
 * --version, a usage error, or take's nonzero return.
 *
 *   static int take(void *user, int id, const char *arg, const char *v)
 *   {
 *       struct request *q = user;
 *       if (id == OPT_OUT) q->out = v;
 *       return 0;
 *   }
 *   ...
 *   eigcal_cli_init(&cli, TOOL, argc, argv, options, usage);
 *   eigcal_cli_operands(&cli, q.files, 2, "more than two files given", "give two files");
 *   if ((rc = eigcal_cli_parse(&cli, take, &q)) >= 0) return rc; */
int eigcal_cli_parse(struct eigcal_cli *c, eigcal_cli_take_fn take, void *user);

/* For eigcal_cli_parse: the operands into the first NULL of slots[0..n-1], one more the
 * usage error "TOOL: error: TOO_MANY: ARG" (eigcal_cli_operand); after the last argument a
 * slot still NULL is the usage error "TOOL: error: TOO_FEW" (every slot is required). */
void eigcal_cli_operands(struct eigcal_cli *c, const char **slots, int n, const char *too_many,
                         const char *too_few);

/* The value v of option opt into *out when it is not empty; else 2 after the usage error
 * "TOOL: error: OPT needs WHAT" (eigcal_cli_text(TOOL, "--json", v, "a file name", &json)).
 * Returns 0 or 2. */
int eigcal_cli_text(const char *tool, const char *opt, const char *v, const char *what,
                    const char **out);

/* An operand into the first NULL of slots[0..n-1]. Returns 0, or 2 after the usage error
 * "TOOL: error: TOO_MANY: ARG" when every slot is taken. */
int eigcal_cli_operand(const char *tool, const char **slots, int n, const char *arg,
                       const char *too_many);

/* Print "TOOL: error: OPT does not apply to MODE" as a usage error: an option given with a
 * mode that ignores it (eigcal_cli_mode_error(TOOL, "--mesh-log2", "--format float")).
 * Returns 2. */
int eigcal_cli_mode_error(const char *tool, const char *opt, const char *mode);

/* The version every tool prints for --version (the Makefile's VERSION). */
const char *eigcal_cli_version(void);

#endif
