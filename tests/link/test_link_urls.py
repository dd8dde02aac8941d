"""Connection strings: accepted forms, safe listener defaults, one-line errors."""

from __future__ import annotations

import socket

import pytest

from groundstation.commands.main import app
from groundstation.link.errors import LinkUnreachable, LinkUrlError
from groundstation.link.transports import open_transport
from groundstation.link.urls import LinkUrl, parse_url


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("serial:/dev/ttyACM0:115200", LinkUrl("serial", path="/dev/ttyACM0", baud=115200)),
        ("serial:/dev/ttyUSB1:57600", LinkUrl("serial", path="/dev/ttyUSB1", baud=57600)),
        ("serial:/dev/ttyACM0", LinkUrl("serial", path="/dev/ttyACM0", baud=115200)),
        ("udpin:0.0.0.0:14550", LinkUrl("udpin", host="0.0.0.0", port=14550)),
        ("udpin:127.0.0.1:14550", LinkUrl("udpin", host="127.0.0.1", port=14550)),
        ("udpin:[::]:14550", LinkUrl("udpin", host="::", port=14550)),
        ("tcpin:0.0.0.0:0", LinkUrl("tcpin", host="0.0.0.0", port=0)),
        ("tcpin:localhost:5760", LinkUrl("tcpin", host="localhost", port=5760)),
        ("udpout::14550", LinkUrl("udpout", host="127.0.0.1", port=14550)),
        ("tcp:0:5760", LinkUrl("tcp", host="0", port=5760)),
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


@pytest.mark.parametrize("scheme", ["udpin", "tcpin"])
@pytest.mark.parametrize("host", ["", " ", "[]", "0", "0.0", "0.0.0", "00.0.0.0",
                                  "000.000.000.000", "0x0", "0x00000000", "[0::0]", "[::0]",
                                  "[0:0:0:0:0:0:0:0]", "[::ffff:0.0.0.0]"])
def test_listen_shorthand_or_empty_host_is_refused_naming_the_explicit_forms(scheme, host):
    """Only 0.0.0.0 and [::] written out may open every interface; an empty host or
    another spelling of the unspecified address is a mistake to point out, not guess."""
    with pytest.raises(LinkUrlError) as info:
        parse_url(f"{scheme}:{host}:14550")
    msg = str(info.value)
    assert "\n" not in msg
    for form in (f"{scheme}:127.0.0.1:14550", f"{scheme}:0.0.0.0:14550",
                 f"{scheme}:[::]:14550"):
        assert form in msg


@pytest.mark.parametrize("scheme", ["udpin", "tcpin"])
def test_listener_bound_by_name_to_every_interface_is_closed_and_refused(scheme):
    """The transport checks the address it really bound: a host that is not written as
    0.0.0.0 but lands there (here "0", built without the parser) is refused, and the
    port is free again."""
    url = LinkUrl(scheme, host="0", port=0)
    with pytest.raises(LinkUnreachable) as info:
        open_transport(url)
    assert "every interface" in str(info.value) and f"{scheme}:127.0.0.1:0" in str(info.value)


@pytest.mark.parametrize("scheme", ["udpin", "tcpin"])
def test_explicit_listen_forms_bind_where_they_say(scheme):
    loop = open_transport(parse_url(f"{scheme}:127.0.0.1:0"))
    every = open_transport(parse_url(f"{scheme}:0.0.0.0:0"))
    try:
        assert loop.local_address[0] == "127.0.0.1"
        assert every.local_address[0] == "0.0.0.0"
    finally:
        loop.close()
        every.close()


def test_cli_refuses_udpin_0_with_one_line_exit_2():
    """`vtvl link inspect udpin:0:PORT` used to listen on 0.0.0.0."""
    from typer.testing import CliRunner

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    r = CliRunner().invoke(app, ["link", "inspect", f"udpin:0:{port}", "--duration", "0.2"])
    assert r.exit_code == 2, r.output
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("vtvl: error: "), lines
    assert f"udpin:0.0.0.0:{port}" in lines[0] and f"udpin:[::]:{port}" in lines[0]
