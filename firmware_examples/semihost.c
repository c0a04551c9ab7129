/*
 * ARM semihosting for the firmware example (fw_io.h): a "bkpt 0xab" with the operation in
 * r0 and its argument in r1 (ARM "Semihosting for AArch32 and AArch64", v2). QEMU serves it
 * with -semihosting; on a board without a debugger attached the breakpoint would stop the
 * core, so a product replaces these two functions with a UART or a log buffer.
 */
#include <stdint.h>

#include "fw_io.h"

#define SYS_WRITE0 0x04
#define SYS_EXIT 0x18
#define ADP_STOPPED_APPLICATION_EXIT 0x20026u /* QEMU exits with status 0 */
#define ADP_STOPPED_RUNTIME_ERROR 0x20023u    /* QEMU exits with status 1 */

static uintptr_t semihost(uintptr_t op, uintptr_t arg)
{
    register uintptr_t r0 __asm__("r0") = op;
    register uintptr_t r1 __asm__("r1") = arg;
    __asm__ volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}

void fw_puts(const char *s)
{
    semihost(SYS_WRITE0, (uintptr_t)s);
}

void fw_exit(int code)
{
    /* AArch32 SYS_EXIT takes only a reason: success or failure. */
    for (;;)
        semihost(SYS_EXIT, code == 0 ? ADP_STOPPED_APPLICATION_EXIT : ADP_STOPPED_RUNTIME_ERROR);
}
