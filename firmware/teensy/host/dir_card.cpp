#include "dir_card.h"

#include <dirent.h>
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <vector>

namespace vtvl {

namespace {
// realpath(3) (every symlink followed, the file must exist): 0 or a negative errno.
int real_path(const std::string& path, std::string& out) {
    char* r = ::realpath(path.c_str(), nullptr);
    if (r == nullptr) return -errno;
    out = r;
    std::free(r);
    return 0;
}

bool within(const std::string& root, const std::string& real) {
    if (real == root) return true;
    const std::string prefix = root.back() == '/' ? root : root + "/";
    return real.compare(0, prefix.size(), prefix) == 0;
}

bool has_dotdot(const char* path) {
    const char* p = path;
    while (*p) {
        while (*p == '/') ++p;
        const char* e = p;
        while (*e && *e != '/') ++e;
        if (e - p == 2 && p[0] == '.' && p[1] == '.') return true;
        p = e;
    }
    return false;
}

uint32_t clamp_u32(int64_t v) {
    return v < 0 ? 0u : v > static_cast<int64_t>(kMaxServedBytes) ? 0xFFFFFFFFu
                                                                  : static_cast<uint32_t>(v);
}
}  // namespace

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

int DirCard::real_root(std::string& out) const {
    if (!has_root_ || real_path(root_, out) != 0) return -ENODEV;
    return 0;
}

int DirCard::confine(const char* path, std::string& real) const {
    std::string root;
    if (real_root(root) != 0) return -ENODEV;
    if (has_dotdot(path)) return -ENOENT;
    const int rc = real_path(root + "/" + path, real);
    if (rc != 0) return rc;
    return within(root, real) ? 0 : -ENOENT;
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
    if (slot < 0) return -EMFILE;
    if (!present()) return -ENODEV;
    std::string real;
    const int rc = confine(path, real);
    if (rc < 0) return rc;
    const int fd = ::open(real.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC);   // a FIFO: no wait
    if (fd < 0) return -errno;
    struct stat st;
    if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
        ::close(fd);
        return -ENOENT;
    }
    if (static_cast<uint64_t>(st.st_size) > kMaxServedBytes) {
        ::close(fd);
        return -EFBIG;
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
    std::string root, d;
    if (real_root(root) != 0) return -ENODEV;
    const int rc = confine(dir, d);
    if (rc < 0) return rc == -ENOTDIR ? -ENOENT : rc;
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
    out = CardEntry{};
    describe(root, d, names[index], out);
    return 1;
}

void DirCard::describe(const std::string& root, const std::string& dir, const std::string& name,
                       CardEntry& out) {
    std::strncpy(out.name, name.c_str(), sizeof(out.name) - 1);
    const std::string full = dir + "/" + name;
    struct stat st;
    std::string real;
    out.skip = name.size() >= CardEntry::kNameLen || ::lstat(full.c_str(), &st) != 0 ||
               (S_ISLNK(st.st_mode) && (real_path(full, real) != 0 || !within(root, real))) ||
               ::stat(full.c_str(), &st) != 0 || !(S_ISDIR(st.st_mode) || S_ISREG(st.st_mode));
    if (out.skip) return;
    out.dir = S_ISDIR(st.st_mode);
    out.size = out.dir ? 0 : clamp_u32(st.st_size);
    out.mtime_s = st.st_mtime > static_cast<int64_t>(0xFFFFFFFFu) ? 0 : clamp_u32(st.st_mtime);
}

int DirCard::stat_file(const char* path, uint32_t* size) {
    if (!present()) return 0;
    std::string real;
    const int rc = confine(path, real);
    if (rc == -ENOENT || rc == -ENOTDIR || rc == -ENODEV) return 0;
    if (rc < 0) return rc;
    struct stat st;
    if (::stat(real.c_str(), &st) != 0 || !S_ISREG(st.st_mode)) return 0;
    if (size) *size = clamp_u32(st.st_size);
    return 1;
}

int DirCard::remove(const char* path) {
    if (!present()) return -ENODEV;
    std::string real;
    int rc = confine(path, real);   // a link out of the card is not there at all
    if (rc < 0) return rc;
    // the entry named, in its resolved directory: a symlink is removed, not its target
    const std::string p = path;
    const size_t slash = p.find_last_of('/');
    const std::string name = slash == std::string::npos ? p : p.substr(slash + 1);
    const std::string parent = slash == std::string::npos ? "" : p.substr(0, slash);
    if (name.empty() || name == ".") return -ENOENT;
    std::string dir;
    rc = confine(parent.c_str(), dir);
    if (rc < 0) return rc;
    return ::unlink((dir + "/" + name).c_str()) == 0 ? 0 : -errno;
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
