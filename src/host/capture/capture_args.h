/*
 * host/capture/capture_args.h: the command line of eigcal-capture read into the run's
 * options (host/capture/capture.h) and the devices to open, with every value checked and
 * the options that do not apply to the chosen screen refused:
 *
 *   struct eigcal_capture_options o;
 *   struct eigcal_capture_args a;
 *   int rc = eigcal_capture_args_parse(argc, argv, usage, &o, &a);
 *   if (rc >= 0) return rc;            (help, version, or a usage error already printed)
 *
 * Old spellings that still work for one release (with a deprecation line on stderr):
 * --fov (now --lens-fov), --format (now --pixel-format).
 */
#ifndef EIGCAL_HOST_CAPTURE_ARGS_H
#define EIGCAL_HOST_CAPTURE_ARGS_H

#include <stdint.h>
#include <stdio.h>

#include "host/capture/backends.h"
#include "host/capture/capture.h"

/* The devices and the tool's own settings besides the run's options. */
struct eigcal_capture_args {
    const char *device;     /* V4L2 capture device; default /dev/video0 */
    struct eigcal_capture_screen screen; /* --display: its kind, device and storage */
    int mains;              /* --mains 50|60; 0: the power-line filter is left alone */
    int screen_w, screen_h; /* pattern size for --display none (default 1920x1080) and http */
    double wait_browser;    /* --wait-browser: s to wait for the page (default 60) */
    int screen_given;       /* --screen was given (http: else the page's own size) */
    int req_w, req_h;       /* size asked of the driver; 0: its current one */
    uint32_t fourcc;        /* pixel format asked; 0: the first supported */
    int quiet;              /* -q: no progress on stdout or stderr */
};

/* o (eigcal_capture_options_default first) and a from argv[1..argc-1]; usage (may be NULL)
 * prints the help for -h. Returns -1 to go on, or the exit status: 0 after --help or
 * --version, 2 after a usage error printed as "eigcal-capture: error: ...". */
int eigcal_capture_args_parse(int argc, char **argv, void (*usage)(FILE *),
                              struct eigcal_capture_options *o, struct eigcal_capture_args *a);

#endif
