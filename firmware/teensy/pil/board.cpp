#include "board.h"

#ifndef PIL_IDLE_SPIN
#define PIL_IDLE_SPIN 0
#endif

namespace pil {
namespace board {

namespace {
constexpr uintptr_t kSysTickCtrl = 0xE000E010;   // bit0 enable, bit1 tickint, bit2 clksource
constexpr uintptr_t kSysTickLoad = 0xE000E014;
constexpr uintptr_t kSysTickVal = 0xE000E018;
constexpr uintptr_t kNvicIser0 = 0xE000E100;
constexpr uintptr_t kNvicIcpr0 = 0xE000E280;
}  // namespace

volatile uint32_t g_tick_irqs = 0;   // SysTick interrupts since clock_begin()

Uart0 uart0;

// ---------------------------------------------------------------- SysTick
void clock_begin() {
    reg(kSysTickCtrl) = 0;
    reg(kSysTickLoad) = kReload - 1;
    reg(kSysTickVal) = 0;
    reg(kSysTickCtrl) = 0x7;  // processor clock, interrupt, enable
}

uint64_t ticks() {
    // Read the interrupt count around the counter: if an interrupt landed in between,
    // read again (the counter reloaded and the count moved on). Called from thread mode;
    // with interrupts masked (the calibration) one reload is still caught below.
    static uint64_t last = 0;
    for (;;) {
        const uint32_t before = g_tick_irqs;
        const uint32_t val = reg(kSysTickVal);
        const uint32_t after = g_tick_irqs;
        if (before != after) continue;
        // The counter runs kReload-1 ... 1, 0, and the interrupt pends as it reaches 0
        // (one count before the reload): 0 is the start of the next period.
        const uint32_t in_period = val == 0 ? 0 : kReload - val;
        uint64_t t = static_cast<uint64_t>(before) * kReload + in_period;
        // Reached 0 or reloaded before its interrupt was taken: the count has not moved.
        if (t < last) t += kReload;
        last = t;
        return t;
    }
}

// ---------------------------------------------------------------- UART0
void Uart0::begin() {
    reg(kBaudDiv) = 16;        // any value >= 16: QEMU does not model baud timing
    reg(kCtrl) = 0x1 | 0x2 | 0x8;  // TX, RX, RX interrupt (to wake from WFI)
    reg(kNvicIcpr0) = 1u << 0;
    reg(kNvicIser0) = 1u << 0;  // IRQ 0: UART0 RX
}

void Uart0::on_rx_irq() {
    reg(kIntStatus) = 0x2;  // clear RX interrupt
    while ((reg(kState) & 0x2) != 0) {
        const uint8_t b = static_cast<uint8_t>(reg(kData));
        const uint32_t h = head_;
        if (h - tail_ >= kRing) {
            ++overruns_;  // the core fell 2 KB behind: drop (MAVLink CRC catches it)
            continue;
        }
        ring_[h & (kRing - 1)] = b;
        head_ = h + 1;
    }
}

size_t Uart0::read(uint8_t* buf, size_t max_len) {
    size_t n = 0;
    uint32_t t = tail_;
    const uint32_t h = head_;
    while (n < max_len && t != h) buf[n++] = ring_[t++ & (kRing - 1)];
    tail_ = t;
    return n;
}

void Uart0::write(const uint8_t* buf, size_t len) {
    // Polled: QEMU's UART passes each byte to the chardev at once (no baud timing), so
    // TX full only lasts while the host socket pushes back.
    for (size_t i = 0; i < len; ++i) {
        while ((reg(kState) & 0x1) != 0) {
        }
        reg(kData) = buf[i];
    }
}

void Uart0::write_text(const char* s) {
    write(reinterpret_cast<const uint8_t*>(s), std::strlen(s));
}

void wait_for_event() {
    // ~50 us of virtual time at one instruction per ns; the ring is RAM, not a register,
    // so spinning here does not contend for QEMU's I/O lock.
    for (uint32_t i = PIL_IDLE_SPIN; i != 0; --i) {
        if (uart0.rx_ready()) return;
    }
    __asm volatile("cpsid i" ::: "memory");
    // Checked with interrupts masked: a byte arriving after this test pends the RX
    // interrupt, and WFI returns at once on a pending interrupt even with PRIMASK set.
    if (!uart0.rx_ready()) __asm volatile("dsb\n\twfi" ::: "memory");
    __asm volatile("cpsie i\n\tisb" ::: "memory");
}

[[noreturn]] void panic(const char* what) {
    __asm volatile("cpsid i" ::: "memory");
    uart0.write_text("\r\n");
    uart0.write_text(what);
    uart0.write_text("\r\n");
    for (;;) {
        __asm volatile("wfi");
    }
}

}  // namespace board
}  // namespace pil

extern "C" void SysTick_Handler() { pil::board::g_tick_irqs = pil::board::g_tick_irqs + 1; }

extern "C" void Uart0Rx_Handler() { pil::board::uart0.on_rx_irq(); }
