/*
 * DRM/KMS display (host/capture/drmdisplay.h). The order of calls follows the kernel's
 * modesetting documentation (Documentation/gpu/drm-kms.rst): resources, connector, encoder,
 * CRTC, dumb buffers, SETCRTC, then PAGE_FLIP with an event per picture.
 */
#include "host/capture/drmdisplay.h"
#include "host/capture/fbdisplay.h"
#include "host/util/atomic.h"
#include "host/util/sysio.h"

#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <time.h>
#include <unistd.h>

#include <drm.h>
#include <drm_mode.h>

/* saved_mode holds a struct drm_mode_modeinfo. */
typedef char eigcal_drm_mode_fits[sizeof(struct drm_mode_modeinfo) <= 68 ? 1 : -1];

#define MAX_CONNECTORS 32
#define MAX_ITEMS 64
#define FLIP_TIMEOUT_MS 1000

const char *eigcal_drmdisplay_type_name(uint32_t t)
{
    /* The kernel's drm_connector_enum_list, indexed by DRM_MODE_CONNECTOR_*. */
    static const char *const names[] = {
        "Unknown", "VGA", "DVI-I", "DVI-D", "DVI-A", "Composite", "SVIDEO", "LVDS",
        "Component", "DIN", "DP", "HDMI-A", "HDMI-B", "TV", "eDP", "Virtual", "DSI", "DPI",
        "Writeback", "SPI", "USB"};
    return t < sizeof names / sizeof names[0] ? names[t] : "Unknown";
}

static int is_master_error(int rc)
{
    return rc == -EACCES || rc == -EPERM;
}

/* One connector with up to MAX_ITEMS modes and encoders. */
struct conn {
    struct drm_mode_get_connector c;
    struct drm_mode_modeinfo modes[MAX_ITEMS];
    uint32_t encoders[MAX_ITEMS];
    char name[32];
};

/* GETCONNECTOR twice: the counts (this probes the outputs), then the arrays. */
static int get_connector(int fd, uint32_t id, struct conn *k)
{
    int rc, tries;
    for (tries = 0; tries < 4; tries++) {
        uint32_t nm, ne;
        memset(&k->c, 0, sizeof k->c);
        k->c.connector_id = id;
        if ((rc = eigcal_ioctl_retry(fd, DRM_IOCTL_MODE_GETCONNECTOR, &k->c)) != 0)
            return rc;
        nm = k->c.count_modes < MAX_ITEMS ? k->c.count_modes : MAX_ITEMS;
        ne = k->c.count_encoders < MAX_ITEMS ? k->c.count_encoders : MAX_ITEMS;
        memset(&k->c, 0, sizeof k->c);
        k->c.connector_id = id;
        k->c.count_modes = nm;
        k->c.count_encoders = ne;
        k->c.modes_ptr = (uint64_t)(uintptr_t)k->modes;
        k->c.encoders_ptr = (uint64_t)(uintptr_t)k->encoders;
        if ((rc = eigcal_ioctl_retry(fd, DRM_IOCTL_MODE_GETCONNECTOR, &k->c)) != 0)
            return rc;
        /* A hotplug between the calls can grow the lists: ask again. */
        if (k->c.count_modes <= nm && k->c.count_encoders <= ne)
            break;
    }
    if (k->c.count_modes > MAX_ITEMS)
        k->c.count_modes = MAX_ITEMS;
    if (k->c.count_encoders > MAX_ITEMS)
        k->c.count_encoders = MAX_ITEMS;
    snprintf(k->name, sizeof k->name, "%s-%u", eigcal_drmdisplay_type_name(k->c.connector_type),
             k->c.connector_type_id);
    return 0;
}

static const char *connection_name(uint32_t c)
{
    return c == 1 ? "connected" : c == 2 ? "disconnected" : "unknown";
}

/* The CRTC for connector k: the one its current encoder drives, else the first free one an
 * encoder of it can drive. 0 when none. */
static uint32_t pick_crtc(int fd, const struct conn *k, const uint32_t *crtcs, uint32_t ncrtcs)
{
    struct drm_mode_get_encoder e;
    uint32_t i, j;
    if (k->c.encoder_id != 0) {
        memset(&e, 0, sizeof e);
        e.encoder_id = k->c.encoder_id;
        if (eigcal_ioctl_retry(fd, DRM_IOCTL_MODE_GETENCODER, &e) == 0 && e.crtc_id != 0)
            return e.crtc_id;
    }
    for (i = 0; i < k->c.count_encoders; i++) {
        memset(&e, 0, sizeof e);
        e.encoder_id = k->encoders[i];
        if (eigcal_ioctl_retry(fd, DRM_IOCTL_MODE_GETENCODER, &e) != 0)
            continue;
        for (j = 0; j < ncrtcs && j < 32; j++)
            if (e.possible_crtcs & (1u << j))
                return crtcs[j];
    }
    return 0;
}

static void free_buffer(struct eigcal_drmdisplay *d, struct eigcal_drmdisplay_buffer *b)
{
    if (b->mem != NULL)
        munmap(b->mem, (size_t)b->size);
    b->mem = NULL;
    if (b->fb_id != 0)
        (void)eigcal_ioctl_retry(d->fd, DRM_IOCTL_MODE_RMFB, &b->fb_id);
    b->fb_id = 0;
    if (b->handle != 0) {
        struct drm_mode_destroy_dumb dd;
        memset(&dd, 0, sizeof dd);
        dd.handle = b->handle;
        (void)eigcal_ioctl_retry(d->fd, DRM_IOCTL_MODE_DESTROY_DUMB, &dd);
    }
    b->handle = 0;
}

/* A width x height XRGB8888 dumb buffer, framebuffer object and mapping, cleared black. */
static int make_buffer(struct eigcal_drmdisplay *d, struct eigcal_drmdisplay_buffer *b,
                       const char *path, char *err, size_t errlen)
{
    struct drm_mode_create_dumb cd;
    struct drm_mode_fb_cmd fc;
    struct drm_mode_map_dumb md;
    void *m;
    int rc;

    memset(&cd, 0, sizeof cd);
    cd.width = (uint32_t)d->width;
    cd.height = (uint32_t)d->height;
    cd.bpp = 32;
    if ((rc = eigcal_ioctl_retry(d->fd, DRM_IOCTL_MODE_CREATE_DUMB, &cd)) != 0) {
        eigcal_set_err(err, errlen, "%s: cannot create a %dx%d dumb buffer: %s", path, d->width,
                       d->height, strerror(-rc));
        return rc;
    }
    b->handle = cd.handle;
    b->pitch = cd.pitch;
    b->size = cd.size;
    memset(&fc, 0, sizeof fc);
    fc.width = cd.width;
    fc.height = cd.height;
    fc.pitch = cd.pitch;
    fc.bpp = 32;
    fc.depth = 24;
    fc.handle = cd.handle;
    if ((rc = eigcal_ioctl_retry(d->fd, DRM_IOCTL_MODE_ADDFB, &fc)) != 0) {
        eigcal_set_err(err, errlen, "%s: cannot add a framebuffer (XRGB8888): %s", path,
                       strerror(-rc));
        return rc;
    }
    b->fb_id = fc.fb_id;
    memset(&md, 0, sizeof md);
    md.handle = cd.handle;
    if ((rc = eigcal_ioctl_retry(d->fd, DRM_IOCTL_MODE_MAP_DUMB, &md)) != 0) {
        eigcal_set_err(err, errlen, "%s: cannot map a dumb buffer: %s", path, strerror(-rc));
        return rc;
    }
    m = mmap(NULL, (size_t)cd.size, PROT_READ | PROT_WRITE, MAP_SHARED, d->fd, (off_t)md.offset);
    if (m == MAP_FAILED) {
        rc = -errno;
        eigcal_set_err(err, errlen, "%s: mmap of a dumb buffer: %s", path, strerror(-rc));
        return rc;
    }
    b->mem = m;
    memset(b->mem, 0, (size_t)cd.size);
    return 0;
}

/* SETCRTC of our mode on fb_id (0: the previous state, as saved). */
static int set_crtc(struct eigcal_drmdisplay *d, uint32_t fb_id, const void *mode, int valid,
                    uint32_t x, uint32_t y)
{
    struct drm_mode_crtc c;
    uint32_t conn = d->connector_id;
    memset(&c, 0, sizeof c);
    c.crtc_id = d->crtc_id;
    c.fb_id = fb_id;
    c.x = x;
    c.y = y;
    if (valid && fb_id != 0) {
        c.set_connectors_ptr = (uint64_t)(uintptr_t)&conn;
        c.count_connectors = 1;
        memcpy(&c.mode, mode, sizeof c.mode);
        c.mode_valid = 1;
    }
    return eigcal_ioctl_retry(d->fd, DRM_IOCTL_MODE_SETCRTC, &c);
}

/* The connectors of the card as "HDMI-A-1 (id 42, connected), ..." into buf (k: scratch). */
static void list_connectors(int fd, const uint32_t *ids, uint32_t n, struct conn *k, char *buf,
                            size_t len)
{
    size_t used = 0;
    uint32_t i;
    buf[0] = '\0';
    for (i = 0; i < n && used + 1 < len; i++) {
        if (get_connector(fd, ids[i], k) != 0)
            continue;
        snprintf(buf + used, len - used, "%s%s (id %u, %s)", used ? ", " : "", k->name, ids[i],
                 connection_name(k->c.connection));
        used = strlen(buf);
    }
    if (buf[0] == '\0')
        snprintf(buf, len, "none");
}

static int find_connector(struct eigcal_drmdisplay *d, const char *path, const char *want,
                          struct conn *k, uint32_t *crtcs, uint32_t *ncrtcs, char *err,
                          size_t errlen)
{
    struct drm_mode_card_res res;
    uint32_t conns[MAX_CONNECTORS], encs[MAX_ITEMS], fbs[MAX_ITEMS], i;
    char list[1024];
    int rc;

    memset(&res, 0, sizeof res);
    if ((rc = eigcal_ioctl_retry(d->fd, DRM_IOCTL_MODE_GETRESOURCES, &res)) != 0) {
        eigcal_set_err(err, errlen, "%s has no modesetting resources (%s): a render-only "
                       "node? use the card that drives the screen", path, strerror(-rc));
        return rc;
    }
    res.count_connectors = res.count_connectors < MAX_CONNECTORS ? res.count_connectors
                                                                  : MAX_CONNECTORS;
    res.count_crtcs = res.count_crtcs < MAX_ITEMS ? res.count_crtcs : MAX_ITEMS;
    res.count_encoders = res.count_encoders < MAX_ITEMS ? res.count_encoders : MAX_ITEMS;
    res.count_fbs = res.count_fbs < MAX_ITEMS ? res.count_fbs : MAX_ITEMS;
    res.connector_id_ptr = (uint64_t)(uintptr_t)conns;
    res.crtc_id_ptr = (uint64_t)(uintptr_t)crtcs;
    res.encoder_id_ptr = (uint64_t)(uintptr_t)encs;
    res.fb_id_ptr = (uint64_t)(uintptr_t)fbs;
    if ((rc = eigcal_ioctl_retry(d->fd, DRM_IOCTL_MODE_GETRESOURCES, &res)) != 0) {
        eigcal_set_err(err, errlen, "%s: DRM_IOCTL_MODE_GETRESOURCES: %s", path, strerror(-rc));
        return rc;
    }
    *ncrtcs = res.count_crtcs < MAX_ITEMS ? res.count_crtcs : MAX_ITEMS;
    for (i = 0; i < res.count_connectors && i < MAX_CONNECTORS; i++) {
        char idtext[16];
        if (get_connector(d->fd, conns[i], k) != 0)
            continue;
        snprintf(idtext, sizeof idtext, "%u", conns[i]);
        if (want != NULL && strcmp(want, idtext) != 0 && strcmp(want, k->name) != 0)
            continue;
        if (want == NULL && (k->c.connection != 1 || k->c.count_modes == 0))
            continue;
        if (k->c.connection != 1 || k->c.count_modes == 0) {
            eigcal_set_err(err, errlen, "connector %s of %s is %s%s: plug the screen in there "
                           "or name another connector", k->name, path,
                           connection_name(k->c.connection),
                           k->c.connection == 1 ? " but offers no mode" : "");
            return -ENODEV;
        }
        return 0;
    }
    list_connectors(d->fd, conns, res.count_connectors < MAX_CONNECTORS ? res.count_connectors
                                                                        : MAX_CONNECTORS,
                    k, list, sizeof list);
    if (want != NULL)
        eigcal_set_err(err, errlen, "%s has no connector '%s'; it has: %s (give drm:%s:NAME "
                       "or drm:%s:ID)", path, want, list, path, path);
    else
        eigcal_set_err(err, errlen, "no screen is connected to %s (connectors: %s); plug one "
                       "in, or name a connector with drm:%s:NAME", path, list, path);
    return -ENODEV;
}

int eigcal_drmdisplay_open(struct eigcal_drmdisplay *d, const char *path, const char *connector,
                           char *err, size_t errlen)
{
    struct conn k; /* about 5 KB */
    struct drm_get_cap cap;
    struct drm_mode_crtc saved;
    uint32_t crtcs[MAX_ITEMS], ncrtcs = 0, i;
    const struct drm_mode_modeinfo *mode;
    int rc;

    memset(d, 0, sizeof *d);
    d->fd = eigcal_open_device(path, O_RDWR | O_CLOEXEC, err, errlen);
    if (d->fd < 0) {
        rc = d->fd;
        d->fd = -1;
        if (rc == -ENOENT)
            eigcal_set_err(err, errlen, "no DRM device %s (ls /dev/dri: is the display "
                           "driver loaded?)", path);
        else if (rc == -EACCES)
            eigcal_set_err(err, errlen, "cannot open %s: permission denied (add the user to "
                           "the video group, or run as root)", path);
        return rc;
    }
    memset(&cap, 0, sizeof cap);
    cap.capability = DRM_CAP_DUMB_BUFFER;
    if ((rc = eigcal_ioctl_retry(d->fd, DRM_IOCTL_GET_CAP, &cap)) != 0) {
        eigcal_set_err(err, errlen, "%s is not a DRM device: %s", path, strerror(-rc));
        goto fail;
    }
    if (cap.value == 0) {
        rc = -ENOTSUP;
        eigcal_set_err(err, errlen, "%s does not offer dumb buffers (a render-only GPU?); "
                       "use the card that drives the screen", path);
        goto fail;
    }
    if ((rc = eigcal_ioctl_retry(d->fd, DRM_IOCTL_SET_MASTER, NULL)) != 0) {
        eigcal_set_err(err, errlen, "cannot become DRM master of %s (%s): another program "
                       "(a compositor, X server or login screen) drives it; stop it or run "
                       "from a text console (Ctrl-Alt-F3) with no graphical session", path,
                       strerror(-rc));
        goto fail;
    }
    if ((rc = find_connector(d, path, connector, &k, crtcs, &ncrtcs, err, errlen)) != 0)
        goto fail;
    mode = &k.modes[0];
    for (i = 0; i < k.c.count_modes; i++)
        if (k.modes[i].type & DRM_MODE_TYPE_PREFERRED) {
            mode = &k.modes[i];
            break;
        }
    d->connector_id = k.c.connector_id;
    snprintf(d->connector, sizeof d->connector, "%s", k.name);
    d->width = mode->hdisplay;
    d->height = mode->vdisplay;
    d->refresh = mode->vrefresh;
    d->crtc_id = pick_crtc(d->fd, &k, crtcs, ncrtcs);
    if (d->crtc_id == 0) {
        rc = -ENODEV;
        eigcal_set_err(err, errlen, "%s: no CRTC can drive connector %s", path, k.name);
        goto fail;
    }
    memset(&saved, 0, sizeof saved);
    saved.crtc_id = d->crtc_id;
    if (eigcal_ioctl_retry(d->fd, DRM_IOCTL_MODE_GETCRTC, &saved) == 0) {
        d->saved_fb = saved.fb_id;
        d->saved_x = saved.x;
        d->saved_y = saved.y;
        d->saved_mode_valid = saved.mode_valid != 0;
        memcpy(d->saved_mode, &saved.mode, sizeof saved.mode);
    }
    for (i = 0; i < 2; i++)
        if ((rc = make_buffer(d, &d->buf[i], path, err, errlen)) != 0)
            goto fail;
    if ((rc = set_crtc(d, d->buf[0].fb_id, mode, 1, 0, 0)) != 0) {
        eigcal_set_err(err, errlen, "%s: cannot set %dx%d on %s: %s", path, d->width,
                       d->height, k.name, strerror(-rc));
        goto fail;
    }
    d->mode_set = 1;
    d->front = 0;
    return 0;
fail:
    eigcal_drmdisplay_close(d);
    return rc;
}

/* Read events until the flip-complete one for seq: 0, -ETIMEDOUT or -errno. */
static int wait_flip(struct eigcal_drmdisplay *d, uint64_t seq)
{
    struct timespec t0, t1;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    for (;;) {
        unsigned char ev[1024];
        struct pollfd p;
        ssize_t n, off = 0;
        long left;
        int r;
        clock_gettime(CLOCK_MONOTONIC, &t1);
        left = FLIP_TIMEOUT_MS - (long)((t1.tv_sec - t0.tv_sec) * 1000 +
                                        (t1.tv_nsec - t0.tv_nsec) / 1000000);
        if (left <= 0)
            return -ETIMEDOUT;
        p.fd = d->fd;
        p.events = POLLIN;
        p.revents = 0;
        r = poll(&p, 1, (int)left);
        if (r < 0 && errno == EINTR)
            continue;
        if (r < 0)
            return -errno;
        if (r == 0 || !(p.revents & POLLIN))
            continue;
        n = read(d->fd, ev, sizeof ev);
        if (n < 0 && (errno == EINTR || errno == EAGAIN))
            continue;
        if (n < 0)
            return -errno;
        /* A read returns whole events, each starting with struct drm_event. */
        while (off + (ssize_t)sizeof(struct drm_event) <= n) {
            struct drm_event e;
            memcpy(&e, ev + off, sizeof e);
            if (e.length < sizeof e || off + (ssize_t)e.length > n)
                break;
            if (e.type == DRM_EVENT_FLIP_COMPLETE && e.length >= sizeof(struct drm_event_vblank)) {
                struct drm_event_vblank vb;
                memcpy(&vb, ev + off, sizeof vb);
                if (vb.user_data == seq)
                    return 0;
            }
            off += (ssize_t)e.length;
        }
    }
}

int eigcal_drmdisplay_show(struct eigcal_drmdisplay *d, const struct eigcal_img8 *pic)
{
    struct eigcal_drmdisplay_buffer *b;
    struct eigcal_fbdisplay view;
    struct drm_mode_crtc_page_flip f;
    int back, rc;

    if (d == NULL || d->fd < 0 || pic == NULL || pic->data == NULL || pic->channels != 1)
        return -EINVAL;
    back = 1 - d->front;
    b = &d->buf[back];
    /* The dumb buffer seen as a 32-bit XRGB framebuffer, drawn as fbdev is. */
    memset(&view, 0, sizeof view);
    view.fd = -1;
    view.mem = b->mem;
    view.memlen = (size_t)b->size;
    view.xres = d->width;
    view.yres = d->height;
    view.bpp = 32;
    view.line_length = b->pitch;
    view.red_off = 16;
    view.green_off = 8;
    view.red_len = view.green_len = view.blue_len = 8;
    eigcal_fbdisplay_draw(&view, pic);
    memset(&f, 0, sizeof f);
    f.crtc_id = d->crtc_id;
    f.fb_id = b->fb_id;
    f.flags = DRM_MODE_PAGE_FLIP_EVENT;
    f.user_data = (uint64_t)d->flips + 1u;
    rc = eigcal_ioctl_retry(d->fd, DRM_IOCTL_MODE_PAGE_FLIP, &f);
    if (rc == 0)
        rc = wait_flip(d, f.user_data);
    if (is_master_error(rc))
        d->lost_master = 1;
    if (rc != 0)
        return rc;
    d->flips++;
    d->front = back;
    return 0;
}

void eigcal_drmdisplay_close(struct eigcal_drmdisplay *d)
{
    int i;
    if (d == NULL || d->fd < 0)
        return;
    if (d->mode_set)
        (void)set_crtc(d, d->saved_fb, d->saved_mode, d->saved_mode_valid, d->saved_x,
                       d->saved_y);
    d->mode_set = 0;
    for (i = 0; i < 2; i++)
        free_buffer(d, &d->buf[i]);
    (void)eigcal_ioctl_retry(d->fd, DRM_IOCTL_DROP_MASTER, NULL);
    close(d->fd);
    d->fd = -1;
}
