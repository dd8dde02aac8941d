// Parameter values over a generated ParamDef table, with the refusal rules in one place:
// unknown names, NaN/inf, out-of-range or non-integral values for integer types, and
// changes to locked_when_armed rows while armed all keep the old value.
#pragma once

#include <cstddef>
#include <cstdint>

#include "flight_software_api.h"
#include "param_def.h"

namespace vtvl {

class ParamStore {
 public:
    static constexpr uint16_t kMaxParams = 256;  // fixed storage; the table must fit

    // A table larger than kMaxParams is truncated and ok() turns false.
    ParamStore(const ParamDef* table, uint16_t count);

    bool ok() const { return ok_; }
    uint16_t count() const { return count_; }
    const ParamDef& def(uint16_t index) const { return table_[index]; }
    float value(uint16_t index) const { return values_[index]; }
    int find(const char* name) const;            // name up to 16 chars, -1 when unknown
    bool get(uint16_t index, ParamValue& out) const;
    bool set(uint16_t index, float value, bool armed, Reason& why);
    void reset_to_defaults();

 private:
    const ParamDef* table_;
    uint16_t count_;
    bool ok_;
    float values_[kMaxParams];
};

}  // namespace vtvl
