"""Hostile input for the on-board log servers, shared by the SIL vehicle's tests
(test_onboard_hostile.py) and the firmware SITL's (tests/firmware/test_fw_log_servers_hostile.py):
one card layout, one table of requests and the answers both vehicles must give.

Everything goes over real UDP from a peer with its own system id (:class:`Peer`); the
card is a real directory with real symlinks, a FIFO and sparse files.
"""

from __future__ import annotations

import errno
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from groundstation.link.connection import Connection
from groundstation.link.log_download import FtpClient
from groundstation.onboard_log.ftp_wire import DATA_MAX, Err, FtpPacket, Op, ftp_crc32

PEER_SYSTEM_ID = 200
LOG_DATA_LEN = 90
U32_MAX = 0xFFFF_FFFF
FIVE_GIB = 5 << 30
LOG1 = bytes(range(256)) * 20          # /logs/00001.tlog: 5120 bytes
INSIDE = b"inside the card " * 40      # /inside/real.bin, linked as /logs/00003.tlog
SECRET = b"SECRET outside the card\n" * 10
LONG_NAME = "n" * 100                  # longer than a listing shows: a skipped entry


@dataclass(frozen=True)
class Layout:
    root: Path
    outside: Path

    @property
    def logs(self) -> Path:
        return self.root / "logs"

    @property
    def secret(self) -> Path:
        return self.outside / "secret.bin"


def build_card(root: Path, outside: Path) -> Layout:
    """The card: real logs, a link out of the card and one inside it, a loop, a FIFO, a
    log dated before 1970, logs numbered 0 and 70000, a 5 GiB sparse log, a long name,
    LASTLOG.TXT."""
    lay = Layout(root, outside)
    lay.logs.mkdir(parents=True)
    (root / "inside").mkdir()
    outside.mkdir(parents=True, exist_ok=True)
    lay.secret.write_bytes(SECRET)
    (lay.logs / "00001.tlog").write_bytes(LOG1)
    (lay.logs / "00002.tlog").symlink_to(lay.secret)            # out of the card
    (root / "inside" / "real.bin").write_bytes(INSIDE)
    (lay.logs / "00003.tlog").symlink_to("../inside/real.bin")   # inside: served
    (lay.logs / "00004.tlog").write_bytes(b"old" * 100)
    os.utime(lay.logs / "00004.tlog", (-86400, -86400))          # before 1970
    with open(lay.logs / "00006.tlog", "wb") as f:
        f.truncate(FIVE_GIB)                                     # sparse, over 4 GiB
    (lay.logs / "00000.tlog").write_bytes(b"zero" * 10)         # no LOG_* id 0
    (lay.logs / "70000.tlog").write_bytes(b"big number" * 10)   # over LOG_* 16-bit ids
    (lay.logs / "loop_a").symlink_to("loop_b")
    (lay.logs / "loop_b").symlink_to("loop_a")
    os.mkfifo(lay.logs / "fifo")
    (lay.logs / LONG_NAME).write_bytes(b"long")
    (lay.logs / "LASTLOG.TXT").write_text("6\n")
    return lay


#: ListDirectory /logs, as both vehicles must answer it (name order)
EXPECTED_LISTING = [
    ("F", "00000.tlog", 40), ("F", "00001.tlog", len(LOG1)), ("S", "", 0),
    ("F", "00003.tlog", len(INSIDE)), ("F", "00004.tlog", 300), ("F", "00006.tlog", U32_MAX),
    ("F", "70000.tlog", 100), ("F", "LASTLOG.TXT", 2), ("S", "", 0), ("S", "", 0),
    ("S", "", 0), ("S", "", 0),
]
#: LOG_REQUEST_LIST: (id, size, time_utc); num_logs 4, last_log_num 6
EXPECTED_LOG_ENTRIES = [(1, len(LOG1), None), (3, len(INSIDE), None), (4, 300, 0),
                        (6, U32_MAX, None)]

NOT_FOUND = ("nak", Err.FILE_NOT_FOUND, None)
ELOOP = ("nak", Err.FAIL_ERRNO, errno.ELOOP)
EFBIG = ("nak", Err.FAIL_ERRNO, errno.EFBIG)
PROTECTED = ("nak", Err.FILE_PROTECTED, None)
ACK = ("ack", None, None)
#: (id, path bytes, answer to OpenFileRO/CalcFileCRC32, to ListDirectory, to RemoveFile)
PATH_CASES: list[tuple[str, bytes, tuple, tuple, tuple | None]] = [
    ("ff_100", b"\xff" * 100, NOT_FOUND, NOT_FOUND, NOT_FOUND),
    ("ff_239", b"\xff" * DATA_MAX, NOT_FOUND, NOT_FOUND, NOT_FOUND),
    ("non_utf8", b"/logs/\xc3\x28\xa0.tlog", NOT_FOUND, NOT_FOUND, NOT_FOUND),
    ("long_component", b"/logs/" + b"x" * 230, NOT_FOUND, NOT_FOUND, NOT_FOUND),
    ("many_slashes", b"/" * DATA_MAX, NOT_FOUND, ACK, NOT_FOUND),
    ("dotdot_out", b"/logs/../../outside/secret.bin", NOT_FOUND, NOT_FOUND, NOT_FOUND),
    ("dotdot_in", b"/logs/../logs/00001.tlog", NOT_FOUND, NOT_FOUND, NOT_FOUND),
    ("dotdot_only", b"..", NOT_FOUND, NOT_FOUND, NOT_FOUND),
    ("empty", b"", NOT_FOUND, ACK, NOT_FOUND),
    ("nul_first", b"\0/logs/00001.tlog", NOT_FOUND, ACK, NOT_FOUND),
    ("nul_after", b"/logs/00001.tlog\0/../../x", ACK, NOT_FOUND, None),
    ("dot_components", b"/./logs//./00001.tlog", ACK, NOT_FOUND, None),
    ("link_out", b"/logs/00002.tlog", NOT_FOUND, NOT_FOUND, NOT_FOUND),
    ("link_in", b"/logs/00003.tlog", ACK, NOT_FOUND, None),
    ("loop", b"/logs/loop_a", ELOOP, ELOOP, ELOOP),
    ("loop_dir", b"/logs/loop_a/x", ELOOP, ELOOP, ELOOP),
    ("through_file", b"/logs/00001.tlog/x", NOT_FOUND, NOT_FOUND, NOT_FOUND),
    ("fifo", b"/logs/fifo", NOT_FOUND, NOT_FOUND, NOT_FOUND),
    ("directory", b"/logs", NOT_FOUND, ACK, NOT_FOUND),
    ("over_4_gib", b"/logs/00006.tlog", EFBIG, NOT_FOUND, None),
    ("lastlog", b"/logs/LASTLOG.TXT", ACK, NOT_FOUND, PROTECTED),   # numbers never reused
]
PATH_CASE_IDS = [c[0] for c in PATH_CASES]


def host_path_case(lay: Layout) -> bytes:
    """An absolute host path: card-relative on the vehicle, so not found."""
    return str(lay.secret).encode()


class Peer:
    """Raw FTP and LOG_* requests over UDP from system id :data:`PEER_SYSTEM_ID`."""

    def __init__(self, url: str, *, timeout_s: float = 1.0, retries: int = 3,
                 system_id: int = PEER_SYSTEM_ID) -> None:
        self.conn = Connection(url, system_id=system_id, component_id=190)
        self.ftp = FtpClient(self.conn, timeout_s=timeout_s, retries=retries)
        self.heartbeats = 0
        self.vehicle_ms = 0       # the vehicle clock: NAMED_VALUE_INT (LOG_STATE, 1 Hz)
        self.log_data: list[Any] = []
        self.log_entries: list[Any] = []
        self.conn.subscribe(self._on)

    def _on(self, m: Any) -> None:
        mid = m.get_msgId()
        if mid == 0 and m.get_srcSystem() == 1:
            self.heartbeats += 1
        elif mid == 120:
            self.log_data.append(m)
        elif mid == 118:
            self.log_entries.append(m)
        elif mid == 252 and m.get_srcSystem() == 1:
            self.vehicle_ms = max(self.vehicle_ms, m.time_boot_ms)

    def close(self) -> None:
        self.ftp.close()
        self.conn.close()

    def request(self, op: int, data: bytes = b"", **kw: Any) -> FtpPacket:
        return self.ftp.request(op, data=data, **kw)

    def wait(self, cond, wall_s: float = 10.0) -> bool:
        deadline = time.monotonic() + wall_s
        while not cond() and time.monotonic() < deadline:
            self.conn.poll(0.02)
        return bool(cond())

    def wait_vehicle_ms(self, t_ms: int, wall_s: float = 60.0) -> None:
        """Poll until the vehicle clock (as its NAMED_VALUE_INT stamps say) reaches t_ms."""
        assert self.wait(lambda: self.vehicle_ms >= t_ms, wall_s), "the vehicle clock stopped"

    def alive(self) -> bool:
        """A vehicle heartbeat arrives (the loop still runs)."""
        n = self.heartbeats
        return self.wait(lambda: self.heartbeats > n, 5.0)

    def open(self, path: bytes) -> tuple[int, int]:
        r = self.request(Op.OPEN_FILE_RO, path)
        assert r.opcode == Op.ACK, r
        return r.session, int.from_bytes(r.data[:4], "little")

    def log_request_data(self, log_id: int, ofs: int, count: int,
                         want: int | None = None) -> list[Any]:
        """LOG_REQUEST_DATA; the LOG_DATA of ``log_id`` until ``want`` bytes or a short
        or empty packet arrived."""
        self.log_data.clear()
        self.conn.send(self.conn.mav.log_request_data_encode(1, 1, log_id, ofs, count))

        def done() -> bool:
            got = [m for m in self.log_data if m.id == log_id]
            if not got:
                return False
            if want is not None:
                return sum(m.count for m in got) >= want
            return got[-1].count < LOG_DATA_LEN

        self.wait(done)
        self.conn.send(self.conn.mav.log_request_end_encode(1, 1))
        return [m for m in self.log_data if m.id == log_id]

    def log_list(self) -> list[Any]:
        self.log_entries.clear()
        self.conn.send(self.conn.mav.log_request_list_encode(1, 1, 0, 0xFFFF))
        self.wait(lambda: bool(self.log_entries)
                  and len(self.log_entries) >= max(1, self.log_entries[0].num_logs))
        return list(self.log_entries)


def answer(r: FtpPacket) -> tuple:
    """A reply as ("ack"|"nak", error, errno) to compare with the table."""
    if r.opcode == Op.ACK:
        return ACK
    err = r.error
    return ("nak", err, r.data[1] if err == Err.FAIL_ERRNO and len(r.data) > 1 else None)


def listing(peer: Peer, path: bytes = b"/logs") -> list[tuple[str, str, int]]:
    """Every entry of ``path`` (S entries too), with ListDirectory offsets."""
    out: list[tuple[str, str, int]] = []
    while True:
        r = peer.request(Op.LIST_DIRECTORY, path, offset=len(out))
        if r.opcode == Op.NAK:
            assert r.error == Err.EOF, r
            return out
        for item in (i for i in r.data.split(b"\0") if i):
            kind, rest = chr(item[0]), item[1:].decode("utf-8", "replace")
            if kind == "F":
                name, _, size = rest.rpartition("\t")
                out.append(("F", name, int(size)))
            else:
                out.append((kind, rest, 0))


def file_crc(path: Path) -> int:
    crc = 0
    with open(path, "rb") as fh:
        while chunk := fh.read(1 << 20):
            crc = ftp_crc32(chunk, crc)
    return crc


def make_sparse(path: Path, size: int, head: bytes = b"", tail: bytes = b"") -> None:
    with open(path, "wb") as f:
        f.write(head)
        f.truncate(size)
        if tail:
            f.seek(size - len(tail))
            f.write(tail)


#: LOG_REQUEST_DATA (id, ofs, count) and the bytes both vehicles must send (b"": one
#: LOG_DATA with count 0 at ofs)
LOG_DATA_CASES: list[tuple[str, int, int, int, bytes]] = [
    ("link_out", 2, 0, 1000, b""),
    ("link_in", 3, 0, U32_MAX, INSIDE),
    ("id_0", 0, 0, 100, b""),
    ("id_ffff", 0xFFFF, 0, 100, b""),
    ("over_4_gib", 6, 0, 1000, b""),
    ("count_0", 1, 0, 0, b""),
    ("count_u32max", 1, 0, U32_MAX, LOG1),
    ("ofs_at_end", 1, len(LOG1), 100, b""),
    ("ofs_u32max", 1, U32_MAX, U32_MAX, b""),
    ("tail", 1, 5000, 1000, LOG1[5000:]),
    ("middle", 1, 1000, 95, LOG1[1000:1095]),
    ("before_1970", 4, 0, 1000, b"old" * 100),
]
LOG_DATA_IDS = [c[0] for c in LOG_DATA_CASES]

OPENED = -1    # FTP_FUZZ session: the one the case opened on /logs/00001.tlog
EOF_NAK = ("nak", Err.EOF, None)
INVALID = ("nak", Err.INVALID_SESSION, None)
UNKNOWN = ("nak", Err.UNKNOWN_COMMAND, None)
#: (id, opcode, session, offset, size field, answer, data bytes in an ACK or None)
FTP_FUZZ: list[tuple[str, int, int, int, int, tuple, int | None]] = [
    ("read_never_opened", Op.READ_FILE, 3, 0, 0, INVALID, None),
    ("read_session_255", Op.READ_FILE, 255, 0, 0, INVALID, None),
    ("burst_never_opened", Op.BURST_READ_FILE, 2, 0, 0, INVALID, None),
    ("terminate_never_opened", Op.TERMINATE_SESSION, 3, 0, 0, INVALID, None),
    ("terminate_session_200", Op.TERMINATE_SESSION, 200, 0, 0, INVALID, None),
    ("read_at_eof", Op.READ_FILE, OPENED, len(LOG1), 0, EOF_NAK, None),
    ("read_offset_u32max", Op.READ_FILE, OPENED, U32_MAX, DATA_MAX, EOF_NAK, None),
    ("read_size_255", Op.READ_FILE, OPENED, 0, 255, ACK, DATA_MAX),
    ("read_size_0", Op.READ_FILE, OPENED, 0, 0, ACK, DATA_MAX),
    ("read_last_byte", Op.READ_FILE, OPENED, len(LOG1) - 1, DATA_MAX, ACK, 1),
    ("burst_at_eof", Op.BURST_READ_FILE, OPENED, len(LOG1), 0, EOF_NAK, None),
    ("burst_offset_u32max", Op.BURST_READ_FILE, OPENED, U32_MAX, 0, EOF_NAK, None),
    ("burst_last_10", Op.BURST_READ_FILE, OPENED, len(LOG1) - 10, 0, ACK, 10),
    ("list_offset_u32max", Op.LIST_DIRECTORY, 0, U32_MAX, 0, EOF_NAK, None),
    ("create_file", Op.CREATE_FILE, 0, 0, 0, UNKNOWN, None),
    ("write_file", Op.WRITE_FILE, 0, 0, 0, UNKNOWN, None),
    ("create_directory", Op.CREATE_DIRECTORY, 0, 0, 0, UNKNOWN, None),
    ("rename", Op.RENAME, 0, 0, 0, UNKNOWN, None),
    ("opcode_0", 0, 0, 0, 0, UNKNOWN, None),
    ("opcode_ack", Op.ACK, 0, 0, 0, UNKNOWN, None),
    ("opcode_255", 255, 0, 0, 0, UNKNOWN, None),
]
FTP_FUZZ_IDS = [c[0] for c in FTP_FUZZ]


def check_log_data(peer: Peer, log_id: int, ofs: int, count: int, want: bytes) -> None:
    got = peer.log_request_data(log_id, ofs, count, want=len(want) or None)
    assert got, "no LOG_DATA at all"
    if not want:
        assert [(m.ofs, m.count) for m in got] == [(ofs, 0)]
        return
    data = b"".join(bytes(m.data[:m.count]) for m in sorted(got, key=lambda m: m.ofs))
    assert data == want


def check_ftp_fuzz(peer: Peer, op: int, session: int, offset: int, size: int, want: tuple,
                   nbytes: int | None) -> None:
    opened = None
    if session == OPENED:
        opened, _size = peer.open(b"/logs/00001.tlog")
        session = opened
    try:
        data = b"/logs" if op == Op.LIST_DIRECTORY else b""
        r = peer.request(op, data, session=session, offset=offset,
                         size=size if data == b"" else None)
        assert answer(r) == want, r
        if nbytes is not None:
            assert r.size == nbytes and r.data == LOG1[offset:offset + nbytes]
            if op == Op.BURST_READ_FILE:
                assert r.burst_complete == 1
    finally:
        if opened is not None:
            assert answer(peer.request(Op.TERMINATE_SESSION, session=opened)) == ACK


def check_path(peer: Peer, op: int, path: bytes, want: tuple) -> None:
    r = peer.request(op, path)
    if op == Op.OPEN_FILE_RO and r.opcode == Op.ACK:   # closed first: a wrong answer
        assert answer(peer.request(Op.TERMINATE_SESSION, session=r.session)) == ACK
    assert answer(r) == want, r


def send_raw(peer: Peer, op: int, data: bytes = b"", session: int = 0) -> int:
    """Send one request without waiting; its seq."""
    seq = peer.ftp._next_seq()
    peer.ftp._send(FtpPacket(seq, session, op, len(data), 0, 0, 0, data))
    return seq


def collect_replies(peer: Peer, seqs: dict[int, int], wall_s: float) -> dict[int, FtpPacket]:
    """Wait for the replies to the requests ``{seq: opcode}`` sent with :func:`send_raw`."""
    got: dict[int, FtpPacket] = {}

    def done() -> bool:
        while peer.ftp.inbox:
            r = peer.ftp.inbox.popleft()
            seq = (r.seq - 1) & 0xFFFF
            if seqs.get(seq) == r.req_opcode:
                got[seq] = r
        return len(got) == len(seqs)

    peer.wait(done, wall_s)
    return got
