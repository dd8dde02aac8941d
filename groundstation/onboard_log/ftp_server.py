"""Vehicle side of MAVLink FTP, the subset a log download needs (read-only but remove).

Supported opcodes: TerminateSession (1), ResetSessions (2), ListDirectory (3),
OpenFileRO (4), ReadFile (5), RemoveFile (8), CalcFileCRC32 (14), BurstReadFile (15).
Everything else is answered with NAK UnknownCommand. Paths are relative to the card
root (``/logs/00001.tlog``); a path that leaves the root is FileNotFound.

* Replies carry ``seq = request seq + 1``; a repeated request (same seq and opcode: the
  client retried because our reply was lost) gets the same reply again, not a second
  execution (a retried RemoveFile does not fail with FileNotFound).
* A session reads the file as it was at OpenFileRO (its size then), so a log that is
  still growing downloads as a consistent prefix.
* BurstReadFile streams up to :data:`BURST_BYTES` from the requested offset as ACK
  packets of up to 239 bytes, at most :attr:`FtpServer.packets_per_service` per
  service call (pacing: the firmware paces on free UART/USB buffer instead); the last
  packet of the burst has ``burst_complete = 1``. The client asks for the next burst
  from the first byte it is missing. A burst or read at or past the end is NAK EOF.
* RemoveFile refuses (FileProtected) the log being written and anything while armed.
"""

from __future__ import annotations

import errno
import os
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from .card import SdCard
from .ftp_wire import DATA_MAX, Err, FtpPacket, Op, ftp_crc32

MAX_SESSIONS = 4
BURST_BYTES = 64 * DATA_MAX        # one burst request streams at most this much
PACKETS_PER_SERVICE = 16           # per service call (every 2 ms of vehicle time in SIL)


@dataclass
class _Session:
    path: str
    fh: Any
    size: int


@dataclass
class _Burst:
    session: int
    seq: int          # seq of the next packet
    offset: int
    end: int
    target: tuple[int, int]


class FtpServer:
    """Answer FILE_TRANSFER_PROTOCOL requests from the card.

    Parameters
    ----------
    card : the card.
    send : ``send(msg)`` on the link (not into the log).
    mav : the generated MAVLink object to build messages with.
    remove_guard : ``remove_guard(host_path) -> str`` a reason to refuse a removal
        (the open log, armed) or "" to allow it.
    """

    def __init__(self, card: SdCard, send: Callable[[Any], None], mav: Any,
                 remove_guard: Callable[[os.PathLike], str] | None = None) -> None:
        self.card = card
        self._send = send
        self.mav = mav
        self.remove_guard = remove_guard
        self.sessions: dict[int, _Session] = {}
        self.burst: _Burst | None = None
        self.packets_per_service = PACKETS_PER_SERVICE
        self._last: tuple[int, int, tuple[int, int], bytes] | None = None  # seq, op, who, reply
        self.requests = 0
        self.packets_sent = 0

    # -- link --------------------------------------------------------------------------
    def _emit(self, pkt: FtpPacket, target: tuple[int, int]) -> bytes:
        payload = pkt.pack()
        self._send(self.mav.file_transfer_protocol_encode(0, target[0], target[1],
                                                          list(payload)))
        self.packets_sent += 1
        return payload

    def handle(self, msg: Any) -> None:
        """One FILE_TRANSFER_PROTOCOL message addressed to us."""
        req = FtpPacket.unpack(msg.payload)
        who = (msg.get_srcSystem(), msg.get_srcComponent())
        self.requests += 1
        last = self._last
        if (last is not None and last[0] == req.seq and last[1] == req.opcode
                and last[2] == who and req.opcode != Op.BURST_READ_FILE):
            self._send(self.mav.file_transfer_protocol_encode(0, who[0], who[1],
                                                              list(last[3])))
            return
        reply = self._dispatch(req, who)
        if reply is not None:
            reply.seq = (req.seq + 1) & 0xFFFF
            reply.session = reply.session if reply.session else req.session
            reply.req_opcode = req.opcode
            payload = self._emit(reply, who)
            self._last = (req.seq, req.opcode, who, payload)

    def service(self) -> None:
        """Send the next packets of an active burst."""
        b = self.burst
        if b is None:
            return
        s = self.sessions.get(b.session)
        if s is None:
            self.burst = None
            return
        for _ in range(self.packets_per_service):
            n = min(DATA_MAX, b.end - b.offset)
            try:
                s.fh.seek(b.offset)
                data = s.fh.read(n) if n > 0 else b""
            except OSError as exc:
                self._emit(self._nak(Err.FAIL_ERRNO, exc.errno or errno.EIO, b.session,
                                     burst=True, seq=b.seq, req=Op.BURST_READ_FILE), b.target)
                self.burst = None
                return
            last = not data or b.offset + len(data) >= b.end
            if not data:   # nothing more (the session's size ends the file)
                self._emit(self._nak(Err.EOF, 0, b.session, burst=True, seq=b.seq,
                                     req=Op.BURST_READ_FILE, offset=b.offset), b.target)
                self.burst = None
                return
            self._emit(FtpPacket(b.seq, b.session, Op.ACK, len(data), Op.BURST_READ_FILE,
                                 1 if last else 0, b.offset, data), b.target)
            b.seq = (b.seq + 1) & 0xFFFF
            b.offset += len(data)
            if last:
                self.burst = None
                return

    # -- replies -----------------------------------------------------------------------
    @staticmethod
    def _ack(data: bytes = b"", session: int = 0, offset: int = 0) -> FtpPacket:
        return FtpPacket(0, session, Op.ACK, len(data), 0, 0, offset, data)

    @staticmethod
    def _nak(err: int, errno_: int = 0, session: int = 0, *, burst: bool = False,
             seq: int = 0, req: int = 0, offset: int = 0) -> FtpPacket:
        data = bytes([err, errno_ & 0xFF]) if err == Err.FAIL_ERRNO else bytes([err])
        return FtpPacket(seq, session, Op.NAK, len(data), req, 1 if burst else 0, offset, data)

    def _path(self, req: FtpPacket) -> str:
        return req.data[:req.size].split(b"\0", 1)[0].decode("utf-8", "replace")

    def _dispatch(self, req: FtpPacket, who: tuple[int, int]) -> FtpPacket | None:
        op = req.opcode
        if op == Op.TERMINATE_SESSION:
            s = self.sessions.pop(req.session, None)
            if s is None:
                return self._nak(Err.INVALID_SESSION)
            s.fh.close()
            if self.burst is not None and self.burst.session == req.session:
                self.burst = None
            return self._ack(session=req.session)
        if op == Op.RESET_SESSIONS:
            self.reset()
            return self._ack()
        if op == Op.LIST_DIRECTORY:
            return self._list(req)
        if op == Op.OPEN_FILE_RO:
            return self._open(req)
        if op == Op.READ_FILE:
            return self._read(req)
        if op == Op.BURST_READ_FILE:
            s = self.sessions.get(req.session)
            if s is None:
                return self._nak(Err.INVALID_SESSION)
            if req.offset >= s.size:
                return self._nak(Err.EOF, session=req.session, offset=req.offset)
            self.burst = _Burst(req.session, (req.seq + 1) & 0xFFFF, req.offset,
                                min(s.size, req.offset + BURST_BYTES), who)
            self.service()     # the first packets go out at once
            return None
        if op == Op.CALC_FILE_CRC32:
            return self._crc(req)
        if op == Op.REMOVE_FILE:
            return self._remove(req)
        return self._nak(Err.UNKNOWN_COMMAND)

    def reset(self) -> None:
        for s in self.sessions.values():
            s.fh.close()
        self.sessions.clear()
        self.burst = None

    def _list(self, req: FtpPacket) -> FtpPacket:
        p = self.card.resolve(self._path(req))
        if p is None or not self.card.present():
            return self._nak(Err.FILE_NOT_FOUND)
        try:
            entries = sorted(os.scandir(p), key=lambda e: e.name)
        except FileNotFoundError:
            return self._nak(Err.FILE_NOT_FOUND)
        except OSError as exc:
            return self._nak(Err.FAIL_ERRNO, exc.errno or errno.EIO)
        out = bytearray()
        for e in entries[req.offset:]:
            try:
                if e.is_dir():
                    item = b"D" + e.name.encode() + b"\0"
                else:
                    item = b"F" + e.name.encode() + b"\t" + str(e.stat().st_size).encode() + b"\0"
            except OSError:
                item = b"S\0"
            if len(out) + len(item) > DATA_MAX:
                break
            out += item
        if not out:
            return self._nak(Err.EOF, offset=req.offset)
        return self._ack(bytes(out), offset=req.offset)

    def _open(self, req: FtpPacket) -> FtpPacket:
        p = self.card.resolve(self._path(req))
        if p is None or not self.card.present() or not p.is_file():
            return self._nak(Err.FILE_NOT_FOUND)
        free = next((i for i in range(MAX_SESSIONS) if i not in self.sessions), None)
        if free is None:
            return self._nak(Err.NO_SESSIONS_AVAILABLE)
        try:
            fh = open(p, "rb")  # noqa: SIM115 - held by the session
            size = os.fstat(fh.fileno()).st_size
        except OSError as exc:
            return self._nak(Err.FAIL_ERRNO, exc.errno or errno.EIO)
        self.sessions[free] = _Session(str(p), fh, size)
        return FtpPacket(0, free, Op.ACK, 4, 0, 0, 0, size.to_bytes(4, "little"))

    def _read(self, req: FtpPacket) -> FtpPacket:
        s = self.sessions.get(req.session)
        if s is None:
            return self._nak(Err.INVALID_SESSION)
        if req.offset >= s.size:
            return self._nak(Err.EOF, session=req.session, offset=req.offset)
        n = min(req.size or DATA_MAX, DATA_MAX, s.size - req.offset)
        try:
            s.fh.seek(req.offset)
            data = s.fh.read(n)
        except OSError as exc:
            return self._nak(Err.FAIL_ERRNO, exc.errno or errno.EIO, req.session)
        return self._ack(data, req.session, req.offset)

    def _crc(self, req: FtpPacket) -> FtpPacket:
        p = self.card.resolve(self._path(req))
        if p is None or not p.is_file():
            return self._nak(Err.FILE_NOT_FOUND)
        crc = 0
        try:
            with open(p, "rb") as fh:
                while chunk := fh.read(1 << 20):
                    crc = ftp_crc32(chunk, crc)
        except OSError as exc:
            return self._nak(Err.FAIL_ERRNO, exc.errno or errno.EIO)
        return self._ack(crc.to_bytes(4, "little"))

    def _remove(self, req: FtpPacket) -> FtpPacket:
        p = self.card.resolve(self._path(req))
        if p is None or not p.is_file():
            return self._nak(Err.FILE_NOT_FOUND)
        if self.remove_guard is not None and self.remove_guard(p):
            return self._nak(Err.FILE_PROTECTED)
        try:
            os.remove(p)
        except OSError as exc:
            return self._nak(Err.FAIL_ERRNO, exc.errno or errno.EIO)
        return self._ack()


__all__ = ["FtpServer", "BURST_BYTES", "MAX_SESSIONS"]
