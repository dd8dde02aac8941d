#include "signing_record.h"

#include <cstring>

namespace vtvl {

namespace {

constexpr uint32_t kMagic = 0x31475356u;  // "VSG1"
constexpr size_t kLen = 4 + 1 + 32 + 8 + 2;
static_assert(kLen <= storage_layout::kSigningSize, "signing record overflows its slot");

// CRC-16/CCITT-FALSE: a blank (0xFF) or torn record must not pass as a key.
uint16_t crc16(const uint8_t* p, size_t n) {
    uint16_t crc = 0xFFFF;
    for (size_t i = 0; i < n; ++i) {
        crc ^= static_cast<uint16_t>(p[i]) << 8;
        for (int b = 0; b < 8; ++b) {
            crc = (crc & 0x8000) ? static_cast<uint16_t>((crc << 1) ^ 0x1021)
                                 : static_cast<uint16_t>(crc << 1);
        }
    }
    return crc;
}

void put_le(uint8_t* p, uint64_t v, size_t n) {
    for (size_t i = 0; i < n; ++i) p[i] = static_cast<uint8_t>(v >> (8 * i));
}

uint64_t get_le(const uint8_t* p, size_t n) {
    uint64_t v = 0;
    for (size_t i = 0; i < n; ++i) v |= static_cast<uint64_t>(p[i]) << (8 * i);
    return v;
}

}  // namespace

bool SigningRecord::load(Storage& storage) {
    uint8_t buf[kLen];
    if (!storage.load(storage_layout::kSigningOffset, buf, kLen)) return false;
    if (get_le(buf, 4) != kMagic) return false;
    if (get_le(buf + kLen - 2, 2) != crc16(buf, kLen - 2)) return false;
    enabled = buf[4] != 0;
    std::memcpy(secret_key, buf + 5, 32);
    timestamp = get_le(buf + 37, 8);
    return true;
}

bool SigningRecord::save(Storage& storage) const {
    uint8_t buf[kLen];
    put_le(buf, kMagic, 4);
    buf[4] = enabled ? 1 : 0;
    std::memcpy(buf + 5, secret_key, 32);
    put_le(buf + 37, timestamp, 8);
    put_le(buf + kLen - 2, crc16(buf, kLen - 2), 2);
    return storage.store(storage_layout::kSigningOffset, buf, kLen);
}

}  // namespace vtvl
