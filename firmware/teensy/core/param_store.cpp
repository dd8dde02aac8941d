#include "param_store.h"

#include <cmath>
#include <cstring>

#include "fmt.h"

namespace vtvl {

namespace {

bool is_integer_type(ParamType t) { return t != ParamType::real32; }

// The representable range of each MAV_PARAM_TYPE integer, as floats.
void integer_limits(ParamType t, float& lo, float& hi) {
    switch (t) {
        case ParamType::uint8: lo = 0.0f; hi = 255.0f; break;
        case ParamType::int8: lo = -128.0f; hi = 127.0f; break;
        case ParamType::uint16: lo = 0.0f; hi = 65535.0f; break;
        case ParamType::int16: lo = -32768.0f; hi = 32767.0f; break;
        // 32-bit integers are C-cast into the float field: only +-2^24 are exact.
        case ParamType::uint32: lo = 0.0f; hi = 16777216.0f; break;
        case ParamType::int32: lo = -16777216.0f; hi = 16777216.0f; break;
        default: lo = -INFINITY; hi = INFINITY; break;
    }
}

}  // namespace

ParamStore::ParamStore(const ParamDef* table, uint16_t count)
    : table_(table), count_(count > kMaxParams ? kMaxParams : count), ok_(count <= kMaxParams) {
    reset_to_defaults();
}

void ParamStore::reset_to_defaults() {
    for (uint16_t i = 0; i < count_; ++i) values_[i] = table_[i].default_value;
}

int ParamStore::find(const char* name) const {
    for (uint16_t i = 0; i < count_; ++i) {
        if (std::strncmp(table_[i].name, name, kParamNameLen) == 0) return i;
    }
    return -1;
}

bool ParamStore::get(uint16_t index, ParamValue& out) const {
    if (index >= count_) return false;
    std::memset(out.name, 0, sizeof(out.name));
    std::strncpy(out.name, table_[index].name, kParamNameLen);
    out.value = values_[index];
    out.type = table_[index].type;
    return true;
}

bool ParamStore::set(uint16_t index, float value, bool armed, Reason& why) {
    char msg[96];  // roomy: Reason::set trims to the 50 chars STATUSTEXT carries
    if (index >= count_) {
        why.set("param: no such index");
        return false;
    }
    const ParamDef& d = table_[index];
    if (!std::isfinite(value)) {
        TextBuilder(msg, sizeof(msg)).str(d.name, 16).str(": NaN/inf refused");
        why.set(msg);
        return false;
    }
    if (is_integer_type(d.type)) {
        float lo, hi;
        integer_limits(d.type, lo, hi);
        if (value != std::floor(value) || value < lo || value > hi) {
            TextBuilder(msg, sizeof(msg)).str(d.name, 16).str(": not a valid integer");
            why.set(msg);
            return false;
        }
    }
    if (value < d.min_value || value > d.max_value) {
        TextBuilder(msg, sizeof(msg)).str(d.name, 16).str(": out of range ")
            .general(static_cast<double>(d.min_value)).str("..")
            .general(static_cast<double>(d.max_value));
        why.set(msg);
        return false;
    }
    if (d.forbid_zero && value == 0.0f) {
        TextBuilder(msg, sizeof(msg)).str(d.name, 16).str(": 0 is not allowed");
        why.set(msg);
        return false;
    }
    if (armed && d.locked_when_armed && value != values_[index]) {
        TextBuilder(msg, sizeof(msg)).str(d.name, 16).str(": locked while armed");
        why.set(msg);
        return false;
    }
    values_[index] = value;
    return true;
}

}  // namespace vtvl
