"""Frame splitting with resynchronisation, on top of the generated decoder.

Why not ``MAVLink.parse_buffer`` as is: it trusts a frame's length byte, so one damaged
length swallows the valid frames behind it, and it walks the stream one ``parse_char``
call per frame. Here the bytes of a chunk are scanned for start bytes (0xFD MAVLink 2,
0xFE MAVLink 1), each candidate frame is cut by its length byte and handed to the
generated ``MAVLink.decode`` (CRC with CRC_EXTRA, signing, payload unpack). When a
candidate fails, scanning restarts one byte after its start byte, never after its
claimed length, so every valid frame behind the damage is recovered.

Unknown message IDs cannot be CRC-checked (their CRC_EXTRA is unknown); such a frame is
taken as genuine, counted in ``unknown_id`` and dropped, only when the next frame starts
right where it ends (or at the end of the data seen so far, where it waits for more).
Otherwise its start byte is treated as noise; random noise is almost always an
"unknown ID", and trusting its length would hide the valid frames behind it.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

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

    def __init__(self, mav: Any, mavlink_map: Mapping[int, type], stats: LinkStats) -> None:
        self._decode = mav.decode
        self._known = frozenset(mavlink_map)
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
            if msg_id not in known:
                if end >= n:
                    break  # decide when the next byte shows whether a frame follows
                if buf[end] != STX_V2 and buf[end] != STX_V1:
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
            if end > n:
                break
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

    def reset(self) -> None:
        """Forget a partial frame (after the transport reconnects)."""
        self._buf.clear()


def _mav_error_class(mav: Any) -> type[Exception]:
    """The generated module's ``MAVError`` (found through the class of ``mav``)."""
    import sys

    for cls in type(mav).__mro__:
        module = sys.modules.get(cls.__module__)
        err = getattr(module, "MAVError", None)
        if isinstance(err, type):
            return err
    return Exception
