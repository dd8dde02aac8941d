"""CLI: vtvl linkage optimize/table, vtvl params defaults."""

from __future__ import annotations

import json

from typer.testing import CliRunner

from groundstation.commands.main import app

runner = CliRunner()


def test_linkage_optimize_json_reproduces_fig9():
    r = runner.invoke(app, ["linkage", "optimize", "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.output)
    assert abs(d["coupler_mm"] - 142.8088) < 0.01
    assert abs(d["crank_center_deg"] + 164.94) < 0.01
    assert abs(d["residuals_deg"]["center"]) < 1e-6


def test_linkage_table_text_json_and_plot(tmp_path):
    r = runner.invoke(app, ["linkage", "table"])
    assert r.exit_code == 0 and "max |error|" in r.output
    png = tmp_path / "t.png"
    r = runner.invoke(app, ["linkage", "table", "--json", "--step", "10", "--plot", str(png)])
    assert r.exit_code == 0, r.output
    d = json.loads(r.output)
    assert len(d["rows"]) == 13 and 1.1 < d["max_linear_error_deg"] < 1.3
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_linkage_table_bad_input_is_one_line_exit_2(tmp_path):
    for args in (["--step", "0"], ["--plot", str(tmp_path / "x.jpg")],
                 ["--plot", str(tmp_path / "missing" / "x.png")]):
        r = runner.invoke(app, ["linkage", "table", *args])
        assert r.exit_code == 2
        assert "vtvl: error:" in r.output and "Traceback" not in r.output


def test_params_defaults():
    r = runner.invoke(app, ["params", "defaults", "--json"])
    assert r.exit_code == 0
    d = json.loads(r.output)
    names = {p["name"] for p in d["params"]}
    assert {"ATT_ROLL_P", "FS_IMU_TIMEOUT", "SERVO_US_DEG"} <= names
    r = runner.invoke(app, ["params", "defaults", "--set", "paper", "--json"])
    vals = {p["name"]: p["value"] for p in json.loads(r.output)["params"]}
    assert vals["RATE_PITCH_P"] == 0.12
    r = runner.invoke(app, ["params", "defaults"])
    assert r.exit_code == 0 and "ATT_PITCH_P" in r.output
    r = runner.invoke(app, ["params", "defaults", "--set", "nope"])
    assert r.exit_code == 2 and "unknown parameter set" in r.output
