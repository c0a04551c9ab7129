/*
 * host/capture/httpdisplay.h: the patterns on any screen with a browser (--display
 * http:ADDR:PORT). eigcal-capture serves one page over HTTP/1.1 (POSIX sockets, no server
 * library) that a browser on the screen opens; the page shows each pattern full screen,
 * pixel for pixel, and says when it has been painted.
 *
 *   struct eigcal_httpdisplay h;
 *   char err[512];
 *   if (eigcal_httpdisplay_open(&h, "0.0.0.0", "8080", err, sizeof err) != 0) ...
 *   printf("open %s\n", h.url);                  (the URL with its token)
 *   if (eigcal_httpdisplay_wait_page(&h, 60.0, err, sizeof err) != 0) ...
 *   eigcal_capture_display_http(&disp, &h);       (h.screen_w x h.screen_h patterns)
 *   ... eigcal_capture_run(...) ...
 *   eigcal_httpdisplay_close(&h);
 *
 * The protocol (one page, two more endpoints, all under /TOKEN/; anything else gets 403):
 *   GET  /TOKEN/                     the page (inline HTML and JavaScript)
 *   POST /TOKEN/next?pid=P&w=W&h=H&dpr=R&painted=N   a long poll: the page (instance P,
 *        a canvas of W x H device pixels) asks for its next pattern; after painting
 *        pattern N (and two requestAnimationFrame callbacks: the frame with it has been
 *        presented) the body is the canvas read back (W*H grey bytes). The answer is
 *        {"cmd":"show","id":N,"w":..,"h":..} or {"cmd":"bye"} (another page took over).
 *   GET  /TOKEN/picture?id=N         pattern N, w*h grey bytes, drawn by the page with
 *        putImageData 1:1 on a canvas of the CSS size times devicePixelRatio (centred;
 *        black around it when the page is not the pattern's size).
 * show() returns when the page has reported pattern N painted and its read-back equals
 * the picture (a browser that alters pixels, e.g. fingerprinting protection, is an
 * error); the caller then waits for the camera to see it, as with the other displays.
 *
 * The token is 128 bits from /dev/urandom. The socket is bound to the address given only.
 * One page shows the patterns at a time: the newest to connect; a page closed or reloaded
 * while a pattern was on it makes lost() (and the next show()) say so, and the capture
 * takes the position again once a page is back.
 *
 * Single-threaded: the server runs inside show(), lost() and wait_page(). Functions
 * returning int give 0, EIGCAL_CAPTURE_STOP (stop() said so), EIGCAL_CAPTURE_RETRY or
 * -errno; a failure has sent an EIGCAL_CAPTURE_ERROR message (or filled err).
 */
#ifndef EIGCAL_HOST_HTTPDISPLAY_H
#define EIGCAL_HOST_HTTPDISPLAY_H

#include <stddef.h>
#include "host/capture/capture.h"

#define EIGCAL_HTTP_MAXCONN 16

struct eigcal_http_conn {
    int fd;                 /* -1: free */
    unsigned char *in;      /* bytes received, not yet handled */
    size_t inlen, incap;
    int waiting;            /* holds a /next request not answered yet */
    char pid[24];           /* the page instance of that request */
};

struct eigcal_httpdisplay {
    int lfd;                    /* the listening socket, -1 when closed */
    char token[33];             /* 32 hex digits */
    char url[400];              /* http://HOST:PORT/TOKEN/ */
    struct eigcal_http_conn conn[EIGCAL_HTTP_MAXCONN];
    /* The page showing the patterns. */
    char pid[24];               /* "" when none */
    int page_w, page_h;         /* its canvas, device pixels */
    double dpr;
    int page_painted;           /* it has painted a pattern: losing it loses the picture */
    int gone;                   /* the page with the last pattern went away (not yet said) */
    double orphan_t;            /* when its long poll ended (0: it has one) */
    /* The pattern. */
    int screen_w, screen_h;     /* the size patterns are drawn at (the page's when it connected) */
    unsigned char *pic;         /* screen_w * screen_h grey */
    unsigned id, painted_id;    /* the pattern shown, and reported painted */
    char sent_pid[24];          /* the page it was sent to */
    long mismatch;              /* pixels of the last read-back that differ, -1: none yet */
    int wait_failed;            /* a wait for a page timed out: later shows fail at once */
    long refused;               /* requests refused for a missing token */
    double wait;                /* s to wait for a page in show() (60) */
    double paint_timeout;       /* s for a connected page to report painting (10) */
    /* The caller's side (may be NULL): messages (ev->message) and Ctrl-C
     * (ev->stop_requested). */
    const struct eigcal_capture_events *ev;
};

/* Listen on addr:port (numeric or a name; port "0": any free one). err says what is wrong:
 * a bad address, one that is not this machine's, a port in use or not allowed. */
int eigcal_httpdisplay_open(struct eigcal_httpdisplay *h, const char *addr, const char *port,
                            char *err, size_t errlen);

/* Serve until a page connects (and fill screen_w, screen_h from its canvas), at most
 * timeout s: -ETIMEDOUT with err telling the user to open h->url. */
int eigcal_httpdisplay_wait_page(struct eigcal_httpdisplay *h, double timeout, char *err,
                                 size_t errlen);

/* Serve for at most timeout_ms (0: only what is pending); 0 or -errno (-EINTR: a
 * signal). */
int eigcal_httpdisplay_serve(struct eigcal_httpdisplay *h, int timeout_ms);

/* Show pic (grey, screen_w x screen_h) on the page and return once it is painted.
 * EIGCAL_CAPTURE_RETRY: the page that had the previous pattern went away since (a page is
 * back, nothing shown). */
int eigcal_httpdisplay_show(struct eigcal_httpdisplay *h, const struct eigcal_img8 *pic);

/* Serve what is pending without blocking; 1 once when the page with the last pattern went
 * away (closed, reloaded, superseded), else 0. */
int eigcal_httpdisplay_lost(struct eigcal_httpdisplay *h);

/* Close the sockets and free the picture. Safe on a closed h. */
void eigcal_httpdisplay_close(struct eigcal_httpdisplay *h);

/* h (opened, a page seen) as the screen of a capture run. */
void eigcal_capture_display_http(struct eigcal_capture_display *d, struct eigcal_httpdisplay *h);

#endif
