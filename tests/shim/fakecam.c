/*
 * tests/shim/fakecam.c: an LD_PRELOAD shim that fakes a V4L2 camera (/dev/video*) and an
 * fbdev framebuffer (/dev/fb*) at the system-call boundary, so eigcal-capture runs
 * unmodified in tests. The camera films the framebuffer through a virtual fisheye lens:
 *
 *   LD_PRELOAD=build/tests/libfakecam.so eigcal-capture --device /dev/video0 \
 *       --display fb:/dev/fb0 --positions 3 -o session < newlines
 *
 * open/openat (and the 64-bit and fortified variants), close, ioctl, mmap, munmap, poll,
 * select and read are intercepted for the fake paths only; everything else goes to libc
 * (dlsym(RTLD_NEXT)). A fake device's file descriptor is a real descriptor of /dev/null, so
 * numbers never collide. One camera and one framebuffer may be open at a time.
 *
 * Time is real (CLOCK_MONOTONIC): while streaming, the camera "exposes" a frame every
 * 1/FPS s. Frame k fills the oldest queued buffer (or is dropped when none is queued) and
 * shows the screen as it was LATENCY frame periods before its timestamp: the picture on
 * the screen changes when the program pans the framebuffer (FBIOPAN_DISPLAY or
 * FBIOPUT_VSCREENINFO, as eigcal's display does after drawing); a program that never pans
 * is watched instead, the screen changing when the mapped memory does.
 *
 * The virtual screen is a flat rectangle 1 unit wide (the framebuffer's aspect) whose
 * centre lies at distance DIST in direction (theta, phi) from the camera, facing it, rolled
 * by ROLL about its normal. Its pose is taken from a list, one entry per VIDIOC_STREAMON
 * (eigcal-capture streams once per position): pose index = (streamons - 1 + POSE_FIRST)
 * mod count.
 *
 * Environment (all optional):
 *   EIGCAL_FAKECAM_FORMAT=YUYV,MJPG   formats offered, in enumeration order: GREY Y16 YUYV
 *                                     UYVY NV12 NV12M MJPG BA81 (SBGGR8) RGGB (SRGGB8) BG10
 *                                     (SBGGR10) RG10 (SRGGB10)
 *   EIGCAL_FAKECAM_SIZE=640x480       the sensor size the lens is defined for; S_FMT accepts
 *                                     any even size 64x48..1920x1088, the lens scaled to it
 *   EIGCAL_FAKECAM_SIZE_OVERRIDE=WxH  S_FMT answers this size whatever was asked
 *   EIGCAL_FAKECAM_PAD=64             bytes of padding after each row (bytesperline)
 *   EIGCAL_FAKECAM_MPLANE=1           a multi-planar capture node
 *   EIGCAL_FAKECAM_FPS=30, EIGCAL_FAKECAM_LATENCY=3 (frames)
 *   EIGCAL_FAKECAM_LENS=PROJ:F0:U0:V0:F[:A1,A2,...] or a calibration JSON file ("model"
 *                                     object); default stereographic:150:322.5:237.5:125
 *   EIGCAL_FAKECAM_FOV=190            the lens's field stop, degrees (image circle)
 *   EIGCAL_FAKECAM_POSES=T,P,D,R;...  screen poses (degrees, distance, degrees); default
 *                                     9 poses at distance 0.4, theta 0, 45 (4x), 75 (4x)
 *   EIGCAL_FAKECAM_POSE_FIRST=0       pose offset (for --resume runs)
 *   EIGCAL_FAKECAM_NOISE=1.5          grey levels; EIGCAL_FAKECAM_SEED=1
 *   EIGCAL_FAKECAM_FB=800x480x32      framebuffer xres x yres x bits per pixel (16, 24, 32)
 *   EIGCAL_FAKECAM_LOG=1              log to stderr
 * Fault injection:
 *   EIGCAL_FAKECAM_VANISH_AFTER=N     after N dequeued frames the device is gone (ENODEV,
 *                                     POLLERR|POLLHUP, reopening gives ENOENT)
 *   EIGCAL_FAKECAM_EINTR=1            every third camera ioctl and poll fails with EINTR
 *   EIGCAL_FAKECAM_EIO=N              every Nth frame carries V4L2_BUF_FLAG_ERROR
 *   EIGCAL_FAKECAM_DQBUF_EIO=N        every Nth VIDIOC_DQBUF fails with EIO
 *   EIGCAL_FAKECAM_STALL_AFTER=N      no frames after the Nth (timeouts)
 * Controls (VIDIOC_QUERYCTRL, G_CTRL, S_CTRL) as a UVC webcam has them: auto exposure (menu,
 * aperture priority), exposure priority, exposure time, autogain, gain, auto white balance,
 * white balance temperature, power-line frequency (disabled). Automatic exposure and gain are
 * on until the program switches them off (V4L2_CID_EXPOSURE_AUTO, V4L2_CID_AUTOGAIN); while
 * on, the exposure chases a mean grey of 110, so a program that does not lock them sees the
 * picture pump (0.25..4 x). The summary printed at close (with EIGCAL_FAKECAM_LOG) says
 * whether they were locked.
 *   EIGCAL_FAKECAM_CTRL=readonly      every S_CTRL fails with EACCES (controls cannot be set)
 *   EIGCAL_FAKECAM_CTRL=none          there are no controls (QUERYCTRL: EINVAL)
 *   EIGCAL_FAKECAM_AE_DRIFT=0.3       while auto exposure is on, the picture also wanders by
 *                                     this fraction (sine, 4 s period): stopped by locking only
 *   EIGCAL_FAKECAM_CTRL_STATE=FILE    at close, write the automatic controls' values there
 *   EIGCAL_FAKECAM_EXPOSURE_SCALE=S   the picture S times as bright whatever the exposure
 *                                     and gain (S = 8: a white screen at the top of the range)
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <poll.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <sys/select.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <time.h>
#include <unistd.h>

#include <jpeglib.h>
#include <linux/fb.h>
#include <linux/videodev2.h>

#include "eigcal/model.h"
#include "host/util/vec3.h"

#define FAKE_PI 3.14159265358979323846
#define MAXBUF 8
#define MAXFMT 16
#define NVERSIONS 16
#define SS 2 /* supersamples per axis */

/* ---- libc ---------------------------------------------------------------------------- */

static int (*real_open)(const char *, int, ...);
static int (*real_openat)(int, const char *, int, ...);
static int (*real_close)(int);
static int (*real_ioctl)(int, unsigned long, ...);
static void *(*real_mmap)(void *, size_t, int, int, int, off_t);
static void *(*real_mmap64)(void *, size_t, int, int, int, off64_t);
static int (*real_munmap)(void *, size_t);
static int (*real_poll)(struct pollfd *, nfds_t, int);
static int (*real_select)(int, fd_set *, fd_set *, fd_set *, struct timeval *);
static ssize_t (*real_read)(int, void *, size_t);

/* POSIX's way to turn dlsym's answer into a function pointer without a cast ISO C
 * frowns on. */
static void resolve1(void *fp, const char *name)
{
    void *p = dlsym(RTLD_NEXT, name);
    memcpy(fp, &p, sizeof p);
}

static void init_fds(void);

static void resolve(void)
{
    if (real_open != NULL)
        return;
    init_fds();
    resolve1(&real_openat, "openat");
    resolve1(&real_close, "close");
    resolve1(&real_ioctl, "ioctl");
    resolve1(&real_mmap, "mmap");
    resolve1(&real_mmap64, "mmap64");
    resolve1(&real_munmap, "munmap");
    resolve1(&real_poll, "poll");
    resolve1(&real_select, "select");
    resolve1(&real_read, "read");
    resolve1(&real_open, "open");
}

/* ---- configuration --------------------------------------------------------------------- */

static int logging;

static void logmsg(const char *fmt, ...)
{
    va_list ap;
    if (!logging)
        return;
    fputs("fakecam: ", stderr);
    va_start(ap, fmt);
    vfprintf(stderr, fmt, ap);
    va_end(ap);
    fputc('\n', stderr);
}

/* The text of the environment variable, or NULL when it is unset or empty. */
static const char *env_text(const char *name)
{
    const char *s = getenv(name);
    return s != NULL && *s != '\0' ? s : NULL;
}

/* The variable as a decimal integer; def when it is unset, empty or not one. */
static long env_long(const char *name, long def)
{
    const char *s = env_text(name);
    char *end = NULL;
    long v = s != NULL ? strtol(s, &end, 10) : def;
    return s == NULL || *end == '\0' ? v : def;
}

/* The variable as a finite number; def when it is unset, empty or not one. */
static double env_double(const char *name, double def)
{
    const char *s = env_text(name);
    char *end = NULL;
    double v = s != NULL ? strtod(s, &end) : def;
    return s == NULL || (*end == '\0' && isfinite(v)) ? v : def;
}

static int env_size(const char *name, int *w, int *h)
{
    const char *s = getenv(name);
    int a, b;
    if (s == NULL || sscanf(s, "%dx%d", &a, &b) != 2 || a <= 0 || b <= 0)
        return 0;
    *w = a;
    *h = b;
    return 1;
}

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static void sleep_s(double dt)
{
    if (dt > 0.0) {
        resolve();
        real_poll(NULL, 0, (int)ceil(dt * 1e3));
    }
}

static uint32_t fourcc_parse(const char *s, size_t n)
{
    char b[5] = {' ', ' ', ' ', ' ', 0};
    if (n == 0 || n > 4)
        return 0;
    memcpy(b, s, n);
    if (strcmp(b, "MJPE") == 0)
        return V4L2_PIX_FMT_MJPEG;
    return v4l2_fourcc((uint32_t)b[0], (uint32_t)b[1], (uint32_t)b[2], (uint32_t)b[3]);
}

/* ---- the framebuffer ------------------------------------------------------------------- */

struct version {
    double t;     /* when it appeared on screen */
    float *grey;  /* xres * yres, linear light */
    unsigned long id; /* which picture (a new one each time one is stored) */
};
static unsigned long fb_ids; /* the last id given */

static struct {
    int fd;
    unsigned char *mem;
    size_t len;
    struct fb_var_screeninfo var;
    struct fb_fix_screeninfo fix;
    int pans;            /* pans seen: then only pans change the screen */
    unsigned char *last; /* copy of the memory for programs that never pan */
    struct version v[NVERSIONS];
    int nv;              /* versions stored (ring, newest at (head - 1)) */
    int head;
    off_t pos;
} fb;

static void fb_channel(struct fb_bitfield *c, uint32_t offset, uint32_t length)
{
    c->offset = offset;
    c->length = length;
}

static void fb_config(void)
{
    int x = 800, y = 480, bpp = 32;
    const char *s = getenv("EIGCAL_FAKECAM_FB");
    if (s != NULL) {
        if (sscanf(s, "%dx%dx%d", &x, &y, &bpp) != 3 || x < 16 || y < 16 ||
            (bpp != 16 && bpp != 24 && bpp != 32)) {
            x = 800;
            y = 480;
            bpp = 32;
        }
    }
    memset(&fb.var, 0, sizeof fb.var);
    memset(&fb.fix, 0, sizeof fb.fix);
    fb.var.xres = (uint32_t)x;
    fb.var.yres = (uint32_t)y;
    /* A virtual screen wider than the visible one and two pages tall, showing the second
     * page: a program that ignores line_length or yoffset draws in the wrong place. */
    fb.var.xres_virtual = (uint32_t)x + 24;
    fb.var.yres_virtual = 2u * (uint32_t)y;
    fb.var.xoffset = 0;
    fb.var.yoffset = (uint32_t)y;
    fb.var.bits_per_pixel = (uint32_t)bpp;
    if (bpp == 16) { /* RGB565 */
        fb_channel(&fb.var.red, 11, 5);
        fb_channel(&fb.var.green, 5, 6);
        fb_channel(&fb.var.blue, 0, 5);
    } else {
        fb_channel(&fb.var.red, 16, 8);
        fb_channel(&fb.var.green, 8, 8);
        fb_channel(&fb.var.blue, 0, 8);
    }
    fb.var.width = 300;
    fb.var.height = (uint32_t)(300 * y / x);
    snprintf(fb.fix.id, sizeof fb.fix.id, "eigcal-fakefb");
    fb.fix.type = FB_TYPE_PACKED_PIXELS;
    fb.fix.visual = FB_VISUAL_TRUECOLOR;
    fb.fix.line_length = fb.var.xres_virtual * (uint32_t)(bpp / 8) + 32;
    fb.fix.smem_len = fb.fix.line_length * fb.var.yres_virtual;
    fb.fix.ypanstep = 1;
}

static unsigned field_get(uint32_t p, const struct fb_bitfield *b)
{
    uint32_t m = (1u << b->length) - 1u;
    return (unsigned)(((p >> b->offset) & m) * 255u / m);
}

/* A new picture appears on the screen: the visible area as grey. t < 0: when this returns
 * (the time of a pan: the conversion here takes milliseconds, more on a loaded machine, and
 * must not fall between the picture's time and the return of the program's ioctl, or the
 * program's own clock reading after the pan would come that much late and its measured
 * latency that much short). */
static void fb_snapshot_of(const unsigned char *base, double t)
{
    int x, y, Bpp = (int)fb.var.bits_per_pixel / 8;
    int w = (int)fb.var.xres, h = (int)fb.var.yres;
    struct version *v = &fb.v[fb.head];
    static float lin[3 * 255 + 1];
    if (lin[3 * 255] == 0.0f) {
        /* The screen shows its grey display-encoded (gamma 2.2) over its black level:
         * light, linear, by the sum of the three channels. */
        int i;
        for (i = 0; i <= 3 * 255; i++)
            lin[i] = 0.03f + 0.89f * (float)pow(i / (3.0 * 255.0), 2.2);
    }
    if (v->grey == NULL) {
        v->grey = malloc(sizeof(float) * (size_t)w * (size_t)h);
        if (v->grey == NULL)
            return;
    }
    for (y = 0; y < h; y++) {
        const unsigned char *row =
            base + (size_t)(y + (int)fb.var.yoffset) * fb.fix.line_length +
            (size_t)fb.var.xoffset * (size_t)Bpp;
        for (x = 0; x < w; x++) {
            const unsigned char *q = row + (size_t)x * (size_t)Bpp;
            uint32_t p = q[0] | (uint32_t)q[1] << 8;
            if (Bpp >= 3)
                p |= (uint32_t)q[2] << 16;
            if (Bpp == 4)
                p |= (uint32_t)q[3] << 24;
            v->grey[(size_t)y * (size_t)w + (size_t)x] =
                lin[field_get(p, &fb.var.red) + field_get(p, &fb.var.green) +
                    field_get(p, &fb.var.blue)];
        }
    }
    v->t = t < 0.0 ? now_s() : t;
    v->id = ++fb_ids;
    fb.head = (fb.head + 1) % NVERSIONS;
    if (fb.nv < NVERSIONS)
        fb.nv++;
}

static void fb_snapshot(double t)
{
    fb_snapshot_of(fb.mem, t);
}

/* For programs that never pan: the screen changes when the memory does. */
static void fb_watch(double t)
{
    if (fb.fd < 0 || fb.pans > 0 || fb.mem == NULL)
        return;
    if (fb.last == NULL) {
        fb.last = malloc(fb.len);
        if (fb.last == NULL)
            return;
    } else if (memcmp(fb.last, fb.mem, fb.len) == 0) {
        return;
    }
    memcpy(fb.last, fb.mem, fb.len);
    fb_snapshot(t);
}

/* The picture on screen at time t, NULL when nothing was ever shown. */
static const struct version *fb_at(double t)
{
    int i, best = -1;
    double bt = -1e300;
    for (i = 0; i < fb.nv; i++) {
        int k = (fb.head - 1 - i + NVERSIONS) % NVERSIONS;
        if (fb.v[k].t <= t && fb.v[k].t > bt) {
            bt = fb.v[k].t;
            best = k;
        }
    }
    if (best < 0 && fb.nv > 0) /* before the oldest kept picture: show the oldest */
        best = (fb.head - fb.nv + NVERSIONS) % NVERSIONS;
    return best >= 0 ? &fb.v[best] : NULL;
}

static int fb_open(void)
{
    int fd;
    fb_config();
    fd = real_open("/dev/null", O_RDWR | O_CLOEXEC);
    if (fd < 0)
        return -1;
    fb.len = fb.fix.smem_len;
    fb.mem = real_mmap(NULL, fb.len, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
    if (fb.mem == MAP_FAILED) {
        fb.mem = NULL;
        real_close(fd);
        errno = ENOMEM;
        return -1;
    }
    fb.fd = fd;
    fb.pans = 0;
    fb.pos = 0;
    fb_snapshot(now_s()); /* a black screen */
    logmsg("framebuffer %ux%u %u bpp, line %u bytes, virtual %ux%u at +%u+%u", fb.var.xres,
           fb.var.yres, fb.var.bits_per_pixel, fb.fix.line_length, fb.var.xres_virtual,
           fb.var.yres_virtual, fb.var.xoffset, fb.var.yoffset);
    return fd;
}

static void fb_close(void)
{
    int i;
    real_close(fb.fd);
    real_munmap(fb.mem, fb.len);
    fb.mem = NULL;
    fb.fd = -1;
    free(fb.last);
    fb.last = NULL;
    for (i = 0; i < NVERSIONS; i++) {
        free(fb.v[i].grey);
        fb.v[i].grey = NULL;
    }
    fb.nv = 0;
    fb.head = 0;
}

static int fb_ioctl(unsigned long req, void *arg)
{
    switch (req) {
    case FBIOGET_VSCREENINFO:
        memcpy(arg, &fb.var, sizeof fb.var);
        return 0;
    case FBIOGET_FSCREENINFO:
        memcpy(arg, &fb.fix, sizeof fb.fix);
        return 0;
    case FBIOPAN_DISPLAY:
    case FBIOPUT_VSCREENINFO: {
        const struct fb_var_screeninfo *v = arg;
        if (v->xoffset + fb.var.xres > fb.var.xres_virtual ||
            v->yoffset + fb.var.yres > fb.var.yres_virtual) {
            errno = EINVAL;
            return -1;
        }
        if (req == FBIOPUT_VSCREENINFO &&
            (v->xres != fb.var.xres || v->yres != fb.var.yres ||
             v->bits_per_pixel != fb.var.bits_per_pixel)) {
            errno = EINVAL; /* this fake has one mode */
            return -1;
        }
        fb.var.xoffset = v->xoffset;
        fb.var.yoffset = v->yoffset;
        fb.pans++;
        fb_snapshot(-1.0);
        return 0;
    }
    case FBIO_WAITFORVSYNC:
        return 0;
    default:
        errno = ENOTTY;
        return -1;
    }
}

/* The screen of another shim (tests/shim/fakedrm.c, preloaded beside this one and finding
 * these by dlsym): a width x height XRGB8888 display replacing the framebuffer. screen_show
 * puts a picture of rows pitch bytes apart on it from time t on (a completed page flip). */
void eigcal_fakecam_screen(int width, int height);
void eigcal_fakecam_screen_show(double t, const unsigned char *mem, size_t pitch);
static void cam_advance(double now);

void eigcal_fakecam_screen(int width, int height)
{
    int i;
    for (i = 0; i < NVERSIONS; i++) {
        free(fb.v[i].grey);
        fb.v[i].grey = NULL;
    }
    fb.nv = fb.head = 0;
    memset(&fb.var, 0, sizeof fb.var);
    memset(&fb.fix, 0, sizeof fb.fix);
    fb.var.xres = fb.var.xres_virtual = (uint32_t)width;
    fb.var.yres = fb.var.yres_virtual = (uint32_t)height;
    fb.var.bits_per_pixel = 32;
    fb_channel(&fb.var.red, 16, 8);
    fb_channel(&fb.var.green, 8, 8);
    fb_channel(&fb.var.blue, 0, 8);
    logmsg("screen of another shim: %dx%d XRGB8888", width, height);
}

void eigcal_fakecam_screen_show(double t, const unsigned char *mem, size_t pitch)
{
    cam_advance(t < now_s() ? t : now_s()); /* frames before the change see the old one */
    fb.fix.line_length = (uint32_t)pitch;
    fb_snapshot_of(mem, t);
}

/* ---- the lens and the screen ---------------------------------------------------------- */

struct pose {
    double theta, phi, dist, roll; /* degrees, units, degrees */
};

static const char default_poses[] =
    "0,0,0.4,0;45,0,0.4,10;45,90,0.4,-10;45,180,0.4,20;45,270,0.4,-20;"
    "75,45,0.4,0;75,135,0.4,15;75,225,0.4,-15;75,315,0.4,30";

static int parse_poses(const char *s, struct pose *p, int max)
{
    int n = 0;
    while (s != NULL && *s != '\0' && n < max) {
        struct pose q = {0, 0, 0.7, 0};
        int k = sscanf(s, "%lf,%lf,%lf,%lf", &q.theta, &q.phi, &q.dist, &q.roll);
        if (k >= 2 && q.dist > 0.0)
            p[n++] = q;
        s = strchr(s, ';');
        if (s != NULL)
            s++;
    }
    return n;
}

/* Find "key": NUMBER in a JSON text (after the "model" key when there is one). Enough for
 * the calibration files eigcal writes; not a JSON parser. */
static int json_number(const char *text, const char *key, double *out)
{
    char pat[64];
    const char *p;
    snprintf(pat, sizeof pat, "\"%s\"", key);
    p = strstr(text, pat);
    if (p == NULL)
        return 0;
    p = strchr(p + strlen(pat), ':');
    if (p == NULL)
        return 0;
    *out = strtod(p + 1, NULL);
    return isfinite(*out);
}

static int lens_from_json(const char *path, struct eigcal_model *m)
{
    char buf[65536], *text, name[32];
    const char *p, *q;
    int fd, proj = EIGCAL_PROJ_STEREOGRAPHIC, k;
    ssize_t n;
    double f0, u0, v0, f;

    fd = real_open(path, O_RDONLY);
    if (fd < 0)
        return -1;
    n = real_read(fd, buf, sizeof buf - 1);
    real_close(fd);
    if (n <= 0)
        return -1;
    buf[n] = '\0';
    text = strstr(buf, "\"model\"");
    if (text == NULL)
        text = buf;
    p = strstr(text, "\"projection\"");
    if (p != NULL && (p = strchr(p + 12, '"')) != NULL && (q = strchr(p + 1, '"')) != NULL &&
        (size_t)(q - p - 1) < sizeof name) {
        memcpy(name, p + 1, (size_t)(q - p - 1));
        name[q - p - 1] = '\0';
        proj = eigcal_projection_from_name(name);
    }
    if (proj < 0 || !json_number(text, "f0", &f0) || !json_number(text, "u0", &u0) ||
        !json_number(text, "v0", &v0) || !json_number(text, "f", &f) ||
        eigcal_model_init(m, proj, f0, u0, v0, f) != EIGCAL_OK)
        return -1;
    p = strstr(text, "\"a\"");
    if (p != NULL && (p = strchr(p, '[')) != NULL) {
        for (k = 0, p++; k < EIGCAL_MAX_DEGREE; k++) {
            char *end;
            double a = strtod(p, &end);
            if (end == p)
                break;
            m->a[k] = a;
            m->degree = k + 1;
            p = end;
            while (*p == ' ' || *p == ',' || *p == '\n')
                p++;
        }
    }
    return eigcal_model_check(m) == EIGCAL_OK ? 0 : -1;
}

static int lens_config(struct eigcal_model *m)
{
    const char *s = getenv("EIGCAL_FAKECAM_LENS");
    char name[32];
    double f0, u0, v0, f;
    int proj, k;
    const char *p;

    if (s != NULL && *s != '\0' && strchr(s, ':') == NULL)
        return lens_from_json(s, m);
    if (s == NULL || *s == '\0')
        s = "stereographic:150:322.5:237.5:125";
    p = strchr(s, ':');
    if (p == NULL || (size_t)(p - s) >= sizeof name)
        return -1;
    memcpy(name, s, (size_t)(p - s));
    name[p - s] = '\0';
    proj = eigcal_projection_from_name(name);
    if (proj < 0 || sscanf(p + 1, "%lf:%lf:%lf:%lf", &f0, &u0, &v0, &f) != 4 ||
        eigcal_model_init(m, proj, f0, u0, v0, f) != EIGCAL_OK)
        return -1;
    for (k = 0; k < 4; k++)
        p = p != NULL ? strchr(p + 1, ':') : NULL;
    if (p != NULL) {
        for (k = 0, p++; k < EIGCAL_MAX_DEGREE && *p != '\0'; k++) {
            char *end;
            m->a[k] = strtod(p, &end);
            if (end == p)
                break;
            m->degree = k + 1;
            p = *end == ',' ? end + 1 : end;
        }
    }
    return eigcal_model_check(m) == EIGCAL_OK ? 0 : -1;
}

/* ---- the camera ------------------------------------------------------------------------ */

struct fakebuf {
    unsigned char *mem[2];
    size_t len[2];
    uint32_t used[2];
    int state; /* 0 idle (with the program), 1 queued, 2 done */
    struct timeval ts;
    uint32_t seq, flags;
};

static struct {
    int fd, nonblock, mplane;
    uint32_t formats[MAXFMT];
    int nformats;
    uint32_t fourcc;
    int w, h, nplanes;
    uint32_t bpl[2], sizeimage[2];
    int sensor_w, sensor_h, override_w, override_h, pad;
    struct fakebuf buf[MAXBUF];
    int nbuf, streaming, streamons;
    int queue[MAXBUF], nq;  /* queued buffers, oldest first */
    int done[MAXBUF], nd;   /* filled buffers, oldest first */
    double t0, period, latency_s;
    long next_tick;
    long delivered, dqbufs, calls;
    int vanished, vanish_after, eintr, eio, dqbuf_eio, stall_after;
    /* controls */
    int ae_auto, ae_prio, ag_auto, awb_auto, locked_seen;
    int gain_ctl, wb_temp, power_line; /* V4L2_CID_GAIN, _WHITE_BALANCE_TEMPERATURE, ... */
    int ctrl_mode;       /* 0 controls work, 1 they refuse to be set, 2 there are none */
    double ae_drift;     /* amplitude of the automatic exposure's slow drift */
    double exposure_scale; /* a sensor this many times as sensitive (an overexposed white) */
    double gain;         /* the exposure (V4L2_CID_EXPOSURE_ABSOLUTE = 166 * gain) */
    /* rendering */
    struct eigcal_model lens;
    double fov;
    struct pose poses[64];
    int nposes, pose_first, map_pose;
    int map_w, map_h;
    float *map;  /* 2 per supersample: screen x, y (NaN: not the screen), or -inf: no light */
    float *vig;  /* per pixel vignetting */
    float *rays; /* 3 per supersample (the lens's, kept across poses); x NaN: no ray */
    float *img;  /* the rendered linear picture */
    /* img and its metered mean are those of screen picture img_id (0: none) through the
     * map of generation img_map (map_gen counts the maps built): a frame of the same
     * picture through the same map is not rendered again */
    unsigned long img_id, img_map, map_gen;
    double img_mean;
    unsigned char *grey;
    double noise;
    uint64_t rng;
    unsigned char gamma_lut[4096];
} cam;

static void cam_defaults(void)
{
    const char *s;
    int i;
    memset(&cam, 0, sizeof cam);
    cam.fd = -1;
    s = getenv("EIGCAL_FAKECAM_FORMAT");
    if (s == NULL || *s == '\0')
        s = "YUYV,MJPG";
    while (*s != '\0' && cam.nformats < MAXFMT) {
        size_t n = strcspn(s, ",");
        uint32_t f = fourcc_parse(s, n);
        if (f != 0)
            cam.formats[cam.nformats++] = f;
        s += n;
        if (*s == ',')
            s++;
    }
    if (cam.nformats == 0)
        cam.formats[cam.nformats++] = V4L2_PIX_FMT_YUYV;
    cam.sensor_w = 640;
    cam.sensor_h = 480;
    env_size("EIGCAL_FAKECAM_SIZE", &cam.sensor_w, &cam.sensor_h);
    env_size("EIGCAL_FAKECAM_SIZE_OVERRIDE", &cam.override_w, &cam.override_h);
    cam.pad = (int)env_long("EIGCAL_FAKECAM_PAD", 64);
    if (cam.pad < 0)
        cam.pad = 0;
    cam.mplane = env_long("EIGCAL_FAKECAM_MPLANE", 0) != 0;
    cam.period = 1.0 / env_double("EIGCAL_FAKECAM_FPS", 30.0);
    if (!(cam.period > 0.001 && cam.period < 1.0))
        cam.period = 1.0 / 30.0;
    cam.latency_s = cam.period * (double)env_long("EIGCAL_FAKECAM_LATENCY", 3);
    cam.vanish_after = (int)env_long("EIGCAL_FAKECAM_VANISH_AFTER", 0);
    cam.eintr = env_long("EIGCAL_FAKECAM_EINTR", 0) != 0;
    cam.eio = (int)env_long("EIGCAL_FAKECAM_EIO", 0);
    cam.dqbuf_eio = (int)env_long("EIGCAL_FAKECAM_DQBUF_EIO", 0);
    cam.stall_after = (int)env_long("EIGCAL_FAKECAM_STALL_AFTER", 0);
    cam.fov = env_double("EIGCAL_FAKECAM_FOV", 190.0);
    cam.noise = env_double("EIGCAL_FAKECAM_NOISE", 1.5);
    cam.rng = (uint64_t)env_long("EIGCAL_FAKECAM_SEED", 1) * 0x9E3779B97F4A7C15ull + 1u;
    s = getenv("EIGCAL_FAKECAM_POSES");
    cam.nposes = parse_poses(s != NULL && *s != '\0' ? s : default_poses, cam.poses, 64);
    if (cam.nposes == 0)
        cam.nposes = parse_poses(default_poses, cam.poses, 64);
    cam.pose_first = (int)env_long("EIGCAL_FAKECAM_POSE_FIRST", 0);
    cam.map_pose = -1;
    cam.ae_auto = V4L2_EXPOSURE_APERTURE_PRIORITY;
    cam.ae_prio = 1;
    cam.ag_auto = 1;
    cam.awb_auto = 1;
    cam.gain = 1.0;
    cam.gain_ctl = 32;
    cam.wb_temp = 4600;
    cam.power_line = V4L2_CID_POWER_LINE_FREQUENCY_DISABLED;
    s = getenv("EIGCAL_FAKECAM_CTRL");
    cam.ctrl_mode = s == NULL ? 0 : strcmp(s, "readonly") == 0 ? 1 : strcmp(s, "none") == 0 ? 2 : 0;
    cam.ae_drift = env_double("EIGCAL_FAKECAM_AE_DRIFT", 0.0);
    cam.exposure_scale = env_double("EIGCAL_FAKECAM_EXPOSURE_SCALE", 1.0);
    /* The camera encodes linear light with gamma 2.2, as webcams do. */
    for (i = 0; i < 4096; i++)
        cam.gamma_lut[i] = (unsigned char)lrint(255.0 * pow(i / 4095.0, 1.0 / 2.2));
}

static double uniform01(void)
{
    /* xorshift64*: deterministic for a seed. */
    cam.rng ^= cam.rng >> 12;
    cam.rng ^= cam.rng << 25;
    cam.rng ^= cam.rng >> 27;
    return (double)((cam.rng * 2685821657736338717ull) >> 11) / 9007199254740992.0;
}

/* Nearly Gaussian, unit variance: the sum of four uniforms (cheap enough per pixel). */
static double gauss(void)
{
    return (uniform01() + uniform01() + uniform01() + uniform01() - 2.0) * 1.7320508075688772;
}

static int bytes_per_sample(uint32_t f)
{
    switch (f) {
    case V4L2_PIX_FMT_Y16:
    case V4L2_PIX_FMT_YUYV:
    case V4L2_PIX_FMT_UYVY:
    case V4L2_PIX_FMT_SBGGR10:
    case V4L2_PIX_FMT_SRGGB10:
        return 2;
    default:
        return 1;
    }
}

static int is_offered(uint32_t f)
{
    int i;
    for (i = 0; i < cam.nformats; i++)
        if (cam.formats[i] == f)
            return 1;
    return 0;
}

/* Fill in the driver's answer for a request: the format if offered (else the first one),
 * the size (even, clamped; or the override), padded rows. */
static void cam_negotiate(uint32_t want, int w, int h, uint32_t *f, int *ow, int *oh, int *np,
                          uint32_t bpl[2], uint32_t size[2])
{
    *f = is_offered(want) ? want : cam.formats[0];
    if (cam.override_w > 0) {
        w = cam.override_w;
        h = cam.override_h;
    }
    if (w <= 0 || h <= 0) {
        w = cam.sensor_w;
        h = cam.sensor_h;
    }
    w = w < 64 ? 64 : w > 1920 ? 1920 : w;
    h = h < 48 ? 48 : h > 1088 ? 1088 : h;
    w &= ~1;
    h &= ~1;
    *ow = w;
    *oh = h;
    *np = (cam.mplane && *f == V4L2_PIX_FMT_NV12M) ? 2 : 1;
    if (*f == V4L2_PIX_FMT_MJPEG) {
        bpl[0] = 0;
        size[0] = (uint32_t)(w * h * 2);
    } else {
        bpl[0] = (uint32_t)(w * bytes_per_sample(*f) + cam.pad);
        size[0] = bpl[0] * (uint32_t)h;
        if (*f == V4L2_PIX_FMT_NV12)
            size[0] += bpl[0] * (uint32_t)h / 2;
    }
    bpl[1] = bpl[0];
    size[1] = *np == 2 ? bpl[0] * (uint32_t)h / 2 : 0;
}

/* Make (fc, w x h, np planes, bytes per line, plane sizes) the camera's format. */
static void cam_set_format(uint32_t fc, int w, int h, int np, const uint32_t bpl[2],
                           const uint32_t size[2])
{
    cam.fourcc = fc;
    cam.w = w;
    cam.h = h;
    cam.nplanes = np;
    memcpy(cam.bpl, bpl, sizeof cam.bpl);
    memcpy(cam.sizeimage, size, sizeof cam.sizeimage);
}

static void fill_format(struct v4l2_format *fmt)
{
    if (cam.mplane) {
        int i;
        memset(&fmt->fmt.pix_mp, 0, sizeof fmt->fmt.pix_mp);
        fmt->fmt.pix_mp.width = (uint32_t)cam.w;
        fmt->fmt.pix_mp.height = (uint32_t)cam.h;
        fmt->fmt.pix_mp.pixelformat = cam.fourcc;
        fmt->fmt.pix_mp.field = V4L2_FIELD_NONE;
        fmt->fmt.pix_mp.colorspace = V4L2_COLORSPACE_SRGB;
        fmt->fmt.pix_mp.num_planes = (uint8_t)cam.nplanes;
        for (i = 0; i < cam.nplanes; i++) {
            fmt->fmt.pix_mp.plane_fmt[i].bytesperline = cam.bpl[i];
            fmt->fmt.pix_mp.plane_fmt[i].sizeimage = cam.sizeimage[i];
        }
    } else {
        memset(&fmt->fmt.pix, 0, sizeof fmt->fmt.pix);
        fmt->fmt.pix.width = (uint32_t)cam.w;
        fmt->fmt.pix.height = (uint32_t)cam.h;
        fmt->fmt.pix.pixelformat = cam.fourcc;
        fmt->fmt.pix.field = V4L2_FIELD_NONE;
        fmt->fmt.pix.bytesperline = cam.bpl[0];
        fmt->fmt.pix.sizeimage = cam.sizeimage[0];
        fmt->fmt.pix.colorspace = V4L2_COLORSPACE_SRGB;
    }
}

/* The per-supersample screen coordinates for the current pose and size. */
static int cam_build_map(void)
{
    int pose = ((cam.streamons - 1 + cam.pose_first) % cam.nposes + cam.nposes) % cam.nposes;
    struct eigcal_model m = cam.lens;
    const struct pose *p = &cam.poses[pose];
    double sx = (double)cam.w / cam.sensor_w, sy = (double)cam.h / cam.sensor_h;
    double c[3], ex2[3], ey2[3], fw, fh, rmax, tmax;
    double th = p->theta * FAKE_PI / 180.0, ph = p->phi * FAKE_PI / 180.0;
    double stop = 0.5 * cam.fov * FAKE_PI / 180.0;
    int x, y, i, j, k;
    size_t np = (size_t)cam.w * (size_t)cam.h;

    int new_size = cam.map_w != cam.w || cam.map_h != cam.h || cam.map == NULL;

    if (cam.map_pose == pose && !new_size)
        return 0;
    if (new_size) {
        free(cam.map);
        free(cam.vig);
        free(cam.img);
        free(cam.grey);
        free(cam.rays);
        cam.map = malloc(sizeof(float) * 2 * SS * SS * np);
        cam.vig = malloc(sizeof(float) * np);
        cam.img = malloc(sizeof(float) * np);
        cam.grey = malloc(np);
        cam.rays = malloc(sizeof(float) * 3 * SS * SS * np);
        cam.map_w = 0;
        if (cam.map == NULL || cam.vig == NULL || cam.img == NULL || cam.grey == NULL ||
            cam.rays == NULL)
            return -1;
    }
    /* The lens is defined for the sensor size; another size scales it (pixel centres). */
    m.u0 = (m.u0 + 0.5) * sx - 0.5;
    m.v0 = (m.v0 + 0.5) * sy - 0.5;
    m.f *= sx;
    m.f0 *= sx;
    if (eigcal_model_limits(&m, &tmax, &rmax) != EIGCAL_OK)
        tmax = stop;
    if (stop > tmax)
        stop = tmax;
    c[0] = sin(th) * cos(ph);
    c[1] = sin(th) * sin(ph);
    c[2] = cos(th);
    if (eigcal_screen_frame(c, p->roll * FAKE_PI / 180.0, ex2, ey2) != 0)
        return -1;
    fw = (double)fb.var.xres > 0 ? (double)fb.var.xres : 800.0;
    fh = (double)fb.var.yres > 0 ? (double)fb.var.yres : 480.0;
    for (y = 0; y < cam.h; y++)
        for (x = 0; x < cam.w; x++) {
            size_t pix = (size_t)y * (size_t)cam.w + (size_t)x;
            float *o = cam.map + 2 * SS * SS * pix;
            double rr = hypot(x - m.u0, y - m.v0);
            float *ray = cam.rays + 3 * SS * SS * pix;
            cam.vig[pix] = (float)(1.0 - 0.25 * (rr / rmax) * (rr / rmax));
            for (j = 0; j < SS; j++)
                for (i = 0; i < SS; i++, o += 2, ray += 3) {
                    double d[3], t, q[3], u, v, dc;
                    if (new_size) {
                        double px = x - 0.5 + (i + 0.5) / SS, py = y - 0.5 + (j + 0.5) / SS;
                        if (eigcal_model_ray(&m, px, py, d, NULL) != EIGCAL_OK ||
                            acos(d[2] > 1.0 ? 1.0 : d[2]) > stop)
                            d[0] = NAN;
                        for (k = 0; k < 3; k++)
                            ray[k] = (float)d[k];
                    }
                    o[0] = o[1] = -INFINITY; /* outside the image circle: no light */
                    if (isnan(ray[0]))
                        continue;
                    for (k = 0; k < 3; k++)
                        d[k] = (double)ray[k];
                    o[0] = o[1] = NAN; /* the dark room */
                    dc = d[0] * c[0] + d[1] * c[1] + d[2] * c[2];
                    if (dc < 1e-3)
                        continue;
                    t = p->dist / dc;
                    for (k = 0; k < 3; k++)
                        q[k] = t * d[k] - p->dist * c[k];
                    u = q[0] * ex2[0] + q[1] * ex2[1] + q[2] * ex2[2];
                    v = q[0] * ey2[0] + q[1] * ey2[1] + q[2] * ey2[2];
                    /* Screen 1 unit wide, square pixels: framebuffer pixel coordinates. */
                    u = (u + 0.5) * fw - 0.5;
                    v = v * fw + 0.5 * fh - 0.5;
                    if (u < -0.5 || u > fw - 0.5 || v < -0.5 || v > fh - 0.5)
                        continue;
                    o[0] = (float)u;
                    o[1] = (float)v;
                }
        }
    cam.map_pose = pose;
    cam.map_gen++;
    cam.map_w = cam.w;
    cam.map_h = cam.h;
    logmsg("pose %d: theta %.0f phi %.0f dist %.2f roll %.0f", pose, p->theta, p->phi, p->dist,
           p->roll);
    return 0;
}

/* Render the picture of the screen as shown at time t into cam.grey (8-bit, gamma). */
static void cam_render(double t)
{
    const struct version *sv = fb_at(t);
    const float *scr = sv != NULL ? sv->grey : NULL;
    unsigned long id = scr != NULL ? sv->id : 0;
    int fw = (int)fb.var.xres, fh = (int)fb.var.yres;
    size_t pix, np = (size_t)cam.w * (size_t)cam.h, nmeter = 0;
    /* (the picture of the last frame: img and its mean as they are) */
    size_t nrender = cam.img_id == id && cam.img_map == cam.map_gen ? 0 : np;
    double sum = 0.0, mean, scale, rmeter = 0.3 * (cam.w < cam.h ? cam.w : cam.h);

    for (pix = 0; pix < nrender; pix++) {
        const float *o = cam.map + 2 * SS * SS * pix;
        float acc = 0.0f;
        int s;
        for (s = 0; s < SS * SS; s++, o += 2) {
            float u = o[0], v = o[1], e;
            if (isinf(u))
                continue;
            if (isnan(u) || scr == NULL) {
                acc += 0.01f; /* the dim room around the screen */
                continue;
            }
            {
                int x0 = (int)floorf(u), y0 = (int)floorf(v);
                float fx = u - (float)x0, fy = v - (float)y0;
                int x1 = x0 + 1, y1 = y0 + 1;
                x0 = x0 < 0 ? 0 : x0;
                y0 = y0 < 0 ? 0 : y0;
                x1 = x1 >= fw ? fw - 1 : x1;
                y1 = y1 >= fh ? fh - 1 : y1;
                e = (1.0f - fy) * ((1.0f - fx) * scr[(size_t)y0 * (size_t)fw + (size_t)x0] +
                                   fx * scr[(size_t)y0 * (size_t)fw + (size_t)x1]) +
                    fy * ((1.0f - fx) * scr[(size_t)y1 * (size_t)fw + (size_t)x0] +
                          fx * scr[(size_t)y1 * (size_t)fw + (size_t)x1]);
            }
            acc += e;
        }
        cam.img[pix] = acc / (float)(SS * SS) * cam.vig[pix];
        {
            double dx = (double)(pix % (size_t)cam.w) - 0.5 * cam.w;
            double dy = (double)(pix / (size_t)cam.w) - 0.5 * cam.h;
            if (dx * dx + dy * dy < rmeter * rmeter) {
                sum += (double)cam.img[pix];
                nmeter++;
            }
        }
    }
    if (nrender > 0) {
        cam.img_mean = nmeter > 0 ? sum / (double)nmeter : 0.0;
        cam.img_id = id;
        cam.img_map = cam.map_gen;
    }
    mean = cam.img_mean;
    if (cam.ae_auto != V4L2_EXPOSURE_MANUAL || cam.ag_auto) {
        /* Automatic exposure, centre-weighted as webcams meter: chase a linear level of 0.18
         * (middle grey) over the central disc, so a white, a black and a striped screen in
         * view each get their own exposure (the pumping locking stops). */
        double target = 0.18 / (mean > 1e-4 ? mean : 1e-4);
        cam.gain *= pow(target / cam.gain, 0.3);
        cam.gain = cam.gain < 0.25 ? 0.25 : cam.gain > 4.0 ? 4.0 : cam.gain;
    }
    /* The picture's scale: exposure, gain (32 = 1x) and, while the automatic exposure is on,
     * its slow wander (a 4 s period) on top of the chase. */
    scale = cam.gain * cam.gain_ctl / 32.0 * cam.exposure_scale;
    if (cam.ae_auto != V4L2_EXPOSURE_MANUAL && cam.ae_drift > 0.0)
        scale *= 1.0 + cam.ae_drift * sin(2.0 * FAKE_PI * t / 4.0);
    for (pix = 0; pix < np; pix++) {
        double l = (double)cam.img[pix] * scale;
        int q;
        l = l < 0.0 ? 0.0 : l > 1.0 ? 1.0 : l;
        q = (int)cam.gamma_lut[(int)(l * 4095.0 + 0.5)];
        if (cam.noise > 0.0)
            q += (int)lrint(cam.noise * gauss());
        cam.grey[pix] = (unsigned char)(q < 0 ? 0 : q > 255 ? 255 : q);
    }
}

/* libjpeg for MJPEG, looked up at run time in the process (eigcal's tools link it). */
static struct {
    int tried, ok;
    struct jpeg_error_mgr *(*std_error)(struct jpeg_error_mgr *);
    void (*create)(j_compress_ptr, int, size_t);
    void (*set_defaults)(j_compress_ptr);
    void (*set_quality)(j_compress_ptr, int, boolean);
    void (*mem_dest)(j_compress_ptr, unsigned char **, unsigned long *);
    void (*start)(j_compress_ptr, boolean);
    JDIMENSION (*write)(j_compress_ptr, JSAMPARRAY, JDIMENSION);
    void (*finish)(j_compress_ptr);
    void (*destroy)(j_compress_ptr);
} jp;

static void jp_load(void)
{
    void *h;
    if (jp.tried)
        return;
    jp.tried = 1;
    h = dlopen("libjpeg.so.62", RTLD_NOW | RTLD_GLOBAL);
    if (h == NULL)
        return;
#define JPSYM(field, name)                                                                     \
    do {                                                                                       \
        void *p_ = dlsym(h, name);                                                             \
        if (p_ == NULL)                                                                        \
            return;                                                                            \
        memcpy(&jp.field, &p_, sizeof p_);                                                     \
    } while (0)
    JPSYM(std_error, "jpeg_std_error");
    JPSYM(create, "jpeg_CreateCompress");
    JPSYM(set_defaults, "jpeg_set_defaults");
    JPSYM(set_quality, "jpeg_set_quality");
    JPSYM(mem_dest, "jpeg_mem_dest");
    JPSYM(start, "jpeg_start_compress");
    JPSYM(write, "jpeg_write_scanlines");
    JPSYM(finish, "jpeg_finish_compress");
    JPSYM(destroy, "jpeg_destroy_compress");
#undef JPSYM
    jp.ok = 1;
}

struct jp_err {
    struct jpeg_error_mgr mgr;
    jmp_buf env;
};

static void jp_fail(j_common_ptr c)
{
    longjmp(((struct jp_err *)c->err)->env, 1);
}

/* A grey JPEG of cam.grey into dst (cap bytes); its size, or 0 on failure. */
static uint32_t jpeg_encode_to(unsigned char *dst, size_t cap)
{
    struct jpeg_compress_struct c;
    struct jp_err e;
    unsigned char *buf = NULL;
    unsigned long len = 0;
    int y;

    jp_load();
    if (!jp.ok)
        return 0;
    memset(&c, 0, sizeof c);
    c.err = jp.std_error(&e.mgr);
    e.mgr.error_exit = jp_fail;
    if (setjmp(e.env) != 0) {
        jp.destroy(&c);
        return 0;
    }
    jp.create(&c, JPEG_LIB_VERSION, sizeof c);
    jp.mem_dest(&c, &buf, &len);
    c.image_width = (JDIMENSION)cam.w;
    c.image_height = (JDIMENSION)cam.h;
    c.input_components = 1;
    c.in_color_space = JCS_GRAYSCALE;
    jp.set_defaults(&c);
    jp.set_quality(&c, 92, TRUE);
    jp.start(&c, TRUE);
    for (y = 0; y < cam.h; y++) {
        JSAMPROW row = cam.grey + (size_t)y * (size_t)cam.w;
        jp.write(&c, &row, 1);
    }
    jp.finish(&c);
    jp.destroy(&c);
    if (buf == NULL || len == 0 || len > cap) {
        free(buf);
        return 0;
    }
    memcpy(dst, buf, len);
    free(buf);
    return (uint32_t)len;
}

/* Write cam.grey into buffer b in the current format. */
static void cam_encode(struct fakebuf *b)
{
    int x, y, w = cam.w, h = cam.h;
    size_t bpl = cam.bpl[0];
    unsigned char *p = b->mem[0];

    b->used[1] = 0;
    switch (cam.fourcc) {
    case V4L2_PIX_FMT_MJPEG:
        b->used[0] = jpeg_encode_to(p, b->len[0]);
        return;
    case V4L2_PIX_FMT_NV12:
    case V4L2_PIX_FMT_NV12M:
    case V4L2_PIX_FMT_GREY:
        for (y = 0; y < h; y++)
            memcpy(p + (size_t)y * bpl, cam.grey + (size_t)y * (size_t)w, (size_t)w);
        b->used[0] = (uint32_t)(bpl * (size_t)h);
        if (cam.fourcc == V4L2_PIX_FMT_NV12) {
            memset(p + bpl * (size_t)h, 128, bpl * (size_t)h / 2);
            b->used[0] += (uint32_t)(bpl * (size_t)h / 2);
        } else if (cam.fourcc == V4L2_PIX_FMT_NV12M) {
            memset(b->mem[1], 128, b->len[1]);
            b->used[1] = (uint32_t)(bpl * (size_t)h / 2);
        }
        return;
    default:
        break;
    }
    for (y = 0; y < h; y++) {
        unsigned char *r = p + (size_t)y * bpl;
        const unsigned char *g = cam.grey + (size_t)y * (size_t)w;
        for (x = 0; x < w; x++) {
            unsigned v = g[x];
            /* Bayer: R, G, B respond 0.9, 1, 0.8 to the white screen. */
            static const unsigned gain[2][2] = {{230, 256}, {256, 205}};
            unsigned bv = (v * gain[y & 1][x & 1] + 128) >> 8;
            switch (cam.fourcc) {
            case V4L2_PIX_FMT_Y16:
                r[2 * x] = (unsigned char)v;
                r[2 * x + 1] = (unsigned char)v;
                break;
            case V4L2_PIX_FMT_YUYV:
                r[2 * x] = (unsigned char)v;
                r[2 * x + 1] = 128;
                break;
            case V4L2_PIX_FMT_UYVY:
                r[2 * x] = 128;
                r[2 * x + 1] = (unsigned char)v;
                break;
            case V4L2_PIX_FMT_SBGGR10:
            case V4L2_PIX_FMT_SRGGB10: {
                unsigned t = bv * 4u + (bv >> 6);
                r[2 * x] = (unsigned char)(t & 0xff);
                r[2 * x + 1] = (unsigned char)(t >> 8);
                break;
            }
            default: /* 8-bit Bayer */
                r[x] = (unsigned char)(bv > 255 ? 255 : bv);
                break;
            }
        }
    }
    b->used[0] = (uint32_t)(bpl * (size_t)h);
}

static void cam_free_buffers(void)
{
    int i, j;
    for (i = 0; i < cam.nbuf; i++)
        for (j = 0; j < 2; j++)
            if (cam.buf[i].mem[j] != NULL)
                real_munmap(cam.buf[i].mem[j], cam.buf[i].len[j]);
    memset(cam.buf, 0, sizeof cam.buf);
    cam.nbuf = 0;
    cam.nq = cam.nd = 0;
}

/* Expose every frame due by now. */
static void cam_advance(double now)
{
    long k, last;
    if (!cam.streaming || cam.vanished)
        return;
    fb_watch(now);
    last = (long)floor((now - cam.t0) / cam.period);
    /* A program that did not dequeue for a while: only the newest frames can have found a
     * buffer. */
    if (last - cam.next_tick > 2 * MAXBUF)
        cam.next_tick = last - 2 * MAXBUF;
    for (k = cam.next_tick; k <= last; k++) {
        double t = cam.t0 + (double)k * cam.period;
        struct fakebuf *b;
        int i;
        if (cam.stall_after > 0 && cam.delivered + cam.nd >= cam.stall_after)
            break;
        if (cam.nq == 0)
            continue; /* dropped */
        b = &cam.buf[cam.queue[0]];
        cam.done[cam.nd++] = cam.queue[0];
        for (i = 1; i < cam.nq; i++)
            cam.queue[i - 1] = cam.queue[i];
        cam.nq--;
        b->state = 2;
        if (cam_build_map() == 0) {
            cam_render(t - cam.latency_s);
            cam_encode(b);
        }
        if (getenv("EIGCAL_FAKECAM_DUMP") != NULL && cam.grey != NULL) {
            char path[512];
            FILE *f;
            snprintf(path, sizeof path, "%s/f%05ld.pgm", getenv("EIGCAL_FAKECAM_DUMP"), k);
            f = fopen(path, "wb");
            if (f != NULL) {
                fprintf(f, "P5 %d %d 255\n", cam.w, cam.h);
                fwrite(cam.grey, 1, (size_t)cam.w * (size_t)cam.h, f);
                fclose(f);
            }
        }
        b->ts.tv_sec = (time_t)floor(t);
        b->ts.tv_usec = (suseconds_t)((t - floor(t)) * 1e6);
        b->seq = (uint32_t)k;
        b->flags = 0;
        if (cam.eio > 0 && (k + 1) % cam.eio == 0)
            b->flags |= V4L2_BUF_FLAG_ERROR;
    }
    if (last + 1 > cam.next_tick)
        cam.next_tick = last + 1;
}

static double cam_next_time(void)
{
    return cam.t0 + (double)cam.next_tick * cam.period;
}

static int vanished_before; /* a vanished camera does not come back in this process */

static int cam_open(int flags)
{
    int fd;
    if (vanished_before) {
        errno = ENOENT;
        return -1;
    }
    if (cam.fd >= 0) {
        errno = EBUSY;
        return -1;
    }
    cam_defaults();
    if (lens_config(&cam.lens) != 0) {
        fprintf(stderr, "fakecam: EIGCAL_FAKECAM_LENS is not a valid lens\n");
        errno = EINVAL;
        return -1;
    }
    fd = real_open("/dev/null", O_RDWR | O_CLOEXEC);
    if (fd < 0)
        return -1;
    cam.fd = fd;
    cam.nonblock = (flags & O_NONBLOCK) != 0;
    cam_negotiate(cam.formats[0], cam.sensor_w, cam.sensor_h, &cam.fourcc, &cam.w, &cam.h,
                  &cam.nplanes, cam.bpl, cam.sizeimage);
    vanished_before = 0;
    logmsg("camera open: %d formats, %dx%d, %s; lens %s f0 %g u0 %g v0 %g f %g degree %d",
           cam.nformats, cam.w, cam.h, cam.mplane ? "multi-planar" : "single-planar",
           eigcal_projection_name(cam.lens.projection), cam.lens.f0, cam.lens.u0, cam.lens.v0,
           cam.lens.f, cam.lens.degree);
    return fd;
}

static void cam_close(void)
{
    logmsg("camera closed: %ld frames dequeued, exposure %s, gain %s", cam.delivered,
           cam.ae_auto == V4L2_EXPOSURE_MANUAL ? "locked" : "auto",
           cam.ag_auto ? "auto" : "locked");
    if (getenv("EIGCAL_FAKECAM_CTRL_STATE") != NULL) {
        FILE *f = fopen(getenv("EIGCAL_FAKECAM_CTRL_STATE"), "w");
        if (f != NULL) {
            fprintf(f, "exposure_auto=%d exposure_priority=%d autogain=%d auto_white_balance=%d "
                    "power_line=%d\n", cam.ae_auto, cam.ae_prio, cam.ag_auto, cam.awb_auto,
                    cam.power_line);
            fclose(f);
        }
    }
    cam_free_buffers();
    real_close(cam.fd);
    cam.fd = -1;
    free(cam.map);
    free(cam.vig);
    free(cam.img);
    free(cam.grey);
    free(cam.rays);
    cam.rays = NULL;
    cam.map = NULL;
    cam.vig = cam.img = NULL;
    cam.grey = NULL;
}

static int fail(int e)
{
    errno = e;
    return -1;
}

/* The camera's controls, as a UVC webcam has them. */
static const struct fakectrl {
    uint32_t id;
    uint32_t type;
    const char *name;
    int min, max, def;
} fake_ctrls[] = {
    {V4L2_CID_EXPOSURE_AUTO, V4L2_CTRL_TYPE_MENU, "Auto Exposure", 0, 3,
     V4L2_EXPOSURE_APERTURE_PRIORITY},
    {V4L2_CID_EXPOSURE_AUTO_PRIORITY, V4L2_CTRL_TYPE_BOOLEAN, "Exposure, Dynamic Framerate", 0,
     1, 1},
    {V4L2_CID_EXPOSURE_ABSOLUTE, V4L2_CTRL_TYPE_INTEGER, "Exposure Time, Absolute", 1, 5000, 166},
    {V4L2_CID_AUTOGAIN, V4L2_CTRL_TYPE_BOOLEAN, "Gain, Automatic", 0, 1, 1},
    {V4L2_CID_GAIN, V4L2_CTRL_TYPE_INTEGER, "Gain", 0, 255, 32},
    {V4L2_CID_AUTO_WHITE_BALANCE, V4L2_CTRL_TYPE_BOOLEAN, "White Balance, Automatic", 0, 1, 1},
    {V4L2_CID_WHITE_BALANCE_TEMPERATURE, V4L2_CTRL_TYPE_INTEGER, "White Balance Temperature",
     2800, 6500, 4600},
    {V4L2_CID_POWER_LINE_FREQUENCY, V4L2_CTRL_TYPE_MENU, "Power Line Frequency", 0, 3, 0},
};

static const struct fakectrl *ctrl_find(uint32_t id)
{
    size_t i;
    if (cam.ctrl_mode == 2)
        return NULL;
    for (i = 0; i < sizeof fake_ctrls / sizeof fake_ctrls[0]; i++)
        if (fake_ctrls[i].id == id)
            return &fake_ctrls[i];
    return NULL;
}

static int ctrl_query(struct v4l2_queryctrl *q)
{
    uint32_t id = q->id;
    const struct fakectrl *c = ctrl_find(id);
    memset(q, 0, sizeof *q);
    q->id = id;
    if (c == NULL)
        return fail(EINVAL);
    q->type = c->type;
    snprintf((char *)q->name, sizeof q->name, "%s", c->name);
    q->minimum = c->min;
    q->maximum = c->max;
    q->step = 1;
    q->default_value = c->def;
    return 0;
}

static int *ctrl_ptr(uint32_t id)
{
    switch (id) {
    case V4L2_CID_EXPOSURE_AUTO: return &cam.ae_auto;
    case V4L2_CID_EXPOSURE_AUTO_PRIORITY: return &cam.ae_prio;
    case V4L2_CID_AUTOGAIN: return &cam.ag_auto;
    case V4L2_CID_AUTO_WHITE_BALANCE: return &cam.awb_auto;
    case V4L2_CID_GAIN: return &cam.gain_ctl;
    case V4L2_CID_WHITE_BALANCE_TEMPERATURE: return &cam.wb_temp;
    case V4L2_CID_POWER_LINE_FREQUENCY: return &cam.power_line;
    default: return NULL;
    }
}

/* VIDIOC_G_CTRL / S_CTRL. The exposure time is the automatic's current choice. */
static int ctrl_access(unsigned long req, struct v4l2_control *c)
{
    const struct fakectrl *k = ctrl_find(c->id);
    int *p = ctrl_ptr(c->id);
    if (k == NULL)
        return fail(EINVAL);
    if (req == VIDIOC_G_CTRL) {
        c->value = p != NULL ? *p : (int)lrint(166.0 * cam.gain);
        return 0;
    }
    if (cam.ctrl_mode == 1)
        return fail(EACCES); /* a camera whose controls cannot be set */
    if (c->value < k->min || c->value > k->max)
        return fail(ERANGE);
    if (p != NULL)
        *p = c->value;
    else
        cam.gain = c->value / 166.0;
    logmsg("control %#x = %d", c->id, c->value);
    return 0;
}

static int cam_ioctl(unsigned long req, void *arg)
{
    uint32_t want_type = cam.mplane ? V4L2_BUF_TYPE_VIDEO_CAPTURE_MPLANE
                                    : V4L2_BUF_TYPE_VIDEO_CAPTURE;
    cam.calls++;
    if (cam.vanished)
        return fail(ENODEV);
    if (cam.eintr && cam.calls % 3 == 0)
        return fail(EINTR);
    switch (req) {
    case VIDIOC_QUERYCAP: {
        struct v4l2_capability *c = arg;
        memset(c, 0, sizeof *c);
        snprintf((char *)c->driver, sizeof c->driver, "eigcal-fakecam");
        snprintf((char *)c->card, sizeof c->card, "eigcal virtual fisheye");
        snprintf((char *)c->bus_info, sizeof c->bus_info, "platform:fakecam");
        c->version = 0x060100;
        c->device_caps = (cam.mplane ? V4L2_CAP_VIDEO_CAPTURE_MPLANE : V4L2_CAP_VIDEO_CAPTURE) |
                         V4L2_CAP_STREAMING;
        c->capabilities = c->device_caps | V4L2_CAP_DEVICE_CAPS;
        return 0;
    }
    case VIDIOC_ENUM_FMT: {
        struct v4l2_fmtdesc *d = arg;
        uint32_t idx = d->index;
        if (d->type != want_type || idx >= (uint32_t)cam.nformats)
            return fail(EINVAL);
        memset(d, 0, sizeof *d);
        d->index = idx;
        d->type = want_type;
        d->pixelformat = cam.formats[idx];
        d->flags = cam.formats[idx] == V4L2_PIX_FMT_MJPEG ? V4L2_FMT_FLAG_COMPRESSED : 0;
        snprintf((char *)d->description, sizeof d->description, "%c%c%c%c",
                 (int)(d->pixelformat & 0xff), (int)(d->pixelformat >> 8 & 0xff),
                 (int)(d->pixelformat >> 16 & 0xff), (int)(d->pixelformat >> 24 & 0xff));
        return 0;
    }
    case VIDIOC_G_FMT: {
        struct v4l2_format *f = arg;
        if (f->type != want_type)
            return fail(EINVAL);
        fill_format(f);
        return 0;
    }
    case VIDIOC_S_FMT:
    case VIDIOC_TRY_FMT: {
        struct v4l2_format *f = arg;
        uint32_t fc, bpl[2], size[2];
        int w, h, np;
        if (f->type != want_type)
            return fail(EINVAL);
        if (req == VIDIOC_S_FMT && cam.nbuf > 0)
            return fail(EBUSY);
        if (cam.mplane)
            cam_negotiate(f->fmt.pix_mp.pixelformat, (int)f->fmt.pix_mp.width,
                          (int)f->fmt.pix_mp.height, &fc, &w, &h, &np, bpl, size);
        else
            cam_negotiate(f->fmt.pix.pixelformat, (int)f->fmt.pix.width, (int)f->fmt.pix.height,
                          &fc, &w, &h, &np, bpl, size);
        if (req == VIDIOC_S_FMT) {
            cam_set_format(fc, w, h, np, bpl, size);
            fill_format(f);
            logmsg("S_FMT: %c%c%c%c %dx%d, bytesperline %u", (int)(fc & 0xff),
                   (int)(fc >> 8 & 0xff), (int)(fc >> 16 & 0xff), (int)(fc >> 24), w, h, bpl[0]);
        } else {
            uint32_t sf = cam.fourcc, sb[2], ss[2];
            int sw = cam.w, sh = cam.h, sn = cam.nplanes;
            memcpy(sb, cam.bpl, sizeof sb);
            memcpy(ss, cam.sizeimage, sizeof ss);
            /* TRY_FMT: f as S_FMT would leave it, the current format unchanged */
            cam_set_format(fc, w, h, np, bpl, size);
            fill_format(f);
            cam_set_format(sf, sw, sh, sn, sb, ss);
        }
        return 0;
    }
    case VIDIOC_REQBUFS: {
        struct v4l2_requestbuffers *r = arg;
        int i, j, n;
        if (r->type != want_type || r->memory != V4L2_MEMORY_MMAP)
            return fail(EINVAL);
        if (cam.streaming)
            return fail(EBUSY);
        cam_free_buffers();
        n = r->count > MAXBUF ? MAXBUF : (int)r->count;
        if (n > 0 && n < 2)
            n = 2;
        for (i = 0; i < n; i++)
            for (j = 0; j < cam.nplanes; j++) {
                size_t len = (cam.sizeimage[j] + 4095u) & ~(size_t)4095u;
                void *m = real_mmap(NULL, len, PROT_READ | PROT_WRITE,
                                    MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
                if (m == MAP_FAILED) {
                    cam.nbuf = i + 1;
                    cam_free_buffers();
                    return fail(ENOMEM);
                }
                cam.buf[i].mem[j] = m;
                cam.buf[i].len[j] = len;
            }
        cam.nbuf = n;
        r->count = (uint32_t)n;
        return 0;
    }
    case VIDIOC_QUERYBUF:
    case VIDIOC_QBUF:
    case VIDIOC_DQBUF: {
        struct v4l2_buffer *b = arg;
        struct fakebuf *fbuf;
        int j, idx;
        if (b->type != want_type || b->memory != V4L2_MEMORY_MMAP)
            return fail(EINVAL);
        if (cam.mplane && (b->m.planes == NULL || b->length < (uint32_t)cam.nplanes))
            return fail(EINVAL);
        if (req == VIDIOC_DQBUF) {
            if (!cam.streaming)
                return fail(EINVAL);
            cam.dqbufs++;
            if (cam.dqbuf_eio > 0 && cam.dqbufs % cam.dqbuf_eio == 0)
                return fail(EIO);
            for (;;) {
                cam_advance(now_s());
                if (cam.nd > 0)
                    break;
                if (cam.nonblock)
                    return fail(EAGAIN);
                if (cam.nq == 0)
                    return fail(EINVAL); /* would block for ever */
                sleep_s(cam_next_time() - now_s());
            }
            idx = cam.done[0];
            for (j = 1; j < cam.nd; j++)
                cam.done[j - 1] = cam.done[j];
            cam.nd--;
            cam.buf[idx].state = 0;
            cam.delivered++;
            if (cam.vanish_after > 0 && cam.delivered > cam.vanish_after) {
                cam.vanished = 1;
                vanished_before = 1;
                logmsg("the camera vanishes after %d frames", cam.vanish_after);
                return fail(ENODEV);
            }
        } else {
            idx = (int)b->index;
            if (idx < 0 || idx >= cam.nbuf)
                return fail(EINVAL);
        }
        fbuf = &cam.buf[idx];
        if (req == VIDIOC_QBUF) {
            if (fbuf->state != 0)
                return fail(EINVAL);
            fbuf->state = 1;
            cam.queue[cam.nq++] = idx;
        }
        b->index = (uint32_t)idx;
        b->flags = V4L2_BUF_FLAG_MAPPED | V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC |
                   (fbuf->state == 1 ? V4L2_BUF_FLAG_QUEUED : 0) |
                   (fbuf->state == 2 ? V4L2_BUF_FLAG_DONE : 0);
        b->field = V4L2_FIELD_NONE;
        if (req == VIDIOC_DQBUF) {
            b->flags |= fbuf->flags;
            b->timestamp = fbuf->ts;
            b->sequence = fbuf->seq;
        }
        if (cam.mplane) {
            for (j = 0; j < cam.nplanes; j++) {
                b->m.planes[j].length = (uint32_t)fbuf->len[j];
                b->m.planes[j].m.mem_offset = (uint32_t)((idx * 4 + j) * 0x100000);
                b->m.planes[j].bytesused = req == VIDIOC_DQBUF ? fbuf->used[j] : 0;
                b->m.planes[j].data_offset = 0;
            }
            b->length = (uint32_t)cam.nplanes;
        } else {
            b->length = (uint32_t)fbuf->len[0];
            b->m.offset = (uint32_t)(idx * 4 * 0x100000);
            b->bytesused = req == VIDIOC_DQBUF ? fbuf->used[0] : 0;
        }
        return 0;
    }
    case VIDIOC_STREAMON:
    case VIDIOC_STREAMOFF: {
        const uint32_t *type = arg;
        int i;
        if (*type != want_type)
            return fail(EINVAL);
        if (req == VIDIOC_STREAMOFF) {
            cam.streaming = 0;
            for (i = 0; i < cam.nbuf; i++)
                cam.buf[i].state = 0;
            cam.nq = cam.nd = 0;
            return 0;
        }
        if (cam.nbuf == 0)
            return fail(EINVAL);
        if (cam.streaming)
            return 0;
        cam.streaming = 1;
        cam.streamons++;
        cam.t0 = now_s();
        cam.next_tick = 1;
        if (cam_build_map() != 0)
            return fail(ENOMEM);
        return 0;
    }
    case VIDIOC_QUERYCTRL:
        return ctrl_query(arg);
    case VIDIOC_G_CTRL:
    case VIDIOC_S_CTRL:
        return ctrl_access(req, arg);
    case VIDIOC_G_PARM:
    case VIDIOC_S_PARM: {
        struct v4l2_streamparm *s = arg;
        if (s->type != want_type)
            return fail(EINVAL);
        memset(&s->parm, 0, sizeof s->parm);
        s->parm.capture.capability = V4L2_CAP_TIMEPERFRAME;
        s->parm.capture.timeperframe.numerator = 1000;
        s->parm.capture.timeperframe.denominator = (uint32_t)lrint(1000.0 / cam.period);
        return 0;
    }
    case VIDIOC_ENUM_FRAMESIZES: {
        struct v4l2_frmsizeenum *s = arg;
        if (s->index != 0 || !is_offered(s->pixel_format))
            return fail(EINVAL);
        s->type = V4L2_FRMSIZE_TYPE_DISCRETE;
        s->discrete.width = (uint32_t)cam.sensor_w;
        s->discrete.height = (uint32_t)cam.sensor_h;
        return 0;
    }
    default:
        return fail(ENOTTY);
    }
}

/* ---- the intercepted calls ------------------------------------------------------------- */

/* Before anything else runs (the first intercepted call): no fake device is open. */
static void init_fds(void)
{
    fb.fd = -1;
    cam.fd = -1;
    logging = env_long("EIGCAL_FAKECAM_LOG", 0) != 0;
}

static int is_cam_path(const char *p)
{
    return p != NULL && strncmp(p, "/dev/video", 10) == 0;
}

static int is_fb_path(const char *p)
{
    return p != NULL && strncmp(p, "/dev/fb", 7) == 0;
}

static int fake_open(const char *path, int flags)
{
    resolve();
    if (is_cam_path(path))
        return cam_open(flags);
    if (fb.fd >= 0)
        return fail(EBUSY);
    return fb_open();
}

/* The mode argument of an open call that creates a file (O_CREAT, O_TMPFILE), else 0. A
 * macro: only the variadic function itself can read its arguments. */
#define OPEN_MODE(mode, flags)                                                                \
    do {                                                                                      \
        (mode) = 0;                                                                           \
        if ((flags) & (O_CREAT | O_TMPFILE)) {                                                \
            va_list ap_;                                                                      \
            va_start(ap_, flags);                                                             \
            (mode) = (mode_t)va_arg(ap_, int);                                                \
            va_end(ap_);                                                                      \
        }                                                                                     \
    } while (0)

/* Is path a device the shim fakes? (Resolves the real functions first.) */
static int is_fake_path(const char *path)
{
    resolve();
    return is_cam_path(path) || is_fb_path(path);
}

int open(const char *path, int flags, ...)
{
    mode_t mode;
    OPEN_MODE(mode, flags);
    return is_fake_path(path) ? fake_open(path, flags) : real_open(path, flags, mode);
}

int open64(const char *path, int flags, ...)
{
    mode_t mode;
    OPEN_MODE(mode, flags);
    return is_fake_path(path) ? fake_open(path, flags)
                              : real_open(path, flags | O_LARGEFILE, mode);
}

int openat(int dirfd, const char *path, int flags, ...)
{
    mode_t mode;
    OPEN_MODE(mode, flags);
    return is_fake_path(path) ? fake_open(path, flags) : real_openat(dirfd, path, flags, mode);
}

int openat64(int dirfd, const char *path, int flags, ...)
{
    mode_t mode;
    OPEN_MODE(mode, flags);
    return is_fake_path(path) ? fake_open(path, flags)
                              : real_openat(dirfd, path, flags | O_LARGEFILE, mode);
}

/* The fortified entry points (_FORTIFY_SOURCE builds call these for open without O_CREAT). */
int __open_2(const char *path, int flags);
int __open64_2(const char *path, int flags);
int __open_2(const char *path, int flags)
{
    return open(path, flags);
}
int __open64_2(const char *path, int flags)
{
    return open64(path, flags);
}

int close(int fd)
{
    resolve();
    if (fd >= 0 && fd == cam.fd) {
        cam_close();
        return 0;
    }
    if (fd >= 0 && fd == fb.fd) {
        fb_close();
        return 0;
    }
    return real_close(fd);
}

int ioctl(int fd, unsigned long req, ...)
{
    va_list ap;
    void *arg;
    va_start(ap, req);
    arg = va_arg(ap, void *);
    va_end(ap);
    resolve();
    if (fd >= 0 && fd == cam.fd)
        return cam_ioctl(req, arg);
    if (fd >= 0 && fd == fb.fd) {
        cam_advance(now_s()); /* frames exposed before the screen changes see the old one */
        return fb_ioctl(req, arg);
    }
    return real_ioctl(fd, req, arg);
}

void *mmap(void *addr, size_t len, int prot, int flags, int fd, off_t off)
{
    resolve();
    if (fd >= 0 && fd == cam.fd) {
        int idx = (int)(off / (4 * 0x100000)), pl = (int)(off / 0x100000) % 4;
        if (cam.vanished) {
            errno = ENODEV;
            return MAP_FAILED;
        }
        if (off % 0x100000 != 0 || idx >= cam.nbuf || pl >= cam.nplanes ||
            len > cam.buf[idx].len[pl] || !(flags & MAP_SHARED)) {
            errno = EINVAL;
            return MAP_FAILED;
        }
        return cam.buf[idx].mem[pl];
    }
    if (fd >= 0 && fd == fb.fd) {
        if (off != 0 || len > fb.len) {
            errno = EINVAL;
            return MAP_FAILED;
        }
        return fb.mem;
    }
    return real_mmap(addr, len, prot, flags, fd, off);
}

/* (off64_t: on 32-bit ARM off_t is 32 bits and mmap64 is a separate entry point.) */
void *mmap64(void *addr, size_t len, int prot, int flags, int fd, off64_t off)
{
    if (off != (off_t)off) { /* beyond the fake devices' offsets: never one of ours */
        resolve();
        return real_mmap64 != NULL ? real_mmap64(addr, len, prot, flags, fd, off) : MAP_FAILED;
    }
    return mmap(addr, len, prot, flags, fd, (off_t)off);
}

/* Is p one of the fake mappings? They stay until the device is closed. */
static int is_fake_mapping(const void *p)
{
    int i, j;
    if (p == NULL)
        return 0;
    if (fb.mem != NULL && p == fb.mem)
        return 1;
    for (i = 0; i < cam.nbuf; i++)
        for (j = 0; j < 2; j++)
            if (cam.buf[i].mem[j] == p)
                return 1;
    return 0;
}

int munmap(void *addr, size_t len)
{
    resolve();
    if (is_fake_mapping(addr))
        return 0;
    return real_munmap(addr, len);
}

static short cam_revents(void)
{
    if (cam.vanished)
        return POLLERR | POLLHUP;
    if (!cam.streaming)
        return POLLERR;
    return cam.nd > 0 ? (POLLIN | POLLRDNORM) : 0;
}

int poll(struct pollfd *fds, nfds_t n, int timeout)
{
    nfds_t i, nreal = 0;
    int fake = 0;
    double deadline;
    struct pollfd *realfds = NULL;

    resolve();
    for (i = 0; i < n; i++)
        if (fds[i].fd >= 0 && (fds[i].fd == cam.fd || fds[i].fd == fb.fd))
            fake++;
    if (!fake)
        return real_poll(fds, n, timeout);
    if (cam.eintr && ++cam.calls % 3 == 0)
        return fail(EINTR);
    if (n > (nfds_t)fake) {
        realfds = malloc(sizeof *realfds * (n - (nfds_t)fake));
        if (realfds == NULL)
            return fail(ENOMEM);
    }
    deadline = timeout < 0 ? (double)INFINITY : now_s() + 1e-3 * timeout;
    for (;;) {
        int ready = 0, r = 0, ms;
        double now = now_s(), wake;
        cam_advance(now);
        nreal = 0;
        for (i = 0; i < n; i++) {
            fds[i].revents = 0;
            if (fds[i].fd >= 0 && fds[i].fd == cam.fd)
                fds[i].revents = (short)(cam_revents() & (fds[i].events | POLLERR | POLLHUP));
            else if (fds[i].fd >= 0 && fds[i].fd == fb.fd)
                fds[i].revents = (short)(fds[i].events & POLLOUT);
            else
                realfds[nreal++] = fds[i];
            ready += fds[i].revents != 0;
        }
        wake = cam.streaming && !cam.vanished ? cam_next_time() : (double)INFINITY;
        if (wake > deadline)
            wake = deadline;
        ms = ready ? 0 : (isinf(wake) ? -1 : (int)ceil((wake - now) * 1e3));
        if (ms < -1)
            ms = 0;
        if (nreal > 0 || ms != 0) {
            r = real_poll(realfds, nreal, ms);
            if (r < 0) {
                free(realfds);
                return -1;
            }
        }
        if (r > 0) {
            nfds_t k = 0;
            for (i = 0; i < n; i++)
                if (!(fds[i].fd >= 0 && (fds[i].fd == cam.fd || fds[i].fd == fb.fd))) {
                    fds[i].revents = realfds[k++].revents;
                    ready += fds[i].revents != 0;
                }
        }
        if (ready > 0 || now_s() >= deadline) {
            free(realfds);
            return ready;
        }
    }
}

int select(int nfds, fd_set *rd, fd_set *wr, fd_set *ex, struct timeval *tv)
{
    struct pollfd p[FD_SETSIZE];
    int fd, n = 0, fake = 0, r, i, timeout;

    resolve();
    for (fd = 0; fd < nfds && fd < FD_SETSIZE; fd++)
        if ((fd == cam.fd || fd == fb.fd) && ((rd && FD_ISSET(fd, rd)) ||
                                              (wr && FD_ISSET(fd, wr)) ||
                                              (ex && FD_ISSET(fd, ex))))
            fake = 1;
    if (!fake)
        return real_select(nfds, rd, wr, ex, tv);
    for (fd = 0; fd < nfds && fd < FD_SETSIZE; fd++) {
        short ev = 0;
        if (rd && FD_ISSET(fd, rd))
            ev |= POLLIN;
        if (wr && FD_ISSET(fd, wr))
            ev |= POLLOUT;
        if (ex && FD_ISSET(fd, ex))
            ev |= POLLPRI;
        if (ev) {
            p[n].fd = fd;
            p[n].events = ev;
            p[n].revents = 0;
            n++;
        }
    }
    timeout = tv == NULL ? -1 : (int)(tv->tv_sec * 1000 + tv->tv_usec / 1000);
    r = poll(p, (nfds_t)n, timeout);
    if (r < 0)
        return -1;
    if (rd)
        FD_ZERO(rd);
    if (wr)
        FD_ZERO(wr);
    if (ex)
        FD_ZERO(ex);
    r = 0;
    for (i = 0; i < n; i++) {
        if (rd && (p[i].revents & (POLLIN | POLLERR | POLLHUP))) {
            FD_SET(p[i].fd, rd);
            r++;
        }
        if (wr && (p[i].revents & POLLOUT)) {
            FD_SET(p[i].fd, wr);
            r++;
        }
        if (ex && (p[i].revents & (POLLPRI | POLLERR))) {
            FD_SET(p[i].fd, ex);
            r++;
        }
    }
    return r;
}

ssize_t read(int fd, void *buf, size_t len)
{
    resolve();
    if (fd >= 0 && fd == cam.fd)
        return cam.vanished ? fail(ENODEV) : fail(EINVAL); /* no read() I/O, streaming only */
    if (fd >= 0 && fd == fb.fd) {
        size_t left = fb.pos < (off_t)fb.len ? fb.len - (size_t)fb.pos : 0;
        if (len > left)
            len = left;
        memcpy(buf, fb.mem + fb.pos, len);
        fb.pos += (off_t)len;
        return (ssize_t)len;
    }
    return real_read(fd, buf, len);
}

/* ---- a screen another shim drives ----------------------------------------------------- */

/* grey (w x h display-encoded grey levels, rows packed) appears on the fake screen at time
 * t, as if a framebuffer had been panned to it: for screens that are no framebuffer (the
 * browser's page of tests/shim/fakepage.c, which calls this through dlsym). Ignored while a
 * framebuffer is open. A new size changes the screen's aspect (it stays 1 unit wide). */
void eigcal_fakecam_page_show(double t, const unsigned char *grey, int w, int h);
void eigcal_fakecam_page_show(double t, const unsigned char *grey, int w, int h)
{
    static float lin[256];
    struct version *v;
    size_t i, n = (size_t)w * (size_t)h;
    resolve();
    if (fb.fd >= 0 || w < 16 || h < 16)
        return;
    if (lin[255] == 0.0f) /* the light of fb_snapshot for a grey pixel */
        for (i = 0; i < 256; i++)
            lin[i] = 0.03f + 0.89f * (float)pow((double)i / 255.0, 2.2);
    if ((int)fb.var.xres != w || (int)fb.var.yres != h) {
        for (i = 0; i < NVERSIONS; i++) {
            free(fb.v[i].grey);
            fb.v[i].grey = NULL;
        }
        fb.nv = fb.head = 0;
        fb.var.xres = (uint32_t)w;
        fb.var.yres = (uint32_t)h;
        cam.map_pose = -1; /* map the screen again */
    }
    cam_advance(t); /* frames exposed before the change see the old picture */
    v = &fb.v[fb.head];
    if (v->grey == NULL && (v->grey = malloc(sizeof(float) * n)) == NULL)
        return;
    for (i = 0; i < n; i++)
        v->grey[i] = lin[grey[i]];
    v->t = t < 0.0 ? now_s() : t;
    v->id = ++fb_ids;
    fb.head = (fb.head + 1) % NVERSIONS;
    if (fb.nv < NVERSIONS)
        fb.nv++;
    logmsg("screen %dx%d shown by another shim", w, h);
}
