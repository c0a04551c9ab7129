#include "host/capture/fbdisplay.h"
#include "host/util/sysio.h"
#include "host/util/atomic.h"

#include <errno.h>
#include <fcntl.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <unistd.h>

#include <linux/fb.h>


int eigcal_fbdisplay_open(struct eigcal_fbdisplay *fb, const char *path, char *err,
                          size_t errlen)
{
    struct fb_var_screeninfo v;
    struct fb_fix_screeninfo f;
    size_t need;
    int rc;
    void *m;

    memset(fb, 0, sizeof *fb);
    fb->fd = eigcal_open_device(path, O_RDWR, err, errlen);
    if (fb->fd < 0) {
        rc = fb->fd;
        fb->fd = -1;
        return rc;
    }
    memset(&v, 0, sizeof v);
    memset(&f, 0, sizeof f);
    if ((rc = eigcal_ioctl_retry(fb->fd, FBIOGET_VSCREENINFO, &v)) != 0 ||
        (rc = eigcal_ioctl_retry(fb->fd, FBIOGET_FSCREENINFO, &f)) != 0) {
        eigcal_set_err(err, errlen, "%s is not a framebuffer device: %s", path, strerror(-rc));
        goto fail;
    }
    fb->xres = (int)v.xres;
    fb->yres = (int)v.yres;
    fb->xres_virtual = (int)v.xres_virtual;
    fb->yres_virtual = (int)v.yres_virtual;
    fb->xoffset = (int)v.xoffset;
    fb->yoffset = (int)v.yoffset;
    fb->bpp = (int)v.bits_per_pixel;
    fb->grayscale = v.grayscale == 1;
    fb->line_length = f.line_length;
    fb->red_off = (int)v.red.offset;
    fb->red_len = (int)v.red.length;
    fb->green_off = (int)v.green.offset;
    fb->green_len = (int)v.green.length;
    fb->blue_off = (int)v.blue.offset;
    fb->blue_len = (int)v.blue.length;
    if (fb->bpp != 8 && fb->bpp != 16 && fb->bpp != 24 && fb->bpp != 32) {
        rc = -ENOTSUP;
        eigcal_set_err(err, errlen, "%s has %d bits per pixel; eigcal draws 8 (grey), 16, 24 or 32",
                       path, fb->bpp);
        goto fail;
    }
    if (fb->bpp == 8 ? !(fb->grayscale || f.visual == FB_VISUAL_STATIC_PSEUDOCOLOR)
                     : f.visual != FB_VISUAL_TRUECOLOR && f.visual != FB_VISUAL_DIRECTCOLOR) {
        rc = -ENOTSUP;
        eigcal_set_err(err, errlen,
                       "%s is not a true-colour framebuffer (visual %u); set a 16, 24 or "
                       "32 bit mode with fbset", path, f.visual);
        goto fail;
    }
    if (fb->xres <= 0 || fb->yres <= 0 ||
        fb->xoffset + fb->xres > (fb->xres_virtual > 0 ? fb->xres_virtual : fb->xres) ||
        fb->line_length < (size_t)fb->xres * (size_t)(fb->bpp / 8)) {
        rc = -EINVAL;
        eigcal_set_err(err, errlen,
                       "%s reports an inconsistent geometry (%dx%d at +%d+%d, line %zu bytes)",
                       path, fb->xres, fb->yres, fb->xoffset, fb->yoffset, fb->line_length);
        goto fail;
    }
    need = fb->line_length * (size_t)(fb->yoffset + fb->yres);
    fb->memlen = f.smem_len;
    if (fb->memlen < need) {
        rc = -EINVAL;
        eigcal_set_err(err, errlen,
                       "%s: framebuffer memory (%zu bytes) smaller than the visible area "
                       "needs (%zu)", path, fb->memlen, need);
        goto fail;
    }
    m = mmap(NULL, fb->memlen, PROT_READ | PROT_WRITE, MAP_SHARED, fb->fd, 0);
    if (m == MAP_FAILED) {
        rc = -errno;
        eigcal_set_err(err, errlen, "%s: mmap: %s", path, strerror(-rc));
        goto fail;
    }
    fb->mem = m;
    return 0;
fail:
    close(fb->fd);
    fb->fd = -1;
    return rc;
}

/* v (8 bits) scaled into a field of len bits at off. */
static uint32_t field(unsigned v, int off, int len)
{
    if (len <= 0 || len > 16 || off < 0 || off + len > 32)
        return 0;
    return (uint32_t)(((v * ((1u << len) - 1u)) + 127u) / 255u) << off;
}

uint32_t eigcal_fbdisplay_pack(const struct eigcal_fbdisplay *fb, unsigned v)
{
    if (v > 255)
        v = 255;
    if (fb->bpp == 8)
        return v;
    if (fb->grayscale)
        return field(v, 0, fb->bpp > 16 ? 8 : fb->bpp);
    return field(v, fb->red_off, fb->red_len) | field(v, fb->green_off, fb->green_len) |
           field(v, fb->blue_off, fb->blue_len);
}

void eigcal_fbdisplay_draw(const struct eigcal_fbdisplay *fb, const struct eigcal_img8 *pic)
{
    uint32_t lut[256];
    int x, y, dx, dy, Bpp;
    unsigned i;

    for (i = 0; i < 256; i++)
        lut[i] = eigcal_fbdisplay_pack(fb, i);
    Bpp = fb->bpp / 8;
    dx = (pic->width - fb->xres) / 2;
    dy = (pic->height - fb->yres) / 2;
    for (y = 0; y < fb->yres; y++) {
        unsigned char *row = fb->mem + (size_t)(y + fb->yoffset) * fb->line_length +
                             (size_t)fb->xoffset * (size_t)Bpp;
        int sy = y + dy;
        const unsigned char *src =
            sy >= 0 && sy < pic->height ? pic->data + (size_t)sy * pic->stride : NULL;
        for (x = 0; x < fb->xres; x++) {
            int sx = x + dx;
            uint32_t p = lut[src != NULL && sx >= 0 && sx < pic->width ? src[sx] : 0];
            unsigned char *o = row + (size_t)x * (size_t)Bpp;
            /* Framebuffer pixels are in the CPU's byte order. Write byte by byte (little
             * endian, every fbdev platform eigcal runs on) so 24-bit pixels need no
             * unaligned stores. */
            switch (Bpp) {
            case 4: o[3] = (unsigned char)(p >> 24); /* fall through */
            case 3: o[2] = (unsigned char)(p >> 16); /* fall through */
            case 2: o[1] = (unsigned char)(p >> 8);  /* fall through */
            default: o[0] = (unsigned char)p;
            }
        }
    }
}

int eigcal_fbdisplay_show(struct eigcal_fbdisplay *fb, const struct eigcal_img8 *pic)
{
    struct fb_var_screeninfo v;
    if (fb == NULL || fb->mem == NULL || pic == NULL || pic->data == NULL || pic->channels != 1)
        return -EINVAL;
    eigcal_fbdisplay_draw(fb, pic);
    memset(&v, 0, sizeof v);
    if (eigcal_ioctl_retry(fb->fd, FBIOGET_VSCREENINFO, &v) == 0) {
        v.xoffset = (uint32_t)fb->xoffset;
        v.yoffset = (uint32_t)fb->yoffset;
        (void)eigcal_ioctl_retry(fb->fd, FBIOPAN_DISPLAY, &v);
    }
    return 0;
}

void eigcal_fbdisplay_close(struct eigcal_fbdisplay *fb)
{
    if (fb == NULL || fb->fd < 0)
        return;
    if (fb->mem != NULL)
        munmap(fb->mem, fb->memlen);
    fb->mem = NULL;
    close(fb->fd);
    fb->fd = -1;
}
