// Float formatting without printf's %f / %g.
//
// newlib-nano's printf has no floating point (the PIL image printed "gyro bias (, , )"),
// and full newlib's %f goes through _dtoa_r, which allocates (Balloc) -- the core has no
// heap. These print what glibc's printf and Python's format() print for "%.Nf" / "%.Ng":
// the exact binary value correctly rounded, ties to even ("0.125" -> "0.12"), the sign of
// a negative value kept when it rounds to zero ("-0.000"), "nan", "inf", "-inf", and the
// full digits of large values. Exact arithmetic on a fixed-size multiword integer on the
// stack (~0.3 KB), no heap, no libm. STATUSTEXT is the only user: a few per second.
#pragma once

#include <cstddef>
#include <cstdint>

namespace vtvl {

constexpr int kFmtMaxDecimals = 20;   // fmt_fixed clamps decimals to 0..20
constexpr int kFmtMaxPrecision = 17;  // fmt_general clamps significant digits to 1..17

// "%.*f" of value into out (at most out_size - 1 chars, always NUL-terminated when
// out_size > 0). Returns the length of the whole text, like snprintf: a return value
// >= out_size means it was truncated.
size_t fmt_fixed(char* out, size_t out_size, double value, int decimals);

// "%.*g" of value (precision significant digits, 0 taken as 1): fixed or exponent form
// by C's rule, trailing zeros removed, exponent at least two digits ("1e-06").
size_t fmt_general(char* out, size_t out_size, double value, int precision = 6);

// Builds a NUL-terminated text in a caller's buffer piece by piece, truncating silently
// at its end (STATUSTEXT's 50 chars are the limit everywhere), e.g.
//   TextBuilder(buf, sizeof(buf)).str("tilt ").fixed(deg, 1).str(" deg");
// The core formats every text with it: no printf is linked into the firmware (newlib's
// printf family drags in malloc even for snprintf).
class TextBuilder {
public:
    // Starts empty (buf[0] = '\0').
    TextBuilder(char* buf, size_t size);
    // Continues after the text already in buf.
    static TextBuilder after(char* buf, size_t size);

    TextBuilder& str(const char* s);
    TextBuilder& str(const char* s, size_t max_chars);  // at most max_chars ("%.16s")
    TextBuilder& integer(long long value);                // "%lld"
    TextBuilder& fixed(double value, int decimals);
    TextBuilder& general(double value, int precision = 6);

    const char* c_str() const { return buf_; }
    size_t length() const { return len_; }  // chars held (without the NUL)

private:
    char* buf_;
    size_t size_;
    size_t len_;
};

}  // namespace vtvl
