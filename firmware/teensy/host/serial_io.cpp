#include "serial_io.h"

#include <fcntl.h>
#include <termios.h>
#include <unistd.h>

namespace vtvl {

namespace {
speed_t baud_constant(uint32_t baud) {
    switch (baud) {
        case 9600: return B9600;
        case 57600: return B57600;
        case 115200: return B115200;
        case 230400: return B230400;
        case 460800: return B460800;
        case 921600: return B921600;
        default: return B115200;
    }
}
}  // namespace

SerialIO::~SerialIO() {
    if (fd_ >= 0) ::close(fd_);
}

bool SerialIO::open(const char* path, uint32_t baud) {
    fd_ = ::open(path, O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
    if (fd_ < 0) return false;
    termios tio{};
    if (tcgetattr(fd_, &tio) == 0) {  // a pty accepts these; a plain file would not
        cfmakeraw(&tio);
        cfsetispeed(&tio, baud_constant(baud));
        cfsetospeed(&tio, baud_constant(baud));
        tcsetattr(fd_, TCSANOW, &tio);
    }
    return true;
}

size_t SerialIO::read(uint8_t* buf, size_t max_len) {
    const ssize_t n = ::read(fd_, buf, max_len);
    return n > 0 ? static_cast<size_t>(n) : 0;
}

void SerialIO::write(const uint8_t* buf, size_t len) {
    size_t done = 0;
    // A pty buffer can fill when nobody reads; the frame is dropped after a short wait
    // rather than blocking the loop (as the Teensy's USB writer drops when the host stalls).
    for (int tries = 0; done < len && tries < 50; ++tries) {
        const ssize_t n = ::write(fd_, buf + done, len - done);
        if (n > 0) {
            done += static_cast<size_t>(n);
        } else {
            usleep(100);
        }
    }
    if (done < len) ++dropped_;
}

}  // namespace vtvl
