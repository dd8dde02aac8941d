"""Ground contact: rests on the legs without sinking, friction, tip-over detection."""

from __future__ import annotations

import math

import pytest

from groundstation.gnc_mirror.quat import tilt_rad
from groundstation.sim.ground import GroundConfig
from groundstation.sim.simulator import Effects, InitialState, SimConfig, Simulator
from groundstation.vehicle import G_M_S2
from tests.sim.simkit import V, pwm, tilted_on_pad

QUIET = Effects().without("sensor_noise", "wind")


def test_rests_on_its_legs_without_sinking():
    sim = Simulator(SimConfig(effects=QUIET))
    pen = []
    for _ in range(3):
        sim.run_for(1.0)
        pen.append(sim.ground.penetration_m)
    tr = sim.truth
    assert tr.on_ground and not tr.tipped_over and sim.ground.in_contact == 4
    assert max(pen) < 1e-3 and max(pen) - min(pen) < 1e-9         # stiff and not creeping
    assert abs(tr.alt_m) < 1e-3
    assert math.hypot(*tr.vel_enu_m_s) < 1e-6


def test_dropped_from_20_cm_lands_and_settles_on_the_legs():
    ini = InitialState(pos_enu_m=(0.0, 0.0, V.standing_cg_height_m + 0.2))
    sim = Simulator(SimConfig(effects=QUIET, initial=ini))
    lowest = 1.0
    for _ in range(1500):
        sim.step(1)
        lowest = min(lowest, sim.truth.alt_m)
    tr = sim.truth
    assert tr.on_ground and not tr.tipped_over
    assert lowest > -0.01                              # a 2 m/s touchdown: < 1 cm of sink
    assert abs(tr.alt_m) < 1e-3 and abs(tr.vel_enu_m_s[2]) < 1e-3


def test_friction_stops_a_slide_and_trips_a_tall_vehicle():
    pad = InitialState.on_pad()
    ini = InitialState(pos_enu_m=pad.pos_enu_m, vel_enu_m_s=(1.0, 0.0, 0.0))
    # low friction (mu < r_edge / h = 0.26): it slides upright and Coulomb friction stops it
    mu = 0.15
    sim = Simulator(SimConfig(effects=QUIET, initial=ini, ground=GroundConfig(friction_mu=mu)))
    sim.run_for(0.1)
    decel = (1.0 - sim.truth.vel_enu_m_s[0]) / 0.1
    assert decel == pytest.approx(mu * G_M_S2, rel=0.1)
    sim.run_for(1.0)
    tr = sim.truth
    assert abs(tr.vel_enu_m_s[0]) < 0.01 and not tr.tipped_over
    assert tr.pos_enu_m[0] == pytest.approx(1.0 / (2.0 * mu * G_M_S2), rel=0.1)
    # default mu = 0.6: the feet catch and the 1.2 m tall body trips over them
    sim = Simulator(SimConfig(effects=QUIET, initial=ini))
    sim.run_for(1.5)
    assert sim.truth.tipped_over


def test_tipped_over_when_pushed_past_the_legs():
    # the CG is over the leg footprint up to atan(0.2 cos45 / 0.55) = 14.4 deg of tilt
    crit = math.degrees(math.atan(V.leg_radius_m * math.cos(math.radians(45.0))
                                  / V.standing_cg_height_m))
    assert crit == pytest.approx(14.4, abs=0.1)
    for tilt, falls in ((crit - 4.0, False), (crit + 4.0, True)):
        sim = Simulator(SimConfig(effects=QUIET, initial=tilted_on_pad(tilt)))
        late = []
        for _ in range(250):
            sim.run_for(0.01)
            late.append(math.degrees(tilt_rad(sim.truth.q)))
        tr = sim.truth
        assert tr.tipped_over == falls, tilt
        final_tilt = math.degrees(tilt_rad(tr.q))
        if falls:
            assert final_tilt > 60.0                    # lying on the pad, on legs and nose
            assert tr.pos_enu_m[2] > 0.05               # not sunk through it
        else:
            assert max(late[-50:]) < 0.6 * tilt         # rocking back onto its legs, decaying


def test_thrust_lifts_it_off_the_pad():
    sim = Simulator(SimConfig(effects=QUIET))
    sim.set_actuators(pwm(0.9))
    sim.run_for(1.0)
    tr = sim.truth
    assert not tr.on_ground and tr.alt_m > 0.1 and not tr.tipped_over
