// Teensy 4.1 wiring of the reference vehicle. All five PWM pins are FlexPWM outputs; each
// gets analogWriteFrequency(pin, 50) because pins sharing a timer share its frequency.
#pragma once

#include <cstdint>

namespace vtvl_pins {
constexpr uint8_t kImuCs = 10;          // MPU-9250 chip select (SPI0: 11 MOSI, 12 MISO, 13 SCK)
constexpr uint8_t kImuInt = 9;          // MPU-9250 INT (data ready), optional
constexpr uint8_t kPwmMain = 2;         // main EDF ESC
constexpr uint8_t kPwmTvcPitch = 3;     // TVC pitch servo
constexpr uint8_t kPwmTvcYaw = 4;       // TVC yaw servo
constexpr uint8_t kPwmRollLeft = 5;     // left roll fan ESC
constexpr uint8_t kPwmRollRight = 6;    // right roll fan ESC
// GNSS on Serial1 (pins 0/1) at 9600 baud; SBUS on Serial2 RX (pin 7); ToF on Wire (18/19).
}  // namespace vtvl_pins
