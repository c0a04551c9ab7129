/*
 * test_cli.c: the option loop and the number parsers of host/util/cli.h.
 */
#include "host/util/cli.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

enum { OPT_OUT, OPT_GAMMA, OPT_QUIET, OPT_NAMED };

static const struct eigcal_cli_option opts[] = {
    {"-o", NULL, 1, OPT_OUT, "-o needs a file name"},
    {"--gamma", NULL, 1, OPT_GAMMA, NULL},
    {"--quiet", "-q", 0, OPT_QUIET, NULL},
    {"--named", NULL, 1, OPT_NAMED, "option %s needs a value"},
    {NULL, NULL, 0, 0, NULL}};

/* Run the loop over args (NULL-terminated, argv[0] added) and record what it returns. */
static int run(const char **args, int *codes, const char **vals, int max)
{
    char *argv[32];
    struct eigcal_cli c;
    int argc = 1, n = 0, k;
    argv[0] = (char *)"tool";
    while (args[argc - 1] != NULL)
        argv[argc] = (char *)args[argc - 1], argc++;
    eigcal_cli_init(&c, "eigcal-test", argc, argv, opts, NULL);
    while ((k = eigcal_cli_next(&c)) != EIGCAL_CLI_END && n < max) {
        codes[n] = k == EIGCAL_CLI_EXIT ? 100 + c.status : k;
        vals[n] = k == EIGCAL_CLI_OPERAND ? c.arg : c.value;
        n++;
        if (k == EIGCAL_CLI_EXIT)
            break;
    }
    return n;
}

/* Both spellings of a value, a short option, an alias, operands and "--". */
static void test_cli_spellings(void **state)
{
    const char *args[] = {"--gamma", "2.2", "--gamma=-1", "-o", "-x", "-q", "--quiet", "a",
                          "-", "--", "--gamma", NULL};
    int codes[16];
    const char *vals[16];
    (void)state;
    assert_int_equal(run(args, codes, vals, 16), 8);
    assert_int_equal(codes[0], OPT_GAMMA);
    assert_string_equal(vals[0], "2.2");
    assert_int_equal(codes[1], OPT_GAMMA);
    assert_string_equal(vals[1], "-1");
    assert_int_equal(codes[2], OPT_OUT);
    assert_string_equal(vals[2], "-x"); /* a value is the next argument, whatever it is */
    assert_int_equal(codes[3], OPT_QUIET);
    assert_null(vals[3]);
    assert_int_equal(codes[4], OPT_QUIET);
    assert_int_equal(codes[5], EIGCAL_CLI_OPERAND);
    assert_string_equal(vals[5], "a");
    assert_int_equal(codes[6], EIGCAL_CLI_OPERAND);
    assert_string_equal(vals[6], "-");
    assert_int_equal(codes[7], EIGCAL_CLI_OPERAND); /* after "--" */
    assert_string_equal(vals[7], "--gamma");
}

/* Unknown options, a flag given a value and a missing value with a message exit 2. */
static void test_cli_usage_errors(void **state)
{
    const char *unknown[] = {"--nope", NULL}, *flag[] = {"--quiet=1", NULL};
    const char *missing[] = {"-o", NULL}, *named[] = {"--named", NULL};
    const char *bare[] = {"--gamma", NULL};
    int codes[4];
    const char *vals[4];
    (void)state;
    assert_int_equal(run(unknown, codes, vals, 4), 1);
    assert_int_equal(codes[0], 102);
    assert_int_equal(run(flag, codes, vals, 4), 1);
    assert_int_equal(codes[0], 102);
    assert_int_equal(run(missing, codes, vals, 4), 1);
    assert_int_equal(codes[0], 102);
    assert_int_equal(run(named, codes, vals, 4), 1);
    assert_int_equal(codes[0], 102);
    /* without a message the tool's own check sees value NULL */
    assert_int_equal(run(bare, codes, vals, 4), 1);
    assert_int_equal(codes[0], OPT_GAMMA);
    assert_null(vals[0]);
}

/* -h and --help ask for the usage; --version exits 0. */
static void test_cli_help_version(void **state)
{
    const char *h[] = {"-h", NULL}, *help[] = {"--help", NULL}, *v[] = {"--version", NULL};
    int codes[4];
    const char *vals[4];
    (void)state;
    assert_int_equal(run(h, codes, vals, 4), 1);
    assert_int_equal(codes[0], EIGCAL_CLI_HELP);
    assert_int_equal(run(help, codes, vals, 4), 1);
    assert_int_equal(codes[0], EIGCAL_CLI_HELP);
    assert_int_equal(run(v, codes, vals, 4), 1);
    assert_int_equal(codes[0], 100);
    /* the Makefile's VERSION reached cli.o (not the "unknown" fallback) */
    assert_string_not_equal(eigcal_cli_version(), "unknown");
    assert_non_null(strchr(eigcal_cli_version(), '.'));
}

static int usage_calls;
static void count_usage(FILE *f)
{
    (void)f;
    usage_calls++;
}

/* With a usage function, --help prints it and exits 0. */
static void test_cli_help_prints_usage(void **state)
{
    char *argv[] = {(char *)"tool", (char *)"--help", NULL};
    struct eigcal_cli c;
    (void)state;
    usage_calls = 0;
    eigcal_cli_init(&c, "eigcal-test", 2, argv, opts, count_usage);
    assert_int_equal(eigcal_cli_next(&c), EIGCAL_CLI_EXIT);
    assert_int_equal(c.status, 0);
    assert_int_equal(usage_calls, 1);
}

/* The parsers fail with -EINVAL on junk, NULL and out-of-range values. */
static void test_cli_parsers_einval(void **state)
{
    double d, list[4];
    long l;
    int w, h, n;
    (void)state;
    assert_int_equal(eigcal_cli_parse_double("1.5", &d), 0);
    assert_true(d == 1.5);
    assert_int_equal(eigcal_cli_parse_double("1.5x", &d), -EINVAL);
    assert_int_equal(eigcal_cli_parse_double(NULL, &d), -EINVAL);
    assert_int_equal(eigcal_cli_parse_double_strict("1e-400", &d), -EINVAL);
    assert_int_equal(eigcal_cli_parse_double_range("11", 0.0, 10.0, &d), -EINVAL);
    assert_int_equal(eigcal_cli_parse_long("12", 0, 10, &l), -EINVAL);
    assert_int_equal(eigcal_cli_parse_size("640x", 1, 100000, &w, &h), -EINVAL);
    assert_int_equal(eigcal_cli_parse_size("640x480", 1, 100000, &w, &h), 0);
    assert_int_equal(w * 1000 + h, 640480);
    assert_int_equal(eigcal_cli_parse_list("1,2,3,4,5", list, 4, &n), -EINVAL);
    assert_int_equal(eigcal_cli_parse_list(",,", list, 4, &n), -EINVAL);
}

/* -q and --quiet, absent from the table, set quiet and are not returned; an old spelling
 * (both "--old V" and "--old=V") is returned as its new name with its value. */
static void test_cli_quiet_and_renamed(void **state)
{
    static const struct eigcal_cli_option small[] = {
        {"--base", NULL, 1, OPT_NAMED, NULL}, {NULL, NULL, 0, 0, NULL}};
    static const struct eigcal_cli_rename renamed[] = {
        {"--projection", "--base"}, {NULL, NULL}};
    char *argv[] = {(char *)"tool", (char *)"--projection", (char *)"equidistant",
                    (char *)"-q", (char *)"--projection=stereographic", (char *)"x"};
    struct eigcal_cli c;
    (void)state;
    eigcal_cli_init(&c, "eigcal-test", 6, argv, small, NULL);
    c.renamed = renamed;
    assert_int_equal(c.quiet, 0);
    assert_int_equal(eigcal_cli_next(&c), OPT_NAMED);
    assert_string_equal(c.arg, "--base");
    assert_string_equal(c.value, "equidistant");
    assert_int_equal(eigcal_cli_next(&c), OPT_NAMED); /* -q was taken on the way */
    assert_int_equal(c.quiet, 1);
    assert_string_equal(c.arg, "--base");
    assert_string_equal(c.value, "stereographic");
    assert_int_equal(eigcal_cli_next(&c), EIGCAL_CLI_OPERAND);
    assert_int_equal(eigcal_cli_next(&c), EIGCAL_CLI_END);
    /* without the rename table the old spelling is unknown */
    eigcal_cli_init(&c, "eigcal-test", 3, argv, small, NULL);
    assert_int_equal(eigcal_cli_next(&c), EIGCAL_CLI_EXIT);
    assert_int_equal(c.status, 2);
}

/* The number options' values: in range, the open lower end, and bad left alone when good. */
static void test_cli_real_int_in(void **state)
{
    static const struct {
        const char *v;
        int open_lo, good;
    } cases[] = {{"2.5", 0, 1}, {"0", 0, 1}, {"0", 1, 0}, {"3.5", 0, 0},
                 {"nan", 0, 0}, {"1x", 0, 0}, {"1e-400", 0, 0}, {NULL, 0, 0}};
    const char *bad;
    size_t k;
    double d;
    (void)state;
    for (k = 0; k < sizeof cases / sizeof cases[0]; k++) {
        bad = NULL;
        d = eigcal_cli_real_in(cases[k].v, 0.0, 3.0, cases[k].open_lo, &bad, "m");
        if (cases[k].good) {
            assert_null(bad);
            assert_true(d == atof(cases[k].v));
        } else {
            assert_string_equal(bad, "m");
        }
    }
    bad = NULL;
    assert_int_equal(eigcal_cli_int_in("60", 50, 60, &bad, "m"), 60);
    assert_null(bad);
    eigcal_cli_int_in("61", 50, 60, &bad, "int");
    assert_string_equal(bad, "int");
}

/* A number table: strict entries refuse what the plain reading takes (1e1 for a whole
 * number, an underflow), the open end refuses lo; a good value lands in its place. */
static void test_cli_number_table(void **state)
{
    double plain = -1.0, open = -1.0;
    int whole = -1, strict_whole = -1;
    const struct eigcal_cli_number t[] = {
        {1, 0.0, 100.0, &plain, NULL, "plain", 0},
        {2, 0.0, 100.0, &open, NULL, "open '%s'", EIGCAL_CLI_STRICT | EIGCAL_CLI_OPEN_LO},
        {3, 0.0, 100.0, NULL, &whole, "whole", 0},
        {4, 0.0, 100.0, NULL, &strict_whole, "strict", EIGCAL_CLI_STRICT},
        {0, 0.0, 0.0, NULL, NULL, NULL, 0}};
    (void)state;
    assert_int_equal(eigcal_cli_number_option("eigcal-test", t, 9, "1"), 0);
    assert_int_equal(eigcal_cli_number_option("eigcal-test", t, 1, "1e-400"), 1);
    assert_true(plain == 0.0);
    assert_int_equal(eigcal_cli_number_option("eigcal-test", t, 2, "1e-400"), 2);
    assert_int_equal(eigcal_cli_number_option("eigcal-test", t, 2, "0"), 2);
    assert_int_equal(eigcal_cli_number_option("eigcal-test", t, 2, "0.5"), 1);
    assert_true(open == 0.5);
    assert_int_equal(eigcal_cli_number_option("eigcal-test", t, 3, "1e1"), 1);
    assert_int_equal(whole, 10);
    assert_int_equal(eigcal_cli_number_option("eigcal-test", t, 3, "2.5"), 2);
    assert_int_equal(eigcal_cli_number_option("eigcal-test", t, 4, "1e1"), 2);
    assert_int_equal(eigcal_cli_number_option("eigcal-test", t, 4, "12"), 1);
    assert_int_equal(strict_whole, 12);
    assert_int_equal(eigcal_cli_number_option("eigcal-test", t, 4, NULL), 2);
}

/* What eigcal_cli_parse hands on: options with their values, operands into the slots. */
struct taken {
    int n, ids[8];
    const char *vals[8];
};

static int take_all(void *user, int id, const char *arg, const char *value)
{
    struct taken *t = user;
    t->ids[t->n] = id;
    t->vals[t->n++] = id == EIGCAL_CLI_OPERAND ? arg : value;
    return id == OPT_NAMED ? 7 : 0; /* a callback's nonzero status ends the parse */
}

/* The parse loop: every option to the callback, operands into the slots (one too many is
 * the usage error), the callback's status and the loop's own exits (--version) returned. */
static void test_cli_parse_callback(void **state)
{
    char *argv[] = {(char *)"tool", (char *)"-o", (char *)"x", (char *)"a",
                    (char *)"--gamma=2", (char *)"b", (char *)"c", (char *)"--named", (char *)"v"};
    const char *slots[2];
    struct taken t;
    struct eigcal_cli c;
    (void)state;
    memset(&t, 0, sizeof t);
    slots[0] = slots[1] = NULL;
    eigcal_cli_init(&c, "eigcal-test", 6, argv, opts, NULL);
    eigcal_cli_operands(&c, slots, 2, "too many", "too few");
    assert_int_equal(eigcal_cli_parse(&c, take_all, &t), -1);
    assert_int_equal(t.n, 2);
    assert_int_equal(t.ids[0], OPT_OUT);
    assert_string_equal(t.vals[0], "x");
    assert_int_equal(t.ids[1], OPT_GAMMA);
    assert_string_equal(t.vals[1], "2");
    assert_string_equal(slots[0], "a");
    assert_string_equal(slots[1], "b");
    slots[0] = slots[1] = NULL;
    eigcal_cli_init(&c, "eigcal-test", 7, argv, opts, NULL);
    eigcal_cli_operands(&c, slots, 2, "too many", "too few");
    assert_int_equal(eigcal_cli_parse(&c, take_all, &t), 2); /* "c" */
    slots[0] = slots[1] = NULL;
    eigcal_cli_init(&c, "eigcal-test", 4, argv, opts, NULL);
    eigcal_cli_operands(&c, slots, 2, "too many", "too few");
    assert_int_equal(eigcal_cli_parse(&c, take_all, &t), 2); /* only "a" */
    assert_string_equal(slots[0], "a");
    /* without slots operands go to the callback; its status ends the parse */
    memset(&t, 0, sizeof t);
    argv[1] = (char *)"c";
    eigcal_cli_init(&c, "eigcal-test", 9, argv, opts, NULL);
    assert_int_equal(eigcal_cli_parse(&c, take_all, &t), 7);
    assert_int_equal(t.ids[0], EIGCAL_CLI_OPERAND);
    assert_string_equal(t.vals[0], "c");
    assert_int_equal(t.ids[t.n - 1], OPT_NAMED);
    argv[1] = (char *)"--version";
    eigcal_cli_init(&c, "eigcal-test", 2, argv, opts, NULL);
    assert_int_equal(eigcal_cli_parse(&c, take_all, &t), 0);
}

/* Operands fill the slots in order; one more is a usage error that keeps the slots. */
static void test_cli_operand_slots(void **state)
{
    const char *slots[2] = {NULL, NULL};
    (void)state;
    assert_int_equal(eigcal_cli_operand("eigcal-test", slots, 2, "a", "too many"), 0);
    assert_int_equal(eigcal_cli_operand("eigcal-test", slots, 2, "b", "too many"), 0);
    assert_int_equal(eigcal_cli_operand("eigcal-test", slots, 2, "c", "too many"), 2);
    assert_string_equal(slots[0], "a");
    assert_string_equal(slots[1], "b");
    assert_int_equal(eigcal_cli_mode_error("eigcal-test", "--mesh-log2", "--format float"), 2);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_cli_spellings),
        cmocka_unit_test(test_cli_usage_errors),
        cmocka_unit_test(test_cli_help_version),
        cmocka_unit_test(test_cli_help_prints_usage),
        cmocka_unit_test(test_cli_parsers_einval),
        cmocka_unit_test(test_cli_quiet_and_renamed),
        cmocka_unit_test(test_cli_operand_slots),
        cmocka_unit_test(test_cli_real_int_in),
        cmocka_unit_test(test_cli_number_table),
        cmocka_unit_test(test_cli_parse_callback),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
