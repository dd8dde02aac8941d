// 50 Hz PWM for the ESCs and servos, as the Teensy's analogWrite produces it: with
// analogWriteFrequency(pin, 50) and analogWriteResolution(bits), a value v gives a pulse
// of v / 2^bits of the 20 ms period. The pulse limits are clamps of last resort; the
// mixer decides the real values.
#pragma once

#include <cstdint>

#include "types.h"

namespace vtvl {

struct PwmTiming {
    float frequency_hz = 50.0f;     // ESCs (Skywalker V2) and DS3230 servos: 50 Hz
    uint8_t resolution_bits = 15;   // 0.61 us per count at 50 Hz
};

struct PwmLimits {
    float min_us;
    float max_us;
    float safe_us;   // what goes out when the command is NaN
};

constexpr PwmLimits kEscLimits = {1000.0f, 2000.0f, 1000.0f};    // 1000 us = stopped
constexpr PwmLimits kServoLimits = {1000.0f, 2000.0f, 1500.0f};  // 1500 us = centred

float clamp_pulse_us(float us, const PwmLimits& lim);
uint32_t pulse_us_to_counts(float us, const PwmTiming& t);
float counts_to_pulse_us(uint32_t counts, const PwmTiming& t);

// The five channels in HIL channel order: main, TVC pitch, TVC yaw, roll left, roll right.
struct PwmCounts {
    uint32_t counts[5];
};
PwmCounts actuator_counts(const ActuatorPwm& pwm, const PwmTiming& t);

}  // namespace vtvl
