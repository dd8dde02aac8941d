#include "modes.h"

#include <cmath>
#include <cstring>

#include "fmt.h"
#include "text.h"
#include "vtvl_params.h"

namespace vtvl {
namespace gnc {

namespace {

enum ArmCheck : int { kArmImu = 1, kArmAhrs = 2, kArmTilt = 4, kArmThrottle = 8,
                      kArmBattery = 16, kArmLink = 32 };

// Append "; " (unless first) and text to out.
void append(char* out, size_t len, int& n, const char* text) {
    size_t used = std::strlen(out);
    if (n > 0 && used + 2 < len) {
        out[used++] = ';';
        out[used++] = ' ';
        out[used] = '\0';
    }
    copy_text(out + used, len - used, text);
    ++n;
}

inline double pv(const ParamStore& p, uint16_t i) { return static_cast<double>(p.value(i)); }

}  // namespace

const char* mode_name(FlightMode m) {
    static const char* const kNames[kModeCount] = {"DISARMED", "ARMED_IDLE", "ATTITUDE",
                                                   "ALT_HOLD", "POS_HOLD", "LAND", "KILL"};
    const uint8_t i = static_cast<uint8_t>(m);
    return i < kModeCount ? kNames[i] : "?";
}

int prearm_failures(const PrearmInputs& inp, const ParamStore& p, char* out, size_t out_len) {
    using namespace params;
    if (out_len > 0) out[0] = '\0';
    const int checks = static_cast<int>(p.value(ARM_CHECKS));
    int n = 0;
    char buf[64];
    if (inp.calibrating) append(out, out_len, n, "calibration in progress");
    if ((checks & kArmImu) && !inp.imu_healthy) {
        append(out, out_len, n, "IMU not healthy (no fresh samples)");
    }
    if ((checks & kArmAhrs) && !inp.ahrs_converged) append(out, out_len, n, "AHRS not converged");
    if ((checks & kArmTilt) && !(inp.tilt_rad <= pv(p, ARM_TILT_MAX))) {
        TextBuilder(buf, sizeof(buf)).str("tilt ").fixed(inp.tilt_rad * kRadToDeg, 1)
            .str(" deg above the ").fixed(pv(p, ARM_TILT_MAX) * kRadToDeg, 1).str(" deg limit");
        append(out, out_len, n, buf);
    }
    if ((checks & kArmThrottle) && !(inp.throttle_sp <= pv(p, ARM_THR_MAX))) {
        TextBuilder(buf, sizeof(buf)).str("throttle setpoint ").fixed(inp.throttle_sp, 2)
            .str(" not low (max ").fixed(pv(p, ARM_THR_MAX), 2).str(")");
        append(out, out_len, n, buf);
    }
    if (checks & kArmBattery) {
        if (!inp.has_battery) {
            append(out, out_len, n, "no battery measurement");
        } else if (!(inp.battery_v >= pv(p, ARM_BATT_MIN))) {
            TextBuilder(buf, sizeof(buf)).str("battery ").fixed(inp.battery_v, 2)
                .str(" V below ").fixed(pv(p, ARM_BATT_MIN), 2).str(" V");
            append(out, out_len, n, buf);
        }
    }
    if ((checks & kArmLink) && !inp.link_ok) {
        append(out, out_len, n, "no ground-station link (heartbeat)");
    }
    if (p.value(ACT_CONFIRMED) != 1.0f) {  // not in ARM_CHECKS: it cannot be switched off
        append(out, out_len, n, "actuators not confirmed: set ACT_CONFIRMED 1");
    }
    return n;
}

bool check_mode_change(FlightMode current, FlightMode requested, bool pos_ok, bool alt_ok,
                       const char*& reason) {
    reason = "";
    if (requested == current || requested == FlightMode::KILL) return true;
    if (current == FlightMode::KILL) {
        reason = "killed: disarm first";
    } else if (requested == FlightMode::DISARMED) {
        reason = "use disarm";
    } else if (current == FlightMode::DISARMED) {
        reason = "not armed";
    } else if (requested == FlightMode::ARMED_IDLE && is_flying(current)) {
        reason = "cannot go to idle in flight: land";
    } else if (requested == FlightMode::POS_HOLD && !pos_ok) {
        reason = "position hold needs a valid GNSS position";
    } else if ((requested == FlightMode::ALT_HOLD || requested == FlightMode::POS_HOLD) &&
               !alt_ok) {
        reason = "altitude hold needs a valid altitude (ToF)";
    } else {
        return true;
    }
    return false;
}

void FailsafeMonitor::configure(const ParamStore& p) {
    using namespace params;
    imu_timeout_us = pv(p, FS_IMU_TIMEOUT) * 1e6;
    link_timeout_us = pv(p, FS_LINK_TIMEOUT) * 1e6;
    link_kill = static_cast<int>(p.value(FS_LINK_ACT)) == 1;
    tilt_max = pv(p, FS_TILT_MAX);
    tilt_time_us = pv(p, FS_TILT_TIME) * 1e6;
    batt_low = pv(p, FS_BATT_LOW);
    batt_time_us = pv(p, FS_BATT_TIME) * 1e6;
    gnss_timeout_us = pv(p, FS_GNSS_TIMEOUT) * 1e6;
    tof_timeout_us = pv(p, FS_TOF_TIMEOUT) * 1e6;
}

uint16_t FailsafeMonitor::update(int64_t now, FlightMode mode, int64_t last_imu_us,
                                 int64_t last_link_us, double tilt_rad, bool has_battery,
                                 double battery_v, int64_t last_gnss_us, int64_t last_tof_us,
                                 bool& has_action, FlightMode& action, char* reason,
                                 size_t reason_len) {
    if (boot_us == kNever) boot_us = now;
    const int64_t boot = boot_us;
    const uint8_t m = static_cast<uint8_t>(mode);
    const bool armed = m >= 1 && m <= 5;
    const bool flying = m >= 2 && m <= 5;
    uint16_t flags = 0;
    has_action = false;
    if (reason_len > 0) reason[0] = '\0';
    auto set = [&](FlightMode a, const char* text) {
        has_action = true;
        action = a;
        copy_text(reason, reason_len, text);
    };
    auto since = [&](int64_t last) {
        return static_cast<double>(now - (last != kNever ? last : boot));
    };
    char buf[64];

    if (mode == FlightMode::POS_HOLD && since(last_gnss_us) > gnss_timeout_us) {
        flags |= kFsGnssLost;
        set(FlightMode::ALT_HOLD, "GNSS lost: altitude hold");
    }
    if ((mode == FlightMode::ALT_HOLD || mode == FlightMode::POS_HOLD) &&
        since(last_tof_us) > tof_timeout_us) {
        flags |= kFsTofInvalid;
        set(FlightMode::LAND, "ToF altitude invalid: land");
    }
    if (has_battery && battery_v < batt_low) {
        if (batt_since_us == kNever) batt_since_us = now;
        if (static_cast<double>(now - batt_since_us) >= batt_time_us) {
            flags |= kFsLowBattery;
            if (flying && mode != FlightMode::LAND) {
                TextBuilder(buf, sizeof(buf)).str("battery low ").fixed(battery_v, 1)
                    .str(" V: land");
                set(FlightMode::LAND, buf);
            }
        }
    } else {
        batt_since_us = kNever;
    }
    bool kill_link = false;
    if (since(last_link_us) > link_timeout_us) {
        flags |= kFsLinkLost;
        if (flying && mode != FlightMode::LAND) {
            if (link_kill) {
                kill_link = true;
            } else {
                set(FlightMode::LAND, "ground link lost: land");
            }
        } else if (mode == FlightMode::ARMED_IDLE) {
            set(FlightMode::DISARMED, "ground link lost on the pad: disarm");
        }
    }
    if (kill_link) set(FlightMode::KILL, "ground link lost: kill");

    if (armed && !(tilt_rad <= tilt_max)) {
        if (tilt_since_us == kNever) tilt_since_us = now;
        if (static_cast<double>(now - tilt_since_us) >= tilt_time_us) {
            flags |= kFsTilt;
            TextBuilder(buf, sizeof(buf)).str("tilt ").fixed(tilt_rad * kRadToDeg, 0)
                .str(" deg beyond limit: kill");
            set(FlightMode::KILL, buf);
        }
    } else {
        tilt_since_us = kNever;
    }
    const double stale = since(last_imu_us);
    if (stale > imu_timeout_us) {
        flags |= kFsImuStale;
        if (armed) {
            TextBuilder(buf, sizeof(buf)).str("IMU stale for ").fixed(stale / 1e3, 0)
                .str(" ms: kill");
            set(FlightMode::KILL, buf);
        }
    }
    return flags;
}

void ThrustLossDetector::configure(const ParamStore& p) {
    using namespace params;
    enabled = static_cast<int>(p.value(FS_THR_ENABLE)) == 1;
    time_us = pv(p, FS_THR_TIME) * 1e6;
    sat_margin = p.value(FS_THR_SAT);
    sink_m_s = static_cast<est_t>(pv(p, FS_THR_SINK));
    tilt_max_rad = static_cast<est_t>(pv(p, FS_THR_TILT));
}

bool ThrustLossDetector::condition(ctl_t thrust_sp, ctl_t thrust_max, est_t alt_m,
                                   est_t alt_sp_m, est_t climb_m_s, est_t tilt_rad) const {
    // compared in double, as the mirror does
    return static_cast<double>(thrust_sp) >=
               static_cast<double>(thrust_max) - static_cast<double>(sat_margin) &&
           climb_m_s < -sink_m_s && alt_m < alt_sp_m && tilt_rad < tilt_max_rad;
}

bool ThrustLossDetector::update(int64_t now_us, FlightMode mode, ctl_t thrust_sp,
                                ctl_t thrust_max, est_t alt_m, est_t alt_sp_m, est_t climb_m_s,
                                est_t tilt_rad) {
    if (tripped) return false;
    const bool alt_loop = mode == FlightMode::ALT_HOLD || mode == FlightMode::POS_HOLD ||
                          mode == FlightMode::LAND;
    if (!(enabled && alt_loop &&
          condition(thrust_sp, thrust_max, alt_m, alt_sp_m, climb_m_s, tilt_rad))) {
        since_us = kNever;
        return false;
    }
    if (since_us == kNever) since_us = now_us;
    if (static_cast<double>(now_us - since_us) >= time_us) {
        tripped = true;
        return true;
    }
    return false;
}

}  // namespace gnc
}  // namespace vtvl
