"""Arrays of decoded telemetry -> Rerun columns: the one logging path of live and replay.

Each ``log_*`` function takes a recording, a :class:`Times` (one row per sample) and
NumPy arrays in the project's units and frames (ENU, body x up, q scalar first
body->ENU, SI with angles in rad), converts them for display (degrees, the 3-D scene's
CG height) and sends them with ``send_columns``. The replay calls them once per message
type with a whole log; the live logger calls them with each small batch. Entity paths
come from :mod:`.paths`; styling (names, colours) is logged once, as static, by
:func:`groundstation.dashboard.blueprint.log_static`.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pyarrow as pa
import rerun as rr

from groundstation.dashboard import geometry as geo
from groundstation.dashboard import paths as P
from groundstation.gnc_mirror.enums import Axis, FlightMode, Loop
from groundstation.vehicle import DEFAULT_VEHICLE, VehicleDescription

_DEG = 180.0 / np.pi

#: Length of the drawn TVC jet arrow at full thrust [m] and of a roll fan's [m].
TVC_ARROW_FULL_M = 0.8
FAN_ARROW_FULL_M = 0.3
#: Where the roll fans are drawn along x_B [m from the CG] (the paper gives no station).
FAN_STATION_X_M = -0.30

_AXIS_NAMES = {int(Axis.ROLL): "roll", int(Axis.PITCH): "pitch", int(Axis.YAW): "yaw",
               int(Axis.ALTITUDE): "altitude", int(Axis.EAST): "east",
               int(Axis.NORTH): "north"}
_LOOP_NAMES = {int(Loop.ANGLE): "angle", int(Loop.RATE): "rate",
               int(Loop.POSITION): "position"}
_RATE_OF_AXIS = {int(Axis.ROLL): "p", int(Axis.PITCH): "q", int(Axis.YAW): "r"}


class _ArrowColumn:
    """A ready Arrow column for ``send_columns``: a time column (``TimeColumnLike``) or a
    component column (``ComponentColumn`` protocol) without the per-call validation the
    archetype ``columns()`` helpers do (~100 us each; the live logger makes thousands of
    calls per second)."""

    __slots__ = ("_key", "_array")

    def __init__(self, key, array: pa.Array) -> None:
        self._key = key
        self._array = array

    def timeline_name(self) -> str:
        return self._key

    def component_descriptor(self):
        return self._key

    def as_arrow_array(self) -> pa.Array:
        return self._array


_SCALARS_DESCRIPTOR = next(iter(rr.Scalars.columns(scalars=[0.0]))).component_descriptor()


class Times:
    """The time of each row: vehicle clock [s since boot] and, when known, the ground
    station's receive time [s, Unix]. The Arrow time columns are built once and shared
    by every entity logged with these times."""

    __slots__ = ("vehicle_s", "receive_s", "_cols")

    def __init__(self, vehicle_s: np.ndarray, receive_s: np.ndarray | None = None) -> None:
        self.vehicle_s = np.asarray(vehicle_s, dtype=np.float64)
        self.receive_s = None if receive_s is None else np.asarray(receive_s, dtype=np.float64)
        self._cols: list[_ArrowColumn] | None = None

    def __len__(self) -> int:
        return len(self.vehicle_s)

    def select(self, mask: np.ndarray) -> Times:
        return Times(self.vehicle_s[mask],
                     None if self.receive_s is None else self.receive_s[mask])

    def columns(self) -> list[_ArrowColumn]:
        if self._cols is None:
            ns = np.round(self.vehicle_s * 1e9).astype(np.int64)
            cols = [_ArrowColumn(P.TIMELINE_VEHICLE, pa.array(ns.view("timedelta64[ns]"),
                                                              pa.duration("ns")))]
            if self.receive_s is not None:
                rns = np.round(self.receive_s * 1e9).astype(np.int64)
                cols.append(_ArrowColumn(P.TIMELINE_RECEIVE, pa.array(
                    rns.view("datetime64[ns]"), pa.timestamp("ns"))))
            self._cols = cols
        return self._cols


#: Batches shorter than this go row by row through ``rec.log`` (the SDK's chunk batcher
#: coalesces them): a one-row ``send_columns`` costs ~170 us of CPU here, a logged row
#: ~40 us. Bulk data (replay, larger batches) always uses ``send_columns``.
ROW_MODE_MAX_ROWS = 4


_TIME_SET = threading.local()   # Rerun's set_time is per thread: so is this cache


def _at(rec: rr.RecordingStream, t: Times, i: int) -> None:
    """``set_time`` for row ``i`` (skipped when this thread already set that time:
    ~25 us a call, and a batch logs many entities at one time)."""
    veh = float(t.vehicle_s[i])
    recv = None if t.receive_s is None else float(t.receive_s[i])
    key = (id(rec), veh, recv)
    if getattr(_TIME_SET, "key", None) == key:
        return
    rec.set_time(P.TIMELINE_VEHICLE, duration=veh)
    if recv is not None:
        rec.set_time(P.TIMELINE_RECEIVE, timestamp=recv)
    else:
        rec.disable_timeline(P.TIMELINE_RECEIVE)
    _TIME_SET.key = key


def _send(rec: rr.RecordingStream, path: str, t: Times, columns,
          row: Callable[[int], object] | None = None) -> None:
    """``send_columns`` of ``columns``; or, for a short batch with a ``row(i)``
    archetype factory, one ``rec.log`` per row."""
    if row is not None and len(t) < ROW_MODE_MAX_ROWS:
        for i in range(len(t)):
            _at(rec, t, i)
            rec.log(path, row(i))
        return
    rec.send_columns(path, indexes=t.columns(), columns=columns() if callable(columns)
                     else columns)


def _scalars(rec: rr.RecordingStream, path: str, t: Times, values: np.ndarray) -> None:
    """One Scalars row per sample; ``values`` (N,) or (N, k) for k lines."""
    v = np.asarray(values, dtype=np.float64)
    n = len(v)
    if n < ROW_MODE_MAX_ROWS:
        for i in range(n):
            _at(rec, t, i)
            rec.log(path, rr.Scalars(v[i]))
        return
    k = 1 if v.ndim == 1 else v.shape[1]
    arr = pa.ListArray.from_arrays(pa.array(np.arange(0, n * k + 1, k, dtype=np.int32)),
                                   pa.array(np.ascontiguousarray(v).reshape(-1)))
    rec.send_columns(path, indexes=t.columns(), columns=[_ArrowColumn(_SCALARS_DESCRIPTOR, arr)])


def _finite_rows(*arrays: np.ndarray) -> np.ndarray:
    ok = np.ones(len(arrays[0]), dtype=bool)
    for a in arrays:
        a = np.asarray(a, dtype=np.float64)
        ok &= np.isfinite(a.reshape(len(a), -1)).all(axis=1)
    return ok


# --- estimate ---------------------------------------------------------------------------
def log_attitude(rec: rr.RecordingStream, t: Times, source: str, *,
                 q: np.ndarray | None = None, angles_rad: np.ndarray | None = None) -> None:
    """Display angles of ``source`` (estimate/setpoint/truth), in degrees.

    ``angles_rad`` (N, 3) is used as given (e.g. an aircraft's NED Euler angles from a
    log of another tool); otherwise they are the display angles of ``q`` (N, 4).
    """
    if angles_rad is None:
        angles_rad = geo.display_angles(q)
    deg = np.asarray(angles_rad) * _DEG
    for k, axis in enumerate(P.AXES):
        _scalars(rec, P.attitude(axis, source), t, deg[:, k])


def log_body_rates(rec: rr.RecordingStream, t: Times, source: str,
                   rates_rad_s: np.ndarray) -> None:
    """Body rates (p, q, r) of ``source`` in deg/s, rows (N, 3)."""
    deg = np.asarray(rates_rad_s) * _DEG
    for k, axis in enumerate(P.RATE_AXES):
        _scalars(rec, P.body_rate(axis, source), t, deg[:, k])


def log_pose(rec: rr.RecordingStream, t: Times, entity: str, *,
             pos_cg_enu_m: np.ndarray | None = None, q: np.ndarray | None = None) -> None:
    """Transform3D of ``entity`` (world/vehicle, world/truth, world/setpoint): CG position
    in the scene (ENU, ground at z = 0) and body->ENU rotation."""
    kw = {}
    if pos_cg_enu_m is not None:
        kw["translation"] = np.asarray(pos_cg_enu_m, dtype=np.float32)
    if q is not None:
        kw["quaternion"] = geo.to_rerun_xyzw(q)
    if kw:
        _send(rec, entity, t, lambda: rr.Transform3D.columns(**kw),
              row=lambda i: rr.Transform3D(**{k: v[i] for k, v in kw.items()}))


def log_position(rec: rr.RecordingStream, t: Times, source: str, pos_enu_m: np.ndarray,
                 alt_m: np.ndarray | None = None) -> None:
    """ENU position [east, north, up] of ``source`` and its altitude series."""
    pos = np.asarray(pos_enu_m, dtype=np.float64)
    _scalars(rec, P.position(source), t, pos)
    _scalars(rec, P.altitude(source), t, pos[:, 2] if alt_m is None else alt_m)


def log_state(rec: rr.RecordingStream, t: Times, *, pos_enu_m: np.ndarray, q: np.ndarray,
              rates_body_rad_s: np.ndarray, flight_mode: np.ndarray, armed: np.ndarray,
              vehicle: VehicleDescription = DEFAULT_VEHICLE) -> None:
    """VTVL_STATE rows: pose in 3-D, attitude, rates, position, altitude, mode, armed.

    ``pos_enu_m[:, 2]`` is the telemetry altitude (CG height minus standing height).
    """
    pos = np.asarray(pos_enu_m, dtype=np.float64)
    scene = pos + np.array([0.0, 0.0, vehicle.standing_cg_height_m])
    log_pose(rec, t, P.VEHICLE, pos_cg_enu_m=scene, q=q)
    log_attitude(rec, t, "estimate", q=q)
    log_body_rates(rec, t, "estimate", rates_body_rad_s)
    log_position(rec, t, "estimate", pos)
    log_flight_state(rec, t, flight_mode, armed)


def log_flight_state(rec: rr.RecordingStream, t: Times, flight_mode: np.ndarray,
                     armed: np.ndarray) -> None:
    """Flight mode number and arm state (0/1) as one two-line series."""
    _scalars(rec, P.FLIGHT_STATE, t, np.stack([np.asarray(flight_mode, dtype=np.float64),
                                               np.asarray(armed, dtype=np.float64)], axis=1))


def mode_changes(flight_mode: np.ndarray, armed: np.ndarray, prev: tuple[int, int] | None
                 ) -> tuple[np.ndarray, list[str], list[str]]:
    """Rows where the flight mode or arm state changed (against ``prev`` (mode, armed)
    for the first row), with their text and level. Returns (indices, texts, levels)."""
    mode = np.asarray(flight_mode, dtype=np.int64)
    arm = np.asarray(armed, dtype=np.int64)
    if len(mode) == 0:
        return np.zeros(0, dtype=np.int64), [], []
    pm = np.concatenate([[prev[0] if prev else -1], mode[:-1]])
    pa = np.concatenate([[prev[1] if prev else -1], arm[:-1]])
    idx = np.flatnonzero((mode != pm) | (arm != pa))
    texts, levels = [], []
    for i in idx.tolist():
        m = int(mode[i])
        try:
            name = FlightMode(m).name
        except ValueError:
            name = f"mode {m}"
        parts = []
        if mode[i] != pm[i]:
            parts.append(f"flight mode {name}")
        if arm[i] != pa[i]:
            parts.append("ARMED" if arm[i] else "DISARMED")
        texts.append(", ".join(parts))
        levels.append("WARN" if m == int(FlightMode.KILL) else "INFO")
    return idx, texts, levels


def log_text(rec: rr.RecordingStream, entity: str, t: Times, texts: list[str],
             levels: list[str] | str = "INFO") -> None:
    """TextLog rows (``levels``: TRACE/DEBUG/INFO/WARN/ERROR/CRITICAL per row or one)."""
    if len(texts) == 0:
        return
    if isinstance(levels, str):
        levels = [levels] * len(texts)
    _send(rec, entity, t, lambda: rr.TextLog.columns(text=list(texts), level=list(levels)),
          row=lambda i: rr.TextLog(texts[i], level=levels[i]))


def log_trajectory(rec: rr.RecordingStream, pos_cg_enu_m: np.ndarray, *,
                   entity: str = P.TRAJECTORY, t: Times | None = None,
                   max_points: int = 5000) -> None:
    """The flight path as one line strip (decimated to ``max_points``): static when
    ``t`` is None (a replay's whole flight), else one row at ``t`` (live, re-sent)."""
    pos = np.asarray(pos_cg_enu_m, dtype=np.float32)
    pos = pos[_finite_rows(pos)]
    if len(pos) < 2:
        return
    if len(pos) > max_points:
        pos = pos[np.linspace(0, len(pos) - 1, max_points).astype(np.int64)]
    if t is None:
        rec.log(entity, rr.LineStrips3D([pos]), static=True)
    else:
        _send(rec, entity, t, rr.LineStrips3D.columns(strips=[pos]))


# --- actuators -------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class ServoScaling:
    """PWM -> servo crank angle: ``servo = (pwm - centre - trim) / (rev * us_per_deg)``
    (defaults: the parameter table's defaults, SERVO_US_DEG, TVC_*_TRIM_US, TVC_*_REV)."""

    center_us: float = DEFAULT_VEHICLE.servo_center_us
    us_per_deg: float = DEFAULT_VEHICLE.servo_us_per_deg
    trim_us: tuple[float, float] = (0.0, 0.0)
    rev: tuple[float, float] = (1.0, 1.0)

    def servo_rad(self, pwm_us: np.ndarray, axis: int) -> np.ndarray:
        return np.radians((np.asarray(pwm_us, dtype=np.float64) - self.center_us
                           - self.trim_us[axis]) / (self.rev[axis] * self.us_per_deg))


_SERVO_TO_GIMBAL: geo.ServoToGimbal | None = None


def servo_to_gimbal() -> geo.ServoToGimbal:
    """The default vehicle's linkage table (built once per process, ~10 ms)."""
    global _SERVO_TO_GIMBAL
    if _SERVO_TO_GIMBAL is None:
        _SERVO_TO_GIMBAL = geo.ServoToGimbal()
    return _SERVO_TO_GIMBAL


def log_actuators(rec: rr.RecordingStream, t: Times, *, tvc_cmd_rad: np.ndarray,
                  throttle: np.ndarray, pwm_us: np.ndarray,
                  scaling: ServoScaling = ServoScaling(),
                  vehicle: VehicleDescription = DEFAULT_VEHICLE) -> None:
    """VTVL_ACTUATORS rows.

    Parameters
    ----------
    tvc_cmd_rad : (N, 2) commanded gimbal (pitch, yaw).
    throttle : (N, 3) main, roll left, roll right, 0..1.
    pwm_us : (N, 5) main, TVC pitch, TVC yaw, roll left, roll right.
    """
    cmd = np.asarray(tvc_cmd_rad, dtype=np.float64)
    thr = np.asarray(throttle, dtype=np.float64)
    pwm = np.asarray(pwm_us, dtype=np.float64)
    lut = servo_to_gimbal()
    for k, axis in enumerate(("pitch", "yaw")):
        servo = scaling.servo_rad(pwm[:, 1 + k], k)
        _scalars(rec, P.tvc(axis), t, np.stack([cmd[:, k], servo, lut(servo)], axis=1) * _DEG)
    _scalars(rec, P.THROTTLE, t, thr)
    _scalars(rec, P.PWM, t, pwm)
    # 3-D: the main jet leaves the gimbal opposite the thrust direction (drawn on the jet
    # side so it shows below the body); fan arrows are forces, tangential at the fans.
    n = len(t)
    d = geo.thrust_direction_body(cmd[:, 0], cmd[:, 1])
    k_main = vehicle.main_thrust_curve_k
    frac = (1.0 - k_main) * thr[:, 0] + k_main * thr[:, 0] ** 2
    jet = -d * (TVC_ARROW_FULL_M * frac)[:, None]
    origin = np.tile([-vehicle.gimbal_below_cg_m, 0.0, 0.0], (n, 1))
    jet, origin = jet.astype(np.float32), origin.astype(np.float32)
    _send(rec, P.TVC_THRUST, t, lambda: rr.Arrows3D.columns(vectors=jet, origins=origin),
          row=lambda i: rr.Arrows3D.from_fields(vectors=jet[i:i + 1], origins=origin[i:i + 1]))
    fan_frac = (1.0 - k_main) * thr[:, 1:3] + k_main * thr[:, 1:3] ** 2
    s = 1.0 if vehicle.main_rotor_spin_sign >= 0 else -1.0
    arm = vehicle.roll_arm_m
    vec = np.zeros((n, 2, 3), dtype=np.float32)
    vec[:, 0, 2] = -s * FAN_ARROW_FULL_M * fan_frac[:, 0]   # left fan at y_B = -arm
    vec[:, 1, 2] = s * FAN_ARROW_FULL_M * fan_frac[:, 1]    # right fan at y_B = +arm
    org = np.zeros((n, 2, 3), dtype=np.float32)
    org[:, :, 0] = FAN_STATION_X_M
    org[:, 0, 1], org[:, 1, 1] = -arm, arm
    _send(rec, P.ROLL_FANS, t, lambda: rr.Arrows3D.columns(vectors=vec, origins=org),
          row=lambda i: rr.Arrows3D.from_fields(vectors=vec[i], origins=org[i]))


def log_servo_outputs(rec: rr.RecordingStream, t: Times, pwm_us: np.ndarray) -> list[int]:
    """SERVO_OUTPUT_RAW channels (N, 16); only channels ever non-zero are kept. Returns
    the 1-based channel numbers logged (the static series names follow them)."""
    pwm = np.asarray(pwm_us, dtype=np.float64)
    used = np.flatnonzero((pwm != 0).any(axis=0))
    if len(used):
        _scalars(rec, P.SERVO_OUTPUTS, t, pwm[:, used])
    return [int(c) + 1 for c in used]


# --- controller and setpoints --------------------------------------------------------
def log_controller(rec: rr.RecordingStream, t: Times, *, axis: np.ndarray, loop: np.ndarray,
                   setpoint: np.ndarray, terms: np.ndarray) -> None:
    """VTVL_CONTROLLER rows: per (axis, loop) the [P, I, D, FF, output] terms, and for
    the rate loop its setpoint as the body-rate setpoint (deg/s).

    ``terms`` is (N, 5) in the loop's output unit.
    """
    axis = np.asarray(axis, dtype=np.int64)
    loop = np.asarray(loop, dtype=np.int64)
    key = axis * 16 + loop
    for k in np.unique(key).tolist():
        a, lp = divmod(int(k), 16)
        sel = key == k
        tk = t.select(sel)
        an, ln = _AXIS_NAMES.get(a, f"axis{a}"), _LOOP_NAMES.get(lp, f"loop{lp}")
        _scalars(rec, P.pid(an, ln), tk, np.asarray(terms)[sel])
        if lp == int(Loop.RATE) and a in _RATE_OF_AXIS:
            _scalars(rec, P.body_rate(_RATE_OF_AXIS[a], "setpoint"), tk,
                     np.asarray(setpoint, dtype=np.float64)[sel] * _DEG)


def log_setpoint(rec: rr.RecordingStream, t: Times, *, q: np.ndarray, alt_m: np.ndarray,
                 east_m: np.ndarray, north_m: np.ndarray,
                 vehicle: VehicleDescription = DEFAULT_VEHICLE) -> None:
    """The vehicle's active setpoint (VTVL_SETPOINT with target_system 0): attitude
    (the q in use), altitude, position, and its marker in 3-D."""
    q = geo.normalize_quat(q)
    log_attitude(rec, t, "setpoint", q=q)
    pos = np.stack([east_m, north_m, alt_m], axis=1).astype(np.float64)
    log_position(rec, t, "setpoint", pos)
    scene = pos + np.array([0.0, 0.0, vehicle.standing_cg_height_m])
    log_pose(rec, t, P.SETPOINT, pos_cg_enu_m=scene, q=q)


# --- sensors, power ----------------------------------------------------------------
def log_imu(rec: rr.RecordingStream, t: Times, gyro_rad_s: np.ndarray,
            accel_m_s2: np.ndarray) -> None:
    """Raw IMU (body axes): gyro in deg/s, accelerometer in m/s^2."""
    _scalars(rec, P.IMU_GYRO, t, np.asarray(gyro_rad_s) * _DEG)
    _scalars(rec, P.IMU_ACCEL, t, accel_m_s2)


def log_tof(rec: rr.RecordingStream, t: Times, range_m: np.ndarray, valid: np.ndarray,
            q_at_sample: np.ndarray | None,
            vehicle: VehicleDescription = DEFAULT_VEHICLE) -> None:
    """ToF: raw slant range, and (valid samples) the altitude it implies at the
    estimated attitude (upright when ``q_at_sample`` is None)."""
    r = np.asarray(range_m, dtype=np.float64)
    _scalars(rec, P.TOF_RANGE, t, r)
    ok = np.asarray(valid, dtype=bool) & np.isfinite(r)
    if not ok.any():
        return
    q = (np.tile(np.array([np.sqrt(0.5), 0.0, -np.sqrt(0.5), 0.0]), (len(r), 1))
         if q_at_sample is None else np.asarray(q_at_sample))
    alt = geo.tof_altitude_m(r[ok], q[ok], vehicle)
    _scalars(rec, P.altitude("tof"), t.select(ok), alt)


def log_gnss(rec: rr.RecordingStream, t: Times, east_north_m: np.ndarray,
             vehicle: VehicleDescription = DEFAULT_VEHICLE) -> None:
    """GNSS fixes relative to home: (east, north) series and points in 3-D (at the
    standing CG height: the vehicle uses the ToF, not GNSS, for height)."""
    en = np.asarray(east_north_m, dtype=np.float64)
    _scalars(rec, P.position("gnss"), t, en)
    pts = np.concatenate([en, np.full((len(en), 1), vehicle.standing_cg_height_m)], axis=1)
    pts = pts.astype(np.float32)
    _send(rec, P.GNSS_FIXES, t, lambda: rr.Points3D.columns(positions=pts),
          row=lambda i: rr.Points3D.from_fields(positions=pts[i:i + 1]))


def log_battery(rec: rr.RecordingStream, t: Times, voltage_v: np.ndarray,
                current_a: np.ndarray | None = None) -> None:
    v = np.asarray(voltage_v, dtype=np.float64)
    ok = np.isfinite(v)
    if ok.any():
        _scalars(rec, P.BATTERY_VOLTAGE, t.select(ok), v[ok])
    if current_a is not None:
        c = np.asarray(current_a, dtype=np.float64)
        ok = np.isfinite(c)
        if ok.any():
            _scalars(rec, P.BATTERY_CURRENT, t.select(ok), c[ok])


# --- link, mirror, truth -----------------------------------------------------------
def log_link(rec: rr.RecordingStream, t: Times, *, rate_hz: np.ndarray | None = None,
             loss_pct: np.ndarray | None = None, latency_ms: np.ndarray | None = None) -> None:
    """Link health: received messages per second, sequence loss [%], latency [ms]."""
    for path, v in ((P.LINK_RATE, rate_hz), (P.LINK_LOSS, loss_pct),
                    (P.LINK_LATENCY, latency_ms)):
        if v is None:
            continue
        v = np.asarray(v, dtype=np.float64)
        ok = np.isfinite(v)
        if ok.any():
            _scalars(rec, path, t.select(ok), v[ok])


def log_divergence(rec: rr.RecordingStream, t: Times, *,
                   attitude_err_rad: np.ndarray | None = None,
                   pwm_err_us: np.ndarray | None = None) -> None:
    """Mirror divergence: attitude error [deg] and the largest PWM difference [us]."""
    if attitude_err_rad is not None and len(attitude_err_rad):
        _scalars(rec, P.MIRROR_ATTITUDE, t, np.asarray(attitude_err_rad) * _DEG)
    if pwm_err_us is not None and len(pwm_err_us):
        _scalars(rec, P.MIRROR_PWM, t, pwm_err_us)


def log_truth(rec: rr.RecordingStream, t: Times, *, pos_cg_enu_m: np.ndarray, q: np.ndarray,
              rates_body_rad_s: np.ndarray | None = None, alt_m: np.ndarray | None = None,
              gimbal_rad: np.ndarray | None = None, thrust_n: np.ndarray | None = None,
              battery_v: np.ndarray | None = None,
              vehicle: VehicleDescription = DEFAULT_VEHICLE) -> None:
    """The simulator's true state (the ghost and the truth series).

    ``pos_cg_enu_m`` is the real CG position (z = CG height above the ground, as
    :class:`groundstation.sim.simulator.TruthState`); ``alt_m`` defaults to it minus the
    standing height. ``gimbal_rad`` (N, 2) pitch/yaw, ``thrust_n`` (N, 3) main/left/right.
    """
    pos = np.asarray(pos_cg_enu_m, dtype=np.float64)
    log_pose(rec, t, P.TRUTH, pos_cg_enu_m=pos, q=q)
    log_attitude(rec, t, "truth", q=q)
    if rates_body_rad_s is not None:
        log_body_rates(rec, t, "truth", rates_body_rad_s)
    alt = pos[:, 2] - vehicle.standing_cg_height_m if alt_m is None else alt_m
    log_position(rec, t, "truth", np.stack([pos[:, 0], pos[:, 1], alt], axis=1))
    if gimbal_rad is not None:
        g = np.asarray(gimbal_rad, dtype=np.float64) * _DEG
        _scalars(rec, P.tvc("pitch", "truth"), t, g[:, 0])
        _scalars(rec, P.tvc("yaw", "truth"), t, g[:, 1])
    if thrust_n is not None:
        _scalars(rec, P.THRUST_TRUTH, t, thrust_n)
    if battery_v is not None:
        _scalars(rec, P.BATTERY_VOLTAGE_TRUTH, t, battery_v)
