"""Connection strings: ``scheme:...`` parsed into a :class:`LinkUrl`, strictly.

Accepted forms::

    serial:/dev/ttyACM0:115200   serial port (baud optional, default 115200)
    udpin:HOST:PORT              listen for UDP; reply to the latest sender
    udpout:HOST:PORT             send UDP to HOST:PORT, receive the replies
    tcp:HOST:PORT                TCP client
    tcpin:HOST:PORT              TCP server, one client at a time
    pty:PATH                     create a pty pair, symlink PATH -> the peer's tty
    file:PATH.tlog               replay a telemetry log

A listener (``udpin``, ``tcpin``) needs its host written out: ``udpin:127.0.0.1:14550`` is
the normal one, and only the explicit ``udpin:0.0.0.0:PORT`` or ``udpin:[::]:PORT`` opens
every interface. An empty host (``udpin::14550``) or another spelling of the unspecified
address (``udpin:0:14550``, ``0.0``, ``0x0``, ``[0::0]``, ...) is refused, naming those
forms (the transports also refuse a name that resolves to it). A client's empty host
(``tcp::5760``) means 127.0.0.1. IPv6 hosts go in brackets (``tcp:[::1]:5760``).

User paths are never handed to ``mavutil.mavlink_connection``, which guesses from the
name (``*.bin`` is a DataFlash log, a path containing ``/bin/`` runs a program).
"""

from __future__ import annotations

import ipaddress
import socket
from dataclasses import dataclass

from groundstation.link.errors import LinkUrlError

DEFAULT_BAUD = 115200
DEFAULT_HOST = "127.0.0.1"
NET_SCHEMES = ("udpin", "udpout", "tcp", "tcpin")
LISTEN_SCHEMES = ("udpin", "tcpin")
SCHEMES = ("serial", "pty", "file") + NET_SCHEMES
_BAUDS = {
    50,
    75,
    110,
    134,
    150,
    200,
    300,
    600,
    1200,
    1800,
    2400,
    4800,
    9600,
    19200,
    38400,
    57600,
    115200,
    230400,
    460800,
    500000,
    576000,
    921600,
    1000000,
    1152000,
    1500000,
    2000000,
    2500000,
    3000000,
    3500000,
    4000000,
}


@dataclass(frozen=True)
class LinkUrl:
    """A parsed connection string.

    Attributes
    ----------
    scheme:
        One of :data:`SCHEMES`.
    host, port:
        For the network schemes (port 0 lets a listener pick a free port).
    path:
        Device, symlink or log path for ``serial``, ``pty`` and ``file``.
    baud:
        Serial baud rate [bit/s].
    """

    scheme: str
    host: str = ""
    port: int = 0
    path: str = ""
    baud: int = DEFAULT_BAUD

    def __str__(self) -> str:
        if self.scheme in NET_SCHEMES:
            host = f"[{self.host}]" if ":" in self.host else self.host
            return f"{self.scheme}:{host}:{self.port}"
        if self.scheme == "serial":
            return f"serial:{self.path}:{self.baud}"
        return f"{self.scheme}:{self.path}"


def _parse_port(text: str, s: str, allow_zero: bool) -> int:
    if not text.isdigit():
        raise LinkUrlError(f"bad port {text!r} in {s!r}: expected a number 1-65535")
    port = int(text)
    if not (0 if allow_zero else 1) <= port <= 65535:
        raise LinkUrlError(f"port {port} out of range in {s!r}: expected 1-65535")
    return port


#: the only spellings of "every interface" a listener accepts
ALL_INTERFACES = ("0.0.0.0", "::")


def is_unspecified_address(host: str) -> bool:
    """Whether ``host`` is a numeric spelling of 0.0.0.0 or :: (any of the forms the
    socket layer accepts: ``0``, ``0.0``, ``0x0``, ``000.0.0.0``, ``0::0``, ``::ffff:0.0.0.0``
    ...)."""
    try:
        return socket.inet_aton(host) == b"\0\0\0\0"
    except (OSError, ValueError):
        pass
    try:
        addr = ipaddress.IPv6Address(host)
    except ValueError:
        return False
    mapped = addr.ipv4_mapped
    return addr.is_unspecified or (mapped is not None and mapped.is_unspecified)


def listen_host_problem(host: str, scheme: str, port_text: str) -> str | None:
    """Why ``host`` may not be a listener's host, or None: it must be written out, and
    every interface only as exactly 0.0.0.0 or [::]."""
    forms = (f"write {scheme}:127.0.0.1:{port_text} for this machine only, or "
             f"{scheme}:0.0.0.0:{port_text} or {scheme}:[::]:{port_text} for every interface")
    if not host:
        return f"no host: {forms}"
    if host not in ALL_INTERFACES and is_unspecified_address(host):
        return f"{host!r} is a shorthand for every interface: {forms}"
    return None


def _parse_host_port(rest: str, s: str, scheme: str) -> tuple[str, int]:
    if rest.startswith("["):
        close = rest.find("]")
        if close < 0 or rest[close + 1 : close + 2] != ":":
            raise LinkUrlError(f"bad IPv6 address in {s!r}: expected {scheme}:[ADDR]:PORT")
        host, port_text = rest[1:close], rest[close + 2 :]
    else:
        if rest.count(":") != 1:
            raise LinkUrlError(f"malformed {scheme} URL {s!r}: expected {scheme}:HOST:PORT")
        host, port_text = rest.split(":")
    host = host.strip()
    if scheme in LISTEN_SCHEMES:
        problem = listen_host_problem(host, scheme, port_text.strip() or "PORT")
        if problem is not None:
            raise LinkUrlError(f"{s!r}: {problem}")
    host = host or DEFAULT_HOST
    if any(c.isspace() for c in host) or "/" in host:
        raise LinkUrlError(f"bad host {host!r} in {s!r}")
    return host, _parse_port(port_text, s, allow_zero=scheme in LISTEN_SCHEMES)


def parse_url(s: str) -> LinkUrl:
    """Parse a connection string; raises :class:`LinkUrlError` with a one-line reason."""
    if not isinstance(s, str) or not s.strip():
        raise LinkUrlError("empty connection string: expected e.g. udpin:127.0.0.1:14550")
    s = s.strip()
    scheme, sep, rest = s.partition(":")
    scheme = scheme.lower()
    if not sep or scheme not in SCHEMES:
        raise LinkUrlError(
            f"unknown connection string {s!r}: expected one of "
            + ", ".join(f"{x}:..." for x in SCHEMES)
        )
    if scheme in NET_SCHEMES:
        host, port = _parse_host_port(rest, s, scheme)
        return LinkUrl(scheme, host=host, port=port)
    if not rest:
        raise LinkUrlError(f"missing path in {s!r}")
    if scheme == "serial":
        path, baud = rest, DEFAULT_BAUD
        head, colon, tail = rest.rpartition(":")
        if colon and tail.isdigit():
            path, baud = head, int(tail)
            if baud not in _BAUDS:
                raise LinkUrlError(f"unsupported baud rate {baud} in {s!r}")
        elif colon and tail and not tail.startswith("/"):
            raise LinkUrlError(f"bad baud rate {tail!r} in {s!r}: expected serial:PATH:BAUD")
        if not path:
            raise LinkUrlError(f"missing device path in {s!r}")
        return LinkUrl("serial", path=path, baud=baud)
    if scheme == "file" and not rest.lower().endswith(".tlog"):
        raise LinkUrlError(f"replay needs a .tlog file, got {rest!r}")
    return LinkUrl(scheme, path=rest)
