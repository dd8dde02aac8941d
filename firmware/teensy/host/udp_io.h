// ByteIO over a real UDP socket. Server mode (--udp HOST:PORT) binds and answers whoever
// sent last, the way a SITL vehicle waits for its ground station or simulator; client
// mode (--udp-out HOST:PORT) sends to a fixed address from an ephemeral port.
#pragma once

#include <netinet/in.h>

#include <cstdint>

#include "byte_io.h"

namespace vtvl {

class UdpIO final : public ByteIO {
 public:
    ~UdpIO();
    bool open_server(const char* host, uint16_t port);
    bool open_client(const char* host, uint16_t port);
    int fd() const { return fd_; }
    size_t read(uint8_t* buf, size_t max_len) override;
    void write(const uint8_t* buf, size_t len) override;
    uint64_t dropped_writes() const { return dropped_; }

 private:
    int fd_ = -1;
    bool have_peer_ = false;
    sockaddr_in peer_{};
    // One datagram is at most a few MAVLink frames; read() hands it out in pieces.
    uint8_t pending_[65536];
    size_t pending_len_ = 0, pending_pos_ = 0;
    uint64_t dropped_ = 0;
};

}  // namespace vtvl
