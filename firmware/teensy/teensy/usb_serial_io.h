// ByteIO over the Teensy's USB serial (MAVLink to the ground station or the HIL simulator).
#pragma once

#include <Arduino.h>

#include "byte_io.h"

class UsbSerialIO final : public vtvl::ByteIO {
 public:
    size_t read(uint8_t* buf, size_t max_len) override {
        size_t n = 0;
        while (n < max_len && Serial.available() > 0) buf[n++] = static_cast<uint8_t>(Serial.read());
        return n;
    }
    void write(const uint8_t* buf, size_t len) override {
        // With no host reading, USB writes would block: drop the frame instead.
        if (Serial.availableForWrite() < static_cast<int>(len)) {
            ++dropped_;
            return;
        }
        Serial.write(buf, len);
    }
    uint32_t dropped() const { return dropped_; }

 private:
    uint32_t dropped_ = 0;
};
