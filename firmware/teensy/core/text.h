// Bounded C-string copy: always NUL-terminates, truncates silently (STATUSTEXT's 50
// chars are the limit everywhere), and unlike snprintf("%s") draws no truncation warning.
#pragma once

#include <cstddef>

namespace vtvl {

inline void copy_text(char* dst, size_t dst_size, const char* src) {
    if (dst_size == 0) return;
    size_t i = 0;
    for (; src != nullptr && src[i] != '\0' && i + 1 < dst_size; ++i) dst[i] = src[i];
    for (size_t j = i; j < dst_size; ++j) dst[j] = '\0';  // zero the tail: it goes on the wire
}

}  // namespace vtvl
