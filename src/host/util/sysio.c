/* sysio.c: see sysio.h. */
#include <errno.h>
#include <fcntl.h>
#include <string.h>
#include <sys/ioctl.h>

#include "host/util/sysio.h"
#include "host/util/atomic.h"

int eigcal_ioctl_retry(int fd, unsigned long req, void *arg)
{
    int r;
    do {
        r = ioctl(fd, req, arg);
    } while (r < 0 && errno == EINTR);
    return r < 0 ? -errno : 0;
}

int eigcal_open_device(const char *path, int flags, char *err, size_t errlen)
{
    int fd;
    do {
        fd = open(path, flags);
    } while (fd < 0 && errno == EINTR);
    if (fd < 0) {
        int rc = -errno;
        eigcal_set_err(err, errlen, "cannot open %s: %s", path, strerror(-rc));
        return rc;
    }
    return fd;
}
