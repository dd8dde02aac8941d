"""Clumsy and damaged inputs of the ground station's file commands, through the real CLI.

Every bad input is one ``vtvl: error: ...`` line on stderr and exit 2; a damaged but
readable log is read with ``vtvl: warning: ...`` lines and exit 0; no input is ever
overwritten. Logs are real .tlog files (the demo flight, and hand-made on-board and
ground logs); the commands that could block (a FIFO) or eat memory (``/dev/zero``, a stamp
that once sized an array) run as a subprocess with a deadline and a bounded address space.
"""

from __future__ import annotations

import json
import os
import resource
import struct
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from groundstation import dialect
from groundstation.commands.main import app
from groundstation.commands.param_files import load_param_file
from groundstation.dashboard.demo_log import write_demo_tlog
from groundstation.link.tlog import TlogReader, TlogWriter, index_tlog

mod = dialect.load()
runner = CliRunner()
VTVL = str(Path(sys.executable).with_name("vtvl"))
ADDRESS_SPACE_BYTES = 3 << 30      # a subprocess that sizes memory by a stamp fails fast
SUBPROCESS_DEADLINE_S = 120.0

YEAR_3000_US = 32_503_680_000 * 10**6
BAD_STAMPS = {"year 3000": YEAR_3000_US, "1e18 us": 10**18, "2**63": 2**63}
T0_US = 1_700_000_000_000_000
BOOT_US = 5_000_000


# --- helpers ---------------------------------------------------------------------------
def _vtvl(*args: str):
    return runner.invoke(app, [str(a) for a in args])


def _limit_memory() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (ADDRESS_SPACE_BYTES, ADDRESS_SPACE_BYTES))


def _vtvl_process(*args: str) -> subprocess.CompletedProcess:
    """The installed ``vtvl`` in its own process, memory bounded, with a deadline."""
    env = dict(os.environ, VTVL_PURE_PYTHON="1")   # no stale-build note on stderr
    return subprocess.run([VTVL, *map(str, args)], capture_output=True, text=True, env=env,
                          timeout=SUBPROCESS_DEADLINE_S, preexec_fn=_limit_memory,
                          stdin=subprocess.DEVNULL, check=False)


def _lines(text: str) -> list[str]:
    return [ln for ln in text.splitlines() if ln.strip()]


def _assert_one_error_line(code: int, stderr: str, *needles: str) -> str:
    lines = _lines(stderr)
    assert code == 2, stderr
    assert len(lines) == 1 and lines[0].startswith("vtvl: error: "), lines
    for n in needles:
        assert n in lines[0], lines[0]
    return lines[0]


def _assert_only_warnings(stderr: str) -> list[str]:
    lines = _lines(stderr)
    assert lines and all(ln.startswith("vtvl: warning: ") for ln in lines), lines
    return lines


def _record_offsets(path: Path) -> list[int]:
    """Byte offset of each record's 8-byte stamp."""
    return [int(o) - 8 for o in index_tlog(path, warn=False).frame_offset]


def _with_record_stamp(src: Path, dst: Path, stamp: int, record: int = 50) -> None:
    raw = bytearray(src.read_bytes())
    at = _record_offsets(src)[record]
    raw[at:at + 8] = struct.pack(">Q", stamp)
    dst.write_bytes(bytes(raw))


def _with_message_field(src: Path, dst: Path, msg_type: str, field: str, value: int,
                        nth: int = 10, keep=lambda rec: True) -> None:
    """Copy of ``src`` (records for which ``keep`` holds) with the ``nth`` ``msg_type``
    re-encoded with ``field = value`` (same source, sequence number and record stamp)."""
    seen = 0
    with TlogWriter(dst) as w:
        for rec in TlogReader(src, warn=False):
            if not keep(rec):
                continue
            frame = rec.frame
            if rec.msg.get_type() == msg_type:
                if seen == nth:
                    mav = mod.MAVLink(None, srcSystem=rec.msg.get_srcSystem(),
                                      srcComponent=rec.msg.get_srcComponent())
                    mav.seq = rec.msg.get_seq()
                    setattr(rec.msg, field, value)
                    frame = rec.msg.pack(mav)
                seen += 1
            w.write(frame, rec.time_us)


def _timeline_span_s(rrd: Path, timeline: str) -> float:
    """Latest minus earliest time [s] on ``timeline`` over the recording's rows."""
    import pyarrow as pa
    from rerun.chunk import RrdReader

    lo, hi = float("inf"), float("-inf")
    for chunk in RrdReader(rrd).stream():
        if chunk.is_static:
            continue
        batch = chunk.to_record_batch()
        if timeline in batch.schema.names:
            ns = batch.column(timeline).cast(pa.int64()).to_pylist()
            lo, hi = min(lo, min(ns) / 1e9), max(hi, max(ns) / 1e9)
    return hi - lo


def _replay_json(tlog: Path, rrd: Path, *extra: str):
    res = _vtvl("replay", tlog, "--save", rrd, "--json", *extra)
    assert "Traceback" not in res.output
    return res


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    """The demo flight and what its undamaged replay shows."""
    d = tmp_path_factory.mktemp("demo")
    tlog = d / "demo.tlog"
    write_demo_tlog(tlog, 2.0)
    res = _replay_json(tlog, d / "demo.rrd")
    assert res.exit_code == 0 and res.stderr == "", res.output
    info = json.loads(res.stdout)
    spans = {tl: _timeline_span_s(d / "demo.rrd", tl) for tl in ("vehicle_time",
                                                                  "receive_time")}
    return tlog, info, spans


# --- 1. stamps far outside the log -----------------------------------------------------
@pytest.mark.parametrize("stamp", list(BAD_STAMPS.values()), ids=list(BAD_STAMPS))
def test_replay_with_one_record_stamp_far_outside_shows_the_rest(demo, tmp_path, stamp):
    """Was: a 230 GiB array (year 3000) or a ValueError (2**63), as a traceback."""
    tlog, clean, spans = demo
    bad = tmp_path / "bad.tlog"
    _with_record_stamp(tlog, bad, stamp)
    res = _replay_json(bad, tmp_path / "bad.rrd")
    assert res.exit_code == 0, res.output
    warnings = _assert_only_warnings(res.stderr)
    assert any("far outside the rest of the log" in w for w in warnings)
    info = json.loads(res.stdout)
    assert info["records"] == clean["records"]
    assert info["rows_logged"] == clean["rows_logged"]
    assert info["duration_s"] == pytest.approx(clean["duration_s"])
    for timeline, span in spans.items():
        assert _timeline_span_s(tmp_path / "bad.rrd", timeline) <= span + 1.0


def test_paced_replay_with_a_year_3000_stamp_is_not_paced_over_the_gap(demo, tmp_path):
    """Was: np.arange over the stamp range (10**10 s in 0.5 s slices): MemoryError."""
    tlog, clean, _spans = demo
    bad = tmp_path / "bad.tlog"
    _with_record_stamp(tlog, bad, YEAR_3000_US)
    res = _replay_json(bad, tmp_path / "bad.rrd", "--speed", "100")
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout)["rows_logged"] == clean["rows_logged"]


def test_replay_with_the_largest_stamp_runs_in_bounded_memory(demo, tmp_path):
    """2**64 - 1 reads as -1: the link-rate bins once spanned 1970..2023 (13 GiB)."""
    tlog, clean, _spans = demo
    bad = tmp_path / "bad.tlog"
    _with_record_stamp(tlog, bad, 2**64 - 1)
    res = _vtvl_process("replay", bad, "--save", tmp_path / "bad.rrd", "--json")
    assert res.returncode == 0, res.stderr
    _assert_only_warnings(res.stderr)
    assert json.loads(res.stdout)["rows_logged"] == clean["rows_logged"]


@pytest.mark.parametrize("stamp", list(BAD_STAMPS.values()) + [2**64 - 1],
                         ids=list(BAD_STAMPS) + ["2**64-1"])
def test_replay_with_one_message_time_usec_far_outside_drops_that_row(demo, tmp_path, stamp):
    """Was: a NaN vehicle time column, so the SDK refused the whole VTVL_STATE batch
    (RuntimeWarning and RerunWarning on stderr, the attitude plots empty)."""
    tlog, clean, spans = demo
    bad = tmp_path / "bad.tlog"
    _with_message_field(tlog, bad, "VTVL_STATE", "time_usec", stamp)
    res = _replay_json(bad, tmp_path / "bad.rrd")
    assert res.exit_code == 0, res.output
    warnings = _assert_only_warnings(res.stderr)
    assert any("VTVL_STATE time_usec" in w and "dropped" in w for w in warnings)
    info = json.loads(res.stdout)
    assert info["records"] == clean["records"]
    # one VTVL_STATE row fewer in each entity it feeds (state, pose, attitude, rates...)
    assert clean["rows_logged"] - 10 < info["rows_logged"] < clean["rows_logged"]
    assert _timeline_span_s(tmp_path / "bad.rrd", "vehicle_time") <= \
        spans["vehicle_time"] + 1.0


def test_replay_of_another_tools_log_with_one_time_boot_ms_far_off(demo, tmp_path):
    """Common-dialect log (no vtvl messages): one ATTITUDE_QUATERNION 46 days after
    boot, the others seconds after it, is dropped rather than stretching the timeline."""
    tlog, _clean, _spans = demo
    standard = tmp_path / "std.tlog"
    bad = tmp_path / "bad.tlog"

    def keep(rec):
        return not rec.msg.get_type().startswith("VTVL_") and \
            rec.msg.get_type() != "HIGHRES_IMU"

    _with_message_field(tlog, standard, "ATTITUDE_QUATERNION", "time_boot_ms", 1500, keep=keep)
    _with_message_field(tlog, bad, "ATTITUDE_QUATERNION", "time_boot_ms", 4_000_000_000,
                        keep=keep)
    ok = _replay_json(standard, tmp_path / "std.rrd")
    assert ok.exit_code == 0 and json.loads(ok.stdout)["attitude_source"] == \
        "ATTITUDE_QUATERNION"
    res = _replay_json(bad, tmp_path / "bad.rrd")
    assert res.exit_code == 0, res.output
    warnings = _assert_only_warnings(res.stderr)
    assert any("ATTITUDE_QUATERNION time_boot_ms" in w for w in warnings)
    assert _timeline_span_s(tmp_path / "bad.rrd", "vehicle_time") <= \
        _timeline_span_s(tmp_path / "std.rrd", "vehicle_time") + 1.0


@pytest.mark.parametrize("stamp", list(BAD_STAMPS.values()) + [2**64 - 1],
                         ids=list(BAD_STAMPS) + ["2**64-1"])
def test_log_info_leaves_a_damaged_stamp_out_of_the_time_range(demo, tmp_path, stamp):
    tlog, clean, _spans = demo
    bad = tmp_path / "bad.tlog"
    _with_record_stamp(tlog, bad, stamp)
    res = _vtvl("log", "info", bad, "--json")
    assert res.exit_code == 0, res.output
    warnings = _assert_only_warnings(res.stderr)
    assert any("far outside the rest of the log" in w for w in warnings)
    info = json.loads(res.stdout)
    assert info["records"] == clean["records"] and info["outlier_stamps"] == 1
    assert info["duration_s"] == pytest.approx(clean["duration_s"])
    assert info["start_utc"].startswith("2023-11-14") and info["end_utc"].startswith(
        "2023-11-14")
    assert info["gaps"] == []


# --- on-board + ground logs for merge ---------------------------------------------------
def _flight_logs(d: Path, *, ground_stamp: int | None = None, onboard_stamp: int | None = None,
                 message_time: int | None = None, n: int = 200) -> tuple[Path, Path]:
    """An on-board log (vehicle time) and the ground tlog (Unix time, 3 ms latency) of
    the same 4 s of VTVL_STATE at 50 Hz, plus the ground station's heartbeats; optionally
    one damaged ground stamp, on-board stamp or ground-received message time_usec."""
    veh = mod.MAVLink(None, srcSystem=1, srcComponent=1)
    gcs = mod.MAVLink(None, srcSystem=255, srcComponent=190)
    d.mkdir(parents=True, exist_ok=True)
    onboard, ground = d / "onboard.tlog", d / "ground.tlog"

    def state(t_us: int) -> bytes:
        return veh.vtvl_state_encode(t_us, [0, 0, 1], [0, 0, 0], [1, 0, 0, 0], [0, 0, 0], 0,
                                     0, 0, 1, 0).pack(veh)

    with TlogWriter(onboard) as ob, TlogWriter(ground) as gr:
        for i in range(n):
            tv = BOOT_US + i * 20_000
            ob.write(state(tv), onboard_stamp if onboard_stamp is not None and i == n // 2
                     else tv)
            tg = T0_US + tv + 3000
            gr.write(state(message_time if message_time is not None and i == n // 3 else tv),
                     ground_stamp if ground_stamp is not None and i == n // 4 else tg)
            if i % 50 == 0:
                gr.write(gcs.heartbeat_encode(6, 8, 0, 0, 0).pack(gcs), tg + 100)
    return onboard, ground


@pytest.fixture(scope="module")
def clean_merge(tmp_path_factory):
    d = tmp_path_factory.mktemp("merge")
    onboard, ground = _flight_logs(d)
    res = _vtvl("log", "merge", onboard, ground, "-o", d / "out.tlog", "--json")
    assert res.exit_code == 0 and res.stderr == "", res.output
    info = _vtvl("log", "info", d / "out.tlog", "--json")
    return json.loads(res.stdout), json.loads(info.stdout)


@pytest.mark.parametrize("where", ["ground_stamp", "onboard_stamp", "message_time"])
@pytest.mark.parametrize("stamp", list(BAD_STAMPS.values()) + [2**64 - 1],
                         ids=list(BAD_STAMPS) + ["2**64-1"])
def test_merge_with_one_damaged_stamp_keeps_the_clock_and_the_span(clean_merge, tmp_path,
                                                                    where, stamp):
    """Was: one message stamped in year 3000 set the clock offset 30 billion s off (every
    on-board record then landed at 1970), and an on-board stamp of 1e18 us made the
    merged log span 30,000 years."""
    rep0, info0 = clean_merge
    onboard, ground = _flight_logs(tmp_path, **{where: stamp})
    out = tmp_path / "out.tlog"
    res = _vtvl("log", "merge", onboard, ground, "-o", out, "--json")
    assert res.exit_code == 0, res.output
    _assert_only_warnings(res.stderr)
    rep = json.loads(res.stdout)
    assert rep["clock"]["offset_us"] == pytest.approx(rep0["clock"]["offset_us"], abs=1e3)
    assert abs(rep["clock"]["drift_ppm"]) < 1.0
    assert rep["kept_onboard"] == rep0["kept_onboard"]     # every on-board record is there
    info = json.loads(_vtvl("log", "info", out, "--json").stdout)
    assert info["outlier_stamps"] == 0
    assert info["duration_s"] == pytest.approx(info0["duration_s"], abs=0.05)
    assert info["start_utc"][:19] == info0["start_utc"][:19]


# --- 5. merge output equal to an input ---------------------------------------------------
@pytest.mark.parametrize("spelling", ["same", "other spelling", "symlink", "hard link"])
@pytest.mark.parametrize("which", ["onboard", "ground"])
def test_merge_refuses_to_write_over_an_input(tmp_path, spelling, which):
    onboard, ground = _flight_logs(tmp_path / "logs")
    target = onboard if which == "onboard" else ground
    before = {p: p.read_bytes() for p in (onboard, ground)}
    if spelling == "same":
        out = target
    elif spelling == "other spelling":
        out = target.parent / ".." / target.parent.name / "." / target.name
    elif spelling == "symlink":
        out = tmp_path / "link.tlog"
        out.symlink_to(target)
    else:
        out = tmp_path / "hard.tlog"
        os.link(target, out)
    res = _vtvl("log", "merge", onboard, ground, "-o", out)
    _assert_one_error_line(res.exit_code, res.stderr, "is the input")
    assert {p: p.read_bytes() for p in (onboard, ground)} == before


def test_merge_output_a_directory_and_bad_inputs(tmp_path):
    onboard, ground = _flight_logs(tmp_path / "logs")
    res = _vtvl("log", "merge", onboard, ground, "-o", tmp_path)
    _assert_one_error_line(res.exit_code, res.stderr, "is a directory")
    res = _vtvl("log", "merge", "/dev/zero", ground, "-o", tmp_path / "o.tlog")
    _assert_one_error_line(res.exit_code, res.stderr, "/dev/zero", "not a regular file")
    empty = tmp_path / "empty.tlog"
    empty.write_bytes(b"")
    res = _vtvl("log", "merge", empty, ground, "-o", tmp_path / "o.tlog")
    _assert_one_error_line(res.exit_code, res.stderr, "holds no record")
    res = _vtvl("log", "merge", onboard, ground, "-o", "/proc/vtvl.tlog")
    _assert_one_error_line(res.exit_code, res.stderr, "cannot write /proc/vtvl.tlog")


def test_failed_merge_leaves_an_existing_output_as_it_was(tmp_path):
    """The merged log is written whole through a temporary file: a merge that cannot
    finish (here: the ground log has no vehicle timestamps) keeps the old output."""
    onboard, ground = _flight_logs(tmp_path / "logs")
    out = tmp_path / "out.tlog"
    assert _vtvl("log", "merge", onboard, ground, "-o", out).exit_code == 0
    before = out.read_bytes()
    lonely = tmp_path / "gcs_only.tlog"
    gcs = mod.MAVLink(None, srcSystem=255, srcComponent=190)
    with TlogWriter(lonely) as w:
        w.write(gcs.heartbeat_encode(6, 8, 0, 0, 0).pack(gcs), T0_US)
    res = _vtvl("log", "merge", onboard, lonely, "-o", out)
    _assert_one_error_line(res.exit_code, res.stderr, "cannot align the clocks")
    assert out.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["gcs_only.tlog", "logs", "out.tlog"]


# --- 2. files that are not logs -----------------------------------------------------------
def test_log_info_on_dev_zero_is_one_line(tmp_path):
    """Was: read /dev/zero until MemoryError."""
    res = _vtvl_process("log", "info", "/dev/zero")
    _assert_one_error_line(res.returncode, res.stderr, "/dev/zero", "not a regular file")


@pytest.mark.parametrize("command", [("log", "info"), ("replay",)])
def test_a_fifo_is_refused_without_blocking(tmp_path, command):
    """Was: the read waited for a writer forever."""
    fifo = tmp_path / "pipe.tlog"
    os.mkfifo(fifo)
    extra = ("--save", tmp_path / "x.rrd") if command == ("replay",) else ()
    res = _vtvl_process(*command, fifo, *extra)
    _assert_one_error_line(res.returncode, res.stderr, "FIFO")


def test_an_empty_file_name_is_not_the_current_directory(tmp_path):
    """Was: ``vtvl log info ''`` read as ``.``: "cannot read .: is a directory"."""
    for args in (("log", "info", ""), ("replay", "", "--save", tmp_path / "x.rrd"),
                 ("log", "merge", "", "", "-o", tmp_path / "o.tlog")):
        res = _vtvl(*args)
        _assert_one_error_line(res.exit_code, res.stderr, "empty file name")


@pytest.mark.parametrize("make", ["directory", "missing", "garbage", "dev_zero"])
def test_replay_input_that_is_not_a_log(tmp_path, make):
    path = {"directory": tmp_path, "missing": tmp_path / "nope.tlog",
            "garbage": tmp_path / "junk.tlog", "dev_zero": Path("/dev/zero")}[make]
    if make == "garbage":
        path.write_bytes(os.urandom(4096).replace(b"\xfd", b"\x00").replace(b"\xfe", b"\x00"))
    res = _vtvl("replay", path, "--save", tmp_path / "x.rrd")
    _assert_one_error_line(res.exit_code, res.stderr)
    assert not (tmp_path / "x.rrd").exists()


def test_log_info_on_an_empty_log_warns(tmp_path):
    empty = tmp_path / "empty.tlog"
    empty.write_bytes(b"")
    res = _vtvl("log", "info", empty)
    assert res.exit_code == 0, res.output
    assert _assert_only_warnings(res.stderr) == ["vtvl: warning: the file is empty: no record"]
    assert "time:      - .. -" in res.stdout


def test_log_info_on_a_garbage_tail_reads_the_rest_with_warnings(demo, tmp_path):
    tlog, clean, _spans = demo
    bad = tmp_path / "tail.tlog"
    bad.write_bytes(tlog.read_bytes() + os.urandom(3000))
    res = _vtvl("log", "info", bad, "--json")
    assert res.exit_code == 0, res.output
    _assert_only_warnings(res.stderr)
    assert json.loads(res.stdout)["records"] >= clean["records"]


@pytest.mark.skipif(os.geteuid() == 0, reason="root reads a file without permission")
def test_log_info_without_permission(tmp_path, demo):
    tlog, _clean, _spans = demo
    locked = tmp_path / "locked.tlog"
    locked.write_bytes(tlog.read_bytes())
    locked.chmod(0)
    res = _vtvl("log", "info", locked)
    _assert_one_error_line(res.exit_code, res.stderr, "Permission denied")


# --- 3. replay --save -------------------------------------------------------------------------
def test_replay_save_to_a_directory_is_one_line(demo, tmp_path):
    """Was: RuntimeError from the SDK's file sink, as a traceback."""
    tlog, _clean, _spans = demo
    res = _vtvl("replay", tlog, "--save", tmp_path)
    _assert_one_error_line(res.exit_code, res.stderr, "is a directory")


@pytest.mark.parametrize("where", ["/proc/vtvl.rrd", "/proc/vtvl/sub/x.rrd", "{file}/x.rrd",
                                   "/dev/null"])
def test_replay_save_where_nothing_can_be_written(demo, tmp_path, where):
    tlog, _clean, _spans = demo
    res = _vtvl("replay", tlog, "--save", where.format(file=tlog))
    _assert_one_error_line(res.exit_code, res.stderr, "cannot write")


@pytest.mark.parametrize("where", ["/proc/vtvl.rrd", "{dir}"])
def test_sim_save_that_cannot_be_written_is_refused_before_flying(tmp_path, where):
    """Was: the SDK's RuntimeError as a traceback, after the flight."""
    tlog = tmp_path / "flight.tlog"
    res = _vtvl("sim", "--headless", "--scenario", "hover", "--duration", "0.2", "--tlog",
                tlog, "--save", where.format(dir=tmp_path))
    _assert_one_error_line(res.exit_code, res.stderr, "--save")
    assert not tlog.exists()       # refused before anything flew


def test_replay_save_never_overwrites_the_log_or_another_non_recording(demo, tmp_path):
    """Was: ``--save flight.tlog`` replaced the flight log with the recording."""
    tlog, _clean, _spans = demo
    copy = tmp_path / "flight.tlog"
    copy.write_bytes(tlog.read_bytes())
    other = tmp_path / "notes.txt"
    other.write_text("the only copy of something\n")
    link = tmp_path / "link.rrd"
    link.symlink_to(copy)
    for target, needle in ((copy, "the log being replayed"), (link, "the log being replayed"),
                           (other, "not a Rerun recording")):
        res = _vtvl("replay", copy, "--save", target)
        _assert_one_error_line(res.exit_code, res.stderr, needle)
    assert copy.read_bytes() == tlog.read_bytes()
    assert other.read_text() == "the only copy of something\n"


def test_replay_save_over_an_old_recording_works(demo, tmp_path):
    tlog, _clean, _spans = demo
    rrd = tmp_path / "again.rrd"
    assert _vtvl("replay", tlog, "--save", rrd).exit_code == 0
    first = rrd.stat().st_size
    res = _vtvl("replay", tlog, "--save", rrd)
    assert res.exit_code == 0, res.output
    assert rrd.stat().st_size == pytest.approx(first, rel=0.2)


# --- 4. parameter files -----------------------------------------------------------------------
PARAM_READERS = {
    "params load": ("params", "load", "{f}", "--connect", "udpout:127.0.0.1:9"),
    "params diff": ("params", "diff", "{f}", "--connect", "udpout:127.0.0.1:9"),
    "sim --params": ("sim", "--headless", "--duration", "0.1", "--params", "{f}"),
    "tune auto --params": ("tune", "auto", "--axis", "pitch", "-o", "{out}", "--params", "{f}"),
}


def _param_file(tmp_path: Path, kind: str) -> Path:
    f = tmp_path / f"{kind}.toml"
    text = "[params]\nATT_PITCH_P = 4.0\n"
    if kind == "random bytes":
        f.write_bytes(bytes(range(128, 256)) * 4)
    elif kind == "utf-16 with bom":
        f.write_bytes(text.encode("utf-16"))
    elif kind == "utf-32 with bom":
        f.write_bytes(text.encode("utf-32"))
    elif kind == "empty":
        f.write_bytes(b"")
    elif kind == "infinite value":
        f.write_text("[params]\nATT_PITCH_P = inf\n")
    elif kind == "huge integer":
        f.write_text("[params]\nATT_PITCH_P = " + "9" * 400 + "\n")
    elif kind == "nested too deep":
        f.write_text("[params]\nATT_PITCH_P = " + "[" * 20000 + "]" * 20000 + "\n")
    elif kind == "directory":
        f.mkdir()
    return f


@pytest.mark.parametrize("reader", list(PARAM_READERS))
@pytest.mark.parametrize("kind", ["random bytes", "utf-16 with bom", "utf-32 with bom",
                                  "empty", "infinite value", "huge integer",
                                  "nested too deep", "directory", "missing"])
def test_bad_parameter_file_is_one_line_exit_2(tmp_path, reader, kind):
    """Was: UnicodeDecodeError (random bytes, UTF-16), OverflowError (a huge integer),
    RecursionError, IsADirectoryError tracebacks; an infinite gain went to the vehicle."""
    f = _param_file(tmp_path, kind)
    args = [a.format(f=f, out=tmp_path / "out.toml") for a in PARAM_READERS[reader]]
    res = _vtvl(*args)
    line = _assert_one_error_line(res.exit_code, res.stderr, str(f))
    if kind.startswith("utf-"):
        assert "UTF-8" in line
    assert not (tmp_path / "out.toml").exists()


@pytest.mark.parametrize("special", ["/dev/zero", "fifo"])
def test_parameter_file_that_is_a_device_or_fifo(tmp_path, special):
    """Was: /dev/zero read until MemoryError; a FIFO blocked."""
    path = Path(special)
    if special == "fifo":
        path = tmp_path / "pipe.toml"
        os.mkfifo(path)
    res = _vtvl_process("params", "load", path, "--connect", "udpout:127.0.0.1:9")
    _assert_one_error_line(res.returncode, res.stderr, "not a regular file"
                           if special == "/dev/zero" else "FIFO")


def test_parameter_file_with_a_utf8_byte_order_mark_is_read(tmp_path):
    f = tmp_path / "bom.toml"
    f.write_bytes("\ufeff# tuned\n[params]\nATT_PITCH_P = 4.5\n".encode())
    assert load_param_file(f) == {"ATT_PITCH_P": 4.5}


# --- the link's file: transport ---------------------------------------------------------------
@pytest.mark.parametrize("special", ["fifo", "dev_zero"])
def test_link_file_url_on_a_fifo_or_device_is_one_line(tmp_path, special):
    """Was: ``file:`` read a FIFO (blocked) or /dev/zero (until MemoryError) whole."""
    path = tmp_path / "x.tlog"
    if special == "fifo":
        os.mkfifo(path)
    else:
        path.symlink_to("/dev/zero")
    res = _vtvl_process("link", "inspect", f"file:{path}", "--duration", "0.2")
    _assert_one_error_line(res.returncode, res.stderr, "not a regular file")


# --- a long real gap -----------------------------------------------------------------------
def test_paced_replay_visits_only_the_slices_that_hold_data(tmp_path):
    """Two sessions two hours apart (a real gap, not damage): both replay, and the
    pacing walks the slices with rows, not the 14,400 half-seconds between them."""
    import rerun as rr

    from groundstation.dashboard.replay import replay_tlog

    mav = mod.MAVLink(None, srcSystem=1, srcComponent=1)
    tlog = tmp_path / "two.tlog"
    with TlogWriter(tlog) as w:
        for start_us in (T0_US, T0_US + 7200 * 10**6):
            for i in range(40):
                t = start_us + i * 25_000
                w.write(mav.heartbeat_encode(9, 0, 1, 2, 3).pack(mav), t)
                w.write(mav.vtvl_tof_encode(t - T0_US, 1.0, 1).pack(mav), t)
    steps: list[float] = []
    rec = rr.RecordingStream("vtvl", recording_id="gap")
    rec.save(str(tmp_path / "gap.rrd"))
    summary = replay_tlog(tlog, rec, speed=1e6, chunk_s=0.5, progress=lambda stage, f:
                          steps.append(f) if stage == "replaying" else None)
    rec.flush()
    rec.disconnect()
    assert summary.records == 160 and not summary.warnings
    assert summary.duration_s == pytest.approx(7200.975)
    assert 2 <= len(steps) <= 8 and steps[-1] == pytest.approx(1.0)
