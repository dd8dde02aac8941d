#include "mpu9250.h"

namespace vtvl {

using namespace mpu9250;

namespace {
constexpr float kPi = 3.14159265358979f;
constexpr float kG = 9.80665f;  // standard gravity, as groundstation.vehicle.G_M_S2
}  // namespace

void Mpu9250::write_reg(uint8_t reg, uint8_t value) {
    uint8_t buf[2] = {static_cast<uint8_t>(reg & 0x7F), value};
    spi_.transfer(buf, buf, 2);
}

uint8_t Mpu9250::read_reg(uint8_t reg) {
    uint8_t buf[2] = {static_cast<uint8_t>(reg | kReadFlag), 0};
    spi_.transfer(buf, buf, 2);
    return buf[1];
}

Mpu9250::Status Mpu9250::begin() {
    ready_ = false;
    spi_.set_clock_hz(kSetupClockHz);
    write_reg(PWR_MGMT_1, 0x80);   // H_RESET
    spi_.delay_ms(100);
    write_reg(PWR_MGMT_1, 0x01);   // CLKSEL 1: PLL from the gyro when ready
    write_reg(USER_CTRL, 0x10);    // I2C_IF_DIS: SPI only, the I2C slave cannot wake
    spi_.delay_ms(10);
    who_am_i_ = read_reg(WHO_AM_I);
    if (who_am_i_ != kWhoAmIValue) return Status::bad_who_am_i;

    const uint8_t writes[][2] = {
        {PWR_MGMT_2, 0x00},  // all accel and gyro axes on
        {CONFIG, static_cast<uint8_t>(cfg_.gyro_dlpf_cfg & 0x07)},
        {GYRO_CONFIG, static_cast<uint8_t>(static_cast<uint8_t>(cfg_.gyro_range) << 3)},  // FCHOICE_B 0: DLPF on
        {ACCEL_CONFIG, static_cast<uint8_t>(static_cast<uint8_t>(cfg_.accel_range) << 3)},
        {ACCEL_CONFIG2, static_cast<uint8_t>(cfg_.accel_dlpf_cfg & 0x07)},  // fchoice_b 0
        {SMPLRT_DIV, cfg_.sample_rate_div},
        {INT_PIN_CFG, 0x10},  // INT_ANYRD_2CLEAR: the burst read clears data-ready
        {INT_ENABLE, 0x01},   // RAW_RDY_EN: data-ready on the INT pin, for the scheduler
    };
    for (const auto& w : writes) write_reg(w[0], w[1]);
    for (const auto& w : writes) {
        if (read_reg(w[0]) != w[1]) return Status::verify_failed;
    }
    spi_.set_clock_hz(kReadClockHz);
    ready_ = true;
    return Status::ok;
}

Mpu9250Raw Mpu9250::decode(const uint8_t d[14]) {
    auto be16 = [&](int i) {
        return static_cast<int16_t>(static_cast<uint16_t>(d[i] << 8 | d[i + 1]));
    };
    Mpu9250Raw r;
    r.accel[0] = be16(0);
    r.accel[1] = be16(2);
    r.accel[2] = be16(4);
    r.temp = be16(6);
    r.gyro[0] = be16(8);
    r.gyro[1] = be16(10);
    r.gyro[2] = be16(12);
    return r;
}

float Mpu9250::gyro_rad_s_per_count() const {
    // 131, 65.5, 32.8, 16.4 LSB per deg/s: full scale 250 << range over 32768 counts
    const float full_scale_dps = 250.0f * static_cast<float>(1 << static_cast<uint8_t>(cfg_.gyro_range));
    return full_scale_dps / 32768.0f * (kPi / 180.0f);
}

float Mpu9250::accel_m_s2_per_count() const {
    const float full_scale_g = 2.0f * static_cast<float>(1 << static_cast<uint8_t>(cfg_.accel_range));
    return full_scale_g / 32768.0f * kG;
}

ImuSample Mpu9250::to_body(const Mpu9250Raw& raw, uint64_t time_us) const {
    const float g = gyro_rad_s_per_count(), a = accel_m_s2_per_count();
    ImuSample s;
    s.time_us = time_us;
    for (int i = 0; i < 3; ++i) {
        const uint8_t src = kSensorToBody.axis[i];
        const float sign = static_cast<float>(kSensorToBody.sign[i]);
        s.gyro_rad_s[i] = sign * g * static_cast<float>(raw.gyro[src]);
        s.accel_m_s2[i] = sign * a * static_cast<float>(raw.accel[src]);
    }
    return s;
}

bool Mpu9250::read(uint64_t time_us, ImuSample& out, float* temperature) {
    if (!ready_) return false;
    uint8_t buf[15] = {static_cast<uint8_t>(ACCEL_XOUT_H | kReadFlag)};
    spi_.transfer(buf, buf, sizeof(buf));  // address byte then 14 data bytes, one burst
    const Mpu9250Raw raw = decode(buf + 1);
    out = to_body(raw, time_us);
    if (temperature) *temperature = temperature_c(raw.temp);
    return true;
}

}  // namespace vtvl
