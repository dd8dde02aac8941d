"""Helpers for the dashboard tests: read an .rrd back, write a SIL-like mirror log."""

from __future__ import annotations

import math
import struct
from pathlib import Path

import numpy as np
import pyarrow as pa
from rerun.chunk import RrdReader

from groundstation import dialect
from groundstation.gnc_mirror.enums import FlightMode, SetpointMask
from groundstation.gnc_mirror.flight_software import FlightSoftware, Setpoint
from groundstation.gnc_mirror.quat import from_display_angles
from groundstation.gnc_mirror.types import ImuSample, PowerSample
from groundstation.link import codec
from groundstation.link.tlog import TlogWriter


class Entity:
    """The temporal rows of one entity: vehicle times [s] and each component's rows."""

    def __init__(self) -> None:
        self.t: list[float] = []
        self.recv: list[float | None] = []
        self.cols: dict[str, list] = {}

    def add(self, batch: pa.RecordBatch) -> None:
        n = batch.num_rows
        names = batch.schema.names
        if "vehicle_time" in names:
            self.t += [v / 1e9 for v in batch.column("vehicle_time").cast(pa.int64()).to_pylist()]
        else:
            self.t += [math.nan] * n
        if "receive_time" in names:
            self.recv += [None if v is None else v / 1e9 for v in
                          batch.column("receive_time").cast(pa.int64()).to_pylist()]
        else:
            self.recv += [None] * n
        for name in names:
            if ":" in name:
                col = self.cols.setdefault(name, [None] * (len(self.t) - n))
                col += batch.column(name).to_pylist()
        for col in self.cols.values():
            if len(col) < len(self.t):
                col += [None] * (len(self.t) - len(col))

    def at(self, t_s: float, component: str = "Scalars:scalars", tol_s: float = 1e-6):
        """The component's value in the row at vehicle time ``t_s``."""
        for i, ti in enumerate(self.t):
            if abs(ti - t_s) <= tol_s and self.cols.get(component, [None] * len(self.t))[i] \
                    is not None:
                return self.cols[component][i]
        raise KeyError(f"no {component} row at {t_s}")

    def values(self, component: str = "Scalars:scalars") -> list:
        return [v for v in self.cols.get(component, []) if v is not None]


def line(temporal: dict[str, Entity], series, t_s: float | None = None):
    """The values of one plotted line (a :class:`groundstation.dashboard.paths.Series`):
    every row's, or the one at vehicle time ``t_s``."""
    ent = temporal["/" + series.path]
    if t_s is not None:
        return ent.at(t_s)[series.index]
    return [v[series.index] for v in ent.values()]


def read_rrd(path: str | Path) -> tuple[dict[str, Entity], dict[str, list[str]], int]:
    """(temporal entities by path, static components by path, number of blueprints)."""
    reader = RrdReader(path)
    temporal: dict[str, Entity] = {}
    static: dict[str, list[str]] = {}
    for chunk in reader.stream():
        batch = chunk.to_record_batch()
        if chunk.is_static:
            static.setdefault(chunk.entity_path, []).extend(
                n for n in batch.schema.names if ":" in n)
        else:
            temporal.setdefault(chunk.entity_path, Entity()).add(batch)
    for e in temporal.values():   # chunks may arrive out of time order
        order = np.argsort(e.t, kind="stable")
        e.t = [e.t[i] for i in order]
        e.recv = [e.recv[i] for i in order]
        e.cols = {k: [v[i] for i in order] for k, v in e.cols.items()}
    return temporal, static, len(reader.blueprints())


def _f32(x: float) -> float:
    return struct.unpack("<f", struct.pack("<f", x))[0]


def write_mirror_tlog(path: str | Path, seconds: float = 3.0, *, tamper_pwm_after_s: float | None
                      = None) -> None:
    """A log as the SIL vehicle writes it: FlightSoftware stepped at 500 Hz on a
    synthetic IMU (at rest, slowly rocking), its own float32 inputs streamed as
    HIGHRES_IMU each step and its state/actuators at 50 Hz, arming and flying ATTITUDE
    mode with a tilt setpoint. ``tamper_pwm_after_s`` adds 40 us to the logged main PWM
    from then on (a vehicle that computes something else)."""
    mod = dialect.load()
    mav = mod.MAVLink(None, srcSystem=1, srcComponent=1)
    fs = FlightSoftware()
    boot_us = 1_000_000
    unix0_us = 1_700_000_000_000_000
    # set while disarmed, as a pilot would: the 10 Hz active-setpoint stream carries it
    # (as the q_sp in use) long before it matters, so the mirror knows it in time
    sp = Setpoint(q=from_display_angles(0.0, math.radians(3.0), math.radians(-2.0)),
                  mask=int(SetpointMask.ATTITUDE_QUAT))
    with TlogWriter(path) as log:
        def send(data, now_us: int) -> None:
            frame = codec.encode(mav, data).pack(mav)
            mav.seq = (mav.seq + 1) % 256
            log.write(frame, unix0_us + (now_us - boot_us) + 1500)

        n = int(seconds * 500)
        for k in range(n):
            now = boot_us + k * 2000
            s = k / 500.0
            w = 0.02 * math.sin(2 * math.pi * 0.5 * s)
            imu = ImuSample(now, (_f32(0.001), _f32(w), _f32(-0.002)),
                            (_f32(9.80665), _f32(0.05 * math.sin(s)), _f32(0.01)))
            fs.on_gcs_heartbeat(now)
            if k == 200:
                fs.set_setpoint(sp)
            if k == 400:
                ok, why = fs.arm()
                assert ok, why
            if k == 450:
                ok, why = fs.set_mode(FlightMode.ATTITUDE)
                assert ok, why
            power = PowerSample(now, _f32(31.5 - 0.1 * s), _f32(12.0)) if k % 10 == 0 else None
            out = fs.step(now, imu, power=power)
            st = fs.state
            send(codec.Imu(now, imu.accel_m_s2, imu.gyro_rad_s, fields_updated=0x3F), now)
            if power is not None:
                send(codec.Power(now, power.voltage_v, power.current_a), now)
            if k % 10 == 0:
                send(codec.VehicleState(now, st.pos_enu_m, st.vel_enu_m_s, st.q,
                                        st.rates_body_rad_s, st.tilt_rad, int(st.estimator_flags),
                                        int(st.failsafe_flags), int(st.mode), st.armed), now)
                a = st.actuators
                bump = 40 if tamper_pwm_after_s is not None and s >= tamper_pwm_after_s else 0
                send(codec.Actuators(now, a.gimbal_pitch_rad, a.gimbal_yaw_rad, a.main_throttle,
                                     a.roll_left_throttle, a.roll_right_throttle,
                                     round(out.tvc_pitch_us), round(out.tvc_yaw_us),
                                     round(out.main_us) + bump, round(out.roll_left_us),
                                     round(out.roll_right_us), int(st.saturation)), now)
            if k % 50 == 0:
                spa = st.setpoint
                send(codec.Setpoint(int(spa.mask), st.q_sp, spa.roll_rad, spa.pitch_rad,
                                    spa.yaw_rad, spa.alt_m, spa.east_m, spa.north_m,
                                    spa.throttle, target_system=0, target_component=0), now)
    assert st.mode == FlightMode.ATTITUDE, st.mode
