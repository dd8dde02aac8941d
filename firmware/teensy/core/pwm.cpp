#include "pwm.h"

#include <cmath>

namespace vtvl {

float clamp_pulse_us(float us, const PwmLimits& lim) {
    if (!std::isfinite(us)) return lim.safe_us;
    if (us < lim.min_us) return lim.min_us;
    if (us > lim.max_us) return lim.max_us;
    return us;
}

uint32_t pulse_us_to_counts(float us, const PwmTiming& t) {
    const float full = static_cast<float>(1u << t.resolution_bits);
    const float period_us = 1e6f / t.frequency_hz;
    float c = us / period_us * full + 0.5f;  // round to nearest count
    if (!(c > 0.0f)) return 0;
    if (c > full) c = full;
    return static_cast<uint32_t>(c);
}

float counts_to_pulse_us(uint32_t counts, const PwmTiming& t) {
    const float full = static_cast<float>(1u << t.resolution_bits);
    return static_cast<float>(counts) / full * (1e6f / t.frequency_hz);
}

PwmCounts actuator_counts(const ActuatorPwm& pwm, const PwmTiming& t) {
    PwmCounts out;
    out.counts[0] = pulse_us_to_counts(clamp_pulse_us(pwm.main_us, kEscLimits), t);
    out.counts[1] = pulse_us_to_counts(clamp_pulse_us(pwm.tvc_pitch_us, kServoLimits), t);
    out.counts[2] = pulse_us_to_counts(clamp_pulse_us(pwm.tvc_yaw_us, kServoLimits), t);
    out.counts[3] = pulse_us_to_counts(clamp_pulse_us(pwm.roll_left_us, kEscLimits), t);
    out.counts[4] = pulse_us_to_counts(clamp_pulse_us(pwm.roll_right_us, kEscLimits), t);
    return out;
}

}  // namespace vtvl
