#include <cstring>
#include <vector>

#include "mpu9250.h"
#include "test.h"

using namespace vtvl;
namespace r = vtvl::mpu9250;

namespace {
// A register file behind the SPI interface that logs every transaction (host test only:
// std::vector is fine here, the core never sees it).
struct FakeMpu : SpiBus {
    uint8_t regs[128] = {0};
    struct Op {
        char kind;  // 'w' write, 'r' read, 'c' clock, 'd' delay
        uint8_t reg;
        uint32_t value;
    };
    std::vector<Op> ops;
    uint32_t clock_hz = 0;

    FakeMpu() { regs[r::WHO_AM_I] = 0x71; }
    void transfer(const uint8_t* tx, uint8_t* rx, size_t len) override {
        const uint8_t reg = tx[0] & 0x7F;
        if (tx[0] & 0x80) {
            ops.push_back({'r', reg, static_cast<uint32_t>(len - 1)});
            uint8_t out[32] = {0};
            for (size_t i = 1; i < len; ++i) out[i] = regs[(reg + i - 1) & 0x7F];
            std::memcpy(rx, out, len);
        } else {
            const uint8_t v = tx[1];
            ops.push_back({'w', reg, v});
            if (!(reg == r::PWR_MGMT_1 && v == 0x80)) regs[reg] = v;
            std::memset(rx, 0, len);
        }
    }
    void set_clock_hz(uint32_t hz) override {
        clock_hz = hz;
        ops.push_back({'c', 0, hz});
    }
    void delay_ms(uint32_t ms) override { ops.push_back({'d', 0, ms}); }
};
}  // namespace

TEST(mpu_register_sequence) {
    FakeMpu spi;
    Mpu9250 imu(spi);
    CHECK(imu.begin() == Mpu9250::Status::ok);
    // Reset at <= 1 MHz first, then wait, then the clock source, SPI-only, WHO_AM_I.
    CHECK(spi.ops.size() > 6);
    CHECK(spi.ops[0].kind == 'c' && spi.ops[0].value == 1000000);
    CHECK(spi.ops[1].kind == 'w' && spi.ops[1].reg == r::PWR_MGMT_1 && spi.ops[1].value == 0x80);
    CHECK(spi.ops[2].kind == 'd' && spi.ops[2].value >= 100);
    CHECK(spi.ops[3].kind == 'w' && spi.ops[3].reg == r::PWR_MGMT_1 && spi.ops[3].value == 0x01);
    CHECK(spi.ops[4].kind == 'w' && spi.ops[4].reg == r::USER_CTRL && spi.ops[4].value == 0x10);
    CHECK(spi.ops[6].kind == 'r' && spi.ops[6].reg == r::WHO_AM_I);
    // Ranges, DLPF and rate as configured (defaults: 1000 dps, 8 g, DLPF 2, 1 kHz).
    CHECK(spi.regs[r::GYRO_CONFIG] == 0x10);
    CHECK(spi.regs[r::ACCEL_CONFIG] == 0x10);
    CHECK(spi.regs[r::CONFIG] == 0x02);
    CHECK(spi.regs[r::ACCEL_CONFIG2] == 0x02);
    CHECK(spi.regs[r::SMPLRT_DIV] == 0x00);
    CHECK(spi.regs[r::PWR_MGMT_2] == 0x00);
    CHECK(spi.regs[r::INT_ENABLE] == 0x01);
    // Fast clock only after configuration, for the burst reads.
    CHECK(spi.ops.back().kind == 'c' && spi.ops.back().value == 20000000);

    Mpu9250Config cfg;
    cfg.gyro_range = GyroRange::dps2000;
    cfg.accel_range = AccelRange::g16;
    cfg.sample_rate_div = 1;
    FakeMpu spi2;
    Mpu9250 imu2(spi2, cfg);
    CHECK(imu2.begin() == Mpu9250::Status::ok);
    CHECK(spi2.regs[r::GYRO_CONFIG] == 0x18 && spi2.regs[r::ACCEL_CONFIG] == 0x18);
    CHECK(spi2.regs[r::SMPLRT_DIV] == 1);
}

TEST(mpu_who_am_i_checked) {
    FakeMpu spi;
    spi.regs[r::WHO_AM_I] = 0x70;  // an MPU-6500, not ours
    Mpu9250 imu(spi);
    CHECK(imu.begin() == Mpu9250::Status::bad_who_am_i);
    CHECK(imu.who_am_i() == 0x70);
    ImuSample s;
    CHECK(!imu.read(0, s));  // never reads from an unverified chip
    for (const auto& op : spi.ops) CHECK(!(op.kind == 'w' && op.reg == r::GYRO_CONFIG));
}

TEST(mpu_burst_read_and_scaling) {
    FakeMpu spi;
    Mpu9250 imu(spi);
    CHECK(imu.begin() == Mpu9250::Status::ok);
    // Sensor axes: upright vehicle, +1 g on sensor Z (= body x, the nose); gyro 10 deg/s
    // on sensor X (= body y) and -5 deg/s on sensor Y (= body z).
    auto put = [&](uint8_t reg, int16_t v) {
        spi.regs[reg] = static_cast<uint8_t>(static_cast<uint16_t>(v) >> 8);
        spi.regs[reg + 1] = static_cast<uint8_t>(v & 0xFF);
    };
    put(r::ACCEL_XOUT_H + 0, 0);
    put(r::ACCEL_XOUT_H + 2, -410);   // sensor Y: -0.1 g -> body z
    put(r::ACCEL_XOUT_H + 4, 4096);   // sensor Z: 1 g at 4096 LSB/g (+-8 g)
    put(r::ACCEL_XOUT_H + 6, 0);      // temperature 21 C
    put(r::ACCEL_XOUT_H + 8, 328);    // sensor X gyro: 328 / 32.768 = 10.01 deg/s
    put(r::ACCEL_XOUT_H + 10, -164);
    put(r::ACCEL_XOUT_H + 12, 0);
    spi.ops.clear();
    ImuSample s;
    float temp = 0;
    CHECK(imu.read(777, s, &temp));
    CHECK(spi.ops.size() == 1);
    CHECK(spi.ops[0].kind == 'r' && spi.ops[0].reg == r::ACCEL_XOUT_H && spi.ops[0].value == 14);
    CHECK(s.time_us == 777);
    const double g = 9.80665, dps = 3.14159265358979 / 180.0;
    CHECK_NEAR(s.accel_m_s2[0], g, 1e-5);                       // body x = sensor Z
    CHECK_NEAR(s.accel_m_s2[1], 0.0, 1e-6);                     // body y = sensor X
    CHECK_NEAR(s.accel_m_s2[2], -410.0 / 4096.0 * g, 1e-5);     // body z = sensor Y
    CHECK_NEAR(s.gyro_rad_s[0], 0.0, 1e-7);
    CHECK_NEAR(s.gyro_rad_s[1], 328.0 * 1000.0 / 32768.0 * dps, 1e-6);
    CHECK_NEAR(s.gyro_rad_s[2], -164.0 * 1000.0 / 32768.0 * dps, 1e-6);
    CHECK_NEAR(temp, 21.0, 1e-6);
    // The mapping is a proper rotation: a cyclic permutation with positive signs.
    const auto& m = r::kSensorToBody;
    CHECK(m.axis[0] == 2 && m.axis[1] == 0 && m.axis[2] == 1);
    CHECK(m.sign[0] * m.sign[1] * m.sign[2] == 1);
}

TEST(mpu_decode_big_endian_signed) {
    const uint8_t d[14] = {0x80, 0x00, 0x7F, 0xFF, 0xFF, 0xFF, 0x01, 0x02,
                           0x00, 0x01, 0xFF, 0xFE, 0x12, 0x34};
    const Mpu9250Raw raw = Mpu9250::decode(d);
    CHECK(raw.accel[0] == -32768 && raw.accel[1] == 32767 && raw.accel[2] == -1);
    CHECK(raw.temp == 0x0102);
    CHECK(raw.gyro[0] == 1 && raw.gyro[1] == -2 && raw.gyro[2] == 0x1234);
}
