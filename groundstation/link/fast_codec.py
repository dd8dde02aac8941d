"""Lean MAVLink 2 framing for the hot paths, byte- and field-identical to pymavlink's.

Why: at ~1 kHz of telemetry the SIL vehicle and the ground station spend most of their
link time in pymavlink's generic ``MAVLink_message._pack`` (a header object, two CRC
objects, bytearray copies per frame) and ``MAVLink.decode`` (per-field Python loops for
the field order and arrays). ``bench/sim_rtf.py`` (b) measures the effect.

* :func:`pack_v2` replaces ``_pack`` for unsigned MAVLink 2 frames (the generated
  per-message ``pack`` still builds the payload); anything else -- signing on, MAVLink 1
  forced, no ``fastcrc`` -- goes to pymavlink's own ``_pack``.
* :class:`FastDecoder` decodes an unsigned MAVLink 2 frame of a known ID when the
  connection has no signing key; anything else goes to ``MAVLink.decode`` (signature
  checks, the allowlist callback, MAVLink 1, unknown IDs), so what is accepted and
  rejected never changes.

Both keep what pymavlink's objects carry (``_header``, ``_payload``, ``_crc``,
``_msgbuf``, ``_signed``), so callers cannot tell the difference;
``tests/link/test_fast_codec.py`` checks every message of the dialect against pymavlink.
"""

from __future__ import annotations

import operator
import struct
from collections.abc import Callable
from types import ModuleType
from typing import Any

try:  # pymavlink itself uses fastcrc when present (a declared dependency here)
    from fastcrc.crc16 import mcrf4xx as _fast_crc
except ImportError:  # pragma: no cover - exercised only without fastcrc
    _fast_crc = None  # type: ignore[assignment]
_mcrf4xx: Any = _fast_crc

STX_V2 = 0xFD
HEADER_V2 = 10
_HEADER = struct.Struct("<BBBBBBBHB")
_CRC = struct.Struct("<H")
_CRC_INIT = 0xFFFF


def crc_with_extra(frame_body: bytes | bytearray, crc_extra: int) -> int:
    """MAVLink's CRC-16/MCRF4XX over a frame without its STX, then CRC_EXTRA."""
    return _mcrf4xx(bytes((crc_extra,)), _mcrf4xx(bytes(frame_body), _CRC_INIT))


def install_fast_pack(module: ModuleType) -> None:
    """Make ``module.MAVLink_message._pack`` the lean path (idempotent)."""
    base = module.MAVLink_message
    if _mcrf4xx is None or getattr(base._pack, "_vtvl_fast", False):
        return
    slow_pack = base._pack
    base._pack_pymavlink = slow_pack   # kept for the byte-for-byte tests
    header_cls = module.MAVLink_header
    v2 = float(module.WIRE_PROTOCOL_VERSION) == 2.0

    def pack_v2(self: Any, mav: Any, crc_extra: int, payload: bytes,
                force_mavlink1: bool = False) -> bytes:
        if force_mavlink1 or not v2 or mav.signing.sign_outgoing:
            return slow_pack(self, mav, crc_extra, payload, force_mavlink1)
        # MAVLink 2 drops trailing zero bytes, keeping at least one
        trimmed = payload.rstrip(b"\x00") or payload[:1]
        mlen = len(trimmed)
        msg_id = self._header.msgId
        seq, sysid, compid = mav.seq, mav.srcSystem, mav.srcComponent
        self._payload = trimmed
        self._header = header_cls(msg_id, 0, 0, mlen, seq, sysid, compid)
        body = _HEADER.pack(STX_V2, mlen, 0, 0, seq, sysid, compid, msg_id & 0xFFFF,
                            msg_id >> 16) + trimmed
        crc = crc_with_extra(body[1:], crc_extra)
        self._crc = crc
        frame = body + _CRC.pack(crc)
        self._msgbuf = bytearray(frame)
        return frame

    pack_v2._vtvl_fast = True  # type: ignore[attr-defined]
    base._pack = pack_v2


def _field_builder(msgtype: Any) -> Callable[[tuple], list]:
    """Unpacked wire tuple -> constructor arguments (declaration order, arrays as lists,
    strings unterminated): what ``MAVLink.decode`` computes, precomputed per type."""
    order_map, len_map = msgtype.orders, msgtype.lengths
    if sum(len_map) == len(len_map):
        pick = operator.itemgetter(*order_map) if len(order_map) > 1 else None
        blank = msgtype.unpacker.unpack(bytes(msgtype.unpacker.size))
        string_at = [i for i, o in enumerate(order_map) if isinstance(blank[o], bytes)]

        def build(t: tuple) -> list:
            args = list(pick(t)) if pick is not None else [t[order_map[0]]]
            for i in string_at:
                args[i] = args[i].rstrip(b"\x00")
            return args
        return build
    spans = []
    for order in order_map:
        length = len_map[order]
        start = sum(len_map[:order])
        spans.append((start, length))

    def build_arrays(t: tuple) -> list:
        args: list = []
        for start, length in spans:
            field = t[start]
            if isinstance(field, bytes):
                args.append(field.rstrip(b"\x00"))
            elif length == 1:
                args.append(field)
            else:
                args.append(list(t[start:start + length]))
        return args
    return build_arrays


class FastDecoder:
    """``decode(frame)`` for one connection's generated ``MAVLink`` object ``mav``."""

    def __init__(self, mav: Any, module: ModuleType) -> None:
        self._mav = mav
        self._slow = mav.decode
        self._header_cls = module.MAVLink_header
        self._types: dict[int, tuple[type, Any, int, Callable[[tuple], list]]] = {
            msg_id: (cls, cls.unpacker, cls.crc_extra, _field_builder(cls))
            for msg_id, cls in module.mavlink_map.items()
        }
        self.enabled = _mcrf4xx is not None

    def decode(self, frame: bytearray) -> Any:
        """The message in ``frame`` (one whole frame), or pymavlink's exception."""
        if (not self.enabled or frame[0] != STX_V2 or frame[2] != 0
                or self._mav.signing.secret_key is not None):
            return self._slow(frame)
        msg_id = frame[7] | (frame[8] << 8) | (frame[9] << 16)
        entry = self._types.get(msg_id)
        mlen = frame[1]
        if entry is None or len(frame) != mlen + HEADER_V2 + 2:
            return self._slow(frame)   # unknown ID or bad length: pymavlink's answer
        cls, unpacker, crc_extra, build = entry
        end = HEADER_V2 + mlen
        crc = frame[end] | (frame[end + 1] << 8)
        if crc != crc_with_extra(frame[1:end], crc_extra):
            return self._slow(frame)   # raises the invalid-CRC MAVError
        payload = bytes(frame[HEADER_V2:end])
        size = unpacker.size
        if mlen < size:
            payload += bytes(size - mlen)
        elif mlen > size:
            payload = payload[:size]
        try:
            m = cls(*build(unpacker.unpack(payload)))
        except Exception:  # noqa: BLE001 - pymavlink's own MAVError, from its decode
            return self._slow(frame)
        m._signed = False
        m._msgbuf = frame
        m._payload = frame[6:end]
        m._crc = crc
        m._header = self._header_cls(msg_id, 0, frame[3], mlen, frame[4], frame[5], frame[6])
        return m


__all__ = ["FastDecoder", "crc_with_extra", "install_fast_pack"]
