#include "fmt.h"

#include <cstring>

namespace vtvl {

namespace {

// Unsigned multiword integer, little-endian 32-bit words, fixed capacity: the largest
// number formed is 2 * (2^53 * 2^971) * 5^20 (fmt_fixed of DBL_MAX, 20 decimals), about
// 1090 bits, or 2 * 2^53 * 5^330 (fmt_general of the smallest subnormal), about 830.
constexpr int kWords = 36;  // 1152 bits

struct Big {
    uint32_t w[kWords];
    int n = 0;  // words in use; w[n-1] != 0 unless n == 0

    void set(uint64_t v) {
        n = 0;
        while (v != 0) {
            w[n++] = static_cast<uint32_t>(v);
            v >>= 32;
        }
    }
    bool zero() const { return n == 0; }
    void trim() {
        while (n > 0 && w[n - 1] == 0) --n;
    }
    bool fits_u64() const { return n <= 2; }
    uint64_t u64() const {
        return (n > 0 ? w[0] : 0u) | (n > 1 ? static_cast<uint64_t>(w[1]) << 32 : 0u);
    }
    void mul(uint32_t m) {
        uint64_t carry = 0;
        for (int i = 0; i < n; ++i) {
            const uint64_t p = static_cast<uint64_t>(w[i]) * m + carry;
            w[i] = static_cast<uint32_t>(p);
            carry = p >> 32;
        }
        if (carry != 0 && n < kWords) w[n++] = static_cast<uint32_t>(carry);
    }
    // Divides in place; returns the remainder.
    uint32_t div(uint32_t d) {
        uint64_t r = 0;
        for (int i = n - 1; i >= 0; --i) {
            const uint64_t cur = (r << 32) | w[i];
            w[i] = static_cast<uint32_t>(cur / d);
            r = cur % d;
        }
        trim();
        return static_cast<uint32_t>(r);
    }
    void shl(int bits) {
        if (n == 0 || bits <= 0) return;
        const int ws = bits / 32, bs = bits % 32;
        int top = n + ws + (bs != 0 ? 1 : 0);
        if (top > kWords) top = kWords;  // unreachable for the documented ranges
        for (int i = top - 1; i >= 0; --i) {
            const int src = i - ws;
            uint32_t v = 0;
            if (src >= 0 && src < n) v = w[src] << bs;
            if (bs != 0 && src - 1 >= 0 && src - 1 < n) v |= w[src - 1] >> (32 - bs);
            w[i] = v;
        }
        n = top;
        trim();
    }
    // Shifts right; returns whether any 1 bit fell off.
    bool shr(int bits) {
        if (n == 0 || bits <= 0) return false;
        const int ws = bits / 32, bs = bits % 32;
        bool lost = false;
        for (int i = 0; i < ws && i < n; ++i) lost |= w[i] != 0;
        if (ws < n && bs != 0) lost |= (w[ws] & ((1u << bs) - 1u)) != 0;
        if (ws >= n) {
            n = 0;
            return lost;
        }
        const int m = n - ws;
        for (int i = 0; i < m; ++i) {
            uint32_t v = w[i + ws] >> bs;
            if (bs != 0 && i + ws + 1 < n) v |= w[i + ws + 1] << (32 - bs);
            w[i] = v;
        }
        n = m;
        trim();
        return lost;
    }
    void add1() {
        for (int i = 0; i < n; ++i) {
            if (++w[i] != 0) return;
        }
        if (n < kWords) w[n++] = 1;
    }
};

constexpr uint32_t k5Pow13 = 1220703125u;   // 5^13, the largest power of 5 in 32 bits
constexpr uint32_t k10Pow9 = 1000000000u;

uint32_t pow5(int k) {
    uint32_t p = 1;
    while (k-- > 0) p *= 5;
    return p;
}

struct Bits {
    bool neg, nan, inf;
    uint64_t mant;  // value = mant * 2^exp2 exactly
    int exp2;
};

Bits decompose(double v) {
    uint64_t b;
    std::memcpy(&b, &v, sizeof b);
    Bits r;
    r.neg = (b >> 63) != 0;
    const int be = static_cast<int>((b >> 52) & 0x7ff);
    const uint64_t frac = b & ((uint64_t{1} << 52) - 1);
    r.nan = be == 0x7ff && frac != 0;
    r.inf = be == 0x7ff && frac == 0;
    if (be == 0) {
        r.mant = frac;
        r.exp2 = -1074;
    } else {
        r.mant = frac | (uint64_t{1} << 52);
        r.exp2 = be - 1075;
    }
    return r;
}

// q = |value| * 10^k rounded to an integer, ties to even, exactly:
// floor(2 * mant * 2^(exp2+k) * 5^k) with a sticky bit for what the floor dropped, then
// halved with the rounding decided by the last bit and the sticky bit.
void round_scaled(const Bits& v, int k, Big& q) {
    q.set(v.mant << 1);
    const int p2 = v.exp2 + k;
    for (int p5 = k; p5 > 0; p5 -= 13) q.mul(p5 >= 13 ? k5Pow13 : pow5(p5));
    if (p2 > 0) q.shl(p2);
    bool sticky = false;
    for (int p5 = -k; p5 > 0; p5 -= 13) sticky |= q.div(p5 >= 13 ? k5Pow13 : pow5(p5)) != 0;
    if (p2 < 0) sticky |= q.shr(-p2);
    const bool half = !q.zero() && (q.w[0] & 1u) != 0;  // the dropped fraction is >= 1/2
    q.shr(1);
    if (half && (sticky || (!q.zero() && (q.w[0] & 1u) != 0))) q.add1();
}

// Output with snprintf's contract: counts everything, stores what fits.
struct Sink {
    char* out;
    size_t size;
    size_t len = 0;
    void put(char c) {
        if (len + 1 < size) out[len] = c;
        ++len;
    }
    void puts(const char* s) {
        while (*s != '\0') put(*s++);
    }
    size_t finish() {
        if (size > 0) out[len < size ? len : size - 1] = '\0';
        return len;
    }
};

// The decimal digits of q, most significant first, as 9-digit chunks.
struct Digits {
    uint32_t chunk[kWords + 2];
    int chunks = 0;
    int count = 0;  // number of digits (1 for zero)

    explicit Digits(Big& q) {
        while (!q.zero()) chunk[chunks++] = q.div(k10Pow9);
        if (chunks == 0) chunk[chunks++] = 0;
        int top = 1;
        for (uint32_t t = chunk[chunks - 1]; t >= 10; t /= 10) ++top;
        count = top + 9 * (chunks - 1);
    }
    // The i-th digit from the most significant (0 <= i < count).
    char at(int i) const {
        const int from_low = count - 1 - i;   // position counted from the least significant
        uint32_t c = chunk[from_low / 9];
        for (int j = from_low % 9; j > 0; --j) c /= 10;
        return static_cast<char>('0' + c % 10);
    }
};

bool special(Sink& s, const Bits& b) {
    if (b.nan) {
        s.puts("nan");
        return true;
    }
    if (b.inf) {
        s.puts(b.neg ? "-inf" : "inf");
        return true;
    }
    return false;
}

}  // namespace

size_t fmt_fixed(char* out, size_t out_size, double value, int decimals) {
    Sink s{out, out_size};
    const Bits b = decompose(value);
    if (special(s, b)) return s.finish();
    const int d = decimals < 0 ? 0 : (decimals > kFmtMaxDecimals ? kFmtMaxDecimals : decimals);
    Big q;
    round_scaled(b, d, q);
    const Digits dig(q);
    if (b.neg) s.put('-');
    const int pad = dig.count < d + 1 ? d + 1 - dig.count : 0;  // leading zeros: "0.005"
    const int total = dig.count + pad;
    for (int i = 0; i < total; ++i) {
        if (d > 0 && i == total - d) s.put('.');
        s.put(i < pad ? '0' : dig.at(i - pad));
    }
    return s.finish();
}

size_t fmt_general(char* out, size_t out_size, double value, int precision) {
    Sink s{out, out_size};
    const Bits b = decompose(value);
    if (special(s, b)) return s.finish();
    const int p = precision < 1 ? 1 : (precision > kFmtMaxPrecision ? kFmtMaxPrecision
                                                                      : precision);
    uint64_t lo = 1;  // 10^(p-1)
    for (int i = 1; i < p; ++i) lo *= 10;
    const uint64_t hi = lo * 10;  // 10^p
    // x: the decimal exponent of the value rounded to p digits. Start from the binary
    // exponent (x ~ floor(log2 * 0.30103)) and correct by one until q has p digits.
    int x = 0;
    Big q;
    if (b.mant == 0) {
        q.set(0);
    } else {
        int top = 63;
        while (((b.mant >> top) & 1u) == 0) --top;
        const int e2 = b.exp2 + top;  // floor(log2 |value|)
        x = (e2 >= 0 ? e2 * 30103 : e2 * 30103 - 99999) / 100000;
        for (int tries = 0; tries < 4; ++tries) {
            round_scaled(b, p - 1 - x, q);
            if (!q.fits_u64() || q.u64() >= hi) {
                ++x;
            } else if (q.u64() < lo) {
                --x;
            } else {
                break;
            }
        }
    }
    // the p significant digits, trailing zeros removed
    char dig[kFmtMaxPrecision + 1];
    uint64_t v = q.u64();
    int nd = p;
    for (int i = p - 1; i >= 0; --i) {
        dig[i] = static_cast<char>('0' + v % 10);
        v /= 10;
    }
    while (nd > 1 && dig[nd - 1] == '0') --nd;
    if (b.mant == 0) x = 0;
    if (b.neg) s.put('-');
    if (x >= -4 && x < p) {
        if (x >= 0) {
            for (int i = 0; i <= x; ++i) s.put(i < nd ? dig[i] : '0');
            if (nd > x + 1) {
                s.put('.');
                for (int i = x + 1; i < nd; ++i) s.put(dig[i]);
            }
        } else {
            s.puts("0.");
            for (int i = 0; i < -x - 1; ++i) s.put('0');
            for (int i = 0; i < nd; ++i) s.put(dig[i]);
        }
    } else {
        s.put(dig[0]);
        if (nd > 1) {
            s.put('.');
            for (int i = 1; i < nd; ++i) s.put(dig[i]);
        }
        s.put('e');
        s.put(x < 0 ? '-' : '+');
        const int ax = x < 0 ? -x : x;
        if (ax >= 100) s.put(static_cast<char>('0' + ax / 100));
        s.put(static_cast<char>('0' + ax / 10 % 10));
        s.put(static_cast<char>('0' + ax % 10));
    }
    return s.finish();
}

TextBuilder::TextBuilder(char* buf, size_t size) : buf_(buf), size_(size), len_(0) {
    if (size_ > 0) buf_[0] = '\0';
}

TextBuilder TextBuilder::after(char* buf, size_t size) {
    TextBuilder t(buf, 0);
    t.size_ = size;
    size_t n = 0;
    while (n + 1 < size && buf[n] != '\0') ++n;
    t.len_ = n;
    if (size > 0) buf[n] = '\0';
    return t;
}

TextBuilder& TextBuilder::str(const char* s) { return str(s, static_cast<size_t>(-1)); }

TextBuilder& TextBuilder::str(const char* s, size_t max_chars) {
    if (s == nullptr) return *this;
    for (size_t i = 0; i < max_chars && s[i] != '\0' && len_ + 1 < size_; ++i) {
        buf_[len_++] = s[i];
    }
    if (size_ > 0) buf_[len_] = '\0';
    return *this;
}

TextBuilder& TextBuilder::integer(long long value) {
    char tmp[24];  // 20 digits of 2^64 + sign
    int n = 0;
    unsigned long long u = value < 0 ? 0ull - static_cast<unsigned long long>(value)
                                     : static_cast<unsigned long long>(value);
    do {
        tmp[n++] = static_cast<char>('0' + u % 10);
        u /= 10;
    } while (u != 0);
    if (value < 0) tmp[n++] = '-';
    char out[24];
    for (int i = 0; i < n; ++i) out[i] = tmp[n - 1 - i];
    out[n] = '\0';
    return str(out);
}

TextBuilder& TextBuilder::fixed(double value, int decimals) {
    if (len_ + 1 >= size_) return *this;
    const size_t room = size_ - len_;
    const size_t n = fmt_fixed(buf_ + len_, room, value, decimals);
    len_ += n < room ? n : room - 1;
    return *this;
}

TextBuilder& TextBuilder::general(double value, int precision) {
    if (len_ + 1 >= size_) return *this;
    const size_t room = size_ - len_;
    const size_t n = fmt_general(buf_ + len_, room, value, precision);
    len_ += n < room ? n : room - 1;
    return *this;
}

}  // namespace vtvl
