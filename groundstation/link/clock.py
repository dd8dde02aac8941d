"""The session clock: one time base for heartbeats, timeouts, retries and presence.

A live link runs on :class:`WallClock`; a simulated session that runs faster (or slower)
than real time drives a :class:`SimClock`, so that a 20x run does not see the link as lost
after 2 wall-clock seconds of 40 simulated ones.
"""

from __future__ import annotations

import threading
import time
from typing import Protocol


class Clock(Protocol):
    """What the link reads: a monotonic session time and a Unix time for log stamps."""

    def now_s(self) -> float:
        """Monotonic session time [s]."""
        ...

    def unix_time_us(self) -> int:
        """Unix time [us] to stamp log records with (tlog convention)."""
        ...


class WallClock:
    """Real time: ``time.monotonic`` for the session, ``time.time`` for log stamps."""

    def now_s(self) -> float:
        return time.monotonic()

    def unix_time_us(self) -> int:
        return time.time_ns() // 1000


class SimClock:
    """A clock set or advanced by a simulation (thread-safe).

    Parameters
    ----------
    start_s:
        Initial session time [s].
    unix_epoch_s:
        Unix time [s] that session time 0 maps to in log stamps; defaults to the wall
        time at construction, so a simulated log still carries plausible dates.
    """

    def __init__(self, start_s: float = 0.0, unix_epoch_s: float | None = None) -> None:
        self._now_s = float(start_s)
        self._unix_epoch_s = time.time() if unix_epoch_s is None else float(unix_epoch_s)
        self._lock = threading.Lock()

    def now_s(self) -> float:
        return self._now_s

    def unix_time_us(self) -> int:
        return int((self._unix_epoch_s + self._now_s) * 1e6)

    def set(self, t_s: float) -> None:
        """Set the session time [s]; it never goes backwards (a smaller value raises)."""
        with self._lock:
            if t_s < self._now_s:
                raise ValueError(f"SimClock cannot go backwards ({t_s} < {self._now_s})")
            self._now_s = float(t_s)

    def advance(self, dt_s: float) -> float:
        """Advance by ``dt_s`` >= 0 [s]; returns the new time."""
        if dt_s < 0:
            raise ValueError(f"SimClock cannot advance by a negative step ({dt_s})")
        with self._lock:
            self._now_s += dt_s
            return self._now_s
