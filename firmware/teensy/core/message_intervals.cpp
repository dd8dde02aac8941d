#include "message_intervals.h"

namespace vtvl {

bool MessageIntervals::add(uint32_t msgid, int32_t default_interval_us) {
    int32_t dummy;
    if (count_ >= kMaxStreams || get(msgid, dummy)) return false;
    if (default_interval_us > 0 && default_interval_us < kMinIntervalUs) {
        default_interval_us = kMinIntervalUs;
    }
    rows_[count_++] = Row{msgid, default_interval_us, default_interval_us, 0};
    return true;
}

bool MessageIntervals::set(uint32_t msgid, int32_t interval_us, uint64_t now_us) {
    for (size_t i = 0; i < count_; ++i) {
        Row& r = rows_[i];
        if (r.msgid != msgid) continue;
        if (interval_us == 0) {
            r.interval_us = r.default_interval_us;
        } else if (interval_us < 0) {
            r.interval_us = kDisabled;
        } else {
            r.interval_us = interval_us < kMinIntervalUs ? kMinIntervalUs : interval_us;
        }
        r.next_due_us = now_us;  // a new rate takes effect at once
        return true;
    }
    return false;
}

bool MessageIntervals::get(uint32_t msgid, int32_t& interval_us) const {
    for (size_t i = 0; i < count_; ++i) {
        if (rows_[i].msgid == msgid) {
            interval_us = rows_[i].interval_us;
            return true;
        }
    }
    return false;
}

size_t MessageIntervals::collect_due(uint64_t now_us, uint32_t* due, size_t max_due) {
    // The SITL clock switches from wall time to simulation time when HIL starts and may
    // step backwards then: restart every deadline rather than stall until it catches up.
    const bool went_back = now_us < last_now_us_;
    last_now_us_ = now_us;
    size_t n = 0;
    for (size_t i = 0; i < count_ && n < max_due; ++i) {
        Row& r = rows_[i];
        if (r.interval_us <= 0) continue;
        if (went_back) r.next_due_us = now_us;
        if (now_us < r.next_due_us) continue;
        due[n++] = r.msgid;
        const uint64_t step = static_cast<uint64_t>(r.interval_us);
        r.next_due_us += step;
        // Far behind (a stalled loop, a paused simulator): skip ahead, never burst.
        if (r.next_due_us <= now_us) r.next_due_us = now_us + step;
    }
    return n;
}

}  // namespace vtvl
