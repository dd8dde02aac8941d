// PID with derivative on measurement, derivative low-pass, clamped conditional integrator
// and NaN/inf guards (groundstation/gnc_mirror/pid.py). PidInfo carries VTVL_CONTROLLER's
// fields.
#pragma once

#include <cmath>

#include "gnc_real.h"

namespace vtvl {
namespace gnc {

struct PidInfo {
    ctl_t setpoint = 0, measurement = 0, error = 0, p = 0, i = 0, d = 0, ff = 0, output = 0;
    bool saturated = false;
    bool valid = true;  // false: a non-finite input was ignored, output held
};

class Pid {
 public:
    Pid(ctl_t out_min_ = -INFINITY, ctl_t out_max_ = INFINITY)
        : out_min(out_min_), out_max(out_max_) {}
    // i_max/out_min/out_max/d_lpf_hz: NAN leaves them unchanged (Python's None).
    void configure(ctl_t kp_, ctl_t ki_, ctl_t kd_, ctl_t i_max_ = NAN, ctl_t out_min_ = NAN,
                   ctl_t out_max_ = NAN, ctl_t d_lpf_hz_ = NAN);
    void set_limits(ctl_t lo, ctl_t hi) {
        out_min = lo;
        out_max = hi;
    }
    void reset(ctl_t integral_ = 0);
    // measurement_rate: NAN-free pointer semantics -- has_rate false = differentiate.
    ctl_t update(ctl_t setpoint, ctl_t measurement, ctl_t dt_s, PidInfo& info, ctl_t ff = 0,
                 bool has_rate = false, ctl_t measurement_rate = 0);

    ctl_t kp = 0, ki = 0, kd = 0;
    ctl_t i_max = INFINITY;
    ctl_t out_min, out_max;
    ctl_t d_lpf_hz = 0;  // <= 0: off
    ctl_t integral = 0, d_filtered = 0, prev_measurement = 0, output = 0;
    bool initialised = false;

 private:
    ctl_t alpha_dt_ = -1, alpha_ = 1;
};

}  // namespace gnc
}  // namespace vtvl
