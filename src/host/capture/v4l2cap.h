/*
 * host/capture/v4l2cap.h: grey frames from a V4L2 capture device by memory-mapped streaming.
 *
 * Talks to the driver through libc's open/ioctl/mmap/poll (not libv4l2), on single-planar
 * (V4L2_BUF_TYPE_VIDEO_CAPTURE) and multi-planar (_MPLANE) nodes. Every frame is reduced to
 * one 8-bit grey image:
 *
 *   preference  format                       grey from
 *   1           GREY                         the samples
 *   2           Y16                          the high byte of each little-endian sample
 *   3, 4        YUYV, UYVY                   the Y samples
 *   5           NV12 (and NV12M)             the Y plane
 *   6           MJPG / JPEG                  libjpeg(-turbo) decoding to grey
 *   7           Bayer 8 bit (BGGR GBRG GRBG RGGB)   2x2 binning: half width and height
 *   8           Bayer 10 bit, 16-bit samples        2x2 binning, >> 2
 *
 * The driver's answer to VIDIOC_S_FMT is honoured: it may change the size (the caller reads
 * width/height afterwards), bytesperline (row padding) and, per frame, bytesused.
 *
 *   struct eigcal_v4l2cap cam;
 *   char err[512];
 *   if (eigcal_v4l2cap_open(&cam, "/dev/video0", 1280, 720, 0, err, sizeof err) != 0) ...
 *   eigcal_v4l2cap_lock_controls(&cam, info, sizeof info, failed, sizeof failed);
 *   eigcal_v4l2cap_start(&cam);
 *   struct eigcal_img8 img;  eigcal_img8_alloc(&img, cam.out_width, cam.out_height, 1);
 *   double t;
 *   int rc = eigcal_v4l2cap_grab(&cam, 2000, &img, &t, NULL);
 *   rc: 0 a frame; -ETIMEDOUT none within the timeout; -EIO a damaged frame (skipped, the
 *   stream goes on); -ENODEV the device is gone; other -errno from the driver.
 *   eigcal_v4l2cap_close(&cam);
 *
 * Timestamps are seconds on CLOCK_MONOTONIC (the clock V4L2 drivers stamp buffers with when
 * they set V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC); a driver that does not gets the time the
 * frame was dequeued. EINTR is retried everywhere. Functions returning int give 0 or -errno.
 */
#ifndef EIGCAL_HOST_V4L2CAP_H
#define EIGCAL_HOST_V4L2CAP_H

#include <stddef.h>
#include <stdint.h>
#include "host/io/png_io.h"

#define EIGCAL_V4L2CAP_MAX_BUFFERS 8
#define EIGCAL_V4L2CAP_MAX_PLANES 4
#define EIGCAL_V4L2CAP_MAX_SAVED 16

struct eigcal_v4l2cap_buffer {
    int nplanes;
    void *start[EIGCAL_V4L2CAP_MAX_PLANES];
    size_t length[EIGCAL_V4L2CAP_MAX_PLANES];
};

struct eigcal_v4l2cap {
    int fd;                /* -1 when closed */
    int mplane;            /* 1 for a multi-planar node */
    uint32_t buf_type;     /* V4L2_BUF_TYPE_VIDEO_CAPTURE or _MPLANE */
    uint32_t fourcc;       /* the format in use */
    int width, height;     /* the driver's frame size, px */
    int out_width, out_height; /* the grey image size (half for Bayer) */
    int nplanes;           /* planes per buffer (multi-planar formats) */
    uint32_t bytesperline[EIGCAL_V4L2CAP_MAX_PLANES];
    uint32_t sizeimage[EIGCAL_V4L2CAP_MAX_PLANES];
    int nbuffers;
    struct eigcal_v4l2cap_buffer buf[EIGCAL_V4L2CAP_MAX_BUFFERS];
    int streaming;
    char driver[17], card[33];
    uint32_t frames, damaged; /* counters since open */
    int mains;             /* 50 or 60: the power-line filter lock_controls sets; 0: left */
    int nsaved;            /* controls lock_controls set, with their previous values */
    struct {
        uint32_t id;
        int32_t value;
    } saved[EIGCAL_V4L2CAP_MAX_SAVED];
};

/* Open the device, pick the format (force_fourcc if not 0, else the preference order
 * above among what VIDIOC_ENUM_FMT offers), ask for width x height (0 x 0 keeps the
 * driver's current size), read the driver's answer and map the buffers. On failure err
 * says what went wrong (no such device, not a capture device, no streaming, no format we
 * can read: the list the driver offers) and cam is closed. */
int eigcal_v4l2cap_open(struct eigcal_v4l2cap *cam, const char *path, int width, int height,
                        uint32_t force_fourcc, char *err, size_t errlen);

/* Where the driver has them, switch exposure, gain and white balance to manual keeping the
 * values their automatics had chosen (V4L2_CID_EXPOSURE_AUTO to manual with
 * V4L2_CID_EXPOSURE_ABSOLUTE kept, V4L2_CID_AUTOGAIN off with V4L2_CID_GAIN kept,
 * V4L2_CID_AUTO_WHITE_BALANCE off with V4L2_CID_WHITE_BALANCE_TEMPERATURE kept), exposure
 * priority off, and with cam->mains 50 or 60 the power-line filter
 * (V4L2_CID_POWER_LINE_FREQUENCY) to that frequency, so the patterns do not pump the
 * exposure. Best effort: info gets what was locked ("exposure locked at 166 x 100 us, gain
 * locked at 32, ..."), failed what could not be ("white balance (no control), gain (refused:
 * Permission denied)", "" when none). Every control set is remembered with its previous value
 * for eigcal_v4l2cap_restore_controls. Returns the number of controls locked. */
int eigcal_v4l2cap_lock_controls(struct eigcal_v4l2cap *cam, char *info, size_t infolen,
                                 char *failed, size_t failedlen);

/* Put back every control lock_controls set, newest first. Returns how many went back (the
 * rest: the device is gone). close does it too. */
int eigcal_v4l2cap_restore_controls(struct eigcal_v4l2cap *cam);

/* Queue every buffer and start streaming / stop streaming (which returns all buffers). */
int eigcal_v4l2cap_start(struct eigcal_v4l2cap *cam);
int eigcal_v4l2cap_stop(struct eigcal_v4l2cap *cam);

/* Wait up to timeout_ms for the next frame and convert it into out (grey, out_width x
 * out_height, allocated by the caller). t (may be NULL): its timestamp, seconds on
 * CLOCK_MONOTONIC; seq (may be NULL): the driver's sequence number. */
int eigcal_v4l2cap_grab(struct eigcal_v4l2cap *cam, int timeout_ms, struct eigcal_img8 *out,
                        double *t, uint32_t *seq);

/* Stop, unmap and close. Safe on a closed or failed cam. */
void eigcal_v4l2cap_close(struct eigcal_v4l2cap *cam);

/* Convert one frame of format fourcc (width x height as the driver reports it) to grey.
 * plane[i] / bytesperline[i] / bytesused[i] describe the nplanes planes (NV12 in one
 * buffer has its Y plane first). out must be the grey size (half for Bayer). -EINVAL for
 * an unknown format or bad sizes, -EIO when bytesused is too small or a JPEG does not
 * decode to the expected size. Used by grab; public for tests. */
int eigcal_v4l2cap_convert(uint32_t fourcc, int width, int height, int nplanes,
                           const unsigned char *const *plane, const uint32_t *bytesperline,
                           const size_t *bytesused, struct eigcal_img8 *out);

/* 1 when fourcc is a format this module reads; the grey size it gives for width x height. */
int eigcal_v4l2cap_supported(uint32_t fourcc, int width, int height, int *out_w, int *out_h);

/* The four characters of a fourcc (non-printable ones as '?'), NUL-terminated. */
const char *eigcal_v4l2cap_fourcc_str(uint32_t fourcc, char buf[5]);

/* Parse "YUYV", "GREY", "MJPG", ... into a fourcc; 0 when s is not 4 characters. */
uint32_t eigcal_v4l2cap_fourcc_parse(const char *s);

#endif
