// Storage over the Teensy 4.1's emulated EEPROM (4 KiB in flash, wear-levelled by
// Teensyduino). EEPROM.update skips unchanged bytes, which saves flash wear.
#pragma once

#include <EEPROM.h>

#include "storage.h"

class EepromStorage final : public vtvl::Storage {
 public:
    bool load(uint32_t offset, uint8_t* buf, size_t len) override {
        if (offset + len > EEPROM.length()) return false;
        for (size_t i = 0; i < len; ++i) buf[i] = EEPROM.read(static_cast<int>(offset + i));
        return true;
    }
    bool store(uint32_t offset, const uint8_t* buf, size_t len) override {
        if (offset + len > EEPROM.length()) return false;
        for (size_t i = 0; i < len; ++i) EEPROM.update(static_cast<int>(offset + i), buf[i]);
        return true;
    }
};
