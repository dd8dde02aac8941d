"""CLI: vtvl params list/get/set/save/load/diff against a live SIL vehicle over UDP."""

from __future__ import annotations

import json
import tomllib

import live_sil
import pytest
from typer.testing import CliRunner

from groundstation.commands.errors import EXIT_REFUSED, EXIT_USAGE
from groundstation.commands.main import app
from groundstation.gnc_mirror.params import PARAM_DEFS

runner = CliRunner()


@pytest.fixture
def live():
    v = live_sil.start()
    yield v
    live_sil.stop(v)


def vtvl(live, *args):
    return runner.invoke(app, ["params", *args, "--connect", live.url])


def test_list_get_set_and_refusal(live):
    r = vtvl(live, "list", "--json")
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert d["count"] == len(PARAM_DEFS) == len(live.fs.params)
    by_name = {p["name"]: p for p in d["params"]}
    assert by_name["ATT_PITCH_P"]["value"] == live.fs.params["ATT_PITCH_P"]
    assert by_name["ARM_CHECKS"]["integer"] and by_name["ARM_CHECKS"]["value"] == 63
    assert by_name["AHRS_BETA"]["value"] == 0.08   # shortest float32 decimal, not 0.0799..
    r = vtvl(live, "list")
    assert r.exit_code == 0 and "RATE_PITCH_D" in r.stdout and "parameters" in r.stdout

    r = vtvl(live, "get", "att_pitch_p")     # names are case-insensitive
    assert r.exit_code == 0 and r.stdout.strip() == f"ATT_PITCH_P = {live.fs.params['ATT_PITCH_P']}"
    r = vtvl(live, "set", "ATT_PITCH_P", "4.5")
    assert r.exit_code == 0 and "ATT_PITCH_P = 4.5 (was" in r.stdout, r.output
    assert live.fs.params["ATT_PITCH_P"] == pytest.approx(4.5)
    r = vtvl(live, "set", "ATT_PITCH_P", "1e6", "--json")
    assert r.exit_code == EXIT_REFUSED
    d = json.loads(r.stdout)
    assert d["status"] == "refused" and d["value"] == 4.5
    assert "outside" in d["reason"]           # the vehicle's STATUSTEXT reason
    assert "refused 1e+06, the vehicle keeps 4.5" in r.stderr
    assert live.fs.params["ATT_PITCH_P"] == pytest.approx(4.5)
    r = vtvl(live, "get", "ATT_PICH_P")
    assert r.exit_code == EXIT_USAGE and "did you mean ATT_PITCH_P" in r.stderr


def test_save_load_diff_round_trip_with_refused_values(live, tmp_path):
    saved = tmp_path / "vehicle.toml"
    r = vtvl(live, "save", str(saved))
    assert r.exit_code == 0, r.output
    values = tomllib.loads(saved.read_text())["params"]
    assert len(values) == len(PARAM_DEFS)
    assert values["AHRS_BETA"] == 0.08 and values["ARM_CHECKS"] == 63
    r = vtvl(live, "diff", str(saved))
    assert r.exit_code == 0 and "0 differ" in r.stdout, r.output

    edit = tmp_path / "edit.toml"
    new_p = values["ATT_PITCH_P"] + 0.25        # the defaults are being retuned: relative
    edit.write_text(f"[params]\nATT_PITCH_P = {new_p}\nRATE_PITCH_D = 0.9\n"
                    f"ALT_P = {values['ALT_P']}\nNOT_A_PARAM = 1.0\n")
    before_d = live.fs.params["RATE_PITCH_D"]
    r = vtvl(live, "diff", str(edit), "--json")
    assert r.exit_code == 1
    rows = {row["name"]: row for row in json.loads(r.stdout)["rows"]}
    assert set(rows) == {"ATT_PITCH_P", "RATE_PITCH_D", "NOT_A_PARAM"}
    assert rows["NOT_A_PARAM"]["status"] == "not on vehicle"

    r = vtvl(live, "load", str(edit))
    assert r.exit_code == EXIT_REFUSED, r.output
    assert f"RATE_PITCH_D     REFUSED: 0.9, vehicle keeps {values['RATE_PITCH_D']}" in r.stdout
    assert "outside [0, 0.5]" in r.stdout     # the vehicle's reason
    assert "NOT_A_PARAM      UNKNOWN" in r.stdout
    assert "1 set, 1 unchanged, 2 not applied" in r.stdout
    assert "RATE_PITCH_D (refused)" in r.stderr and "NOT_A_PARAM (unknown)" in r.stderr
    assert live.fs.params["ATT_PITCH_P"] == pytest.approx(new_p)
    assert live.fs.params["RATE_PITCH_D"] == before_d      # never a silent wrong value

    r = vtvl(live, "diff", str(edit))
    assert r.exit_code == 1
    assert "RATE_PITCH_D" in r.stdout and "ATT_PITCH_P" not in r.stdout
    r = vtvl(live, "diff", str(saved), "--json")
    rows = {row["name"]: row for row in json.loads(r.stdout)["rows"]}
    assert set(rows) == {"ATT_PITCH_P"}
    assert rows["ATT_PITCH_P"]["vehicle"] == pytest.approx(new_p)

    r = vtvl(live, "load", str(saved), "--json")     # back to the saved values
    assert r.exit_code == 0, r.output
    status = {x["name"]: x["status"] for x in json.loads(r.stdout)["results"]}
    assert status["ATT_PITCH_P"] == "set" and list(status.values()).count("set") == 1
    assert vtvl(live, "diff", str(saved)).exit_code == 0


def test_load_refuses_disarmed_only_parameters_while_armed(live, tmp_path):
    live.wait_sim(lambda: not live.fs.state.calibrating and live.t_s > 0.5)
    assert runner.invoke(app, ["arm", "--connect", live.url]).exit_code == 0
    f = tmp_path / "servo.toml"
    servo = live.fs.params["SERVO_US_DEG"] + 0.5
    roll_p = live.fs.params["ATT_ROLL_P"] + 0.5
    f.write_text(f"[params]\nSERVO_US_DEG = {servo}\nATT_ROLL_P = {roll_p}\n")
    r = vtvl(live, "load", str(f), "--json")
    assert r.exit_code == EXIT_REFUSED
    res = {x["name"]: x for x in json.loads(r.stdout)["results"]}
    assert res["SERVO_US_DEG"]["status"] == "refused"
    assert "armed" in res["SERVO_US_DEG"]["reason"]
    assert res["ATT_ROLL_P"]["status"] == "set"
    assert live.fs.params["SERVO_US_DEG"] == pytest.approx(servo - 0.5)
    assert live.fs.params["ATT_ROLL_P"] == pytest.approx(roll_p)


def test_bad_files_are_one_line_usage_errors(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[params]\nATT_PITCH_P = 'x'\n")
    for args in (["load", str(tmp_path / "missing.toml")], ["diff", str(bad)]):
        r = runner.invoke(app, ["params", *args, "--connect", "udpout:127.0.0.1:9"])
        assert r.exit_code == EXIT_USAGE, r.output
        assert r.stderr.startswith("vtvl: error:") and "Traceback" not in r.output
