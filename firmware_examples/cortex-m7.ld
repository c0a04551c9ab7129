/*
 * Linker script of the firmware example: the ARM MPS2 AN500 (Cortex-M7) memory map as QEMU
 * models it (-machine mps2-an500): 4 MB ZBT SSRAM1 at 0x00000000 holds the vector table,
 * code and the constant remap tables (the "flash"); 4 MB ZBT SSRAM2/3 at 0x20000000 holds
 * data, the frame buffers and the stack. On a real part (e.g. an STM32H7: flash at
 * 0x08000000, AXI SRAM at 0x24000000) change the two MEMORY lines.
 */
MEMORY
{
    FLASH (rx)  : ORIGIN = 0x00000000, LENGTH = 4M
    RAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 4M
}

ENTRY(fw_reset)
_estack = ORIGIN(RAM) + LENGTH(RAM);

SECTIONS
{
    .text :
    {
        KEEP(*(.vectors))
        *(.text*)
        *(.rodata*)
        . = ALIGN(4);
    } > FLASH

    .ARM.exidx : { *(.ARM.exidx*) } > FLASH

    _sidata = LOADADDR(.data);
    .data :
    {
        _sdata = .;
        *(.data*)
        . = ALIGN(4);
        _edata = .;
    } > RAM AT > FLASH

    .bss (NOLOAD) :
    {
        _sbss = .;
        *(.bss*)
        *(COMMON)
        . = ALIGN(4);
        _ebss = .;
    } > RAM

    end = _ebss;
    _end = _ebss;
}
