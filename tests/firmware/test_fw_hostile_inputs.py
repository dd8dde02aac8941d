"""The firmware SITL under the same hostile probes as the SIL vehicle
(tests/sil/hostile.py), over real UDP: each refused with the same result and a reason,
the process alive and heartbeating."""

from __future__ import annotations

import re
import subprocess
import time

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
    texts, beats, sp = [], 0, None
    for _, fields in SETPOINT_PROBES:
        send_setpoint_message(conn, fields)
    deadline = time.monotonic() + 5.0
    while (beats < 2 or sp is None) and time.monotonic() < deadline:
        for m in conn.poll(0.02):
            if m.get_srcSystem() != 1:
                continue
            kind = m.get_type()
            if kind == "STATUSTEXT":
                texts.append(m.text)
            beats += kind == "HEARTBEAT"
            if kind == "VTVL_SETPOINT" and beats:   # the active setpoint, 2 Hz
                sp = m
    assert proc.poll() is None
    assert beats >= 2, "the SITL stopped heartbeating"
    assert sum("refused" in t for t in texts) >= 5, texts   # reasons (some chunked)
    assert sp is not None
    assert all(abs(x) < 10.0 for x in (*sp.q, sp.alt, sp.east, sp.north, sp.throttle))
