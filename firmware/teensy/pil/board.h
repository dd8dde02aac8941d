// The mps2-an500 board layer of the PIL image (QEMU `-M mps2-an500`, Cortex-M7 + FPv5-D16):
// CMSDK APB UART0 (polled, implements vtvl::ByteIO), SysTick (the clock and the
// instruction meter), a RAM Storage, and the bits of start-up C++ needs.
//
// Register maps: ARM CMSDK APB UART (TRM DDI 0479) at 0x40004000; SysTick and SCB in the
// ARMv7-M System Control Space.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstring>

#include "byte_io.h"
#include "storage.h"

namespace pil {
namespace board {

// QEMU's mps2 machines clock the CPU (and SysTick's processor clock source) at 25 MHz.
constexpr uint32_t kSysClkHz = 25000000;
// Under `qemu-system-arm -icount shift=0` one guest instruction is 1 ns of virtual time,
// so one SysTick count at 25 MHz is 40 instructions. Without -icount the same counts
// measure host time and mean nothing: the runner always passes -icount shift=0.
constexpr uint32_t kInsnPerTick = 1000000000u / kSysClkHz;
constexpr uint32_t kTicksPerUs = kSysClkHz / 1000000u;
constexpr uint32_t kTickHz = 1000;  // SysTick interrupt: 1 kHz, as on the Teensy
constexpr uint32_t kReload = kSysClkHz / kTickHz;  // 25000 counts per interrupt

inline volatile uint32_t& reg(uintptr_t addr) { return *reinterpret_cast<volatile uint32_t*>(addr); }

// ---------------------------------------------------------------- SysTick time base
void clock_begin();
// 64-bit count of SysTick input clocks (25 MHz) since clock_begin(); never wraps.
uint64_t ticks();
inline uint64_t now_us() { return ticks() / kTicksPerUs; }

// ---------------------------------------------------------------- CMSDK APB UART0
class Uart0 final : public vtvl::ByteIO {
 public:
    static constexpr uintptr_t kBase = 0x40004000;
    void begin();
    size_t read(uint8_t* buf, size_t max_len) override;
    void write(const uint8_t* buf, size_t len) override;
    void write_text(const char* s);
    bool rx_ready() const { return head_ != tail_; }
    // UART0 RX interrupt: moves the byte into the ring (called from the vector only).
    void on_rx_irq();
    uint32_t rx_overruns() const { return overruns_; }
    static constexpr uint32_t kRing = 2048;  // power of two

 private:
    // Interrupt-driven receive: the byte leaves the one-byte RX register as soon as it
    // lands, so QEMU fetches the next one while the core is still busy (the register
    // is the only FIFO the CMSDK UART has). Single producer (ISR), single consumer.
    uint8_t ring_[kRing] = {};
    volatile uint32_t head_ = 0;   // written by the ISR
    volatile uint32_t tail_ = 0;   // written by read()
    uint32_t overruns_ = 0;

 public:
    static constexpr uintptr_t kData = kBase + 0x00;
    static constexpr uintptr_t kState = kBase + 0x04;    // bit0 TX full, bit1 RX full
    static constexpr uintptr_t kCtrl = kBase + 0x08;     // bit0 TX en, bit1 RX en, bit3 RX int
    static constexpr uintptr_t kIntStatus = kBase + 0x0C; // write 1 to clear
    static constexpr uintptr_t kBaudDiv = kBase + 0x10;  // QEMU refuses to send below 16
};

extern Uart0 uart0;

// Idle: spin (no bus access) for a short while after the last received byte, so the
// next byte of a frame is taken without a sleep/wake round trip in QEMU, then sleep
// until an interrupt (UART0 byte or the 1 kHz SysTick).
// Under -icount the default sleep=on lets virtual time run at real speed while asleep,
// so an idle vehicle's heartbeat is 1 Hz of wall time, while the instructions of a
// busy loop are still counted one by one.
void wait_for_event();

[[noreturn]] void panic(const char* what);

// ---------------------------------------------------------------- Storage in RAM
// Stands in for the Teensy's emulated EEPROM: erased (load fails) until first stored,
// lost at power-off (every QEMU boot starts unprovisioned).
class RamStorage final : public vtvl::Storage {
 public:
    static constexpr uint32_t kSize = 4096;
    bool load(uint32_t offset, uint8_t* buf, size_t len) override {
        if (!written_ || offset > kSize || len > kSize - offset) return false;
        std::memcpy(buf, bytes_ + offset, len);
        return true;
    }
    bool store(uint32_t offset, const uint8_t* buf, size_t len) override {
        if (offset > kSize || len > kSize - offset) return false;
        std::memcpy(bytes_ + offset, buf, len);
        written_ = true;
        return true;
    }

 private:
    uint8_t bytes_[kSize] = {};
    bool written_ = false;
};

}  // namespace board
}  // namespace pil
