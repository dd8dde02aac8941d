"""The vehicle side of the dialect for a Python :class:`FlightSoftware`.

Implements what the firmware's ``core`` Comms implements, with the same wire
conventions (``dialects/vtvl.xml`` top comment):

* HEARTBEAT: MAV_TYPE_ROCKET, custom_mode = flight mode, SAFETY_ARMED when armed;
* COMMAND_LONG -> COMMAND_ACK: arm/disarm (kill = disarm with param2 21196), DO_SET_MODE,
  PREFLIGHT_CALIBRATION, SET_MESSAGE_INTERVAL, MAV_CMD_VTVL_SETPOINT,
  MAV_CMD_VTVL_MIRROR_MODE; a refusal sends its reason as STATUSTEXT *before* the ACK;
* every command parameter and setpoint field is checked against the input envelope
  (:mod:`groundstation.gnc_mirror.envelope`) before anything acts on it; refusal texts
  are rate-limited (:class:`TextLimiter`) so a barrage cannot flood the link;
* the parameter protocol: PARAM_REQUEST_LIST / READ / SET -> PARAM_VALUE; a refused set
  keeps and echoes the old value, with the reason as STATUSTEXT;
* VTVL_SETPOINT messages (streamed, not acknowledged);
* telemetry at the rates of :class:`TelemetryRates`, sensor samples stamped when
  consumed (the mirror stream).

Every message's fields come from :mod:`groundstation.link.codec` (telemetry is packed
straight from them by :meth:`Connection.send_fields`; the rest built through ``conn.mav``).
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from typing import Any

from groundstation.gnc_mirror import envelope
from groundstation.gnc_mirror.enums import FlightMode, SetpointMask
from groundstation.gnc_mirror.flight_software import FlightSoftware, Setpoint
from groundstation.gnc_mirror.params import PARAM_DEFS
from groundstation.gnc_mirror.types import GnssSample, ImuSample, PowerSample, TofSample
from groundstation.link import codec, statustext
from groundstation.link.connection import Connection
from groundstation.link.signing import link_kind_for

from .signing_store import SigningStore, VehicleSigning
from .telemetry import TelemetryRates

FORCE_DISARM_MAGIC = 21196
_MIRROR_OFF, _MIRROR_LOSSLESS, _MIRROR_DECIMATED = 0, 1, 2


_F32 = struct.Struct("<f")
_F32X6 = struct.Struct("<6f")


def _f32(x: float) -> float:
    """Round to float32, the precision of the wire (so the mirror sees the same input)."""
    return _F32.unpack(_F32.pack(x))[0]


class TextLimiter:
    """Rate limit for refusal texts: a burst of ``burst``, then ``per_s`` a second of
    vehicle time; what was held back is counted into the next text that goes out."""

    def __init__(self, per_s: float = 10.0, burst: int = 20) -> None:
        self.per_s = per_s
        self.burst = float(burst)
        self._tokens = float(burst)
        self._last_us = 0
        self.suppressed = 0

    def allow(self, now_us: int) -> bool:
        """True when a text may go out now (counts it); False: suppressed (counted)."""
        self._tokens = min(self.burst,
                           self._tokens + (now_us - self._last_us) * 1e-6 * self.per_s)
        self._last_us = now_us
        if self._tokens >= 1.0:
            self._tokens -= 1.0
            return True
        self.suppressed += 1
        return False

    def take_suppressed(self) -> int:
        n, self.suppressed = self.suppressed, 0
        return n


class VehicleProtocol:
    """Answer a ground station on ``conn`` on behalf of ``fs``.

    Parameters
    ----------
    conn : the vehicle-side connection (system 1, component 1, ``gcs_heartbeat=False``).
    fs : the flight software.
    now_us : the vehicle clock (µs since boot), the simulation's in SIL.
    link_kind : ``"usb"`` (default) or ``"radio"``: SETUP_SIGNING is accepted only over
        USB. The transport caps it (:func:`~groundstation.link.signing.link_kind_for`):
        only a serial line is USB, a network link is radio whatever is asked.
    signing_store : where the key and timestamp bound persist across reboots (None:
        nowhere, signing then lasts until the process ends).

    With signing on, only messages with a valid signature are acted on: the unsigned
    ones the connection lets through (HEARTBEAT, RADIO_STATUS, and SETUP_SIGNING over
    USB) neither count as the ground station's heartbeat nor command anything, but for
    an unsigned SETUP_SIGNING over USB while disarmed (the way back for a lost key).
    """

    def __init__(self, conn: Connection, fs: FlightSoftware, now_us: Callable[[], int],
                 link_kind: str = "usb", signing_store: SigningStore | None = None):
        self.conn = conn
        self.fs = fs
        self.mav = conn.mav
        self.module = conn.module
        self.now_us = now_us
        self.rates = TelemetryRates({i: c.msgname for i, c in self.module.mavlink_map.items()})
        self._defs = sorted(PARAM_DEFS, key=lambda d: d.index)
        self._wire_index = {d.name: i for i, d in enumerate(self._defs)}
        self._link_enabled = True
        self._text_id = 0
        self._refusal_texts = TextLimiter()
        self.commands_handled = 0
        self.inputs_refused = 0
        #: issue 9 hook: the on-board log (groundstation.onboard_log.OnboardLog) or None.
        #: It gets record(msg) for every message produced (before the link decisions),
        #: decorate(msg) for each SYS_STATUS and arm_refusal() before arming.
        self.onboard_log: Any = None
        self.link_kind = link_kind_for(conn.url, link_kind)
        self.signing_store = signing_store
        self.signing = VehicleSigning(conn, signing_store, self.link_kind)
        conn.set_heartbeat(self._heartbeat)
        conn.subscribe(self._on_message)
        m = self.module
        self._handlers: dict[int, Callable[[Any], tuple[int, str]]] = {
            m.MAV_CMD_COMPONENT_ARM_DISARM: self._cmd_arm_disarm,
            m.MAV_CMD_DO_SET_MODE: self._cmd_set_mode,
            m.MAV_CMD_PREFLIGHT_CALIBRATION: self._cmd_calibrate,
            m.MAV_CMD_SET_MESSAGE_INTERVAL: self._cmd_message_interval,
            m.MAV_CMD_VTVL_SETPOINT: self._cmd_setpoint,
            m.MAV_CMD_VTVL_MIRROR_MODE: self._cmd_mirror_mode,
        }

    @property
    def link_enabled(self) -> bool:
        """False while a link-drop fault is active: nothing in, nothing out (heartbeat too)."""
        return self._link_enabled

    @link_enabled.setter
    def link_enabled(self, enabled: bool) -> None:
        if enabled != self._link_enabled:
            self._link_enabled = enabled
            self.conn.set_heartbeat(self._heartbeat if enabled else None)

    # ------------------------------------------------------------------ outgoing
    def _heartbeat(self) -> Any:
        st = self.fs.state
        m = self.module
        if st.mode == FlightMode.KILL or st.failsafe_flags:
            status = m.MAV_STATE_CRITICAL
        elif st.armed:
            status = m.MAV_STATE_ACTIVE
        else:
            status = m.MAV_STATE_STANDBY
        hb = codec.encode(self.mav, codec.Heartbeat.vehicle(int(st.mode), st.armed, status))
        if self.onboard_log is not None:  # issue 9: heartbeats go into the on-board log too
            self.onboard_log.record(hb)
        return hb

    def send(self, data: Any) -> None:
        """Send a codec dataclass or a built MAVLink message (and log it on board)."""
        if self.onboard_log is not None:  # issue 9: logged whether or not the link is up
            self._log_record(data)
        self._link_send(data)

    def _link_send(self, data: Any) -> None:
        """Onto the link: a dataclass is packed straight to its frame (``send_fields``)."""
        if self.link_enabled:
            if hasattr(data, "pack"):
                self.conn.send(data)
            else:
                self.conn.send_fields(*codec.encode_fields(data))

    def _log_record(self, data: Any) -> None:
        self.onboard_log.record(data if hasattr(data, "pack") else codec.encode(self.mav, data))

    def status(self, severity: int, text: str) -> None:
        """STATUSTEXT, chunked (MAVLink 2 id/chunk_seq) when longer than 50 characters."""
        self._text_id = self._text_id % 65535 + 1
        for part, text_id, seq in statustext.chunks(text, self._text_id):
            self.send(codec.StatusText(severity, part, text_id, seq))

    def refuse(self, reason: str) -> None:
        """Report a refused input: a WARNING STATUSTEXT, rate-limited."""
        self.inputs_refused += 1
        if not self._refusal_texts.allow(self.now_us()):
            return
        held = self._refusal_texts.take_suppressed()
        self.status(4, reason if not held else f"{reason} (+{held} refusals not shown)")

    def flush_events(self) -> list[str]:
        texts = []
        for ev in self.fs.pop_events():
            self.status(ev.severity, ev.text)
            texts.append(ev.text)
        return texts

    # ------------------------------------------------------------------ incoming
    def _for_us(self, msg: Any) -> bool:
        ts = getattr(msg, "target_system", 0)
        tc = getattr(msg, "target_component", 0)
        return ts in (0, self.conn.system_id) and tc in (0, self.conn.component_id)

    def _on_message(self, msg: Any) -> None:
        if not self.link_enabled:
            return
        name = msg.get_type()
        if self.signing_enabled and not msg.get_signed() and name != "SETUP_SIGNING":
            return  # allowlisted or badly signed: seen by the link, acted on by nobody
        if name == "HEARTBEAT":
            if msg.type == self.module.MAV_TYPE_GCS:
                self.fs.on_gcs_heartbeat(self.now_us())
        elif name == "COMMAND_LONG":
            if self._for_us(msg):
                self._on_command(msg)
        elif name == "PARAM_REQUEST_LIST":
            if self._for_us(msg):
                for d in self._defs:
                    self._send_param(d.name)
        elif name == "PARAM_REQUEST_READ":
            if self._for_us(msg):
                self._on_param_read(msg)
        elif name == "PARAM_SET":
            if self._for_us(msg):
                self._on_param_set(msg)
        elif name == "VTVL_SETPOINT":
            if msg.target_system == self.conn.system_id:
                self._on_setpoint_message(msg)
        elif name == "SETUP_SIGNING":
            if self._for_us(msg):
                self._on_setup_signing(msg)

    # ------------------------------------------------------------------ signing
    @property
    def signing_enabled(self) -> bool:
        return self.mav.signing.secret_key is not None

    def _on_setup_signing(self, msg: Any) -> None:
        """Provision (or, with an all-zero key, remove) the signing key: USB and disarmed
        only; a refusal says why in a STATUSTEXT (the firmware's wording)."""
        if self.link_kind != "usb":
            self.status(4, "signing setup refused: USB only")
            return
        if self.fs.state.armed:
            self.status(4, "signing setup refused: disarm first")
            return
        severity, text = self.signing.setup(bytes(msg.secret_key), int(msg.initial_timestamp))
        self.status(severity, text)

    def save_signing(self) -> None:
        """Store a timestamp bound covering the current timestamp (a clean shutdown; the
        bound is stored ahead of use all along, so a power loss needs no save)."""
        self.signing.flush()

    def _on_command(self, msg: Any) -> None:
        self.commands_handled += 1
        handler = self._handlers.get(msg.command)
        m = self.module
        if handler is None:
            result, reason = m.MAV_RESULT_UNSUPPORTED, f"command {msg.command} unsupported"
        else:
            refusal = envelope.check_command(msg.command, _command_params(msg))
            if refusal is None:
                result, reason = handler(msg)
            else:
                result = m.MAV_RESULT_UNSUPPORTED if refusal.unsupported \
                    else m.MAV_RESULT_DENIED
                reason = f"command {msg.command} refused: {refusal.reason}"
        emitted = self.flush_events()
        if result != m.MAV_RESULT_ACCEPTED and reason and reason not in emitted:
            self.refuse(reason)  # MAV_SEVERITY_WARNING: the human reason for the refusal
        self.send(self.mav.command_ack_encode(msg.command, result, 0, 0,
                                              msg.get_srcSystem(), msg.get_srcComponent()))

    def _result(self, ok: bool, reason: str, refused=None) -> tuple[int, str]:
        m = self.module
        return (m.MAV_RESULT_ACCEPTED if ok else (refused or m.MAV_RESULT_DENIED), reason)

    def _cmd_arm_disarm(self, msg: Any) -> tuple[int, str]:
        if msg.param1 == 1.0:
            # issue 9: LOG_REQUIRED refuses arming before the flight software is asked
            refusal = self.onboard_log.arm_refusal() if self.onboard_log is not None else ""
            if refusal and not self.fs.state.armed:
                return self._result(False, "arming refused: " + refusal,
                                    self.module.MAV_RESULT_TEMPORARILY_REJECTED)
            ok, reason = self.fs.arm()
            return self._result(ok, reason, self.module.MAV_RESULT_TEMPORARILY_REJECTED)
        if msg.param2 == FORCE_DISARM_MAGIC:   # NaN (MAVSDK's unused) is a normal disarm
            self.fs.kill("kill commanded by the ground station")
            ok, reason = self.fs.disarm(force=True)
            return self._result(ok, reason)
        ok, reason = self.fs.disarm(force=False)
        return self._result(ok, reason)

    def _cmd_set_mode(self, msg: Any) -> tuple[int, str]:
        if not int(msg.param1) & self.module.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return self._result(False, "DO_SET_MODE needs param1 = CUSTOM_MODE_ENABLED")
        ok, reason = self.fs.set_mode(int(msg.param2))
        return self._result(ok, reason)

    def _cmd_calibrate(self, msg: Any) -> tuple[int, str]:
        gyro, level = msg.param1 == 1.0, msg.param5 == 2.0
        ok, reason = self.fs.calibrate(gyro=gyro, level=level)
        return self._result(ok, reason, self.module.MAV_RESULT_TEMPORARILY_REJECTED)

    def _cmd_message_interval(self, msg: Any) -> tuple[int, str]:
        ok, reason = self.rates.set_interval(int(msg.param1), msg.param2)
        return self._result(ok, reason)

    def _cmd_setpoint(self, msg: Any) -> tuple[int, str]:
        """param1 mask, 2-4 roll/pitch/yaw, 5-6 east/north, 7 altitude or throttle; only
        the fields the mask selects are read (the others may be NaN)."""
        mask = int(msg.param1)
        if mask & SetpointMask.ALTITUDE and mask & SetpointMask.THROTTLE:
            return self._result(False, "setpoint refused: altitude and throttle are exclusive")
        if mask & SetpointMask.ATTITUDE_QUAT:
            return self._result(False, "setpoint refused: the command carries no quaternion "
                                "(use ATTITUDE_EULER)")
        throttle = msg.param7 if mask & SetpointMask.THROTTLE else 0.0
        alt = msg.param7 if mask & SetpointMask.ALTITUDE else 0.0
        # the angles go in raw: q is built from them only once they passed the envelope
        sp = Setpoint(roll_rad=msg.param2, pitch_rad=msg.param3, yaw_rad=msg.param4,
                      alt_m=alt, east_m=msg.param5, north_m=msg.param6, throttle=throttle,
                      mask=mask)
        refusal = _check_setpoint(sp, self.fs.params)
        if refusal is not None:
            return self._result(False, "setpoint refused: " + refusal.reason)
        self.fs.set_setpoint(sp)
        return self._result(True, "")

    def _on_setpoint_message(self, msg: Any) -> None:
        """VTVL_SETPOINT (streamed, not acknowledged): refused with a STATUSTEXT only."""
        sp = _setpoint_from_msg(msg)
        refusal = _check_setpoint(sp, self.fs.params)
        if refusal is not None:
            self.refuse("setpoint refused: " + refusal.reason)
            return
        self.fs.set_setpoint(sp)

    def _cmd_mirror_mode(self, msg: Any) -> tuple[int, str]:
        mode = int(msg.param1)
        imu_id = self.module.MAVLINK_MSG_ID_HIGHRES_IMU
        if mode == _MIRROR_OFF:
            return self._result(*self.rates.set_interval(imu_id, -1))
        if mode == _MIRROR_LOSSLESS:
            return self._result(*self.rates.set_interval(imu_id, 0))
        refusal = envelope.check_mirror_rate(msg.param2)
        if refusal is not None:
            return self._result(False, "mirror mode 2 refused: " + refusal.reason)
        return self._result(*self.rates.set_interval(imu_id, 1e6 / msg.param2))

    # ------------------------------------------------------------------ parameters
    def _send_param(self, name: str) -> None:
        d = self._defs[self._wire_index[name]]
        m = self.module
        value = float(self.fs.params[name])
        ptype = m.MAV_PARAM_TYPE_INT32 if d.type == "int" else m.MAV_PARAM_TYPE_REAL32
        # integer parameters are C-cast encoded into the float field (dialect convention)
        self.send(self.mav.param_value_encode(name.encode(), value, ptype, len(self._defs),
                                              self._wire_index[name]))

    def _on_param_read(self, msg: Any) -> None:
        if msg.param_index >= 0:
            if msg.param_index < len(self._defs):
                self._send_param(self._defs[msg.param_index].name)
            return
        name = _param_name(msg.param_id)
        if name in self._wire_index:
            self._send_param(name)
        else:
            self.refuse(f"unknown parameter {name!r}")

    def _on_param_set(self, msg: Any) -> None:
        name = _param_name(msg.param_id)
        ok, reason, _ = self.fs.set_param(name, msg.param_value)
        self.flush_events()   # e.g. a direction change's warning to re-confirm
        if not ok:
            self.refuse(f"param refused: {reason}")
        if name in self._wire_index:
            self._send_param(name)  # echo what is held now: the new value, or the old one

    # ------------------------------------------------------------------ telemetry
    def telemetry(self, now_us: int, imu: ImuSample | None, tof: TofSample | None,
                  gnss: GnssSample | None, power: PowerSample | None) -> None:
        """Send what is due after a fast-loop step at ``now_us``.

        With an on-board log attached (issue 9) the log first gets every stream at its
        own rate table (``onboard_log.rates``), independent of the link's.
        """
        log = self.onboard_log
        if not self.link_enabled:
            if log is None:
                self.fs.pop_events()
                return
            self.flush_events()   # into the on-board log only (the link is down)
            self._telemetry(now_us, imu, tof, gnss, power, log.rates, self._log_record)
            return
        with self.conn.batched():  # one datagram per step, not one per message
            self.flush_events()
            if log is not None:
                self._telemetry(now_us, imu, tof, gnss, power, log.rates, self._log_record)
            self._telemetry(now_us, imu, tof, gnss, power, self.rates, self._link_send)

    def _telemetry(self, now_us: int, imu: ImuSample | None, tof: TofSample | None,
                   gnss: GnssSample | None, power: PowerSample | None,
                   r: TelemetryRates, send: Callable[[Any], None]) -> None:
        """Build what ``r`` says is due and hand each to ``send`` (a codec dataclass, or
        the MAVLink message where it is decorated after encoding)."""
        st = self.fs.state
        if imu is not None and r.due("HIGHRES_IMU", now_us):
            send(codec.Imu(imu.time_us, imu.accel_m_s2, imu.gyro_rad_s,
                                fields_updated=0x3F))
        if tof is not None and r.due("VTVL_TOF", now_us):
            send(codec.TofRange(tof.time_us, tof.range_m, tof.valid))
        if gnss is not None and r.due("GPS_RAW_INT", now_us):
            send(codec.Gnss(gnss.time_us, 3 if gnss.fix else 0, gnss.lat_deg,
                                 gnss.lon_deg, 0.0))
        if power is not None and r.due("VTVL_POWER", now_us):
            send(codec.Power(power.time_us, power.voltage_v, power.current_a))
        if r.due("VTVL_STATE", now_us):
            send(codec.VehicleState(now_us, st.pos_enu_m, st.vel_enu_m_s, st.q,
                                         st.rates_body_rad_s, st.tilt_rad,
                                         int(st.estimator_flags), int(st.failsafe_flags),
                                         int(st.mode), st.armed))
        if r.due("VTVL_ACTUATORS", now_us):
            a = st.actuators
            p = a.pwm
            send(codec.Actuators(now_us, a.gimbal_pitch_rad, a.gimbal_yaw_rad,
                                      a.main_throttle, a.roll_left_throttle,
                                      a.roll_right_throttle, round(p.tvc_pitch_us),
                                      round(p.tvc_yaw_us), round(p.main_us),
                                      round(p.roll_left_us), round(p.roll_right_us),
                                      int(st.saturation)))
        if r.due("VTVL_CONTROLLER", now_us):
            for axis, loop, info in st.controller_records():
                send(codec.ControllerRecord(now_us, int(axis), int(loop), info.setpoint,
                                                 info.measurement, info.error, info.p,
                                                 info.i, info.d, info.ff, info.output,
                                                 bool(info.saturated)))
        if r.due("VTVL_SETPOINT", now_us):
            sp = st.setpoint
            send(codec.Setpoint(int(sp.mask), st.q_sp, sp.roll_rad, sp.pitch_rad,
                                     sp.yaw_rad, sp.alt_m, sp.east_m, sp.north_m,
                                     sp.throttle, target_system=0, target_component=0))
        boot_ms = now_us // 1000
        if r.due("ATTITUDE_QUATERNION", now_us):
            send(codec.Attitude(boot_ms, st.q, st.rates_body_rad_s))
        if r.due("LOCAL_POSITION_NED", now_us):
            send(codec.LocalPosition(boot_ms, st.pos_enu_m, st.vel_enu_m_s))
        if r.due("SERVO_OUTPUT_RAW", now_us):
            p = st.actuators.pwm
            send(codec.ServoOutputs(now_us, 0, tuple(round(x) for x in (
                p.main_us, p.tvc_pitch_us, p.tvc_yaw_us, p.roll_left_us, p.roll_right_us))))
        v = st.battery_v
        if v is not None:
            if r.due("SYS_STATUS", now_us):
                sys_status = codec.encode(self.mav, codec.Battery("SYS_STATUS", v))
                if self.onboard_log is not None:  # issue 9: MAV_SYS_STATUS_LOGGING bits
                    self.onboard_log.decorate(sys_status)
                send(sys_status)
            if r.due("BATTERY_STATUS", now_us):
                send(codec.Battery("BATTERY_STATUS", v))


def _param_name(raw: Any) -> str:
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", "replace")
    return raw.split("\x00", 1)[0]


def _command_params(msg: Any) -> tuple[float, ...]:
    return (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6,
            msg.param7)


def _check_setpoint(sp: Setpoint, params: Any) -> envelope.Refusal | None:
    return envelope.check_setpoint(int(sp.mask), sp.q, sp.roll_rad, sp.pitch_rad, sp.yaw_rad,
                                   sp.alt_m, sp.east_m, sp.north_m, sp.throttle, params)


def _setpoint_from_msg(msg: Any) -> Setpoint:
    return Setpoint(q=tuple(msg.q), alt_m=msg.alt, east_m=msg.east, north_m=msg.north,
                    throttle=msg.throttle, roll_rad=msg.roll, pitch_rad=msg.pitch,
                    yaw_rad=msg.yaw, mask=int(msg.mask))


def quantize_imu(s: ImuSample, now_us: int) -> ImuSample:
    """The sample as the wire carries it (float32, stamped with the step time)."""
    g0, g1, g2, a0, a1, a2 = _F32X6.unpack(_F32X6.pack(*s.gyro_rad_s, *s.accel_m_s2))
    return ImuSample(now_us, (g0, g1, g2), (a0, a1, a2))


def quantize_tof(s: TofSample, now_us: int) -> TofSample:
    return TofSample(now_us, _f32(s.range_m), bool(s.valid))


def quantize_gnss(s: GnssSample, now_us: int) -> GnssSample:
    return GnssSample(now_us, round(s.lat_deg * 1e7) / 1e7, round(s.lon_deg * 1e7) / 1e7,
                      bool(s.fix))


def quantize_power(s: PowerSample, now_us: int) -> PowerSample:
    return PowerSample(now_us, _f32(s.voltage_v), _f32(s.current_a))
