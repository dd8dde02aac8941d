#include "onboard_log_writer.h"

#include <cstring>

#include "fmt.h"
#include "text.h"

namespace vtvl {

// --- LogRing ---------------------------------------------------------------------------
void LogRing::put(const uint8_t* p, uint32_t n) {
    const uint32_t first = cap_ - head_ < n ? cap_ - head_ : n;
    std::memcpy(buf_ + head_, p, first);
    if (n > first) std::memcpy(buf_, p + first, n - first);
    head_ = (head_ + n) % cap_;
    used_ += n;
    pushed_ += n;
}

void LogRing::get(uint32_t at, uint8_t* p, uint32_t n) const {
    at %= cap_;
    const uint32_t first = cap_ - at < n ? cap_ - at : n;
    std::memcpy(p, buf_ + at, first);
    if (n > first) std::memcpy(p + first, buf_, n - first);
}

bool LogRing::push_record(uint64_t t_us, const uint8_t* frame, uint16_t len, uint32_t limit) {
    const uint32_t n = 2u + 8u + len;
    const uint32_t cap = cap_ > kMarkerReserve ? cap_ - kMarkerReserve : 0;
    if (limit > cap) limit = cap;
    if (used_ + n > limit) return false;
    const uint16_t body = static_cast<uint16_t>(8u + len);
    const uint8_t hdr[2] = {static_cast<uint8_t>(body & 0xFF), static_cast<uint8_t>(body >> 8)};
    put(hdr, 2);
    uint8_t ts[8];
    for (int i = 0; i < 8; ++i) ts[i] = static_cast<uint8_t>(t_us >> (56 - 8 * i));  // big-endian
    put(ts, 8);
    put(frame, len);
    return true;
}

bool LogRing::push_marker(uint16_t kind) {
    if (used_ + 2 > cap_) return false;
    const uint8_t hdr[2] = {static_cast<uint8_t>(kind & 0xFF), static_cast<uint8_t>(kind >> 8)};
    put(hdr, 2);
    return true;
}

uint16_t LogRing::front(uint8_t* dst) const {
    if (used_ < 2) return 0;
    uint8_t hdr[2];
    get(tail_, hdr, 2);
    const uint16_t len = static_cast<uint16_t>(hdr[0] | (hdr[1] << 8));
    if (len != kClose && dst != nullptr) get(tail_ + 2, dst, len);
    return len;
}

void LogRing::pop() {
    if (used_ < 2) return;
    const uint16_t len = front();
    const uint32_t n = 2u + (len == kClose ? 0u : len);
    tail_ = (tail_ + n) % cap_;
    used_ -= n;
    popped_ += n;
}

// --- LogWriter -------------------------------------------------------------------------
namespace {
constexpr const char* kLogDir = "/logs";
constexpr const char* kLastLog = "/logs/LASTLOG.TXT";

// "/logs/" + name
void log_path(const char* name, char* out, size_t len) {
    TextBuilder(out, len).str(kLogDir).str("/").str(name);
}
}  // namespace

LogWriter::LogWriter(Card& card, uint8_t* ring_storage, uint32_t ring_bytes)
    : card_(card), ring_(ring_storage, ring_bytes), limit_(0) {
    set_queue_bytes(128u * 1024u);
}

void LogWriter::set_queue_bytes(uint32_t bytes) {
    const uint32_t cap = ring_.capacity() > LogRing::kMarkerReserve
                             ? ring_.capacity() - LogRing::kMarkerReserve
                             : 0;
    limit_ = bytes < cap ? bytes : cap;
}

void LogWriter::log_name(uint32_t number, char* out) {
    uint32_t n = number % 100000u;
    for (int i = 4; i >= 0; --i) {
        out[i] = static_cast<char>('0' + n % 10);
        n /= 10;
    }
    std::memcpy(out + 5, ".tlog", 6);
}

void LogWriter::begin(uint64_t now_us) {
    state_ = card_.probe();
    next_probe_us_ = now_us + kProbeIntervalUs;
    next_flush_us_ = now_us + kFlushIntervalUs;
}

void LogWriter::record(uint64_t t_us, const uint8_t* frame, size_t len) {
    if (t_us < last_t_us_) t_us = last_t_us_;   // the file's clock never goes back
    if (!recording_) {
        // the pre-arm ring: kept by the writer up to half the queue, never counted
        if (keep_prearm_ && len <= kMaxFrame &&
            ring_.push_record(t_us, frame, static_cast<uint16_t>(len), limit_)) {
            last_t_us_ = t_us;
        }
        return;
    }
    if (state_ != CardState::ready) {
        ++dropped_card_;
        return;
    }
    if (len > kMaxFrame || !ring_.push_record(t_us, frame, static_cast<uint16_t>(len), limit_)) {
        ++dropped_queue_;
        return;
    }
    last_t_us_ = t_us;
}

void LogWriter::start_file() {
    if (recording_) return;
    open_pending_ = true;
    open_at_ = ring_.pushed();
    recording_ = true;
}

void LogWriter::stop_file() {
    if (!recording_) return;
    recording_ = false;
    ring_.push_marker(LogRing::kClose);   // the reserve always has room for it
}

void LogWriter::event(uint8_t severity, const char* text) {
    if (ev_count_ == kEvents) {   // drop the oldest
        ev_head_ = (ev_head_ + 1) % kEvents;
        --ev_count_;
    }
    Event& e = events_[(ev_head_ + ev_count_) % kEvents];
    e.severity = severity;
    copy_text(e.text, sizeof(e.text), text);
    ++ev_count_;
}

bool LogWriter::pop_event(uint8_t& severity, char* text, size_t len) {
    if (ev_count_ == 0) return false;
    const Event& e = events_[ev_head_];
    severity = e.severity;
    copy_text(text, len, e.text);
    ev_head_ = (ev_head_ + 1) % kEvents;
    --ev_count_;
    return true;
}

void LogWriter::set_state(CardState s) {
    if (s == state_) return;
    state_ = s;
    char text[kEventLen + 1];
    if (s == CardState::ready) {
        event(6, "log: card ready");
        return;
    }
    TextBuilder b(text, sizeof(text));
    b.str("log: ").str(card_state_text(s));
    const char* err = card_.last_error();
    if (s == CardState::write_error && err != nullptr && err[0] != '\0') {
        b.str(" (").str(err).str(")");
    }
    event(3, text);
}

void LogWriter::fail(int err) {
    CardState s = CardState::write_error;
    if (err == card_err::kNoSpace) {
        s = CardState::full;
    } else if (!card_.present()) {
        s = CardState::missing;
    }
    close_file(true);
    set_state(s);
}

uint32_t LogWriter::next_number() {
    card_.make_dir(kLogDir);
    uint32_t last = 0;
    uint32_t size = 0;
    const int h = card_.open_read(kLastLog, &size);
    if (h >= 0) {
        char buf[16] = {0};
        const int n = card_.read(h, 0, reinterpret_cast<uint8_t*>(buf), sizeof(buf) - 1);
        card_.close_read(h);
        for (int i = 0; i < n && buf[i] >= '0' && buf[i] <= '9'; ++i) {
            last = last * 10 + static_cast<uint32_t>(buf[i] - '0');
        }
    }
    CardEntry e;
    for (uint32_t i = 0; card_.entry(kLogDir, i, e) == 1; ++i) {
        uint32_t num = 0;
        bool ok = !e.dir && std::strlen(e.name) == 10 && std::strcmp(e.name + 5, ".tlog") == 0;
        for (int k = 0; ok && k < 5; ++k) {
            ok = e.name[k] >= '0' && e.name[k] <= '9';
            num = num * 10 + static_cast<uint32_t>(e.name[k] - '0');
        }
        if (ok && num > last) last = num;
    }
    const uint32_t number = last + 1;
    char text[16];
    TextBuilder(text, sizeof(text)).integer(number).str("\n");
    card_.write_small(kLastLog, text, std::strlen(text));
    return number;
}

void LogWriter::open_file() {
    close_file(false);
    const CardState s = card_.probe();
    if (s != CardState::ready) {
        set_state(s);
        return;
    }
    const uint32_t number = next_number();
    char name[12];
    log_name(number, name);
    char path[32];
    log_path(name, path, sizeof(path));
    const int r = card_.create(path);
    if (r < 0) {
        fail(r);
        return;
    }
    number_ = number;
    copy_text(name_, sizeof(name_), name);
    file_open_ = true;
    room_ = card_.room_bytes();
    ++files_opened_;
    set_state(CardState::ready);
    char text[kEventLen + 1];
    TextBuilder(text, sizeof(text)).str("log: recording ").str(name_);
    event(6, text);
}

void LogWriter::close_file(bool quiet) {
    if (!file_open_) return;
    if (stage_len_ > 0) {
        write_stage();                 // may fail: then the file is closed already
        if (!file_open_) return;
    }
    file_open_ = false;
    const int r = card_.close_write();
    if (quiet) return;
    if (r < 0) {
        set_state(r == card_err::kNoSpace ? CardState::full
                  : card_.present()        ? CardState::write_error
                                           : CardState::missing);
        return;
    }
    char text[kEventLen + 1];
    TextBuilder(text, sizeof(text)).str("log: closed ").str(name_);
    event(6, text);
}

bool LogWriter::stage(const uint8_t* rec, uint32_t n) {
    if (stage_len_ + n > sizeof(stage_)) write_stage();
    if (!file_open_) {
        ++dropped_card_;
        return false;
    }
    std::memcpy(stage_ + stage_len_, rec, n);
    stage_len_ += n;
    ++stage_records_;
    return true;
}

void LogWriter::write_stage() {
    if (stage_len_ == 0) return;
    const uint32_t n = stage_len_, recs = stage_records_;
    stage_len_ = 0;
    stage_records_ = 0;
    if (!file_open_) {
        dropped_card_ += recs;
        return;
    }
    if (room_ != UINT64_MAX && n > room_) {   // the card's capacity: as ENOSPC
        dropped_card_ += recs;
        fail(card_err::kNoSpace);
        return;
    }
    const int r = card_.append(stage_, n);
    if (r < 0) {
        dropped_card_ += recs;
        fail(r);
        return;
    }
    if (room_ != UINT64_MAX) room_ -= n;
    records_written_ += recs;
    bytes_written_ += n;
}

void LogWriter::drain(uint32_t budget, bool force) {
    uint32_t done = 0;
    for (;;) {
        if (open_pending_ && !want_file_) {
            // The flight starts at open_at_: of what came before (the pre-arm ring) keep
            // the newest half queue, then open the file they start.
            while (!ring_.empty() && ring_.popped() < open_at_ &&
                   open_at_ - ring_.popped() > limit_ / 2) {
                ring_.pop();
            }
            open_pending_ = false;
            want_file_ = true;
            open_file();
            continue;
        }
        if (ring_.empty() || (!force && done >= budget)) break;
        const uint16_t len = ring_.front(scratch_);
        if (len == LogRing::kClose) {
            ring_.pop();
            want_file_ = false;
            close_file(false);
            continue;
        }
        if (!want_file_) {
            // Holding the pre-arm ring: the newest half queue waits for the next arming.
            while (!ring_.empty() && ring_.front() != LogRing::kClose &&
                   ring_.used() > limit_ / 2) {
                ring_.pop();
            }
            if (!ring_.empty() && ring_.front() == LogRing::kClose) continue;
            break;
        }
        ring_.pop();
        done += len;
        if (!file_open_) {
            ++dropped_card_;
            continue;
        }
        stage(scratch_, len);
    }
}

void LogWriter::probe() {
    const CardState s = card_.probe();
    if (file_open_) {
        if (s == CardState::missing || s == CardState::write_error) {
            close_file(true);   // pulled or dying: what is open is lost here
            set_state(s);
        }
        return;   // full: our own file fills it, keep writing up to the room
    }
    set_state(s);
    if (s == CardState::ready && want_file_) open_file();   // back: continue in a new file
}

void LogWriter::service(uint64_t now_us) {
    if (!card_.busy()) drain(budget_, false);
    if (now_us >= next_probe_us_) {
        next_probe_us_ = now_us + kProbeIntervalUs;
        probe();
    }
    if (file_open_ && now_us >= next_flush_us_ && !card_.busy()) {
        next_flush_us_ = now_us + kFlushIntervalUs;
        write_stage();
        if (file_open_) {
            const int r = card_.flush();
            if (r < 0) fail(r);
        }
    }
}

void LogWriter::finish(uint64_t now_us) {
    (void)now_us;
    stop_file();
    drain(0, true);
    close_file(false);
}

}  // namespace vtvl
