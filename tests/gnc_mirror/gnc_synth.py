"""Synthetic truth for the estimator tests: a known attitude history and its IMU samples.

Truth is integrated exactly (``quat.integrate`` at a constant rate per sub-step) at
``substeps`` times the sample rate; the IMU sits at the CG (no lever arm) and measures
``omega + b_g + n_g`` and ``C(q)^T (a_E + g e_up) + b_a + n_a``. Everything is seeded
(numpy ``Generator``), so failures reproduce.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from groundstation.gnc_mirror import quat

G = 9.80665


@dataclass
class ImuRun:
    dt_s: float
    q_true: list          # attitude at each sample (after the sample's interval)
    gyro: list            # measured, rad/s
    accel: list           # measured, m/s^2
    omega_true: list


def rates_wobble(t: float, amp_rad_s: float = 0.6) -> tuple[float, float, float]:
    """Smooth body rates exercising every axis (tilt axes y, z and the roll axis x)."""
    return (0.5 * amp_rad_s * math.sin(0.9 * t),
            amp_rad_s * math.sin(1.7 * t + 0.3),
            amp_rad_s * math.cos(1.3 * t))


def imu_run(rng: np.random.Generator, seconds: float, q0: quat.Quat, *,
            dt_s: float = 0.002, rates=None, gyro_sigma: float = 0.0,
            accel_sigma: float = 0.0, gyro_bias=(0.0, 0.0, 0.0),
            accel_enu=None, substeps: int = 4) -> ImuRun:
    """Sample an IMU riding a known attitude history.

    ``rates(t) -> body rate`` (default: at rest); ``accel_enu(t) -> kinematic ENU
    acceleration`` (default: zero, pure rotation about the CG).
    """
    n = int(round(seconds / dt_s))
    q = q0
    h = dt_s / substeps
    qs, gs, acs, ws = [], [], [], []
    gn = rng.normal(0.0, gyro_sigma, size=(n, 3)) if gyro_sigma > 0 else np.zeros((n, 3))
    an = rng.normal(0.0, accel_sigma, size=(n, 3)) if accel_sigma > 0 else np.zeros((n, 3))
    for k in range(n):
        t0 = k * dt_s
        w_mean = np.zeros(3)
        for j in range(substeps):
            w = rates(t0 + (j + 0.5) * h) if rates is not None else (0.0, 0.0, 0.0)
            q = quat.integrate(q, w, h)
            w_mean += w
        w_mean /= substeps
        t1 = t0 + dt_s
        a_e = accel_enu(t1) if accel_enu is not None else (0.0, 0.0, 0.0)
        f_body = quat.rotate_inv(q, (a_e[0], a_e[1], a_e[2] + G))
        qs.append(q)
        ws.append(tuple(w_mean))
        gs.append(tuple(float(w_mean[i] + gyro_bias[i] + gn[k, i]) for i in range(3)))
        acs.append(tuple(float(f_body[i] + an[k, i]) for i in range(3)))
    return ImuRun(dt_s, qs, gs, acs, ws)


def tilt_error_rad(q_est: quat.Quat, q_true: quat.Quat) -> float:
    """Angle between the estimated and true body-up directions (heading ignored)."""
    u_e = quat.rotate_inv(q_est, (0.0, 0.0, 1.0))
    u_t = quat.rotate_inv(q_true, (0.0, 0.0, 1.0))
    c = sum(a * b for a, b in zip(u_e, u_t, strict=True))
    return math.acos(max(-1.0, min(1.0, c)))


def run_filter(f, run: ImuRun) -> np.ndarray:
    """Feed a run through an estimator; tilt error (rad) after each sample."""
    err = np.empty(len(run.gyro))
    for k, (g, a) in enumerate(zip(run.gyro, run.accel, strict=True)):
        f.update(g, a, run.dt_s)
        err[k] = tilt_error_rad(f.q, run.q_true[k])
    return err
