#include "pid.h"

namespace vtvl {
namespace gnc {

void Pid::configure(ctl_t kp_, ctl_t ki_, ctl_t kd_, ctl_t i_max_, ctl_t out_min_,
                    ctl_t out_max_, ctl_t d_lpf_hz_) {
    kp = kp_;
    ki = ki_;
    kd = kd_;
    if (!std::isnan(i_max_)) i_max = i_max_;
    if (!std::isnan(out_min_)) out_min = out_min_;
    if (!std::isnan(out_max_)) out_max = out_max_;
    if (!std::isnan(d_lpf_hz_)) {
        d_lpf_hz = d_lpf_hz_;
        alpha_dt_ = -1;
    }
    // Python: min(i_max, max(-i_max, integral))
    const ctl_t lo = integral > -i_max ? integral : -i_max;
    integral = i_max < lo ? i_max : lo;
}

void Pid::reset(ctl_t integral_) {
    const ctl_t lo = integral_ > -i_max ? integral_ : -i_max;
    integral = i_max < lo ? i_max : lo;
    d_filtered = 0;
    prev_measurement = 0;
    output = 0;
    initialised = false;
}

ctl_t Pid::update(ctl_t setpoint, ctl_t measurement, ctl_t dt_s, PidInfo& info, ctl_t ff,
                  bool has_rate, ctl_t measurement_rate) {
    ctl_t fin = (setpoint - setpoint) + (measurement - measurement) + (ff - ff) + (dt_s - dt_s);
    if (has_rate) fin += measurement_rate - measurement_rate;
    if (!(fin == 0 && dt_s > 0)) {
        info = PidInfo{setpoint, measurement, 0, 0, integral, 0, 0, output, false, false};
        return output;
    }
    const ctl_t error = setpoint - measurement;
    const ctl_t p = kp * error;
    ctl_t raw_d;
    if (has_rate) {
        raw_d = -measurement_rate;
    } else if (initialised) {
        raw_d = -(measurement - prev_measurement) / dt_s;
    } else {
        raw_d = 0;
    }
    if (d_lpf_hz > 0) {
        if (dt_s != alpha_dt_) {
            alpha_ = 1 - std::exp(-2 * static_cast<ctl_t>(kPi) * d_lpf_hz * dt_s);
            alpha_dt_ = dt_s;
        }
        if (initialised) {
            d_filtered += alpha_ * (raw_d - d_filtered);
        } else {
            d_filtered = raw_d;
        }
    } else {
        d_filtered = raw_d;
    }
    const ctl_t d = kd * d_filtered;
    ctl_t i = integral;
    const ctl_t unsat = p + i + d + ff;
    const ctl_t di = ki * error * dt_s;
    ctl_t out;
    bool saturated, integrate;
    if (unsat > out_max) {
        out = out_max;
        saturated = true;
        integrate = di < 0;
    } else if (unsat < out_min) {
        out = out_min;
        saturated = true;
        integrate = di > 0;
    } else {
        out = unsat;
        saturated = false;
        integrate = true;
    }
    if (integrate) {
        i += di;
        if (i > i_max) {
            i = i_max;
        } else if (i < -i_max) {
            i = -i_max;
        }
        integral = i;
    }
    prev_measurement = measurement;
    initialised = true;
    output = out;
    info = PidInfo{setpoint, measurement, error, p, i, d, ff, out, saturated, true};
    return out;
}

}  // namespace gnc
}  // namespace vtvl
