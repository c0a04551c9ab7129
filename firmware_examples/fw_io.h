/*
 * fw_io.h: the two things the firmware example needs from its platform: print a line and
 * stop. On the target (semihost.c) they are ARM semihosting calls (SYS_WRITE0, SYS_EXIT),
 * which QEMU's -semihosting and a debugger both serve; on the host (host_io.c), stdio.
 */
#ifndef FW_IO_H
#define FW_IO_H

/* Print the NUL-terminated string s (no newline added). */
void fw_puts(const char *s);

/* Stop with status code (0 success). On the host this is exit(). */
void fw_exit(int code);

#endif
