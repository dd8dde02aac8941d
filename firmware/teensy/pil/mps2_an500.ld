/* Linker script for QEMU's mps2-an500 (ARM MPS2 + AN500 FPGA image, Cortex-M7).
 *
 * Memory map (QEMU hw/arm/mps2.c, checked with `info mtree`):
 *   0x00000000  4 MB  ZBT SSRAM1   code: vector table, .text, .rodata, .data load image
 *   0x20000000  4 MB  ZBT SSRAM2/3 data: .data, .bss, stack
 *   0x40004000        CMSDK APB UART0
 * QEMU loads the ELF into SSRAM1 and reads the initial SP and PC from 0x00000000.
 *
 * The budgets below are the Teensy 4.1's, not the board's: 2 MB of flash-like code
 * region would already be generous, but the image is held to the Teensy's 512 KB of
 * tightly coupled RAM (ITCM + DTCM) for data + stack so that an overflow here is an
 * overflow there. No heap: the core must not allocate.
 */
MEMORY
{
    CODE (rx)  : ORIGIN = 0x00000000, LENGTH = 4M
    RAM  (rwx) : ORIGIN = 0x20000000, LENGTH = 512K
}

STACK_SIZE = 32K;

ENTRY(Reset_Handler)

SECTIONS
{
    .vectors : ALIGN(128)
    {
        KEEP(*(.vectors))
    } > CODE

    .text :
    {
        *(.text .text.*)
        *(.glue_7 .glue_7t .vfp11_veneer .v4_bx)
        KEEP(*(.init))
        KEEP(*(.fini))
    } > CODE

    .rodata : ALIGN(4)
    {
        *(.rodata .rodata.*)
    } > CODE

    .ARM.extab : { *(.ARM.extab* .gnu.linkonce.armextab.*) } > CODE
    .ARM.exidx : { __exidx_start = .; *(.ARM.exidx* .gnu.linkonce.armexidx.*) __exidx_end = .; } > CODE

    .preinit_array : ALIGN(4)
    {
        __preinit_array_start = .;
        KEEP(*(.preinit_array))
        __preinit_array_end = .;
    } > CODE
    .init_array : ALIGN(4)
    {
        __init_array_start = .;
        KEEP(*(SORT(.init_array.*)))
        KEEP(*(.init_array))
        __init_array_end = .;
    } > CODE

    .data : ALIGN(8)
    {
        __data_start = .;
        *(.data .data.*)
        . = ALIGN(8);
        __data_end = .;
    } > RAM AT > CODE
    __data_load = LOADADDR(.data);

    .bss (NOLOAD) : ALIGN(8)
    {
        __bss_start = .;
        *(.bss .bss.*)
        *(COMMON)
        . = ALIGN(8);
        __bss_end = .;
    } > RAM

    .stack (NOLOAD) : ALIGN(8)
    {
        __stack_limit = .;
        . += STACK_SIZE;
        . = ALIGN(8);
        __stack_top = .;
    } > RAM

    /* static destructors never run (main never returns) */
    /DISCARD/ : { *(.fini_array*) *(.dtors*) }
}
