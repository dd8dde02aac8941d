// Multiplicative EKF for attitude and gyro bias (groundstation/gnc_mirror/mekf.py):
// error state (dtheta, db), body-frame attitude error, three sequential scalar
// accelerometer updates, heading variance capped. Same interface as Madgwick.
#pragma once

#include "gnc_real.h"
#include "quat.h"

namespace vtvl {
namespace gnc {

class Mekf {
 public:
    Mekf() { reset_covariance(); }
    void init_from_accel(const EVec3& accel, est_t yaw_rad = 0);
    void reset(const EQuat& q0 = kQUp, const EVec3& bias = EVec3{});
    const EQuat& update(const EVec3& gyro, const EVec3& accel, est_t dt_s);

    // mirror defaults (Mekf.__init__)
    est_t gyro_noise_rad_s_rthz = static_cast<est_t>(2e-3);
    est_t gyro_bias_rw_rad_s2_rthz = static_cast<est_t>(1e-4);
    est_t accel_noise_m_s2 = static_cast<est_t>(0.5);
    est_t accel_dynamic_gain = static_cast<est_t>(1.0);
    est_t accel_reject_m_s2 = static_cast<est_t>(4.0);
    est_t init_attitude_sigma_rad = static_cast<est_t>(0.1);
    est_t init_bias_sigma_rad_s = static_cast<est_t>(2.0 * kDegToRad);
    est_t bias_limit_rad_s = static_cast<est_t>(10.0 * kDegToRad);
    est_t heading_sigma_max_rad = static_cast<est_t>(kPi);
    est_t gravity_m_s2 = static_cast<est_t>(9.80665);

    EQuat q = kQUp;
    EVec3 bias_rad_s{};
    est_t P[6][6];
    bool accel_used = false;
    est_t accel_error_rad = NAN;
    bool initialised = false;

 private:
    void reset_covariance();
    void propagate(const EVec3& w, est_t dt);
};

}  // namespace gnc
}  // namespace vtvl
