/* realpath (frames must resolve inside the session folder) is an X/Open function. */
#define _XOPEN_SOURCE 700

#include "host/io/session.h"

#include "host/util/atomic.h"

#include <errno.h>
#include <limits.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/types.h>

#define MAX_TOKENS 64
#define MAX_POSITION 999999

void eigcal_session_init(struct eigcal_session *s, int width, int height)
{
    if (s == NULL)
        return;
    memset(s, 0, sizeof *s);
    s->width = width;
    s->height = height;
}

void eigcal_session_free(struct eigcal_session *s)
{
    if (s == NULL)
        return;
    free(s->frames);
    memset(s, 0, sizeof *s);
}

const char *eigcal_session_pattern_name(int pattern)
{
    switch (pattern) {
    case EIGCAL_PATTERN_WHITE: return "white";
    case EIGCAL_PATTERN_BLACK: return "black";
    case EIGCAL_PATTERN_STRIPES: return "stripes";
    default: return "other";
    }
}

/* A relative path that stays inside the folder: not absolute, no ".." component. */
static int path_escapes(const char *p)
{
    const char *c = p;

    if (p[0] == '/')
        return 1;
    while (*c != '\0') {
        const char *e = strchr(c, '/');
        size_t n = e != NULL ? (size_t)(e - c) : strlen(c);
        if (n == 2 && c[0] == '.' && c[1] == '.')
            return 1;
        if (e == NULL)
            break;
        c = e + 1;
    }
    return 0;
}

static int file_name_ok(const char *file)
{
    size_t n, i;

    if (file == NULL || (n = strlen(file)) == 0 || n >= sizeof ((struct eigcal_session_frame *)0)->file)
        return 0;
    for (i = 0; i < n; i++)
        if (file[i] == ' ' || file[i] == '\t' || file[i] == '\n' || file[i] == '\r' ||
            file[i] == '#')
            return 0;
    return !path_escapes(file);
}

static int grow(struct eigcal_session *s)
{
    struct eigcal_session_frame *f;
    int cap;

    if (s->nframes < s->cap)
        return 0;
    if (s->cap > INT_MAX / 2)
        return -EINVAL;
    cap = s->cap > 0 ? 2 * s->cap : 16;
    f = realloc(s->frames, sizeof *f * (size_t)cap);
    if (f == NULL)
        return -ENOMEM;
    s->frames = f;
    s->cap = cap;
    return 0;
}

int eigcal_session_add(struct eigcal_session *s, int position, int pattern, double angle,
                       const char *file)
{
    struct eigcal_session_frame *fr;

    if (s == NULL || position < 0 || position > MAX_POSITION || pattern < EIGCAL_PATTERN_WHITE ||
        pattern > EIGCAL_PATTERN_OTHER || !isfinite(angle) || !file_name_ok(file))
        return -EINVAL;
    if (grow(s) != 0)
        return -ENOMEM;
    fr = &s->frames[s->nframes++];
    memset(fr, 0, sizeof *fr);
    fr->position = position;
    fr->pattern = pattern;
    fr->angle = pattern == EIGCAL_PATTERN_STRIPES ? angle : 0.0;
    strcpy(fr->file, file);
    return 0;
}

int eigcal_session_positions(const struct eigcal_session *s, int *positions, int max)
{
    int count = 0, last = -1, i;

    if (s == NULL)
        return 0;
    /* Repeated selection of the next larger position: O(n * distinct), small n. */
    for (;;) {
        int next = -1;
        for (i = 0; i < s->nframes; i++) {
            int p = s->frames[i].position;
            if (p > last && (next < 0 || p < next))
                next = p;
        }
        if (next < 0)
            break;
        if (positions != NULL && count < max)
            positions[count] = next;
        count++;
        last = next;
    }
    return count;
}

/* Split line (modified in place) into whitespace-separated tokens. */
static int tokenize(char *line, char **tok, int maxtok)
{
    int n = 0;
    char *p = line;

    for (;;) {
        while (*p == ' ' || *p == '\t' || *p == '\r' || *p == '\n' || *p == '\v' || *p == '\f')
            p++;
        if (*p == '\0')
            return n;
        if (n == maxtok)
            return -EINVAL;
        tok[n++] = p;
        while (*p != '\0' && *p != ' ' && *p != '\t' && *p != '\r' && *p != '\n' && *p != '\v' &&
               *p != '\f')
            p++;
        if (*p != '\0')
            *p++ = '\0';
    }
}

static int parse_int(const char *t, long lo, long hi, int *out)
{
    char *end;
    long v;

    errno = 0;
    v = strtol(t, &end, 10);
    if (end == t || *end != '\0' || errno != 0 || v < lo || v > hi)
        return -EINVAL;
    *out = (int)v;
    return 0;
}

static int parse_double(const char *t, double *out)
{
    char *end;
    double v;

    errno = 0;
    v = strtod(t, &end);
    if (end == t || *end != '\0' || errno == ERANGE || !isfinite(v))
        return -EINVAL;
    *out = v;
    return 0;
}

static int append_extra(char *extra, size_t cap, const char *key, const char *val)
{
    size_t n = strlen(extra);
    int w = snprintf(extra + n, cap - n, "%s%s=%s", n > 0 ? " " : "", key, val);

    if (w < 0 || (size_t)w >= cap - n) {
        extra[n] = '\0';
        return -EINVAL;
    }
    return 0;
}

/* Per-frame identity of the file on disk, to catch one file named twice by two spellings. */
struct file_id {
    dev_t dev;
    ino_t ino;
    int line;
};

struct reader {
    const char *dir;
    char real_dir[PATH_MAX]; /* dir with every link resolved */
    char path[4200]; /* DIR/session.txt */
    char *err;
    size_t errlen;
    struct file_id *ids;
    int idcap;
};

static int parse_frame(struct reader *rd, struct eigcal_session *s, char **tok, int ntok,
                       int lineno)
{
    struct eigcal_session_frame fr;
    int have_pos = 0, have_pat = 0, have_angle = 0, have_file = 0, i;
    char full[4096 + 260];
    struct stat sb;
    const char *angle_text = NULL;

    memset(&fr, 0, sizeof fr);
    for (i = 1; i < ntok; i++) {
        char *eq = strchr(tok[i], '=');
        const char *key, *val;
        if (eq == NULL || eq == tok[i]) {
            eigcal_set_err(rd->err, rd->errlen, "%s:%d: bad token '%s': expected key=value",
                           rd->path, lineno, tok[i]);
            return -EINVAL;
        }
        *eq = '\0';
        key = tok[i];
        val = eq + 1;
        {
            int *seen = strcmp(key, "position") == 0 ? &have_pos
                        : strcmp(key, "pattern") == 0 ? &have_pat
                        : strcmp(key, "angle") == 0   ? &have_angle
                        : strcmp(key, "file") == 0    ? &have_file
                                                      : NULL;
            if (seen != NULL && *seen) {
                eigcal_set_err(rd->err, rd->errlen, "%s:%d: key '%s' given twice", rd->path, lineno,
                               key);
                return -EINVAL;
            }
            if (seen != NULL)
                *seen = 1;
        }
        if (strcmp(key, "position") == 0) {
            if (parse_int(val, 0, MAX_POSITION, &fr.position) != 0) {
                eigcal_set_err(rd->err, rd->errlen,
                               "%s:%d: bad position '%s': expected an integer 0..%d", rd->path,
                               lineno, val, MAX_POSITION);
                return -EINVAL;
            }
        } else if (strcmp(key, "pattern") == 0) {
            if (strcmp(val, "white") == 0)
                fr.pattern = EIGCAL_PATTERN_WHITE;
            else if (strcmp(val, "black") == 0)
                fr.pattern = EIGCAL_PATTERN_BLACK;
            else if (strcmp(val, "stripes") == 0)
                fr.pattern = EIGCAL_PATTERN_STRIPES;
            else if (val[0] == '\0') {
                eigcal_set_err(rd->err, rd->errlen, "%s:%d: empty pattern", rd->path, lineno);
                return -EINVAL;
            } else {
                fr.pattern = EIGCAL_PATTERN_OTHER;
                if (append_extra(fr.extra, sizeof fr.extra, key, val) != 0)
                    goto too_long;
            }
        } else if (strcmp(key, "angle") == 0) {
            if (parse_double(val, &fr.angle) != 0) {
                eigcal_set_err(rd->err, rd->errlen, "%s:%d: bad angle '%s': expected degrees",
                               rd->path, lineno, val);
                return -EINVAL;
            }
            angle_text = val;
        } else if (strcmp(key, "file") == 0) {
            if (val[0] == '\0') {
                eigcal_set_err(rd->err, rd->errlen, "%s:%d: empty file name", rd->path, lineno);
                return -EINVAL;
            }
            if (strlen(val) >= sizeof fr.file) {
                eigcal_set_err(rd->err, rd->errlen, "%s:%d: file name longer than %d bytes",
                               rd->path, lineno, (int)sizeof fr.file - 1);
                return -EINVAL;
            }
            if (path_escapes(val)) {
                eigcal_set_err(rd->err, rd->errlen, "%s:%d: file '%s' escapes the session folder "
                               "(use a path relative to it, without '..')", rd->path, lineno, val);
                return -EINVAL;
            }
            strcpy(fr.file, val);
        } else if (append_extra(fr.extra, sizeof fr.extra, key, val) != 0) {
            goto too_long;
        }
    }
    if (!have_pos) {
        eigcal_set_err(rd->err, rd->errlen, "%s:%d: frame without position=", rd->path, lineno);
        return -EINVAL;
    }
    if (!have_pat) {
        eigcal_set_err(rd->err, rd->errlen,
                       "%s:%d: frame without pattern= (white, black or stripes)", rd->path, lineno);
        return -EINVAL;
    }
    if (fr.pattern == EIGCAL_PATTERN_STRIPES && !have_angle) {
        eigcal_set_err(rd->err, rd->errlen, "%s:%d: stripes frame without angle=", rd->path,
                       lineno);
        return -EINVAL;
    }
    if (fr.pattern != EIGCAL_PATTERN_STRIPES && have_angle) {
        /* Meaningless for this pattern: kept as an unknown token so a rewrite keeps it. */
        fr.angle = 0.0;
        if (append_extra(fr.extra, sizeof fr.extra, "angle", angle_text) != 0)
            goto too_long;
    }
    if (!have_file) {
        eigcal_set_err(rd->err, rd->errlen, "%s:%d: frame without file=", rd->path, lineno);
        return -EINVAL;
    }
    snprintf(full, sizeof full, "%s/%s", rd->dir, fr.file);
    if (stat(full, &sb) != 0) {
        int e = errno;
        eigcal_set_err(rd->err, rd->errlen, "%s:%d: file '%s' does not exist (%s: %s)", rd->path,
                       lineno, fr.file, full, strerror(e));
        return -e;
    }
    if (!S_ISREG(sb.st_mode)) {
        eigcal_set_err(rd->err, rd->errlen, "%s:%d: file '%s' is not a regular file (%s)", rd->path,
                       lineno, fr.file, full);
        return -EINVAL;
    }
    /* A frame that is a symbolic link, or lies in a linked folder, may point anywhere: the
     * tools would read (and an extraction report would show) a file that is not part of the
     * session. Links are fine as long as their target is inside the folder. */
    {
        char real[PATH_MAX];
        size_t n = strlen(rd->real_dir);
        if (realpath(full, real) == NULL) {
            int e = errno;
            eigcal_set_err(rd->err, rd->errlen, "%s:%d: file '%s': cannot resolve %s: %s",
                           rd->path, lineno, fr.file, full, strerror(e));
            return -e;
        }
        if (n > 1 && (strncmp(real, rd->real_dir, n) != 0 || real[n] != '/')) {
            eigcal_set_err(rd->err, rd->errlen,
                           "%s:%d: file '%s' is a symbolic link (or lies in a linked folder) to "
                           "%s, outside the session folder %s: copy the frame into the folder",
                           rd->path, lineno, fr.file, real, rd->real_dir);
            return -EINVAL;
        }
    }
    if (s->nframes >= EIGCAL_SESSION_MAX_FRAMES) {
        eigcal_set_err(rd->err, rd->errlen, "%s:%d: more than %d frames: split the session",
                       rd->path, lineno, EIGCAL_SESSION_MAX_FRAMES);
        return -EINVAL;
    }
    for (i = 0; i < s->nframes; i++) {
        if (strcmp(s->frames[i].file, fr.file) == 0 ||
            (rd->ids[i].dev == sb.st_dev && rd->ids[i].ino == sb.st_ino)) {
            eigcal_set_err(rd->err, rd->errlen, "%s:%d: file '%s' is already used by line %d",
                           rd->path, lineno, fr.file, rd->ids[i].line);
            return -EINVAL;
        }
    }
    if (grow(s) != 0)
        goto nomem;
    if (rd->idcap < s->cap) {
        struct file_id *ids = realloc(rd->ids, sizeof *ids * (size_t)s->cap);
        if (ids == NULL)
            goto nomem;
        rd->ids = ids;
        rd->idcap = s->cap;
    }
    rd->ids[s->nframes].dev = sb.st_dev;
    rd->ids[s->nframes].ino = sb.st_ino;
    rd->ids[s->nframes].line = lineno;
    s->frames[s->nframes++] = fr;
    return 0;

too_long:
    eigcal_set_err(rd->err, rd->errlen,
                   "%s:%d: unknown key=value tokens longer than %d bytes in all", rd->path, lineno,
                   (int)sizeof fr.extra - 1);
    return -EINVAL;
nomem:
    eigcal_set_err(rd->err, rd->errlen, "%s:%d: out of memory", rd->path, lineno);
    return -ENOMEM;
}

static int session_read(const char *dir, struct eigcal_session *s, int partial, char *err,
                        size_t errlen)
{
    struct reader rd;
    FILE *f;
    char *line = NULL;
    size_t linecap = 0;
    ssize_t len;
    char *tok[MAX_TOKENS];
    int lineno = 0, have_header = 0, have_image = 0, nstripes = 0, ntok, i, rc = -EINVAL;
    size_t dl;

    if (s == NULL) {
        eigcal_set_err(err, errlen, "no session to read into");
        return -EINVAL;
    }
    eigcal_session_init(s, 0, 0);
    if (dir == NULL || dir[0] == '\0') {
        eigcal_set_err(err, errlen, "no session folder given");
        return -EINVAL;
    }
    dl = strlen(dir);
    if (dl >= sizeof s->dir) {
        eigcal_set_err(err, errlen, "%s: folder name too long", dir);
        return -EINVAL;
    }
    memset(&rd, 0, sizeof rd);
    rd.dir = dir;
    rd.err = err;
    rd.errlen = errlen;
    snprintf(rd.path, sizeof rd.path, "%s%s%s", dir, dir[dl - 1] == '/' ? "" : "/",
             EIGCAL_SESSION_FILE);
    f = fopen(rd.path, "r");
    if (f == NULL) {
        int e = errno;
        eigcal_set_err(err, errlen, "%s: cannot open: %s", rd.path, strerror(e));
        return -e;
    }
    {
        /* A session.txt is a few kB; refuse devices (/dev/zero would be one endless line)
         * and anything far beyond a real session before reading it. */
        struct stat sb;
        if (fstat(fileno(f), &sb) != 0 || !S_ISREG(sb.st_mode)) {
            eigcal_set_err(err, errlen, "%s: not a regular file", rd.path);
            fclose(f);
            return -EINVAL;
        }
        if (sb.st_size > EIGCAL_SESSION_MAX_BYTES) {
            eigcal_set_err(err, errlen, "%s: %lld bytes, more than the limit of %d bytes for a "
                           "session file", rd.path, (long long)sb.st_size, EIGCAL_SESSION_MAX_BYTES);
            fclose(f);
            return -EINVAL;
        }
    }
    if (realpath(dir, rd.real_dir) == NULL) {
        int e = errno;
        eigcal_set_err(err, errlen, "%s: cannot resolve the session folder: %s", dir,
                       strerror(e));
        fclose(f);
        return -e;
    }
    while ((len = getline(&line, &linecap, f)) >= 0) {
        char *hash;
        lineno++;
        if ((size_t)len != strlen(line)) {
            eigcal_set_err(err, errlen, "%s:%d: NUL byte in a text file", rd.path, lineno);
            goto out;
        }
        hash = strchr(line, '#');
        if (hash != NULL)
            *hash = '\0';
        ntok = tokenize(line, tok, MAX_TOKENS);
        if (ntok == 0)
            continue;
        if (ntok < 0) {
            eigcal_set_err(err, errlen, "%s:%d: more than %d tokens", rd.path, lineno, MAX_TOKENS);
            goto out;
        }
        if (!have_header) {
            int version;
            if (strcmp(tok[0], "eigcal-session") != 0 || ntok != 2 ||
                parse_int(tok[1], 0, INT_MAX, &version) != 0) {
                eigcal_set_err(err, errlen,
                               "%s:%d: bad header: expected 'eigcal-session %d' as the first line",
                               rd.path, lineno, EIGCAL_SESSION_VERSION);
                goto out;
            }
            if (version != EIGCAL_SESSION_VERSION) {
                eigcal_set_err(err, errlen, "%s:%d: session format version %d is not supported "
                               "(this eigcal reads version %d); update eigcal", rd.path, lineno,
                               version, EIGCAL_SESSION_VERSION);
                goto out;
            }
            have_header = 1;
        } else if (strcmp(tok[0], "image") == 0) {
            if (have_image) {
                eigcal_set_err(err, errlen, "%s:%d: second 'image' line", rd.path, lineno);
                goto out;
            }
            if (ntok != 3 || parse_int(tok[1], 1, 65535, &s->width) != 0 ||
                parse_int(tok[2], 1, 65535, &s->height) != 0) {
                eigcal_set_err(err, errlen,
                               "%s:%d: bad image line: expected 'image WIDTH HEIGHT' (1..65535 px)",
                               rd.path, lineno);
                goto out;
            }
            have_image = 1;
        } else if (strcmp(tok[0], "frame") == 0) {
            if (!have_image) {
                eigcal_set_err(err, errlen,
                               "%s:%d: missing 'image WIDTH HEIGHT' line before the first frame",
                               rd.path, lineno);
                goto out;
            }
            rc = parse_frame(&rd, s, tok, ntok, lineno);
            if (rc != 0)
                goto out;
            rc = -EINVAL;
        } else {
            eigcal_set_err(err, errlen, "%s:%d: unknown line '%s' (expected image or frame)",
                           rd.path, lineno, tok[0]);
            goto out;
        }
    }
    if (ferror(f)) {
        rc = errno != 0 ? -errno : -EIO;
        eigcal_set_err(err, errlen, "%s: read error: %s", rd.path, strerror(-rc));
        goto out;
    }
    if (!have_header) {
        eigcal_set_err(err, errlen, "%s:%d: bad header: empty file, expected 'eigcal-session %d'",
                       rd.path, lineno > 0 ? lineno : 1, EIGCAL_SESSION_VERSION);
        goto out;
    }
    if (!have_image) {
        eigcal_set_err(err, errlen, "%s:%d: missing 'image WIDTH HEIGHT' line", rd.path, lineno);
        goto out;
    }
    if (s->nframes == 0 && !partial) {
        eigcal_set_err(err, errlen, "%s:%d: empty session: no frame lines", rd.path, lineno);
        goto out;
    }
    for (i = 0; i < s->nframes; i++)
        nstripes += s->frames[i].pattern == EIGCAL_PATTERN_STRIPES;
    if (nstripes == 0 && !partial) {
        eigcal_set_err(err, errlen, "%s:%d: no stripes frame: a session needs at least one "
                       "pattern=stripes frame", rd.path, lineno);
        goto out;
    }
    memcpy(s->dir, dir, dl + 1);
    rc = 0;
out:
    free(line);
    free(rd.ids);
    fclose(f);
    if (rc != 0)
        eigcal_session_free(s);
    return rc;
}

int eigcal_session_read(const char *dir, struct eigcal_session *s, char *err, size_t errlen)
{
    return session_read(dir, s, 0, err, errlen);
}

int eigcal_session_read_partial(const char *dir, struct eigcal_session *s, char *err,
                                size_t errlen)
{
    return session_read(dir, s, 1, err, errlen);
}

/* The shortest %g rendering of v that reads back exactly. */
static void format_double(char *buf, size_t cap, double v)
{
    int p;

    /* An exponent only where plain digits would be long ("9e+01" reads badly for 90). */
    int plain = v == 0.0 || (fabs(v) >= 1e-4 && fabs(v) < 1e15);

    for (p = 1; p <= 17; p++) {
        snprintf(buf, cap, "%.*g", p, v);
        if (strtod(buf, NULL) == v && (!plain || strchr(buf, 'e') == NULL))
            return;
    }
}

/* Whether extra holds a pattern= token (an OTHER frame's own name). */
static int extra_has_pattern(const char *extra)
{
    const char *p = extra;

    while ((p = strstr(p, "pattern=")) != NULL) {
        if (p == extra || p[-1] == ' ')
            return 1;
        p++;
    }
    return 0;
}

int eigcal_session_write(const char *dir, const struct eigcal_session *s, char *err,
                         size_t errlen)
{
    char path[4200], tmp[4300], num[40];
    FILE *f;
    int i, rc;
    size_t dl;

    if (dir == NULL || dir[0] == '\0' || s == NULL) {
        eigcal_set_err(err, errlen, "no session folder or session given");
        return -EINVAL;
    }
    dl = strlen(dir);
    if (dl >= 4096) {
        eigcal_set_err(err, errlen, "%s: folder name too long", dir);
        return -EINVAL;
    }
    snprintf(path, sizeof path, "%s%s%s", dir, dir[dl - 1] == '/' ? "" : "/",
             EIGCAL_SESSION_FILE);
    if (s->width < 1 || s->height < 1 || s->width > 65535 || s->height > 65535) {
        eigcal_set_err(err, errlen, "%s: bad image size %dx%d", path, s->width, s->height);
        return -EINVAL;
    }
    for (i = 0; i < s->nframes; i++) {
        const struct eigcal_session_frame *fr = &s->frames[i];
        if (!file_name_ok(fr->file) || fr->position < 0 || !isfinite(fr->angle) ||
            strchr(fr->extra, '\n') != NULL || strchr(fr->extra, '#') != NULL) {
            eigcal_set_err(err, errlen, "%s: frame %d (file '%s') cannot be written", path, i,
                           fr->file);
            return -EINVAL;
        }
    }
    f = eigcal_atomic_open(path, tmp, sizeof tmp);
    if (f == NULL) {
        int e = errno;
        eigcal_set_err(err, errlen, "%s: cannot create a temporary file beside it: %s", path,
                       strerror(e));
        return -e;
    }
    fprintf(f, "eigcal-session %d\nimage %d %d\n", EIGCAL_SESSION_VERSION, s->width, s->height);
    for (i = 0; i < s->nframes; i++) {
        const struct eigcal_session_frame *fr = &s->frames[i];
        fprintf(f, "frame position=%d", fr->position);
        if (fr->pattern != EIGCAL_PATTERN_OTHER || !extra_has_pattern(fr->extra))
            fprintf(f, " pattern=%s", eigcal_session_pattern_name(fr->pattern));
        if (fr->pattern == EIGCAL_PATTERN_STRIPES) {
            format_double(num, sizeof num, fr->angle);
            fprintf(f, " angle=%s", num);
        }
        fprintf(f, " file=%s", fr->file);
        if (fr->extra[0] != '\0')
            fprintf(f, " %s", fr->extra);
        fputc('\n', f);
    }
    rc = eigcal_atomic_commit(f, tmp, path);
    if (rc != 0) {
        eigcal_set_err(err, errlen, "%s: cannot write: %s", path, strerror(-rc));
        return rc;
    }
    return 0;
}
