/*
 * sysio.h: system-call helpers shared by the host's device code (V4L2 capture, fbdev).
 * Internal to the host library; not installed.
 */
#ifndef EIGCAL_HOST_SYSIO_H
#define EIGCAL_HOST_SYSIO_H

/* ioctl(fd, req, arg), retried while it is interrupted by a signal (EINTR), as libcamera
 * does. Returns 0 or -errno. */
int eigcal_ioctl_retry(int fd, unsigned long req, void *arg);

#endif
