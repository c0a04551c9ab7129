#include "host/capture/v4l2cap.h"
#include "host/util/sysio.h"
#include "host/util/atomic.h"

#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <time.h>
#include <unistd.h>

#include <jpeglib.h>

#include "host/capture/jpeg_jump.h"
#include <linux/videodev2.h>

/* The order of preference: cheapest exact grey first, then formats that carry grey in a
 * plane, then the compressed one, then raw Bayer that costs half the resolution. */
static const uint32_t preferred[] = {
    V4L2_PIX_FMT_GREY,    V4L2_PIX_FMT_Y16,     V4L2_PIX_FMT_YUYV,    V4L2_PIX_FMT_UYVY,
    V4L2_PIX_FMT_NV12,    V4L2_PIX_FMT_NV12M,   V4L2_PIX_FMT_MJPEG,   V4L2_PIX_FMT_JPEG,
    V4L2_PIX_FMT_SBGGR8,  V4L2_PIX_FMT_SGBRG8,  V4L2_PIX_FMT_SGRBG8,  V4L2_PIX_FMT_SRGGB8,
    V4L2_PIX_FMT_SBGGR10, V4L2_PIX_FMT_SGBRG10, V4L2_PIX_FMT_SGRBG10, V4L2_PIX_FMT_SRGGB10,
};
#define NPREFERRED (sizeof preferred / sizeof preferred[0])

/* ioctl with EINTR retried: 0 or -errno. */

static double now_monotonic(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

const char *eigcal_v4l2cap_fourcc_str(uint32_t fourcc, char buf[5])
{
    int i;
    for (i = 0; i < 4; i++) {
        char c = (char)((fourcc >> (8 * i)) & 0xff);
        buf[i] = (c >= 32 && c < 127) ? c : '?';
    }
    buf[4] = '\0';
    return buf;
}

uint32_t eigcal_v4l2cap_fourcc_parse(const char *s)
{
    if (s == NULL || strlen(s) != 4)
        return 0;
    return v4l2_fourcc((uint32_t)(unsigned char)s[0], (uint32_t)(unsigned char)s[1],
                       (uint32_t)(unsigned char)s[2], (uint32_t)(unsigned char)s[3]);
}

static int is_bayer8(uint32_t f)
{
    return f == V4L2_PIX_FMT_SBGGR8 || f == V4L2_PIX_FMT_SGBRG8 || f == V4L2_PIX_FMT_SGRBG8 ||
           f == V4L2_PIX_FMT_SRGGB8;
}

static int is_bayer10(uint32_t f)
{
    return f == V4L2_PIX_FMT_SBGGR10 || f == V4L2_PIX_FMT_SGBRG10 ||
           f == V4L2_PIX_FMT_SGRBG10 || f == V4L2_PIX_FMT_SRGGB10;
}

int eigcal_v4l2cap_supported(uint32_t fourcc, int width, int height, int *out_w, int *out_h)
{
    size_t i;
    int ok = 0;
    for (i = 0; i < NPREFERRED; i++)
        ok |= preferred[i] == fourcc;
    if (!ok)
        return 0;
    if (is_bayer8(fourcc) || is_bayer10(fourcc)) {
        width /= 2;
        height /= 2;
    }
    if (out_w != NULL)
        *out_w = width;
    if (out_h != NULL)
        *out_h = height;
    return 1;
}

static void jpeg_quiet(j_common_ptr c, int level)
{
    (void)c;
    (void)level;
}

/* Decode a (Motion-)JPEG frame to grey. libjpeg-turbo supplies the standard Huffman tables
 * that UVC cameras leave out of their frames. */
static int decode_jpeg(const unsigned char *data, size_t len, struct eigcal_img8 *out)
{
    struct jpeg_decompress_struct d;
    struct eigcal_jpeg_jump jj;
    volatile int rc = -EIO;

    if (len < 4 || len > (size_t)0xffffffffUL)
        return -EIO;
    d.err = jpeg_std_error(&jj.mgr);
    jj.mgr.error_exit = eigcal_jpeg_jump_fail;
    jj.mgr.emit_message = jpeg_quiet;
    if (setjmp(jj.env) != 0) {
        jpeg_destroy_decompress(&d);
        return -EIO;
    }
    jpeg_create_decompress(&d);
    jpeg_mem_src(&d, (unsigned char *)(uintptr_t)data, (unsigned long)len);
    if (jpeg_read_header(&d, TRUE) != JPEG_HEADER_OK) {
        jpeg_destroy_decompress(&d);
        return -EIO;
    }
    d.out_color_space = JCS_GRAYSCALE;
    jpeg_start_decompress(&d);
    if ((int)d.output_width == out->width && (int)d.output_height == out->height &&
        d.output_components == 1) {
        while (d.output_scanline < d.output_height) {
            JSAMPROW row = out->data + (size_t)d.output_scanline * out->stride;
            jpeg_read_scanlines(&d, &row, 1);
        }
        jpeg_finish_decompress(&d);
        rc = 0;
    } else {
        jpeg_abort_decompress(&d);
    }
    jpeg_destroy_decompress(&d);
    return rc;
}

int eigcal_v4l2cap_convert(uint32_t fourcc, int width, int height, int nplanes,
                           const unsigned char *const *plane, const uint32_t *bytesperline,
                           const size_t *bytesused, struct eigcal_img8 *out)
{
    int ow, oh, x, y;
    size_t bpl, need, bps;
    const unsigned char *p;

    if (width <= 0 || height <= 0 || nplanes < 1 || plane == NULL || plane[0] == NULL ||
        bytesperline == NULL || bytesused == NULL || out == NULL || out->data == NULL ||
        out->channels != 1 || !eigcal_v4l2cap_supported(fourcc, width, height, &ow, &oh) ||
        out->width != ow || out->height != oh)
        return -EINVAL;
    p = plane[0];
    if (fourcc == V4L2_PIX_FMT_MJPEG || fourcc == V4L2_PIX_FMT_JPEG)
        return decode_jpeg(p, bytesused[0], out);

    bps = (fourcc == V4L2_PIX_FMT_Y16 || is_bayer10(fourcc)) ? 2
          : (fourcc == V4L2_PIX_FMT_YUYV || fourcc == V4L2_PIX_FMT_UYVY) ? 2 : 1;
    bpl = bytesperline[0] != 0 ? bytesperline[0] : (size_t)width * bps;
    if (bpl < (size_t)width * bps)
        return -EINVAL;
    /* Only the rows we read must be there: the last one need not carry its padding. For
     * single-buffer NV12 the chroma that follows is not needed either. */
    need = bpl * (size_t)(height - 1) + (size_t)width * bps;
    if (bytesused[0] < need)
        return -EIO;

    if (is_bayer8(fourcc) || is_bayer10(fourcc)) {
        /* Each 2x2 cell holds one R, two G and one B sample whatever the order: their mean
         * is a fair grey for a white-and-black picture, and needs no demosaicing. */
        for (y = 0; y < oh; y++) {
            const unsigned char *r0 = p + (size_t)(2 * y) * bpl;
            const unsigned char *r1 = r0 + bpl;
            unsigned char *o = out->data + (size_t)y * out->stride;
            for (x = 0; x < ow; x++) {
                unsigned s;
                if (is_bayer8(fourcc)) {
                    s = (unsigned)r0[2 * x] + r0[2 * x + 1] + r1[2 * x] + r1[2 * x + 1];
                    o[x] = (unsigned char)((s + 2) >> 2);
                } else {
                    const unsigned char *a = r0 + 4 * x, *b = r1 + 4 * x;
                    /* Four 10-bit samples (upper bits masked) sum to 12 bits: >> 4 is
                     * their mean in 8 bits. */
                    s = (((unsigned)a[0] | (unsigned)a[1] << 8) & 0x3ffu) +
                        (((unsigned)a[2] | (unsigned)a[3] << 8) & 0x3ffu) +
                        (((unsigned)b[0] | (unsigned)b[1] << 8) & 0x3ffu) +
                        (((unsigned)b[2] | (unsigned)b[3] << 8) & 0x3ffu);
                    s = (s + 8) >> 4;
                    o[x] = (unsigned char)(s > 255 ? 255 : s);
                }
            }
        }
        return 0;
    }
    for (y = 0; y < height; y++) {
        const unsigned char *row = p + (size_t)y * bpl;
        unsigned char *o = out->data + (size_t)y * out->stride;
        switch (fourcc) {
        case V4L2_PIX_FMT_GREY:
        case V4L2_PIX_FMT_NV12:
        case V4L2_PIX_FMT_NV12M:
            memcpy(o, row, (size_t)width);
            break;
        case V4L2_PIX_FMT_Y16:
            for (x = 0; x < width; x++)
                o[x] = row[2 * x + 1];
            break;
        case V4L2_PIX_FMT_YUYV:
            for (x = 0; x < width; x++)
                o[x] = row[2 * x];
            break;
        case V4L2_PIX_FMT_UYVY:
            for (x = 0; x < width; x++)
                o[x] = row[2 * x + 1];
            break;
        default:
            return -EINVAL;
        }
    }
    return 0;
}

static void unmap_all(struct eigcal_v4l2cap *cam)
{
    int i, j;
    for (i = 0; i < cam->nbuffers; i++)
        for (j = 0; j < cam->buf[i].nplanes; j++)
            if (cam->buf[i].start[j] != NULL && cam->buf[i].start[j] != MAP_FAILED)
                munmap(cam->buf[i].start[j], cam->buf[i].length[j]);
    memset(cam->buf, 0, sizeof cam->buf);
    cam->nbuffers = 0;
}

void eigcal_v4l2cap_close(struct eigcal_v4l2cap *cam)
{
    struct v4l2_requestbuffers rb;
    if (cam == NULL || cam->fd < 0)
        return;
    if (cam->streaming)
        eigcal_v4l2cap_stop(cam);
    eigcal_v4l2cap_restore_controls(cam);
    unmap_all(cam);
    memset(&rb, 0, sizeof rb);
    rb.count = 0;
    rb.type = cam->buf_type;
    rb.memory = V4L2_MEMORY_MMAP;
    eigcal_ioctl_retry(cam->fd, VIDIOC_REQBUFS, &rb); /* release the driver's buffers; may fail if gone */
    close(cam->fd);
    cam->fd = -1;
}

/* Read the format the driver settled on into cam. */
static int take_format(struct eigcal_v4l2cap *cam, const struct v4l2_format *f, char *err,
                       size_t errlen)
{
    char s[5];
    int i;
    if (cam->mplane) {
        cam->fourcc = f->fmt.pix_mp.pixelformat;
        cam->width = (int)f->fmt.pix_mp.width;
        cam->height = (int)f->fmt.pix_mp.height;
        cam->nplanes = f->fmt.pix_mp.num_planes;
        if (cam->nplanes < 1 || cam->nplanes > EIGCAL_V4L2CAP_MAX_PLANES) {
            eigcal_set_err(err, errlen, "the driver answered with %d planes", cam->nplanes);
            return -EINVAL;
        }
        for (i = 0; i < cam->nplanes; i++) {
            cam->bytesperline[i] = f->fmt.pix_mp.plane_fmt[i].bytesperline;
            cam->sizeimage[i] = f->fmt.pix_mp.plane_fmt[i].sizeimage;
        }
    } else {
        cam->fourcc = f->fmt.pix.pixelformat;
        cam->width = (int)f->fmt.pix.width;
        cam->height = (int)f->fmt.pix.height;
        cam->nplanes = 1;
        cam->bytesperline[0] = f->fmt.pix.bytesperline;
        cam->sizeimage[0] = f->fmt.pix.sizeimage;
    }
    if (cam->width <= 0 || cam->height <= 0 || cam->width > 32768 || cam->height > 32768 ||
        !eigcal_v4l2cap_supported(cam->fourcc, cam->width, cam->height, &cam->out_width,
                                  &cam->out_height) ||
        cam->out_width <= 0 || cam->out_height <= 0) {
        eigcal_set_err(err, errlen,
                       "the driver answered with format %s %dx%d, which cannot be read",
                       eigcal_v4l2cap_fourcc_str(cam->fourcc, s), cam->width, cam->height);
        return -EINVAL;
    }
    return 0;
}

/* A memory-mapped buffer request for buffer index (planes for a multi-planar node, nplanes
 * of them offered), cleared. */
static void buffer_request(const struct eigcal_v4l2cap *cam, struct v4l2_buffer *b,
                           struct v4l2_plane *planes, int index, int nplanes)
{
    memset(b, 0, sizeof *b);
    memset(planes, 0, sizeof(struct v4l2_plane) * VIDEO_MAX_PLANES);
    b->index = (uint32_t)index;
    b->type = cam->buf_type;
    b->memory = V4L2_MEMORY_MMAP;
    if (cam->mplane) {
        b->m.planes = planes;
        b->length = (uint32_t)nplanes;
    }
}

int eigcal_v4l2cap_open(struct eigcal_v4l2cap *cam, const char *path, int width, int height,
                        uint32_t force_fourcc, char *err, size_t errlen)
{
    struct v4l2_capability cap;
    struct v4l2_fmtdesc fd;
    struct v4l2_format f;
    struct v4l2_requestbuffers rb;
    uint32_t caps, offered[64], chosen = 0;
    int noffered = 0, rc, i, j;
    size_t k;
    char s[5];

    memset(cam, 0, sizeof *cam);
    cam->fd = -1;
    cam->fd = eigcal_open_device(path, O_RDWR | O_NONBLOCK, err, errlen);
    if (cam->fd < 0) {
        rc = cam->fd;
        cam->fd = -1;
        return rc;
    }
    memset(&cap, 0, sizeof cap);
    rc = eigcal_ioctl_retry(cam->fd, VIDIOC_QUERYCAP, &cap);
    if (rc != 0) {
        eigcal_set_err(err, errlen, "%s is not a V4L2 device (VIDIOC_QUERYCAP: %s)", path,
                       strerror(-rc));
        goto fail;
    }
    memcpy(cam->driver, cap.driver, 16);
    memcpy(cam->card, cap.card, 32);
    caps = (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps : cap.capabilities;
    if (caps & V4L2_CAP_VIDEO_CAPTURE) {
        cam->mplane = 0;
        cam->buf_type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    } else if (caps & V4L2_CAP_VIDEO_CAPTURE_MPLANE) {
        cam->mplane = 1;
        cam->buf_type = V4L2_BUF_TYPE_VIDEO_CAPTURE_MPLANE;
    } else {
        rc = -ENODEV;
        eigcal_set_err(err, errlen,
                       "%s (%s) is not a video capture device; try another /dev/video*", path,
                       cam->card);
        goto fail;
    }
    if (!(caps & V4L2_CAP_STREAMING)) {
        rc = -ENOTSUP;
        eigcal_set_err(err, errlen, "%s (%s) does not support streaming I/O", path, cam->card);
        goto fail;
    }

    for (i = 0; noffered < 64; i++) {
        memset(&fd, 0, sizeof fd);
        fd.index = (uint32_t)i;
        fd.type = cam->buf_type;
        if (eigcal_ioctl_retry(cam->fd, VIDIOC_ENUM_FMT, &fd) != 0)
            break;
        offered[noffered++] = fd.pixelformat;
    }
    if (force_fourcc != 0) {
        for (i = 0; i < noffered; i++)
            if (offered[i] == force_fourcc)
                chosen = force_fourcc;
        if (chosen == 0 || !eigcal_v4l2cap_supported(chosen, 2, 2, NULL, NULL)) {
            rc = -EINVAL;
            eigcal_set_err(err, errlen, "%s does not offer format %s or it cannot be read", path,
                           eigcal_v4l2cap_fourcc_str(force_fourcc, s));
            goto fail;
        }
    } else {
        for (k = 0; k < NPREFERRED && chosen == 0; k++)
            for (i = 0; i < noffered; i++)
                if (offered[i] == preferred[k])
                    chosen = preferred[k];
    }
    if (chosen == 0) {
        size_t n;
        char list[64 * 5 + 1];
        list[0] = '\0';
        for (i = 0; i < noffered; i++) {
            n = strlen(list);
            snprintf(list + n, sizeof list - n, "%s%s", i ? " " : "",
                     eigcal_v4l2cap_fourcc_str(offered[i], s));
        }
        rc = -EINVAL;
        eigcal_set_err(err, errlen,
                       "%s offers no format eigcal can read (it offers: %s; readable are GREY Y16 "
                       "YUYV UYVY NV12 MJPG and 8/10-bit Bayer)",
                       path, noffered ? list : "none");
        goto fail;
    }

    /* Start from the current format so fields we do not set keep sane values. */
    memset(&f, 0, sizeof f);
    f.type = cam->buf_type;
    rc = eigcal_ioctl_retry(cam->fd, VIDIOC_G_FMT, &f);
    if (rc != 0) {
        eigcal_set_err(err, errlen, "%s: VIDIOC_G_FMT: %s", path, strerror(-rc));
        goto fail;
    }
    if (cam->mplane) {
        if (width > 0 && height > 0) {
            f.fmt.pix_mp.width = (uint32_t)width;
            f.fmt.pix_mp.height = (uint32_t)height;
        }
        f.fmt.pix_mp.pixelformat = chosen;
        f.fmt.pix_mp.field = V4L2_FIELD_NONE;
        for (i = 0; i < VIDEO_MAX_PLANES; i++)
            f.fmt.pix_mp.plane_fmt[i].bytesperline = 0; /* let the driver choose */
    } else {
        if (width > 0 && height > 0) {
            f.fmt.pix.width = (uint32_t)width;
            f.fmt.pix.height = (uint32_t)height;
        }
        f.fmt.pix.pixelformat = chosen;
        f.fmt.pix.field = V4L2_FIELD_NONE;
        f.fmt.pix.bytesperline = 0;
    }
    rc = eigcal_ioctl_retry(cam->fd, VIDIOC_S_FMT, &f);
    if (rc != 0) {
        eigcal_set_err(err, errlen, "%s: VIDIOC_S_FMT %s: %s", path,
                       eigcal_v4l2cap_fourcc_str(chosen, s), strerror(-rc));
        goto fail;
    }
    rc = take_format(cam, &f, err, errlen);
    if (rc != 0)
        goto fail;

    memset(&rb, 0, sizeof rb);
    rb.count = 4;
    rb.type = cam->buf_type;
    rb.memory = V4L2_MEMORY_MMAP;
    rc = eigcal_ioctl_retry(cam->fd, VIDIOC_REQBUFS, &rb);
    if (rc != 0 || rb.count < 2) {
        if (rc == 0)
            rc = -ENOMEM;
        eigcal_set_err(err, errlen, "%s: VIDIOC_REQBUFS (memory-mapped): %s", path,
                       rc == -ENOMEM && rb.count < 2 ? "fewer than 2 buffers" : strerror(-rc));
        goto fail;
    }
    if (rb.count > EIGCAL_V4L2CAP_MAX_BUFFERS)
        rb.count = EIGCAL_V4L2CAP_MAX_BUFFERS;
    for (i = 0; i < (int)rb.count; i++) {
        struct v4l2_buffer b;
        struct v4l2_plane planes[VIDEO_MAX_PLANES];
        buffer_request(cam, &b, planes, i, VIDEO_MAX_PLANES);
        rc = eigcal_ioctl_retry(cam->fd, VIDIOC_QUERYBUF, &b);
        if (rc != 0) {
            eigcal_set_err(err, errlen, "%s: VIDIOC_QUERYBUF %d: %s", path, i, strerror(-rc));
            goto fail;
        }
        cam->nbuffers = i + 1;
        cam->buf[i].nplanes = cam->mplane ? (int)b.length : 1;
        if (cam->buf[i].nplanes < 1 || cam->buf[i].nplanes > EIGCAL_V4L2CAP_MAX_PLANES) {
            rc = -EINVAL;
            cam->buf[i].nplanes = 0;
            eigcal_set_err(err, errlen, "%s: buffer %d has %u planes", path, i, b.length);
            goto fail;
        }
        for (j = 0; j < cam->buf[i].nplanes; j++) {
            size_t len = cam->mplane ? planes[j].length : b.length;
            off_t off = (off_t)(cam->mplane ? planes[j].m.mem_offset : b.m.offset);
            void *m = mmap(NULL, len, PROT_READ | PROT_WRITE, MAP_SHARED, cam->fd, off);
            if (m == MAP_FAILED) {
                rc = -errno;
                cam->buf[i].start[j] = NULL;
                eigcal_set_err(err, errlen, "%s: mmap of buffer %d: %s", path, i, strerror(-rc));
                goto fail;
            }
            cam->buf[i].start[j] = m;
            cam->buf[i].length[j] = len;
        }
    }
    return 0;
fail:
    eigcal_v4l2cap_close(cam);
    return rc;
}

/* Is control id there (and enabled)? */
static int ctrl_present(int fd, uint32_t id, struct v4l2_queryctrl *q)
{
    memset(q, 0, sizeof *q);
    q->id = id;
    return eigcal_ioctl_retry(fd, VIDIOC_QUERYCTRL, q) == 0 &&
           !(q->flags & V4L2_CTRL_FLAG_DISABLED);
}

static int ctrl_get(int fd, uint32_t id, int32_t *value)
{
    struct v4l2_control c;
    int rc;
    memset(&c, 0, sizeof c);
    c.id = id;
    rc = eigcal_ioctl_retry(fd, VIDIOC_G_CTRL, &c);
    if (rc == 0)
        *value = c.value;
    return rc;
}

/* Set control id to value, remembering its value before (the first time) for
 * eigcal_v4l2cap_restore_controls: 1 set, 0 absent, -errno refused. */
static int ctrl_set_saved(struct eigcal_v4l2cap *cam, uint32_t id, int32_t value)
{
    struct v4l2_queryctrl q;
    struct v4l2_control c;
    int32_t old = 0;
    int rc, have_old, k, known = 0;
    if (!ctrl_present(cam->fd, id, &q))
        return 0;
    if (q.flags & V4L2_CTRL_FLAG_READ_ONLY)
        return -EACCES;
    have_old = ctrl_get(cam->fd, id, &old) == 0;
    memset(&c, 0, sizeof c);
    c.id = id;
    c.value = value;
    if ((rc = eigcal_ioctl_retry(cam->fd, VIDIOC_S_CTRL, &c)) != 0)
        return rc;
    for (k = 0; k < cam->nsaved; k++)
        known |= cam->saved[k].id == id;
    if (have_old && !known && cam->nsaved < EIGCAL_V4L2CAP_MAX_SAVED) {
        cam->saved[cam->nsaved].id = id;
        cam->saved[cam->nsaved].value = old;
        cam->nsaved++;
    }
    return 1;
}

/* Append ", TEXT" (or TEXT first) to buf. */
static void add_item(char *buf, size_t len, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;
static void add_item(char *buf, size_t len, const char *fmt, ...)
{
    size_t n;
    va_list ap;
    if (buf == NULL || len == 0)
        return;
    n = strlen(buf);
    if (n > 0 && n + 2 < len) {
        memcpy(buf + n, ", ", 3);
        n += 2;
    }
    va_start(ap, fmt);
    vsnprintf(buf + n, len - n, fmt, ap);
    va_end(ap);
}

static void add_refusal(char *buf, size_t len, const char *name, int r)
{
    if (r == 0)
        add_item(buf, len, "%s (no control)", name);
    else
        add_item(buf, len, "%s (refused: %s)", name, strerror(-r));
}

int eigcal_v4l2cap_lock_controls(struct eigcal_v4l2cap *cam, char *info, size_t infolen,
                                 char *failed, size_t failedlen)
{
    /* An automatic control switched to manual, and the value it had chosen, kept: some
     * drivers jump to a default value when their automatic is switched off. */
    static const struct {
        uint32_t auto_id;
        int32_t manual;
        uint32_t value_id;
        const char *name, *unit;
        int optional; /* absent: nothing to lock, not worth a word */
    } spec[] = {
        {V4L2_CID_EXPOSURE_AUTO, V4L2_EXPOSURE_MANUAL, V4L2_CID_EXPOSURE_ABSOLUTE, "exposure",
         " x 100 us", 0},
        {V4L2_CID_EXPOSURE_AUTO_PRIORITY, 0, 0, "exposure priority", "", 1},
        {V4L2_CID_AUTOGAIN, 0, V4L2_CID_GAIN, "gain", "", 0},
        {V4L2_CID_AUTO_WHITE_BALANCE, 0, V4L2_CID_WHITE_BALANCE_TEMPERATURE, "white balance",
         " K", 0},
    };
    struct v4l2_queryctrl q;
    size_t i;
    int locked = 0, r;

    if (info != NULL && infolen > 0)
        info[0] = '\0';
    if (failed != NULL && failedlen > 0)
        failed[0] = '\0';
    for (i = 0; i < sizeof spec / sizeof spec[0]; i++) {
        int32_t value = 0;
        int have_value = spec[i].value_id != 0 && ctrl_present(cam->fd, spec[i].value_id, &q) &&
                         ctrl_get(cam->fd, spec[i].value_id, &value) == 0;
        r = ctrl_set_saved(cam, spec[i].auto_id, spec[i].manual);
        if (r != 1) {
            if (!(r == 0 && spec[i].optional))
                add_refusal(failed, failedlen, spec[i].name, r);
            continue;
        }
        locked++;
        if (have_value && ctrl_set_saved(cam, spec[i].value_id, value) == 1)
            add_item(info, infolen, "%s locked at %ld%s", spec[i].name, (long)value,
                     spec[i].unit);
        else if (spec[i].value_id == 0)
            add_item(info, infolen, "%s off", spec[i].name);
        else
            add_item(info, infolen, "%s locked", spec[i].name);
    }
    if (cam->mains == 50 || cam->mains == 60) {
        r = ctrl_set_saved(cam, V4L2_CID_POWER_LINE_FREQUENCY,
                           cam->mains == 50 ? V4L2_CID_POWER_LINE_FREQUENCY_50HZ
                                            : V4L2_CID_POWER_LINE_FREQUENCY_60HZ);
        if (r == 1) {
            locked++;
            add_item(info, infolen, "power-line filter %d Hz", cam->mains);
        } else {
            add_refusal(failed, failedlen, "power-line filter", r);
        }
    } else if (ctrl_present(cam->fd, V4L2_CID_POWER_LINE_FREQUENCY, &q)) {
        add_item(info, infolen, "power-line filter left as it is (give --mains 50 or 60)");
    }
    if (info != NULL && infolen > 0 && info[0] == '\0')
        snprintf(info, infolen, "none locked");
    return locked;
}

int eigcal_v4l2cap_restore_controls(struct eigcal_v4l2cap *cam)
{
    int k, n = 0;
    if (cam == NULL || cam->fd < 0)
        return 0;
    /* Newest first: a value (exposure time) goes back while its automatic is still off. */
    for (k = cam->nsaved - 1; k >= 0; k--) {
        struct v4l2_control c;
        memset(&c, 0, sizeof c);
        c.id = cam->saved[k].id;
        c.value = cam->saved[k].value;
        n += eigcal_ioctl_retry(cam->fd, VIDIOC_S_CTRL, &c) == 0;
    }
    cam->nsaved = 0;
    return n;
}

static int queue_buffer(struct eigcal_v4l2cap *cam, int index)
{
    struct v4l2_buffer b;
    struct v4l2_plane planes[VIDEO_MAX_PLANES];
    buffer_request(cam, &b, planes, index, cam->buf[index].nplanes);
    return eigcal_ioctl_retry(cam->fd, VIDIOC_QBUF, &b);
}

int eigcal_v4l2cap_start(struct eigcal_v4l2cap *cam)
{
    int i, rc;
    uint32_t type;
    if (cam == NULL || cam->fd < 0)
        return -EBADF;
    if (cam->streaming)
        return 0;
    for (i = 0; i < cam->nbuffers; i++) {
        rc = queue_buffer(cam, i);
        if (rc != 0)
            return rc;
    }
    type = cam->buf_type;
    rc = eigcal_ioctl_retry(cam->fd, VIDIOC_STREAMON, &type);
    if (rc == 0)
        cam->streaming = 1;
    return rc;
}

int eigcal_v4l2cap_stop(struct eigcal_v4l2cap *cam)
{
    uint32_t type;
    int rc;
    if (cam == NULL || cam->fd < 0)
        return -EBADF;
    if (!cam->streaming)
        return 0;
    type = cam->buf_type;
    rc = eigcal_ioctl_retry(cam->fd, VIDIOC_STREAMOFF, &type);
    cam->streaming = 0;
    return rc;
}

int eigcal_v4l2cap_grab(struct eigcal_v4l2cap *cam, int timeout_ms, struct eigcal_img8 *out,
                        double *t, uint32_t *seq)
{
    struct v4l2_buffer b;
    struct v4l2_plane planes[VIDEO_MAX_PLANES];
    double deadline = now_monotonic() + 1e-3 * timeout_ms;
    const unsigned char *pl[EIGCAL_V4L2CAP_MAX_PLANES];
    size_t used[EIGCAL_V4L2CAP_MAX_PLANES];
    int rc, rq, i, np;

    if (cam == NULL || cam->fd < 0 || !cam->streaming)
        return -EBADF;
    for (;;) {
        memset(&b, 0, sizeof b);
        memset(planes, 0, sizeof planes);
        b.type = cam->buf_type;
        b.memory = V4L2_MEMORY_MMAP;
        if (cam->mplane) {
            b.m.planes = planes;
            b.length = VIDEO_MAX_PLANES;
        }
        rc = eigcal_ioctl_retry(cam->fd, VIDIOC_DQBUF, &b);
        if (rc == 0)
            break;
        if (rc == -EAGAIN) {
            /* Nothing ready: wait on poll, recomputing what is left of the timeout after an
             * interruption. */
            struct pollfd p;
            int left = (int)((deadline - now_monotonic()) * 1e3 + 0.5), r;
            if (left <= 0)
                return -ETIMEDOUT;
            p.fd = cam->fd;
            p.events = POLLIN;
            p.revents = 0;
            r = poll(&p, 1, left);
            if (r < 0 && errno == EINTR)
                continue;
            if (r < 0)
                return -errno;
            if (r == 0)
                return -ETIMEDOUT;
            if (p.revents & POLLNVAL)
                return -ENODEV;
            continue; /* readable, or POLLERR: DQBUF tells which error */
        }
        if (rc == -EIO) {
            cam->damaged++;
            return -EIO;
        }
        if (rc == -EPIPE || rc == -ENXIO)
            return -ENODEV; /* the stream was torn down under us */
        return rc;
    }
    if (b.index >= (uint32_t)cam->nbuffers)
        return -EIO;
    np = cam->buf[b.index].nplanes;
    for (i = 0; i < np; i++) {
        size_t off = cam->mplane ? planes[i].data_offset : 0;
        size_t len = cam->mplane ? planes[i].bytesused : b.bytesused;
        if (len == 0 && !(cam->fourcc == V4L2_PIX_FMT_MJPEG || cam->fourcc == V4L2_PIX_FMT_JPEG))
            len = cam->buf[b.index].length[i]; /* old drivers leave bytesused at 0 */
        if (off > len || len > cam->buf[b.index].length[i]) {
            off = 0;
            len = 0;
        }
        pl[i] = (const unsigned char *)cam->buf[b.index].start[i] + off;
        used[i] = len - off;
    }
    if (b.flags & V4L2_BUF_FLAG_ERROR)
        rc = -EIO;
    else
        rc = eigcal_v4l2cap_convert(cam->fourcc, cam->width, cam->height, np, pl,
                                    cam->bytesperline, used, out);
    if ((b.flags & V4L2_BUF_FLAG_TIMESTAMP_MASK) == V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC &&
        (b.timestamp.tv_sec != 0 || b.timestamp.tv_usec != 0)) {
        if (t != NULL)
            *t = (double)b.timestamp.tv_sec + 1e-6 * (double)b.timestamp.tv_usec;
    } else if (t != NULL) {
        *t = now_monotonic();
    }
    if (seq != NULL)
        *seq = b.sequence;
    rq = queue_buffer(cam, (int)b.index);
    if (rc != 0) {
        cam->damaged++;
        rc = rc == -EINVAL ? -EIO : rc;
    } else {
        cam->frames++;
    }
    if (rq == -ENODEV || rq == -EPIPE || rq == -ENXIO)
        return -ENODEV;
    return rc != 0 ? rc : rq;
}
