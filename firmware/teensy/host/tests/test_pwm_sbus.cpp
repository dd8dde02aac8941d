#include <cmath>
#include <cstring>

#include "pwm.h"
#include "sbus.h"
#include "test.h"

using namespace vtvl;

TEST(pwm_counts_at_50hz_15bit) {
    const PwmTiming t;  // 50 Hz, 15 bits: 32768 counts per 20 ms
    CHECK(pulse_us_to_counts(1000.0f, t) == 1638);  // 1638.4
    CHECK(pulse_us_to_counts(1500.0f, t) == 2458);  // 2457.6
    CHECK(pulse_us_to_counts(2000.0f, t) == 3277);  // 3276.8
    CHECK_NEAR(counts_to_pulse_us(2458, t), 1500.0, 20000.0 / 32768.0);
    PwmTiming t16{50.0f, 16};
    CHECK(pulse_us_to_counts(1000.0f, t16) == 3277);  // 3276.8
    for (float us = 1000.0f; us <= 2000.0f; us += 7.3f) {
        CHECK_NEAR(counts_to_pulse_us(pulse_us_to_counts(us, t), t), us, 0.5 * 20000.0 / 32768.0);
    }
}

TEST(pwm_clamps_and_safe_values) {
    const PwmTiming t;
    ActuatorPwm cmd;
    cmd.main_us = 2600.0f;           // above ESC max
    cmd.tvc_pitch_us = NAN;          // broken command -> centred
    cmd.tvc_yaw_us = 900.0f;         // below servo min
    cmd.roll_left_us = NAN;          // -> stopped
    cmd.roll_right_us = 1250.0f;
    const PwmCounts c = actuator_counts(cmd, t);
    CHECK(c.counts[0] == pulse_us_to_counts(2000.0f, t));
    CHECK(c.counts[1] == pulse_us_to_counts(1500.0f, t));
    CHECK(c.counts[2] == pulse_us_to_counts(1000.0f, t));
    CHECK(c.counts[3] == pulse_us_to_counts(1000.0f, t));
    CHECK(c.counts[4] == pulse_us_to_counts(1250.0f, t));
    const PwmCounts safe = actuator_counts(ActuatorPwm{}, t);
    CHECK(safe.counts[0] == 1638 && safe.counts[1] == 2458 && safe.counts[2] == 2458);
}

TEST(pwm_hil_channel_map) {
    ActuatorPwm p;
    p.main_us = 1600.0f;
    p.tvc_pitch_us = 1750.0f;
    p.tvc_yaw_us = 1250.0f;
    p.roll_left_us = 1100.0f;
    p.roll_right_us = 2000.0f;
    float c[5];
    p.to_hil_controls(c);
    CHECK_NEAR(c[0], 0.6, 1e-6);
    CHECK_NEAR(c[1], 0.5, 1e-6);
    CHECK_NEAR(c[2], -0.5, 1e-6);
    CHECK_NEAR(c[3], 0.1, 1e-6);
    CHECK_NEAR(c[4], 1.0, 1e-6);
    const ActuatorPwm back = ActuatorPwm::from_hil_controls(c);
    CHECK_NEAR(back.tvc_yaw_us, 1250.0, 1e-3);
    float safe[5];
    ActuatorPwm{}.to_hil_controls(safe);
    for (float v : safe) CHECK(v == 0.0f);
}

namespace {
// Independent packer (the SBUS spec's bit layout) to build test frames.
void pack_sbus(const uint16_t ch[16], uint8_t flags, uint8_t out[25]) {
    std::memset(out, 0, 25);
    out[0] = 0x0F;
    for (int bit = 0; bit < 176; ++bit) {
        const int c = bit / 11, b = bit % 11;
        if (ch[c] & (1u << b)) out[1 + bit / 8] |= static_cast<uint8_t>(1u << (bit % 8));
    }
    out[23] = flags;
    out[24] = 0x00;
}
}  // namespace

TEST(sbus_decode_channels_and_flags) {
    uint16_t ch[16];
    for (int i = 0; i < 16; ++i) ch[i] = static_cast<uint16_t>(172 + i * 109);
    ch[5] = 2047;
    ch[6] = 0;
    uint8_t frame[25];
    pack_sbus(ch, 0x0C, frame);  // frame lost + failsafe
    SbusFrame f;
    CHECK(SbusDecoder::decode(frame, f));
    for (int i = 0; i < 16; ++i) CHECK(f.channels[i] == ch[i]);
    CHECK(f.frame_lost && f.failsafe && !f.ch17 && !f.ch18);
    CHECK_NEAR(SbusDecoder::to_pulse_us(172), 987.5, 1e-3);
    CHECK_NEAR(SbusDecoder::to_pulse_us(992), 1500.0, 1e-3);
    CHECK_NEAR(SbusDecoder::to_pulse_us(1811), 2011.875, 1e-3);
    frame[24] = 0x55;  // bad end byte
    CHECK(!SbusDecoder::decode(frame, f));
}

TEST(sbus_stream_resync) {
    uint16_t ch[16];
    for (int i = 0; i < 16; ++i) ch[i] = static_cast<uint16_t>(1000 + i);
    uint8_t frame[25];
    pack_sbus(ch, 0x03, frame);
    SbusDecoder d;
    int frames = 0;
    const uint8_t junk[] = {0x0F, 0x12, 0x34};  // a false header, then the real frame
    for (uint8_t b : junk) frames += d.feed(b);
    for (int rep = 0; rep < 3; ++rep) {
        for (uint8_t b : frame) frames += d.feed(b);
    }
    CHECK(frames >= 2);  // the false start costs at most one frame
    CHECK(d.frame().channels[15] == 1015);
    CHECK(d.frame().ch17 && d.frame().ch18 && !d.frame().failsafe);
}
