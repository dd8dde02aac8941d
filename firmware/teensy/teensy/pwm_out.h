// The five 50 Hz PWM outputs. Safe values go out first thing at boot: the ESCs arm only
// on a 1000 us signal, and the servos hold centre.
#pragma once

#include <Arduino.h>

#include "pins.h"
#include "pwm.h"

class PwmOut {
 public:
    void begin() {
        analogWriteResolution(timing_.resolution_bits);
        for (uint8_t pin : kPins) analogWriteFrequency(pin, timing_.frequency_hz);
        write(vtvl::ActuatorPwm{});
    }
    void write(const vtvl::ActuatorPwm& pwm) {
        const vtvl::PwmCounts c = vtvl::actuator_counts(pwm, timing_);
        for (int i = 0; i < 5; ++i) analogWrite(kPins[i], static_cast<int>(c.counts[i]));
    }

 private:
    static constexpr uint8_t kPins[5] = {vtvl_pins::kPwmMain, vtvl_pins::kPwmTvcPitch,
                                         vtvl_pins::kPwmTvcYaw, vtvl_pins::kPwmRollLeft,
                                         vtvl_pins::kPwmRollRight};
    vtvl::PwmTiming timing_;
};
