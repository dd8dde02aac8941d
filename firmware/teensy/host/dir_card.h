// A host directory standing in for the SD card (vtvl_sitl --sd-dir DIR), the same layout
// as groundstation/onboard_log/card.py: DIR/logs/NNNNN.tlog and DIR/logs/LASTLOG.TXT.
// A directory that does not exist is a missing card; --sd-size-mb N caps the logs'
// total size (full when reached, ENOSPC past it).
//
// The readers confine paths as card.py's SdCard.confine: no ".." component, every
// symlink followed (realpath), the result the card root or inside it, else ENOENT; a
// resolution error (ELOOP) is returned as it is.
#pragma once

#include <cstdint>
#include <string>

#include "card.h"

namespace vtvl {

class DirCard final : public Card {
 public:
    // root nullptr: the vehicle has no card. capacity 0: unbounded.
    explicit DirCard(const char* root, uint64_t capacity_bytes = 0);
    ~DirCard();

    CardState probe() override;
    bool present() override;
    const char* last_error() const override { return last_error_; }
    uint64_t room_bytes() override;
    int create(const char* path) override;
    int append(const uint8_t* data, size_t len) override;
    int flush() override;
    int close_write() override;
    int open_read(const char* path, uint32_t* size) override;
    int read(int handle, uint32_t offset, uint8_t* buf, size_t len) override;
    void close_read(int handle) override;
    int entry(const char* dir, uint32_t index, CardEntry& out) override;
    int stat_file(const char* path, uint32_t* size) override;
    int remove(const char* path) override;
    int make_dir(const char* path) override;
    int write_small(const char* path, const char* text, size_t len) override;

 private:
    std::string host_path(const char* path) const;
    int real_root(std::string& out) const;
    // The resolved host path of a card path inside the card: 0, or a negative errno.
    int confine(const char* path, std::string& real) const;
    // One entry of the (resolved) directory dir, for entry().
    static void describe(const std::string& root, const std::string& dir,
                         const std::string& name, CardEntry& out);
    int error(int err);
    uint64_t used_bytes();

    bool has_root_;
    std::string root_;
    uint64_t capacity_;
    int write_fd_ = -1;
    int readers_[kMaxReaders];
    char last_error_[48] = {0};
};

}  // namespace vtvl
