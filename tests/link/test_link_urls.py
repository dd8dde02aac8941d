"""Connection strings: accepted forms, safe listener defaults, one-line errors."""

from __future__ import annotations

import pytest

from groundstation.link.errors import LinkUrlError
from groundstation.link.urls import LinkUrl, parse_url


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("serial:/dev/ttyACM0:115200", LinkUrl("serial", path="/dev/ttyACM0", baud=115200)),
        ("serial:/dev/ttyUSB1:57600", LinkUrl("serial", path="/dev/ttyUSB1", baud=57600)),
        ("serial:/dev/ttyACM0", LinkUrl("serial", path="/dev/ttyACM0", baud=115200)),
        ("udpin:0.0.0.0:14550", LinkUrl("udpin", host="0.0.0.0", port=14550)),
        ("udpin::14550", LinkUrl("udpin", host="127.0.0.1", port=14550)),
        ("tcpin::0", LinkUrl("tcpin", host="127.0.0.1", port=0)),
        ("udpout:10.0.0.2:14555", LinkUrl("udpout", host="10.0.0.2", port=14555)),
        ("tcp:localhost:5760", LinkUrl("tcp", host="localhost", port=5760)),
        ("tcp:[::1]:5760", LinkUrl("tcp", host="::1", port=5760)),
        ("pty:/tmp/vtvl-sim", LinkUrl("pty", path="/tmp/vtvl-sim")),
        ("file:flight.tlog", LinkUrl("file", path="flight.tlog")),
        ("file:/usr/bin/x.tlog", LinkUrl("file", path="/usr/bin/x.tlog")),
    ],
)
def test_valid_urls(text, expected):
    assert parse_url(text) == expected
    assert parse_url(str(expected)) == expected  # str() round-trips


@pytest.mark.parametrize(
    "text",
    [
        "",
        "   ",
        "udp:1.2.3.4:5",
        "udpin:14550",
        "udpin:1.2.3.4:notaport",
        "tcp:host:70000",
        "tcp:host:0",
        "udpout:a:b:c",
        "serial:",
        "serial:/dev/ttyACM0:12345",
        "serial:/dev/ttyACM0:fast",
        "file:log.bin",
        "file:",
        "pty:",
        "/dev/ttyACM0",
        "tcp:[::1:5760",
        "tcp:bad host:1",
    ],
)
def test_malformed_urls_raise_one_line(text):
    with pytest.raises(LinkUrlError) as info:
        parse_url(text)
    msg = str(info.value)
    assert msg and "\n" not in msg
