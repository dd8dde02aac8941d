"""The PIL image on QEMU's mps2-an500 (a real qemu-system-arm process), over its UART0
bridged to a pty and to a 127.0.0.1 TCP link: it boots, heartbeats, answers the
parameter protocol, keeps the HIL lockstep, and reports its fast-loop instruction count.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import pytest

from groundstation.gnc_mirror import params
from groundstation.pil.loop_cost import CAL_EXPECTED, LoopCost
from groundstation.pil.qemu import QemuPil

BOOT_S = 20.0


def _collect(conn, seconds, want=lambda m: True):
    out, end = [], time.monotonic() + seconds
    while time.monotonic() < end:
        out += [m for m in conn.poll(0.02) if want(m)]
    return out


def _heartbeat(conn):
    return conn.wait_for(lambda m: m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 1,
                         BOOT_S, wall_timeout_s=BOOT_S)


def _hil_sensor(mod, t_us):
    return mod.MAVLink_hil_sensor_message(t_us, 0.0, 0.01, 9.81, 0.001, -0.002, 0.003,
                                          0, 0, 0, 101325.0, 0, 0, 20.0, 0x3F, 0)


def test_boots_and_heartbeats_as_a_rocket(pil):
    conn = pil.conn
    hb = _heartbeat(conn)
    mod = conn.module
    assert hb.get_srcComponent() == 1
    assert hb.type == mod.MAV_TYPE_ROCKET and hb.autopilot == mod.MAV_AUTOPILOT_GENERIC
    assert hb.base_mode & mod.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert not hb.base_mode & mod.MAV_MODE_FLAG_SAFETY_ARMED
    beats = _collect(conn, 3.5, lambda m: m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 1)
    assert 2 <= len(beats) <= 5   # ~1 Hz (idle: virtual time runs at real speed)
    assert pil.alive()


def test_banner_says_cortex_m7_and_the_flight_software(pil):
    conn = pil.conn
    texts = []
    conn.subscribe(lambda m: m.get_type() == "STATUSTEXT" and texts.append(m.text))
    _heartbeat(conn)
    _collect(conn, 0.3)
    assert any("PIL: mps2-an500 Cortex-M7" in t for t in texts), texts


def test_param_list_is_the_python_table(pil):
    conn = pil.conn
    _heartbeat(conn)
    conn.send(conn.module.MAVLink_param_request_list_message(1, 1))
    got = {}
    end = time.monotonic() + 30
    while time.monotonic() < end and len(got) < len(params.PARAM_DEFS):
        for m in conn.poll(0.02):
            if m.get_type() == "PARAM_VALUE":
                got[m.param_index] = m
    assert len(got) == len(params.PARAM_DEFS)
    for i, d in enumerate(params.PARAM_DEFS):
        pv = got[i]
        assert pv.param_id == d.name and pv.param_count == len(params.PARAM_DEFS)
        assert pv.param_value == pytest.approx(d.default, rel=1e-6, abs=1e-9)


def test_hil_lockstep_and_instructions_per_loop(pil):
    conn = pil.conn
    mod = conn.module
    cost = LoopCost()
    cost.attach(conn)
    _heartbeat(conn)
    stamps = [1_000_000 + 2000 * i for i in range(300)]
    answers = []
    for t in stamps:  # strict lockstep: the next sample only after the answer
        conn.send(_hil_sensor(mod, t))
        end = time.monotonic() + 10
        got = None
        while got is None and time.monotonic() < end:
            for m in conn.poll(0.01):
                if m.get_type() == "HIL_ACTUATOR_CONTROLS":
                    assert got is None, "two answers to one HIL_SENSOR"
                    got = m
        assert got is not None, f"no answer to HIL_SENSOR {t}"
        answers.append(got)
    assert [a.time_usec for a in answers] == stamps
    for a in answers:
        assert a.mode & mod.MAV_MODE_FLAG_HIL_ENABLED
        assert not a.mode & mod.MAV_MODE_FLAG_SAFETY_ARMED
        # disarmed: EDFs at 1000 us, TVC servos at their neutral (linkage trim, ~1500 us)
        assert [a.controls[0], a.controls[3], a.controls[4]] == [0.0, 0.0, 0.0]
        assert abs(a.controls[1]) < 0.05 and abs(a.controls[2]) < 0.05
    _collect(conn, 0.3)
    # reported at the first step and every 250: the 251st report covers 251 steps
    assert cost.values.get("LOOP_N", 0) >= 251
    n = cost.instructions_per_loop
    assert isinstance(n, int) and n > 0
    assert cost.values["LOOP_IMAX"] >= n
    assert cost.values["PASS_INSN"] > n       # the pass includes decode + encode
    # the measurement chain: 100000 instructions counted as such (+-1 tick of 40 + call)
    assert abs(cost.values["CAL_INSN"] - CAL_EXPECTED) <= 200, cost.values
    m = cost.metrics()
    assert m["loop_margin_600mhz"]["2000hz"]["margin"] > 0.5
    assert pil.alive()


def test_burst_is_answered_once_each_in_order(pil):
    """Interrupt-driven RX: a burst of 20 samples (20 x 73 bytes) is all taken."""
    conn = pil.conn
    mod = conn.module
    _heartbeat(conn)
    burst = [3_000_000 + 2000 * i for i in range(20)]
    with conn.batched():
        for t in burst:
            conn.send(_hil_sensor(mod, t))
    got = []
    end = time.monotonic() + 20
    while len(got) < len(burst) and time.monotonic() < end:
        got += [m for m in conn.poll(0.02) if m.get_type() == "HIL_ACTUATOR_CONTROLS"]
    got += _collect(conn, 0.3, lambda m: m.get_type() == "HIL_ACTUATOR_CONTROLS")
    assert [a.time_usec for a in got] == burst


def _listening_sockets(pid: int) -> list[str]:
    """Local addresses of the TCP sockets in LISTEN state that ``pid`` holds."""
    inodes = set()
    fd_dir = Path(f"/proc/{pid}/fd")
    for fd in fd_dir.iterdir():
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    out = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        try:
            lines = Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        for ln in lines:
            f = ln.split()
            if f[3] == "0A" and f[9] in inodes:  # 0A = LISTEN
                out.append(f[1])
    return out


@pytest.mark.parametrize("link", ["tcp"])
def test_qemu_binds_no_listening_socket_and_talks_on_loopback(pil_image, link):
    """On the TCP link QEMU is the client of our 127.0.0.1 listener: it opens no
    listening socket of its own, on any interface."""
    q = QemuPil(pil_image.elf, link=link).start()
    try:
        _heartbeat(q.conn)
        assert _listening_sockets(q.pid) == []
        assert q.conn.local_address[0] == "127.0.0.1"
        assert "host=127.0.0.1" in " ".join(q.args)
    finally:
        q.close()
    assert q.proc.returncode is not None  # stopped, by its PID
