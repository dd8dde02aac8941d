#include <cstdio>
#include <cstring>

#include "nmea.h"
#include "test.h"

using vtvl::NmeaParser;

namespace {
// Feeds a sentence given without its checksum, adding a correct one (or a wrong one).
NmeaParser::Result feed_body(NmeaParser& p, const char* body, int checksum_delta = 0) {
    uint8_t sum = 0;
    for (const char* c = body; *c; ++c) sum ^= static_cast<uint8_t>(*c);
    char line[128];
    std::snprintf(line, sizeof(line), "$%s*%02X\r\n", body, (sum + checksum_delta) & 0xFF);
    NmeaParser::Result last = NmeaParser::Result::none;
    for (const char* c = line; *c; ++c) {
        const NmeaParser::Result r = p.feed(*c);
        if (r != NmeaParser::Result::none) last = r;
    }
    return last;
}
NmeaParser::Result feed_raw(NmeaParser& p, const char* line) {
    NmeaParser::Result last = NmeaParser::Result::none;
    for (const char* c = line; *c; ++c) {
        const NmeaParser::Result r = p.feed(*c);
        if (r != NmeaParser::Result::none) last = r;
    }
    return last;
}
}  // namespace

TEST(nmea_gga_fields) {
    NmeaParser p;
    // A real-world sentence with its published checksum (*47).
    CHECK(feed_raw(p, "$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*47\r\n") ==
          NmeaParser::Result::gga);
    const auto& f = p.fix();
    CHECK(f.gga_valid);
    CHECK(f.fix_quality == 1);
    CHECK(f.num_sats == 8);
    CHECK_NEAR(f.hdop, 0.9, 1e-6);
    CHECK_NEAR(f.alt_msl_m, 545.4, 1e-4);
    CHECK_NEAR(f.lat_deg, 48.0 + 7.038 / 60.0, 1e-9);
    CHECK_NEAR(f.lon_deg, 11.0 + 31.0 / 60.0, 1e-9);
    CHECK(f.utc_time_ms == (12u * 3600 + 35 * 60 + 19) * 1000);
    const vtvl::GnssSample s = p.sample(123);
    CHECK(s.fix && s.time_us == 123);
    CHECK_NEAR(s.lat_deg, f.lat_deg, 0.0);
}

TEST(nmea_rmc_fields_south_west) {
    NmeaParser p;
    CHECK(feed_body(p, "GNRMC,081836.50,A,3751.6500,S,14507.3600,W,10.0,360.0,130998,011.3,E,A") ==
          NmeaParser::Result::rmc);
    const auto& f = p.fix();
    CHECK(f.rmc_valid);
    CHECK_NEAR(f.lat_deg, -(37.0 + 51.65 / 60.0), 1e-9);
    CHECK_NEAR(f.lon_deg, -(145.0 + 7.36 / 60.0), 1e-9);
    CHECK_NEAR(f.speed_m_s, 5.14444, 1e-4);
    CHECK_NEAR(f.course_deg, 360.0, 1e-4);
    CHECK(f.date_ddmmyy == 130998);
    CHECK(f.utc_time_ms == (8u * 3600 + 18 * 60 + 36) * 1000 + 500);
}

TEST(nmea_bad_checksum_rejected) {
    NmeaParser p;
    CHECK(feed_body(p, "GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,", 1) ==
          NmeaParser::Result::bad_checksum);
    CHECK(!p.fix().gga_valid);
    CHECK(p.bad_checksum() == 1);
    // A flipped character under a correct-looking checksum is caught too.
    CHECK(feed_raw(p, "$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*48\r\n") ==
          NmeaParser::Result::bad_checksum);
    // No checksum at all is not accepted.
    CHECK(feed_raw(p, "$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,\r\n") ==
          NmeaParser::Result::bad_checksum);
    CHECK(p.good() == 0);
}

TEST(nmea_no_fix_clears_sample) {
    NmeaParser p;
    CHECK(feed_body(p, "GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,") ==
          NmeaParser::Result::gga);
    CHECK(p.sample(0).fix);
    CHECK(feed_body(p, "GPRMC,123520,V,,,,,,,130998,,") == NmeaParser::Result::rmc);
    CHECK(!p.sample(0).fix);  // the latest sentence says the fix is gone
    CHECK(feed_body(p, "GPGGA,123521,,,,,0,00,99.9,,M,,M,,") == NmeaParser::Result::gga);
    CHECK(!p.fix().gga_valid);
}

TEST(nmea_resync_and_overflow) {
    NmeaParser p;
    // Garbage, a sentence cut by a new '$', then a good one.
    CHECK(feed_raw(p, "xx$GPGGA,1235") == NmeaParser::Result::none);
    CHECK(feed_body(p, "GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,") ==
          NmeaParser::Result::gga);
    char longline[200];
    std::memset(longline, 'A', sizeof(longline));
    longline[0] = '$';
    longline[199] = '\0';
    CHECK(feed_raw(p, longline) == NmeaParser::Result::overflow);
    CHECK(feed_body(p, "GPGSV,3,1,11,03,03,111,00") == NmeaParser::Result::unsupported);
}
