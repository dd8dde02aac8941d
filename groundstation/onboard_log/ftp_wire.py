"""MAVLink FTP on the wire (FILE_TRANSFER_PROTOCOL, msg 110): the 251-byte payload.

Shared by the vehicle-side server (:mod:`.ftp_server`) and the ground-station client
(:mod:`groundstation.link.log_download`). Layout (little-endian), per the MAVLink FTP
specification::

    0  u16 seq_number     request: client sequence; reply: request seq + 1 (burst: +1 each)
    2  u8  session
    3  u8  opcode         request opcode, or ACK (128) / NAK (129) in replies
    4  u8  size           bytes used in data
    5  u8  req_opcode     in replies: the opcode answered
    6  u8  burst_complete 1 on the last packet of a burst
    7  u8  padding
    8  u32 offset
    12 u8  data[239]

A NAK carries the error code in ``data[0]`` (and an errno in ``data[1]`` for FAIL_ERRNO).
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass
from enum import IntEnum

PAYLOAD_LEN = 251
HEADER_LEN = 12
DATA_MAX = 239
_HDR = struct.Struct("<HBBBBBBI")


class Op(IntEnum):
    NONE = 0
    TERMINATE_SESSION = 1
    RESET_SESSIONS = 2
    LIST_DIRECTORY = 3
    OPEN_FILE_RO = 4
    READ_FILE = 5
    CREATE_FILE = 6
    WRITE_FILE = 7
    REMOVE_FILE = 8
    CREATE_DIRECTORY = 9
    REMOVE_DIRECTORY = 10
    OPEN_FILE_WO = 11
    TRUNCATE_FILE = 12
    RENAME = 13
    CALC_FILE_CRC32 = 14
    BURST_READ_FILE = 15
    ACK = 128
    NAK = 129


class Err(IntEnum):
    NONE = 0
    FAIL = 1
    FAIL_ERRNO = 2
    INVALID_DATA_SIZE = 3
    INVALID_SESSION = 4
    NO_SESSIONS_AVAILABLE = 5
    EOF = 6
    UNKNOWN_COMMAND = 7
    FILE_EXISTS = 8
    FILE_PROTECTED = 9
    FILE_NOT_FOUND = 10


@dataclass(slots=True)
class FtpPacket:
    seq: int
    session: int
    opcode: int
    size: int = 0
    req_opcode: int = 0
    burst_complete: int = 0
    offset: int = 0
    data: bytes = b""

    def pack(self) -> bytes:
        """The 251-byte payload (data zero-padded)."""
        head = _HDR.pack(self.seq & 0xFFFF, self.session, self.opcode, self.size,
                         self.req_opcode, self.burst_complete, 0, self.offset & 0xFFFFFFFF)
        return (head + self.data[:DATA_MAX]).ljust(PAYLOAD_LEN, b"\0")

    @classmethod
    def unpack(cls, payload: bytes | bytearray | list[int]) -> FtpPacket:
        raw = bytes(payload).ljust(PAYLOAD_LEN, b"\0")
        seq, session, opcode, size, req, burst, _pad, offset = _HDR.unpack_from(raw)
        size = min(size, DATA_MAX)
        return cls(seq, session, opcode, size, req, burst, offset,
                   raw[HEADER_LEN:HEADER_LEN + size])

    @property
    def error(self) -> int | None:
        """A NAK's error code (None for anything else)."""
        if self.opcode != Op.NAK:
            return None
        return self.data[0] if self.data else Err.FAIL


def ftp_crc32(data: bytes, crc: int = 0) -> int:
    """CalcFileCRC32's checksum: CRC-32 (reflected, polynomial 0xEDB88320) with initial
    value 0 and no final XOR, as PX4's ``crc32part`` and ArduPilot's ``crc_crc32``.
    Pass the previous value as ``crc`` to continue over several chunks."""
    return (~zlib.crc32(data, ~crc & 0xFFFFFFFF)) & 0xFFFFFFFF
