#include "dir_card.h"

#include <dirent.h>
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <vector>

namespace vtvl {

DirCard::DirCard(const char* root, uint64_t capacity_bytes)
    : has_root_(root != nullptr), root_(root ? root : ""), capacity_(capacity_bytes) {
    for (int& r : readers_) r = -1;
}

DirCard::~DirCard() {
    if (write_fd_ >= 0) ::close(write_fd_);
    for (int r : readers_) {
        if (r >= 0) ::close(r);
    }
}

std::string DirCard::host_path(const char* path) const {
    std::string p = root_;
    if (path[0] != '/') p += '/';
    p += path;
    return p;
}

int DirCard::error(int err) {
    std::strncpy(last_error_, std::strerror(err), sizeof(last_error_) - 1);
    return -err;
}

bool DirCard::present() {
    struct stat st;
    return has_root_ && ::stat(root_.c_str(), &st) == 0 && S_ISDIR(st.st_mode);
}

uint64_t DirCard::used_bytes() {
    uint64_t used = 0;
    CardEntry e;
    for (uint32_t i = 0; entry("/logs", i, e) == 1; ++i) {
        if (!e.dir) used += e.size;
    }
    return used;
}

CardState DirCard::probe() {
    if (!present()) return CardState::missing;
    if (capacity_ != 0 && used_bytes() >= capacity_) return CardState::full;
    return CardState::ready;
}

uint64_t DirCard::room_bytes() {
    if (capacity_ == 0) return UINT64_MAX;
    const uint64_t used = used_bytes();
    return used >= capacity_ ? 0 : capacity_ - used;
}

int DirCard::create(const char* path) {
    if (!present()) return error(ENODEV);
    if (write_fd_ >= 0) ::close(write_fd_);
    write_fd_ = ::open(host_path(path).c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    return write_fd_ < 0 ? error(errno) : 0;
}

int DirCard::append(const uint8_t* data, size_t len) {
    if (write_fd_ < 0) return error(EBADF);
    while (len > 0) {
        const ssize_t n = ::write(write_fd_, data, len);
        if (n < 0) {
            if (errno == EINTR) continue;
            return error(errno);
        }
        data += n;
        len -= static_cast<size_t>(n);
    }
    return 0;
}

int DirCard::flush() { return write_fd_ < 0 ? error(EBADF) : 0; }   // write(2) is unbuffered

int DirCard::close_write() {
    if (write_fd_ < 0) return 0;
    const int fd = write_fd_;
    write_fd_ = -1;
    const int s = ::fsync(fd);
    const int e = errno;
    ::close(fd);
    return s < 0 ? error(e) : 0;
}

int DirCard::open_read(const char* path, uint32_t* size) {
    int slot = -1;
    for (int i = 0; i < kMaxReaders && slot < 0; ++i) {
        if (readers_[i] < 0) slot = i;
    }
    if (slot < 0) return error(EMFILE);
    if (!present()) return error(ENODEV);
    const int fd = ::open(host_path(path).c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) return error(errno);
    struct stat st;
    if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
        ::close(fd);
        return error(ENOENT);
    }
    readers_[slot] = fd;
    if (size) *size = static_cast<uint32_t>(st.st_size);
    return slot;
}

int DirCard::read(int handle, uint32_t offset, uint8_t* buf, size_t len) {
    if (handle < 0 || handle >= kMaxReaders || readers_[handle] < 0) return error(EBADF);
    const ssize_t n = ::pread(readers_[handle], buf, len, static_cast<off_t>(offset));
    return n < 0 ? error(errno) : static_cast<int>(n);
}

void DirCard::close_read(int handle) {
    if (handle < 0 || handle >= kMaxReaders || readers_[handle] < 0) return;
    ::close(readers_[handle]);
    readers_[handle] = -1;
}

int DirCard::entry(const char* dir, uint32_t index, CardEntry& out) {
    if (!present()) return -ENODEV;
    const std::string d = host_path(dir);
    DIR* h = ::opendir(d.c_str());
    if (h == nullptr) return errno == ENOENT || errno == ENOTDIR ? -ENOENT : -errno;
    std::vector<std::string> names;
    while (dirent* e = ::readdir(h)) {
        if (std::strcmp(e->d_name, ".") == 0 || std::strcmp(e->d_name, "..") == 0) continue;
        names.emplace_back(e->d_name);
    }
    ::closedir(h);
    std::sort(names.begin(), names.end());
    if (index >= names.size()) return 0;
    const std::string& name = names[index];
    struct stat st;
    const std::string full = d + "/" + name;
    out = CardEntry{};
    std::strncpy(out.name, name.c_str(), sizeof(out.name) - 1);
    if (::stat(full.c_str(), &st) == 0) {
        out.dir = S_ISDIR(st.st_mode);
        out.size = out.dir ? 0 : static_cast<uint32_t>(st.st_size);
        out.mtime_s = static_cast<uint32_t>(st.st_mtime);
    }
    return 1;
}

int DirCard::stat_file(const char* path, uint32_t* size) {
    if (!present()) return 0;
    struct stat st;
    if (::stat(host_path(path).c_str(), &st) != 0 || !S_ISREG(st.st_mode)) return 0;
    if (size) *size = static_cast<uint32_t>(st.st_size);
    return 1;
}

int DirCard::remove(const char* path) {
    if (!present()) return error(ENODEV);
    return ::unlink(host_path(path).c_str()) == 0 ? 0 : error(errno);
}

int DirCard::make_dir(const char* path) {
    if (!present()) return error(ENODEV);
    if (::mkdir(host_path(path).c_str(), 0755) == 0 || errno == EEXIST) return 0;
    return error(errno);
}

int DirCard::write_small(const char* path, const char* text, size_t len) {
    if (!present()) return error(ENODEV);
    const int fd = ::open(host_path(path).c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    if (fd < 0) return error(errno);
    const ssize_t n = ::write(fd, text, len);
    const int e = errno;
    ::close(fd);
    return n == static_cast<ssize_t>(len) ? 0 : error(n < 0 ? e : EIO);
}

}  // namespace vtvl
