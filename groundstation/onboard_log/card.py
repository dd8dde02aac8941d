"""A directory standing in for the vehicle's SD card (Teensy 4.1 built-in slot).

Layout on the card (the firmware keeps the same on its FAT/exFAT card)::

    /logs/LASTLOG.TXT      the last log number used, decimal (numbers are never reused,
                           even after a delete, so a half-downloaded file cannot be
                           confused with a newer one of the same name)
    /logs/00001.tlog       log 1 (the LOG_* id is the number), and so on

States (:class:`CardState`, also the value of NAMED_VALUE_INT ``LOG_STATE``):

* ``READY``: the card is there and writable;
* ``MISSING``: no card (the directory does not exist, or the vehicle has none);
* ``FULL``: the logs reached ``capacity_bytes`` (the stand-in's card size), or a write
  failed with ENOSPC;
* ``WRITE_ERROR``: any other failed write or open (I/O error, read-only card).

Tests inject a state with :meth:`SdCard.inject` (the stand-in for pulling the card or a
dying one); :meth:`SdCard.inject(None) <SdCard.inject>` clears it.
"""

from __future__ import annotations

import errno
import os
import re
import threading
from dataclasses import dataclass
from enum import IntEnum
from pathlib import Path

LOG_DIR = "logs"
LASTLOG = "LASTLOG.TXT"
LOG_NAME_RE = re.compile(r"^(\d{5})\.tlog$")


class CardState(IntEnum):
    READY = 0
    MISSING = 1
    FULL = 2
    WRITE_ERROR = 3


STATE_TEXT = {CardState.READY: "ready", CardState.MISSING: "card missing",
              CardState.FULL: "card full", CardState.WRITE_ERROR: "card write error"}


def log_name(number: int) -> str:
    return f"{number:05d}.tlog"


@dataclass(frozen=True, slots=True)
class LogFile:
    number: int
    name: str
    path: Path
    size: int
    mtime_s: float


class SdCard:
    """The card: a root directory (None: the vehicle has no card) and a capacity.

    Thread-safe: the logger's writer thread and the vehicle thread (FTP/LOG_* server)
    both use it.
    """

    def __init__(self, root: str | os.PathLike[str] | None,
                 capacity_bytes: int | None = None) -> None:
        self.root = Path(root) if root is not None else None
        self.capacity_bytes = capacity_bytes
        self._injected: CardState | None = None
        self._lock = threading.Lock()
        self.last_error = ""

    # -- state ---------------------------------------------------------------------------
    def inject(self, state: CardState | None) -> None:
        """Force a state (tests); None returns to the real one."""
        self._injected = state

    @property
    def injected(self) -> CardState | None:
        return self._injected

    def present(self) -> bool:
        return (self._injected != CardState.MISSING and self.root is not None
                and self.root.is_dir())

    def probe(self) -> CardState:
        """The card's state now (a directory check and a size sum; call it off the fast
        loop)."""
        if self._injected is not None:
            return self._injected
        if not self.present():
            return CardState.MISSING
        if self.capacity_bytes is not None and self.used_bytes() >= self.capacity_bytes:
            return CardState.FULL
        return CardState.READY

    def classify(self, exc: OSError) -> CardState:
        """The state a failed write puts the card in."""
        self.last_error = exc.strerror or str(exc)
        if exc.errno == errno.ENOSPC:
            return CardState.FULL
        if exc.errno in (errno.ENOENT, errno.ENODEV) and not self.present():
            return CardState.MISSING
        return CardState.WRITE_ERROR

    # -- space ---------------------------------------------------------------------------
    @property
    def log_dir(self) -> Path:
        if self.root is None:
            raise FileNotFoundError(errno.ENODEV, "no card")
        return self.root / LOG_DIR

    def used_bytes(self) -> int:
        return sum(f.size for f in self.list_logs())

    def room_bytes(self) -> int | None:
        """Bytes that may still be written (None: unbounded)."""
        if self.capacity_bytes is None:
            return None
        return max(0, self.capacity_bytes - self.used_bytes())

    # -- logs ----------------------------------------------------------------------------
    def list_logs(self) -> list[LogFile]:
        if not self.present():
            return []
        out = []
        try:
            entries = list(os.scandir(self.log_dir))
        except OSError:
            return []
        for e in entries:
            m = LOG_NAME_RE.match(e.name)
            if m and e.is_file():
                try:
                    st = e.stat()
                except OSError:
                    continue
                out.append(LogFile(int(m.group(1)), e.name, Path(e.path), st.st_size,
                                   st.st_mtime))
        return sorted(out, key=lambda f: f.number)

    def find(self, number: int) -> LogFile | None:
        for f in self.list_logs():
            if f.number == number:
                return f
        return None

    def next_log_path(self) -> tuple[int, Path]:
        """Reserve the next log number (LASTLOG.TXT + 1, and above any file present)."""
        with self._lock:
            d = self.log_dir
            d.mkdir(parents=True, exist_ok=True)
            last = 0
            try:
                last = int((d / LASTLOG).read_text().strip() or 0)
            except (OSError, ValueError):
                pass
            for f in self.list_logs():
                last = max(last, f.number)
            number = last + 1
            (d / LASTLOG).write_text(f"{number}\n")
            return number, d / log_name(number)

    def resolve(self, path: str) -> Path | None:
        """An FTP path (``/logs/00001.tlog``, relative to the card root) as a host path
        inside the card, or None when it escapes the root or there is no card."""
        if self.root is None:
            return None
        root = self.root.resolve()
        p = (root / path.lstrip("/")).resolve()
        if p != root and root not in p.parents:
            return None
        return p


__all__ = ["CardState", "LogFile", "SdCard", "STATE_TEXT", "LOG_DIR", "log_name"]
