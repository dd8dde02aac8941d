"""Frame splitting with resynchronisation, on top of the generated decoder.

Why not ``MAVLink.parse_buffer`` as is: it trusts a frame's length byte, so one damaged
length swallows the valid frames behind it, and it walks the stream one ``parse_char``
call per frame. Here the bytes of a chunk are scanned for start bytes (0xFD MAVLink 2,
0xFE MAVLink 1), each candidate frame is cut by its length byte and handed to the
generated ``MAVLink.decode`` (CRC with CRC_EXTRA, signing, payload unpack). When a
candidate fails, scanning restarts one byte after its start byte, never after its
claimed length, so every valid frame behind the damage is recovered.

Unknown message IDs cannot be CRC-checked (their CRC_EXTRA is unknown), and random noise
after a stray 0xFD almost always reads as an "unknown ID" with some length: trusting
that length would hide the valid frames behind it. So an unknown-ID frame is taken as
genuine (counted in ``unknown_id``, dropped, never delivered) only when no CRC-valid frame
of a known ID starts inside its span; otherwise its start byte is noise.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from groundstation.link.fast_codec import FastDecoder
from groundstation.link.stats import LinkStats

STX_V2 = 0xFD
STX_V1 = 0xFE
HEADER_V2 = 10
HEADER_V1 = 6
SIGNATURE_LEN = 13
IFLAG_SIGNED = 0x01
MSG_ID_SETUP_SIGNING = 256


def frame_msgid(frame: bytes | bytearray) -> int:
    """Message ID of a raw frame (-1 when it is not a MAVLink frame)."""
    if len(frame) >= HEADER_V2 and frame[0] == STX_V2:
        return frame[7] | (frame[8] << 8) | (frame[9] << 16)
    if len(frame) >= HEADER_V1 and frame[0] == STX_V1:
        return frame[5]
    return -1


class FrameParser:
    """Turn byte chunks into decoded messages, counting damage into a :class:`LinkStats`.

    Parameters
    ----------
    mav:
        The generated ``MAVLink`` object whose ``decode`` (and signing state) is used.
    mavlink_map:
        The dialect's ``mavlink_map`` (message ID -> class): which IDs are known.
    stats:
        Counters to update (received per ID and per component, loss, damage).
    """

    def __init__(self, mav: Any, mavlink_map: Mapping[int, Any], stats: LinkStats) -> None:
        self._decode = FastDecoder(mav, _module_of(mav)).decode
        self._known = frozenset(mavlink_map)
        self._map = mavlink_map
        self._crc = _module_of(mav).x25crc
        self._mav_error = _mav_error_class(mav)
        self.stats = stats
        self._buf = bytearray()

    @property
    def pending_bytes(self) -> int:
        """Bytes held back waiting for the rest of a frame."""
        return len(self._buf)

    def feed(self, data: bytes | bytearray) -> list[Any]:
        """Parse ``data`` (any chunking); return the messages completed by it, in order."""
        buf = self._buf
        buf += data
        n = len(buf)
        i = 0
        out: list[Any] = []
        stats = self.stats
        known = self._known
        decode = self._decode
        mav_error = self._mav_error
        rx_counts = stats.rx_counts
        last_seq = stats.comp_last_seq
        received = stats.comp_received
        in_noise = False
        while i < n:
            magic = buf[i]
            if magic != STX_V2 and magic != STX_V1:
                j = buf.find(b"\xfd", i)
                k = buf.find(b"\xfe", i, j if j >= 0 else n)
                if k >= 0:
                    j = k
                elif j < 0:
                    j = n
                if not in_noise:
                    stats.bad_data += 1
                    in_noise = True
                stats.noise_bytes += j - i
                i = j
                continue
            if magic == STX_V2:
                if n - i < HEADER_V2:
                    break
                flags = buf[i + 2]
                if flags & ~IFLAG_SIGNED:
                    if not in_noise:
                        stats.bad_data += 1
                        in_noise = True
                    stats.noise_bytes += 1
                    i += 1
                    continue
                flen = buf[i + 1] + HEADER_V2 + 2 + (SIGNATURE_LEN if flags else 0)
                msg_id = buf[i + 7] | (buf[i + 8] << 8) | (buf[i + 9] << 16)
                seq_at = i + 4
            else:
                if n - i < HEADER_V1:
                    break
                flen = buf[i + 1] + HEADER_V1 + 2
                msg_id = buf[i + 5]
                seq_at = i + 2
            end = i + flen
            if end > n:
                # Incomplete: wait for more, unless a complete valid frame already starts
                # inside, which shows this start byte was noise (no latency after noise).
                if self._valid_frame_inside(buf, i + 1, n, n):
                    if not in_noise:
                        stats.bad_data += 1
                        in_noise = True
                    stats.noise_bytes += 1
                    i += 1
                    continue
                break
            if msg_id not in known:
                inner = self._valid_frame_inside(buf, i + 1, end, n)
                if inner is None:
                    break  # a frame inside the span is still arriving: decide later
                if inner:  # noise that looked like a header: a real frame starts inside
                    if not in_noise:
                        stats.bad_data += 1
                        in_noise = True
                    stats.noise_bytes += 1
                    i += 1
                    continue
                stats.unknown_id += 1
                in_noise = False
                i = end
                continue
            try:
                msg = decode(buf[i:end])
            except mav_error as exc:
                reason = getattr(exc, "message", "")
                if "signature" in reason:
                    stats.signing_rejected += 1  # intact frame, wrong or no signature
                    in_noise = False
                    i = end
                    continue
                if "CRC" in reason:
                    stats.bad_crc += 1
                else:
                    stats.bad_data += 1
                in_noise = True
                i += 1
                continue
            except Exception:  # noqa: BLE001 - damaged input must never crash the link
                stats.bad_data += 1
                in_noise = True
                i += 1
                continue
            in_noise = False
            rx_counts[msg_id] = rx_counts.get(msg_id, 0) + 1
            key = (buf[seq_at + 1], buf[seq_at + 2])
            seq = buf[seq_at]
            prev = last_seq.get(key)
            if prev is None:
                received[key] = 1
            else:
                received[key] += 1
                gap = (seq - prev - 1) & 0xFF
                if gap:
                    stats.comp_lost[key] = stats.comp_lost.get(key, 0) + gap
            last_seq[key] = seq
            out.append(msg)
            i = end
        if i:
            del buf[:i]
        return out

    def _valid_frame_inside(self, buf: bytearray, start: int, end: int, n: int) -> bool | None:
        """Does a CRC-valid frame of a known ID start in ``buf[start:end]``? None: can't tell yet.

        Checks the CRC only (no decode), so signing state is untouched.
        """
        p = start
        while p < end:
            a = buf.find(b"\xfd", p, end)
            b = buf.find(b"\xfe", p, a if a >= 0 else end)
            p = b if b >= 0 else a
            if p < 0:
                return False
            if buf[p] == STX_V2:
                if n - p < HEADER_V2:
                    return None
                flags = buf[p + 2]
                sig = SIGNATURE_LEN if flags == IFLAG_SIGNED else 0
                flen = buf[p + 1] + HEADER_V2 + 2 + sig
                msg_id = buf[p + 7] | (buf[p + 8] << 8) | (buf[p + 9] << 16)
                ok_flags = not flags & ~IFLAG_SIGNED
            else:
                if n - p < HEADER_V1:
                    return None
                sig = 0
                flen = buf[p + 1] + HEADER_V1 + 2
                msg_id = buf[p + 5]
                ok_flags = True
            cls = self._map.get(msg_id) if ok_flags else None
            if cls is not None:
                if p + flen > n:
                    return None
                crc_end = p + flen - 2 - sig
                crc = self._crc(buf[p + 1 : crc_end])
                crc.accumulate(bytes((cls.crc_extra,)))
                if crc.crc == buf[crc_end] | (buf[crc_end + 1] << 8):
                    return True
            p += 1
        return False

    def reset(self) -> None:
        """Forget a partial frame (after the transport reconnects)."""
        self._buf.clear()


def _module_of(mav: Any) -> Any:
    """The generated module that defines the class of ``mav`` (or its nearest base)."""
    import sys

    for cls in type(mav).__mro__:
        module = sys.modules.get(cls.__module__)
        if hasattr(module, "mavlink_map"):
            return module
    raise TypeError(f"{type(mav).__name__} is not a generated MAVLink class")


def _mav_error_class(mav: Any) -> type[Exception]:
    """The generated module's ``MAVError`` (found through the class of ``mav``)."""
    import sys

    for cls in type(mav).__mro__:
        module = sys.modules.get(cls.__module__)
        err = getattr(module, "MAVError", None)
        if isinstance(err, type):
            return err
    return Exception
