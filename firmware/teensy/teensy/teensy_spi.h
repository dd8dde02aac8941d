// SpiBus over the Teensy's SPI (MPU-9250: mode 3, MSB first, manual chip select).
#pragma once

#include <Arduino.h>
#include <SPI.h>

#include "spi_bus.h"

class TeensySpi final : public vtvl::SpiBus {
 public:
    explicit TeensySpi(uint8_t cs_pin) : cs_(cs_pin) {}
    void begin() {
        pinMode(cs_, OUTPUT);
        digitalWrite(cs_, HIGH);
        SPI.begin();
    }
    void transfer(const uint8_t* tx, uint8_t* rx, size_t len) override {
        SPI.beginTransaction(SPISettings(clock_hz_, MSBFIRST, SPI_MODE3));
        digitalWrite(cs_, LOW);
        for (size_t i = 0; i < len; ++i) rx[i] = SPI.transfer(tx[i]);
        digitalWrite(cs_, HIGH);
        SPI.endTransaction();
    }
    void set_clock_hz(uint32_t hz) override { clock_hz_ = hz; }
    void delay_ms(uint32_t ms) override { delay(ms); }

 private:
    uint8_t cs_;
    uint32_t clock_hz_ = 1000000;
};
