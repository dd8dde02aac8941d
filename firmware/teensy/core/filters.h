// First-order low-pass filters (groundstation/gnc_mirror/filters.py): y += alpha (x - y),
// alpha = 1 - exp(-2 pi f_c dt). The first sample initialises the output; non-finite
// inputs are ignored (the output holds); cutoff <= 0 passes through.
#pragma once

#include <cmath>

#include "gnc_real.h"

namespace vtvl {
namespace gnc {

inline est_t first_order_alpha(est_t cutoff_hz, est_t dt_s) {
    if (!(cutoff_hz > 0) || dt_s <= 0) return 1;
    return 1 - std::exp(-2 * static_cast<est_t>(kPi) * cutoff_hz * dt_s);
}

struct LowPass3 {
    est_t alpha = 1;
    EVec3 value{};
    bool init = false;

    void configure(est_t cutoff_hz, est_t dt_s) { alpha = first_order_alpha(cutoff_hz, dt_s); }
    void reset() {
        init = false;
        value = {};
    }
    const EVec3& update(const EVec3& x) {
        if (!(std::isfinite(x[0]) && std::isfinite(x[1]) && std::isfinite(x[2]))) return value;
        if (!init) {
            init = true;
            value = x;
        } else {
            for (int i = 0; i < 3; ++i) value[i] = value[i] + alpha * (x[i] - value[i]);
        }
        return value;
    }
};

}  // namespace gnc
}  // namespace vtvl
