// Vector table and the C++ half of start-up for the mps2-an500 PIL image.
#include <cstdint>

#include "board.h"

extern "C" {
extern uint32_t __stack_top;
extern void (*__preinit_array_start[])();
extern void (*__preinit_array_end[])();
extern void (*__init_array_start[])();
extern void (*__init_array_end[])();

void Reset_Handler();
int main();
void board_init();
void SysTick_Handler();
void Uart0Rx_Handler();

// Faults: say so on the UART (raw text between MAVLink frames; the parser skips it and
// the runner's log shows it), then stop. A PIL run that faults must not look like a
// vehicle that merely went quiet.
[[noreturn]] void Fault_Handler() {
    pil::board::panic("PIL: fault");
}
[[noreturn]] void HardFault_Handler() {
    pil::board::panic("PIL: HardFault");
}
void Default_Handler() {}
}

namespace {
using Vector = void (*)();
}

// Cortex-M7: 16 system exceptions, then the mps2-an500's 32 IRQs (UART0 RX is IRQ 0).
__attribute__((section(".vectors"), used)) const Vector g_vectors[16 + 32] = {
    reinterpret_cast<Vector>(&__stack_top),
    Reset_Handler,
    Fault_Handler,      // NMI
    HardFault_Handler,
    Fault_Handler,      // MemManage
    Fault_Handler,      // BusFault
    Fault_Handler,      // UsageFault (NOCP lands here if the FPU was not enabled)
    nullptr, nullptr, nullptr, nullptr,
    Default_Handler,    // SVCall
    Default_Handler,    // DebugMonitor
    nullptr,
    Default_Handler,    // PendSV
    SysTick_Handler,
    Uart0Rx_Handler,    // IRQ 0: UART0 RX
    // remaining IRQs: zero-initialised, never enabled
};

extern "C" void board_init() {
    // The FPU is on (startup.S), .data and .bss are set: static constructors may run.
    for (void (**f)() = __preinit_array_start; f != __preinit_array_end; ++f) (*f)();
    for (void (**f)() = __init_array_start; f != __init_array_end; ++f) (*f)();
    main();
    for (;;) {
    }
}
