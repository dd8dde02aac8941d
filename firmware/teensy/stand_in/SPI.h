// STAND-IN for Teensyduino's SPI.h (see Arduino.h): only what the Teensy layer calls.
#pragma once

#include <cstdint>

#define SPI_MODE3 0x0C

class SPISettings {
 public:
    SPISettings(uint32_t clock, uint8_t bit_order, uint8_t data_mode);
};

class SPIClass {
 public:
    void begin();
    void beginTransaction(SPISettings settings);
    uint8_t transfer(uint8_t data);
    void endTransaction();
};

extern SPIClass SPI;
