"""Shared pieces of the reliability tests: a vehicle-side responder and a poll pump.

The responder is a real :class:`Connection` (system 1, component 1) polled by its own
thread, standing in for the vehicle where the matrix row needs no flight: it answers
COMMAND_LONG (arm/disarm with a real state, anything else accepted), the parameter
protocol from a small store (refusing values a predicate rejects, keeping and echoing the
old value), and streams VTVL_TOF telemetry with a counter, remembering what it sent so a
test can tell delivered data from phantom data. No mocks; traffic stays on loopback or in
pty pairs.
"""

from __future__ import annotations

import struct
import threading
import time
from collections.abc import Callable
from typing import Any

from groundstation import dialect
from groundstation.link.commands import MAV_CMD_COMPONENT_ARM_DISARM, MavResult
from groundstation.link.connection import Connection
from groundstation.link.params import MAV_PARAM_TYPE_REAL32

mod = dialect.load()
_F32 = struct.Struct("<f")


def f32(x: float) -> float:
    return _F32.unpack(_F32.pack(x))[0]


class Responder:
    """A vehicle stand-in on ``url`` (default a UDP listener on a free port).

    Attributes
    ----------
    received:
        (command, confirmation, params) of every COMMAND_LONG that arrived intact.
    executed:
        (command, params) of every command that changed the vehicle's state (arming
        when disarmed, disarming when armed, any other command).
    params:
        name -> [value, type] store; ``refuse(name, value)`` True keeps the old value.
    tof_sent:
        (time_usec, distance_m) of every VTVL_TOF sent.
    """

    def __init__(self, url: str = "udpin:127.0.0.1:0", *, signing: Any = None,
                 telemetry_hz: float = 0.0, heartbeat_hz: float = 0.0,
                 handler: Callable[[Responder, Any], None] | None = None,
                 refuse: Callable[[str, float], bool] = lambda name, value: False) -> None:
        self.conn = Connection(url, system_id=1, component_id=1, gcs_heartbeat=False,
                               heartbeat_hz=heartbeat_hz, signing=signing)
        if heartbeat_hz:
            self.conn.set_heartbeat(lambda: self.conn.mav.heartbeat_encode(
                mod.MAV_TYPE_ROCKET, mod.MAV_AUTOPILOT_GENERIC, 0, 0, mod.MAV_STATE_ACTIVE))
        self.handler = handler
        self.refuse = refuse
        self.armed = False
        self.received: list[tuple[int, int, tuple[float, ...]]] = []
        self.executed: list[tuple[int, tuple[float, ...]]] = []
        self.params: dict[str, list[Any]] = {}
        self.param_sets: list[tuple[str, float]] = []
        self.tof_sent: list[tuple[int, float]] = []
        self.telemetry_hz = telemetry_hz
        self.errors: list[BaseException] = []
        self._next_tof_s = time.monotonic()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True, name="responder")
        self._thread.start()

    @property
    def port(self) -> int:
        return self.conn.local_address[1]

    @property
    def address(self) -> tuple[str, int]:
        return tuple(self.conn.local_address)

    def add_param(self, name: str, value: float, ptype: int = MAV_PARAM_TYPE_REAL32) -> None:
        self.params[name] = [f32(value), ptype]

    def ack(self, msg: Any, result: int, progress: int = 0) -> None:
        self.conn.send(self.conn.mav.command_ack_encode(msg.command, result, progress, 0,
                                                        msg.get_srcSystem(),
                                                        msg.get_srcComponent()))

    # -- the vehicle loop ----------------------------------------------------------------
    def _run(self) -> None:
        try:
            while not self._stop.is_set():
                for msg in self.conn.poll(0.003):
                    kind = msg.get_type()
                    if kind == "COMMAND_LONG":
                        self._on_command(msg)
                    elif kind == "PARAM_SET":
                        self._on_param_set(msg)
                    elif kind == "PARAM_REQUEST_READ":
                        name = msg.param_id
                        if name in self.params:
                            self._send_param(name)
                self._stream()
        except BaseException as exc:  # noqa: BLE001 - reported by close()
            self.errors.append(exc)

    def _stream(self) -> None:
        if self.telemetry_hz <= 0:
            return
        now = time.monotonic()
        if now < self._next_tof_s:
            return
        self._next_tof_s = max(self._next_tof_s + 1.0 / self.telemetry_hz, now)
        n = len(self.tof_sent) + 1
        dist = f32(0.001 * n)
        # recorded before it is sent: a receiver may check it against tof_sent at once
        self.tof_sent.append((n, dist))
        self.conn.send(self.conn.mav.vtvl_tof_encode(n, dist, 1))

    def _on_command(self, msg: Any) -> None:
        params = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6,
                  msg.param7)
        self.received.append((msg.command, msg.confirmation, params))
        if self.handler is not None:
            self.handler(self, msg)
            return
        if msg.command == MAV_CMD_COMPONENT_ARM_DISARM:
            want = msg.param1 == 1.0
            if want != self.armed:  # a repeated arm (or disarm) changes nothing
                self.armed = want
                self.executed.append((msg.command, params))
        else:
            self.executed.append((msg.command, params))
        self.ack(msg, MavResult.ACCEPTED)

    def _on_param_set(self, msg: Any) -> None:
        name = msg.param_id
        self.param_sets.append((name, msg.param_value))
        if name not in self.params:
            return
        if not self.refuse(name, msg.param_value):
            self.params[name][0] = f32(msg.param_value)
        self._send_param(name)

    def _send_param(self, name: str) -> None:
        value, ptype = self.params[name]
        index = list(self.params).index(name)
        self.conn.send(self.conn.mav.param_value_encode(name.encode(), value, ptype,
                                                        len(self.params), index))

    def close(self) -> None:
        self._stop.set()
        self._thread.join(3.0)
        self.conn.close()
        if self.errors:
            raise self.errors[0]


def pump(conns: list[Any], until: Callable[[], bool], timeout_s: float = 3.0,
         slice_s: float = 0.005) -> bool:
    """Poll every connection until ``until()`` holds or ``timeout_s`` of wall time passes."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        for c in conns:
            c.poll(slice_s)
        if until():
            return True
    return until()


def tof_keys(msgs: list[Any]) -> list[tuple[int, float]]:
    """(time_usec, distance_m) of the VTVL_TOF messages in ``msgs``."""
    return [(m.time_usec, m.range) for m in msgs if m.get_type() == "VTVL_TOF"]


class Sink:
    """A file-like that collects what a generated MAVLink object packs."""

    def __init__(self) -> None:
        self.frames: list[bytes] = []

    def write(self, b: bytes) -> None:
        self.frames.append(bytes(b))


def encoder(system_id: int = 1, component_id: int = 1, *, key: bytes | None = None,
            timestamp: int | None = None) -> Any:
    """A packing-only MAVLink object (``.file.frames`` gets each frame ``send`` packs)."""
    from groundstation.link.signing import signing_timestamp_now

    mav = mod.MAVLink(Sink(), srcSystem=system_id, srcComponent=component_id,
                      use_native=False)
    if key is not None:
        mav.signing.secret_key = key
        mav.signing.sign_outgoing = True
        mav.signing.timestamp = signing_timestamp_now() if timestamp is None else timestamp
    return mav


def pack(mav: Any, msg: Any, mavlink1: bool = False) -> bytes:
    """Pack ``msg`` (as MAVLink 1 when ``mavlink1``) and return the frame."""
    mav.send(msg, force_mavlink1=mavlink1)
    return mav.file.frames[-1]
