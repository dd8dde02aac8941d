"""The thrust-loss failsafe: "thrust saturated while sinking" (issue 8 row 19).

Two levels: the pure :class:`ThrustLossDetector` on hand-made inputs, and the whole
:class:`FlightSoftware` flying a vertical plant written here (independent of the
simulator): main PWM -> throttle -> thrust curve -> first-order spool (VEHICLE.md "EDF
spool", 0.15 s) x a thrust-loss factor -> ``m z'' = T - m g`` on a rigid pad, read back as
the accelerometer's specific force along x_B and the ToF's range (VEHICLE.md "Defaults":
0.10 m on the pad). The vehicle stays upright (this plant has no attitude), so only the
altitude loop, LAND and the detector are exercised.
"""

from __future__ import annotations

import math

import pytest

from groundstation.gnc_mirror.enums import FlightMode
from groundstation.gnc_mirror.flight_software import FlightSoftware, Setpoint
from groundstation.gnc_mirror.modes import ThrustLossDetector
from groundstation.gnc_mirror.params import ParamTable
from groundstation.gnc_mirror.types import ImuSample, PowerSample, TofSample
from groundstation.vehicle import DEFAULT_VEHICLE as V
from groundstation.vehicle import thrust_fraction

P = ParamTable()
MS = 1000
ALT, POS, LAND, ATT = FlightMode.ALT_HOLD, FlightMode.POS_HOLD, FlightMode.LAND, \
    FlightMode.ATTITUDE
LIM = P["THR_MAX"]
# saturated, sinking 0.8 m/s, 0.3 m below the setpoint, upright
SINKING = dict(thrust_sp=LIM, thrust_max=LIM, alt_m=0.5, alt_sp_m=0.8, climb_m_s=-0.8,
               tilt_rad=0.02)


def _run(det: ThrustLossDetector, mode, seconds: float, dt_ms: int = 20, t0_ms: int = 0,
         **inputs) -> tuple[list[int], int]:
    """Feed the detector slow-loop steps; (times in ms it returned True, last time)."""
    fired, t = [], t0_ms
    for _ in range(int(round(seconds * 1000 / dt_ms))):
        t += dt_ms
        if det.update(t * MS, mode, **{**SINKING, **inputs}):
            fired.append(t)
    return fired, t


@pytest.mark.parametrize("mode", [ALT, POS, LAND])
def test_fires_once_after_its_time_when_saturated_and_sinking(mode):
    det = ThrustLossDetector(P)
    fired, _ = _run(det, mode, 1.0)
    # the condition starts at the first step (20 ms); FS_THR_TIME (0.2 s) later it trips
    assert fired == [20 + round(P["FS_THR_TIME"] * 1000)]
    assert det.tripped
    det.reset()
    assert not det.tripped and det.since_us is None
    assert _run(det, mode, 1.0)[0]


@pytest.mark.parametrize("change", [
    {"thrust_sp": LIM - 0.05},             # not at the limit: a normal descent
    {"climb_m_s": 0.8},                    # saturated while climbing: a takeoff
    {"climb_m_s": -0.2},                   # sinking slower than FS_THR_SINK
    {"alt_m": 0.9},                        # above the setpoint: a step down
    {"tilt_rad": math.radians(40.0)},      # tilted: the tilt failsafe's case
    {"tilt_rad": math.nan},
])
def test_each_part_of_the_condition_is_needed(change):
    det = ThrustLossDetector(P)
    assert _run(det, ALT, 2.0, **change)[0] == []
    assert det.since_us is None


def test_near_the_limit_counts_as_saturated():
    det = ThrustLossDetector(P)
    assert _run(det, POS, 1.0, thrust_sp=LIM - 0.5 * P["FS_THR_SAT"])[0]


def test_only_in_the_modes_the_altitude_loop_runs():
    for mode in (ATT, FlightMode.ARMED_IDLE, FlightMode.DISARMED, FlightMode.KILL):
        assert _run(ThrustLossDetector(P), mode, 2.0)[0] == []


def test_an_interruption_restarts_the_timer():
    det = ThrustLossDetector(P)
    _, t = _run(det, ALT, 0.15)
    _, t = _run(det, ALT, 0.02, t0_ms=t, climb_m_s=0.0)      # one step not sinking
    fired, _ = _run(det, ALT, 0.3, t0_ms=t)
    assert fired == [t + 20 + round(P["FS_THR_TIME"] * 1000)]


def test_enable_parameter_turns_it_off():
    det = ThrustLossDetector(ParamTable({"FS_THR_ENABLE": 0}))
    assert _run(det, ALT, 3.0)[0] == []
    det.configure(P)
    assert _run(det, ALT, 1.0)[0]


def test_time_parameter():
    det = ThrustLossDetector(ParamTable({"FS_THR_TIME": 1.0}))
    assert _run(det, ALT, 3.0)[0] == [1020]


# ----------------------------------------------------------------------------- closed loop
DT_US = 2000
TOF_EVERY = 16                 # ~30 Hz
STAND_RANGE_M = 0.10           # ToF range on the pad (VEHICLE.md "Defaults")


class VerticalFlight:
    """FlightSoftware flying the vertical plant of the module docstring."""

    def __init__(self, params: dict | None = None) -> None:
        self.fs = FlightSoftware(ParamTable(params or {}))
        self.t = 0
        self.z = self.vz = 0.0
        self.thrust_n = 0.0
        self.factor = 1.0          # thrust-loss factor of the main EDF
        self.texts: list[str] = []
        self.tripped_at_s: float | None = None
        self.max_sink_m_s = 0.0
        self.saturated_steps = 0   # thrust command within FS_THR_SAT of THR_MAX

    def step(self, n: int = 1) -> None:
        fs, k = self.fs, self.fs.params["THR_CURVE_K"]
        for _ in range(n):
            self.t += DT_US
            on_pad = self.z <= 0.0
            f = V.weight_n / V.mass_kg if on_pad and self.thrust_n < V.weight_n else \
                self.thrust_n / V.mass_kg
            tof = TofSample(self.t, self.z + STAND_RANGE_M, True) \
                if (self.t // DT_US) % TOF_EVERY == 0 else None
            fs.on_gcs_heartbeat(self.t)
            pwm = fs.step(self.t, ImuSample(self.t, (0.0, 0.0, 0.0), (f, 0.0, 0.0)), tof,
                          power=PowerSample(self.t, V.battery_nominal_v, 10.0))
            thr = (pwm.main_us - 1000.0) / 1000.0
            target = self.factor * thrust_fraction(thr, k) * V.main_thrust_max_n
            dt = DT_US * 1e-6
            self.thrust_n += (target - self.thrust_n) * dt / V.main_spool_tau_s
            a = self.thrust_n / V.mass_kg - V.weight_n / V.mass_kg
            self.vz += a * dt
            self.z += self.vz * dt
            if self.z <= 0.0:
                self.z, self.vz = 0.0, max(0.0, self.vz)
            for e in fs.pop_events():
                self.texts.append(e.text)
            if fs.state.thrust_lost and self.tripped_at_s is None:
                self.tripped_at_s = self.t * 1e-6
            if fs.state.mode in (ALT, POS, LAND):
                self.max_sink_m_s = max(self.max_sink_m_s, -self.vz)
                p = fs.params
                if fs.state.thrust_sp >= p["THR_MAX"] - p["FS_THR_SAT"]:
                    self.saturated_steps += 1

    def seconds(self, s: float) -> None:
        self.step(int(round(s * 1e6 / DT_US)))

    def take_off(self, alt_m: float = 1.0) -> None:
        fs = self.fs
        self.seconds(1.5)                              # rest: AHRS converges, ToF valid
        assert fs.arm() == (True, "armed"), fs.prearm_failures()
        assert fs.set_mode(ALT)[0]
        fs.set_setpoint(Setpoint(alt_m=alt_m, mask=4))
        self.seconds(6.0)
        assert abs(self.z - alt_m) < 0.05 and abs(self.vz) < 0.05

    def thrust_lost_texts(self) -> list[str]:
        return [t for t in self.texts if "thrust lost" in t]


def test_takeoff_climb_hover_altitude_steps_and_landing_never_trip_it():
    v = VerticalFlight()
    v.take_off(1.0)
    fs = v.fs
    assert fs.thrust_loss.since_us is None
    v.saturated_steps = 0
    fs.set_setpoint(Setpoint(alt_m=1.8, mask=4))       # a big climb: saturates rising
    v.seconds(4.0)
    assert v.saturated_steps > 50, "the climb must saturate the altitude loop"
    fs.set_setpoint(Setpoint(alt_m=0.4, mask=4))       # a big step down: sinks, low thrust
    v.seconds(4.0)
    fs.set_setpoint(Setpoint(alt_m=1.0, mask=4))
    v.seconds(4.0)
    assert v.max_sink_m_s > FS_SINK, "the steps must sink faster than FS_THR_SINK"
    assert fs.set_mode(LAND)[0]
    v.seconds(15.0)
    assert fs.state.mode == FlightMode.DISARMED and "landed: disarmed" in v.texts
    assert v.thrust_lost_texts() == [] and v.tripped_at_s is None


FS_SINK = P["FS_THR_SINK"]


def test_thrust_loss_in_hover_trips_reports_lands_at_full_thrust_and_disarms():
    v = VerticalFlight()
    v.take_off(1.0)
    fs = v.fs
    loss_s = v.t * 1e-6
    v.factor = 0.6                                    # 60 % of the thrust: below the weight
    v.seconds(0.6)
    assert v.thrust_lost_texts() == ["failsafe: thrust lost (saturated while sinking), "
                                     "landing"]
    assert fs.state.mode == LAND and fs.state.thrust_lost
    # trips FS_THR_TIME after the loop reached its limit, well before the pad
    assert loss_s + P["FS_THR_TIME"] < v.tripped_at_s < loss_s + 0.6
    assert v.z > 0.3
    v.seconds(0.1)
    assert fs.state.thrust_sp == pytest.approx(P["FS_THR_MAX"])   # above THR_MAX now
    assert fs.state.thrust_sp > P["THR_MAX"]
    v.seconds(6.0)
    assert fs.state.mode == FlightMode.DISARMED
    assert len(v.thrust_lost_texts()) == 1            # reported once
    assert not fs.state.thrust_lost                   # cleared by the disarm
    assert fs.altitude.thr_max == P["THR_MAX"] and fs.mixer.thr_max == P["THR_MAX"]


def test_thrust_loss_with_the_failsafe_off_stays_unreported():
    v = VerticalFlight({"FS_THR_ENABLE": 0})
    v.take_off(1.0)
    v.factor = 0.6
    v.seconds(4.0)
    assert v.z == 0.0                                 # sank to the pad
    assert v.thrust_lost_texts() == [] and v.fs.state.mode == ALT
    assert v.fs.state.thrust_sp == pytest.approx(P["THR_MAX"])


def test_failsafe_in_land_reports_without_a_mode_change():
    v = VerticalFlight()
    v.take_off(1.0)
    assert v.fs.set_mode(LAND)[0]
    v.seconds(0.5)
    v.factor = 0.6
    v.seconds(0.8)
    assert v.thrust_lost_texts() and v.fs.state.thrust_lost
    assert v.fs.state.mode == LAND
