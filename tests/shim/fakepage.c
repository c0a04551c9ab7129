/*
 * tests/shim/fakepage.c: an LD_PRELOAD shim, loaded after libfakecam.so, by which the fake
 * camera films what eigcal-capture's browser page reports it painted:
 *
 *   LD_PRELOAD="build/tests/libfakecam.so build/tests/libfakepage.so" eigcal-capture \
 *       --display http:127.0.0.1:0 ...      (and a browser opening the printed URL)
 *
 * It watches the bytes the program receives on sockets (recv) and, when a complete
 * "POST .../next?...&w=W&h=H&...&painted=N" request (N > 0) has arrived with its W*H bytes
 * of canvas read-back (host/capture/httpdisplay.h), puts exactly that read-back on the fake
 * screen (eigcal_fakecam_page_show of libfakecam.so) at that moment. So the camera sees
 * what the browser holds on its canvas, not what the server meant to send; the server's
 * own check (read-back equal to the picture) and the capture's content check on the
 * camera's frames then run as they would with a real screen. Nothing else is changed: the
 * bytes are passed through untouched.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <time.h>
#include <unistd.h>

#define MAXFD 256

static ssize_t (*real_recv)(int, void *, size_t, int);
static int (*real_close)(int);
static void (*screen_show)(double, const unsigned char *, int, int);

/* The bytes of each socket not yet parsed into a complete request. */
static struct stream {
    unsigned char *b;
    size_t len, cap;
} streams[MAXFD];

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* The number after key= in the request target t, or -1. */
static long target_num(const char *t, size_t tlen, const char *key)
{
    size_t k = strlen(key), i;
    for (i = 0; i + k + 1 < tlen; i++)
        if ((t[i] == '?' || t[i] == '&') && strncmp(t + i + 1, key, k) == 0 && t[i + 1 + k] == '=')
            return strtol(t + i + 2 + k, NULL, 10);
    return -1;
}

/* Take the complete requests off s; a report with its read-back goes on the screen. */
static void parse(struct stream *s)
{
    for (;;) {
        unsigned char *end = NULL;
        size_t i, hlen, clen = 0, tlen;
        const char *line, *sp, *p;
        long w, h, painted;
        for (i = 0; i + 3 < s->len; i++)
            if (memcmp(s->b + i, "\r\n\r\n", 4) == 0) {
                end = s->b + i;
                break;
            }
        if (end == NULL)
            return;
        hlen = (size_t)(end - s->b) + 4;
        *end = '\0'; /* the header is consumed below; the body follows untouched */
        line = (const char *)s->b;
        for (p = strchr(line, '\n'); p != NULL; p = strchr(p + 1, '\n'))
            if (strncasecmp(p + 1, "content-length:", 15) == 0)
                clen = (size_t)strtoull(p + 16, NULL, 10);
        if (s->len < hlen + clen) {
            *end = '\r';
            return;
        }
        sp = strchr(line, ' ');
        tlen = sp != NULL ? strcspn(sp + 1, " \r\n") : 0;
        if (sp != NULL && strncmp(line, "POST ", 5) == 0 &&
            memmem(sp + 1, tlen, "/next?", 6) != NULL) {
            w = target_num(sp + 1, tlen, "w");
            h = target_num(sp + 1, tlen, "h");
            painted = target_num(sp + 1, tlen, "painted");
            if (painted > 0 && w > 0 && h > 0 && clen == (size_t)w * (size_t)h &&
                screen_show != NULL)
                screen_show(now_s(), s->b + hlen, (int)w, (int)h);
        }
        memmove(s->b, s->b + hlen + clen, s->len - hlen - clen);
        s->len -= hlen + clen;
    }
}

/* A connection closed before its end was read: a new one may get its number and starts
 * with an empty stream. (libfakecam.so's close passes other descriptors on to this one.) */
int close(int fd)
{
    if (real_close == NULL) {
        void *p = dlsym(RTLD_NEXT, "close");
        memcpy(&real_close, &p, sizeof p);
    }
    if (fd >= 0 && fd < MAXFD)
        streams[fd].len = 0;
    return real_close(fd);
}

ssize_t recv(int fd, void *buf, size_t len, int flags)
{
    struct stat sb;
    struct stream *s;
    ssize_t n;
    if (real_recv == NULL) {
        void *p = dlsym(RTLD_NEXT, "recv");
        memcpy(&real_recv, &p, sizeof p);
        p = dlsym(RTLD_DEFAULT, "eigcal_fakecam_page_show");
        memcpy(&screen_show, &p, sizeof p);
    }
    n = real_recv(fd, buf, len, flags);
    if (fd < 0 || fd >= MAXFD || (flags & MSG_PEEK) || fstat(fd, &sb) != 0 ||
        !S_ISSOCK(sb.st_mode))
        return n;
    s = &streams[fd];
    if (n <= 0) {
        if (n == 0 || (n < 0 && flags == 0))
            s->len = 0; /* the connection ended: a new one may get this number */
        return n;
    }
    if (s->len + (size_t)n > s->cap) {
        size_t cap = (s->len + (size_t)n) * 2;
        unsigned char *p = realloc(s->b, cap);
        if (p == NULL) {
            s->len = 0;
            return n;
        }
        s->b = p;
        s->cap = cap;
    }
    memcpy(s->b + s->len, buf, (size_t)n);
    s->len += (size_t)n;
    parse(s);
    return n;
}
