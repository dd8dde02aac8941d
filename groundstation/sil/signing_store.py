"""The vehicle's signing key and timestamp bound, persisted like the firmware's EEPROM record.

MAVLink 2 signing (https://mavlink.io/en/guide/message_signing.html): the vehicle must
never reuse a timestamp after a reboot, nor accept a packet it accepted before one. The
record holds the key and a timestamp *bound*: no timestamp the vehicle has accepted or
sent is above it (:class:`groundstation.link.signing.TimestampBound` gives the argument).
The key arrives in SETUP_SIGNING over USB while disarmed; an all-zero key turns signing
off. The file is written atomically with mode 0600; it is the only place the key is kept
(never in a tlog).

:class:`VehicleSigning` is the vehicle's side: it loads the record at boot, installs the
key and the bound on the vehicle's connection, and handles SETUP_SIGNING's key.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from groundstation.link.signing import (
    KEY_LEN_BYTES,
    LINK_USB,
    TICKS_PER_S,
    UNSIGNED_ALLOWLIST,
    SigningConfig,
    TimestampBound,
    signing_timestamp_now,
)

#: each save puts the bound this far ahead of the newest timestamp [10 us ticks]: the
#: record is rewritten about once per 10 s while signing is on
BOUND_MARGIN_TICKS = 10 * TICKS_PER_S

#: severities of the STATUSTEXT answers (MAV_SEVERITY)
_NOTICE, _ERROR = 5, 3


@dataclass
class SigningRecord:
    """The key and the timestamp bound (10 us ticks since 2015)."""

    key: bytes
    timestamp: int


class SigningStore:
    """Key + timestamp bound in ``path`` (JSON, hex key)."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)

    def load(self) -> SigningRecord | None:
        try:
            data = json.loads(self.path.read_text())
            key = bytes.fromhex(data["key"])
            ts = int(data["timestamp"])
        except FileNotFoundError:
            return None
        except (OSError, ValueError, KeyError, TypeError):
            return None  # an unreadable record means "not provisioned", never a crash
        if len(key) != KEY_LEN_BYTES:
            return None
        return SigningRecord(key, ts)

    def save(self, record: SigningRecord | None) -> None:
        if record is None:
            self.path.unlink(missing_ok=True)
            return
        self.path.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.path.with_suffix(".tmp")
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        with os.fdopen(fd, "w") as f:
            json.dump({"key": record.key.hex(), "timestamp": int(record.timestamp)}, f)
            f.flush()
            os.fsync(f.fileno())   # on the disk before the vehicle acts past the old bound
        os.replace(tmp, self.path)


class VehicleSigning:
    """The vehicle's signing state on its connection ``conn``.

    At boot a stored record turns signing on: the stored bound becomes the floor (no
    packet at or below it is accepted from a stream not heard since) and the vehicle's
    timestamp restarts above it and the wall clock. ``link_kind`` ``"usb"`` also lets an
    unsigned SETUP_SIGNING through (the way back for a lost key, as on the firmware);
    whether it is acted on is the protocol's decision (USB and disarmed only).

    Parameters
    ----------
    conn : the vehicle's :class:`~groundstation.link.connection.Connection`.
    store : where the record persists (None: nowhere, signing lasts until the process ends).
    link_kind : ``"usb"`` or ``"radio"``.
    """

    def __init__(self, conn: Any, store: SigningStore | None, link_kind: str) -> None:
        self.conn = conn
        self.store = store
        self.link_kind = link_kind
        self.bound: TimestampBound | None = None
        self._stored_bound = 0   # kept when signing is turned off (the next key starts above)
        record = store.load() if store is not None else None
        if record is not None:
            self._boot(record)

    @property
    def enabled(self) -> bool:
        return self.conn.mav.signing.secret_key is not None

    def setup(self, key: bytes, initial_timestamp: int) -> tuple[int, str]:
        """SETUP_SIGNING's key (the caller checked the link and the arming state):
        install it, or with an all-zero key turn signing off. Returns the STATUSTEXT
        (severity, text) to answer with; when the store cannot be written nothing
        changes (as on the firmware)."""
        if not any(key):
            if self.store is not None:
                try:
                    self.store.save(None)
                except OSError:
                    return _ERROR, "signing setup failed: storage write"
            self._stored_bound = self._last_bound
            self.conn.mav.timestamp_bound = None
            self.conn.setup_signing(None)
            self.bound = None
            return _NOTICE, "signing disabled"
        # a packet from before this setup, under any key, is at or below the bound
        floor = self._last_bound
        bound = self._new_bound(bytes(key), floor)
        start = max(int(initial_timestamp), floor + 1, signing_timestamp_now())
        if not bound.cover(start):
            return _ERROR, "signing setup failed: storage write"
        self._activate(bytes(key), bound, start)
        return _NOTICE, "signing enabled"

    def flush(self) -> None:
        """Store a bound covering the current timestamp (a clean shutdown)."""
        if self.bound is not None and self.enabled:
            self.bound.cover(int(self.conn.mav.signing.timestamp))

    @property
    def _last_bound(self) -> int:
        """The newest bound stored in this process (0: none yet)."""
        return self._stored_bound if self.bound is None else self.bound.bound

    def _boot(self, record: SigningRecord) -> None:
        """Signing on from a stored record: its bound is the floor. If the new bound
        cannot be stored, signing is still on and every frame past the old bound is
        dropped until the store works again (TimestampBound)."""
        bound = self._new_bound(record.key, record.timestamp)
        start = max(record.timestamp + 1, signing_timestamp_now())
        bound.cover(start)
        self._activate(record.key, bound, start)

    def _new_bound(self, key: bytes, floor: int) -> TimestampBound:
        return TimestampBound(floor=floor, bound=floor, persist=self._persister(key),
                              margin_ticks=BOUND_MARGIN_TICKS)

    def _activate(self, key: bytes, bound: TimestampBound, start: int) -> None:
        """Sign with ``key`` from ``start`` on, within ``bound``."""
        allow = UNSIGNED_ALLOWLIST | {"SETUP_SIGNING"} if self.link_kind == LINK_USB \
            else UNSIGNED_ALLOWLIST
        self.conn.setup_signing(SigningConfig(key, allow_unsigned=frozenset(allow),
                                              initial_timestamp=start))
        self.conn.mav.timestamp_bound = bound
        self.bound = bound

    def _persister(self, key: bytes) -> Any:
        """``persist(bound) -> bool`` writing the record (always True without a store)."""
        store = self.store

        def persist(new_bound: int) -> bool:
            if store is None:
                return True
            try:
                store.save(SigningRecord(key, new_bound))
            except OSError:
                return False
            return True

        return persist
