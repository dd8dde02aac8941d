"""``vtvl stream URL`` / ``vtvl connect URL`` against a live SIL vehicle on real UDP."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from typer.testing import CliRunner

from groundstation.commands.main import app
from groundstation.dashboard import paths as P
from groundstation.link.tlog import index_tlog
from groundstation.sil.serve import ServedVehicle, ServeOptions

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "dashboard"))
from dashkit import read_rrd  # noqa: E402

runner = CliRunner()


def test_stream_a_live_sil_vehicle_records_plots_and_mirrors(tmp_path):
    served = ServedVehicle("udpin:127.0.0.1:0", options=ServeOptions(speed=1.0, seed=2))
    port = served.conn.local_address[1]
    with served:
        deadline = time.monotonic() + 5
        while served.vehicle.t_s < 0.3 and time.monotonic() < deadline:
            time.sleep(0.01)  # join a vehicle that booted before us, as a real one has
        res = runner.invoke(app, ["stream", f"udpout:127.0.0.1:{port}", "--duration", "3",
                                  "--save", str(tmp_path / "s.rrd"), "--tlog",
                                  str(tmp_path / "s.tlog"), "--mirror-mode", "lossless",
                                  "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert out["messages"] > 1500 and out["by_type"]["HIGHRES_IMU"] > 500
    m = out["mirror"]
    assert m["available"] and m["mode"] == "lossless" and m["states_compared"] > 100
    assert m["alarms"] == 0 and "joined" in m["note"], m   # booted before we connected
    # the tlog has the vehicle's stream and our mirror-mode command
    idx = index_tlog(tmp_path / "s.tlog")
    assert len(idx) > 1500
    temporal, static, blueprints = read_rrd(tmp_path / "s.rrd")
    for path in (P.PWM, P.MIRROR_ATTITUDE, P.MIRROR_PWM, P.LOG_MIRROR, P.LOG_COMMANDS):
        assert "/" + path in temporal, path
    att = temporal["/" + P.MIRROR_ATTITUDE].values()
    assert len(att) == m["states_compared"]
    texts = [x[0] for x in temporal["/" + P.LOG_MIRROR].values("TextLog:text")]
    assert any(t.startswith("mirror (lossless)") for t in texts)
    cmds = [x[0] for x in temporal["/" + P.LOG_COMMANDS].values("TextLog:text")]
    assert any("mirror mode lossless: accepted" in t for t in cmds)
    assert blueprints >= 1


def test_connect_alias_prints_the_summary_in_text(tmp_path):
    served = ServedVehicle("udpin:127.0.0.1:0", options=ServeOptions(speed=1.0, seed=1))
    port = served.conn.local_address[1]
    with served:
        res = runner.invoke(app, ["connect", f"udpout:127.0.0.1:{port}", "--duration", "1",
                                  "--save", str(tmp_path / "c.rrd"), "--tlog",
                                  str(tmp_path / "c.tlog"), "--no-mirror"])
    assert res.exit_code == 0, res.output
    assert "messages" in res.stdout and "mirror: off" in res.stdout
    assert f"tlog: {tmp_path / 'c.tlog'}" in res.stdout
    assert (tmp_path / "c.rrd").stat().st_size > 0


def test_stream_bad_url_and_silence_are_one_line_errors(tmp_path):
    res = runner.invoke(app, ["stream", "bogus:nowhere"])
    assert res.exit_code == 2 and res.output.count("\n") == 1 and "bad URL" in res.output
    res = runner.invoke(app, ["stream", "udpout:127.0.0.1:1", "--save", str(tmp_path / "x.txt")])
    assert res.exit_code == 2 and ".rrd" in res.output
    res = runner.invoke(app, ["stream", "udpout:127.0.0.1:9", "--wait", "0.3", "--tlog",
                              str(tmp_path / "n.tlog")])
    assert res.exit_code == 4 and "no answer" in res.output
    assert not (tmp_path / "n.tlog").exists()
