/* sysio.c: see sysio.h. */
#include <errno.h>
#include <sys/ioctl.h>

#include "host/util/sysio.h"

int eigcal_ioctl_retry(int fd, unsigned long req, void *arg)
{
    int r;
    do {
        r = ioctl(fd, req, arg);
    } while (r < 0 && errno == EINTR);
    return r < 0 ? -errno : 0;
}
