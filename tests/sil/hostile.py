"""Hostile and malformed inputs every vehicle (the SIL vehicle and the firmware SITL)
must refuse with a reason and survive: one list, checked against both.

Each command probe is (what, MAV_CMD, param1..7, the COMMAND_ACK result expected). The
setpoint-message probes are VTVL_SETPOINT fields (mask, q, roll, pitch, yaw, alt, east,
north, throttle) that must leave the active setpoint as it was.
"""

from __future__ import annotations

import math
import time

from groundstation.gnc_mirror.enums import SetpointMask
from groundstation.link.commands import MavResult

NAN, INF = math.nan, math.inf
ACCEPTED, DENIED, UNSUPPORTED = MavResult.ACCEPTED, MavResult.DENIED, MavResult.UNSUPPORTED
EULER, QUAT = int(SetpointMask.ATTITUDE_EULER), int(SetpointMask.ATTITUDE_QUAT)
ALT = int(SetpointMask.ALTITUDE)


def _p(*v: float) -> tuple[float, ...]:
    return tuple(float(x) for x in v) + (0.0,) * (7 - len(v))


COMMAND_PROBES: list[tuple[str, int, tuple[float, ...], int]] = [
    # MAVSDK's action.disarm(): unused params NaN. A normal disarm, never a kill.
    ("disarm, params 2-7 NaN", 400, _p(0, NAN, NAN, NAN, NAN, NAN, NAN), ACCEPTED),
    ("arm with param1 NaN", 400, _p(NAN), DENIED),
    ("arm with param1 0.7", 400, _p(0.7), DENIED),
    ("set mode, base mode NaN", 176, _p(NAN, 3), DENIED),
    ("set mode, custom mode NaN", 176, _p(1, NAN), DENIED),
    ("set mode, custom mode inf", 176, _p(1, INF), DENIED),
    ("set mode, custom mode 1e38", 176, _p(1, 1e38), DENIED),
    ("set mode, custom mode 200", 176, _p(1, 200), DENIED),
    ("calibration, gyro NaN", 241, _p(NAN), DENIED),
    ("calibration, accelerometer NaN", 241, _p(0, 0, 0, 0, NAN), DENIED),
    ("calibration, magnetometer", 241, _p(0, 1), UNSUPPORTED),
    ("message interval, id NaN", 511, _p(NAN, 1000), DENIED),
    ("message interval, interval NaN", 511, _p(30, NAN), DENIED),
    ("message interval, interval -inf", 511, _p(30, -INF), DENIED),
    ("setpoint, mask NaN", 44500, _p(NAN), DENIED),
    ("setpoint, mask 1e9", 44500, _p(1e9), DENIED),
    ("setpoint, pitch 1e30", 44500, _p(EULER, 0, 1e30, 0), DENIED),
    ("setpoint, pitch 1.5 rad", 44500, _p(EULER, 0, 1.5, 0), DENIED),
    ("setpoint, roll inf", 44500, _p(EULER, INF, 0, 0), DENIED),
    ("setpoint, altitude 1e38", 44500, _p(ALT, 0, 0, 0, 0, 0, 1e38), DENIED),
    ("setpoint, altitude -1e38", 44500, _p(ALT, 0, 0, 0, 0, 0, -1e38), DENIED),
    ("setpoint, altitude NaN", 44500, _p(ALT, 0, 0, 0, 0, 0, NAN), DENIED),
    ("mirror mode NaN", 44501, _p(NAN), DENIED),
    ("mirror mode 2, rate NaN", 44501, _p(2, NAN), DENIED),
    ("mirror mode 2, rate -5", 44501, _p(2, -5), DENIED),
]

Q_UP = (math.sqrt(0.5), 0.0, -math.sqrt(0.5), 0.0)

SETPOINT_PROBES: list[tuple[str, tuple]] = [
    ("roll +inf", (EULER, Q_UP, INF, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0)),
    ("roll NaN", (EULER, Q_UP, NAN, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0)),
    ("quaternion NaN", (QUAT, (NAN, NAN, NAN, NAN), 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0)),
    ("quaternion 1e38", (QUAT, (1e38, 1e38, 0.0, 0.0), 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0)),
    ("pitch 1.5 rad", (EULER, Q_UP, 0.0, 1.5, 0.0, 1.0, 0.0, 0.0, 0.0)),
    ("quaternion tilted 90 deg", (QUAT, (1.0, 0.0, 0.0, 0.0), 0.0, 0.0, 0.0, 1.0, 0, 0, 0)),
    ("altitude 1e38", (ALT, Q_UP, 0.0, 0.0, 0.0, 1e38, 0.0, 0.0, 0.0)),
    ("altitude -1e38", (ALT, Q_UP, 0.0, 0.0, 0.0, -1e38, 0.0, 0.0, 0.0)),
    ("position 1e38", (int(SetpointMask.POSITION), Q_UP, 0.0, 0.0, 0.0, 1.0, 1e38, 0, 0)),
    ("throttle NaN", (int(SetpointMask.THROTTLE), Q_UP, 0.0, 0.0, 0.0, 1.0, 0, 0, NAN)),
    ("unknown mask bits", (0xFF00, Q_UP, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0)),
]


def send_setpoint_message(conn, fields: tuple) -> None:
    mask, q, roll, pitch, yaw, alt, east, north, throttle = fields
    conn.mav.vtvl_setpoint_send(1, 1, mask, list(q), roll, pitch, yaw, alt, east, north,
                                throttle)


def send_command(conn, command: int, params: tuple[float, ...]) -> None:
    conn.mav.command_long_send(1, 1, command, 0, *params)


def wait_ack(conn, command: int, timeout_s: float = 3.0):
    """The vehicle's COMMAND_ACK for ``command`` (None: no answer), and the STATUSTEXTs
    that came with it (the firmware sends its reason just after the ACK: texts are
    collected for a moment after it)."""
    texts, ack, deadline = [], None, time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        for m in conn.poll(0.02):
            if m.get_srcSystem() != 1:
                continue
            if m.get_type() == "STATUSTEXT":
                texts.append(m.text)
            elif m.get_type() == "COMMAND_ACK" and m.command == command and ack is None:
                ack, deadline = m, min(deadline, time.monotonic() + 0.3)
    return ack, texts


def wait_heartbeat(conn, timeout_s: float = 5.0):
    """The vehicle's next HEARTBEAT (None: it is gone)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        for m in conn.poll(0.02):
            if m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 1:
                return m
    return None
