"""Helpers shared by the simulator tests."""

from __future__ import annotations

import math

from groundstation.gnc_mirror.quat import from_display_angles
from groundstation.gnc_mirror.types import ActuatorPwm
from groundstation.sim.simulator import Effects, InitialState, SimConfig, Simulator
from groundstation.vehicle import DEFAULT_VEHICLE

V = DEFAULT_VEHICLE
QUIET = Effects().without("sensor_noise", "wind", "battery_sag")


def sim_with(effects: Effects = QUIET, initial: InitialState | None = None, **kw) -> Simulator:
    """A simulator with the given effects; default: airborne at 1 m, trimmed, no noise."""
    return Simulator(SimConfig(effects=effects,
                               initial=initial or InitialState.hover_at(1.0), **kw))


def high_up(**kw) -> InitialState:
    """Far from the ground, at rest, upright (no contact possible)."""
    return InitialState(pos_enu_m=(0.0, 0.0, 100.0), **kw)


def servo_us_for_gimbal_deg(sim: Simulator, gimbal_deg: float) -> float:
    """Pulse that puts the gimbal at ``gimbal_deg`` through the sim's own linkage."""
    if sim.effects.linkage:
        servo = sim.linkage.servo_for_gimbal_rad(math.radians(gimbal_deg))
    else:
        servo = math.radians(gimbal_deg) / sim.linkage.linear_gain
    return V.servo_center_us + servo * sim.servo_pitch.us_per_rad


def pwm(main: float = 0.0, pitch_us: float = 1500.0, yaw_us: float = 1500.0,
        left: float = 0.0, right: float = 0.0) -> ActuatorPwm:
    """Throttles 0..1 -> pulses."""
    return ActuatorPwm(1000.0 + 1000.0 * main, pitch_us, yaw_us, 1000.0 + 1000.0 * left,
                       1000.0 + 1000.0 * right)


def tilted_on_pad(tilt_deg: float) -> InitialState:
    """Tilted about y_B (display pitch) with the lowest leg tip just touching the pad."""
    q = from_display_angles(0.0, math.radians(tilt_deg), 0.0)
    sim = Simulator(SimConfig(initial=InitialState(pos_enu_m=(0.0, 0.0, 0.0), q=q)))
    from groundstation.gnc_mirror.quat import rotate
    lowest = min(rotate(q, p)[2] for p in sim.ground.points)
    return InitialState(pos_enu_m=(0.0, 0.0, -lowest), q=q)
