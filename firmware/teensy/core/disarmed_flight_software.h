// The flight software until the GNC core is ported from groundstation/gnc_mirror/: it
// holds the real parameter table and the active setpoint, takes the sensor samples, and
// keeps every output at its disarmed safe value (EDFs 1000 us, TVC servos 1500 us).
// It refuses to arm, with a STATUSTEXT saying why, because there is no controller to fly
// with. It never reports an attitude or position (has_estimate false): there is no
// estimator yet, and invented numbers would be worse than none.
#pragma once

#include "flight_software_api.h"
#include "param_store.h"

namespace vtvl {

class DisarmedFlightSoftware final : public FlightSoftwareApi {
 public:
    DisarmedFlightSoftware();

    CommandResult arm(Reason& why) override;
    CommandResult disarm(bool force, Reason& why) override;
    CommandResult set_mode(uint8_t flight_mode, Reason& why) override;
    CommandResult calibrate(bool gyro_bias, bool level, Reason& why) override;
    CommandResult set_setpoint(const Setpoint& sp, Reason& why) override;
    bool armed() const override { return false; }

    uint16_t param_count() const override { return params_.count(); }
    bool get_param(uint16_t index, ParamValue& out) const override;
    int find_param(const char* name) const override { return params_.find(name); }
    bool set_param(uint16_t index, float value, Reason& why) override;

    ActuatorPwm fast_step(const ImuSample& imu) override;
    ActuatorPwm service(uint64_t now_us) override;
    void on_tof(const TofSample& s) override { tof_ = s; }
    void on_gnss(const GnssSample& s) override { gnss_ = s; }
    void on_power(const PowerSample& s) override;
    void on_gcs_heartbeat(uint64_t now_us) override { last_gcs_us_ = now_us; }
    void telemetry(TelemetrySnapshot& out) const override;

    const ParamStore& params() const { return params_; }
    uint64_t fast_steps() const { return fast_steps_; }

 private:
    ParamStore params_;
    Setpoint setpoint_;
    ImuSample imu_;
    bool has_imu_ = false;
    TofSample tof_;
    GnssSample gnss_;
    PowerSample power_;
    bool has_power_ = false;
    uint64_t last_gcs_us_ = 0;
    uint64_t now_us_ = 0;
    uint64_t fast_steps_ = 0;
};

}  // namespace vtvl
