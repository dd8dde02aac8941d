"""Long STATUSTEXT: MAVLink 2 chunking (``id`` and ``chunk_seq``) out, reassembly in.

STATUSTEXT carries 50 characters. A longer text is sent as several messages with the
same non-zero ``id`` and ``chunk_seq`` 0, 1, 2 ...; the last chunk is shorter than 50
characters (or, when the text is a multiple of 50 long, followed by an empty one), per
https://mavlink.io/en/messages/common.html#STATUSTEXT. Pre-arm reasons ("arming refused:
calibration in progress; IMU not healthy ...") are longer than 50 characters.
"""

from __future__ import annotations

from dataclasses import dataclass

CHUNK_CHARS = 50
#: a partial text older than this (session seconds) is given up and delivered as is
STALE_S = 2.0


def chunks(text: str, text_id: int) -> list[tuple[str, int, int]]:
    """``(chunk, id, chunk_seq)`` for ``text``; a short text is one chunk with id 0."""
    raw = text.encode("utf-8")
    if len(raw) <= CHUNK_CHARS:
        return [(text, 0, 0)]
    parts = [raw[i:i + CHUNK_CHARS] for i in range(0, len(raw), CHUNK_CHARS)]
    if len(parts[-1]) == CHUNK_CHARS:
        parts.append(b"")  # says "that was the last chunk"
    return [(p.decode("utf-8", "ignore"), text_id, seq) for seq, p in enumerate(parts)]


@dataclass
class _Partial:
    severity: int
    parts: list[str]
    started_s: float


class StatusTextAssembler:
    """Feed STATUSTEXT fields; complete texts come back (chunked or not)."""

    def __init__(self) -> None:
        self._partial: dict[tuple[int, int], _Partial] = {}

    def feed(self, src_system: int, severity: int, text: str, text_id: int, chunk_seq: int,
             now_s: float) -> list[tuple[int, str]]:
        """(severity, text) of every text this message completes (possibly none)."""
        out = self._expire(now_s)
        if text_id == 0:
            out.append((severity, text))
            return out
        key = (src_system, text_id)
        part = self._partial.get(key)
        if part is None or chunk_seq == 0:
            part = self._partial[key] = _Partial(severity, [], now_s)
        if chunk_seq != len(part.parts):  # a lost chunk: keep what we have, mark the gap
            part.parts.append("[...]")
        part.parts.append(text)
        if len(text.encode("utf-8")) < CHUNK_CHARS:
            del self._partial[key]
            out.append((part.severity, "".join(part.parts)))
        return out

    def _expire(self, now_s: float) -> list[tuple[int, str]]:
        out = []
        for key, part in list(self._partial.items()):
            if now_s - part.started_s > STALE_S:
                del self._partial[key]
                out.append((part.severity, "".join(part.parts)))
        return out
