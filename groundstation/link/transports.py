"""Byte transports behind one small interface: chunked, non-blocking reads.

Every transport has ``read(max_bytes, timeout_s) -> bytes`` (``b""`` on timeout or while
down), ``write(data) -> bool`` (False when the bytes were dropped: no peer, port down,
output full), ``close()`` and a ``connected`` flag. A transport that loses its device or
peer (USB unplugged, pty master closed, TCP peer gone) sets ``connected = False`` and
tries to reopen on later reads, every ``reopen_interval_s`` of wall time; nothing raises
after a successful open. Only the first open raises :class:`LinkUnreachable`, so a
mistyped port fails at once with one clear line.

Reopen attempts use wall time on purpose: they wait for the operating system, not for
the vehicle, so the session clock has no say in them.
"""

from __future__ import annotations

import errno
import os
import select
import socket
import struct
import time
import tty
from pathlib import Path
from typing import Any

from groundstation.link.errors import LinkClosed, LinkUnreachable
from groundstation.link.urls import ALL_INTERFACES, LinkUrl, is_unspecified_address

READ_CHUNK_BYTES = 65536
REOPEN_INTERVAL_S = 0.5
WRITE_WAIT_S = 0.2  # how long a full output buffer may block a write before it drops


def _wait_readable(fd: int, timeout_s: float) -> bool:
    if timeout_s <= 0:
        r, _, _ = select.select([fd], [], [], 0)
    else:
        r, _, _ = select.select([fd], [], [], timeout_s)
    return bool(r)


def _write_fd(fd: int, data: bytes) -> bool:
    """Write all of ``data`` to a non-blocking fd, waiting at most WRITE_WAIT_S for room."""
    view = memoryview(data)
    deadline = time.monotonic() + WRITE_WAIT_S
    while view:
        try:
            n = os.write(fd, view)
            view = view[n:]
        except BlockingIOError:
            left = deadline - time.monotonic()
            if left <= 0:
                return False
            select.select([], [fd], [], left)
    return True


class Transport:
    """Base class; subclasses implement ``_read``, ``_write``, ``_reopen`` and ``_close``."""

    kind = "transport"

    def __init__(self, url: LinkUrl) -> None:
        self.url = url
        self.connected = False
        self.closed = False
        self.tx_dropped_bytes = 0
        self.reopen_interval_s = REOPEN_INTERVAL_S
        self._next_reopen_s = 0.0

    # -- public interface -------------------------------------------------------------
    def read(self, max_bytes: int = READ_CHUNK_BYTES, timeout_s: float = 0.0) -> bytes:
        """Bytes that arrived within ``timeout_s`` [s] (wall time), at most ``max_bytes``."""
        if self.closed:
            raise LinkClosed(f"{self.url} is closed")
        if not self.connected:
            self._maybe_reopen()
            if not self.connected:
                if timeout_s > 0:
                    time.sleep(min(timeout_s, self.reopen_interval_s))
                return b""
        return self._read(max_bytes, timeout_s)

    def write(self, data: bytes) -> bool:
        """Send ``data``; False (and counted in ``tx_dropped_bytes``) when it was dropped."""
        if self.closed:
            raise LinkClosed(f"{self.url} is closed")
        ok = self.connected and self._write(data)
        if not ok:
            self.tx_dropped_bytes += len(data)
        return ok

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            self.connected = False
            self._close()

    def __enter__(self) -> Transport:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- helpers for subclasses -------------------------------------------------------
    def _went_down(self) -> None:
        self.connected = False
        self._close()
        self._next_reopen_s = time.monotonic() + self.reopen_interval_s

    def _maybe_reopen(self) -> None:
        now = time.monotonic()
        if now < self._next_reopen_s:
            return
        self._next_reopen_s = now + self.reopen_interval_s
        try:
            self._reopen()
        except (OSError, LinkUnreachable):
            self.connected = False

    def _read(self, max_bytes: int, timeout_s: float) -> bytes:  # pragma: no cover
        raise NotImplementedError

    def _write(self, data: bytes) -> bool:  # pragma: no cover
        raise NotImplementedError

    def _reopen(self) -> None:
        raise LinkUnreachable(f"{self.url} cannot reopen")

    def _close(self) -> None:  # pragma: no cover
        raise NotImplementedError


# ------------------------------------------------------------------------------------
class SerialTransport(Transport):
    """A serial port via pyserial (raw mode), read through its fd with ``select``.

    Unplugging shows up as EIO / an empty read on a readable fd (pyserial's own
    ``SerialException: device reports readiness to read but returned no data``); the port
    is then closed and reopened by path when it reappears.
    """

    kind = "serial"

    def __init__(self, url: LinkUrl) -> None:
        super().__init__(url)
        self._port = None
        self._fd = -1
        try:
            self._reopen()
        except OSError as exc:
            raise LinkUnreachable(
                f"cannot open serial port {url.path}: {exc.strerror or exc}"
            ) from None

    def _reopen(self) -> None:
        import serial  # pyserial; imported here so network-only use does not need it

        try:
            port = serial.Serial(self.url.path, self.url.baud, timeout=0, exclusive=True)
        except serial.SerialException as exc:
            err = exc.errno if isinstance(getattr(exc, "errno", None), int) else errno.EIO
            raise OSError(err, exc.strerror or str(exc), self.url.path) from None
        self._port = port
        self._fd = port.fileno()
        os.set_blocking(self._fd, False)
        self.connected = True

    def _read(self, max_bytes: int, timeout_s: float) -> bytes:
        try:
            if not _wait_readable(self._fd, timeout_s):
                return b""
            data = os.read(self._fd, max_bytes)
        except BlockingIOError:
            return b""
        except (OSError, ValueError):
            data = b""
        if not data:  # readable but empty: the device is gone
            self._went_down()
        return data

    def _write(self, data: bytes) -> bool:
        try:
            return _write_fd(self._fd, data)
        except (OSError, ValueError):
            self._went_down()
            return False

    def _close(self) -> None:
        if self._port is not None:
            try:
                self._port.close()
            except Exception:  # noqa: BLE001 - a vanished device may fail to close; it is gone
                pass
        self._port = None
        self._fd = -1


class PtyTransport(Transport):
    """Create a pty pair; we hold the master, ``url.path`` symlinks to the peer tty.

    Another process opens the symlink like a serial device (how a simulated vehicle
    appears). We keep the slave open ourselves, in raw mode, so the master never reads
    EIO while no peer is attached; the symlink is removed on close.
    """

    kind = "pty"

    def __init__(self, url: LinkUrl) -> None:
        super().__init__(url)
        self.link_path = Path(url.path)
        if self.link_path.exists() and not self.link_path.is_symlink():
            raise LinkUnreachable(f"{url.path} exists and is not a symlink; will not replace it")
        if not self.link_path.parent.is_dir():
            raise LinkUnreachable(f"no such directory for pty link: {self.link_path.parent}")
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        os.set_blocking(self._master, False)
        self.peer_name = os.ttyname(self._slave)
        tmp = self.link_path.with_name(f".{self.link_path.name}.{os.getpid()}.tmp")
        try:
            if tmp.is_symlink():
                tmp.unlink()
            os.symlink(self.peer_name, tmp)
            os.replace(tmp, self.link_path)  # atomic: a reader never sees a missing link
        except OSError as exc:
            self._close()
            raise LinkUnreachable(f"cannot create pty link {url.path}: {exc.strerror}") from None
        self.connected = True

    def _read(self, max_bytes: int, timeout_s: float) -> bytes:
        try:
            if not _wait_readable(self._master, timeout_s):
                return b""
            return os.read(self._master, max_bytes)
        except BlockingIOError:
            return b""
        except OSError:
            return b""

    def _write(self, data: bytes) -> bool:
        try:
            return _write_fd(self._master, data)
        except OSError:
            return False

    def _close(self) -> None:
        try:
            if self.link_path.is_symlink() and os.readlink(self.link_path) == self.peer_name:
                self.link_path.unlink()
        except (OSError, AttributeError):
            pass
        for fd in (getattr(self, "_master", -1), getattr(self, "_slave", -1)):
            if fd >= 0:
                try:
                    os.close(fd)
                except OSError:
                    pass
        self._master = self._slave = -1


# ------------------------------------------------------------------------------------
def _family(host: str) -> socket.AddressFamily:
    return socket.AF_INET6 if ":" in host else socket.AF_INET


def _bind_listener(sock: socket.socket, url: LinkUrl, what: str) -> None:
    """Bind ``sock`` to the URL's host and port; LinkUnreachable (socket closed) when
    that fails or when the host, a name, turned out to mean every interface (only an
    explicit 0.0.0.0 or [::] may: see :mod:`groundstation.link.urls`)."""
    try:
        sock.bind((url.host, url.port))
        bound = str(sock.getsockname()[0])
    except OSError as exc:
        sock.close()
        raise LinkUnreachable(
            f"cannot listen on {what} {url.host}:{url.port}: {exc.strerror or exc}"
        ) from None
    if url.host not in ALL_INTERFACES and is_unspecified_address(bound):
        sock.close()
        raise LinkUnreachable(
            f"{url.host!r} resolves to every interface ({bound}): write "
            f"{url.scheme}:0.0.0.0:{url.port} or {url.scheme}:[::]:{url.port} to mean "
            f"that, or {url.scheme}:127.0.0.1:{url.port}")


def _recv_datagrams(sock: socket.socket, max_bytes: int,
                    timeout_s: float) -> tuple[bytes, list[object]]:
    """Drain the datagrams queued within ``timeout_s``; returns (bytes, their senders).

    The socket is non-blocking: with no timeout the first ``recvfrom`` is the readiness
    test (one system call per idle poll instead of ``select`` and then ``recvfrom``).
    """
    if timeout_s > 0 and not _wait_readable(sock.fileno(), timeout_s):
        return b"", []
    parts: list[bytes] = []
    senders: list[object] = []
    total = 0
    while total < max_bytes:
        try:
            data, sender = sock.recvfrom(65535)
        except (BlockingIOError, InterruptedError):
            break
        except ConnectionRefusedError:  # ICMP port unreachable from an earlier send
            continue
        parts.append(data)
        senders.append(sender)
        total += len(data)
    return b"".join(parts), senders


#: a udpin peer that has sent nothing for this long [s, wall] stops receiving our output
UDP_PEER_TIMEOUT_S = 10.0


class UdpInTransport(Transport):
    """Listen on HOST:PORT; replies go to every peer heard from in the last
    :data:`UDP_PEER_TIMEOUT_S` (learned from their packets).

    Several ground stations (``vtvl stream`` and a ``vtvl arm`` beside it, or MAVProxy)
    can then share one vehicle, as behind a MAVLink router; a stray datagram adds a
    listener instead of redirecting the link away from the real ground station.
    """

    kind = "udpin"

    def __init__(self, url: LinkUrl) -> None:
        super().__init__(url)
        self.peer: object = None          # the most recent sender
        self.peers: dict[Any, float] = {}   # sender -> last heard (monotonic s)
        self._sock = socket.socket(_family(url.host), socket.SOCK_DGRAM)
        _bind_listener(self._sock, url, "udp")
        self._sock.setblocking(False)
        self.local_address = self._sock.getsockname()[:2]
        self.connected = True

    def _read(self, max_bytes: int, timeout_s: float) -> bytes:
        data, senders = _recv_datagrams(self._sock, max_bytes, timeout_s)
        if senders:
            now = time.monotonic()
            for sender in senders:
                self.peers[sender] = now
            self.peer = senders[-1]
        return data

    def _write(self, data: bytes) -> bool:
        if self.peer is None:
            return False
        if len(self.peers) > 1:
            stale = time.monotonic() - UDP_PEER_TIMEOUT_S
            for p in [p for p, t in self.peers.items() if t < stale and p != self.peer]:
                del self.peers[p]
        sent = False
        for p in self.peers:
            try:
                self._sock.sendto(data, p)
                sent = True
            except OSError:
                pass
        return sent

    def _close(self) -> None:
        self._sock.close()


class UdpOutTransport(Transport):
    """Send to HOST:PORT from an ephemeral port; receive what comes back from that peer."""

    kind = "udpout"

    def __init__(self, url: LinkUrl) -> None:
        super().__init__(url)
        self._sock = socket.socket(_family(url.host), socket.SOCK_DGRAM)
        try:
            self._sock.connect((url.host, url.port))
        except OSError as exc:
            self._sock.close()
            raise LinkUnreachable(
                f"cannot reach udp {url.host}:{url.port}: {exc.strerror}"
            ) from None
        self._sock.setblocking(False)
        self.local_address = self._sock.getsockname()[:2]
        self.connected = True

    def _read(self, max_bytes: int, timeout_s: float) -> bytes:
        return _recv_datagrams(self._sock, max_bytes, timeout_s)[0]

    def _write(self, data: bytes) -> bool:
        try:
            self._sock.send(data)
            return True
        except OSError:  # refused (no listener yet) or buffer full: a lost datagram
            return False

    def _close(self) -> None:
        self._sock.close()


class _StreamSocket(Transport):
    """Shared read/write for a connected TCP socket in ``self._conn``."""

    _conn: socket.socket | None = None

    def _read(self, max_bytes: int, timeout_s: float) -> bytes:
        conn = self._conn
        if conn is None:
            return b""
        try:
            if not _wait_readable(conn.fileno(), timeout_s):
                return b""
            data = conn.recv(max_bytes)
        except (BlockingIOError, InterruptedError):
            return b""
        except OSError:
            data = b""
        if not data:
            self._went_down()
        return data

    def _write(self, data: bytes) -> bool:
        conn = self._conn
        if conn is None:
            return False
        try:
            return _write_fd(conn.fileno(), data)
        except OSError:
            self._went_down()
            return False

    def _close_conn(self) -> None:
        if self._conn is not None:
            self._conn.close()
            self._conn = None


class TcpClientTransport(_StreamSocket):
    """TCP client; reconnects after the server goes away."""

    kind = "tcp"
    CONNECT_TIMEOUT_S = 2.0
    RECONNECT_TIMEOUT_S = 0.05  # short: a reconnect attempt runs inside poll()

    def __init__(self, url: LinkUrl) -> None:
        super().__init__(url)
        self.reopen_interval_s = 1.0
        try:
            self._connect(self.CONNECT_TIMEOUT_S)
        except OSError as exc:
            raise LinkUnreachable(
                f"cannot connect to tcp {url.host}:{url.port}: {exc.strerror or exc}"
            ) from None

    def _connect(self, timeout_s: float) -> None:
        conn = socket.create_connection((self.url.host, self.url.port), timeout=timeout_s)
        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        conn.setblocking(False)
        self._conn = conn
        self.connected = True

    def _reopen(self) -> None:
        self._connect(self.RECONNECT_TIMEOUT_S)

    def _close(self) -> None:
        self._close_conn()


class TcpServerTransport(_StreamSocket):
    """TCP server holding one client at a time; accepts the next after a disconnect."""

    kind = "tcpin"

    def __init__(self, url: LinkUrl) -> None:
        super().__init__(url)
        self.reopen_interval_s = 0.0  # accepting is cheap: check on every read
        self._listener = socket.socket(_family(url.host), socket.SOCK_STREAM)
        self._listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        _bind_listener(self._listener, url, "tcp")
        try:
            self._listener.listen(1)
        except OSError as exc:
            self._listener.close()
            raise LinkUnreachable(
                f"cannot listen on tcp {url.host}:{url.port}: {exc.strerror or exc}"
            ) from None
        self._listener.setblocking(False)
        self.local_address = self._listener.getsockname()[:2]

    def read(self, max_bytes: int = READ_CHUNK_BYTES, timeout_s: float = 0.0) -> bytes:
        if not self.closed and not self.connected:
            # wait for a client on the listener rather than sleeping blindly
            if _wait_readable(self._listener.fileno(), timeout_s):
                self._accept()
            if not self.connected:
                return b""
            timeout_s = 0.0
        return super().read(max_bytes, timeout_s)

    def _accept(self) -> None:
        try:
            conn, _ = self._listener.accept()
        except (BlockingIOError, InterruptedError):
            return
        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        conn.setblocking(False)
        self._conn = conn
        self.connected = True

    def _reopen(self) -> None:
        self._accept()

    def _went_down(self) -> None:  # only the client is gone; keep listening
        self.connected = False
        self._close_conn()

    def _close(self) -> None:
        self._close_conn()
        if self.closed:
            self._listener.close()


# ------------------------------------------------------------------------------------
TLOG_STAMP = struct.Struct(">Q")


def _frame_length(data: bytes | bytearray | memoryview, i: int) -> int:
    """Length of the MAVLink frame starting at ``data[i]``, or 0 when no frame starts there."""
    magic = data[i]
    if magic == 0xFD and i + 2 < len(data):
        return data[i + 1] + 12 + (13 if data[i + 2] & 0x01 else 0)
    if magic == 0xFE and i + 1 < len(data):
        return data[i + 1] + 8
    return 0


class TlogReplayTransport(Transport):
    """Replay a ``.tlog`` (8-byte big-endian Unix time [us] + one raw frame per record).

    A minimal reader for the link: records whose frame does not start with a MAVLink
    start byte are skipped byte by byte (counted in ``corrupt_records``), a truncated last
    record is ignored. ``record_time_us`` is the stamp of the last record returned, so a
    replaying connection can run its session clock on the log's time. Writes are
    dropped (a log has no vehicle to talk to). ``exhausted`` turns True at the end.
    """

    kind = "file"

    def __init__(self, url: LinkUrl) -> None:
        super().__init__(url)
        from groundstation.link.tlog import read_regular_file  # numpy: only for replay

        try:  # a regular file only: /dev/zero never ends, a FIFO blocks
            self._data = read_regular_file(url.path)
        except OSError as exc:
            raise LinkUnreachable(f"cannot read {url.path}: {exc.strerror or exc}") from None
        self._pos = 0
        self.record_time_us = 0
        self.first_time_us = TLOG_STAMP.unpack_from(self._data)[0] if len(self._data) >= 8 else 0
        self.corrupt_records = 0
        self.exhausted = False
        self.connected = True

    def _read(self, max_bytes: int, timeout_s: float) -> bytes:
        data, pos, end = self._data, self._pos, len(self._data)
        parts: list[bytes] = []
        total = 0
        skipping = False
        while total < max_bytes and pos + 9 <= end:
            flen = _frame_length(data, pos + 8)
            if flen == 0:
                if not skipping:
                    self.corrupt_records += 1
                    skipping = True
                pos += 1
                continue
            if pos + 8 + flen > end:
                pos = end  # truncated last record
                break
            skipping = False
            self.record_time_us = TLOG_STAMP.unpack_from(data, pos)[0]
            parts.append(data[pos + 8 : pos + 8 + flen])
            total += flen
            pos += 8 + flen
        if pos + 9 > end:
            pos = end
            self.exhausted = True
        self._pos = pos
        return b"".join(parts)

    def _write(self, data: bytes) -> bool:
        return False

    def _close(self) -> None:
        self._data = b""


_TRANSPORTS: dict[str, type[Transport]] = {
    "serial": SerialTransport,
    "pty": PtyTransport,
    "udpin": UdpInTransport,
    "udpout": UdpOutTransport,
    "tcp": TcpClientTransport,
    "tcpin": TcpServerTransport,
    "file": TlogReplayTransport,
}


def open_transport(url: LinkUrl) -> Transport:
    """Open the transport a parsed URL names; raises :class:`LinkUnreachable` on failure."""
    return _TRANSPORTS[url.scheme](url)
