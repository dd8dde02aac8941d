// The persisted MAVLink 2 signing state: the secret key and the last timestamp, so that
// after a reboot the vehicle neither forgets its key nor reuses a timestamp (which the
// ground station would reject as a replay).
#pragma once

#include <cstdint>

#include "storage.h"

namespace vtvl {

struct SigningRecord {
    bool enabled = false;
    uint8_t secret_key[32] = {0};
    uint64_t timestamp = 0;   // MAVLink units: 10 us since 2015-01-01 00:00 UTC

    // false when the store has no valid record (blank EEPROM, bad CRC): signing off.
    bool load(Storage& storage);
    bool save(Storage& storage) const;
};

}  // namespace vtvl
