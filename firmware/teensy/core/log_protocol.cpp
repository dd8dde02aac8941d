#include "log_protocol.h"

#include <cstring>

#include "fmt.h"

namespace vtvl {

namespace {
constexpr const char* kLogDir = "/logs";

bool parse_log_name(const char* name, uint32_t& number) {
    if (std::strlen(name) != 10 || std::strcmp(name + 5, ".tlog") != 0) return false;
    number = 0;
    for (int k = 0; k < 5; ++k) {
        if (name[k] < '0' || name[k] > '9') return false;
        number = number * 10 + static_cast<uint32_t>(name[k] - '0');
    }
    return true;
}

void log_path(uint32_t number, char* out, size_t len) {
    char digits[6];
    uint32_t n = number % 100000u;
    for (int i = 4; i >= 0; --i) {
        digits[i] = static_cast<char>('0' + n % 10);
        n /= 10;
    }
    digits[5] = '\0';
    TextBuilder(out, len).str(kLogDir).str("/").str(digits).str(".tlog");
}
}  // namespace

void LogProtocolServer::request_list(uint16_t start, uint16_t end) {
    list_pending_ = true;
    list_start_ = start;
    list_end_ = end;
}

void LogProtocolServer::request_data(uint16_t id, uint32_t ofs, uint32_t count) {
    data_pending_ = true;   // replaces the running transfer (how a client asks for a gap)
    req_id_ = id;
    req_ofs_ = ofs;
    req_count_ = count;
}

void LogProtocolServer::request_end() {
    end_pending_ = true;
    data_pending_ = false;
}

void LogProtocolServer::erase() { erase_pending_ = true; }

void LogProtocolServer::reset() {
    if (transfer_) card_.close_read(handle_);
    transfer_ = false;
    listing_ = list_pending_ = data_pending_ = end_pending_ = erase_pending_ = false;
}

bool LogProtocolServer::nth_log(uint32_t& dir_index, uint32_t& number, CardEntry& e,
                                bool with_id) {
    for (;; ++dir_index) {
        if (card_.entry(kLogDir, dir_index, e) != 1) return false;
        if (!e.dir && !e.skip && parse_log_name(e.name, number) &&
            (!with_id || (number >= 1 && number <= kMaxLogId))) {
            ++dir_index;
            return true;
        }
    }
}

void LogProtocolServer::start_transfer(LogLinkOut& out) {
    data_pending_ = false;
    if (transfer_) card_.close_read(handle_);
    transfer_ = false;
    uint8_t zeros[kDataLen] = {0};
    char path[32];
    log_path(req_id_, path, sizeof(path));
    uint32_t size = 0;
    const int h = req_id_ == 0 ? -1 : card_.open_read(path, &size);
    if (h < 0) {
        out.send_log_data(req_id_, req_ofs_, 0, zeros);
        return;
    }
    const uint64_t want = static_cast<uint64_t>(req_ofs_) + req_count_;
    const uint32_t end = want < size ? static_cast<uint32_t>(want) : size;
    if (req_ofs_ >= end) {
        card_.close_read(h);
        out.send_log_data(req_id_, req_ofs_, 0, zeros);
        return;
    }
    transfer_ = true;
    handle_ = h;
    id_ = req_id_;
    ofs_ = req_ofs_;
    end_ = end;
}

void LogProtocolServer::service(LogLinkOut& out, int max_packets) {
    if (erase_pending_) {
        erase_pending_ = false;
        if (guard_.armed()) {
            out.send_status(4, "log erase refused: armed");
        } else {
            if (transfer_) card_.close_read(handle_);
            transfer_ = false;
            uint32_t removed = 0, kept = 0;
            CardEntry e;
            uint32_t number = 0;
            uint32_t i = 0;
            const char* open = guard_.open_log_name();
            while (nth_log(i, number, e, false)) {
                if (open != nullptr && std::strcmp(open, e.name) == 0) {
                    ++kept;
                    continue;
                }
                char path[32];
                log_path(number, path, sizeof(path));
                if (card_.remove(path) == 0) {
                    ++removed;
                    --i;   // the entries after it moved up by one
                } else {
                    ++kept;
                }
            }
            char text[51];
            TextBuilder b(text, sizeof(text));
            b.str("log erase: ").integer(removed).str(" removed");
            if (kept) b.str(", ").integer(kept).str(" kept (open)");
            out.send_status(6, text);
        }
    }
    if (end_pending_) {
        end_pending_ = false;
        if (transfer_) card_.close_read(handle_);
        transfer_ = false;
    }
    int budget = max_packets;
    if (list_pending_) {
        list_pending_ = false;
        listing_ = true;
        list_dir_index_ = 0;
        num_logs_ = 0;
        last_log_ = 0;
        CardEntry e;
        uint32_t number = 0, i = 0;
        while (nth_log(i, number, e, true) && num_logs_ < kMaxLogId) {
            ++num_logs_;
            if (number > last_log_) last_log_ = static_cast<uint16_t>(number);
        }
        if (num_logs_ == 0) {
            listing_ = false;
            out.send_log_entry(0, 0, 0, 0, 0);
            --budget;
        }
    }
    while (listing_ && budget > 0 && out.can_send()) {
        CardEntry e;
        uint32_t number = 0;
        if (!nth_log(list_dir_index_, number, e, true)) {
            listing_ = false;
            break;
        }
        if (number >= list_start_ && number <= list_end_) {
            out.send_log_entry(static_cast<uint16_t>(number), num_logs_, last_log_, e.mtime_s,
                               e.size);
            --budget;
        }
    }
    if (data_pending_ && budget > 0) {
        start_transfer(out);
        if (!transfer_) --budget;
    }
    while (transfer_ && budget > 0 && out.can_send()) {
        uint8_t data[kDataLen] = {0};
        const uint32_t left = end_ - ofs_;
        const uint32_t n = left < kDataLen ? left : kDataLen;
        int got = card_.read(handle_, ofs_, data, n);
        if (got < 0) got = 0;
        out.send_log_data(id_, ofs_, static_cast<uint8_t>(got), data);
        --budget;
        ofs_ += static_cast<uint32_t>(got);
        if (got == 0 || ofs_ >= end_) {
            card_.close_read(handle_);
            transfer_ = false;
        }
    }
}

}  // namespace vtvl
