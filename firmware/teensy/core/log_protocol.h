// Vehicle side of the LOG_* messages (the download other ground stations use); the C++
// twin of groundstation/onboard_log/log_server.py. Ids are the file numbers of
// /logs/NNNNN.tlog.
//
// * LOG_REQUEST_LIST(start, end) -> one LOG_ENTRY per log with start <= id <= end
//   (none: a single entry with id 0, num_logs 0).
// * LOG_REQUEST_DATA(id, ofs, count) -> LOG_DATA(count <= 90) from ofs to ofs + count
//   or the end of the file as it was at the request; a new request replaces the running
//   one; at or past the end, or an unknown id: one LOG_DATA with count 0.
// * Ids are 1..65535: a file numbered 0 or above is neither listed nor counted. Files
//   are opened through the card (card.h): a link out of the card, or a file over 4 GiB,
//   is not served (count 0). As groundstation/onboard_log/log_server.py.
// * LOG_REQUEST_END stops; LOG_ERASE deletes every log but the open one, refused while
//   armed (STATUSTEXT).
//
// The handlers only note the request; service() (background task) reads the card and
// sends at most max_packets per call while the link has room.
#pragma once

#include <cstddef>
#include <cstdint>

#include "card.h"
#include "log_link.h"

namespace vtvl {

class LogProtocolServer {
 public:
    static constexpr uint8_t kDataLen = 90;
    static constexpr uint32_t kMaxLogId = 0xFFFF;   // LOG_ENTRY.id is 16-bit, 0 is "none"

    LogProtocolServer(Card& card, LogGuard& guard) : card_(card), guard_(guard) {}

    void request_list(uint16_t start, uint16_t end);
    void request_data(uint16_t id, uint32_t ofs, uint32_t count);
    void request_end();
    void erase();
    void service(LogLinkOut& out, int max_packets);
    void reset();

 private:
    // the next /logs entry from dir_index that is a log (with_id: numbered 1..kMaxLogId,
    // the ones LOG_* can name): its number; false past the end
    bool nth_log(uint32_t& dir_index, uint32_t& number, CardEntry& e, bool with_id);
    void start_transfer(LogLinkOut& out);

    Card& card_;
    LogGuard& guard_;
    // LOG_REQUEST_LIST
    bool list_pending_ = false, listing_ = false;
    uint16_t list_start_ = 0, list_end_ = 0;
    uint32_t list_dir_index_ = 0;
    uint16_t num_logs_ = 0, last_log_ = 0;
    // LOG_REQUEST_DATA
    bool data_pending_ = false;
    uint16_t req_id_ = 0;
    uint32_t req_ofs_ = 0, req_count_ = 0;
    bool transfer_ = false;
    int handle_ = -1;
    uint16_t id_ = 0;
    uint32_t ofs_ = 0, end_ = 0;
    bool end_pending_ = false;
    bool erase_pending_ = false;
};

}  // namespace vtvl
