#include "host/util/atomic.h"

#include <errno.h>
#include <fcntl.h>
#include <stdarg.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <unistd.h>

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

int eigcal_atomic_write_buffer(const char *path, const void *data, size_t len, char *err, size_t errlen)
{
    char tmp[4096];
    FILE *f = eigcal_atomic_open(path, tmp, sizeof tmp);
    int rc;
    if (f == NULL) {
        eigcal_set_err(err, errlen, "cannot create %s: %s", path, strerror(errno));
        return -1;
    }
    if (len > 0 && fwrite(data, 1, len, f) != len) {
        int e = errno;
        eigcal_atomic_abort(f, tmp);
        eigcal_set_err(err, errlen, "cannot write %s: %s", path, strerror(e));
        return -1;
    }
    rc = eigcal_atomic_commit(f, tmp, path);
    if (rc != 0) {
        eigcal_set_err(err, errlen, "cannot write %s: %s", path, strerror(-rc));
        return -1;
    }
    return 0;
}

int eigcal_file_read_all(const char *path, char **out, size_t *outlen)
{
    FILE *f = fopen(path, "rb");
    char *buf = NULL, *q;
    size_t cap = 0, len = 0, got;

    if (f == NULL)
        return -errno;
    for (;;) {
        if (len == cap) {
            size_t ncap = cap == 0 ? 65536 : cap * 2;
            q = ncap > cap ? realloc(buf, ncap) : NULL;
            if (q == NULL) {
                free(buf);
                fclose(f);
                return -ENOMEM;
            }
            buf = q;
            cap = ncap;
        }
        got = fread(buf + len, 1, cap - len, f);
        len += got;
        if (got == 0)
            break;
    }
    if (ferror(f)) {
        int e = errno ? errno : EIO;
        free(buf);
        fclose(f);
        return -e;
    }
    fclose(f);
    *out = buf;
    *outlen = len;
    return 0;
}
