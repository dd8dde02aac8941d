// core/fmt: "%.Nf" / "%.Ng" without printf, against the host's glibc printf (exact,
// ties to even, like Python's format(), which the mirror's texts use).
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <limits>
#include <string_view>

#include "fmt.h"
#include "test.h"

using namespace vtvl;

namespace {

std::string_view sv(const char* s) { return s; }

// fmt_fixed == snprintf("%.*f") for value and decimals; prints the first mismatches.
bool same_fixed(double v, int d) {
    char want[512], got[512];
    std::snprintf(want, sizeof(want), "%.*f", d, v);
    const size_t n = fmt_fixed(got, sizeof(got), v, d);
    if (std::strcmp(want, got) == 0 && n == std::strlen(want)) return true;
    static int shown = 0;
    if (shown++ < 10) std::printf("  fixed %.17g d=%d: want '%s' got '%s'\n", v, d, want, got);
    return false;
}

bool same_general(double v, int p) {
    char want[64], got[64];
    std::snprintf(want, sizeof(want), "%.*g", p, v);
    const size_t n = fmt_general(got, sizeof(got), v, p);
    if (std::strcmp(want, got) == 0 && n == std::strlen(want)) return true;
    static int shown = 0;
    if (shown++ < 10) std::printf("  general %.17g p=%d: want '%s' got '%s'\n", v, p, want, got);
    return false;
}

// xorshift64*: deterministic, no <random> distribution differences between libstdc++s
uint64_t rng_state = 0x9E3779B97F4A7C15ull;
uint64_t next_u64() {
    rng_state ^= rng_state >> 12;
    rng_state ^= rng_state << 25;
    rng_state ^= rng_state >> 27;
    return rng_state * 2685821657736338717ull;
}
double from_bits(uint64_t b) {
    double v;
    std::memcpy(&v, &b, sizeof v);
    return v;
}

}  // namespace

TEST(fmt_fixed_basic) {
    char b[64];
    fmt_fixed(b, sizeof(b), 1.2345, 3);
    CHECK(sv(b) == "1.234" || sv(b) == "1.235");
    CHECK(same_fixed(1.2345, 3));
    fmt_fixed(b, sizeof(b), 0.0, 3);
    CHECK(sv(b) == "0.000");
    fmt_fixed(b, sizeof(b), -0.0, 3);
    CHECK(sv(b) == "-0.000");          // sign kept, as printf and Python do
    fmt_fixed(b, sizeof(b), -0.0001, 3);
    CHECK(sv(b) == "-0.000");
    fmt_fixed(b, sizeof(b), 0.125, 2);
    CHECK(sv(b) == "0.12");            // exact tie: to even
    fmt_fixed(b, sizeof(b), 0.375, 2);
    CHECK(sv(b) == "0.38");
    fmt_fixed(b, sizeof(b), 2.5, 0);
    CHECK(sv(b) == "2");
    fmt_fixed(b, sizeof(b), 3.5, 0);
    CHECK(sv(b) == "4");
    fmt_fixed(b, sizeof(b), 1.005, 2);
    CHECK(sv(b) == "1.00");            // 1.00499999999999989... in binary
    fmt_fixed(b, sizeof(b), 0.005, 2);
    CHECK(sv(b) == "0.01");            // 0.005000000000000000104...
    fmt_fixed(b, sizeof(b), 9.9996, 3);
    CHECK(sv(b) == "10.000");          // carry into a new digit
    fmt_fixed(b, sizeof(b), -12.3456, 1);
    CHECK(sv(b) == "-12.3");
    fmt_fixed(b, sizeof(b), 200.0, 0);
    CHECK(sv(b) == "200");
    fmt_fixed(b, sizeof(b), 7.0, -3);  // negative decimals: as 0
    CHECK(sv(b) == "7");
}

TEST(fmt_fixed_special_values) {
    char b[16];
    fmt_fixed(b, sizeof(b), std::numeric_limits<double>::quiet_NaN(), 3);
    CHECK(sv(b) == "nan");
    fmt_fixed(b, sizeof(b), -std::numeric_limits<double>::quiet_NaN(), 3);
    CHECK(sv(b) == "nan");             // Python prints "nan" whatever the sign bit
    fmt_fixed(b, sizeof(b), INFINITY, 2);
    CHECK(sv(b) == "inf");
    fmt_fixed(b, sizeof(b), -INFINITY, 2);
    CHECK(sv(b) == "-inf");
    fmt_general(b, sizeof(b), -INFINITY);
    CHECK(sv(b) == "-inf");
    fmt_general(b, sizeof(b), NAN);
    CHECK(sv(b) == "nan");
}

TEST(fmt_fixed_large_and_tiny_values) {
    CHECK(same_fixed(1e15 + 0.3, 3));
    CHECK(same_fixed(123456789012345678.0, 2));
    CHECK(same_fixed(1e22, 0));
    CHECK(same_fixed(1e300, 3));
    CHECK(same_fixed(-std::numeric_limits<double>::max(), 20));   // 309 digits + 20
    CHECK(same_fixed(std::numeric_limits<double>::min(), 20));
    CHECK(same_fixed(std::numeric_limits<double>::denorm_min(), 20));
    CHECK(same_fixed(4.9999999999999996e-21, 20));
    CHECK(same_fixed(5e-21, 20));
    CHECK(same_fixed(static_cast<double>(UINT64_MAX), 1));
}

TEST(fmt_fixed_truncates_like_snprintf) {
    char b[8];
    std::memset(b, 'x', sizeof(b));
    const size_t n = fmt_fixed(b, sizeof(b), -1234.5678, 3);
    CHECK(n == std::strlen("-1234.568"));   // the whole length, as snprintf returns
    CHECK(sv(b) == "-1234.5");              // 7 chars + NUL
    CHECK(fmt_fixed(b, 0, 1.0, 1) == 3);    // size 0: nothing written
    CHECK(b[0] == '-');
    char one[1] = {'x'};
    CHECK(fmt_fixed(one, 1, 1.0, 1) == 3 && one[0] == '\0');
}

TEST(fmt_fixed_matches_printf_on_random_values) {
    int bad = 0;
    // random bit patterns (every exponent), at every decimals count
    for (int i = 0; i < 20000; ++i) {
        const double v = from_bits(next_u64());
        if (!std::isfinite(v)) continue;
        if (!same_fixed(v, static_cast<int>(next_u64() % 21))) ++bad;
    }
    // the values the texts carry: degrees, volts, ms, ..., and near-ties of N decimals
    for (int i = 0; i < 200000; ++i) {
        const int d = static_cast<int>(next_u64() % 5);
        const double scale = std::pow(10.0, d);
        const double k = static_cast<double>(static_cast<int64_t>(next_u64() % 2000001) - 1000000);
        double v = (k + 0.5) / scale;                      // a decimal tie (rarely exact)
        const int nudge = static_cast<int>(next_u64() % 5) - 2;
        for (int j = 0; j < (nudge < 0 ? -nudge : nudge); ++j) {
            v = std::nextafter(v, nudge < 0 ? -INFINITY : INFINITY);
        }
        if (!same_fixed(v, d)) ++bad;
        const double u = static_cast<double>(next_u64() >> 11) / 9007199254740992.0 * 400.0 - 200.0;
        if (!same_fixed(u, d)) ++bad;
    }
    // exact binary ties: n / 2^m with few bits
    for (int m = 1; m <= 12; ++m) {
        for (int n = -3000; n <= 3000; ++n) {
            const double v = std::ldexp(static_cast<double>(n), -m);
            for (int d = 0; d <= m; ++d) {
                if (!same_fixed(v, d)) ++bad;
            }
        }
    }
    CHECK(bad == 0);
}

TEST(fmt_general_matches_printf) {
    char b[32];
    fmt_general(b, sizeof(b), 0.0);
    CHECK(sv(b) == "0");
    fmt_general(b, sizeof(b), -0.0);
    CHECK(sv(b) == "-0");
    fmt_general(b, sizeof(b), 1e-6);
    CHECK(sv(b) == "1e-06");
    fmt_general(b, sizeof(b), 100000.0);
    CHECK(sv(b) == "100000");
    fmt_general(b, sizeof(b), 1e6);
    CHECK(sv(b) == "1e+06");
    fmt_general(b, sizeof(b), static_cast<double>(0.1f));
    CHECK(sv(b) == "0.1");
    fmt_general(b, sizeof(b), 999999.5);
    CHECK(sv(b) == "1e+06");
    fmt_general(b, sizeof(b), 1e100);
    CHECK(sv(b) == "1e+100");
    int bad = 0;
    for (double v : {0.0001, 0.00001, 123456.0, 1234567.0, 0.5, 2.0, 3.14159265, 1e-300,
                     5e-324, 1.7976931348623157e308, 65535.0, 16777216.0, -128.0,
                     0.000123456789, 9.9999995, 9.99999949999}) {
        for (int p = 0; p <= 17; ++p) {
            if (!same_general(v, p)) ++bad;
            if (!same_general(-v, p)) ++bad;
        }
    }
    for (int i = 0; i < 50000; ++i) {
        const double v = from_bits(next_u64());
        if (!std::isfinite(v)) continue;
        if (!same_general(v, static_cast<int>(next_u64() % 18))) ++bad;
        // float32 table limits, the only %g user (parameter ranges)
        uint32_t fb = static_cast<uint32_t>(next_u64());
        float f;
        std::memcpy(&f, &fb, sizeof f);
        if (std::isfinite(f) && !same_general(static_cast<double>(f), 6)) ++bad;
    }
    CHECK(bad == 0);
}

TEST(fmt_text_builder) {
    char b[51];
    TextBuilder(b, sizeof(b)).str("tilt ").fixed(12.345, 1).str(" deg above the ").fixed(10.0, 1)
        .str(" deg limit");
    CHECK(sv(b) == "tilt 12.3 deg above the 10.0 deg limit");
    TextBuilder t = TextBuilder::after(b, sizeof(b));
    CHECK(t.length() == std::strlen(b));
    t.str("; ").general(1e-6).str("..").general(5.0);
    CHECK(sv(b) == "tilt 12.3 deg above the 10.0 deg limit; 1e-06..5");
    // truncation at the buffer's end, always terminated
    char s[10];
    TextBuilder u(s, sizeof(s));
    u.str("abc").fixed(-123456.789, 3).str("zzz").fixed(1.0, 1);
    CHECK(sv(s) == "abc-12345" && u.length() == 9);
    TextBuilder z(s, 0);
    z.str("abc").fixed(1.0, 2);
    CHECK(z.length() == 0);
}
