"""CLI: vtvl arm/disarm/kill/mode/setpoint/calibrate end to end against a live SIL vehicle
over a real UDP socket, and their one-line errors and exit codes."""

from __future__ import annotations

import json
import math

import live_sil
import pytest
from typer.testing import CliRunner

from groundstation.commands import vehicle_link
from groundstation.commands.errors import EXIT_REFUSED, EXIT_TIMEOUT, EXIT_USAGE
from groundstation.commands.main import app
from groundstation.gnc_mirror.enums import FlightMode

runner = CliRunner()
CAL_TIME_S = 2.0


@pytest.fixture
def live():
    v = live_sil.start({"CAL_TIME": CAL_TIME_S})
    yield v
    live_sil.stop(v)


def vtvl(live, *args, env=None):
    return runner.invoke(app, [*args, "--connect", live.url], env=env)


def test_arm_refused_with_the_reason_while_calibrating_then_accepted(live):
    assert live.t_s < CAL_TIME_S - 0.5, "the vehicle calibrates after boot"
    r = vtvl(live, "arm")
    assert r.exit_code == EXIT_REFUSED, r.output
    assert "arm refused (TEMPORARILY_REJECTED)" in r.stderr
    assert "calibration in progress" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.output
    assert live.fs.state.mode == FlightMode.DISARMED
    live.wait_calibrated()
    r = vtvl(live, "arm", "--json")
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout) | {"elapsed_s": 0} == {
        "command": "arm", "accepted": True, "result": "ACCEPTED", "reason": None,
        "attempts": 1, "elapsed_s": 0}
    assert live.fs.state.mode == FlightMode.ARMED_IDLE
    r = vtvl(live, "disarm")
    assert r.exit_code == 0 and "disarm: accepted" in r.stdout
    assert live.fs.state.mode == FlightMode.DISARMED


def test_mode_setpoint_calibrate_refused_while_armed_kill(live):
    r = vtvl(live, "mode", "alt_hold")
    assert r.exit_code == EXIT_REFUSED and "not armed" in r.stderr
    live.wait_calibrated()
    assert vtvl(live, "arm").exit_code == 0
    r = vtvl(live, "setpoint", "--alt", "1.0")
    assert r.exit_code == 0 and "setpoint: accepted" in r.stdout, r.output
    assert live.fs.state.setpoint.alt_m == pytest.approx(1.0)
    r = vtvl(live, "mode", "alt_hold")
    assert r.exit_code == 0 and "mode alt_hold: accepted" in r.stdout, r.output
    assert live.fs.state.mode == FlightMode.ALT_HOLD
    # angles relative to upright, in degrees; the left-out ones are 0
    r = vtvl(live, "setpoint", "--pitch", "3", "--yaw", "-2", "--json")
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)["setpoint"] == {"pitch_deg": 3.0, "yaw_deg": -2.0}
    sp = live.fs.state.setpoint
    assert sp.pitch_rad == pytest.approx(math.radians(3.0), abs=1e-6)
    assert sp.yaw_rad == pytest.approx(math.radians(-2.0), abs=1e-6)
    assert sp.roll_rad == pytest.approx(0.0, abs=1e-6)
    r = vtvl(live, "calibrate")
    assert r.exit_code == EXIT_REFUSED
    assert "calibration only while disarmed" in r.stderr
    r = vtvl(live, "disarm")
    assert r.exit_code == EXIT_REFUSED and "land first or force" in r.stderr
    assert live.fs.state.mode == FlightMode.ALT_HOLD
    r = vtvl(live, "kill")
    assert r.exit_code == 0 and "kill: accepted" in r.stdout
    assert live.fs.state.mode == FlightMode.DISARMED and not live.fs.state.armed


def test_calibrate_waits_for_the_result_and_env_connect(live):
    live.wait_calibrated()
    r = runner.invoke(app, ["calibrate", "--level", "--json"],
                      env={"VTVL_CONNECT": live.url})
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    # longer than one STATUSTEXT: reassembled from its chunks
    assert d["accepted"] and d["done"].startswith("calibration done: gyro bias")
    assert "level tilt" in d["done"] and d["command"] == "calibrate --level"


def test_disarm_force_and_mode_land(live):
    live.wait_calibrated()
    assert vtvl(live, "arm").exit_code == 0
    assert vtvl(live, "setpoint", "--alt", "0.5").exit_code == 0
    assert vtvl(live, "mode", "pos_hold").exit_code == 0
    r = vtvl(live, "mode", "land", "--json")
    assert r.exit_code == 0 and json.loads(r.stdout)["mode"] == "land"
    assert live.fs.state.mode == FlightMode.LAND
    r = vtvl(live, "disarm", "--force")
    assert r.exit_code == 0 and "disarm --force: accepted" in r.stdout
    assert live.fs.state.mode == FlightMode.DISARMED


@pytest.mark.parametrize("args, message", [
    (["arm", "--connect", "udpout:nonsense"], "bad --connect URL"),
    (["arm", "--connect", "bogus:1.2.3.4:5"], "bad --connect URL"),
    (["kill", "--connect", "serial:/dev/does-not-exist-vtvl:115200"], "cannot open"),
    (["setpoint", "--alt", "1", "--throttle", "0.2"], "exclusive"),
    (["setpoint", "--east", "1"], "--east and --north go together"),
    (["setpoint"], "nothing to send"),
    (["setpoint", "--pitch", "1e30"], "no vehicle accepts this setpoint"),
    (["setpoint", "--pitch", "86"], "SP_TILT_MAX"),
    (["setpoint", "--alt", "1e38"], "SP_ALT_MAX"),
    (["setpoint", "--alt", "-1e38"], "SP_ALT_MAX"),
    (["setpoint", "--east", "1e9", "--north", "0"], "SP_POS_MAX"),
])
def test_usage_errors_are_one_line_exit_2(args, message):
    r = runner.invoke(app, args)
    assert r.exit_code == EXIT_USAGE, r.output
    assert message in r.stderr
    assert r.stderr.startswith("vtvl: error:") and len(r.stderr.strip().splitlines()) == 1
    assert "Traceback" not in r.output


def test_no_vehicle_is_a_timeout_exit_4(monkeypatch):
    import socket

    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))   # a port nobody answers on
    port = s.getsockname()[1]
    monkeypatch.setattr(vehicle_link, "ANSWER_WAIT_S", 0.3)
    try:
        r = runner.invoke(app, ["arm", "--connect", f"udpout:127.0.0.1:{port}"])
    finally:
        s.close()
    assert r.exit_code == EXIT_TIMEOUT
    assert "no answer from a vehicle" in r.stderr and "Traceback" not in r.output


@pytest.mark.parametrize("cmd", [["arm"], ["disarm"], ["kill"], ["mode"], ["setpoint"],
                                 ["calibrate"], ["params", "list"], ["params", "get"],
                                 ["params", "set"], ["params", "save"], ["params", "load"],
                                 ["params", "diff"], ["tune", "step"], ["tune", "auto"]])
def test_every_command_has_help_with_an_example(cmd):
    r = runner.invoke(app, [*cmd, "--help"])
    assert r.exit_code == 0
    assert "Example" in r.stdout and "vtvl " + cmd[0] in r.stdout


def test_shell_completion_is_offered():
    r = runner.invoke(app, ["--help"])
    assert "--install-completion" in r.stdout
    for name in ("arm", "disarm", "kill", "mode", "setpoint", "calibrate", "tune"):
        assert name in r.stdout
