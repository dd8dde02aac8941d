"""The live mirror comparison (:mod:`groundstation.dashboard.mirror_live`) on real SIL
sessions over UDP: a lockstep loop (vehicle and ground station on one simulated clock)
whose ground station feeds every received message to a :class:`LiveMirror`."""

from __future__ import annotations

import math

import pytest
from dashkit import write_mirror_tlog

from groundstation.dashboard import mirror_check
from groundstation.dashboard.mirror_live import LiveMirror
from groundstation.link.clock import SimClock
from groundstation.link.connection import Connection
from groundstation.sil.vehicle import SilVehicle
from groundstation.sim import scenarios

MIRROR_MODE = 44501   # MAV_CMD_VTVL_MIRROR_MODE


class Sink:
    """Stands in for the LiveDashboard: what the comparator logs."""

    def __init__(self) -> None:
        self.divergence: list[tuple[int, float | None, float | None, str | None]] = []
        self.events: list[tuple[str, str, str]] = []

    def log_divergence(self, time_us, *, attitude_err_rad=None, pwm_err_us=None, alarm=None):
        self.divergence.append((time_us, attitude_err_rad, pwm_err_us, alarm))

    def log_event(self, text, level="INFO", entity=""):
        self.events.append((entity, level, text))


def fly(scenario: str, duration_s: float, *, hook=None, command=None):
    """Fly ``scenario`` in lockstep over loopback UDP from boot; every message the
    ground station receives goes (through ``hook(msg)`` when given) to a LiveMirror.
    ``command``: (t_s, COMMAND_LONG params) sent by the ground station at t_s."""
    clock = SimClock(0.0)
    vconn = Connection("udpin:127.0.0.1:0", system_id=1, component_id=1, clock=clock,
                       gcs_heartbeat=False)
    gcs = Connection(f"udpout:127.0.0.1:{vconn.local_address[1]}", clock=clock)
    sink = Sink()
    mirror = LiveMirror(sink)
    try:
        gcs.poll(0.0)          # our heartbeat: the vehicle knows where to stream from boot
        vconn.poll(0.2)
        v = SilVehicle(scenarios.get(scenario).with_duration(duration_s), conn=vconn)
        sent = False
        while v.t_s < duration_s:
            v.step()
            if command is not None and not sent and v.t_s >= command[0]:
                gcs.send(gcs.mav.command_long_encode(1, 1, *command[1]))
                sent = True
            if v.steps % 5 == 0:
                clock.set(v.t_s)
                vconn.poll(0.0)
                for m in gcs.poll(0.0):
                    mirror.feed(hook(m) if hook is not None else m)
        clock.set(v.t_s)
        vconn.poll(0.0)
        for m in gcs.poll(0.05):
            mirror.feed(hook(m) if hook is not None else m)
    finally:
        gcs.close()
        vconn.close()
    return mirror.close(), sink, v


def _pwm_changes_within_settle(sink, changes_s):
    """PWM divergence only at learnt changes (a step late) or 1 us rounding flicker."""
    for t_us, _att, pwm, _alarm in sink.divergence:
        if pwm and pwm > 1.0:
            assert any(0 <= t_us * 1e-6 - c < mirror_check.SETTLE_S for c in changes_s), t_us


def test_live_mirror_matches_the_sil_vehicle_exactly_in_lossless_mode():
    s, sink, v = fly("takeoff-hover-land", 6.0)
    assert s.available and s.mode == "lossless" and s.alarms == 0
    assert s.steps == 3000 and s.states_compared == 301 and s.actuators_compared == 301
    # float32 quaternions on the wire: 2 acos(1 - 2^-24)-level, not an estimate's error
    assert s.max_attitude_err_deg < 1e-4
    assert s.p99_pwm_err_us <= 1.0            # 1 us: float32 setpoints, PWM rounding
    _pwm_changes_within_settle(sink, [2.0])    # POS_HOLD + its setpoint at 2.0 s
    # not trivial: the vehicle flew (arming at 1.5 s, take-off at 2 s)
    pwm = [p for _t, _a, p, _x in sink.divergence if p is not None]
    assert len(pwm) == 301
    assert v.fs.state.armed and v.sim.truth.pos_enu_m[2] > 0.3
    assert any("0 alarm(s)" in t for _e, _lv, t in sink.events)


def test_a_tampered_stream_raises_one_alarm_per_excursion():
    def tamper(m):
        if m.get_type() == "VTVL_ACTUATORS" and 3.0 <= m.time_usec * 1e-6 < 4.0:
            m.main_pwm += 40
        return m

    s, sink, _v = fly("takeoff-hover-land", 5.0, hook=tamper)
    assert s.alarms == 1 and s.max_pwm_err_us >= 40.0
    assert math.isclose(s.first_alarm_s, 3.0, abs_tol=0.021)
    alarms = [(t, x) for t, _a, _p, x in sink.divergence if x]
    assert len(alarms) == 1 and "PWM divergence" in alarms[0][1] and "> 5 us" in alarms[0][1]
    # back to zero once the tampering stops
    after = [p for t, _a, p, _x in sink.divergence if p is not None and t > 4.1e6]
    assert after and max(after) <= 1.0


def test_decimated_mirror_stream_is_detected_and_never_alarms():
    # the ground station asks for a 50 Hz mirror stream during the boot calibration
    cmd = (MIRROR_MODE, 0, 2, 50, 0, 0, 0, 0, 0)    # decimated, 50 Hz
    s, sink, _v = fly("takeoff-hover-land", 4.0, command=(0.3, cmd))
    assert s.available and s.mode == "decimated" and s.alarms == 0
    assert "decimated mirror stream (HIGHRES_IMU every 20.0 ms" in s.note
    said = [t for e, lv, t in sink.events if "decimated" in t]
    assert said and said[0].startswith("mirror: decimated")
    # it still compares (approximately): the states on the 50 Hz grid
    assert s.states_compared > 150 and s.max_attitude_err_deg > 0.0


@pytest.mark.parametrize("tamper", [None, 1.5])
def test_live_mirror_agrees_with_the_batch_mirror_on_a_log(tmp_path, tamper):
    """The same MirrorSummary as ``vtvl replay --mirror`` on the same log."""
    import rerun as rr

    from groundstation.dashboard.replay import replay_tlog

    path = tmp_path / "m.tlog"
    write_mirror_tlog(path, 2.5, tamper_pwm_after_s=tamper)
    rec = rr.RecordingStream("vtvl")
    rec.save(str(tmp_path / "m.rrd"))
    batch = replay_tlog(path, rec, mirror=True).mirror
    rec.disconnect()
    conn = Connection(f"file:{path}")
    live = LiveMirror(late_join_s=None)   # the log starts at the (synthetic) boot
    live.attach(conn)
    while conn.poll(0.0):
        pass
    conn.close()
    assert live.close().as_dict() == batch.as_dict()
