// Test doubles for the Comms tests: a loopback byte stream, RAM storage, a ground
// station that packs (and optionally signs) frames on its own MAVLink channel, and a
// flight software double with scriptable answers. Host-only code: std::vector is fine.
#pragma once

#include <cstring>
#include <vector>

#include "comms.h"
#include "param_store.h"

namespace th {

constexpr uint8_t kVehicleChan = 0;
constexpr uint8_t kDecodeChan = 2;  // parses what the vehicle sent
constexpr uint8_t kGcsChan = 3;     // packs what the ground station sends

struct Loopback : vtvl::ByteIO {
    std::vector<uint8_t> to_vehicle, from_vehicle;
    size_t pos = 0;
    size_t read(uint8_t* buf, size_t max_len) override {
        size_t n = to_vehicle.size() - pos;
        if (n > max_len) n = max_len;
        std::memcpy(buf, to_vehicle.data() + pos, n);
        pos += n;
        return n;
    }
    void write(const uint8_t* buf, size_t len) override {
        from_vehicle.insert(from_vehicle.end(), buf, buf + len);
    }
};

struct RamStorage : vtvl::Storage {
    uint8_t bytes[4096];
    int writes = 0;
    RamStorage() { std::memset(bytes, 0xFF, sizeof(bytes)); }
    bool load(uint32_t off, uint8_t* buf, size_t len) override {
        std::memcpy(buf, bytes + off, len);
        return true;
    }
    bool store(uint32_t off, const uint8_t* buf, size_t len) override {
        std::memcpy(bytes + off, buf, len);
        ++writes;
        return true;
    }
};

inline const vtvl::ParamDef kTable[] = {
    {"GAIN_P", 1, vtvl::ParamType::real32, 1.0f, 0.0f, 5.0f, false, false, false, "1/s"},
    {"LOOP_DIV", 5, vtvl::ParamType::int32, 2.0f, 1.0f, 10.0f, true, false, false, ""},
};

struct TestFsw : vtvl::FlightSoftwareApi {
    vtvl::CommandResult arm_result = vtvl::CommandResult::accepted;
    const char* arm_reason = "";
    bool is_armed = false;
    int disarm_calls = 0;
    bool last_force = false;
    int last_mode = -1;
    bool cal_gyro = false, cal_level = false;
    vtvl::Setpoint last_sp;
    int setpoints = 0;
    vtvl::ParamStore params{kTable, 2};
    vtvl::ActuatorPwm pwm_out;
    std::vector<vtvl::ImuSample> imu;
    int tof = 0, gnss = 0, power = 0;
    uint64_t gcs_hb_us = 0;
    uint8_t mode = 0;

    vtvl::CommandResult arm(vtvl::Reason& why) override {
        why.set(arm_reason);
        if (arm_result == vtvl::CommandResult::accepted) is_armed = true;
        return arm_result;
    }
    vtvl::CommandResult disarm(bool force, vtvl::Reason&) override {
        ++disarm_calls;
        last_force = force;
        is_armed = false;
        return vtvl::CommandResult::accepted;
    }
    vtvl::CommandResult set_mode(uint8_t m, vtvl::Reason& why) override {
        last_mode = m;
        if (m > 6) {
            why.set("no such mode");
            return vtvl::CommandResult::denied;
        }
        mode = m;
        return vtvl::CommandResult::accepted;
    }
    vtvl::CommandResult calibrate(bool g, bool l, vtvl::Reason&) override {
        cal_gyro = g;
        cal_level = l;
        return is_armed ? vtvl::CommandResult::temporarily_rejected : vtvl::CommandResult::accepted;
    }
    vtvl::CommandResult set_setpoint(const vtvl::Setpoint& sp, vtvl::Reason&) override {
        last_sp = sp;
        ++setpoints;
        return vtvl::CommandResult::accepted;
    }
    bool armed() const override { return is_armed; }
    uint16_t param_count() const override { return params.count(); }
    bool get_param(uint16_t i, vtvl::ParamValue& out) const override { return params.get(i, out); }
    int find_param(const char* name) const override { return params.find(name); }
    bool set_param(uint16_t i, float v, vtvl::Reason& why) override {
        return params.set(i, v, is_armed, why);
    }
    vtvl::ActuatorPwm fast_step(const vtvl::ImuSample& s) override {
        imu.push_back(s);
        return pwm_out;
    }
    vtvl::ActuatorPwm service(uint64_t) override { return pwm_out; }
    void on_tof(const vtvl::TofSample&) override { ++tof; }
    void on_gnss(const vtvl::GnssSample&) override { ++gnss; }
    void on_power(const vtvl::PowerSample&) override { ++power; }
    void on_gcs_heartbeat(uint64_t now_us) override { gcs_hb_us = now_us; }
    void telemetry(vtvl::TelemetrySnapshot& out) const override {
        out = vtvl::TelemetrySnapshot{};
        out.armed = is_armed;
        out.flight_mode = mode;
        out.has_estimate = true;
        out.q = {0.70710678f, 0.0f, -0.70710678f, 0.0f};
        out.pwm = pwm_out;
    }
};

// Ground-station side: packs on kGcsChan, signs when a key is set.
struct Gcs {
    mavlink_signing_t signing{};
    explicit Gcs(const uint8_t* key = nullptr) {
        mavlink_status_t* st = &m_mavlink_status[kGcsChan];
        std::memset(st, 0, sizeof(*st));
        if (key) {
            signing.flags = MAVLINK_SIGNING_FLAG_SIGN_OUTGOING;
            signing.link_id = 7;
            signing.timestamp = 1000000;
            std::memcpy(signing.secret_key, key, 32);
            st->signing = &signing;
        }
    }
    ~Gcs() { m_mavlink_status[kGcsChan].signing = nullptr; }
    static void append(Loopback& io, const mavlink_message_t& msg) {
        uint8_t buf[MAVLINK_MAX_PACKET_LEN];
        const uint16_t n = mavlink_msg_to_send_buffer(buf, &msg);
        io.to_vehicle.insert(io.to_vehicle.end(), buf, buf + n);
    }
    void heartbeat(Loopback& io) {
        mavlink_message_t m;
        mavlink_msg_heartbeat_pack_chan(255, 190, kGcsChan, &m, MAV_TYPE_GCS,
                                        MAV_AUTOPILOT_INVALID, 0, 0, MAV_STATE_ACTIVE);
        append(io, m);
    }
    void command(Loopback& io, uint16_t cmd, float p1 = 0, float p2 = 0, float p3 = 0,
                 float p4 = 0, float p5 = 0, float p6 = 0, float p7 = 0, uint8_t target = 1) {
        mavlink_message_t m;
        mavlink_msg_command_long_pack_chan(255, 190, kGcsChan, &m, target, 1, cmd, 0, p1, p2,
                                           p3, p4, p5, p6, p7);
        append(io, m);
    }
    void param_set(Loopback& io, const char* name, float value) {
        mavlink_message_t m;
        char id[16] = {0};
        std::strncpy(id, name, 16);
        mavlink_msg_param_set_pack_chan(255, 190, kGcsChan, &m, 1, 1, id, value,
                                        MAV_PARAM_TYPE_REAL32);
        append(io, m);
    }
    void param_request_list(Loopback& io) {
        mavlink_message_t m;
        mavlink_msg_param_request_list_pack_chan(255, 190, kGcsChan, &m, 1, 1);
        append(io, m);
    }
};

// Everything the vehicle sent since the last call.
inline std::vector<mavlink_message_t> drain(Loopback& io) {
    std::vector<mavlink_message_t> out;
    for (uint8_t b : io.from_vehicle) {
        mavlink_message_t m;
        mavlink_status_t st;
        if (mavlink_parse_char(kDecodeChan, b, &m, &st)) out.push_back(m);
    }
    io.from_vehicle.clear();
    return out;
}

inline std::vector<mavlink_message_t> of(const std::vector<mavlink_message_t>& v, uint32_t id) {
    std::vector<mavlink_message_t> out;
    for (const auto& m : v) {
        if (m.msgid == id) out.push_back(m);
    }
    return out;
}

}  // namespace th
