"""Rigid body and integrator: exact free fall, torque-free rotation, the integrator choice."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from groundstation.gnc_mirror.quat import from_axis_angle, rotate
from groundstation.sim.rigid_body import (
    RigidBodyState,
    angular_momentum_enu,
    kinetic_energy_rot_j,
    rk4_step,
    step,
    step_euler,
)
from groundstation.sim.simulator import Effects
from groundstation.vehicle import G_M_S2
from tests.sim.simkit import high_up, sim_with

ZERO = (0.0, 0.0, 0.0)


def test_free_fall_is_exact_in_the_simulator():
    sim = sim_with(replace(Effects.none(), gravity=True),
                   initial=high_up(vel_enu_m_s=(1.0, -2.0, 3.0)))
    sim.step(2000)
    t = sim.t_s
    p = sim.truth.pos_enu_m
    assert p[0] == pytest.approx(1.0 * t, abs=1e-12)
    assert p[1] == pytest.approx(-2.0 * t, abs=1e-12)
    assert p[2] == pytest.approx(100.0 + 3.0 * t - 0.5 * G_M_S2 * t * t, abs=1e-10)
    assert sim.truth.vel_enu_m_s[2] == pytest.approx(3.0 - G_M_S2 * t, abs=1e-10)


def _tumble(fn, inertia, w0, seconds=5.0, dt=0.001):
    s = RigidBodyState(q=from_axis_angle((1.0, 2.0, 3.0), 0.7), omega_body_rad_s=w0)
    e0 = kinetic_energy_rot_j(w0, inertia)
    l0 = angular_momentum_enu(s.q, w0, inertia)
    for _ in range(int(round(seconds / dt))):
        fn(s, ZERO, ZERO, 2.9, inertia, dt)
    e1 = kinetic_energy_rot_j(s.omega_body_rad_s, inertia)
    l1 = angular_momentum_enu(s.q, s.omega_body_rad_s, inertia)
    return abs(e1 - e0) / e0, math.dist(l0, l1) / math.hypot(*l0)


@pytest.mark.parametrize("inertia,w0", [
    ((0.012, 0.35, 0.35), (3.0, 2.0, 1.0)),     # the vehicle, axisymmetric
    ((0.1, 0.2, 0.3), (0.1, 4.0, 0.1)),         # near the unstable intermediate axis
])
def test_torque_free_rotation_conserves_energy_and_momentum(inertia, w0):
    de, dl = _tumble(step, inertia, w0)
    assert de < 1e-10
    assert dl < 1e-6


def test_integrator_choice_semi_implicit_euler_drifts_where_ours_does_not():
    inertia, w0 = (0.012, 0.35, 0.35), (3.0, 2.0, 1.0)
    de_e, dl_e = _tumble(step_euler, inertia, w0)
    de_s, dl_s = _tumble(step, inertia, w0)
    de_r, dl_r = _tumble(rk4_step, inertia, w0)
    assert de_e > 1e-3 and dl_e > 1e-3          # what we did not pick
    assert de_s < 1e-3 * de_e and dl_s < 1e-3 * dl_e
    assert de_r < 1e-10 and dl_r < 1e-10        # the full-RK4 reference


def test_step_matches_full_rk4_with_force_and_torque():
    a = RigidBodyState(q=from_axis_angle((0.0, 1.0, 0.0), -1.2), omega_body_rad_s=(0.5, 0.2, 0.1))
    b = RigidBodyState(q=a.q, omega_body_rad_s=a.omega_body_rad_s)
    f, tq, inertia = (1.0, -2.0, -20.0), (0.01, -0.3, 0.2), (0.012, 0.35, 0.35)
    for _ in range(1000):
        step(a, f, tq, 2.9, inertia, 0.001)
        rk4_step(b, f, tq, 2.9, inertia, 0.001)
    assert math.dist(a.pos_enu_m, b.pos_enu_m) < 1e-9
    assert math.dist(a.omega_body_rad_s, b.omega_body_rad_s) < 1e-8
    x_a, x_b = rotate(a.q, (1.0, 0.0, 0.0)), rotate(b.q, (1.0, 0.0, 0.0))
    assert math.dist(x_a, x_b) < 1e-6


def test_simulator_torque_free_rotation():
    sim = sim_with(Effects.none(), initial=high_up(omega_body_rad_s=(2.0, 1.0, -0.5)))
    inertia = sim.inertia
    e0 = kinetic_energy_rot_j(sim.truth.omega_body_rad_s, inertia)
    l0 = angular_momentum_enu(sim.truth.q, sim.truth.omega_body_rad_s, inertia)
    sim.step(3000)
    tr = sim.truth
    assert kinetic_energy_rot_j(tr.omega_body_rad_s, inertia) == pytest.approx(e0, rel=1e-10)
    assert math.dist(angular_momentum_enu(tr.q, tr.omega_body_rad_s, inertia), l0) < 1e-6
