"""MAVLink 2 signing: a 32-byte key, signed output, unsigned input rejected.

Allowlist: with signing on, unsigned (or badly signed) messages are rejected except
:data:`UNSIGNED_ALLOWLIST` = HEARTBEAT and RADIO_STATUS, so a vehicle without the key
(or a radio's own status) is still seen, as the dialect's wire conventions say.

The replay guard: pymavlink 2.4.50's ``MAVLink.check_signature`` stores a stream's
timestamp *before* it verifies the hash, so one forged packet carrying a far-future
timestamp makes every later genuine packet of that stream "old" and rejected.
:func:`guarded_mavlink_class` subclasses the generated ``MAVLink`` so that a failed check
restores the stream timestamps it had before.

SETUP_SIGNING carries the key: the connection never passes it to frame hooks, so no
log records it.
"""

from __future__ import annotations

import functools
import hashlib
import time
from dataclasses import dataclass, field
from types import ModuleType
from typing import Any

KEY_LEN_BYTES = 32
UNSIGNED_ALLOWLIST = frozenset({"HEARTBEAT", "RADIO_STATUS"})
SIGNING_EPOCH_UNIX_S = 1420070400  # 2015-01-01T00:00:00Z, the signing timestamp epoch


def key_from_passphrase(passphrase: str) -> bytes:
    """SHA-256 of a passphrase: the 32-byte key MAVProxy's ``signing setup`` derives."""
    return hashlib.sha256(passphrase.encode()).digest()


def signing_timestamp_now() -> int:
    """Current signing timestamp: 10 us units since 2015-01-01 (MAVLink spec)."""
    return int((max(time.time(), SIGNING_EPOCH_UNIX_S) - SIGNING_EPOCH_UNIX_S) * 100_000)


@dataclass(frozen=True)
class SigningConfig:
    """How a connection signs and checks.

    Attributes
    ----------
    key:
        The 32-byte secret key.
    link_id:
        Our link ID in outgoing signatures (0-255).
    sign_outgoing:
        Sign what we send.
    allow_unsigned:
        Message names accepted without a valid signature.
    initial_timestamp:
        First outgoing timestamp in 10 us units since 2015; None means now.
    """

    key: bytes
    link_id: int = 0
    sign_outgoing: bool = True
    allow_unsigned: frozenset[str] = field(default=UNSIGNED_ALLOWLIST)
    initial_timestamp: int | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.key, bytes | bytearray) or len(self.key) != KEY_LEN_BYTES:
            raise ValueError(f"signing key must be {KEY_LEN_BYTES} bytes")
        if not 0 <= self.link_id <= 255:
            raise ValueError(f"link_id {self.link_id} out of range 0-255")

    def __repr__(self) -> str:  # never print the key
        return f"SigningConfig(key=<{len(self.key)} bytes>, link_id={self.link_id})"


@functools.cache
def guarded_mavlink_class(module: ModuleType) -> type:
    """The generated ``MAVLink`` class with the replay guard on ``check_signature``."""
    base = module.MAVLink

    class GuardedMAVLink(base):  # type: ignore[misc, valid-type]
        """``MAVLink`` whose failed signature checks leave the stream timestamps as they were."""

        def check_signature(self, msgbuf: bytearray, srcSystem: int, srcComponent: int) -> bool:
            saved = dict(self.signing.stream_timestamps)
            ok = base.check_signature(self, msgbuf, srcSystem, srcComponent)
            if not ok:
                self.signing.stream_timestamps.clear()
                self.signing.stream_timestamps.update(saved)
            return ok

    GuardedMAVLink.__module__ = base.__module__
    return GuardedMAVLink


def apply_signing(mav: Any, module: ModuleType, config: SigningConfig | None) -> None:
    """Turn signing on (``config``) or off (None) on a generated ``MAVLink`` object."""
    s = mav.signing
    if config is None:
        s.secret_key = None
        s.sign_outgoing = False
        s.allow_unsigned_callback = None
        s.link_id = 0
        return
    allowed_ids = frozenset(
        msg_id for msg_id, cls in module.mavlink_map.items() if cls.msgname in config.allow_unsigned
    )
    s.secret_key = bytes(config.key)
    s.sign_outgoing = config.sign_outgoing
    s.link_id = config.link_id
    s.timestamp = (
        signing_timestamp_now() if config.initial_timestamp is None else config.initial_timestamp
    )
    s.allow_unsigned_callback = lambda _mav, msg_id: msg_id in allowed_ids
