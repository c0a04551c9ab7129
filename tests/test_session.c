/* Tests of host/session: the session folder reader and writer (README.md, "File formats"). */
#define _XOPEN_SOURCE 700 /* symlink, realpath */

#include "host/io/session.h"

#include <errno.h>
#include <dirent.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <setjmp.h>
#include <cmocka.h>

#include "tmpdir.h"

static char tmpdir[256];

/* A one-byte file NAME in the session folder. */
static void touch(const char *name)
{
    char p[600];

    snprintf(p, sizeof p, "%s/%s", tmpdir, name);
    tu_write_file(p, "x", 1);
}

static void write_session_txt(const char *text)
{
    char p[600];

    snprintf(p, sizeof p, "%s/" EIGCAL_SESSION_FILE, tmpdir);
    tu_write_file(p, text, strlen(text));
}

static int setup_dir(void **state)
{
    char p[600];

    (void)state;
    snprintf(tmpdir, sizeof tmpdir, "/tmp/eigcal-test-session-XXXXXX");
    if (mkdtemp(tmpdir) == NULL)
        return -1;
    touch("a.png");
    touch("b.png");
    touch("c.png");
    touch("d.png");
    snprintf(p, sizeof p, "%s/sub", tmpdir);
    mkdir(p, 0755);
    snprintf(p, sizeof p, "%s/sub/e.png", tmpdir);
    fclose(fopen(p, "w"));
    return 0;
}

static int teardown_dir(void **state)
{
    char cmd[600];

    (void)state;
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", tmpdir);
    return system(cmd);
}

/* Frames written by the writer read back field for field; positions are distinct and sorted. */
static void test_session_roundtrip_fields(void **state)
{
    struct eigcal_session s, r;
    char err[5000];
    int pos[8], n;

    (void)state;
    eigcal_session_init(&s, 640, 480);
    assert_int_equal(eigcal_session_add(&s, 3, EIGCAL_PATTERN_WHITE, 12.0, "a.png"), 0);
    assert_int_equal(eigcal_session_add(&s, 3, EIGCAL_PATTERN_STRIPES, 90.0, "b.png"), 0);
    assert_int_equal(eigcal_session_add(&s, 1, EIGCAL_PATTERN_STRIPES, 22.5, "c.png"), 0);
    assert_int_equal(eigcal_session_add(&s, 0, EIGCAL_PATTERN_BLACK, 0.0, "sub/e.png"), 0);
    assert_int_equal(eigcal_session_add(&s, 1, EIGCAL_PATTERN_STRIPES, 0.1 + 0.2, "d.png"), 0);
    assert_int_equal(eigcal_session_write(tmpdir, &s, err, sizeof err), 0);
    assert_int_equal(eigcal_session_read(tmpdir, &r, err, sizeof err), 0);
    assert_int_equal(r.width, 640);
    assert_int_equal(r.height, 480);
    assert_int_equal(r.nframes, 5);
    assert_string_equal(r.dir, tmpdir);
    for (n = 0; n < 5; n++) {
        assert_int_equal(r.frames[n].position, s.frames[n].position);
        assert_int_equal(r.frames[n].pattern, s.frames[n].pattern);
        assert_true(r.frames[n].angle == s.frames[n].angle); /* exact, even 0.1 + 0.2 */
        assert_string_equal(r.frames[n].file, s.frames[n].file);
        assert_string_equal(r.frames[n].extra, "");
    }
    assert_true(r.frames[0].angle == 0.0); /* angle dropped for white */
    n = eigcal_session_positions(&r, pos, 8);
    assert_int_equal(n, 3);
    assert_int_equal(pos[0], 0);
    assert_int_equal(pos[1], 1);
    assert_int_equal(pos[2], 3);
    assert_int_equal(eigcal_session_positions(&r, pos, 1), 3);
    assert_int_equal(eigcal_session_positions(&r, NULL, 0), 3);
    eigcal_session_free(&s);
    eigcal_session_free(&r);
    assert_null(r.frames);
    assert_int_equal(r.nframes, 0);
}

/* The writer spells angles plainly ("angle=90", not "9e+01"). */
static void test_session_write_plain_angles(void **state)
{
    struct eigcal_session s;
    char err[5000], p[600], text[2000];
    FILE *f;
    size_t n;

    (void)state;
    eigcal_session_init(&s, 8, 8);
    assert_int_equal(eigcal_session_add(&s, 0, EIGCAL_PATTERN_STRIPES, 90.0, "a.png"), 0);
    assert_int_equal(eigcal_session_add(&s, 0, EIGCAL_PATTERN_STRIPES, 135.0, "b.png"), 0);
    assert_int_equal(eigcal_session_write(tmpdir, &s, err, sizeof err), 0);
    snprintf(p, sizeof p, "%s/session.txt", tmpdir);
    f = fopen(p, "r");
    assert_non_null(f);
    n = fread(text, 1, sizeof text - 1, f);
    fclose(f);
    text[n] = '\0';
    assert_int_equal(EIGCAL_SESSION_VERSION, 1);
    assert_non_null(strstr(text, "eigcal-session 1\nimage 8 8\n"));
    assert_non_null(strstr(text, "frame position=0 pattern=stripes angle=90 file=a.png\n"));
    assert_non_null(strstr(text, "angle=135 file=b.png"));
    eigcal_session_free(&s);
}

/* Comments, blank lines, CRLF, tokens in any order, unknown keys and patterns are accepted,
 * kept in extra and written back. */
static void test_session_unknown_tokens_kept(void **state)
{
    struct eigcal_session s, r;
    char err[5000];

    (void)state;
    write_session_txt("# a comment line\n"
                      "\n"
                      "eigcal-session 1   # trailing comment\r\n"
                      "image 1280 800\n"
                      "frame file=a.png exposure=10 angle=45 pattern=stripes position=2\n"
                      "frame position=2 pattern=checker file=b.png\n"
                      "frame position=2 pattern=white angle=3 file=c.png gain=1.5 # note\n");
    assert_int_equal(eigcal_session_read(tmpdir, &s, err, sizeof err), 0);
    assert_int_equal(s.nframes, 3);
    assert_int_equal(s.width, 1280);
    assert_int_equal(s.frames[0].pattern, EIGCAL_PATTERN_STRIPES);
    assert_true(s.frames[0].angle == 45.0);
    assert_int_equal(s.frames[0].position, 2);
    assert_string_equal(s.frames[0].extra, "exposure=10");
    assert_int_equal(s.frames[1].pattern, EIGCAL_PATTERN_OTHER);
    assert_string_equal(s.frames[1].extra, "pattern=checker");
    assert_int_equal(s.frames[2].pattern, EIGCAL_PATTERN_WHITE);
    assert_string_equal(s.frames[2].extra, "gain=1.5 angle=3");
    assert_int_equal(eigcal_session_write(tmpdir, &s, err, sizeof err), 0);
    assert_int_equal(eigcal_session_read(tmpdir, &r, err, sizeof err), 0);
    assert_int_equal(r.frames[1].pattern, EIGCAL_PATTERN_OTHER);
    assert_string_equal(r.frames[1].extra, "pattern=checker");
    assert_string_equal(r.frames[0].extra, "exposure=10");
    assert_string_equal(r.frames[2].extra, "gain=1.5 angle=3");
    eigcal_session_free(&s);
    eigcal_session_free(&r);
}

struct bad_case {
    const char *text;
    const char *where;  /* ":LINE:" expected in the message */
    const char *what;   /* substring expected in the message */
};

#define HDR "eigcal-session 1\nimage 640 480\n"
#define OKF "frame position=0 pattern=stripes angle=0 file=a.png\n"

/* Every malformed session is refused with "DIR/session.txt:LINE: reason" and s left empty. */
static void test_session_malformed_refused(void **state)
{
    static const struct bad_case cases[] = {
        {"eigcal-sessio 1\nimage 640 480\n" OKF, ":1:", "bad header"},
        {"image 640 480\n" OKF, ":1:", "bad header"},
        {"eigcal-session 2\nimage 640 480\n" OKF, ":1:", "version 2"},
        {"", ":1:", "bad header"},
        {"eigcal-session 1\n" OKF, ":2:", "missing 'image"},
        {"eigcal-session 1\n", ":1:", "missing 'image"},
        {"eigcal-session 1\nimage 640\n" OKF, ":2:", "bad image line"},
        {"eigcal-session 1\nimage 640 -3\n" OKF, ":2:", "bad image line"},
        {HDR "image 640 480\n" OKF, ":3:", "second 'image'"},
        {HDR "frame position=0 pattern=stripes angle=0 file=a.png junk\n", ":3:", "bad token 'junk'"},
        {HDR "frame position=0 pattern=stripes angle=0 =a.png\n", ":3:", "bad token"},
        {HDR OKF "frame position=0 angle=0 file=b.png\n", ":4:", "without pattern"},
        {HDR "frame position=0 pattern=stripes file=a.png\n", ":3:", "without angle"},
        {HDR "frame position=0 pattern=stripes angle=abc file=a.png\n", ":3:", "bad angle"},
        {HDR "frame position=0 pattern=stripes angle=nan file=a.png\n", ":3:", "bad angle"},
        {HDR "frame position=-1 pattern=stripes angle=0 file=a.png\n", ":3:", "bad position"},
        {HDR "frame position=x pattern=stripes angle=0 file=a.png\n", ":3:", "bad position"},
        {HDR "frame pattern=stripes angle=0 file=a.png\n", ":3:", "without position"},
        {HDR "frame position=0 pattern=stripes angle=0\n", ":3:", "without file"},
        {HDR "frame position=0 position=1 pattern=stripes angle=0 file=a.png\n", ":3:", "twice"},
        {HDR "frame position=0 pattern=stripes angle=0 file=../a.png\n", ":3:", "escapes"},
        {HDR "frame position=0 pattern=stripes angle=0 file=sub/../../a.png\n", ":3:", "escapes"},
        {HDR "frame position=0 pattern=stripes angle=0 file=/etc/passwd\n", ":3:", "escapes"},
        {HDR OKF "frame position=0 pattern=stripes angle=9 file=zz.png\n", ":4:",
         "'zz.png' does not exist"},
        {HDR "frame position=0 pattern=stripes angle=0 file=sub\n", ":3:", "not a regular file"},
        {HDR OKF "frame position=1 pattern=white file=a.png\n", ":4:", "already used by line 3"},
        {HDR OKF "frame position=1 pattern=white file=./a.png\n", ":4:", "already used by line 3"},
        {HDR "# only comments\n", ":3:", "empty session"},
        {HDR "frame position=0 pattern=white file=a.png\n", ":3:", "no stripes frame"},
        {HDR OKF "line 0 5\n", ":4:", "unknown line 'line'"},
    };
    struct eigcal_session s;
    char err[5000], prefix[600];
    size_t i;

    (void)state;
    snprintf(prefix, sizeof prefix, "%s/session.txt:", tmpdir);
    for (i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        write_session_txt(cases[i].text);
        err[0] = '\0';
        /* a missing frame file is what the OS says; everything else is malformed data */
        if (eigcal_session_read(tmpdir, &s, err, sizeof err) !=
            (strstr(cases[i].what, "does not exist") != NULL ? -ENOENT : -EINVAL))
            fail_msg("case %u was accepted or gave the wrong code:\n%s", (unsigned)i,
                     cases[i].text);
        if (strncmp(err, prefix, strlen(prefix)) != 0 || strstr(err, cases[i].where) == NULL ||
            strstr(err, cases[i].what) == NULL)
            fail_msg("case %u: message '%s' lacks '%s' / '%s'", (unsigned)i, err,
                     cases[i].where, cases[i].what);
        assert_null(s.frames);
        assert_int_equal(s.nframes, 0);
    }
}

/* A capture stopped in its first position (white only, or no frame yet) is refused by
 * eigcal_session_read but read by eigcal_session_read_partial (for --resume), which still
 * refuses everything else that is malformed. */
static void test_session_partial_read(void **state)
{
    struct eigcal_session s;
    char err[5000];

    (void)state;
    write_session_txt(HDR "frame position=0 pattern=white file=a.png\n");
    assert_int_equal(eigcal_session_read(tmpdir, &s, err, sizeof err), -EINVAL);
    assert_int_equal(eigcal_session_read_partial(tmpdir, &s, err, sizeof err), 0);
    assert_int_equal(s.nframes, 1);
    assert_int_equal(s.frames[0].pattern, EIGCAL_PATTERN_WHITE);
    assert_int_equal(s.width, 640);
    eigcal_session_free(&s);
    write_session_txt(HDR);
    assert_int_equal(eigcal_session_read(tmpdir, &s, err, sizeof err), -EINVAL);
    assert_int_equal(eigcal_session_read_partial(tmpdir, &s, err, sizeof err), 0);
    assert_int_equal(s.nframes, 0);
    eigcal_session_free(&s);
    write_session_txt(HDR "frame position=0 pattern=white file=zz.png\n");
    assert_int_equal(eigcal_session_read_partial(tmpdir, &s, err, sizeof err), -ENOENT);
    assert_non_null(strstr(err, "'zz.png' does not exist"));
    write_session_txt("eigcal-session 2\nimage 640 480\n");
    assert_int_equal(eigcal_session_read_partial(tmpdir, &s, err, sizeof err), -EINVAL);
    assert_non_null(strstr(err, "version 2"));
}

/* A folder without session.txt is "cannot open" naming the file; a trailing slash on the
 * folder name does not double it. */
static void test_session_missing_file(void **state)
{
    struct eigcal_session s;
    char err[5000], dir[600];

    (void)state;
    snprintf(dir, sizeof dir, "%s/sub/", tmpdir);
    assert_int_equal(eigcal_session_read(dir, &s, err, sizeof err), -ENOENT);
    assert_non_null(strstr(err, "/sub/session.txt: cannot open"));
    assert_null(strstr(err, "//"));
}

/* add refuses bad arguments; write refuses a bad image size and a missing folder. */
static void test_session_add_write_errors(void **state)
{
    struct eigcal_session s;
    char err[5000], dir[600];

    (void)state;
    eigcal_session_init(&s, 640, 480);
    assert_int_equal(eigcal_session_add(&s, -1, EIGCAL_PATTERN_WHITE, 0.0, "a.png"), -EINVAL);
    assert_int_equal(eigcal_session_add(&s, 0, 7, 0.0, "a.png"), -EINVAL);
    assert_int_equal(eigcal_session_add(&s, 0, EIGCAL_PATTERN_STRIPES, NAN, "a.png"), -EINVAL);
    assert_int_equal(eigcal_session_add(&s, 0, EIGCAL_PATTERN_STRIPES, 0.0, "a b.png"), -EINVAL);
    assert_int_equal(eigcal_session_add(&s, 0, EIGCAL_PATTERN_STRIPES, 0.0, "../a.png"), -EINVAL);
    assert_int_equal(eigcal_session_add(&s, 0, EIGCAL_PATTERN_STRIPES, 0.0, ""), -EINVAL);
    assert_int_equal(s.nframes, 0);
    for (int i = 0; i < 100; i++) { /* growth past the first allocation */
        char name[32];
        snprintf(name, sizeof name, "f%03d.png", i);
        assert_int_equal(eigcal_session_add(&s, i / 6, EIGCAL_PATTERN_STRIPES, i * 1.5, name), 0);
    }
    assert_int_equal(s.nframes, 100);
    assert_string_equal(s.frames[99].file, "f099.png");
    assert_int_equal(eigcal_session_positions(&s, NULL, 0), 17);
    snprintf(dir, sizeof dir, "%s/no-such-folder", tmpdir);
    assert_int_equal(eigcal_session_write(dir, &s, err, sizeof err), -ENOENT);
    assert_non_null(strstr(err, "no-such-folder/session.txt"));
    s.width = 0;
    assert_int_equal(eigcal_session_write(tmpdir, &s, err, sizeof err), -EINVAL);
    assert_non_null(strstr(err, "bad image size"));
    eigcal_session_free(&s);
    eigcal_session_free(&s);
    eigcal_session_free(NULL);
    assert_string_equal(eigcal_session_pattern_name(EIGCAL_PATTERN_STRIPES), "stripes");
}

/* Frames that are symbolic links, or lie in a linked folder, are refused when the link leads
 * out of the session folder (the message names the frame, its target and the folder), and
 * followed when it stays inside. */
static void test_session_symlinks_stay_inside(void **state)
{
    char outside[256], p[600], q[600], cmd[2400], err[5000];
    struct eigcal_session s;

    (void)state;
    snprintf(outside, sizeof outside, "/tmp/eigcal-test-session-out-XXXXXX");
    assert_non_null(mkdtemp(outside));
    snprintf(p, sizeof p, "%s/secret.png", outside);
    tu_write_file(p, "not part of the session", 23);
    snprintf(q, sizeof q, "%s/out.png", tmpdir);
    assert_int_equal(symlink(p, q), 0);
    snprintf(q, sizeof q, "%s/outdir", tmpdir);
    assert_int_equal(symlink(outside, q), 0);
    snprintf(q, sizeof q, "%s/in.png", tmpdir);
    assert_int_equal(symlink("c.png", q), 0);
    snprintf(q, sizeof q, "%s/insub", tmpdir);
    assert_int_equal(symlink("sub", q), 0);
    snprintf(q, sizeof q, "%s/up.png", tmpdir);
    snprintf(p, sizeof p, "../%s/secret.png", strrchr(outside, '/') + 1);
    assert_int_equal(symlink(p, q), 0); /* relative target that climbs out */

    write_session_txt(HDR OKF "frame position=1 pattern=white file=out.png\n");
    assert_int_equal(eigcal_session_read(tmpdir, &s, err, sizeof err), -EINVAL);
    assert_non_null(strstr(err, ":4: file 'out.png' is a symbolic link"));
    assert_non_null(strstr(err, "secret.png, outside the session folder"));
    assert_null(s.frames);

    write_session_txt(HDR OKF "frame position=1 pattern=white file=outdir/secret.png\n");
    assert_int_equal(eigcal_session_read(tmpdir, &s, err, sizeof err), -EINVAL);
    assert_non_null(strstr(err, ":4: file 'outdir/secret.png' is a symbolic link (or lies in a "
                                "linked folder)"));

    write_session_txt(HDR "frame position=1 pattern=stripes angle=0 file=up.png\n");
    assert_int_equal(eigcal_session_read_partial(tmpdir, &s, err, sizeof err), -EINVAL);
    assert_non_null(strstr(err, ":3: file 'up.png' is a symbolic link"));

    /* Links whose targets stay inside the folder are fine. */
    write_session_txt(HDR OKF "frame position=1 pattern=white file=in.png\n"
                      "frame position=1 pattern=stripes angle=5 file=insub/e.png\n");
    assert_int_equal(eigcal_session_read(tmpdir, &s, err, sizeof err), 0);
    assert_int_equal(s.nframes, 3);
    assert_string_equal(s.frames[1].file, "in.png");
    eigcal_session_free(&s);

    /* The folder itself may be reached through a link. */
    snprintf(q, sizeof q, "%s/via-link", outside);
    assert_int_equal(symlink(tmpdir, q), 0);
    assert_int_equal(eigcal_session_read(q, &s, err, sizeof err), 0);
    eigcal_session_free(&s);

    snprintf(cmd, sizeof cmd, "rm -rf '%s' '%s/out.png' '%s/outdir' '%s/in.png' '%s/insub' '%s/up.png'",
             outside, tmpdir, tmpdir, tmpdir, tmpdir, tmpdir);
    assert_int_equal(system(cmd), 0);
}

/* session.txt must be a regular file of at most EIGCAL_SESSION_MAX_BYTES: a device (which
 * getline would read as one endless line) or a huge file is refused before it is read. */
static void test_session_file_limits(void **state)
{
    char p[600], err[5000], *big;
    struct eigcal_session s;
    size_t n = EIGCAL_SESSION_MAX_BYTES + 1, i;

    (void)state;
    snprintf(p, sizeof p, "%s/" EIGCAL_SESSION_FILE, tmpdir);
    unlink(p);
    assert_int_equal(symlink("/dev/zero", p), 0);
    assert_int_equal(eigcal_session_read(tmpdir, &s, err, sizeof err), -EINVAL);
    assert_non_null(strstr(err, "session.txt: not a regular file"));
    unlink(p);
    big = malloc(n);
    assert_non_null(big);
    memset(big, ' ', n);
    memcpy(big, "eigcal-session 1\nimage 64 48\n", 29);
    for (i = 100; i < n; i += 100)
        big[i] = '\n';
    tu_write_file(p, big, n);
    free(big);
    assert_int_equal(eigcal_session_read_partial(tmpdir, &s, err, sizeof err), -EINVAL);
    assert_non_null(strstr(err, "1048577 bytes, more than the limit of 1048576 bytes"));
    assert_null(s.frames);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_session_roundtrip_fields),
        cmocka_unit_test(test_session_write_plain_angles),
        cmocka_unit_test(test_session_unknown_tokens_kept),
        cmocka_unit_test(test_session_malformed_refused),
        cmocka_unit_test(test_session_partial_read),
        cmocka_unit_test(test_session_missing_file),
        cmocka_unit_test(test_session_add_write_errors),
        cmocka_unit_test(test_session_symlinks_stay_inside),
        cmocka_unit_test(test_session_file_limits),
    };
    return cmocka_run_group_tests(tests, setup_dir, teardown_dir);
}
