// STAND-IN for Teensyduino's EEPROM.h (see Arduino.h): only what the Teensy layer calls.
#pragma once

#include <cstdint>

class EEPROMClass {
 public:
    uint8_t read(int idx);
    void update(int idx, uint8_t val);
    uint16_t length();
};

extern EEPROMClass EEPROM;
