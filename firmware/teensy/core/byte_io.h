// The byte stream a MAVLink link runs over: USB serial on the Teensy, a UDP socket or a
// pty in the host SITL, a loopback buffer in the unit tests.
#pragma once

#include <cstddef>
#include <cstdint>

namespace vtvl {

struct ByteIO {
    // Non-blocking: returns how many bytes were copied into buf (0 when none waiting).
    virtual size_t read(uint8_t* buf, size_t max_len) = 0;
    // Writes one whole MAVLink frame; an implementation that cannot take it all drops
    // the frame (and counts it) rather than blocking the fast loop.
    virtual void write(const uint8_t* buf, size_t len) = 0;

 protected:
    // Non-virtual and protected: objects are never deleted through this interface, and a
    // virtual destructor would drag operator delete into a heap-free target image.
    ~ByteIO() = default;
};

}  // namespace vtvl
