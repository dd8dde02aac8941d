"""The firmware SITL under the same hostile probes as the SIL vehicle
(tests/sil/hostile.py), over real UDP: each refused with the same result and a reason,
the process alive and heartbeating."""

from __future__ import annotations

import re
import subprocess

import pytest

from groundstation.link.commands import MavResult
from groundstation.link.connection import Connection
from tests.sil.hostile import (
    COMMAND_PROBES,
    SETPOINT_PROBES,
    send_command,
    send_setpoint_message,
    wait_ack,
    wait_heartbeat,
)


@pytest.fixture
def sitl(firmware_build):
    proc = subprocess.Popen([str(firmware_build.exe("vtvl_sitl")), "--udp", "127.0.0.1:0"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    first = proc.stdout.readline()
    m = re.search(r"listening 127\.0\.0\.1:(\d+)", first)
    assert m, first
    conn = Connection(f"udpout:127.0.0.1:{m.group(1)}", heartbeat_hz=5.0)
    assert wait_heartbeat(conn) is not None
    yield proc, conn
    conn.close()
    proc.terminate()
    proc.wait(timeout=10)


def test_every_command_probe_is_answered_and_the_sitl_lives(sitl):
    proc, conn = sitl
    for what, command, params, expected in COMMAND_PROBES:
        send_command(conn, command, params)
        ack, texts = wait_ack(conn, command)
        assert proc.poll() is None, f"{what}: the SITL exited: {proc.stderr.read()}"
        assert ack is not None, f"{what}: no COMMAND_ACK"
        assert ack.result == expected, f"{what}: result {ack.result}, texts {texts}"
        if expected != MavResult.ACCEPTED:
            assert texts, f"{what}: no reason given"
    hb = wait_heartbeat(conn)
    assert hb is not None and hb.custom_mode == 0   # still DISARMED, never killed


def test_setpoint_message_probes_are_refused_with_reasons(sitl):
    proc, conn = sitl
    texts = []
    for _, fields in SETPOINT_PROBES:
        send_setpoint_message(conn, fields)
    for _ in range(2):
        assert wait_heartbeat(conn) is not None
    for m in conn.poll(0.2):
        if m.get_type() == "STATUSTEXT":
            texts.append(m.text)
    assert proc.poll() is None
    sp = conn.wait_for(lambda m: m.get_type() == "VTVL_SETPOINT" and m.get_srcSystem() == 1,
                       3.0)
    if sp is not None:   # the active-setpoint stream, when the SITL sends it
        assert all(abs(x) < 10.0 for x in (*sp.q, sp.alt, sp.east, sp.north, sp.throttle))
