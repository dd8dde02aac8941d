#include "disarmed_flight_software.h"

#include <cmath>

#include "vtvl_params.h"

namespace vtvl {

namespace {
constexpr uint8_t kModeDisarmed = 0;  // VTVL_FLIGHT_MODE_DISARMED
constexpr uint8_t kModeKill = 6;      // VTVL_FLIGHT_MODE_KILL

bool finite_setpoint(const Setpoint& sp) {
    const float v[] = {sp.q[0], sp.q[1], sp.q[2], sp.q[3], sp.roll, sp.pitch, sp.yaw,
                       sp.alt, sp.east, sp.north, sp.throttle};
    for (float x : v) {
        if (!std::isfinite(x)) return false;
    }
    return true;
}
}  // namespace

DisarmedFlightSoftware::DisarmedFlightSoftware() : params_(params::kTable, params::kCount) {}

CommandResult DisarmedFlightSoftware::arm(Reason& why) {
    why.set("arming refused: GNC core not ported yet");
    return CommandResult::denied;
}

CommandResult DisarmedFlightSoftware::disarm(bool, Reason&) {
    return CommandResult::accepted;  // already disarmed; a kill is always accepted
}

CommandResult DisarmedFlightSoftware::set_mode(uint8_t flight_mode, Reason& why) {
    if (flight_mode == kModeDisarmed || flight_mode == kModeKill) return CommandResult::accepted;
    why.set("mode refused: GNC core not ported yet");
    return CommandResult::denied;
}

CommandResult DisarmedFlightSoftware::calibrate(bool, bool, Reason& why) {
    why.set("calibration: GNC core not ported yet");
    return CommandResult::unsupported;
}

CommandResult DisarmedFlightSoftware::set_setpoint(const Setpoint& sp, Reason& why) {
    if (!finite_setpoint(sp)) {
        why.set("setpoint refused: NaN/inf");
        return CommandResult::denied;
    }
    setpoint_ = sp;
    return CommandResult::accepted;
}

bool DisarmedFlightSoftware::get_param(uint16_t index, ParamValue& out) const {
    return params_.get(index, out);
}

bool DisarmedFlightSoftware::set_param(uint16_t index, float value, Reason& why) {
    return params_.set(index, value, armed(), why);
}

ActuatorPwm DisarmedFlightSoftware::fast_step(const ImuSample& imu) {
    imu_ = imu;
    has_imu_ = true;
    now_us_ = imu.time_us;
    ++fast_steps_;
    return ActuatorPwm{};  // disarmed safe values: no controller exists yet
}

ActuatorPwm DisarmedFlightSoftware::service(uint64_t now_us) {
    now_us_ = now_us;
    return ActuatorPwm{};
}

void DisarmedFlightSoftware::on_power(const PowerSample& s) {
    power_ = s;
    has_power_ = true;
}

void DisarmedFlightSoftware::telemetry(TelemetrySnapshot& out) const {
    out = TelemetrySnapshot{};
    out.time_usec = now_us_;
    out.armed = false;
    out.flight_mode = kModeDisarmed;
    out.has_estimate = false;
    out.pwm = ActuatorPwm{};
    out.setpoint = setpoint_;
    out.has_power = has_power_;
    out.power = power_;
    out.has_imu = has_imu_;
    out.imu = imu_;
}

}  // namespace vtvl
