"""Vehicle side of the LOG_* messages, the download other ground stations use.

* LOG_REQUEST_LIST(start, end) -> one LOG_ENTRY per log with ``start <= id <= end``
  (``end`` 0xFFFF: all): ``id`` is the file's number (``/logs/00007.tlog`` is id 7),
  ``num_logs`` how many logs the card holds, ``last_log_num`` the highest id,
  ``time_utc`` the file's modification time [s] (0 when unknown), ``size`` [bytes].
  No logs: a single LOG_ENTRY with id 0, num_logs 0.
* LOG_REQUEST_DATA(id, ofs, count) -> LOG_DATA(id, ofs, count <= 90, data) from ``ofs``
  up to ``ofs + count`` or the end of the file as it was when the request came,
  at most :attr:`LogServer.packets_per_service` per service call. A request at or
  past the end (or for an unknown id) answers one LOG_DATA with count 0. A new
  request replaces the running one (that is how a client asks for a missing range).
* Ids are 1..65535 (LOG_ENTRY's id is 16-bit and 0 means "no logs"): a file numbered 0
  or above 65535 is neither listed nor counted in ``num_logs``. A file is opened through
  :meth:`SdCard.open_read <.card.SdCard.open_read>`, the FTP server's rule: a log that is a
  symlink out of the card is not there. ``time_utc`` outside 32 bits is 0 (unknown),
  a size over 4 GiB is listed as 0xFFFFFFFF and not served (LOG_DATA count 0).
* LOG_REQUEST_END stops a transfer.
* LOG_ERASE deletes every log except the one being written; refused while armed
  (STATUSTEXT). There is no acknowledgement in the protocol: list again to see.
"""

from __future__ import annotations

import collections
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from .card import LOG_DIR, MAX_SERVED_BYTES, LogFile, SdCard

LOG_DATA_LEN = 90
PACKETS_PER_SERVICE = 16
MAX_LOG_ID = 0xFFFF
_U32_MAX = 0xFFFF_FFFF


def _addressable(f: LogFile) -> bool:
    return 1 <= f.number <= MAX_LOG_ID


def _time_utc(mtime_s: float) -> int:
    """LOG_ENTRY.time_utc [s]: the file's mtime, 0 (unknown) outside 32 bits."""
    t = int(mtime_s)
    return t if 0 <= t <= _U32_MAX else 0


@dataclass
class _Transfer:
    id: int
    fh: Any
    ofs: int
    end: int


class LogServer:
    def __init__(self, card: SdCard, send: Callable[[Any], None], mav: Any, *,
                 erase_guard: Callable[[], str] | None = None,
                 is_open: Callable[[str], bool] | None = None,
                 status: Callable[[int, str], None] | None = None) -> None:
        self.card = card
        self._send = send
        self.mav = mav
        self.erase_guard = erase_guard
        self.is_open = is_open or (lambda name: False)
        self.status = status or (lambda sev, text: None)
        self.packets_per_service = PACKETS_PER_SERVICE
        self._entries: collections.deque[Any] = collections.deque()
        self.transfer: _Transfer | None = None

    def handle(self, msg: Any) -> None:
        name = msg.get_type()
        if name == "LOG_REQUEST_LIST":
            self._list(msg.start, msg.end)
        elif name == "LOG_REQUEST_DATA":
            self._request(msg.id, msg.ofs, msg.count)
        elif name == "LOG_REQUEST_END":
            self._end()
        elif name == "LOG_ERASE":
            self._erase()

    def _list(self, start: int, end: int) -> None:
        logs = [f for f in self.card.list_logs() if _addressable(f)]
        self._entries.clear()
        if not logs:
            self._entries.append(self.mav.log_entry_encode(0, 0, 0, 0, 0))
            return
        last = logs[-1].number
        count = min(len(logs), MAX_LOG_ID)
        for f in logs:
            if start <= f.number <= end:
                self._entries.append(self.mav.log_entry_encode(
                    f.number, count, last, _time_utc(f.mtime_s), min(f.size, MAX_SERVED_BYTES)))

    def _end(self) -> None:
        if self.transfer is not None:
            self.transfer.fh.close()
            self.transfer = None

    def _request(self, log_id: int, ofs: int, count: int) -> None:
        self._end()
        opened = self._open(log_id)
        if opened is None:
            self._no_data(log_id, ofs)
            return
        fh, size = opened
        end = min(size, ofs + count)
        if ofs >= end:
            fh.close()
            self._no_data(log_id, ofs)
            return
        self.transfer = _Transfer(log_id, fh, ofs, end)
        self.service()

    def _open(self, log_id: int) -> tuple[Any, int] | None:
        """The log's file and its size now, or None (no such log, not servable)."""
        f = self.card.find(log_id) if 1 <= log_id <= MAX_LOG_ID else None
        if f is None:
            return None
        try:
            return self.card.open_read(f"/{LOG_DIR}/{f.name}")
        except OSError:
            return None

    def _no_data(self, log_id: int, ofs: int) -> None:
        self._send(self.mav.log_data_encode(log_id, ofs, 0, [0] * LOG_DATA_LEN))

    def _erase(self) -> None:
        reason = self.erase_guard() if self.erase_guard is not None else ""
        if reason:
            self.status(4, f"log erase refused: {reason}")
            return
        self._end()
        removed = kept = 0
        for f in self.card.list_logs():
            if self.is_open(f.name):
                kept += 1
                continue
            try:
                f.path.unlink()
                removed += 1
            except OSError:
                kept += 1
        self.status(6, f"log erase: {removed} removed" + (f", {kept} kept (open)" if kept else ""))

    def service(self) -> None:
        budget = self.packets_per_service
        while self._entries and budget:
            self._send(self._entries.popleft())
            budget -= 1
        t = self.transfer
        while t is not None and budget:
            n = min(LOG_DATA_LEN, t.end - t.ofs)
            try:
                t.fh.seek(t.ofs)
                data = t.fh.read(n)
            except OSError:
                data = b""
            self._send(self.mav.log_data_encode(t.id, t.ofs, len(data),
                                                list(data.ljust(LOG_DATA_LEN, b"\0"))))
            budget -= 1
            t.ofs += len(data)
            if not data or t.ofs >= t.end:
                self._end()
                t = None


__all__ = ["LogServer", "LOG_DATA_LEN"]
