"""`vtvl log list|download|delete|merge` against a live SIL vehicle; replay of a download."""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

import pytest
from olkit import Live
from typer.testing import CliRunner

from groundstation.commands.main import app
from groundstation.link.log_download import LogDownloader
from groundstation.link.tlog import TlogReader
from groundstation.link.tlog_merge import frame_source

runner = CliRunner()


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli")
    # real time: the vehicle clock then runs at the ground clock's rate (a sped-up SIL
    # vehicle paced by sleeps runs at a jittery rate no clock line can follow)
    live = Live(d / "card", ground_tlog=d / "ground.tlog", speed=1.0)
    (d / "card").mkdir()
    try:
        path = live.fly_one_log(armed_s=1.0)
        yield live, path, d
    finally:
        live.close()


def _vtvl(*args: str):
    return runner.invoke(app, list(args))


def test_cli_list_download_delete(session, tmp_path):
    live, path, _d = session
    url = f"udpout:127.0.0.1:{live.port}"
    r = _vtvl("log", "list", "--connect", url, "--json")
    assert r.exit_code == 0, r.output
    info = json.loads(r.stdout)
    assert info["protocol"] == "ftp"
    assert [(e["id"], e["size"]) for e in info["logs"]] == [(int(path.stem),
                                                             path.stat().st_size)]
    out = tmp_path / "dl.tlog"
    r = _vtvl("log", "download", path.stem.lstrip("0"), "-o", str(out), "--connect", url,
              "--json")
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)["verified"] == "size+crc32"
    assert out.read_bytes() == path.read_bytes()
    r = _vtvl("log", "download", path.name, "-o", str(tmp_path / "dl2.tlog"), "--connect",
              url, "--protocol", "log")
    assert r.exit_code == 0, r.output
    assert (tmp_path / "dl2.tlog").read_bytes() == path.read_bytes()
    extra = path.with_name("00777.tlog")
    extra.write_bytes(b"x" * 10)
    r = _vtvl("log", "delete", "777", "--connect", url)
    assert r.exit_code == 0, r.output
    assert not extra.exists() and path.exists()


@pytest.mark.parametrize("args, text", [
    (("log", "download", "abc", "--connect", "{url}"), "bad log 'abc'"),
    (("log", "download", "0", "--connect", "{url}"), "bad log id 0"),
    (("log", "download", "99", "-o", "{tmp}/x.tlog", "--connect", "{url}"), "no log 00099"),
    (("log", "download", "1", "-o", "/nonexistent/dir/x.tlog", "--connect", "{url}"),
     "no such directory"),
    (("log", "delete", "--connect", "{url}"), "give one log id or name, or --all"),
    (("log", "list", "--connect", "bogus:url"), "bad --connect URL"),
    (("log", "merge", "{tmp}/missing.tlog", "{tmp}/missing2.tlog", "-o", "{tmp}/o.tlog"),
     "no such file"),
])
def test_cli_bad_input_is_one_line_exit_2(session, tmp_path, args, text):
    live, _path, _d = session
    args = [a.format(url=f"udpout:127.0.0.1:{live.port}", tmp=tmp_path) for a in args]
    r = _vtvl(*args)
    assert r.exit_code == 2, r.output
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("vtvl: error: ") and text in lines[0], lines


def test_merge_keeps_onboard_data_and_ground_commands(session, tmp_path):
    live, path, d = session
    live.writer.flush()
    out = tmp_path / "merged.tlog"
    r = _vtvl("log", "merge", str(path), str(d / "ground.tlog"), "-o", str(out), "--json")
    assert r.exit_code == 0, r.output
    rep = json.loads(r.stdout)
    assert rep["clock"]["method"] == "vehicle timestamps"
    onboard = list(TlogReader(path))
    ground = list(TlogReader(d / "ground.tlog"))
    merged = list(TlogReader(out))
    times = [m.time_us for m in merged]
    assert times == sorted(times)
    mf = Counter(m.frame for m in merged)
    # every on-board vehicle record is there (on-board data wins)
    for rec in onboard:
        if frame_source(rec.frame)[0] == 1:
            assert mf[rec.frame] >= 1
    # the ground station's commands and heartbeats are kept, once each
    gcs_cmds = [g.frame for g in ground if g.msg.get_type() == "COMMAND_LONG"
                and frame_source(g.frame) == (255, 190)]
    assert len(gcs_cmds) >= 2 and all(mf[f] == 1 for f in gcs_cmds)
    gcs_hb = [g.frame for g in ground if g.msg.get_type() == "HEARTBEAT"
              and frame_source(g.frame)[0] == 255]
    assert gcs_hb and all(mf[f] >= 1 for f in gcs_hb)
    assert rep["dropped_onboard_commands"] >= 2
    # the vehicle clock is mapped onto the ground clock: an on-board VTVL_STATE lands at
    # or just before the moment the ground station received the same state
    got = {g.msg.time_usec: g.time_us for g in ground if g.msg.get_type() == "VTVL_STATE"}
    merged_state = {m.msg.time_usec: m.time_us for m in merged
                    if m.msg.get_type() == "VTVL_STATE"}
    common = [t for t in got if t in merged_state]
    assert len(common) > 20
    lag_ms = [(got[t] - merged_state[t]) / 1e3 for t in common]
    assert min(lag_ms) > -1.0 and sorted(lag_ms)[len(lag_ms) // 2] < 100.0


def test_downloaded_log_replays_with_the_mirror(session, tmp_path):
    live, path, _d = session
    try:
        import groundstation.commands.replay_cmd  # noqa: F401
    except ImportError:
        pytest.skip("vtvl replay is not there yet")
    with LogDownloader(live.gcs) as dl:
        dl.download(int(path.stem), tmp_path / "dl.tlog")
    r = _vtvl("replay", str(tmp_path / "dl.tlog"), "--save", str(tmp_path / "x.rrd"),
              "--mirror", "--json")
    assert r.exit_code == 0, r.output
    info = json.loads(r.stdout)
    n_imu = sum(1 for rec in TlogReader(path) if rec.msg.get_type() == "HIGHRES_IMU")
    assert info["records"] == len(list(TlogReader(path)))
    assert info["mirror"]["available"] and info["mirror"]["mode"] == "lossless"
    assert info["mirror"]["steps"] >= n_imu - 1
    assert Path(tmp_path / "x.rrd").stat().st_size > 0
