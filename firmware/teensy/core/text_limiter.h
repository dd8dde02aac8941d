// Rate limit for refusal texts (groundstation/sil/protocol.py TextLimiter): a burst of
// kBurst, then kPerS a second of vehicle time; what was held back is counted and the next
// text that goes out says how many. A barrage of refused inputs cannot flood the link.
#pragma once

#include <cstdint>

namespace vtvl {

class TextLimiter {
 public:
    static constexpr double kPerS = 10.0;
    static constexpr double kBurst = 20.0;

    // True when a text may go out at now_us (counts it); false: suppressed (counted).
    bool allow(uint64_t now_us) {
        const double dt_s = now_us > last_us_ ? static_cast<double>(now_us - last_us_) * 1e-6
                                              : 0.0;
        last_us_ = now_us;
        tokens_ += dt_s * kPerS;
        if (tokens_ > kBurst) tokens_ = kBurst;
        if (tokens_ >= 1.0) {
            tokens_ -= 1.0;
            return true;
        }
        ++suppressed_;
        return false;
    }

    // How many were suppressed since the last call; resets the count.
    uint32_t take_suppressed() {
        const uint32_t n = suppressed_;
        suppressed_ = 0;
        return n;
    }

 private:
    double tokens_ = kBurst;
    uint64_t last_us_ = 0;
    uint32_t suppressed_ = 0;
};

}  // namespace vtvl
