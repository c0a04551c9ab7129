/* libFuzzer harness: the session folder reader (host/io/session.h). The input is session.txt
 * of a folder that holds a few frames, a link to a frame inside it, a link to a file
 * outside it and a link to a folder outside it. An accepted session must name only frames
 * that resolve inside the folder, and must write and read back with the same frames. */
#define _XOPEN_SOURCE 700 /* realpath */

#include <limits.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "host/io/session.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static char dir[256], real_dir[PATH_MAX];

static void touch(const char *name)
{
    char p[512];
    FILE *f;
    snprintf(p, sizeof p, "%s/%s", dir, name);
    f = fopen(p, "wb");
    if (f == NULL || fputs("frame", f) == EOF || fclose(f) != 0)
        abort();
}

static void link_to(const char *target, const char *name)
{
    char p[512];
    snprintf(p, sizeof p, "%s/%s", dir, name);
    if (symlink(target, p) != 0)
        abort();
}

/* The folder, made once per process (removed by the harness's owner: it lives in TMPDIR). */
static void setup(void)
{
    const char *t = getenv("TMPDIR");
    char p[512];
    snprintf(dir, sizeof dir, "%s/eigcal-fuzz-session-XXXXXX", t != NULL ? t : "/tmp");
    if (mkdtemp(dir) == NULL || realpath(dir, real_dir) == NULL)
        abort();
    touch("p000_white.png");
    touch("p000_black.png");
    touch("p000_a000.png");
    touch("p000_a090.png");
    snprintf(p, sizeof p, "%s/sub", dir);
    if (mkdir(p, 0777) != 0)
        abort();
    touch("sub/p001_a045.png");
    link_to("p000_a000.png", "inside.png");
    link_to("/etc/passwd", "outside.png");
    link_to("/etc", "outdir");
    link_to("sub", "subdir");
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static int ready;
    struct eigcal_session s, t;
    char sp[512], p[512], err[4200], real[PATH_MAX];
    FILE *f;
    int i, rc, partial;

    if (!ready) {
        setup();
        ready = 1;
    }
    snprintf(sp, sizeof sp, "%s/%s", dir, EIGCAL_SESSION_FILE);
    f = fopen(sp, "wb");
    if (f == NULL || (size > 0 && fwrite(data, 1, size, f) != size) || fclose(f) != 0)
        abort();
    for (partial = 0; partial < 2; partial++) {
        if (partial) { /* the write below replaced the input: put it back */
            f = fopen(sp, "wb");
            if (f == NULL || (size > 0 && fwrite(data, 1, size, f) != size) || fclose(f) != 0)
                abort();
        }
        err[0] = '\0';
        rc = partial ? eigcal_session_read_partial(dir, &s, err, sizeof err)
                     : eigcal_session_read(dir, &s, err, sizeof err);
        if (rc != 0) {
            if (err[0] == '\0' || s.nframes != 0 || s.frames != NULL)
                abort();
            continue;
        }
        for (i = 0; i < s.nframes; i++) {
            size_t n = strlen(real_dir);
            snprintf(p, sizeof p, "%s/%s", dir, s.frames[i].file);
            if (realpath(p, real) == NULL || strncmp(real, real_dir, n) != 0 || real[n] != '/')
                abort(); /* a frame outside the folder was accepted */
        }
        /* What the writer makes of it must read back to the same frames (in place of the
         * fuzzed session.txt, which is rewritten on the next input anyway). */
        if (eigcal_session_write(dir, &s, err, sizeof err) != 0)
            abort();
        rc = partial ? eigcal_session_read_partial(dir, &t, err, sizeof err)
                     : eigcal_session_read(dir, &t, err, sizeof err);
        if (rc != 0 || t.nframes != s.nframes || t.width != s.width || t.height != s.height)
            abort();
        for (i = 0; i < s.nframes; i++)
            if (strcmp(s.frames[i].file, t.frames[i].file) != 0 ||
                s.frames[i].pattern != t.frames[i].pattern ||
                s.frames[i].position != t.frames[i].position ||
                s.frames[i].angle != t.frames[i].angle ||
                strcmp(s.frames[i].extra, t.frames[i].extra) != 0)
                abort();
        eigcal_session_free(&t);
        eigcal_session_free(&s);
    }
    return 0;
}
