#include "sbus.h"

namespace vtvl {

namespace {
constexpr uint8_t kHeader = 0x0F;
bool valid_footer(uint8_t b) { return b == 0x00 || (b & 0x0F) == 0x04; }
}  // namespace

bool SbusDecoder::decode(const uint8_t d[kFrameLen], SbusFrame& out) {
    if (d[0] != kHeader || !valid_footer(d[24])) return false;
    // 176 bits of channel data, LSB first starting at byte 1.
    for (int ch = 0; ch < 16; ++ch) {
        const int bit = ch * 11;
        const int byte = 1 + bit / 8, shift = bit % 8;
        uint32_t v = static_cast<uint32_t>(d[byte]) | static_cast<uint32_t>(d[byte + 1]) << 8;
        if (shift > 5) v |= static_cast<uint32_t>(d[byte + 2]) << 16;  // spans 3 bytes
        out.channels[ch] = static_cast<uint16_t>((v >> shift) & 0x07FF);
    }
    const uint8_t flags = d[23];
    out.ch17 = flags & 0x01;
    out.ch18 = flags & 0x02;
    out.frame_lost = flags & 0x04;
    out.failsafe = flags & 0x08;
    return true;
}

bool SbusDecoder::feed(uint8_t b) {
    if (len_ == 0 && b != kHeader) return false;  // hunt for a header
    buf_[len_++] = b;
    if (len_ < kFrameLen) return false;
    len_ = 0;
    SbusFrame f;
    if (decode(buf_, f)) {
        frame_ = f;
        return true;
    }
    ++bad_frames_;
    // Resynchronise: restart from the next header byte inside the rejected frame.
    for (size_t i = 1; i < kFrameLen; ++i) {
        if (buf_[i] == kHeader) {
            for (size_t j = i; j < kFrameLen; ++j) buf_[len_++] = buf_[j];
            break;
        }
    }
    return false;
}

}  // namespace vtvl
