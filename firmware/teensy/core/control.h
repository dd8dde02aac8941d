// Attitude, altitude and position control (groundstation/gnc_mirror/control.py):
// swing-twist quaternion attitude error (tilt by TVC, torsion by the roll fans), angle ->
// rate -> normalised command; altitude -> main thrust with hover feed-forward and tilt
// compensation; ENU position -> norm-limited tilt setpoint.
#pragma once

#include "gnc_real.h"
#include "param_store.h"
#include "pid.h"
#include "quat.h"

namespace vtvl {
namespace gnc {

// (torsion about x_B, tilt y, tilt z), rad.
EVec3 attitude_error(const EQuat& q, const EQuat& q_sp);
EQuat heading_quat(est_t heading_rad);
EQuat attitude_from_tilt(est_t tilt_east_rad, est_t tilt_north_rad, est_t heading_rad);

struct AttitudeInfo {
    ctl_t error_rad[3] = {0, 0, 0};
    ctl_t rate_sp_rad_s[3] = {0, 0, 0};
    ctl_t command[3] = {0, 0, 0};
    PidInfo rate[3];
    uint8_t saturation = 0;  // VTVL_SATURATION_RATE_SETPOINT when a rate setpoint was clamped
    ctl_t kp_angle[3] = {0, 0, 0};
    // The angle loop's record per axis (built on demand, as the mirror's property).
    PidInfo angle(int axis) const;
};

class AttitudeController {
 public:
    AttitudeController();
    void configure(const ParamStore& p);
    void set_roll_limits(ctl_t lo, ctl_t hi) { rate[0].set_limits(lo, hi); }
    void reset() {
        for (Pid& r : rate) r.reset();
    }
    void update(const EQuat& q, const EQuat& q_sp, const EVec3& rates_body, ctl_t dt_s,
                ctl_t u[3], AttitudeInfo& info);

    ctl_t kp_angle[3] = {3, 3, 3};
    ctl_t rate_max_rad_s = 2;
    Pid rate[3];
};

class AltitudeController {
 public:
    void configure(const ParamStore& p);
    void reset() { pid.reset(); }
    // Upper thrust clamp (THR_MAX; FS_THR_MAX once thrust is lost, modes.h).
    void set_thrust_max(ctl_t thrust_max) {
        thr_max = thrust_max;
        pid.set_limits(thr_min, thrust_max);
    }
    // Returns the thrust fraction; saturated set when clamped.
    ctl_t update(ctl_t alt_sp_m, ctl_t alt_m, ctl_t climb_m_s, ctl_t tilt_rad, ctl_t dt_s,
                 PidInfo& info, bool& saturated);

    Pid pid;
    ctl_t hover = static_cast<ctl_t>(0.64);
    ctl_t tilt_max_rad = static_cast<ctl_t>(45.0 * kDegToRad);
    ctl_t thr_min = 0, thr_max = 1;
};

class PositionController {
 public:
    void configure(const ParamStore& p);
    void reset() {
        east.reset();
        north.reset();
    }
    // Returns whether saturated; tilt = (east, north) rad.
    bool update(const ctl_t sp_en[2], const ctl_t pos_en[2], const ctl_t vel_en[2], ctl_t dt_s,
                ctl_t tilt[2], PidInfo& east_info, PidInfo& north_info);

    Pid east, north;
    ctl_t tilt_max_rad = static_cast<ctl_t>(15.0 * kDegToRad);
};

}  // namespace gnc
}  // namespace vtvl
