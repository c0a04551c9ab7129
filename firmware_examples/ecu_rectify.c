/*
 * ecu_rectify: the hosted example for a Linux ECU. Reads raw 8-bit frames (grey or the Y
 * plane, the calibrated size, back to back) on stdin and writes the rectified view of each
 * on stdout, with the tables of the generated header lut_cam.h compiled in:
 *
 *   v4l2-ctl ... --stream-to=- | ecu_rectify --view left | your-consumer
 *   ecu_rectify --pattern 3 > frames.raw        the firmware example's test frame, 3 times
 *
 * At the end it prints the frame count and the FNV-1a 64 of everything it wrote on stderr
 * (the firmware prints the same checksum for one pattern frame). Exit status: 0 at the end
 * of input on a frame boundary, 1 for a truncated frame or an I/O error, 2 usage error.
 */
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "eigcal/remap.h"
#include "lut_cam.h"

#include "frame.h"

#define PROG "ecu_rectify"

static void usage(FILE *out)
{
    fprintf(out,
            "Usage: " PROG " [--view NAME] [--fill V] < FRAMES > RECTIFIED\n"
            "       " PROG " --pattern N > FRAMES\n"
            "Rectify raw 8-bit %dx%d frames from stdin to stdout with the compiled-in eigcal\n"
            "remap tables (views:", cam_views[0]->src_width, cam_views[0]->src_height);
    {
        int i;
        for (i = 0; i < cam_NVIEWS; i++) fprintf(out, " %s", cam_views[i]->name);
    }
    fprintf(out, "; default %s).\n"
            "  --view NAME   the view to produce\n"
            "  --fill V      grey level of pixels outside the lens's field (0..255, default 0)\n"
            "  --pattern N   write N copies of the firmware example's test frame and exit\n"
            "Exit status: 0 success, 1 truncated frame or I/O error, 2 usage error.\n",
            cam_views[0]->name);
}

/* Read exactly len bytes; returns len, 0 at a clean end of input, or -1 (errno, or EIO for a
 * partial frame). */
static long read_full(int fd, uint8_t *buf, size_t len)
{
    size_t got = 0;
    while (got < len) {
        ssize_t n = read(fd, buf + got, len - got);
        if (n < 0 && errno == EINTR) continue;
        if (n < 0) return -1;
        if (n == 0) {
            if (got == 0) return 0;
            errno = EIO;
            return -1;
        }
        got += (size_t)n;
    }
    return (long)got;
}

static int write_full(int fd, const uint8_t *buf, size_t len)
{
    while (len > 0) {
        ssize_t n = write(fd, buf, len);
        if (n < 0 && errno == EINTR) continue;
        if (n < 0) return -errno;
        buf += n;
        len -= (size_t)n;
    }
    return 0;
}

static const struct eigcal_remap_table *table_of(const char *name)
{
    static const struct eigcal_remap_table *const tables[cam_NVIEWS] = { &cam_front_table,
                                                                         &cam_left_table };
    int i;
    for (i = 0; i < cam_NVIEWS; i++)
        if (strcmp(cam_views[i]->name, name) == 0) return tables[i];
    return NULL;
}

int main(int argc, char **argv)
{
    const char *view = cam_views[0]->name;
    const struct eigcal_remap_table *t;
    struct eigcal_image8 src, dst;
    uint8_t *in, *out;
    size_t in_bytes, out_bytes;
    uint64_t h = FW_FNV_OFFSET;
    long frames = 0, pattern = -1, fill = 0;
    char hex[17];
    int i, rc;

    for (i = 1; i < argc; i++) {
        const char *v = i + 1 < argc ? argv[i + 1] : NULL;
        char *end;
        if (strcmp(argv[i], "-h") == 0 || strcmp(argv[i], "--help") == 0) {
            usage(stdout);
            return 0;
        } else if (strcmp(argv[i], "--view") == 0 && v) {
            view = v;
            i++;
        } else if (strcmp(argv[i], "--fill") == 0 && v) {
            fill = strtol(v, &end, 10);
            if (*end || fill < 0 || fill > 255) {
                fprintf(stderr, PROG ": error: --fill must be 0..255: %s\n", v);
                return 2;
            }
            i++;
        } else if (strcmp(argv[i], "--pattern") == 0 && v) {
            pattern = strtol(v, &end, 10);
            if (*end || pattern < 1) {
                fprintf(stderr, PROG ": error: --pattern needs a frame count >= 1: %s\n", v);
                return 2;
            }
            i++;
        } else {
            fprintf(stderr, PROG ": error: unknown or incomplete option: %s\nTry '" PROG
                    " --help'.\n", argv[i]);
            return 2;
        }
    }
    t = table_of(view);
    if (!t) {
        fprintf(stderr, PROG ": error: no view named %s in the tables; see --help\n", view);
        return 2;
    }
    in_bytes = (size_t)t->src_width * (size_t)t->src_height;
    out_bytes = (size_t)t->width * (size_t)t->height;
    in = malloc(in_bytes);
    out = malloc(out_bytes);
    if (!in || !out) {
        fprintf(stderr, PROG ": error: out of memory\n");
        return 1;
    }
    if (pattern > 0) {
        fw_pattern_fill(in, t->src_width, t->src_height);
        for (frames = 0; frames < pattern; frames++)
            if ((rc = write_full(1, in, in_bytes)) != 0) {
                fprintf(stderr, PROG ": error: writing stdout: %s\n", strerror(-rc));
                return 1;
            }
        free(in);
        free(out);
        return 0;
    }

    src.width = t->src_width;
    src.height = t->src_height;
    src.channels = 1;
    src.stride = t->src_width;
    src.data = in;
    dst.width = t->width;
    dst.height = t->height;
    dst.channels = 1;
    dst.stride = t->width;
    dst.data = out;
    for (;;) {
        long n = read_full(0, in, in_bytes);
        if (n == 0) break;
        if (n < 0) {
            fprintf(stderr, PROG ": error: reading frame %ld from stdin: %s (frames are "
                    "%dx%d, 8 bits)\n", frames + 1, strerror(errno), t->src_width,
                    t->src_height);
            return 1;
        }
        rc = eigcal_remap_u8(t, &src, &dst, 0, 0, EIGCAL_PLANE_FULL, (uint8_t)fill);
        if (rc != EIGCAL_OK) {
            fprintf(stderr, PROG ": error: remap failed: %s\n", eigcal_strerror(rc));
            return 1;
        }
        h = fw_fnv1a64(h, out, out_bytes);
        if ((rc = write_full(1, out, out_bytes)) != 0) {
            fprintf(stderr, PROG ": error: writing stdout: %s\n", strerror(-rc));
            return 1;
        }
        frames++;
    }
    fw_hex64(h, hex);
    fprintf(stderr, PROG ": %ld frames, view %s %dx%d, output fnv1a64 0x%s\n", frames, view,
            t->width, t->height, hex);
    free(in);
    free(out);
    return 0;
}
