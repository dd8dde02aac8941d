// Storage over a file (the host SITL's stand-in for the Teensy's EEPROM): the signing key
// and timestamp survive a SITL restart exactly as they survive a reboot on the board.
// Without a path it keeps the bytes in RAM for the life of the process.
#pragma once

#include <cstdint>

#include "storage.h"

namespace vtvl {

class FileStorage final : public Storage {
 public:
    static constexpr uint32_t kSize = 4096;  // the Teensy 4.1's emulated EEPROM size

    explicit FileStorage(const char* path = nullptr);
    bool load(uint32_t offset, uint8_t* buf, size_t len) override;
    bool store(uint32_t offset, const uint8_t* buf, size_t len) override;

 private:
    const char* path_;
    uint8_t bytes_[kSize];
};

}  // namespace vtvl
