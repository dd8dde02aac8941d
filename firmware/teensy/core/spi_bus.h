// The little of SPI the IMU driver needs, so its register sequence runs (and is tested)
// without a board. The Teensy layer implements it over SPI.h; the tests record it.
#pragma once

#include <cstddef>
#include <cstdint>

namespace vtvl {

struct SpiBus {
    // Full duplex, chip select held low for the whole transfer; rx may alias tx.
    virtual void transfer(const uint8_t* tx, uint8_t* rx, size_t len) = 0;
    virtual void set_clock_hz(uint32_t hz) = 0;
    virtual void delay_ms(uint32_t ms) = 0;

 protected:
    ~SpiBus() = default;
};

}  // namespace vtvl
