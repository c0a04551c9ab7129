#include "host/util/atomic.h"

#include <errno.h>
#include <fcntl.h>
#include <stdarg.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <unistd.h>

/* 1 when path names an existing file that is neither regular nor a directory (a character
 * or block device, a FIFO, a socket): it is written in place, never replaced. */
static int is_special(const char *path)
{
    struct stat sb;
    return stat(path, &sb) == 0 && !S_ISREG(sb.st_mode) && !S_ISDIR(sb.st_mode);
}

FILE *eigcal_atomic_open(const char *path, char *tmp_path, size_t tmp_len)
{
    static const char suffix[] = ".tmpXXXXXX";
    size_t n;
    int fd;
    mode_t mask;
    FILE *f;

    if (path == NULL || tmp_path == NULL || path[0] == '\0') {
        errno = EINVAL;
        return NULL;
    }
    if (strcmp(path, EIGCAL_ATOMIC_STDOUT) == 0 || is_special(path)) {
        /* stdout, or a device or pipe (/dev/null, a FIFO): the output is held in an anonymous
         * file until commit copies it, so that a failure writes nothing there either (and a
         * rename never replaces the device node: as root it would) */
        if (tmp_len < 1) {
            errno = ENAMETOOLONG;
            return NULL;
        }
        tmp_path[0] = '\0';
        return tmpfile();
    }
    n = strlen(path);
    if (tmp_len < n + sizeof suffix) {
        errno = ENAMETOOLONG;
        return NULL;
    }
    memcpy(tmp_path, path, n);
    memcpy(tmp_path + n, suffix, sizeof suffix);
    fd = mkstemp(tmp_path);
    if (fd < 0)
        return NULL;
    /* mkstemp creates the file 0600; an output file should get what fopen would give it.
     * umask can only be read by setting it, so set it straight back. */
    mask = umask(022);
    umask(mask);
    if (fchmod(fd, (mode_t)(0666 & ~mask)) != 0) {
        int e = errno;
        close(fd);
        unlink(tmp_path);
        errno = e;
        return NULL;
    }
    f = fdopen(fd, "wb");
    if (f == NULL) {
        int e = errno;
        close(fd);
        unlink(tmp_path);
        errno = e;
        return NULL;
    }
    return f;
}

/* fsync the directory holding path so the rename itself survives a power cut. Some file
 * systems refuse fsync on a directory (EINVAL); that is not worth failing the write for. */
static void sync_parent_dir(const char *path)
{
    char dir[4096];
    const char *slash = strrchr(path, '/');
    size_t n;
    int fd;

    if (slash == NULL) {
        dir[0] = '.';
        dir[1] = '\0';
    } else {
        n = (size_t)(slash - path);
        if (n == 0)
            n = 1; /* "/file" lives in "/" */
        if (n >= sizeof dir)
            return;
        memcpy(dir, path, n);
        dir[n] = '\0';
    }
    do {
        fd = open(dir, O_RDONLY);
    } while (fd < 0 && errno == EINTR);
    if (fd < 0)
        return;
    (void)fsync(fd);
    (void)close(fd);
}

/* The stdout and device cases of commit: copy the anonymous file f to out (stdout, or the
 * device opened for writing) and close f. */
static int commit_copy(FILE *f, FILE *out)
{
    char buf[8192];
    size_t n;
    int rc = ferror(f) || fflush(f) != 0 || fseek(f, 0L, SEEK_SET) != 0 ? -EIO : 0;
    while (rc == 0 && (n = fread(buf, 1, sizeof buf, f)) > 0)
        if (fwrite(buf, 1, n, out) != n) rc = errno ? -errno : -EIO;
    if (rc == 0 && ferror(f)) rc = -EIO;
    fclose(f);
    errno = 0;
    if (fflush(out) != 0 && rc == 0) rc = errno ? -errno : -EIO;
    return rc;
}

/* The device case of commit: open path for writing in place (no creation) and copy. */
static int commit_special(FILE *f, const char *path)
{
    int rc;
    FILE *out = fopen(path, "wb"); /* (truncation means nothing to a device or a FIFO) */
    if (out == NULL) {
        rc = errno ? -errno : -EIO;
        fclose(f);
        return rc;
    }
    rc = commit_copy(f, out);
    errno = 0;
    if (fclose(out) != 0 && rc == 0) rc = errno ? -errno : -EIO;
    return rc;
}

int eigcal_atomic_commit(FILE *f, const char *tmp_path, const char *path)
{
    int rc = 0;
    int fd;

    if (f == NULL || tmp_path == NULL || path == NULL) {
        if (f != NULL)
            fclose(f);
        if (tmp_path != NULL)
            unlink(tmp_path);
        return -EINVAL;
    }
    if (tmp_path[0] == '\0')
        return strcmp(path, EIGCAL_ATOMIC_STDOUT) == 0 ? commit_copy(f, stdout)
                                                        : commit_special(f, path);
    if (ferror(f))
        rc = -EIO; /* an earlier fwrite failed and the caller did not notice */
    errno = 0;
    if (rc == 0 && fflush(f) != 0)
        rc = errno ? -errno : -EIO;
    if (rc == 0) {
        fd = fileno(f);
        while (fsync(fd) != 0) {
            if (errno != EINTR) {
                rc = -errno;
                break;
            }
        }
    }
    /* fclose reports write errors that were buffered (NFS, full disks) and must not be
     * ignored even when everything before it succeeded. */
    errno = 0;
    if (fclose(f) != 0 && rc == 0)
        rc = errno ? -errno : -EIO;
    if (rc == 0 && rename(tmp_path, path) != 0)
        rc = -errno;
    if (rc != 0) {
        unlink(tmp_path);
        return rc;
    }
    sync_parent_dir(path);
    return 0;
}

void eigcal_atomic_abort(FILE *f, const char *tmp_path)
{
    int e = errno;

    if (f != NULL)
        fclose(f);
    if (tmp_path != NULL && tmp_path[0] != '\0')
        unlink(tmp_path);
    errno = e;
}

void eigcal_set_err(char *err, size_t errlen, const char *fmt, ...)
{
    va_list ap;

    if (err == NULL || errlen == 0)
        return;
    va_start(ap, fmt);
    vsnprintf(err, errlen, fmt, ap);
    va_end(ap);
}

int eigcal_err_input(char *err, size_t errlen, const char *name, int line, const char *fmt, ...)
{
    char msg[400];
    va_list ap;

    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    if (line > 0)
        eigcal_set_err(err, errlen, "%s:%d: %s", name, line, msg);
    else
        eigcal_set_err(err, errlen, "%s: %s", name, msg);
    return -EINVAL;
}

int eigcal_atomic_write_buffer(const char *path, const void *data, size_t len, char *err, size_t errlen)
{
    char tmp[4096];
    FILE *f = eigcal_atomic_open(path, tmp, sizeof tmp);
    int rc;
    if (f == NULL) {
        int e = errno != 0 ? errno : EIO;
        eigcal_set_err(err, errlen, "cannot create %s: %s", path, strerror(e));
        return -e;
    }
    if (len > 0 && fwrite(data, 1, len, f) != len) {
        int e = errno != 0 ? errno : EIO;
        eigcal_atomic_abort(f, tmp);
        eigcal_set_err(err, errlen, "cannot write %s: %s", path, strerror(e));
        return -e;
    }
    rc = eigcal_atomic_commit(f, tmp, path);
    if (rc != 0) {
        eigcal_set_err(err, errlen, "cannot write %s: %s", path, strerror(-rc));
        return rc;
    }
    return 0;
}

/* The reader behind both entry points: 0 or -errno; on -EFBIG *seen is the size of a
 * regular file, or 0 when only "more than max" is known (a pipe). */
static int read_capped(const char *path, size_t max, char **out, size_t *outlen, size_t *seen,
                       int *opened)
{
    struct stat sb;
    char *buf = NULL, *q;
    size_t cap, len = 0;
    ssize_t got;
    int fd, e;

    *out = NULL;
    *outlen = 0;
    *seen = 0;
    *opened = 0;
    do {
        fd = open(path, O_RDONLY);
    } while (fd < 0 && errno == EINTR);
    if (fd < 0)
        return -errno;
    *opened = 1;
    if (fstat(fd, &sb) != 0) {
        e = errno;
        close(fd);
        return -e;
    }
    if (S_ISDIR(sb.st_mode) || S_ISCHR(sb.st_mode) || S_ISBLK(sb.st_mode)) {
        close(fd);
        return S_ISDIR(sb.st_mode) ? -EISDIR : -ENODEV;
    }
    if (S_ISREG(sb.st_mode)) {
        if (sb.st_size < 0 || (unsigned long long)sb.st_size > (unsigned long long)max) {
            *seen = (size_t)sb.st_size;
            close(fd);
            return -EFBIG;
        }
        cap = (size_t)sb.st_size + 1; /* one more byte sees a file that grew meanwhile */
    } else {
        cap = max < 65536 ? max + 1 : 65536;
    }
    for (;;) {
        if (len == cap) {
            size_t ncap;
            if (len > max) /* read max + 1 bytes: there is more than the limit */
                break;
            ncap = cap > (max + 1) / 2 ? max + 1 : 2 * cap;
            q = realloc(buf, ncap + 1);
            if (q == NULL) {
                free(buf);
                close(fd);
                return -ENOMEM;
            }
            buf = q;
            cap = ncap;
        }
        if (buf == NULL) {
            buf = malloc(cap + 1);
            if (buf == NULL) {
                close(fd);
                return -ENOMEM;
            }
        }
        got = read(fd, buf + len, cap - len);
        if (got < 0) {
            if (errno == EINTR)
                continue;
            e = errno;
            free(buf);
            close(fd);
            return -e;
        }
        if (got == 0)
            break;
        len += (size_t)got;
    }
    close(fd);
    if (len > max) {
        free(buf);
        *seen = 0; /* a pipe (or a file that grew): only "more than max" is known */
        return -EFBIG;
    }
    if (buf == NULL) {
        buf = malloc(1);
        if (buf == NULL)
            return -ENOMEM;
    }
    buf[len] = '\0';
    *out = buf;
    *outlen = len;
    *seen = len;
    return 0;
}

int eigcal_file_read_max(const char *path, size_t max, const char *what, char **out,
                         size_t *outlen, char *err, size_t errlen)
{
    size_t seen = 0;
    int rc, opened = 0;

    if (what == NULL)
        what = "file";
    if (path == NULL || out == NULL || outlen == NULL) {
        eigcal_set_err(err, errlen, "no %s given", what);
        return -EINVAL;
    }
    rc = read_capped(path, max, out, outlen, &seen, &opened);
    if (rc == 0)
        return 0;
    if (rc == -EISDIR)
        eigcal_set_err(err, errlen, "%s is a directory, not a %s", path, what);
    else if (rc == -ENODEV)
        eigcal_set_err(err, errlen, "%s is a device, not a %s: give a regular file", path, what);
    else if (rc == -EFBIG && seen > 0)
        eigcal_set_err(err, errlen, "%s is %zu bytes, more than the limit of %zu bytes for a %s",
                       path, seen, max, what);
    else if (rc == -EFBIG)
        eigcal_set_err(err, errlen, "%s holds more than the limit of %zu bytes for a %s", path,
                       max, what);
    else if (rc == -ENOMEM)
        eigcal_set_err(err, errlen, "%s: out of memory reading the %s", path, what);
    else
        eigcal_set_err(err, errlen, "cannot %s %s: %s", opened ? "read" : "open", path,
                       strerror(-rc));
    return rc;
}

int eigcal_file_parse_max(const char *path, size_t max, const char *what,
                          eigcal_file_parser parse, void *out, char *err, size_t errlen)
{
    char *text = NULL;
    size_t len = 0;
    int rc = eigcal_file_read_max(path, max, what, &text, &len, err, errlen);

    if (rc == 0) /* text is NULL on failure */
        rc = parse(text, len, path, out, err, errlen);
    free(text);
    return rc;
}

int eigcal_file_read_all(const char *path, char **out, size_t *outlen)
{
    size_t seen;
    int opened;

    return read_capped(path, EIGCAL_FILE_MAX_BYTES, out, outlen, &seen, &opened);
}
