// TVC crank-rocker four-bar (groundstation/gnc_mirror/linkage.py, class Linkage): the
// gimbal angle of a servo angle and its exact inverse, with the assembly branch chosen as
// the mirror does (the one whose extremes' centre is nearest the target centre).
// Geometry from the vehicle description (generated vtvl_vehicle.h).
#pragma once

#include "gnc_real.h"

namespace vtvl {
namespace gnc {

class Linkage {
 public:
    Linkage();  // the vehicle's linkage
    ctl_t gimbal_from_servo_rad(ctl_t servo_rad) const;
    ctl_t servo_from_gimbal_rad(ctl_t gimbal_rad) const;
    int branch = 1;

 private:
    // set-up in double (once); the per-call math in ctl_t
    double theta_abs_d(double phi) const;
    double phi_abs_d(double theta, double inv_sign) const;
    ctl_t ax_, ay_, r1_, l2_, l4_, phi0_, theta_c_, inv_sign_;
    double axd_, ayd_;
};

}  // namespace gnc
}  // namespace vtvl
