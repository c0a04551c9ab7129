/*
 * tests/shim/fakedrm.c: an LD_PRELOAD shim that fakes a DRM/KMS card (/dev/dri/card0) at the
 * system-call boundary, so eigcal-capture's --display drm: runs unmodified in tests. Preloaded
 * with tests/shim/fakecam.c, the fake camera films what this card scans out:
 *
 *   LD_PRELOAD="build/tests/libfakedrm.so build/tests/libfakecam.so" eigcal-capture \
 *       --display drm:/dev/dri/card0 -o session ...
 *
 * open/openat (and the 64-bit and fortified variants), close, ioctl, mmap, munmap, read and
 * poll are intercepted for the card only; everything else goes on to the next library
 * (dlsym(RTLD_NEXT): the fake camera, then libc). Other /dev/dri/ paths do not exist (ENOENT).
 *
 * The card: connector 31 HDMI-A-1 (encoder 30) with the modes WxH (preferred, 60 Hz) and
 * 640x480, connector 33 DP-1 (encoder 32, disconnected), one CRTC 40 showing the console's
 * framebuffer 99 until a program sets a mode. Dumb buffers are XRGB8888 with rows padded
 * beyond width * 4 (a program that ignores the pitch draws skewed). A page flip asked with
 * DRM_MODE_PAGE_FLIP_EVENT completes at the next vblank (every 1/60 s from open): the picture
 * is on screen from then on (handed to the fake camera, eigcal_fakecam_screen_show) and a
 * DRM_EVENT_FLIP_COMPLETE can be read from the fd (poll says POLLIN). Modesetting ioctls
 * need master (DRM_IOCTL_SET_MASTER) and fail with EACCES without it, as the kernel's do.
 *
 * Environment (all optional):
 *   EIGCAL_FAKEDRM_MODE=800x480          the preferred mode
 *   EIGCAL_FAKEDRM_CONNECTED=0           no connector is connected
 *   EIGCAL_FAKEDRM_MASTER=busy           another program is master: SET_MASTER fails EBUSY
 *   EIGCAL_FAKEDRM_LOSE_MASTER_AFTER=N   after N completed flips master is lost (a VT switch)
 *   EIGCAL_FAKEDRM_STATE=FILE            at close, write "crtc_fb=ID flips=N master=M" there
 *                                        (crtc_fb=99: the console's picture was restored)
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <poll.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <sys/types.h>
#include <time.h>
#include <unistd.h>

#include <drm.h>
#include <drm_mode.h>

#define CARD "/dev/dri/card0"
#define CONN_HDMI 31
#define CONN_DP 33
#define ENC_HDMI 30
#define ENC_DP 32
#define CRTC 40
#define CONSOLE_FB 99
#define NBO 4

struct bo {
    int used;
    uint32_t width, height, pitch, fb_id;
    uint64_t size;
    unsigned char *mem;
};

static struct {
    int fd, master, lost, lose_after, busy, connected;
    uint32_t w, h, flips, crtc_fb;
    struct drm_mode_modeinfo modes[2], crtc_mode;
    struct bo bo[NBO];
    double t0;
    int pending;
    uint64_t pending_data;
    double pending_t;
} card = {.fd = -1};

static void (*screen_size)(int, int);
static void (*screen_show)(double, const unsigned char *, size_t);

/* The next library's functions (the fake camera's or libc's), in the order of their names. */
static struct {
    int (*open)(const char *, int, ...);
    int (*open64)(const char *, int, ...);
    int (*openat)(int, const char *, int, ...);
    int (*openat64)(int, const char *, int, ...);
    int (*open_2)(const char *, int);
    int (*open64_2)(const char *, int);
    int (*close)(int);
    int (*ioctl)(int, unsigned long, ...);
    void *(*mmap)(void *, size_t, int, int, int, off_t);
    int (*munmap)(void *, size_t);
    ssize_t (*read)(int, void *, size_t);
    int (*poll)(struct pollfd *, nfds_t, int);
} nx;

/* dlsym's answer into a function pointer (POSIX: same representation; memcpy avoids the
 * cast ISO C refuses). */
static void symbol(void *fp, void *handle, const char *name)
{
    void *p = dlsym(handle, name);
    memcpy(fp, &p, sizeof p);
}

static void next_init(void)
{
    static const char *const names[] = {"open", "open64", "openat", "openat64", "__open_2",
                                        "__open64_2", "close", "ioctl", "mmap", "munmap",
                                        "read", "poll"};
    size_t i;
    if (nx.close != NULL)
        return;
    for (i = 0; i < sizeof names / sizeof names[0]; i++)
        symbol((char *)&nx + i * sizeof(void *), RTLD_NEXT, names[i]);
}

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static void sleep_until(double t)
{
    double dt = t - now_s();
    if (dt > 0.0) {
        struct timespec ts;
        ts.tv_sec = (time_t)dt;
        ts.tv_nsec = (long)((dt - (double)ts.tv_sec) * 1e9);
        nanosleep(&ts, NULL);
    }
}

static int fail(int e)
{
    errno = e;
    return -1;
}

static void make_mode(struct drm_mode_modeinfo *m, uint32_t w, uint32_t h, int preferred)
{
    memset(m, 0, sizeof *m);
    m->hdisplay = (uint16_t)w;
    m->vdisplay = (uint16_t)h;
    m->htotal = (uint16_t)(w + 160);
    m->vtotal = (uint16_t)(h + 45);
    m->vrefresh = 60;
    m->clock = (uint32_t)(m->htotal * m->vtotal * 60u / 1000u);
    m->type = DRM_MODE_TYPE_DRIVER | (preferred ? DRM_MODE_TYPE_PREFERRED : 0);
    snprintf(m->name, sizeof m->name, "%ux%u", w, h);
}

static int card_open(void)
{
    const char *s = getenv("EIGCAL_FAKEDRM_MODE");
    unsigned w = 800, h = 480;
    int fd;
    if (card.fd >= 0)
        return fail(EBUSY);
    if (s != NULL && (sscanf(s, "%ux%u", &w, &h) != 2 || w < 64 || h < 48 || w > 4096 ||
                      h > 4096))
        w = 800, h = 480;
    fd = nx.open("/dev/null", O_RDWR | O_CLOEXEC);
    if (fd < 0)
        return -1;
    memset(&card, 0, sizeof card);
    card.fd = fd;
    card.w = w;
    card.h = h;
    s = getenv("EIGCAL_FAKEDRM_CONNECTED");
    card.connected = s == NULL || strcmp(s, "0") != 0;
    s = getenv("EIGCAL_FAKEDRM_MASTER");
    card.busy = s != NULL && strcmp(s, "busy") == 0;
    s = getenv("EIGCAL_FAKEDRM_LOSE_MASTER_AFTER");
    card.lose_after = s != NULL ? atoi(s) : 0;
    make_mode(&card.modes[0], w, h, 1);
    make_mode(&card.modes[1], 640, 480, 0);
    card.crtc_fb = CONSOLE_FB;
    card.crtc_mode = card.modes[0];
    card.t0 = now_s();
    symbol(&screen_size, RTLD_DEFAULT, "eigcal_fakecam_screen");
    symbol(&screen_show, RTLD_DEFAULT, "eigcal_fakecam_screen_show");
    if (screen_size != NULL)
        screen_size((int)w, (int)h);
    return fd;
}

static void card_close(void)
{
    const char *path = getenv("EIGCAL_FAKEDRM_STATE");
    int i;
    if (path != NULL) {
        FILE *f = fopen(path, "w");
        if (f != NULL) {
            fprintf(f, "crtc_fb=%u flips=%u master=%d lost=%d\n", card.crtc_fb, card.flips,
                    card.master, card.lost);
            fclose(f);
        }
    }
    for (i = 0; i < NBO; i++)
        if (card.bo[i].mem != NULL)
            nx.munmap(card.bo[i].mem, (size_t)card.bo[i].size);
    nx.close(card.fd);
    memset(&card, 0, sizeof card);
    card.fd = -1;
}

/* Copy n items of size sz to the user's array when it has room (the kernel's rule). */
static void put_array(uint64_t ptr, uint32_t room, const void *src, uint32_t n, size_t sz)
{
    if (ptr != 0 && room >= n)
        memcpy((void *)(uintptr_t)ptr, src, n * sz);
}

static struct bo *bo_of_fb(uint32_t fb_id)
{
    int i;
    for (i = 0; i < NBO; i++)
        if (card.bo[i].used && card.bo[i].fb_id == fb_id && fb_id != 0)
            return &card.bo[i];
    return NULL;
}

static struct bo *bo_of_handle(uint32_t h)
{
    return h >= 1 && h <= NBO && card.bo[h - 1].used ? &card.bo[h - 1] : NULL;
}

static int need_master(void)
{
    return card.master && !card.lost ? 0 : fail(EACCES);
}

static void show_fb(uint32_t fb_id, double t)
{
    struct bo *b = bo_of_fb(fb_id);
    card.crtc_fb = fb_id;
    if (b != NULL && screen_show != NULL)
        screen_show(t, b->mem, b->pitch);
}

static int ioctl_resources(struct drm_mode_card_res *r)
{
    static const uint32_t conns[2] = {CONN_HDMI, CONN_DP}, encs[2] = {ENC_HDMI, ENC_DP};
    static const uint32_t crtcs[1] = {CRTC};
    put_array(r->connector_id_ptr, r->count_connectors, conns, 2, sizeof conns[0]);
    put_array(r->encoder_id_ptr, r->count_encoders, encs, 2, sizeof encs[0]);
    put_array(r->crtc_id_ptr, r->count_crtcs, crtcs, 1, sizeof crtcs[0]);
    r->count_connectors = 2;
    r->count_encoders = 2;
    r->count_crtcs = 1;
    r->count_fbs = 0;
    r->min_width = r->min_height = 1;
    r->max_width = r->max_height = 4096;
    return 0;
}

static int ioctl_connector(struct drm_mode_get_connector *c)
{
    int hdmi = c->connector_id == CONN_HDMI;
    uint32_t enc = hdmi ? ENC_HDMI : ENC_DP, nmodes;
    if (c->connector_id != CONN_HDMI && c->connector_id != CONN_DP)
        return fail(ENOENT);
    nmodes = hdmi && card.connected ? 2 : 0;
    put_array(c->modes_ptr, c->count_modes, card.modes, nmodes, sizeof card.modes[0]);
    put_array(c->encoders_ptr, c->count_encoders, &enc, 1, sizeof enc);
    c->count_modes = nmodes;
    c->count_encoders = 1;
    c->count_props = 0;
    c->encoder_id = hdmi && card.connected ? ENC_HDMI : 0;
    c->connector_type = hdmi ? DRM_MODE_CONNECTOR_HDMIA : DRM_MODE_CONNECTOR_DisplayPort;
    c->connector_type_id = 1;
    c->connection = hdmi && card.connected ? 1 : 2;
    c->mm_width = 300;
    c->mm_height = 300 * card.h / card.w;
    return 0;
}

static int ioctl_dumb(unsigned long req, void *arg)
{
    if (req == DRM_IOCTL_MODE_CREATE_DUMB) {
        struct drm_mode_create_dumb *d = arg;
        int i;
        for (i = 0; i < NBO && card.bo[i].used; i++)
            ;
        if (i == NBO || d->bpp != 32 || d->width == 0 || d->height == 0)
            return fail(i == NBO ? ENOMEM : EINVAL);
        card.bo[i].used = 1;
        card.bo[i].width = d->width;
        card.bo[i].height = d->height;
        card.bo[i].pitch = (d->width * 4 + 63) / 64 * 64 + 64;
        card.bo[i].size = (uint64_t)card.bo[i].pitch * d->height;
        card.bo[i].mem = nx.mmap(NULL, (size_t)card.bo[i].size, PROT_READ | PROT_WRITE,
                                 MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
        if (card.bo[i].mem == MAP_FAILED) {
            memset(&card.bo[i], 0, sizeof card.bo[i]);
            return fail(ENOMEM);
        }
        memset(card.bo[i].mem, 0xA5, (size_t)card.bo[i].size); /* not cleared: garbage */
        d->handle = (uint32_t)i + 1;
        d->pitch = card.bo[i].pitch;
        d->size = card.bo[i].size;
        return 0;
    }
    if (req == DRM_IOCTL_MODE_MAP_DUMB) {
        struct drm_mode_map_dumb *m = arg;
        if (bo_of_handle(m->handle) == NULL)
            return fail(ENOENT);
        m->offset = (uint64_t)m->handle << 24;
        return 0;
    }
    {
        struct drm_mode_destroy_dumb *d = arg;
        struct bo *b = bo_of_handle(d->handle);
        if (b == NULL)
            return fail(ENOENT);
        nx.munmap(b->mem, (size_t)b->size);
        memset(b, 0, sizeof *b);
        return 0;
    }
}

static int ioctl_fb(unsigned long req, void *arg)
{
    if (req == DRM_IOCTL_MODE_ADDFB) {
        struct drm_mode_fb_cmd *f = arg;
        struct bo *b = bo_of_handle(f->handle);
        if (b == NULL)
            return fail(ENOENT);
        if (f->bpp != 32 || f->depth != 24 || f->pitch != b->pitch || f->width > b->width ||
            f->height > b->height)
            return fail(EINVAL);
        b->fb_id = 50 + f->handle;
        f->fb_id = b->fb_id;
        return 0;
    }
    {
        uint32_t *id = arg;
        struct bo *b = bo_of_fb(*id);
        if (b == NULL)
            return fail(ENOENT);
        if (card.crtc_fb == *id)
            card.crtc_fb = 0; /* removing the scanned-out framebuffer turns the CRTC off */
        b->fb_id = 0;
        return 0;
    }
}

static int ioctl_crtc(unsigned long req, void *arg)
{
    struct drm_mode_crtc *c = arg;
    if (c->crtc_id != CRTC)
        return fail(ENOENT);
    if (req == DRM_IOCTL_MODE_GETCRTC) {
        c->fb_id = card.crtc_fb;
        c->x = c->y = 0;
        c->mode = card.crtc_mode;
        c->mode_valid = card.crtc_fb != 0;
        return 0;
    }
    if (need_master() != 0)
        return -1;
    if (c->fb_id != 0 && c->fb_id != CONSOLE_FB && bo_of_fb(c->fb_id) == NULL)
        return fail(ENOENT);
    if (c->fb_id != 0 && (!c->mode_valid || c->count_connectors != 1 ||
                          *(const uint32_t *)(uintptr_t)c->set_connectors_ptr != CONN_HDMI ||
                          !card.connected))
        return fail(EINVAL);
    if (c->fb_id != 0)
        card.crtc_mode = c->mode;
    show_fb(c->fb_id, now_s());
    return 0;
}

static int ioctl_flip(struct drm_mode_crtc_page_flip *f)
{
    double now = now_s(), period = 1.0 / 60.0;
    if (need_master() != 0)
        return -1;
    if (f->crtc_id != CRTC || bo_of_fb(f->fb_id) == NULL)
        return fail(ENOENT);
    if (card.crtc_fb == 0)
        return fail(EINVAL);
    if (card.pending)
        return fail(EBUSY);
    if (card.lose_after > 0 && card.flips >= (uint32_t)card.lose_after) {
        card.lost = 1; /* another program became master (a VT switch) */
        return fail(EACCES);
    }
    card.pending = (f->flags & DRM_MODE_PAGE_FLIP_EVENT) != 0;
    card.pending_data = f->user_data;
    card.pending_t = card.t0 + (floor((now - card.t0) / period) + 1.0) * period;
    show_fb(f->fb_id, card.pending_t);
    if (!card.pending)
        card.flips++;
    return 0;
}

static int card_ioctl(unsigned long req, void *arg)
{
    switch (req) {
    case DRM_IOCTL_GET_CAP: {
        struct drm_get_cap *c = arg;
        c->value = c->capability == DRM_CAP_DUMB_BUFFER;
        return 0;
    }
    case DRM_IOCTL_SET_MASTER:
        if (card.busy)
            return fail(EBUSY);
        card.master = 1;
        return 0;
    case DRM_IOCTL_DROP_MASTER:
        card.master = 0;
        return 0;
    case DRM_IOCTL_MODE_GETRESOURCES:
        return ioctl_resources(arg);
    case DRM_IOCTL_MODE_GETCONNECTOR:
        return ioctl_connector(arg);
    case DRM_IOCTL_MODE_GETENCODER: {
        struct drm_mode_get_encoder *e = arg;
        if (e->encoder_id != ENC_HDMI && e->encoder_id != ENC_DP)
            return fail(ENOENT);
        e->encoder_type = DRM_MODE_ENCODER_TMDS;
        e->crtc_id = e->encoder_id == ENC_HDMI && card.crtc_fb != 0 ? CRTC : 0;
        e->possible_crtcs = 1;
        return 0;
    }
    case DRM_IOCTL_MODE_CREATE_DUMB:
    case DRM_IOCTL_MODE_MAP_DUMB:
    case DRM_IOCTL_MODE_DESTROY_DUMB:
        return ioctl_dumb(req, arg);
    case DRM_IOCTL_MODE_ADDFB:
    case DRM_IOCTL_MODE_RMFB:
        return ioctl_fb(req, arg);
    case DRM_IOCTL_MODE_GETCRTC:
    case DRM_IOCTL_MODE_SETCRTC:
        return ioctl_crtc(req, arg);
    case DRM_IOCTL_MODE_PAGE_FLIP:
        return ioctl_flip(arg);
    default:
        return fail(EINVAL);
    }
}

/* ---- the intercepted calls ------------------------------------------------------------- */

static int is_card(int fd)
{
    return fd >= 0 && fd == card.fd;
}

/* 1: path is the card, -1: another /dev/dri node (absent), 0: not ours. */
static int dri_path(const char *path)
{
    if (path == NULL || strncmp(path, "/dev/dri/", 9) != 0)
        return 0;
    return strcmp(path, CARD) == 0 ? 1 : -1;
}

/* The open family: the card, an absent node (ENOENT), or nothing (-2: the caller goes on to
 * the next library). */
static int open_dri(const char *path)
{
    int which;
    next_init();
    which = dri_path(path);
    return which == 1 ? card_open() : which == -1 ? fail(ENOENT) : -2;
}

/* The mode argument exists only when flags create a file. */
#define MODE_ARG(flags, m)                                                                   \
    do {                                                                                     \
        va_list ap_;                                                                         \
        va_start(ap_, flags);                                                                \
        m = (flags & (O_CREAT | O_TMPFILE)) ? (mode_t)va_arg(ap_, int) : 0;                  \
        va_end(ap_);                                                                         \
    } while (0)

int open(const char *path, int flags, ...)
{
    mode_t m;
    int r = open_dri(path);
    MODE_ARG(flags, m);
    return r != -2 ? r : nx.open(path, flags, m);
}

int open64(const char *path, int flags, ...)
{
    mode_t m;
    int r = open_dri(path);
    MODE_ARG(flags, m);
    return r != -2 ? r : nx.open64(path, flags, m);
}

int openat(int dirfd, const char *path, int flags, ...)
{
    mode_t m;
    int r = open_dri(path);
    MODE_ARG(flags, m);
    return r != -2 ? r : nx.openat(dirfd, path, flags, m);
}

int openat64(int dirfd, const char *path, int flags, ...)
{
    mode_t m;
    int r = open_dri(path);
    MODE_ARG(flags, m);
    return r != -2 ? r : nx.openat64(dirfd, path, flags, m);
}

int __open_2(const char *path, int flags);
int __open64_2(const char *path, int flags);
int __open_2(const char *path, int flags)
{
    int r = open_dri(path);
    return r != -2 ? r : nx.open_2(path, flags);
}
int __open64_2(const char *path, int flags)
{
    int r = open_dri(path);
    return r != -2 ? r : nx.open64_2(path, flags);
}

int close(int fd)
{
    if (is_card(fd)) {
        card_close();
        return 0;
    }
    next_init();
    return nx.close(fd);
}

/* ioctl's third argument is a pointer for every request the card knows. */
int ioctl(int fd, unsigned long req, ...)
{
    va_list ap;
    void *arg;
    next_init();
    va_start(ap, req);
    arg = va_arg(ap, void *);
    va_end(ap);
    return is_card(fd) ? card_ioctl(req, arg) : nx.ioctl(fd, req, arg);
}

void *mmap(void *addr, size_t len, int prot, int flags, int fd, off_t off)
{
    if (is_card(fd)) {
        struct bo *b = bo_of_handle((uint32_t)((uint64_t)off >> 24));
        if (b == NULL || len > b->size || !(flags & MAP_SHARED)) {
            errno = EINVAL;
            return MAP_FAILED;
        }
        return b->mem;
    }
    next_init();
    return nx.mmap(addr, len, prot, flags, fd, off);
}

/* (off64_t: on 32-bit ARM off_t is 32 bits and mmap64 is a separate entry point; the fake
 * card's offsets are small.) */
void *mmap64(void *addr, size_t len, int prot, int flags, int fd, off64_t off)
{
    return mmap(addr, len, prot, flags, fd, (off_t)off);
}

int munmap(void *addr, size_t len)
{
    int i;
    for (i = 0; i < NBO; i++)
        if (card.bo[i].mem != NULL && card.bo[i].mem == addr)
            return 0; /* the buffer's memory goes with DESTROY_DUMB or close */
    next_init();
    return nx.munmap(addr, len);
}

/* The flip event, once its vblank has passed. */
ssize_t read(int fd, void *buf, size_t len)
{
    struct drm_event_vblank e;
    double t;
    if (!is_card(fd))
        return next_init(), nx.read(fd, buf, len);
    if (!card.pending)
        return fail(EAGAIN);
    if (len < sizeof e)
        return fail(EINVAL);
    sleep_until(card.pending_t);
    memset(&e, 0, sizeof e);
    e.base.type = DRM_EVENT_FLIP_COMPLETE;
    e.base.length = sizeof e;
    e.user_data = card.pending_data;
    t = card.pending_t;
    e.tv_sec = (uint32_t)t;
    e.tv_usec = (uint32_t)((t - floor(t)) * 1e6);
    e.sequence = ++card.flips;
    e.crtc_id = CRTC;
    card.pending = 0;
    memcpy(buf, &e, sizeof e);
    return (ssize_t)sizeof e;
}

/* glibc declares poll's array write-only (access attribute), which it is not: it is read
 * for the descriptors. */
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
int poll(struct pollfd *fds, nfds_t n, int timeout)
{
    double deadline;
    int fd0 = n == 1 && fds != NULL ? fds[0].fd : -1;
    if (!is_card(fd0)) {
        next_init();
        return nx.poll(fds, n, timeout);
    }
    deadline = timeout < 0 ? now_s() + 3600.0 : now_s() + 1e-3 * timeout;
    if (card.pending && card.pending_t < deadline)
        deadline = card.pending_t;
    sleep_until(deadline);
    fds[0].revents = card.pending && now_s() >= card.pending_t ? (short)(fds[0].events & POLLIN)
                                                               : 0;
    return fds[0].revents != 0;
}
