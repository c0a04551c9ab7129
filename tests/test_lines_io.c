/* Tests of host/lines_io (the lines file reader, writer and builder) and host/atomic. */
#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <sys/stat.h>
#include <unistd.h>

#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <setjmp.h>
#include <cmocka.h>

#include "assert_near.h"
#include "tmpdir.h"

#include "host/util/atomic.h"
#include "host/io/lines_io.h"

/* Parse text as "t.txt" and insist that it fails with "t.txt:LINE:" (LINE 0: no line number)
 * and with keyword in the message. */
static void expect_error(const char *text, int line, const char *keyword)
{
    struct eigcal_lineset ls;
    char err[512], where[64];

    err[0] = '\0';
    assert_int_equal(eigcal_lineset_parse(text, strlen(text), "t.txt", &ls, err, sizeof err), -EINVAL);
    if (line > 0)
        snprintf(where, sizeof where, "t.txt:%d: ", line);
    else
        snprintf(where, sizeof where, "t.txt: ");
    if (strstr(err, where) == NULL || strstr(err, keyword) == NULL)
        fail_msg("error \"%s\" lacks \"%s\" or \"%s\"", err, where, keyword);
    /* A failed parse leaves nothing behind. */
    assert_int_equal(ls.nlines, 0);
    assert_null(ls.xy);
    assert_null(ls.group_id);
}

#define HEAD "eigcal-lines 1\nimage 640 480\n"
#define THREE_LINES "line -1 3\n1 1\n2 2\n3 3\nline -1 3\n1 1\n2 2\n3 3\nline -1 3\n1 1\n2 2\n3 3\n"

/* Read the test data file name into ls, failing the test with the reader's message. */
static void read_data(const char *name, struct eigcal_lineset *ls)
{
    char path[512], err[512];

    tu_data_path(path, sizeof path, name);
    assert_ok(eigcal_lineset_read(path, ls, err, sizeof err), err);
}

/* The image size and the counts of lines and points of ls. */
static void check_sizes(const struct eigcal_lineset *ls, int width, int height, int nlines,
                        int npoints)
{
    assert_int_equal(ls->width, width);
    assert_int_equal(ls->height, height);
    assert_int_equal(ls->nlines, nlines);
    assert_int_equal(ls->npoints, npoints);
}

/* The golden file parses to the values written in it. */
static void test_read_golden_valid(void **state)
{
    struct eigcal_lineset ls;
    struct eigcal_lines L;

    (void)state;
    read_data("lines_valid.txt", &ls);
    check_sizes(&ls, 640, 480, 4, 13);
    assert_int_equal(ls.ngroups, 3);
    assert_int_equal(ls.northo, 1);
    assert_int_equal(ls.group_id[0], 0);
    assert_int_equal(ls.group_id[1], 2);
    assert_int_equal(ls.group_id[2], 7);
    assert_string_equal(ls.group_attrs[0], "position=0 angle=0");
    assert_string_equal(ls.group_attrs[1], "position=0 angle=90");
    assert_string_equal(ls.group_attrs[2], "");
    assert_int_equal(ls.ortho[0], 0);
    assert_int_equal(ls.ortho[1], 1); /* group ID 2 is index 1 */
    L = eigcal_lineset_view(&ls);
    assert_int_equal(L.nlines, 4);
    assert_int_equal(L.line_start[0], 0);
    assert_int_equal(L.line_start[1], 3);
    assert_int_equal(L.line_start[2], 7);
    assert_int_equal(L.line_start[3], 10);
    assert_int_equal(L.line_start[4], 13);
    assert_int_equal(L.line_group[0], 0);
    assert_int_equal(L.line_group[1], 0);
    assert_int_equal(L.line_group[2], 1);
    assert_int_equal(L.line_group[3], -1);
    assert_true(L.xy[0] == 10.5 && L.xy[1] == 20.25);
    assert_true(L.xy[2 * 6] == 1000.0 && L.xy[2 * 6 + 1] == 303.0);
    assert_true(L.xy[2 * 10] == 100.0 && L.xy[2 * 10 + 1] == 25.0);
    assert_true(L.xy[2 * 11] == 0.1 && L.xy[2 * 11 + 1] == 0.2);
    assert_true(L.xy[2 * 12] == 8.0 && L.xy[2 * 12 + 1] == 0.0);
    assert_int_equal(eigcal_lines_check(&L), EIGCAL_OK); /* the core accepts the view */
    eigcal_lineset_free(&ls);
    assert_null(ls.xy);
    assert_int_equal(ls.nlines, 0);
}

/* CRLF line ends, comments, blank lines and a missing final newline are accepted. */
static void test_read_golden_crlf(void **state)
{
    struct eigcal_lineset ls;

    (void)state;
    read_data("lines_crlf.txt", &ls);
    check_sizes(&ls, 320, 240, 3, 9);
    assert_string_equal(ls.group_attrs[0], "angle=45");
    assert_true(ls.xy[2 * 8] == 2.0 && ls.xy[2 * 8 + 1] == 2.0);
    eigcal_lineset_free(&ls);
}

/* The writer's text for the golden file is exactly the canonical golden text. */
static void test_format_golden_canonical(void **state)
{
    struct eigcal_lineset ls;
    char path[512], err[512], *want, *got;
    size_t wlen, glen;

    (void)state;
    tu_data_path(path, sizeof path, "lines_valid.txt");
    assert_int_equal(eigcal_lineset_read(path, &ls, err, sizeof err), 0);
    assert_int_equal(eigcal_lineset_format(&ls, &got, &glen, err, sizeof err), 0);
    tu_data_path(path, sizeof path, "lines_canonical.txt");
    want = tu_slurp(path, &wlen);
    assert_int_equal(glen, wlen);
    assert_string_equal(got, want);
    free(want);
    free(got);
    eigcal_lineset_free(&ls);
}

/* Random doubles of every magnitude survive write -> read bit for bit, through real files. */
static void test_write_read_roundtrip_exact(void **state)
{
    struct eigcal_lineset ls, back;
    char dir[512], path[600], err[512];
    double xy[2 * 50];
    int g0, g1, k, i;

    (void)state;
    srand(12345);
    eigcal_lineset_init(&ls, 1280, 800);
    g0 = eigcal_lineset_add_group(&ls, 5, "position=1 angle=0 extra=kept");
    g1 = eigcal_lineset_add_group(&ls, 3, NULL);
    assert_int_equal(g0, 0);
    assert_int_equal(g1, 1);
    assert_int_equal(eigcal_lineset_add_ortho(&ls, g1, g0), 0);
    for (k = 0; k < 40; k++) {
        int n = 3 + k % 48;
        for (i = 0; i < 2 * n; i++) {
            double u = (double)rand() / RAND_MAX;
            xy[i] = (u - 0.3) * pow(10.0, (double)(rand() % 40 - 20));
        }
        xy[0] = 1.0 / 3.0;
        xy[1] = -0.0;
        xy[2] = 4.9e-324; /* the smallest subnormal */
        xy[3] = 1.7976931348623157e308;
        assert_int_equal(eigcal_lineset_add_line(&ls, k % 3 - 1, n, xy), k);
    }
    tu_make_tmpdir(dir, sizeof dir, "lines");
    snprintf(path, sizeof path, "%s/lines.txt", dir);
    if (eigcal_lineset_write(path, &ls, err, sizeof err) != 0)
        fail_msg("%s", err);
    assert_int_equal(tu_count_entries(dir), 1); /* no temporary left behind */
    if (eigcal_lineset_read(path, &back, err, sizeof err) != 0)
        fail_msg("%s", err);
    assert_int_equal(back.width, 1280);
    assert_int_equal(back.height, 800);
    assert_int_equal(back.nlines, ls.nlines);
    assert_int_equal(back.npoints, ls.npoints);
    assert_int_equal(back.ngroups, 2);
    assert_int_equal(back.northo, 1);
    assert_memory_equal(back.xy, ls.xy, sizeof(double) * 2 * (size_t)ls.npoints);
    assert_memory_equal(back.line_start, ls.line_start, sizeof(int) * (size_t)(ls.nlines + 1));
    assert_memory_equal(back.line_group, ls.line_group, sizeof(int) * (size_t)ls.nlines);
    assert_memory_equal(back.ortho, ls.ortho, sizeof(int) * 2);
    assert_int_equal(back.group_id[0], 5);
    assert_string_equal(back.group_attrs[0], "position=1 angle=0 extra=kept");
    assert_true(signbit(back.xy[1]));
    eigcal_lineset_free(&back);
    eigcal_lineset_free(&ls);
    tu_remove_tmpdir(dir);
}

/* A file with 60,000 points and 5,000 groups parses in linear time. */
static void test_parse_large_fast(void **state)
{
    struct eigcal_lineset ls, back;
    char err[512], *text;
    size_t len;
    double xy[2 * 60];
    int k, i;
    clock_t t0;
    double secs;

    (void)state;
    eigcal_lineset_init(&ls, 1920, 1080);
    for (k = 0; k < 5000; k++)
        assert_int_equal(eigcal_lineset_add_group(&ls, 2 * k, "position=0"), k);
    for (k = 0; k + 1 < 5000; k += 2)
        assert_int_equal(eigcal_lineset_add_ortho(&ls, k, k + 1), 0);
    for (k = 0; k < 1000; k++) {
        for (i = 0; i < 60; i++) {
            xy[2 * i] = 10.0 + i * 31.123456789;
            xy[2 * i + 1] = 5.0 + k * 1.0625 + i * 0.001;
        }
        assert_true(eigcal_lineset_add_line(&ls, k % 5000, 60, xy) >= 0);
    }
    assert_int_equal(ls.npoints, 60000);
    assert_int_equal(eigcal_lineset_format(&ls, &text, &len, err, sizeof err), 0);
    t0 = clock();
    if (eigcal_lineset_parse(text, len, "big.txt", &back, err, sizeof err) != 0)
        fail_msg("%s", err);
    secs = (double)(clock() - t0) / CLOCKS_PER_SEC;
    print_message("parsed %d points, %d groups, %zu bytes in %.3f s\n", back.npoints,
                  back.ngroups, len, secs);
    assert_true(secs < 2.0);
    assert_int_equal(back.npoints, 60000);
    assert_int_equal(back.northo, 2500);
    assert_memory_equal(back.xy, ls.xy, sizeof(double) * 2 * 60000);
    free(text);
    eigcal_lineset_free(&back);
    eigcal_lineset_free(&ls);
}

/* Texts the parser refuses: the line its message names (0: none) and a keyword of it. */
struct refused_case {
    const char *text;
    int line;
    const char *keyword;
};

static const struct refused_case refused[] = {
    /* header: missing, wrong, newer, bad or missing version; empty; a second header */
    {"image 640 480\n" THREE_LINES, 1, "eigcal-lines 1"},
    {"# comment\n\neigcal-points 1\n", 3, "is this a lines file"},
    {"eigcal-lines 2\nimage 640 480\n", 1, "newer"},
    {"eigcal-lines 0\n", 1, "bad header version"},
    {"eigcal-lines x1\n", 1, "bad header version"},
    {"eigcal-lines\n", 1, "no version"},
    {"eigcal-lines 1 extra\n", 1, "unexpected `extra`"},
    {"", 0, "empty file"},
    {"# only a comment\n", 0, "empty file"},
    {HEAD THREE_LINES "eigcal-lines 1\n", 15, "second header"},
    /* the image record: missing, non-numeric, non-positive, duplicate, late */
    {"eigcal-lines 1\n", 0, "missing `image W H`"},
    {"eigcal-lines 1\nimage 640\n", 2, "missing image height"},
    {"eigcal-lines 1\nimage 640 4x80\n", 2, "bad image height"},
    {"eigcal-lines 1\nimage 0 480\n", 2, "must be positive"},
    {"eigcal-lines 1\nimage 640 480 3\n", 2, "unexpected"},
    {HEAD "image 640 480\n", 3, "second `image`"},
    {"eigcal-lines 1\ngroup 0\nimage 640 480\n", 2, "before the image size"},
    /* point rows: trailing junk, overflow, NaN, Inf, one or three numbers; bad line records */
    {HEAD "line -1 3\n1 2\n3.5x 4\n5 6\n", 5, "bad number `3.5x`"},
    {HEAD "line -1 3\n1 2\n3 1e400\n5 6\n", 5, "overflow"},
    {HEAD "line -1 3\n1 2\n3 -1e400\n5 6\n", 5, "overflow"},
    {HEAD "line -1 3\n1 2\nnan 4\n5 6\n", 5, "not finite"},
    {HEAD "line -1 3\n1 2\n3 4\n5 -inf\n", 6, "not finite"},
    {HEAD "line -1 3\n1 2\n3\n5 6\n", 5, "one number"},
    {HEAD "line -1 3\n1 2\n3 4 5\n5 6\n", 5, "unexpected `5`"},
    {HEAD "line -1 3\n1 2\nfoo bar\n5 6\n", 5, "bad number `foo`"},
    {HEAD "line x 3\n", 3, "bad line group"},
    {HEAD "line -1 3.0\n", 3, "bad line point count"},
    {HEAD "line -1 99999999999\n", 3, "out of range"},
    /* point counts that disagree with the rows: fewer before a keyword or EOF, or more */
    /* fewer rows, then a keyword: reported at the `line` record (line 3) */
    {HEAD "line -1 4\n1 2\n3 4\n5 6\nline -1 3\n", 3, "only 3 follow"},
    /* fewer rows after comments and blank lines, then EOF */
    {HEAD "# c\n\nline -1 5\n1 2\n\n# c\n3 4\n", 5, "before the end of the file"},
    /* more rows: reported at the surplus row (line 7) */
    {HEAD "line -1 3\n1 2\n3 4\n5 6\n7 8\n", 7, "extra point row"},
    {HEAD "line -1 3\n1 2\n3 4\n5 6\n# gap\n\n-7 8\n", 9, "at line 3"},
    /* a point row with no line at all */
    {HEAD "group 0\n1 2\n", 4, "outside any line"},
    /* lines with N < 3 (too few points to define a line) */
    {HEAD "line -1 2\n1 2\n3 4\n", 3, "too few points"},
    {HEAD "line -1 0\n", 3, "too few points"},
    {HEAD "line -1 -4\n", 3, "too few points"},
    /* groups: undeclared, declared after use, duplicate, negative or bad ID */
    {HEAD "group 0\nline 1 3\n1 1\n2 2\n3 3\n", 4, "group 1, which is not declared"},
    {HEAD "line 4 3\n1 1\n2 2\n3 3\ngroup 4\n", 3, "not declared"},
    {HEAD "group 3 a=1\ngroup 5\ngroup 3 a=2\n", 5, "duplicate group ID 3"},
    {HEAD "group -1\n", 3, "non-negative"},
    {HEAD "group\n", 3, "missing group ID"},
    {HEAD "group 2x\n", 3, "bad group ID"},
    /* ortho pairs: undeclared group, A == B, duplicates in either order */
    {HEAD "group 0\northo 0 9\n", 4, "group 9, which is not declared"},
    {HEAD "group 0\ngroup 1\northo 1 1\n", 5, "with itself"},
    {HEAD "group 0\ngroup 1\northo 0 1\northo 0 1\n", 6, "duplicate ortho pair"},
    {HEAD "group 0\ngroup 1\northo 0 1\n# x\northo 1 0\n", 7, "duplicate ortho pair"},
    {HEAD "group 0\ngroup 1\northo 0\n", 5, "missing ortho group B"},
    {HEAD "group 0\ngroup 1\northo 0 1 2\n", 5, "unexpected `2`"},
    /* unknown keywords and too few lines */
    {HEAD "grup 0\n", 3, "unknown keyword `grup`"},
    {HEAD THREE_LINES "Line -1 3\n", 15, "unknown keyword"},
    {HEAD "line -1 3\n1 1\n2 2\n3 3\n", 0, "too few lines to calibrate"},
    {HEAD, 0, "only 0 lines"},
};

/* Every text of the table is refused with its line and keyword and leaves nothing behind. */
static void test_parse_refused(void **state)
{
    size_t k;

    (void)state;
    for (k = 0; k < sizeof refused / sizeof refused[0]; k++)
        expect_error(refused[k].text, refused[k].line, refused[k].keyword);
}

/* A header version one above the newest this reader knows asks for an update. */
static void test_parse_newer_version(void **state)
{
    char t[64];

    (void)state;
    snprintf(t, sizeof t, "eigcal-lines %d\n", EIGCAL_LINES_VERSION + 1);
    expect_error(t, 1, "update eigcal");
}

/* Subnormal underflow (1e-400 -> 0) is a finite value and accepted. */
static void test_parse_underflow_accepted(void **state)
{
    struct eigcal_lineset ls;
    const char *t = HEAD "line -1 3\n1e-400 2\n3 4\n5 6\n" THREE_LINES;
    char err[512];

    (void)state;
    if (eigcal_lineset_parse(t, strlen(t), "t.txt", &ls, err, sizeof err) != 0)
        fail_msg("%s", err);
    assert_true(ls.xy[0] == 0.0);
    assert_int_equal(ls.nlines, 4);
    eigcal_lineset_free(&ls);
}

/* The limits the macros state: MIN_POINTS per line and MIN_LINES per file pass, one point
 * less is refused by the builder. */
static void test_parse_too_few_points(void **state)
{
    (void)state;
    {
        struct eigcal_lineset ls;
        double xy[2 * EIGCAL_LINES_MIN_POINTS] = {0};
        char err[256], *text;
        size_t len;
        int k;
        eigcal_lineset_init(&ls, 8, 8);
        assert_int_equal(eigcal_lineset_add_line(&ls, -1, EIGCAL_LINES_MIN_POINTS - 1, xy),
                         -EINVAL);
        for (k = 0; k < EIGCAL_LINES_MIN_LINES; k++)
            assert_int_equal(eigcal_lineset_add_line(&ls, -1, EIGCAL_LINES_MIN_POINTS, xy), k);
        assert_int_equal(eigcal_lineset_format(&ls, &text, &len, err, sizeof err), 0);
        eigcal_lineset_free(&ls);
        assert_int_equal(eigcal_lineset_parse(text, len, "t.txt", &ls, err, sizeof err), 0);
        free(text);
        eigcal_lineset_free(&ls);
    }
}

/* A NUL byte in the text is refused at its line. */
static void test_parse_nul_byte(void **state)
{
    (void)state;
    {
        struct eigcal_lineset ls;
        char err[256];
        static const char t[] = "eigcal-lines 1\nimage 1\0 2\n";
        assert_int_equal(eigcal_lineset_parse(t, sizeof t - 1, "t.txt", &ls, err, sizeof err), -EINVAL);
        assert_non_null(strstr(err, "t.txt:2: "));
        assert_non_null(strstr(err, "NUL"));
    }
}

/* In-memory CRLF text with comments at line ends parses; group attrs exclude the comment. */
static void test_parse_crlf_comments_in_memory(void **state)
{
    struct eigcal_lineset ls;
    const char *t = "\r\n# head\r\neigcal-lines 1 # v1\r\nimage\t640 480\r\n"
                    "group 0 angle=0 # c\r\nline 0 3\r\n1 2 # p\r\n3 4\r\n5 6\r\n"
                    "line 0 3\r\n1 2\r\n3 4\r\n5 6\r\nline -1 3\r\n1 2\r\n3 4\r\n5 6\r\n";
    char err[512];

    (void)state;
    if (eigcal_lineset_parse(t, strlen(t), "t.txt", &ls, err, sizeof err) != 0)
        fail_msg("%s", err);
    assert_string_equal(ls.group_attrs[0], "angle=0");
    assert_int_equal(ls.nlines, 3);
    assert_int_equal(ls.line_group[1], 0);
    eigcal_lineset_free(&ls);
}

/* An error in the input is reported with the file's path; a missing file names it too. */
static void test_read_errors_name_file(void **state)
{
    struct eigcal_lineset ls;
    char dir[512], path[600], err[512];
    FILE *f;

    (void)state;
    tu_make_tmpdir(dir, sizeof dir, "lines");
    snprintf(path, sizeof path, "%s/none.txt", dir);
    assert_int_equal(eigcal_lineset_read(path, &ls, err, sizeof err), -ENOENT);
    assert_non_null(strstr(err, path));
    assert_non_null(strstr(err, "No such file"));
    snprintf(path, sizeof path, "%s/bad.txt", dir);
    f = fopen(path, "w");
    assert_non_null(f);
    fputs(HEAD "line -1 3\n1 2\n", f);
    fclose(f);
    assert_int_equal(eigcal_lineset_read(path, &ls, err, sizeof err), -EINVAL);
    {
        char want[700];
        snprintf(want, sizeof want, "%s:3: ", path);
        assert_non_null(strstr(err, want));
    }
    tu_remove_tmpdir(dir);
}

/* The builder refuses what the file could not hold or the reader would reject. */
/* Whole-file reads are capped: a lines file over EIGCAL_LINES_MAX_BYTES (a sparse file, so
 * the test writes nothing) is refused from its size before it is read, naming the size and
 * the limit; /dev/zero, which used to be read until memory ran out, and a directory are
 * refused; a pipe is read (up to the limit). The generic reader refuses a pipe that holds
 * more than its limit. */
static void test_read_limits_and_file_types(void **state)
{
    struct eigcal_lineset ls;
    char dir[512], path[600], err[1024], want[800], *buf;
    size_t len;
    FILE *f;
    int fds[2];

    (void)state;
    tu_make_tmpdir(dir, sizeof dir, "lines");
    snprintf(path, sizeof path, "%s/huge.txt", dir);
    f = fopen(path, "w");
    assert_non_null(f);
    assert_int_equal(fclose(f), 0);
    assert_int_equal(truncate(path, (off_t)EIGCAL_LINES_MAX_BYTES + 1), 0);
    assert_int_equal(eigcal_lineset_read(path, &ls, err, sizeof err), -EFBIG);
    snprintf(want, sizeof want, "huge.txt is %zu bytes, more than the limit of %zu bytes for a "
             "lines file", EIGCAL_LINES_MAX_BYTES + 1, EIGCAL_LINES_MAX_BYTES);
    assert_non_null(strstr(err, want));
    assert_non_null(strstr(err, path));
    assert_int_equal(ls.nlines, 0);
    unlink(path);
    assert_int_equal(eigcal_lineset_read("/dev/zero", &ls, err, sizeof err), -ENODEV);
    assert_string_equal(err, "/dev/zero is a device, not a lines file: give a regular file");
    assert_int_equal(eigcal_lineset_read(dir, &ls, err, sizeof err), -EISDIR);
    assert_non_null(strstr(err, "is a directory, not a lines file"));
    assert_int_equal(eigcal_file_read_all("/dev/zero", &buf, &len), -ENODEV);

    /* A pipe: what fits is read, more than the limit is refused. */
    assert_int_equal(pipe(fds), 0);
    assert_int_equal(write(fds[1], HEAD, strlen(HEAD)), (ssize_t)strlen(HEAD));
    close(fds[1]);
    snprintf(path, sizeof path, "/dev/fd/%d", fds[0]);
    assert_int_equal(eigcal_file_read_max(path, 1000, "lines file", &buf, &len, err, sizeof err), 0);
    assert_int_equal(len, strlen(HEAD));
    assert_memory_equal(buf, HEAD, len);
    assert_int_equal(buf[len], '\0');
    free(buf);
    close(fds[0]);
    assert_int_equal(pipe(fds), 0);
    assert_int_equal(write(fds[1], HEAD, strlen(HEAD)), (ssize_t)strlen(HEAD));
    close(fds[1]);
    snprintf(path, sizeof path, "/dev/fd/%d", fds[0]);
    assert_int_equal(eigcal_file_read_max(path, 10, "lines file", &buf, &len, err, sizeof err), -EFBIG);
    assert_null(buf);
    snprintf(want, sizeof want, "%s holds more than the limit of 10 bytes for a lines file", path);
    assert_string_equal(err, want);
    close(fds[0]);
    tu_remove_tmpdir(dir);
}

static void test_builder_rejects_bad_input(void **state)
{
    struct eigcal_lineset ls;
    double xy[6] = {1, 2, 3, 4, 5, 6};
    char err[256], *text;

    (void)state;
    eigcal_lineset_init(&ls, 640, 480);
    assert_int_equal(eigcal_lineset_add_group(&ls, 4, "a=1"), 0);
    assert_int_equal(eigcal_lineset_add_group(&ls, 4, "a=2"), -EEXIST);
    assert_int_equal(eigcal_lineset_add_group(&ls, -1, NULL), -EINVAL);
    assert_int_equal(eigcal_lineset_add_group(&ls, 5, "a=1\nline"), -EINVAL);
    assert_int_equal(eigcal_lineset_add_group(&ls, 5, "a=1 # x"), -EINVAL);
    assert_int_equal(eigcal_lineset_add_group(&ls, 6, " \t a=1  b=2 \t"), 1);
    assert_string_equal(ls.group_attrs[1], "a=1  b=2");
    assert_int_equal(eigcal_lineset_group_index(&ls, 6), 1);
    assert_int_equal(eigcal_lineset_group_index(&ls, 5), -ENOENT);
    assert_int_equal(eigcal_lineset_add_ortho(&ls, 0, 0), -EINVAL);
    assert_int_equal(eigcal_lineset_add_ortho(&ls, 0, 2), -EINVAL);
    assert_int_equal(eigcal_lineset_add_ortho(&ls, 0, 1), 0);
    assert_int_equal(eigcal_lineset_add_ortho(&ls, 1, 0), -EEXIST);
    assert_int_equal(eigcal_lineset_add_line(&ls, 0, 2, xy), -EINVAL);
    assert_int_equal(eigcal_lineset_add_line(&ls, 2, 3, xy), -EINVAL);
    assert_int_equal(eigcal_lineset_add_line(&ls, -2, 3, xy), -EINVAL);
    xy[3] = NAN;
    assert_int_equal(eigcal_lineset_add_line(&ls, 0, 3, xy), -EDOM);
    xy[3] = 4;
    assert_int_equal(eigcal_lineset_add_line(&ls, 0, 3, xy), 0);
    assert_int_equal(ls.nlines, 1);
    assert_int_equal(ls.npoints, 3);
    /* Non-finite data put in by hand is caught by the writer. */
    ls.xy[4] = INFINITY;
    assert_int_equal(eigcal_lineset_format(&ls, &text, NULL, err, sizeof err), -EINVAL);
    assert_null(text);
    assert_non_null(strstr(err, "non-finite"));
    ls.width = 0;
    assert_int_equal(eigcal_lineset_format(&ls, &text, NULL, err, sizeof err), -EINVAL);
    assert_non_null(strstr(err, "positive"));
    eigcal_lineset_free(&ls);
}

/* Pruning drops small groups, ungroups their lines, drops their ortho pairs and leaves a
 * set the core's eigcal_lines_check accepts; the ID table is rebuilt. */
static void test_prune_groups_small(void **state)
{
    struct eigcal_lineset ls;
    struct eigcal_lines L;
    const char *t = HEAD "group 10 a=0\ngroup 11 a=1\ngroup 12 a=2\ngroup 13 a=3\n"
                    "group 14\ngroup 15\ngroup 16\n"
                    "ortho 10 11\northo 10 12\northo 12 13\n"
                    "line 10 3\n1 1\n2 2\n3 3\nline 11 3\n1 1\n2 2\n3 3\n"
                    "line 10 3\n1 1\n2 2\n3 3\nline 13 3\n1 1\n2 2\n3 3\n"
                    "line 13 3\n1 1\n2 2\n3 3\nline -1 3\n1 1\n2 2\n3 3\n";
    char err[512];

    (void)state;
    if (eigcal_lineset_parse(t, strlen(t), "t.txt", &ls, err, sizeof err) != 0)
        fail_msg("%s", err);
    /* 7 groups over 6 lines: the core refuses it as it stands */
    L = eigcal_lineset_view(&ls);
    assert_int_equal(eigcal_lines_check(&L), EIGCAL_EINVAL);
    assert_int_equal(eigcal_lineset_prune_groups(&ls, 2), 5);
    assert_int_equal(ls.ngroups, 2);
    assert_int_equal(ls.group_id[0], 10);
    assert_int_equal(ls.group_id[1], 13);
    assert_string_equal(ls.group_attrs[1], "a=3");
    assert_int_equal(ls.northo, 0); /* 10-11, 10-12, 12-13 all lost a member */
    assert_int_equal(ls.line_group[0], 0);
    assert_int_equal(ls.line_group[1], -1);
    assert_int_equal(ls.line_group[2], 0);
    assert_int_equal(ls.line_group[3], 1);
    assert_int_equal(ls.line_group[5], -1);
    assert_int_equal(eigcal_lineset_group_index(&ls, 13), 1);
    assert_int_equal(eigcal_lineset_group_index(&ls, 11), -ENOENT);
    assert_int_equal(eigcal_lineset_add_group(&ls, 13, NULL), -EEXIST);
    assert_int_equal(eigcal_lineset_add_group(&ls, 11, NULL), 2);
    assert_int_equal(eigcal_lineset_add_ortho(&ls, 0, 1), 0);
    assert_int_equal(eigcal_lineset_add_ortho(&ls, 1, 0), -EEXIST);
    assert_int_equal(eigcal_lineset_prune_groups(&ls, 2), 1); /* the new, empty 11 */
    assert_int_equal(ls.northo, 1);
    L = eigcal_lineset_view(&ls);
    assert_int_equal(eigcal_lines_check(&L), EIGCAL_OK);
    assert_int_equal(eigcal_lineset_prune_groups(&ls, 0), 0);
    eigcal_lineset_free(&ls);
}

/* The view of an empty set is usable: nlines 0 and line_start[0] == 0. */
static void test_view_empty_set(void **state)
{
    struct eigcal_lineset ls;
    struct eigcal_lines L;

    (void)state;
    eigcal_lineset_init(&ls, 10, 10);
    L = eigcal_lineset_view(&ls);
    assert_int_equal(L.nlines, 0);
    assert_non_null(L.line_start);
    assert_int_equal(L.line_start[0], 0);
    eigcal_lineset_free(&ls);
}

/* A failed write (missing folder) reports the path and creates nothing. */
static void test_write_missing_dir_fails(void **state)
{
    struct eigcal_lineset ls;
    double xy[6] = {1, 2, 3, 4, 5, 6};
    char dir[512], path[700], err[512];

    (void)state;
    tu_make_tmpdir(dir, sizeof dir, "lines");
    snprintf(path, sizeof path, "%s/no/such/dir/lines.txt", dir);
    eigcal_lineset_init(&ls, 64, 64);
    assert_int_equal(eigcal_lineset_add_line(&ls, -1, 3, xy), 0);
    assert_int_equal(eigcal_lineset_write(path, &ls, err, sizeof err), -ENOENT);
    assert_non_null(strstr(err, path));
    assert_int_equal(tu_count_entries(dir), 0);
    eigcal_lineset_free(&ls);
    tu_remove_tmpdir(dir);
}

/* An aborted atomic write leaves neither the target nor a temporary file. */
static void test_atomic_abort_leaves_nothing(void **state)
{
    char dir[512], path[600], tmp[700];
    FILE *f;

    (void)state;
    tu_make_tmpdir(dir, sizeof dir, "lines");
    snprintf(path, sizeof path, "%s/out.txt", dir);
    f = eigcal_atomic_open(path, tmp, sizeof tmp);
    assert_non_null(f);
    assert_int_equal(strncmp(tmp, path, strlen(path)), 0);
    assert_non_null(strstr(tmp, ".tmp"));
    fputs("partial", f);
    assert_int_equal(tu_count_entries(dir), 1);
    errno = EIO;
    eigcal_atomic_abort(f, tmp);
    assert_int_equal(errno, EIO); /* preserved for the caller's message */
    assert_int_equal(tu_count_entries(dir), 0);
    assert_int_equal(access(path, F_OK), -1);
    tu_remove_tmpdir(dir);
}

/* Commit replaces an existing file whole and leaves no temporary; the mode follows umask. */
static void test_atomic_commit_replaces(void **state)
{
    char dir[512], path[600], tmp[700], *text;
    size_t len;
    FILE *f;
    struct stat st;
    mode_t mask;

    (void)state;
    tu_make_tmpdir(dir, sizeof dir, "lines");
    snprintf(path, sizeof path, "%s/out.txt", dir);
    f = fopen(path, "w");
    assert_non_null(f);
    fputs("old content that is longer than the new", f);
    fclose(f);
    f = eigcal_atomic_open(path, tmp, sizeof tmp);
    assert_non_null(f);
    fputs("new", f);
    /* Until the commit, readers still see the old file. */
    text = tu_slurp(path, &len);
    assert_string_equal(text, "old content that is longer than the new");
    free(text);
    assert_int_equal(eigcal_atomic_commit(f, tmp, path), 0);
    text = tu_slurp(path, &len);
    assert_string_equal(text, "new");
    free(text);
    assert_int_equal(tu_count_entries(dir), 1);
    mask = umask(022);
    umask(mask);
    assert_int_equal(stat(path, &st), 0);
    assert_int_equal((int)(st.st_mode & 0777), (int)(0666 & ~mask));
    tu_remove_tmpdir(dir);
}

/* A device or a FIFO is written in place at commit, never replaced by a rename: /dev/null
 * stays a character device (as root a rename would make it a regular file) and a FIFO's
 * reader gets the whole content; nothing is written there before the commit. */
static void test_atomic_special_files_written_in_place(void **state)
{
    char dir[512], path[600], tmp[700], buf[64];
    struct stat st;
    ssize_t n;
    int rfd;
    FILE *f;

    (void)state;
    f = eigcal_atomic_open("/dev/null", tmp, sizeof tmp);
    assert_non_null(f);
    assert_string_equal(tmp, "");
    fputs("discarded", f);
    assert_int_equal(eigcal_atomic_commit(f, tmp, "/dev/null"), 0);
    assert_int_equal(stat("/dev/null", &st), 0);
    assert_true(S_ISCHR(st.st_mode));

    tu_make_tmpdir(dir, sizeof dir, "lines");
    snprintf(path, sizeof path, "%s/fifo", dir);
    assert_int_equal(mkfifo(path, 0600), 0);
    rfd = open(path, O_RDONLY | O_NONBLOCK);
    assert_true(rfd >= 0);
    f = eigcal_atomic_open(path, tmp, sizeof tmp);
    assert_non_null(f);
    assert_string_equal(tmp, "");
    fputs("whole content", f);
    fflush(f);
    assert_int_equal(read(rfd, buf, sizeof buf), 0); /* nothing before the commit */
    assert_int_equal(eigcal_atomic_commit(f, tmp, path), 0);
    n = read(rfd, buf, sizeof buf - 1);
    assert_int_equal(n, 13);
    buf[n] = '\0';
    assert_string_equal(buf, "whole content");
    close(rfd);
    assert_int_equal(stat(path, &st), 0);
    assert_true(S_ISFIFO(st.st_mode));
    assert_int_equal(tu_count_entries(dir), 1);
    tu_remove_tmpdir(dir);
}

/* Open fails cleanly (NULL, errno) for a missing folder or a too-small name buffer; a
 * failed rename returns -errno and removes the temporary. */
static void test_atomic_failures(void **state)
{
    char dir[512], path[600], tmp[700], small[8];
    FILE *f;

    (void)state;
    tu_make_tmpdir(dir, sizeof dir, "lines");
    snprintf(path, sizeof path, "%s/missing/out.txt", dir);
    errno = 0;
    assert_null(eigcal_atomic_open(path, tmp, sizeof tmp));
    assert_int_equal(errno, ENOENT);
    snprintf(path, sizeof path, "%s/out.txt", dir);
    errno = 0;
    assert_null(eigcal_atomic_open(path, small, sizeof small));
    assert_int_equal(errno, ENAMETOOLONG);
    f = eigcal_atomic_open(path, tmp, sizeof tmp);
    assert_non_null(f);
    fputs("x", f);
    snprintf(path, sizeof path, "%s/missing/out.txt", dir);
    assert_int_equal(eigcal_atomic_commit(f, tmp, path), -ENOENT);
    assert_int_equal(tu_count_entries(dir), 0);
    tu_remove_tmpdir(dir);
}

/* The one reader of a group's "position=" attribute: a whole token, a plain decimal. */
static void test_group_position(void **state)
{
    static const struct {
        const char *attrs;
        int want;
    } cases[] = {
        {"position=4 angle=0", 4},   {"angle=90 position=12", 12}, {"\tposition=7\tangle=0", 7},
        {"position=0", 0},           {"angle=0", -1},               {"", -1},
        {"xposition=3", -1},         {"xposition=3 position=5", 5}, {"position=", -1},
        {"position=-1", -1},         {"position=+2", -1},           {"position=3x", -1},
        {"position= 3", -1},         {"position=1000000000", 1000000000},
        {"position=1000000001", -1}, {"position=99999999999999999999", -1},
    };
    struct eigcal_lineset ls;
    size_t k;
    (void)state;
    eigcal_lineset_init(&ls, 640, 480);
    for (k = 0; k < sizeof cases / sizeof cases[0]; k++)
        assert_int_equal(eigcal_lineset_add_group(&ls, (int)k, cases[k].attrs), (int)k);
    for (k = 0; k < sizeof cases / sizeof cases[0]; k++) {
        int got = eigcal_lineset_group_position(&ls, (int)k);
        if (got != cases[k].want) fail_msg("\"%s\": %d, want %d", cases[k].attrs, got, cases[k].want);
    }
    assert_int_equal(eigcal_lineset_group_position(&ls, -1), -1);
    assert_int_equal(eigcal_lineset_group_position(&ls, (int)k), -1);
    assert_int_equal(eigcal_lineset_group_position(NULL, 0), -1);
    eigcal_lineset_free(&ls);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_read_golden_valid),
        cmocka_unit_test(test_read_limits_and_file_types),
        cmocka_unit_test(test_read_golden_crlf),
        cmocka_unit_test(test_format_golden_canonical),
        cmocka_unit_test(test_write_read_roundtrip_exact),
        cmocka_unit_test(test_parse_large_fast),
        cmocka_unit_test(test_parse_refused),
        cmocka_unit_test(test_parse_newer_version),
        cmocka_unit_test(test_parse_underflow_accepted),
        cmocka_unit_test(test_parse_too_few_points),
        cmocka_unit_test(test_parse_nul_byte),
        cmocka_unit_test(test_parse_crlf_comments_in_memory),
        cmocka_unit_test(test_read_errors_name_file),
        cmocka_unit_test(test_builder_rejects_bad_input),
        cmocka_unit_test(test_prune_groups_small),
        cmocka_unit_test(test_view_empty_set),
        cmocka_unit_test(test_write_missing_dir_fails),
        cmocka_unit_test(test_atomic_abort_leaves_nothing),
        cmocka_unit_test(test_atomic_commit_replaces),
        cmocka_unit_test(test_atomic_special_files_written_in_place),
        cmocka_unit_test(test_atomic_failures),
        cmocka_unit_test(test_group_position),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
