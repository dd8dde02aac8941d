// STAND-IN for Teensyduino's Wire.h (see Arduino.h): only what the Teensy layer calls.
#pragma once

#include <cstdint>

class TwoWire {
 public:
    void begin();
    void setClock(uint32_t frequency);
};

extern TwoWire Wire;
