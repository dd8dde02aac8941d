/* Reset handler for the mps2-an500 PIL image.
 *
 * Runs before any C++: the FPU is off at reset (CPACR.CP10/CP11 = no access) and the
 * first floating-point instruction would fault (NOCP UsageFault -> HardFault), and the
 * compiler is free to use VFP registers anywhere in C++ (even for copies), so CP10/CP11
 * are enabled here, in assembly, before board_init() -- then .data is copied, .bss
 * zeroed, static constructors run (board_init), and main is called.
 */
    .syntax unified
    .cpu cortex-m7
    .fpu fpv5-d16
    .thumb

    .section .text.Reset_Handler, "ax", %progbits
    .global Reset_Handler
    .type Reset_Handler, %function
    .thumb_func
Reset_Handler:
    ldr   r0, =__stack_top          /* the vector table set SP already; be explicit */
    msr   msp, r0
    /* SCB->CPACR |= CP10, CP11 full access */
    ldr   r0, =0xE000ED88
    ldr   r1, [r0]
    orr   r1, r1, #(0xF << 20)
    str   r1, [r0]
    dsb
    isb
    /* .data: copy from its load address in the code region */
    ldr   r0, =__data_start
    ldr   r1, =__data_end
    ldr   r2, =__data_load
1:  cmp   r0, r1
    bhs   2f
    ldr   r3, [r2], #4
    str   r3, [r0], #4
    b     1b
    /* .bss: zero */
2:  ldr   r0, =__bss_start
    ldr   r1, =__bss_end
    movs  r3, #0
3:  cmp   r0, r1
    bhs   4f
    str   r3, [r0], #4
    b     3b
4:  bl    board_init                /* static constructors, then main (never returns) */
5:  b     5b
    .size Reset_Handler, . - Reset_Handler
    .ltorg
