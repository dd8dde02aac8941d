"""Shared helpers for the link tests: frame builders and a poll pump (no mocks)."""

from __future__ import annotations

import os
import random
import socket
import time
import tty
from collections.abc import Callable, Iterable

from groundstation import dialect

mod = dialect.load()


class _Sink:
    def __init__(self) -> None:
        self.frames: list[bytes] = []

    def write(self, b: bytes) -> None:
        self.frames.append(bytes(b))


def encoder(system_id: int = 1, component_id: int = 1):
    """A generated MAVLink object whose ``send`` appends packed frames to ``.file.frames``."""
    return mod.MAVLink(_Sink(), srcSystem=system_id, srcComponent=component_id)


def sample_frames(n: int, seed: int = 0, system_id: int = 1, component_id: int = 1) -> list[bytes]:
    """``n`` frames of a telemetry mix with random field values and consecutive sequence numbers."""
    rng = random.Random(seed)
    mav = encoder(system_id, component_id)
    f = rng.uniform
    makers = [
        lambda: mav.heartbeat_encode(mod.MAV_TYPE_ROCKET, mod.MAV_AUTOPILOT_GENERIC, 1, 2, 4),
        lambda: mav.highres_imu_encode(
            rng.getrandbits(40),
            f(-1, 1),
            f(-1, 1),
            9.8,
            f(-1, 1),
            f(-1, 1),
            f(-1, 1),
            0.2,
            0.0,
            0.4,
            1013.0,
            0.1,
            12.0,
            25.0,
            0x1FFF,
            0,
        ),
        lambda: mav.vtvl_state_encode(
            rng.getrandbits(40),
            [f(-5, 5)] * 3,
            [f(-1, 1)] * 3,
            [0.7, f(-0.1, 0.1), -0.7, 0.01],
            [f(-1, 1)] * 3,
            0.1,
            3,
            0,
            2,
            1,
        ),
        lambda: mav.vtvl_controller_encode(
            rng.getrandbits(40), 1, 0, f(-1, 1), f(-1, 1), 0.1, 0.2, 0.3, 0.4, 0.0, 0.5, 0
        ),
        lambda: mav.attitude_quaternion_encode(
            rng.getrandbits(31),
            1.0,
            0.0,
            f(-0.1, 0.1),
            0.0,
            f(-1, 1),
            f(-1, 1),
            f(-1, 1),
            [0.0] * 4,
        ),
    ]
    for _ in range(n):
        mav.send(rng.choice(makers)())
    return mav.file.frames


def payload_key(msg) -> tuple:
    """Identity of a decoded message for comparisons (type and all field values)."""
    return (msg.get_type(), tuple(str(getattr(msg, f)) for f in msg.get_fieldnames()))


def decode_all(frames: Iterable[bytes]) -> list[tuple]:
    m = mod.MAVLink(None)
    return [payload_key(m.decode(bytearray(fr))) for fr in frames]


def pump(conns, until: Callable[[], bool], timeout_s: float = 3.0, slice_s: float = 0.005) -> bool:
    """Poll every connection until ``until()`` holds or ``timeout_s`` of wall time passes."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        for c in conns:
            c.poll(slice_s)
        if until():
            return True
    return until()


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def make_pty(link_path) -> tuple[int, int]:
    """A raw pty pair with ``link_path`` symlinked to the slave (a fake USB serial device)."""
    master, slave = os.openpty()
    tty.setraw(slave)
    if os.path.islink(link_path):
        os.unlink(link_path)
    os.symlink(os.ttyname(slave), link_path)
    return master, slave
