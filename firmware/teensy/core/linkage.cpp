#include "linkage.h"

#include <cmath>

#include "vtvl_vehicle.h"

namespace vtvl {
namespace gnc {

namespace {

using namespace vehicle;

double wrap_rad(double a) { return std::atan2(std::sin(a), std::cos(a)); }

template <typename T>
T wrap_fast(T a) {
    const T pi = static_cast<T>(kPi);
    if (a > pi) return a - 2 * pi;
    if (a <= -pi) return a + 2 * pi;
    return a;
}

// linkage.rocker_angle_rad (absolute coordinates), for the branch choice
double rocker_angle(double crank_rad, int branch) {
    const double bx = kCrankPivotX_mm + kCrank_mm * std::cos(crank_rad) - kRockerPivotX_mm;
    const double by = kCrankPivotY_mm + kCrank_mm * std::sin(crank_rad) - kRockerPivotY_mm;
    const double d = std::hypot(bx, by);
    const double c = (kRocker_mm * kRocker_mm + d * d - kCoupler_mm * kCoupler_mm) /
                     (2.0 * kRocker_mm * d);
    if (!(-1.0 <= c && c <= 1.0)) return NAN;
    return wrap_rad(std::atan2(by, bx) + branch * std::acos(c));
}

int select_branch() {
    const double target = kRockerCenter_deg * kDegToRad;
    const double phi0 = kCrankCenter_deg * kDegToRad;
    const double stroke = kCrankStroke_deg * kDegToRad;
    int best_branch = 1;
    double best = INFINITY;
    for (int branch : {1, -1}) {
        const double t_up = rocker_angle(phi0 + stroke, branch);
        const double t_dn = rocker_angle(phi0 - stroke, branch);
        if (std::isnan(t_up) || std::isnan(t_dn)) continue;
        const double tc = std::atan2(std::sin(t_up) + std::sin(t_dn),
                                     std::cos(t_up) + std::cos(t_dn));
        const double err = std::fabs(wrap_rad(tc - target));
        if (err < best) {
            best = err;
            best_branch = branch;
        }
    }
    return best_branch;
}

}  // namespace

Linkage::Linkage() {
    branch = select_branch();
    axd_ = kCrankPivotX_mm - kRockerPivotX_mm;
    ayd_ = kCrankPivotY_mm - kRockerPivotY_mm;
    const double phi0 = kCrankCenter_deg * kDegToRad;
    const double theta_mid = theta_abs_d(phi0);
    double best = INFINITY, chosen = 1.0;
    for (double s : {1.0, -1.0}) {
        const double err = std::fabs(wrap_rad(phi_abs_d(theta_mid, s) - phi0));
        if (err < best) {
            best = err;
            chosen = s;
        }
    }
    ax_ = static_cast<ctl_t>(axd_);
    ay_ = static_cast<ctl_t>(ayd_);
    r1_ = static_cast<ctl_t>(kCrank_mm);
    l2_ = static_cast<ctl_t>(kCoupler_mm);
    l4_ = static_cast<ctl_t>(kRocker_mm);
    phi0_ = static_cast<ctl_t>(phi0);
    theta_c_ = static_cast<ctl_t>(kRockerCenter_deg * kDegToRad);
    inv_sign_ = static_cast<ctl_t>(chosen);
}

double Linkage::theta_abs_d(double phi) const {
    const double bx = axd_ + kCrank_mm * std::cos(phi);
    const double by = ayd_ + kCrank_mm * std::sin(phi);
    const double d2 = bx * bx + by * by;
    const double d = std::sqrt(d2);
    const double c = (kRocker_mm * kRocker_mm + d2 - kCoupler_mm * kCoupler_mm) /
                     (2.0 * kRocker_mm * d);
    if (!(-1.0 <= c && c <= 1.0)) return NAN;
    return std::atan2(by, bx) + branch * std::acos(c);
}

double Linkage::phi_abs_d(double theta, double inv_sign) const {
    const double cx = kRocker_mm * std::cos(theta) - axd_;
    const double cy = kRocker_mm * std::sin(theta) - ayd_;
    const double d2 = cx * cx + cy * cy;
    const double d = std::sqrt(d2);
    const double c = (kCrank_mm * kCrank_mm + d2 - kCoupler_mm * kCoupler_mm) /
                     (2.0 * kCrank_mm * d);
    if (!(-1.0 <= c && c <= 1.0)) return NAN;
    return std::atan2(cy, cx) + inv_sign * std::acos(c);
}

ctl_t Linkage::gimbal_from_servo_rad(ctl_t servo_rad) const {
    const ctl_t phi = phi0_ + servo_rad;
    const ctl_t bx = ax_ + r1_ * std::cos(phi);
    const ctl_t by = ay_ + r1_ * std::sin(phi);
    const ctl_t d2 = bx * bx + by * by;
    const ctl_t d = std::sqrt(d2);
    const ctl_t c = (l4_ * l4_ + d2 - l2_ * l2_) / (2 * l4_ * d);
    if (!(-1 <= c && c <= 1)) return NAN;
    return wrap_fast<ctl_t>(std::atan2(by, bx) + static_cast<ctl_t>(branch) * std::acos(c) -
                            theta_c_);
}

ctl_t Linkage::servo_from_gimbal_rad(ctl_t gimbal_rad) const {
    const ctl_t theta = theta_c_ + gimbal_rad;
    const ctl_t cx = l4_ * std::cos(theta) - ax_;
    const ctl_t cy = l4_ * std::sin(theta) - ay_;
    const ctl_t d2 = cx * cx + cy * cy;
    const ctl_t d = std::sqrt(d2);
    const ctl_t c = (r1_ * r1_ + d2 - l2_ * l2_) / (2 * r1_ * d);
    if (!(-1 <= c && c <= 1)) return NAN;
    return wrap_fast<ctl_t>(std::atan2(cy, cx) + inv_sign_ * std::acos(c) - phi0_);
}

}  // namespace gnc
}  // namespace vtvl
