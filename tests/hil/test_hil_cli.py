"""``vtvl sitl``, ``vtvl hil`` and ``vtvl firmware`` through the real CLI (CliRunner),
against the really compiled firmware: over UDP, and over a pty null-modem with the SITL
build in ``--serial`` mode as the stand-in for the board on USB serial."""

from __future__ import annotations

import json
import re

from typer.testing import CliRunner

from groundstation.commands.main import app
from groundstation.hil.firmware import sha256_file
from groundstation.hil.sitl import SitlProcess

runner = CliRunner()


def _one_line_error(res, code=2):
    assert res.exit_code == code, res.output
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("vtvl: error: "), res.stderr
    return lines[0]


def test_vtvl_sitl_headless_json(sitl_binary, tmp_path):
    tlog = tmp_path / "hover.tlog"
    res = runner.invoke(app, ["sitl", "--headless", "--json", "--scenario", "hover",
                              "--duration", "1", "--seed", "2", "--tlog", str(tlog),
                              "--firmware", str(sitl_binary)])
    assert res.exit_code == 0, res.output
    m = json.loads(res.stdout)
    assert m["flight_software"] == "sitl" and m["scenario"] == "hover" and m["seed"] == 2
    assert m["firmware_sha256"] == sha256_file(sitl_binary)
    for key in ("attitude_error_rms_deg", "altitude_error_rms_m", "position_drift_m",
                "crashed", "real_time_factor", "wall_time_s", "sim_duration_s"):
        assert key in m
    assert tlog.stat().st_size > 0


def test_vtvl_sitl_text_output_and_save_note(sitl_binary, tmp_path):
    res = runner.invoke(app, ["sitl", "--headless", "--scenario", "hover", "--duration",
                              "0.5", "--tlog", str(tmp_path / "a.tlog"), "--firmware",
                              str(sitl_binary), "--save", str(tmp_path / "a.rrd")])
    assert res.exit_code == 0, res.output
    assert re.search(r"flight_software\s+sitl", res.stdout)
    assert "firmware_sha256" in res.stdout and "event" in res.stdout
    # the dashboard (groundstation.dashboard) writes the recording, or it says why not
    assert (tmp_path / "a.rrd").exists() or "nothing saved" in res.output


def test_vtvl_sitl_bad_input(tmp_path):
    assert "unknown scenario" in _one_line_error(
        runner.invoke(app, ["sitl", "--headless", "--scenario", "no-such"]))
    _one_line_error(runner.invoke(app, ["sitl", "--headless", "--scenario", "hover",
                                        "--speed", "-1"]))
    assert "no such SITL binary" in _one_line_error(
        runner.invoke(app, ["sitl", "--headless", "--scenario", "hover", "--firmware",
                            str(tmp_path / "nope")]))
    assert ".rrd" in _one_line_error(
        runner.invoke(app, ["sitl", "--headless", "--scenario", "hover", "--save",
                            str(tmp_path / "x.png")]))


def test_vtvl_hil_missing_serial_port(tmp_path):
    line = _one_line_error(runner.invoke(app, ["hil", "--headless", "--connect",
                                               f"serial:{tmp_path / 'ttyACM9'}:115200"]))
    assert "ttyACM9" in line
    _one_line_error(runner.invoke(app, ["hil", "--connect", "serial:/dev/x:12345"]))
    _one_line_error(runner.invoke(app, ["hil", "--connect", "bogus:thing"]))


def test_vtvl_hil_over_a_pty_against_the_sitl_serial_build(sitl_binary, null_modem,
                                                           tmp_path):
    """The SITL build in --serial mode on one end of a pty null-modem is the stand-in
    for the Teensy on USB serial; ``vtvl hil`` opens the other end as a serial port."""
    board_tty, host_tty = null_modem.paths
    with SitlProcess(sitl_binary, serial=board_tty) as board:
        res = runner.invoke(app, ["hil", "--connect", f"serial:{host_tty}:115200",
                                  "--headless", "--json", "--scenario", "hover",
                                  "--duration", "1", "--speed", "0", "--tlog",
                                  str(tmp_path / "hil.tlog")])
        alive = board.alive()
    assert res.exit_code == 0, res.output
    assert alive
    m = json.loads(res.stdout)
    assert m["flight_software"] == "hil" and m["connect"] == f"serial:{host_tty}:115200"
    assert not m["crashed"] and m["armed"]
    assert {e["action"] for e in m["events"]} == {"calibrate", "arm", "mode", "setpoint"}
    counts = re.search(r"hil_in=(\d+) hil_out=(\d+)", board.exit_summary)
    assert counts and int(counts.group(1)) == int(counts.group(2)) == \
        int(round(m["sim_duration_s"] / 0.002))
    assert null_modem.bytes[0] > 0 and null_modem.bytes[1] > 0


def test_vtvl_hil_no_board_answers(null_modem, tmp_path):
    line = _one_line_error(runner.invoke(app, ["hil", "--connect",
                                               f"serial:{null_modem.paths[1]}",
                                               "--headless", "--heartbeat-timeout", "0.5",
                                               "--tlog", str(tmp_path / "none.tlog")]),
                           code=4)
    assert "board" in line


def test_vtvl_firmware_build_and_gen(sitl_build):
    res = runner.invoke(app, ["firmware", "build", "--target", "vtvl_sitl", "--build-dir",
                              str(sitl_build.build_dir), "--generated",
                              str(sitl_build.generated_dir), "--json"])
    assert res.exit_code == 0, res.output
    info = json.loads(res.stdout)
    assert info["rebuilt"] is False                      # incremental: nothing changed
    assert info["sitl_sha256"] == sha256_file(sitl_build.sitl)
    res = runner.invoke(app, ["firmware", "gen", "--out", str(sitl_build.generated_dir)])
    assert res.exit_code == 0, res.output
    assert (sitl_build.generated_dir / "vtvl_params.h").is_file()
    assert (sitl_build.generated_dir / "mavlink" / "vtvl" / "mavlink.h").is_file()
    _one_line_error(runner.invoke(app, ["firmware", "build", "--target", "nope"]))
