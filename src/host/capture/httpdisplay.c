/*
 * The browser display (host/capture/httpdisplay.h): a small HTTP/1.1 server on POSIX
 * sockets, serving one page that paints the patterns the capture sends.
 *
 * Why the server sends pictures rather than stripe parameters: the one renderer
 * (host/synth/pattern.h) then draws every display's patterns, anti-aliasing included, and
 * the page only copies bytes (putImageData, exact in an sRGB canvas), so a browser cannot
 * draw them differently. Why the page sends its canvas back: show() can check that the
 * browser holds the picture pixel for pixel, and the fake camera of the tests
 * (tests/shim/fakepage.c) films exactly what the page reports it painted.
 */
#include "host/capture/httpdisplay.h"

#include "host/util/atomic.h"

#include <errno.h>
#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <poll.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <sys/types.h>
#include <time.h>
#include <unistd.h>

#define HEADER_MAX 8192
#define BODY_MAX ((size_t)64 << 20)

/* The page. Kept in one string: the server serves no other file. */
static const char page_html[] =
    "<!doctype html>\n<html><head><meta charset=\"utf-8\">"
    "<meta name=\"viewport\" content=\"width=device-width,initial-scale=1\">"
    "<link rel=\"icon\" href=\"data:,\"><title>eigcal-capture</title>\n<style>"
    "html,body{margin:0;height:100%;overflow:hidden;background:#000}"
    "canvas{position:fixed;left:0;top:0;width:100vw;height:100vh;cursor:none}"
    "#m{position:fixed;left:1em;top:1em;color:#999;font:18px sans-serif;white-space:pre}"
    "</style></head>\n<body><canvas id=\"c\"></canvas><div id=\"m\">eigcal-capture: "
    "connecting</div>\n<script>\n\"use strict\";\n"
    "const cv=document.getElementById('c'),ctx=cv.getContext('2d',{alpha:false}),"
    "m=document.getElementById('m');\n"
    "const pid=Array.from(crypto.getRandomValues(new Uint8Array(8)),"
    "b=>b.toString(16).padStart(2,'0')).join('');\n"
    "const base=location.pathname.replace(/\\/+$/,'');\n"
    "let dw=0,dh=0,pic=null,pw=0,ph=0,ctl=null;\n"
    /* The canvas in device pixels: the exact box when the browser gives it, else the CSS
     * size times devicePixelRatio. */
    "function setSize(w,h){w=Math.max(1,w|0);h=Math.max(1,h|0);"
    "if(w===dw&&h===dh)return;dw=w;dh=h;cv.width=w;cv.height=h;draw();if(ctl)ctl.abort();}\n"
    "setSize(Math.round(cv.clientWidth*devicePixelRatio),"
    "Math.round(cv.clientHeight*devicePixelRatio));\n"
    "try{new ResizeObserver(e=>{const b=e[0].devicePixelContentBoxSize;"
    "if(b)setSize(b[0].inlineSize,b[0].blockSize);else setSize(Math.round(e[0]."
    "contentRect.width*devicePixelRatio),Math.round(e[0].contentRect.height*"
    "devicePixelRatio));}).observe(cv,{box:'device-pixel-content-box'});}catch(e){"
    "addEventListener('resize',()=>setSize(Math.round(cv.clientWidth*devicePixelRatio),"
    "Math.round(cv.clientHeight*devicePixelRatio)));}\n"
    "function say(t){m.textContent=t;m.style.display=t?'':'none';}\n"
    /* Centred as the framebuffer display centres a picture of another size. */
    "function draw(){ctx.fillStyle='#000';ctx.fillRect(0,0,dw,dh);if(!pic)return;"
    "const im=ctx.createImageData(pw,ph),d=im.data;"
    "for(let i=0,j=0;i<pw*ph;i++,j+=4){d[j]=d[j+1]=d[j+2]=pic[i];d[j+3]=255;}"
    "ctx.putImageData(im,-Math.trunc((pw-dw)/2),-Math.trunc((ph-dh)/2));}\n"
    "function readBack(){const d=ctx.getImageData(0,0,dw,dh).data,g=new Uint8Array(dw*dh);"
    "for(let i=0,j=0;i<g.length;i++,j+=4)g[i]=(d[j]===d[j+1]&&d[j]===d[j+2])?d[j]:"
    "(d[j]^1);return g;}\n"
    "const frame=()=>new Promise(r=>requestAnimationFrame(r));\n"
    "const sleep=t=>new Promise(r=>setTimeout(r,t));\n"
    "document.addEventListener('click',()=>{const e=document.documentElement;"
    "if(!document.fullscreenElement&&e.requestFullscreen)e.requestFullscreen();});\n"
    "async function run(){let painted=0,body=new Uint8Array(0);\n"
    "say('eigcal-capture: connected; click for full screen (or press F11)');\n"
    "for(;;){let c;\n"
    "try{ctl=new AbortController();const r=await fetch(base+'/next?pid='+pid+'&w='+dw+"
    "'&h='+dh+'&dpr='+devicePixelRatio+'&painted='+painted,{method:'POST',body:body,"
    "cache:'no-store',signal:ctl.signal});\n"
    "if(r.status!==200){say('eigcal-capture answered '+r.status+': open the URL it printed');"
    "await sleep(2000);continue;}c=await r.json();ctl=null;}\n"
    /* An abort (a resize) asks again at once with the new size. */
    "catch(e){const ab=e&&e.name==='AbortError';ctl=null;painted=0;body=new Uint8Array(0);"
    "if(!ab){say('eigcal-capture is not reachable: retrying');await sleep(1000);}continue;}\n"
    "painted=0;body=new Uint8Array(0);\n"
    "if(c.cmd==='bye'){pic=null;draw();say('eigcal-capture: another page shows the "
    "patterns now (reload to take over)');return;}\n"
    "if(c.cmd!=='show')continue;\n"
    "try{const p=await fetch(base+'/picture?id='+c.id,{cache:'no-store'});"
    "if(p.status!==200)continue;pic=new Uint8Array(await p.arrayBuffer());}"
    "catch(e){continue;}\n"
    "if(pic.length!==c.w*c.h){pic=null;continue;}\n"
    "pw=c.w;ph=c.h;say('');draw();await frame();await frame();\n"
    "body=readBack();painted=c.id;}}\n"
    "run();\n</script></body></html>\n";

static double mono(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* 16 bytes of /dev/urandom as 32 hex digits. */
static int make_token(char out[33])
{
    unsigned char b[16];
    size_t got = 0;
    int fd, i;
    do {
        fd = open("/dev/urandom", O_RDONLY | O_CLOEXEC);
    } while (fd < 0 && errno == EINTR);
    if (fd < 0)
        return -errno;
    while (got < sizeof b) {
        ssize_t n = read(fd, b + got, sizeof b - got);
        if (n < 0 && errno == EINTR)
            continue;
        if (n <= 0) {
            close(fd);
            return -EIO;
        }
        got += (size_t)n;
    }
    close(fd);
    for (i = 0; i < 16; i++)
        snprintf(out + 2 * i, 3, "%02x", b[i]);
    return 0;
}

int eigcal_httpdisplay_open(struct eigcal_httpdisplay *h, const char *addr, const char *port,
                            char *err, size_t errlen)
{
    struct addrinfo hints, *ai = NULL;
    struct sockaddr_storage ss;
    socklen_t sl = sizeof ss;
    char host[256], serv[32];
    int rc, i, one = 1, v6;

    memset(h, 0, sizeof *h);
    h->lfd = -1;
    for (i = 0; i < EIGCAL_HTTP_MAXCONN; i++)
        h->conn[i].fd = -1;
    h->wait = 60.0;
    h->paint_timeout = 10.0;
    h->mismatch = -1;
    if ((rc = make_token(h->token)) != 0) {
        eigcal_set_err(err, errlen, "cannot read /dev/urandom for the URL's token: %s",
                       strerror(-rc));
        return rc;
    }
    memset(&hints, 0, sizeof hints);
    hints.ai_family = AF_UNSPEC;
    hints.ai_socktype = SOCK_STREAM;
    hints.ai_flags = AI_PASSIVE | AI_NUMERICSERV;
    rc = getaddrinfo(addr, port, &hints, &ai);
    if (rc != 0 || ai == NULL) {
        eigcal_set_err(err, errlen, "http:%s:%s: bad address (%s); give an address of this "
                       "machine (127.0.0.1, 0.0.0.0 for all, or an interface's) and a port",
                       addr, port, gai_strerror(rc));
        return -EINVAL;
    }
    h->lfd = socket(ai->ai_family, SOCK_STREAM | SOCK_CLOEXEC, 0);
    if (h->lfd < 0) {
        rc = -errno;
        freeaddrinfo(ai);
        eigcal_set_err(err, errlen, "cannot create a socket: %s", strerror(-rc));
        return rc;
    }
    setsockopt(h->lfd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
    if (bind(h->lfd, ai->ai_addr, ai->ai_addrlen) != 0 || listen(h->lfd, 8) != 0) {
        rc = -errno;
        freeaddrinfo(ai);
        close(h->lfd);
        h->lfd = -1;
        if (rc == -EADDRINUSE)
            eigcal_set_err(err, errlen, "http:%s:%s: the port is in use (another program, or "
                           "another eigcal-capture, listens there); choose another port",
                           addr, port);
        else if (rc == -EADDRNOTAVAIL)
            eigcal_set_err(err, errlen, "http:%s:%s: %s is not an address of this machine; "
                           "give one of its interfaces' addresses (ip -br addr) or 0.0.0.0",
                           addr, port, addr);
        else if (rc == -EACCES)
            eigcal_set_err(err, errlen, "http:%s:%s: ports below 1024 need root; choose a "
                           "port of 1024 or more", addr, port);
        else
            eigcal_set_err(err, errlen, "http:%s:%s: cannot listen: %s", addr, port,
                           strerror(-rc));
        return rc;
    }
    freeaddrinfo(ai);
    fcntl(h->lfd, F_SETFL, fcntl(h->lfd, F_GETFL) | O_NONBLOCK);
    if (getsockname(h->lfd, (struct sockaddr *)&ss, &sl) != 0 ||
        getnameinfo((struct sockaddr *)&ss, sl, host, sizeof host, serv, sizeof serv,
                    NI_NUMERICHOST | NI_NUMERICSERV) != 0) {
        snprintf(host, sizeof host, "%s", addr);
        snprintf(serv, sizeof serv, "%s", port);
    }
    /* A wildcard address is no address to type: name this machine instead. */
    if (strcmp(host, "0.0.0.0") == 0 || strcmp(host, "::") == 0)
        if (gethostname(host, sizeof host) != 0)
            snprintf(host, sizeof host, "THIS-MACHINE");
    host[sizeof host - 1] = '\0';
    v6 = strchr(host, ':') != NULL;
    snprintf(h->url, sizeof h->url, "http://%s%s%s:%s/%s/", v6 ? "[" : "", host, v6 ? "]" : "",
             serv, h->token);
    return 0;
}

/* ---- connections ------------------------------------------------------------------------ */

static void conn_close(struct eigcal_httpdisplay *h, struct eigcal_http_conn *c)
{
    if (c->fd < 0)
        return;
    /* The long poll of the page with the patterns ended: the page is closing, or it
     * asks again at once (a resize aborts the poll): page_gone() decides after a while. */
    if (c->waiting && h->pid[0] != '\0' && strcmp(c->pid, h->pid) == 0)
        h->orphan_t = mono();
    close(c->fd);
    free(c->in);
    memset(c, 0, sizeof *c);
    c->fd = -1;
}

/* Write all of buf (the socket blocks on writes, with a send timeout): 0, or send's -errno
 * (-EPIPE when the peer took nothing). */
static int send_all(int fd, const void *buf, size_t len)
{
    const unsigned char *p = buf;
    while (len > 0) {
        ssize_t n = send(fd, p, len, MSG_NOSIGNAL);
        if (n < 0 && errno == EINTR)
            continue;
        if (n <= 0)
            return n < 0 ? -errno : -EPIPE;
        p += n;
        len -= (size_t)n;
    }
    return 0;
}

static int respond(struct eigcal_http_conn *c, int status, const char *type, const void *body,
                   size_t len)
{
    char head[512];
    const char *reason = status == 200 ? "OK" : status == 403 ? "Forbidden"
                       : status == 404 ? "Not Found" : status == 405 ? "Method Not Allowed"
                       : status == 413 ? "Payload Too Large" : "Bad Request";
    int n = snprintf(head, sizeof head,
                     "HTTP/1.1 %d %s\r\nContent-Type: %s\r\nContent-Length: %zu\r\n"
                     "Cache-Control: no-store\r\nX-Content-Type-Options: nosniff\r\n"
                     "Referrer-Policy: no-referrer\r\n%s\r\n", status, reason, type, len,
                     status == 200 ? "" : "Connection: close\r\n");
    int rc;
    if ((rc = send_all(c->fd, head, (size_t)n)) != 0 || (rc = send_all(c->fd, body, len)) != 0)
        return rc;
    return status == 200 ? 0 : -EPROTO; /* refused requests close the connection */
}

static int respond_text(struct eigcal_http_conn *c, int status, const char *text)
{
    return respond(c, status, "text/plain; charset=utf-8", text, strlen(text));
}

/* The value of key in the query string q ("" when absent), into out. */
static void query_get(const char *q, const char *key, char *out, size_t len)
{
    size_t k = strlen(key);
    out[0] = '\0';
    while (q != NULL && *q != '\0') {
        size_t n = strcspn(q, "&");
        if (n > k && strncmp(q, key, k) == 0 && q[k] == '=') {
            size_t v = n - k - 1 < len - 1 ? n - k - 1 : len - 1;
            memcpy(out, q + k + 1, v);
            out[v] = '\0';
            return;
        }
        q += n + (q[n] == '&');
    }
}

/* Send the current pattern's command to c, the page's waiting request. */
static int send_command(struct eigcal_httpdisplay *h, struct eigcal_http_conn *c)
{
    char body[160];
    int n = snprintf(body, sizeof body, "{\"cmd\":\"show\",\"id\":%u,\"w\":%d,\"h\":%d}", h->id,
                     h->screen_w, h->screen_h);
    c->waiting = 0;
    snprintf(h->sent_pid, sizeof h->sent_pid, "%s", c->pid);
    return respond(c, 200, "application/json", body, (size_t)n);
}

/* Pixels of the page's read-back (w x h) that differ from the picture centred on it. */
static long count_mismatch(const struct eigcal_httpdisplay *h, const unsigned char *back, int w,
                           int hh)
{
    int x, y, dx = (h->screen_w - w) / 2, dy = (h->screen_h - hh) / 2;
    long bad = 0;
    for (y = 0; y < hh; y++)
        for (x = 0; x < w; x++) {
            int sx = x + dx, sy = y + dy;
            unsigned want = sx >= 0 && sx < h->screen_w && sy >= 0 && sy < h->screen_h
                                ? h->pic[(size_t)sy * (size_t)h->screen_w + (size_t)sx] : 0u;
            bad += back[(size_t)y * (size_t)w + (size_t)x] != want;
        }
    return bad;
}

/* POST /TOKEN/next: the page's report and its long poll. */
static int handle_next(struct eigcal_httpdisplay *h, struct eigcal_http_conn *c, const char *q,
                       const unsigned char *body, size_t blen)
{
    char pid[24], v[32];
    int w, hh, i;
    unsigned painted;
    double dpr;

    query_get(q, "pid", pid, sizeof pid);
    query_get(q, "w", v, sizeof v);
    w = atoi(v);
    query_get(q, "h", v, sizeof v);
    hh = atoi(v);
    query_get(q, "dpr", v, sizeof v);
    dpr = atof(v);
    query_get(q, "painted", v, sizeof v);
    painted = (unsigned)strtoul(v, NULL, 10);
    if (pid[0] == '\0' || w <= 0 || hh <= 0 || w > 16384 || hh > 16384)
        return respond_text(c, 400, "bad request\n");
    if (strcmp(pid, h->pid) != 0) {
        /* A new page (or the first): it shows the patterns from now on. */
        if (h->pid[0] != '\0' && h->page_painted)
            h->gone = 1;
        for (i = 0; i < EIGCAL_HTTP_MAXCONN; i++) {
            struct eigcal_http_conn *o = &h->conn[i];
            if (o->fd >= 0 && o != c && o->waiting) {
                o->waiting = 0;
                if (respond(o, 200, "application/json", "{\"cmd\":\"bye\"}", 13) != 0)
                    conn_close(h, o);
            }
        }
        snprintf(h->pid, sizeof h->pid, "%s", pid);
        h->page_painted = 0;
        h->sent_pid[0] = '\0';
        eigcal_capture_say(h->ev, EIGCAL_CAPTURE_INFO, "browser page connected: %dx%d device pixels "
            "(devicePixelRatio %g)", w, hh, dpr);
    } else if (w != h->page_w || hh != h->page_h) {
        eigcal_capture_say(h->ev, EIGCAL_CAPTURE_INFO, "browser page resized to %dx%d device pixels%s", w, hh,
            h->pic != NULL && (w != h->screen_w || hh != h->screen_h)
                ? " (the patterns stay at their size, centred)" : "");
        if (h->page_painted)
            h->gone = 1; /* the picture moved on the screen */
        h->page_painted = 0;
    }
    h->orphan_t = 0.0;
    h->page_w = w;
    h->page_h = hh;
    h->dpr = dpr;
    if (painted != 0 && painted == h->id && h->pic != NULL && strcmp(h->sent_pid, pid) == 0) {
        if (blen != (size_t)w * (size_t)hh)
            return respond_text(c, 400, "bad read-back\n");
        h->mismatch = count_mismatch(h, body, w, hh);
        h->painted_id = painted;
        h->page_painted = 1;
    }
    snprintf(c->pid, sizeof c->pid, "%s", pid);
    c->waiting = 1;
    /* A page asking without having painted the pattern (new, or its answer was lost to an
     * abort) gets it (again). */
    if (h->pic != NULL && painted != h->id)
        return send_command(h, c);
    return 0;
}

/* One complete request of c: 0 keeps the connection, -1 closes it. */
static int handle(struct eigcal_httpdisplay *h, struct eigcal_http_conn *c, const char *method,
                  char *target, const unsigned char *body, size_t blen)
{
    size_t tl = strlen(h->token);
    char *rest, *q;
    if (target[0] != '/' || strncmp(target + 1, h->token, tl) != 0 ||
        (target[1 + tl] != '\0' && target[1 + tl] != '/' && target[1 + tl] != '?')) {
        if (h->refused++ == 0)
            eigcal_capture_say(h->ev, EIGCAL_CAPTURE_NOTICE, "refused a request without the URL's token (403); "
                "open %s", h->url);
        return respond_text(c, 403, "403 forbidden: open the URL eigcal-capture printed, "
                            "with its token\n");
    }
    rest = target + 1 + tl;
    q = strchr(rest, '?');
    if (q != NULL)
        *q++ = '\0';
    if (strcmp(rest, "") == 0 || strcmp(rest, "/") == 0) {
        if (strcmp(method, "GET") != 0)
            return respond_text(c, 405, "use GET\n");
        return respond(c, 200, "text/html; charset=utf-8", page_html, sizeof page_html - 1);
    }
    if (strcmp(rest, "/next") == 0) {
        if (strcmp(method, "POST") != 0)
            return respond_text(c, 405, "use POST\n");
        return handle_next(h, c, q, body, blen);
    }
    if (strcmp(rest, "/picture") == 0) {
        char v[32];
        query_get(q, "id", v, sizeof v);
        if (h->pic == NULL || strtoul(v, NULL, 10) != h->id)
            return respond_text(c, 404, "no such pattern\n");
        return respond(c, 200, "application/octet-stream", h->pic,
                       (size_t)h->screen_w * (size_t)h->screen_h);
    }
    return respond_text(c, 404, "not found\n");
}

/* Handle the complete requests buffered in c: 0, or -1 to close it. */
static int parse_requests(struct eigcal_httpdisplay *h, struct eigcal_http_conn *c)
{
    for (;;) {
        unsigned char *end = NULL;
        char method[8], target[2048], *hdr, *p;
        size_t i, hlen, clen = 0;
        int rc;
        for (i = 0; i + 3 < c->inlen; i++)
            if (memcmp(c->in + i, "\r\n\r\n", 4) == 0) {
                end = c->in + i;
                break;
            }
        if (end == NULL)
            return c->inlen > HEADER_MAX ? respond_text(c, 400, "header too long\n") : 0;
        hlen = (size_t)(end - c->in) + 4;
        *end = '\0';
        hdr = (char *)c->in;
        if (sscanf(hdr, "%7s %2047s HTTP/1.%*c", method, target) != 2)
            return respond_text(c, 400, "bad request line\n");
        for (p = strchr(hdr, '\n'); p != NULL; p = strchr(p + 1, '\n'))
            if (strncasecmp(p + 1, "content-length:", 15) == 0)
                clen = (size_t)strtoull(p + 16, NULL, 10);
            else if (strncasecmp(p + 1, "transfer-encoding:", 18) == 0)
                return respond_text(c, 400, "chunked bodies are not supported\n");
        if (clen > BODY_MAX)
            return respond_text(c, 413, "too large\n");
        if (c->inlen < hlen + clen) {
            *end = '\r'; /* the body is still coming: parsed again when it is here */
            return 0;
        }
        rc = handle(h, c, method, target, c->in + hlen, clen);
        if (rc != 0 || c->fd < 0)
            return rc != 0 ? rc : -ECONNRESET;
        memmove(c->in, c->in + hlen + clen, c->inlen - hlen - clen);
        c->inlen -= hlen + clen;
    }
}

static void accept_new(struct eigcal_httpdisplay *h)
{
    for (;;) {
        struct timeval tv = {5, 0};
        int fd = accept(h->lfd, NULL, NULL), i;
        if (fd < 0)
            return;
        for (i = 0; i < EIGCAL_HTTP_MAXCONN && h->conn[i].fd >= 0; i++)
            ;
        if (i == EIGCAL_HTTP_MAXCONN) { /* full: drop the newest */
            close(fd);
            continue;
        }
        fcntl(fd, F_SETFD, FD_CLOEXEC);
        setsockopt(fd, SOL_SOCKET, SO_SNDTIMEO, &tv, sizeof tv);
        h->conn[i].fd = fd;
    }
}

static void read_conn(struct eigcal_httpdisplay *h, struct eigcal_http_conn *c)
{
    for (;;) {
        ssize_t n;
        if (c->incap - c->inlen < 65536) {
            size_t cap = c->incap * 2 > c->inlen + 65536 ? c->incap * 2 : c->inlen + 65536;
            unsigned char *p = cap <= BODY_MAX + 2 * HEADER_MAX ? realloc(c->in, cap) : NULL;
            if (p == NULL) {
                conn_close(h, c);
                return;
            }
            c->in = p;
            c->incap = cap;
        }
        n = recv(c->fd, c->in + c->inlen, c->incap - c->inlen, MSG_DONTWAIT);
        if (n < 0 && errno == EINTR)
            continue;
        if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK))
            break;
        if (n <= 0) {
            conn_close(h, c);
            return;
        }
        c->inlen += (size_t)n;
    }
    if (parse_requests(h, c) != 0)
        conn_close(h, c);
}

/* The page's long poll ended ORPHAN_S ago and it did not ask again: it is gone. */
#define ORPHAN_S 1.0
static void page_gone(struct eigcal_httpdisplay *h)
{
    int i;
    if (h->orphan_t <= 0.0 || mono() - h->orphan_t < ORPHAN_S)
        return;
    h->orphan_t = 0.0;
    for (i = 0; i < EIGCAL_HTTP_MAXCONN; i++)
        if (h->conn[i].fd >= 0 && h->conn[i].waiting && strcmp(h->conn[i].pid, h->pid) == 0)
            return;
    if (h->page_painted)
        h->gone = 1;
    h->pid[0] = '\0';
    h->page_painted = 0;
    eigcal_capture_say(h->ev, EIGCAL_CAPTURE_NOTICE, "the browser's page was closed");
}

int eigcal_httpdisplay_serve(struct eigcal_httpdisplay *h, int timeout_ms)
{
    struct pollfd p[EIGCAL_HTTP_MAXCONN + 1];
    int idx[EIGCAL_HTTP_MAXCONN + 1], n = 0, i, r;
    p[n].fd = h->lfd;
    p[n].events = POLLIN;
    idx[n++] = -1;
    for (i = 0; i < EIGCAL_HTTP_MAXCONN; i++)
        if (h->conn[i].fd >= 0) {
            p[n].fd = h->conn[i].fd;
            p[n].events = POLLIN;
            idx[n++] = i;
        }
    r = poll(p, (nfds_t)n, timeout_ms);
    if (r < 0) {
        r = errno;
        page_gone(h);
        return r == EINTR ? -EINTR : -r;
    }
    for (i = 0; i < n; i++) {
        if (p[i].revents == 0)
            continue;
        if (idx[i] < 0)
            accept_new(h);
        else if (h->conn[idx[i]].fd == p[i].fd)
            read_conn(h, &h->conn[idx[i]]);
    }
    page_gone(h);
    return 0;
}

static int stop_requested(const struct eigcal_httpdisplay *h)
{
    return h->ev != NULL && h->ev->stop_requested != NULL && h->ev->stop_requested(h->ev->user);
}

int eigcal_httpdisplay_wait_page(struct eigcal_httpdisplay *h, double timeout, char *err,
                                 size_t errlen)
{
    double t0 = mono();
    while (h->pid[0] == '\0') {
        int rc;
        if (stop_requested(h))
            return EIGCAL_CAPTURE_STOP;
        if (mono() - t0 > timeout) {
            eigcal_set_err(err, errlen, "no browser opened the page within %g s: open %s in a "
                           "browser on the screen (or raise --wait-browser)", timeout, h->url);
            return -ETIMEDOUT;
        }
        rc = eigcal_httpdisplay_serve(h, 100);
        if (rc != 0 && rc != -EINTR) {
            eigcal_set_err(err, errlen, "serving the page: %s", strerror(-rc));
            return rc;
        }
    }
    h->screen_w = h->page_w;
    h->screen_h = h->page_h;
    return 0;
}

int eigcal_httpdisplay_show(struct eigcal_httpdisplay *h, const struct eigcal_img8 *pic)
{
    double t0, t_page;
    int y, i, told = 0;

    if (pic == NULL || pic->data == NULL || pic->channels != 1 || pic->width != h->screen_w ||
        pic->height != h->screen_h)
        return -EINVAL;
    (void)eigcal_httpdisplay_serve(h, 0);
    if (h->gone) {
        h->gone = 0;
        return EIGCAL_CAPTURE_RETRY;
    }
    if (h->pic == NULL) {
        h->pic = malloc((size_t)h->screen_w * (size_t)h->screen_h);
        if (h->pic == NULL)
            return -ENOMEM;
    }
    for (y = 0; y < pic->height; y++)
        memcpy(h->pic + (size_t)y * (size_t)h->screen_w, pic->data + (size_t)y * pic->stride,
               (size_t)pic->width);
    h->id++;
    h->mismatch = -1;
    for (i = 0; i < EIGCAL_HTTP_MAXCONN; i++) {
        struct eigcal_http_conn *c = &h->conn[i];
        if (c->fd >= 0 && c->waiting && strcmp(c->pid, h->pid) == 0 &&
            send_command(h, c) != 0)
            conn_close(h, c);
    }
    t0 = t_page = mono();
    while (h->painted_id != h->id) {
        double t = mono();
        int rc;
        if (stop_requested(h))
            return EIGCAL_CAPTURE_STOP;
        if (h->pid[0] == '\0') {
            if (h->wait_failed || t - t_page > h->wait) {
                if (!h->wait_failed)
                    eigcal_capture_say(h->ev, EIGCAL_CAPTURE_ERROR, "no browser page came back within %g s: "
                        "open %s on the screen (or raise --wait-browser)", h->wait, h->url);
                h->wait_failed = 1;
                return -ENOTCONN;
            }
            if (!told && t - t_page > 1.0) {
                eigcal_capture_say(h->ev, EIGCAL_CAPTURE_NOTICE, "waiting up to %g s for the browser: open %s on "
                    "the screen", h->wait, h->url);
                told = 1;
            }
            t0 = t;
        } else {
            t_page = t;
            if (t - t0 > h->paint_timeout) {
                eigcal_capture_say(h->ev, EIGCAL_CAPTURE_ERROR, "the browser's page did not report painting the "
                    "pattern within %g s (a background tab does not paint: bring it to the "
                    "front)", h->paint_timeout);
                return -ETIMEDOUT;
            }
        }
        rc = eigcal_httpdisplay_serve(h, 50);
        if (rc != 0 && rc != -EINTR) {
            eigcal_capture_say(h->ev, EIGCAL_CAPTURE_ERROR, "serving the page: %s", strerror(-rc));
            return rc;
        }
    }
    h->wait_failed = 0;
    if (h->mismatch != 0) {
        eigcal_capture_say(h->ev, EIGCAL_CAPTURE_ERROR, "the browser's page holds %ld of %ld pixels different "
            "from the pattern (a browser that alters canvas pixels, e.g. fingerprinting "
            "protection); use another browser", h->mismatch, (long)h->page_w * h->page_h);
        return -EIO;
    }
    return 0;
}

int eigcal_httpdisplay_lost(struct eigcal_httpdisplay *h)
{
    (void)eigcal_httpdisplay_serve(h, 0);
    if (!h->gone)
        return 0;
    h->gone = 0;
    return 1;
}

void eigcal_httpdisplay_close(struct eigcal_httpdisplay *h)
{
    int i;
    if (h == NULL || h->lfd < 0)
        return;
    for (i = 0; i < EIGCAL_HTTP_MAXCONN; i++) {
        h->conn[i].waiting = 0;
        conn_close(h, &h->conn[i]);
    }
    close(h->lfd);
    h->lfd = -1;
    free(h->pic);
    h->pic = NULL;
}

static int http_show(void *user, int kind, double angle, const struct eigcal_img8 *picture)
{
    (void)kind;
    (void)angle;
    return eigcal_httpdisplay_show(user, picture);
}

static int http_lost(void *user)
{
    return eigcal_httpdisplay_lost(user);
}

void eigcal_capture_display_http(struct eigcal_capture_display *d, struct eigcal_httpdisplay *h)
{
    *d = (struct eigcal_capture_display){h, h->screen_w, h->screen_h, 0, http_show, http_lost};
}
