#include <cmath>
#include <cstring>

#include "param_store.h"
#include "test.h"
#include "vtvl_params.h"

using namespace vtvl;

namespace {
const ParamDef kTable[] = {
    {"GAIN_P", 1, ParamType::real32, 1.0f, 0.0f, 5.0f, false, false, false, "1/s"},
    {"SERVO_REV", 2, ParamType::int32, 1.0f, -1.0f, 1.0f, true, true, false, ""},
    {"LOOP_DIV", 5, ParamType::int32, 2.0f, 1.0f, 10.0f, true, false, false, ""},
};
}  // namespace

TEST(params_refusals_keep_old_value) {
    ParamStore s(kTable, 3);
    Reason why;
    CHECK(s.find("GAIN_P") == 0 && s.find("LOOP_DIV") == 2 && s.find("NOPE") == -1);
    CHECK(s.set(0, 2.5f, false, why) && s.value(0) == 2.5f);
    CHECK(!s.set(0, NAN, false, why) && s.value(0) == 2.5f);
    CHECK(std::strstr(why.text, "NaN") != nullptr);
    CHECK(!s.set(0, INFINITY, false, why) && s.value(0) == 2.5f);
    CHECK(!s.set(0, 5.5f, false, why) && s.value(0) == 2.5f);
    CHECK(std::strstr(why.text, "out of range") != nullptr);
    CHECK(!s.set(2, 2.5f, false, why) && s.value(2) == 2.0f);   // not an integer
    CHECK(!s.set(1, 0.0f, false, why) && s.value(1) == 1.0f);   // in range, but +-1 only
    CHECK(s.set(1, -1.0f, false, why) && s.value(1) == -1.0f);
    // locked_when_armed: refused while armed, fine disarmed; unlocked rows always fine.
    CHECK(!s.set(2, 4.0f, true, why) && s.value(2) == 2.0f);
    CHECK(std::strstr(why.text, "armed") != nullptr);
    CHECK(s.set(0, 3.0f, true, why) && s.value(0) == 3.0f);
    CHECK(s.set(2, 4.0f, false, why) && s.value(2) == 4.0f);
    CHECK(!s.set(7, 1.0f, false, why));
}

TEST(params_generated_table_consistent) {
    // The generated table obeys the rules the generator checks, as the firmware sees them.
    ParamStore s(params::kTable, params::kCount);
    CHECK(s.ok());
    CHECK(params::kCount > 0);
    for (uint16_t i = 0; i < params::kCount; ++i) {
        const ParamDef& d = params::kTable[i];
        CHECK(std::strlen(d.name) <= 16);
        CHECK(d.min_value <= d.default_value && d.default_value <= d.max_value);
        CHECK(s.find(d.name) == i);
        ParamValue v;
        CHECK(s.get(i, v) && v.value == d.default_value);
        for (uint16_t j = 0; j < i; ++j) CHECK(params::kTable[j].stable_index != d.stable_index);
    }
}
