/*
 * Cortex-M7 start-up for the firmware example: the vector table, copying .data from flash,
 * zeroing .bss, enabling the FPU (the core is built for -mfloat-abi=hard, and any FP
 * instruction before CP10/CP11 are enabled faults), then main and a semihosting exit.
 * Symbols come from cortex-m7.ld. Faults stop with status 1, so a crash under QEMU fails
 * the test instead of hanging it.
 */
#include <stdint.h>

#include "fw_io.h"

extern uint32_t _sidata[], _sdata[], _edata[], _sbss[], _ebss[], _estack[];
int main(void);
void fw_reset(void);
void fw_fault(void);

#define SCB_CPACR (*(volatile uint32_t *)0xE000ED88u)

void fw_fault(void)
{
    fw_puts("firmware: fault\n");
    fw_exit(1);
}

void fw_reset(void)
{
    uint32_t *src = _sidata, *dst = _sdata;
    while (dst < _edata) *dst++ = *src++;
    for (dst = _sbss; dst < _ebss; dst++) *dst = 0;
    SCB_CPACR |= 0xFu << 20; /* CP10 and CP11: full access */
    __asm__ volatile("dsb\n\tisb" ::: "memory");
    fw_exit(main());
}

/* Initial stack pointer, then the handlers: reset, NMI, HardFault, MemManage, BusFault,
 * UsageFault; the rest (SVC, PendSV, SysTick, interrupts) are not used here. */
__attribute__((section(".vectors"), used))
const uintptr_t fw_vectors[16] = {
    (uintptr_t)_estack, (uintptr_t)fw_reset, (uintptr_t)fw_fault, (uintptr_t)fw_fault,
    (uintptr_t)fw_fault, (uintptr_t)fw_fault, (uintptr_t)fw_fault, 0, 0, 0, 0,
    (uintptr_t)fw_fault, (uintptr_t)fw_fault, 0, (uintptr_t)fw_fault, (uintptr_t)fw_fault,
};
