"""Pre-arm checks, mode transitions and every failsafe of the monitor."""

from __future__ import annotations

import math

import pytest

from groundstation.gnc_mirror.enums import Failsafe, FlightMode
from groundstation.gnc_mirror.modes import (
    ARMED_MODES,
    FLYING_MODES,
    ArmCheck,
    FailsafeMonitor,
    PrearmInputs,
    check_mode_change,
    prearm_failures,
)
from groundstation.gnc_mirror.params import ParamTable

P = ParamTable()
GOOD = dict(imu_healthy=True, ahrs_converged=True, tilt_rad=0.02, throttle_sp=0.0,
            battery_v=32.0, link_ok=True)


def test_all_good_arms():
    assert prearm_failures(PrearmInputs(**GOOD), P) == []


@pytest.mark.parametrize("change, text", [
    ({"imu_healthy": False}, "IMU"),
    ({"ahrs_converged": False}, "AHRS"),
    ({"tilt_rad": math.radians(15)}, "tilt 15.0 deg"),
    ({"tilt_rad": math.nan}, "tilt"),
    ({"throttle_sp": 0.3}, "throttle"),
    ({"battery_v": 25.0}, "battery 25.00 V below"),
    ({"battery_v": None}, "no battery measurement"),
    ({"link_ok": False}, "link"),
    ({"calibrating": True}, "calibration"),
])
def test_each_refusal_has_a_reason(change, text):
    failures = prearm_failures(PrearmInputs(**{**GOOD, **change}), P)
    assert len(failures) == 1 and text in failures[0]


def test_arm_checks_bitmask_disables_checks():
    bad = PrearmInputs(**{**GOOD, "link_ok": False, "battery_v": None})
    p = ParamTable({"ARM_CHECKS": int(ArmCheck.IMU | ArmCheck.AHRS | ArmCheck.TILT
                                      | ArmCheck.THROTTLE)})
    assert prearm_failures(bad, p) == []
    assert len(prearm_failures(bad, P)) == 2


def test_mode_sets_match_dialect_numbering():
    assert {int(m) for m in FLYING_MODES} == {2, 3, 4, 5}
    assert {int(m) for m in ARMED_MODES} == {1, 2, 3, 4, 5}


@pytest.mark.parametrize("cur, req, ok, text", [
    (FlightMode.DISARMED, FlightMode.ATTITUDE, False, "not armed"),
    (FlightMode.ARMED_IDLE, FlightMode.ATTITUDE, True, ""),
    (FlightMode.ATTITUDE, FlightMode.ARMED_IDLE, False, "land"),
    (FlightMode.KILL, FlightMode.ATTITUDE, False, "disarm first"),
    (FlightMode.ATTITUDE, FlightMode.KILL, True, ""),
    (FlightMode.DISARMED, FlightMode.KILL, True, ""),
    (FlightMode.ATTITUDE, FlightMode.DISARMED, False, "disarm"),
    (FlightMode.ALT_HOLD, FlightMode.LAND, True, ""),
])
def test_mode_changes(cur, req, ok, text):
    got, reason = check_mode_change(cur, req)
    assert got == ok and text in reason


def test_hold_modes_need_their_sensors():
    assert check_mode_change(FlightMode.ATTITUDE, FlightMode.POS_HOLD, pos_ok=False)[0] is False
    assert check_mode_change(FlightMode.ATTITUDE, FlightMode.ALT_HOLD, alt_ok=False)[0] is False
    assert check_mode_change(FlightMode.ATTITUDE, FlightMode.ALT_HOLD, pos_ok=False)[0] is True


MS = 1000


def run(mon, mode, t_us, **kw):
    args = dict(last_imu_us=t_us, last_link_us=t_us, tilt_rad=0.0, battery_v=32.0,
                last_gnss_us=t_us, last_tof_us=t_us)
    args.update(kw)
    return mon.update(t_us, mode, **args)


def test_quiet_when_all_fresh():
    mon = FailsafeMonitor(P)
    assert run(mon, FlightMode.POS_HOLD, 0) == (0, None, "")


def test_imu_stale_kills_without_any_sample():
    mon = FailsafeMonitor(P)
    run(mon, FlightMode.ATTITUDE, 0)
    flags, action, _ = run(mon, FlightMode.ATTITUDE, 199 * MS, last_imu_us=0)
    assert action is None and not flags & Failsafe.IMU_STALE
    flags, action, reason = run(mon, FlightMode.ATTITUDE, 201 * MS, last_imu_us=0)
    assert flags & Failsafe.IMU_STALE and action == FlightMode.KILL and "IMU stale" in reason
    # never a sample: measured from the first call
    mon = FailsafeMonitor(P)
    run(mon, FlightMode.DISARMED, 0, last_imu_us=None)
    flags, action, _ = run(mon, FlightMode.DISARMED, 300 * MS, last_imu_us=None)
    assert flags & Failsafe.IMU_STALE and action is None        # disarmed: flag only


@pytest.mark.parametrize("act, expect", [(0, FlightMode.LAND), (1, FlightMode.KILL)])
def test_link_loss_action_parameter(act, expect):
    mon = FailsafeMonitor(ParamTable({"FS_LINK_ACT": act}))
    t = int(P["FS_LINK_TIMEOUT"] * 1e6) + 1
    flags, action, reason = run(mon, FlightMode.ALT_HOLD, t, last_link_us=0)
    assert flags & Failsafe.LINK_LOST and action == expect and "link" in reason
    # already landing: keep landing
    assert run(mon, FlightMode.LAND, t, last_link_us=0)[1] is None
    # on the pad: disarm
    assert run(mon, FlightMode.ARMED_IDLE, t, last_link_us=0)[1] == FlightMode.DISARMED


def test_tilt_needs_its_time():
    mon = FailsafeMonitor(P)
    big = P["FS_TILT_MAX"] + 0.1
    assert run(mon, FlightMode.ATTITUDE, 0, tilt_rad=big)[1] is None
    assert run(mon, FlightMode.ATTITUDE, 400 * MS, tilt_rad=big)[1] is None
    flags, action, _ = run(mon, FlightMode.ATTITUDE, 500 * MS, tilt_rad=big)
    assert action == FlightMode.KILL and flags & Failsafe.TILT
    # recovering resets the timer
    mon = FailsafeMonitor(P)
    run(mon, FlightMode.ATTITUDE, 0, tilt_rad=big)
    run(mon, FlightMode.ATTITUDE, 300 * MS, tilt_rad=0.1)
    assert run(mon, FlightMode.ATTITUDE, 600 * MS, tilt_rad=big)[1] is None
    # disarmed on its side: no failsafe
    mon = FailsafeMonitor(P)
    run(mon, FlightMode.DISARMED, 0, tilt_rad=3.0)
    assert run(mon, FlightMode.DISARMED, 900 * MS, tilt_rad=3.0) == (0, None, "")


def test_low_battery_lands_after_its_time():
    mon = FailsafeMonitor(P)
    low = P["FS_BATT_LOW"] - 0.5
    assert run(mon, FlightMode.ATTITUDE, 0, battery_v=low)[1] is None
    assert run(mon, FlightMode.ATTITUDE, 1900 * MS, battery_v=low)[1] is None
    flags, action, reason = run(mon, FlightMode.ATTITUDE, 2000 * MS, battery_v=low)
    assert action == FlightMode.LAND and flags & Failsafe.LOW_BATTERY and "battery" in reason


def test_gnss_lost_in_pos_hold_falls_back_to_alt_hold():
    mon = FailsafeMonitor(P)
    run(mon, FlightMode.POS_HOLD, 0)
    flags, action, _ = run(mon, FlightMode.POS_HOLD, 1100 * MS, last_gnss_us=0,
                           last_tof_us=1100 * MS)
    assert action == FlightMode.ALT_HOLD and flags & Failsafe.GNSS_LOST
    assert run(mon, FlightMode.ALT_HOLD, 1100 * MS, last_gnss_us=0)[1] is None


def test_tof_invalid_in_alt_hold_lands():
    mon = FailsafeMonitor(P)
    run(mon, FlightMode.ALT_HOLD, 0)
    flags, action, _ = run(mon, FlightMode.ALT_HOLD, 600 * MS, last_tof_us=0)
    assert action == FlightMode.LAND and flags & Failsafe.TOF_INVALID


def test_most_severe_action_wins():
    mon = FailsafeMonitor(P)
    run(mon, FlightMode.POS_HOLD, 0)
    flags, action, _ = run(mon, FlightMode.POS_HOLD, 2500 * MS, last_gnss_us=0, last_tof_us=0,
                           last_imu_us=0)
    assert flags & Failsafe.GNSS_LOST and flags & Failsafe.TOF_INVALID
    assert flags & Failsafe.IMU_STALE and action == FlightMode.KILL
