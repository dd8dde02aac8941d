// MPU-9250 over SPI: reset, WHO_AM_I, ranges, DLPF, sample rate, and the 14-byte burst
// read from ACCEL_XOUT_H scaled to SI in body axes. The magnetometer (AK8963 behind the
// chip's I2C master) is never enabled: VEHICLE.md rules it out near the ESC wiring.
//
// Sensor-to-body mapping (the one place it is defined; VEHICLE.md defect 1): the board
// is mounted with the chip's +Z toward the nose and its +X toward body right, so
//     x_B = +Z_s,  y_B = +X_s,  z_B = +Y_s
// a cyclic permutation (right-handed, det +1). Upright at rest the accelerometer then
// reads +g along x_B, as ImuSample expects. A different mounting changes only
// kSensorToBody below.
#pragma once

#include <cstdint>

#include "spi_bus.h"
#include "types.h"

namespace vtvl {

namespace mpu9250 {
// Register map (MPU-9250 Register Map rev 1.6).
constexpr uint8_t SMPLRT_DIV = 0x19;
constexpr uint8_t CONFIG = 0x1A;
constexpr uint8_t GYRO_CONFIG = 0x1B;
constexpr uint8_t ACCEL_CONFIG = 0x1C;
constexpr uint8_t ACCEL_CONFIG2 = 0x1D;
constexpr uint8_t INT_PIN_CFG = 0x37;
constexpr uint8_t INT_ENABLE = 0x38;
constexpr uint8_t ACCEL_XOUT_H = 0x3B;
constexpr uint8_t USER_CTRL = 0x6A;
constexpr uint8_t PWR_MGMT_1 = 0x6B;
constexpr uint8_t PWR_MGMT_2 = 0x6C;
constexpr uint8_t WHO_AM_I = 0x75;
constexpr uint8_t kWhoAmIValue = 0x71;
constexpr uint8_t kReadFlag = 0x80;
constexpr uint32_t kSetupClockHz = 1000000;   // datasheet: config registers at <= 1 MHz
constexpr uint32_t kReadClockHz = 20000000;   // sensor and interrupt registers <= 20 MHz

// One signed axis pick per body axis: body[i] = sign[i] * sensor[axis[i]].
struct AxisMap {
    uint8_t axis[3];
    int8_t sign[3];
};
constexpr AxisMap kSensorToBody = {{2, 0, 1}, {1, 1, 1}};
}  // namespace mpu9250

enum class GyroRange : uint8_t { dps250 = 0, dps500 = 1, dps1000 = 2, dps2000 = 3 };
enum class AccelRange : uint8_t { g2 = 0, g4 = 1, g8 = 2, g16 = 3 };

struct Mpu9250Config {
    // +-1000 deg/s keeps a tumble on scale with 0.03 deg/s per count; +-8 g leaves room
    // for EDF vibration on top of the ~1.5 g of full thrust.
    GyroRange gyro_range = GyroRange::dps1000;
    AccelRange accel_range = AccelRange::g8;
    uint8_t gyro_dlpf_cfg = 2;     // CONFIG.DLPF_CFG 2: 92 Hz bandwidth, 1 kHz internal rate
    uint8_t accel_dlpf_cfg = 2;    // ACCEL_CONFIG2.A_DLPFCFG 2: 99 Hz bandwidth
    uint8_t sample_rate_div = 0;   // 1 kHz / (1 + div): 1 kHz, the fast loop uses 500 Hz
};

struct Mpu9250Raw {
    int16_t accel[3];   // sensor axes, counts
    int16_t temp;
    int16_t gyro[3];
};

class Mpu9250 {
 public:
    enum class Status : uint8_t { ok, bad_who_am_i, verify_failed };

    Mpu9250(SpiBus& spi, const Mpu9250Config& cfg = {}) : spi_(spi), cfg_(cfg) {}

    // Reset and configure; checks WHO_AM_I and reads every written register back.
    Status begin();
    uint8_t who_am_i() const { return who_am_i_; }
    // One burst read of the 14 data bytes; time_us stamps the sample.
    bool read(uint64_t time_us, ImuSample& out, float* temperature_c = nullptr);

    // Pure parts, exposed for the tests.
    static Mpu9250Raw decode(const uint8_t data[14]);
    float gyro_rad_s_per_count() const;
    float accel_m_s2_per_count() const;
    ImuSample to_body(const Mpu9250Raw& raw, uint64_t time_us) const;
    static float temperature_c(int16_t raw) { return raw / 333.87f + 21.0f; }

 private:
    void write_reg(uint8_t reg, uint8_t value);
    uint8_t read_reg(uint8_t reg);

    SpiBus& spi_;
    Mpu9250Config cfg_;
    uint8_t who_am_i_ = 0;
    bool ready_ = false;
};

}  // namespace vtvl
