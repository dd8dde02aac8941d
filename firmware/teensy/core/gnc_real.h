// Precision of the GNC core, decided per quantity (firmware/teensy/README.md "GNC port"):
//
// * est_t (double): the estimator -- AHRS/MEKF quaternion and covariance, IMU pre-filter,
//   rest calibration sums, navigation position/velocity/bias, GNSS geodesy, times. The
//   heading is integrated without any correction (no magnetometer) and position is
//   double-integrated, so float32 rounding walks them away from the mirror's doubles;
//   the Cortex-M7's FPv5-D16 does double in hardware.
// * ctl_t (float): controllers, mixer and linkage -- outputs are bounded and re-derived
//   from the estimate every step, so float32 rounding stays at ~1e-7 of full scale
//   (~1e-4 us of PWM).
//
// Building with -DVTVL_GNC_FLOAT32 makes est_t float too: the replay tool's
// vtvl_replay_f32 measures what an all-float32 core would give (the cross-check reports it).
#pragma once

#include <array>
#include <cstdint>

namespace vtvl {
namespace gnc {

#if defined(VTVL_GNC_FLOAT32)
using est_t = float;
#else
using est_t = double;
#endif
using ctl_t = float;

using EVec3 = std::array<est_t, 3>;   // gnc_mirror.quat.Vec3 at estimator precision
using EQuat = std::array<est_t, 4>;   // (w, x, y, z), body -> ENU

constexpr double kPi = 3.14159265358979323846;
constexpr double kDegToRad = kPi / 180.0;   // = CPython math.radians' factor
constexpr double kRadToDeg = 180.0 / kPi;   // = CPython math.degrees' factor

// Time stamps: int64 microseconds; "never" (Python None) is kNever.
constexpr int64_t kNever = INT64_MIN;

}  // namespace gnc
}  // namespace vtvl
