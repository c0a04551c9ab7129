/*
 * sysio.h: system-call helpers shared by the host's device code (V4L2 capture, fbdev).
 * Internal to the host library; not installed.
 */
#ifndef EIGCAL_HOST_SYSIO_H
#define EIGCAL_HOST_SYSIO_H

#include <stddef.h>

/* ioctl(fd, req, arg), retried while it is interrupted by a signal (EINTR), as libcamera
 * does. Returns 0 or -errno. */
int eigcal_ioctl_retry(int fd, unsigned long req, void *arg);

/* open(path, flags) of a device, retried on EINTR. On failure err gets "cannot open PATH:
 * REASON" and the result is -errno; else the descriptor. */
int eigcal_open_device(const char *path, int flags, char *err, size_t errlen);

#endif
