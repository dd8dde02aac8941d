"""Lean MAVLink 2 framing for the hot paths, byte- and field-identical to pymavlink's.

Why: at ~1 kHz of telemetry the SIL vehicle and the ground station spend most of their
link time in pymavlink's generic ``MAVLink_message._pack`` (a header object, two CRC
objects, bytearray copies per frame) and ``MAVLink.decode`` (per-field Python loops for
the field order and arrays). ``bench/sim_rtf.py`` (b) measures the effect.

* :func:`pack_v2` replaces ``_pack`` for unsigned MAVLink 2 frames (the generated
  per-message ``pack`` still builds the payload); anything else -- signing on, MAVLink 1
  forced, no ``fastcrc`` -- goes to pymavlink's own ``_pack``.
* :class:`FrameWriter` packs an unsigned MAVLink 2 frame straight from a message's
  constructor arguments, with no message object at all (the vehicle's telemetry streams,
  :meth:`Connection.send_fields`).
* :class:`FastDecoder` decodes an unsigned MAVLink 2 frame of a known ID when the
  connection has no signing key; anything else goes to ``MAVLink.decode`` (signature
  checks, the allowlist callback, MAVLink 1, unknown IDs), so what is accepted and
  rejected never changes.

Both keep what pymavlink's objects carry (``_header``, ``_payload``, ``_crc``,
``_msgbuf``, ``_signed``), so callers cannot tell the difference;
``tests/link/test_fast_codec.py`` checks every message of the dialect against pymavlink.
"""

from __future__ import annotations

import inspect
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

# Bytes are joined with ``b"".join``, never ``+``: compiled by mypyc 1.15 (the pinned
# build, groundstation/native.py), ``a + b`` on bytes keeps a reference to ``a`` forever
# (its primitive takes ownership of the left operand and its fast path never releases
# it), so every intermediate of a concatenation leaked: ~200 bytes a frame, 0.2 MB per
# simulated second of the SIL vehicle's telemetry. tests/test_native.py checks.
STX_V2 = 0xFD
HEADER_V2 = 10
_HEADER = struct.Struct("<BBBBBBBHB")
_CRC = struct.Struct("<H")


def crc_with_extra(frame_body: bytes | bytearray, crc_extra_byte: bytes) -> int:
    """MAVLink's CRC-16/MCRF4XX over a frame without its STX, then its CRC_EXTRA byte (one
    call, one copy: the checksum's initial value is MCRF4XX's own 0xFFFF)."""
    return _mcrf4xx(b"".join((frame_body, crc_extra_byte)))


def build_message(mav: Any, name: str, args: tuple[Any, ...]) -> Any:
    """pymavlink's message ``name`` from its constructor arguments (``mav.<name>_encode``)."""
    return getattr(mav, f"{name.lower()}_encode")(*args)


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
        body = b"".join((_HEADER.pack(STX_V2, mlen, 0, 0, seq, sysid, compid,
                                      msg_id & 0xFFFF, msg_id >> 16), trimmed))
        crc = crc_with_extra(body[1:], bytes((crc_extra,)))
        self._crc = crc
        frame = b"".join((body, _CRC.pack(crc)))
        self._msgbuf = bytearray(frame)
        return frame

    pack_v2._vtvl_fast = True  # type: ignore[attr-defined]
    base._pack = pack_v2


class _WirePlan:
    """How one message type's constructor arguments become its wire payload."""

    def __init__(self, msgtype: Any) -> None:
        self.id_bytes: bytes = struct.pack("<I", msgtype.id)[:3]
        self.crc_extra_byte: bytes = bytes((msgtype.crc_extra,))
        self.packer: struct.Struct = msgtype.unpacker
        declared = list(msgtype.fieldnames)
        chars = {n for n, t in zip(declared, msgtype.fieldtypes, strict=True) if t == "char"}
        # wire order: (index of the constructor argument, array length or 0 for a scalar
        # or a char[] string, which packs as one item)
        self.slots: list[tuple[int, int]] = [
            (declared.index(n), 0 if n in chars else n_items)
            for n, n_items in zip(msgtype.ordered_fieldnames, msgtype.array_lengths,
                                  strict=True)]
        #: no arrays: the wire order is one itemgetter
        self.pick: Any = (operator.itemgetter(*(i for i, _ in self.slots))
                          if len(self.slots) > 1 and all(n == 0 for _, n in self.slots)
                          else None)
        params = list(inspect.signature(msgtype.__init__).parameters.values())[1:]
        self.defaults: tuple[Any, ...] = tuple(p.default for p in params)
        self.n_args: int = len(declared)

    def payload(self, args: tuple[Any, ...]) -> bytes:
        """The untrimmed payload for full constructor arguments ``args``."""
        if self.pick is not None:
            return self.packer.pack(*self.pick(args))
        flat: list[Any] = []
        for i, n_items in self.slots:
            if n_items == 0:
                flat.append(args[i])
            else:
                arr = args[i]
                for k in range(n_items):
                    flat.append(arr[k])
        return self.packer.pack(*flat)


class FrameWriter:
    """Unsigned MAVLink 2 frames straight from constructor arguments.

    ``frame(name, args, seq, sysid, compid)`` is the frame pymavlink writes for
    ``mav.<name>_encode(*args)`` (byte for byte, ``tests/link/test_fast_codec.py``), without
    the message object, its header object and its generic ``_pack``: the vehicle's
    telemetry streams are ~1000 messages per simulated second (``bench/sim_rtf.py`` (b)).
    Missing trailing arguments take the constructor's defaults (extension fields).
    """

    def __init__(self, module: ModuleType) -> None:
        self._plans: dict[str, _WirePlan] = {
            cls.msgname: _WirePlan(cls) for cls in module.mavlink_map.values()}
        self.enabled = _mcrf4xx is not None and float(module.WIRE_PROTOCOL_VERSION) == 2.0

    def frame(self, name: str, args: tuple[Any, ...], seq: int, sysid: int,
              compid: int) -> bytes:
        """The whole frame; ``KeyError`` for an unknown name, ``struct.error`` or
        ``IndexError`` for arguments the message cannot carry (as pymavlink raises)."""
        plan = self._plans[name]
        if len(args) < plan.n_args:
            args = tuple(args) + plan.defaults[len(args):]
        payload = plan.payload(args)
        trimmed = payload.rstrip(b"\x00") or payload[:1]
        # the frame after its STX: len, incompat, compat, seq, sysid, compid, msgid (3 bytes)
        core = b"".join((bytes((len(trimmed), 0, 0, seq, sysid, compid)), plan.id_bytes,
                         trimmed))
        crc = crc_with_extra(core, plan.crc_extra_byte)
        return b"".join((b"\xfd", core, _CRC.pack(crc)))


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
        self._types: dict[int, tuple[type, Any, bytes, Callable[[tuple], list]]] = {
            msg_id: (cls, cls.unpacker, bytes((cls.crc_extra,)), _field_builder(cls))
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
        cls, unpacker, crc_extra_byte, build = entry
        end = HEADER_V2 + mlen
        crc = frame[end] | (frame[end + 1] << 8)
        if crc != crc_with_extra(frame[1:end], crc_extra_byte):
            return self._slow(frame)   # raises the invalid-CRC MAVError
        size = unpacker.size
        try:
            if mlen >= size:   # a longer payload (a newer dialect's extensions) is cut
                fields = unpacker.unpack_from(frame, HEADER_V2)
            else:              # MAVLink 2 dropped trailing zero bytes: put them back
                fields = unpacker.unpack(b"".join((frame[HEADER_V2:end], bytes(size - mlen))))
            m = cls(*build(fields))
        except Exception:  # noqa: BLE001 - pymavlink's own MAVError, from its decode
            return self._slow(frame)
        m._signed = False
        m._msgbuf = frame
        m._payload = frame[6:end]
        m._crc = crc
        h = m._header   # the one the constructor made, given this frame's values
        h.incompat_flags = 0
        h.compat_flags = frame[3]
        h.mlen = mlen
        h.seq = frame[4]
        h.srcSystem = frame[5]
        h.srcComponent = frame[6]
        return m


__all__ = ["FastDecoder", "FrameWriter", "build_message", "crc_with_extra",
           "install_fast_pack"]
