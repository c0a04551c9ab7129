/*
 * Private to src/host/capture: libjpeg's error handling for its decoder (v4l2cap.c) and
 * encoder (jpeg_write.c). libjpeg reports errors through a callback that must not return:
 * eigcal_jpeg_jump_fail jumps back to the setjmp of the call.
 *
 *   struct eigcal_jpeg_jump jj;
 *   d.err = jpeg_std_error(&jj.mgr);
 *   jj.mgr.error_exit = eigcal_jpeg_jump_fail;
 *   if (setjmp(jj.env) != 0) { ... destroy, return -EIO; }
 */
#ifndef EIGCAL_HOST_JPEG_JUMP_H
#define EIGCAL_HOST_JPEG_JUMP_H

#include <setjmp.h>
#include <stdio.h>

#include <jpeglib.h>

struct eigcal_jpeg_jump {
    struct jpeg_error_mgr mgr; /* first: libjpeg's err pointer is this struct's address */
    jmp_buf env;
};

/* The error_exit callback: longjmp to ((struct eigcal_jpeg_jump *)c->err)->env. */
void eigcal_jpeg_jump_fail(j_common_ptr c);

#endif
