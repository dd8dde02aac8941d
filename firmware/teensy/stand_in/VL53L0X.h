// STAND-IN for Pololu's VL53L0X Arduino library (pololu/VL53L0X, declared in
// platformio.ini): only the members the Teensy layer's tof.h calls, with the library's
// signatures and register value.
#pragma once

#include <cstdint>

class VL53L0X {
 public:
    enum regAddr : uint8_t { RESULT_INTERRUPT_STATUS = 0x13 };
    bool init(bool io_2v8 = true);
    void setTimeout(uint16_t timeout);
    bool setMeasurementTimingBudget(uint32_t budget_us);
    void startContinuous(uint32_t period_ms = 0);
    uint8_t readReg(uint8_t reg);
    uint16_t readRangeContinuousMillimeters();
    bool timeoutOccurred();
};
