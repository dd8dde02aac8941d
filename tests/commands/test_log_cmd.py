"""``vtvl log info``: summary of real .tlog files, damaged ones too, via CliRunner."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from groundstation import dialect
from groundstation.commands.main import app
from groundstation.link.tlog import TlogWriter

mod = dialect.load()
T0_US = 1_700_000_000_000_000
runner = CliRunner()


def _log(path, gap_after: int | None = None, n: int = 40) -> list[bytes]:
    mav = mod.MAVLink(None, srcSystem=1, srcComponent=1)
    frames = []
    t = T0_US
    with TlogWriter(path) as w:
        for i in range(n):
            f = (mav.heartbeat_encode(9, 0, 1, 2, 3) if i % 4 == 0
                 else mav.vtvl_tof_encode(i, 1.0, 1)).pack(mav)
            frames.append(f)
            w.write(f, t)
            t += 2_500_000 if gap_after is not None and i == gap_after else 100_000
    return frames


def test_info_json_counts_duration_and_gaps(tmp_path):
    path = tmp_path / "ok.tlog"
    _log(path, gap_after=19)
    res = runner.invoke(app, ["log", "info", str(path), "--json"])
    assert res.exit_code == 0, res.output
    assert res.stderr == ""
    info = json.loads(res.stdout)
    assert info["records"] == 40
    assert info["messages"] == {"VTVL_TOF": 30, "HEARTBEAT": 10}
    assert info["duration_s"] == pytest.approx(38 * 0.1 + 2.5)
    assert info["start_time_us"] == T0_US
    assert len(info["gaps"]) == 1
    assert info["gaps"][0]["duration_s"] == pytest.approx(2.5)
    assert info["gaps"][0]["after_s"] == pytest.approx(1.9)
    assert info["corrupt_records"] == 0 and not info["truncated"]
    assert info["start_utc"].startswith("2023-11-14T22:13:20")


def test_info_text(tmp_path):
    path = tmp_path / "ok.tlog"
    _log(path)
    res = runner.invoke(app, ["log", "info", str(path)])
    assert res.exit_code == 0
    assert "records:   40" in res.stdout and "VTVL_TOF" in res.stdout
    assert "gaps > 1 s: 0" in res.stdout


def test_damaged_log_exits_0_with_warnings_on_stderr(tmp_path):
    path = tmp_path / "bad.tlog"
    frames = _log(path)
    raw = bytearray(path.read_bytes())
    raw[8 + len(frames[0]) + 8 + 11] ^= 0x55  # payload of record 1: CRC fails
    path.write_bytes(bytes(raw[:-3]))           # and a truncated last record
    res = runner.invoke(app, ["log", "info", str(path), "--json"])
    assert res.exit_code == 0
    info = json.loads(res.stdout)
    assert info["records"] == 38 and info["corrupt_records"] == 1 and info["truncated"]
    warnings = [line for line in res.stderr.splitlines() if line]
    assert len(warnings) == 2
    assert all(line.startswith("vtvl: warning: ") for line in warnings)
    assert "Traceback" not in res.stderr


@pytest.mark.parametrize("make", ["missing", "directory", "garbage"])
def test_unreadable_file_exits_2_with_one_line(tmp_path, make):
    path = tmp_path / "x.tlog"
    if make == "directory":
        path.mkdir()
    elif make == "garbage":
        path.write_text("no frames here\n" * 10)
    res = runner.invoke(app, ["log", "info", str(path)])
    assert res.exit_code == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("vtvl: error: ")
    assert res.exception is None or isinstance(res.exception, SystemExit)
