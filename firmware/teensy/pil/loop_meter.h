// Instruction meter for the PIL image: a FlightSoftwareApi that forwards every call to
// the real flight software and counts the SysTick clocks spent in fast_step(), the
// fast-loop iteration (AHRS, navigation, control, mixer: everything behind the API).
// Under QEMU -icount shift=0 a count is board::kInsnPerTick guest instructions.
#pragma once

#include <cstdint>

#include "board.h"
#include "flight_software_api.h"

namespace pil {

// Running mean and max of a per-event instruction count.
struct InsnStat {
    uint64_t total = 0;
    uint32_t count = 0;
    uint32_t max = 0;
    void add(uint64_t ticks) {
        const uint64_t insn = ticks * board::kInsnPerTick;
        total += insn;
        ++count;
        if (insn > max) max = insn > 0x7FFFFFFFu ? 0x7FFFFFFFu : static_cast<uint32_t>(insn);
    }
    int32_t mean() const { return count ? static_cast<int32_t>(total / count) : 0; }
};

class MeteredFlightSoftware final : public vtvl::FlightSoftwareApi {
 public:
    explicit MeteredFlightSoftware(vtvl::FlightSoftwareApi& inner) : inner_(inner) {}

    vtvl::CommandResult arm(vtvl::Reason& why) override { return inner_.arm(why); }
    vtvl::CommandResult disarm(bool force, vtvl::Reason& why) override {
        return inner_.disarm(force, why);
    }
    vtvl::CommandResult set_mode(uint8_t m, vtvl::Reason& why) override {
        return inner_.set_mode(m, why);
    }
    vtvl::CommandResult calibrate(bool gyro, bool level, vtvl::Reason& why) override {
        return inner_.calibrate(gyro, level, why);
    }
    vtvl::CommandResult set_setpoint(const vtvl::Setpoint& sp, vtvl::Reason& why) override {
        return inner_.set_setpoint(sp, why);
    }
    bool armed() const override { return inner_.armed(); }
    uint16_t param_count() const override { return inner_.param_count(); }
    bool get_param(uint16_t i, vtvl::ParamValue& out) const override {
        return inner_.get_param(i, out);
    }
    int find_param(const char* name) const override { return inner_.find_param(name); }
    bool set_param(uint16_t i, float v, vtvl::Reason& why) override {
        return inner_.set_param(i, v, why);
    }
    vtvl::ActuatorPwm fast_step(const vtvl::ImuSample& imu) override {
        const uint64_t t0 = board::ticks();
        const vtvl::ActuatorPwm out = inner_.fast_step(imu);
        fast_.add(board::ticks() - t0);
        last_imu_us_ = imu.time_us;
        return out;
    }
    vtvl::ActuatorPwm service(uint64_t now_us) override { return inner_.service(now_us); }
    void on_tof(const vtvl::TofSample& s) override { inner_.on_tof(s); }
    void on_gnss(const vtvl::GnssSample& s) override { inner_.on_gnss(s); }
    void on_power(const vtvl::PowerSample& s) override { inner_.on_power(s); }
    void on_gcs_heartbeat(uint64_t now_us) override { inner_.on_gcs_heartbeat(now_us); }
    void telemetry(vtvl::TelemetrySnapshot& out) const override { inner_.telemetry(out); }
    bool pop_status(uint8_t& severity, char* text, size_t len) override {
        return inner_.pop_status(severity, text, len);
    }

    const InsnStat& fast() const { return fast_; }
    uint64_t last_imu_us() const { return last_imu_us_; }

 private:
    vtvl::FlightSoftwareApi& inner_;
    InsnStat fast_;
    uint64_t last_imu_us_ = 0;
};

}  // namespace pil
