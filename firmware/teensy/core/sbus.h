// SBUS RC receiver frames (optional pilot input): 100000 baud 8E2, inverted, a 25-byte
// frame every 7-14 ms: 0x0F, 22 bytes of 16 channels x 11 bits LSB first, a flag byte
// (bit 0 ch17, bit 1 ch18, bit 2 frame lost, bit 3 failsafe), end byte 0x00 (SBUS2
// receivers send 0x04/0x14/0x24/0x34 there).
#pragma once

#include <cstddef>
#include <cstdint>

namespace vtvl {

struct SbusFrame {
    uint16_t channels[16] = {0};   // raw 11-bit, ~172..1811
    bool ch17 = false;
    bool ch18 = false;
    bool frame_lost = false;       // this frame was not received (receiver repeats)
    bool failsafe = false;         // receiver in failsafe: pilot input must be ignored
};

class SbusDecoder {
 public:
    static constexpr size_t kFrameLen = 25;

    // Feed one byte; true when it completed a valid frame (then frame() is new).
    bool feed(uint8_t b);
    const SbusFrame& frame() const { return frame_; }
    uint32_t bad_frames() const { return bad_frames_; }

    static bool decode(const uint8_t data[kFrameLen], SbusFrame& out);
    // Raw 172..1811 -> ~988..2012 us, the mapping FrSky/Futaba receivers use on PWM.
    static float to_pulse_us(uint16_t raw) { return 880.0f + raw * 0.625f; }

 private:
    uint8_t buf_[kFrameLen] = {0};
    size_t len_ = 0;
    SbusFrame frame_;
    uint32_t bad_frames_ = 0;
};

}  // namespace vtvl
