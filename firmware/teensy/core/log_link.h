// What the on-board log's servers (FtpServer, LogProtocolServer) send, so they stay free
// of the MAVLink library: OnboardLog implements it on Comms, the unit tests on a recorder.
#pragma once

#include <cstddef>
#include <cstdint>

namespace vtvl {

struct LogLinkOut {
    // Pacing: false while the link's transmit buffer has no room for one more packet.
    virtual bool can_send() = 0;
    // FILE_TRANSFER_PROTOCOL to (system, component), payload of kFtpPayload bytes.
    virtual void send_ftp(uint8_t target_system, uint8_t target_component,
                          const uint8_t* payload) = 0;
    virtual void send_log_entry(uint16_t id, uint16_t num_logs, uint16_t last_log_num,
                                uint32_t time_utc, uint32_t size) = 0;
    virtual void send_log_data(uint16_t id, uint32_t ofs, uint8_t count,
                               const uint8_t* data) = 0;   // data: 90 bytes
    virtual void send_status(uint8_t severity, const char* text) = 0;

 protected:
    ~LogLinkOut() = default;
};

// The log the writer has open (refusals: RemoveFile, LOG_ERASE) and the arming state.
struct LogGuard {
    virtual bool armed() = 0;
    virtual const char* open_log_name() = 0;   // "00003.tlog" or nullptr

 protected:
    ~LogGuard() = default;
};

}  // namespace vtvl
