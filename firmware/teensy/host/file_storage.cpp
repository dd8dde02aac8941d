#include "file_storage.h"

#include <cstdio>
#include <cstring>

namespace vtvl {

FileStorage::FileStorage(const char* path) : path_(path) {
    std::memset(bytes_, 0xFF, sizeof(bytes_));  // erased EEPROM reads 0xFF
    if (path_ == nullptr) return;
    if (FILE* f = std::fopen(path_, "rb")) {
        const size_t n = std::fread(bytes_, 1, sizeof(bytes_), f);
        (void)n;  // a short file leaves the rest erased
        std::fclose(f);
    }
}

bool FileStorage::load(uint32_t offset, uint8_t* buf, size_t len) {
    if (offset + len > kSize) return false;
    std::memcpy(buf, bytes_ + offset, len);
    return true;
}

bool FileStorage::store(uint32_t offset, const uint8_t* buf, size_t len) {
    if (offset + len > kSize) return false;
    std::memcpy(bytes_ + offset, buf, len);
    if (path_ == nullptr) return true;
    // Write-then-rename: a SITL killed mid-write keeps the old record, as wear-levelled
    // EEPROM emulation does on the board.
    char tmp[4200];
    std::snprintf(tmp, sizeof(tmp), "%s.tmp", path_);
    FILE* f = std::fopen(tmp, "wb");
    if (f == nullptr) return false;
    const bool ok = std::fwrite(bytes_, 1, sizeof(bytes_), f) == sizeof(bytes_);
    std::fclose(f);
    return ok && std::rename(tmp, path_) == 0;
}

}  // namespace vtvl
