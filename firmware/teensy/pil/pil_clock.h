// The PIL vehicle clock, as the host SITL's (host/sitl_clock.h): SysTick time since boot
// until the first HIL_SENSOR, then the simulation's time -- the last HIL_SENSOR time_usec
// plus the board time since it arrived, never going backwards.
#pragma once

#include <cstdint>

#include "board.h"

namespace pil {

class PilClock {
 public:
    void on_hil_time(uint64_t hil_time_us) {
        last_hil_us_ = hil_time_us;
        board_at_hil_us_ = board::now_us();
        if (!hil_) {
            hil_ = true;
            last_now_us_ = hil_time_us;
        }
    }
    uint64_t now_us() {
        const uint64_t b = board::now_us();
        if (!hil_) return last_now_us_ = b;
        const uint64_t candidate = last_hil_us_ + (b - board_at_hil_us_);
        if (candidate > last_now_us_) last_now_us_ = candidate;
        return last_now_us_;
    }

 private:
    bool hil_ = false;
    uint64_t last_hil_us_ = 0;
    uint64_t board_at_hil_us_ = 0;
    uint64_t last_now_us_ = 0;
};

}  // namespace pil
