// ByteIO over a serial device path: a pty's slave side in the HIL tests (standing in for
// the Teensy's USB serial), or a real USB-serial adapter. Raw mode, non-blocking.
#pragma once

#include <cstdint>

#include "byte_io.h"

namespace vtvl {

class SerialIO final : public ByteIO {
 public:
    ~SerialIO();
    bool open(const char* path, uint32_t baud);
    int fd() const { return fd_; }
    size_t read(uint8_t* buf, size_t max_len) override;
    void write(const uint8_t* buf, size_t len) override;
    uint64_t dropped_writes() const { return dropped_; }

 private:
    int fd_ = -1;
    uint64_t dropped_ = 0;
};

}  // namespace vtvl
