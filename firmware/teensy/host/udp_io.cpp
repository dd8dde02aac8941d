#include "udp_io.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

namespace vtvl {

namespace {
bool make_addr(const char* host, uint16_t port, sockaddr_in& out) {
    std::memset(&out, 0, sizeof(out));
    out.sin_family = AF_INET;
    out.sin_port = htons(port);
    return inet_pton(AF_INET, host, &out.sin_addr) == 1;
}
}  // namespace

UdpIO::~UdpIO() {
    if (fd_ >= 0) ::close(fd_);
}

bool UdpIO::open_server(const char* host, uint16_t port) {
    sockaddr_in addr;
    if (!make_addr(host, port, addr)) return false;
    fd_ = ::socket(AF_INET, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
    if (fd_ < 0) return false;
    return ::bind(fd_, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) == 0;
}

bool UdpIO::open_client(const char* host, uint16_t port) {
    if (!make_addr(host, port, peer_)) return false;
    fd_ = ::socket(AF_INET, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
    have_peer_ = fd_ >= 0;
    return have_peer_;
}

size_t UdpIO::read(uint8_t* buf, size_t max_len) {
    if (pending_pos_ >= pending_len_) {
        sockaddr_in from{};
        socklen_t from_len = sizeof(from);
        const ssize_t n = ::recvfrom(fd_, pending_, sizeof(pending_), 0,
                                     reinterpret_cast<sockaddr*>(&from), &from_len);
        if (n <= 0) return 0;
        pending_len_ = static_cast<size_t>(n);
        pending_pos_ = 0;
        peer_ = from;  // answer the latest sender (a restarted ground station moves port)
        have_peer_ = true;
    }
    size_t n = pending_len_ - pending_pos_;
    if (n > max_len) n = max_len;
    std::memcpy(buf, pending_ + pending_pos_, n);
    pending_pos_ += n;
    return n;
}

void UdpIO::write(const uint8_t* buf, size_t len) {
    if (!have_peer_) {  // nobody has spoken to us yet: nowhere to send
        ++dropped_;
        return;
    }
    if (::sendto(fd_, buf, len, 0, reinterpret_cast<const sockaddr*>(&peer_), sizeof(peer_)) < 0) {
        ++dropped_;
    }
}

}  // namespace vtvl
