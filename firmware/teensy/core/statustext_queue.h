// Fixed ring of pending STATUSTEXT messages: refusals are queued where they happen and
// sent by the link's poll, so a burst never blocks the caller. Oldest dropped when full.
#pragma once

#include <cstddef>
#include <cstdint>

#include "text.h"

namespace vtvl {

class StatusTextQueue {
 public:
    static constexpr size_t kDepth = 8;
    static constexpr size_t kTextLen = kStatusTextMax;  // sent in 50-char chunks

    struct Entry {
        uint8_t severity;   // MAV_SEVERITY
        char text[kTextLen + 1];
    };

    void push(uint8_t severity, const char* text) {
        if (count_ == kDepth) {  // drop the oldest: the newest reason matters most
            head_ = (head_ + 1) % kDepth;
            --count_;
            ++dropped_;
        }
        Entry& e = entries_[(head_ + count_) % kDepth];
        e.severity = severity;
        copy_text(e.text, sizeof(e.text), text);
        ++count_;
    }

    bool pop(Entry& out) {
        if (count_ == 0) return false;
        out = entries_[head_];
        head_ = (head_ + 1) % kDepth;
        --count_;
        return true;
    }

    size_t size() const { return count_; }
    uint32_t dropped() const { return dropped_; }

 private:
    Entry entries_[kDepth] = {};
    size_t head_ = 0;
    size_t count_ = 0;
    uint32_t dropped_ = 0;
};

}  // namespace vtvl
