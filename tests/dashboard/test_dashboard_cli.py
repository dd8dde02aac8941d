"""``vtvl replay`` through CliRunner: exit codes, one-line errors, the recording."""

from __future__ import annotations

import json

from dashkit import read_rrd, write_mirror_tlog
from typer.testing import CliRunner

from groundstation.commands.main import app
from groundstation.dashboard import paths as P
from groundstation.dashboard.demo_log import write_demo_tlog

runner = CliRunner()


def test_replay_saves_rrd(tmp_path):
    tlog, rrd = tmp_path / "f.tlog", tmp_path / "out" / "f.rrd"
    write_demo_tlog(tlog, 2.0)
    res = runner.invoke(app, ["replay", str(tlog), "--save", str(rrd)])
    assert res.exit_code == 0, res.output
    assert "attitude from VTVL_STATE" in res.stdout and str(rrd) in res.stdout
    temporal, _static, blueprints = read_rrd(rrd)
    assert blueprints == 1 and "/" + P.PWM in temporal


def test_replay_json_and_common_dialect(tmp_path):
    tlog, rrd = tmp_path / "a.tlog", tmp_path / "a.rrd"
    write_demo_tlog(tlog, 2.0, common_only=True)
    res = runner.invoke(app, ["replay", str(tlog), "--save", str(rrd), "--json"])
    assert res.exit_code == 0, res.output
    info = json.loads(res.stdout)
    assert info["attitude_source"] == "ATTITUDE" and info["vtvl_dialect"] is False
    assert info["messages"]["ATTITUDE"] == 20 and info["rrd"] == str(rrd)


def test_missing_and_unreadable_files_exit_2(tmp_path):
    res = runner.invoke(app, ["replay", str(tmp_path / "nope.tlog"), "--save",
                              str(tmp_path / "x.rrd")])
    assert res.exit_code == 2
    assert res.stderr.strip().count("\n") == 0 and "nope.tlog" in res.stderr
    junk = tmp_path / "junk.tlog"
    junk.write_bytes(bytes(range(256)) * 20)
    res = runner.invoke(app, ["replay", str(junk), "--save", str(tmp_path / "y.rrd")])
    assert res.exit_code == 2 and "no MAVLink record" in res.stderr
    res = runner.invoke(app, ["replay", str(tmp_path), "--save", str(tmp_path / "z.rrd")])
    assert res.exit_code == 2 and "directory" in res.stderr


def test_truncated_log_warns_and_exits_0(tmp_path):
    tlog = tmp_path / "t.tlog"
    write_demo_tlog(tlog, 1.0)
    data = tlog.read_bytes()
    tlog.write_bytes(data[:-5])
    res = runner.invoke(app, ["replay", str(tlog), "--save", str(tmp_path / "t.rrd")])
    assert res.exit_code == 0
    assert "vtvl: warning:" in res.stderr and "truncated" in res.stderr


def test_mirror_option_reports_divergence(tmp_path):
    good, bad = tmp_path / "good.tlog", tmp_path / "bad.tlog"
    write_mirror_tlog(good, 2.5)
    write_mirror_tlog(bad, 2.5, tamper_pwm_after_s=2.0)
    res = runner.invoke(app, ["replay", str(good), "--mirror", "--save", str(tmp_path / "g.rrd"),
                              "--json"])
    assert res.exit_code == 0, res.output
    m = json.loads(res.stdout)["mirror"]
    assert m["available"] and m["mode"] == "lossless" and m["alarms"] == 0
    assert m["max_pwm_err_us"] == 0.0 and m["max_attitude_err_deg"] < 1e-4
    res = runner.invoke(app, ["replay", str(bad), "--mirror", "--save", str(tmp_path / "b.rrd")])
    assert res.exit_code == 0
    assert "1 alarm(s)" in res.stdout and "PWM divergence max 40.0 us" in res.stdout


def test_help_has_examples():
    res = runner.invoke(app, ["replay", "--help"])
    assert res.exit_code == 0
    assert "vtvl replay flight.tlog --save flight.rrd" in res.stdout
