// Bounded C-string copy: always NUL-terminates, truncates silently at the buffer's size,
// and unlike snprintf("%s") draws no truncation warning.
#pragma once

#include <cstddef>

namespace vtvl {

// Longest text a status message may carry end to end: longer than one STATUSTEXT (50
// chars), sent as MAVLink 2 chunks (id + chunk_seq) like the Python vehicle does.
constexpr size_t kStatusTextMax = 150;

inline void copy_text(char* dst, size_t dst_size, const char* src) {
    if (dst_size == 0) return;
    size_t i = 0;
    for (; src != nullptr && src[i] != '\0' && i + 1 < dst_size; ++i) dst[i] = src[i];
    for (size_t j = i; j < dst_size; ++j) dst[j] = '\0';  // zero the tail: it goes on the wire
}

}  // namespace vtvl
