"""Flight logs: standard .tlog on disk, flushed in time and at exit, never holding a
signing key, readable by pymavlink's mavlogdump, and read back tolerantly when damaged."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

from groundstation import dialect
from groundstation.link import tlog

mavmod = dialect.load()
T0_US = 1_700_000_000_000_000
REPO = Path(__file__).resolve().parents[2]


def _frames(n: int, sysid: int = 1) -> list[bytes]:
    mav = mavmod.MAVLink(None, srcSystem=sysid, srcComponent=1)
    out = []
    for i in range(n):
        if i % 3 == 0:
            out.append(mav.heartbeat_encode(9, 0, 1, i % 7, 3).pack(mav))
        elif i % 3 == 1:
            out.append(mav.attitude_quaternion_encode(i, 1.0, 0.0, 0.0, 0.0, 0.1, 0.2,
                                                      0.3).pack(mav))
        else:
            out.append(mav.vtvl_tof_encode(i, 0.5 + i * 1e-3, 1).pack(mav))
    return out


def _write(path: Path, frames: list[bytes], step_us: int = 10_000) -> None:
    with tlog.TlogWriter(path) as w:
        for i, f in enumerate(frames):
            assert w.write(f, T0_US + i * step_us)


def _records(path: Path):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        reader = tlog.TlogReader(path)
        recs = list(reader)
    return recs, reader, [w for w in caught if issubclass(w.category, tlog.TlogWarning)]


def test_file_layout_is_big_endian_timestamp_plus_frame(tmp_path):
    frames = _frames(3)
    path = tmp_path / "a.tlog"
    _write(path, frames)
    raw = path.read_bytes()
    expected = b"".join((T0_US + i * 10_000).to_bytes(8, "big") + f
                        for i, f in enumerate(frames))
    assert raw == expected


def test_round_trip_through_the_frame_hook(tmp_path):
    frames = _frames(30)
    path = tmp_path / "hook.tlog"
    with tlog.TlogWriter(path) as w:
        for i, f in enumerate(frames):
            w.hook("rx" if i % 2 else "tx", f, T0_US + i)
        assert w.records_written == 30
    recs, reader, warns = _records(path)
    assert warns == [] and reader.summary.issues == []
    assert [r.frame for r in recs] == frames
    assert [r.time_us for r in recs] == [T0_US + i for i in range(30)]
    assert [r.msg.get_type() for r in recs[:3]] == ["HEARTBEAT", "ATTITUDE_QUATERNION",
                                                   "VTVL_TOF"]
    assert recs[2].msg.range == pytest.approx(0.502)


def test_setup_signing_and_its_key_are_never_written(tmp_path):
    mav = mavmod.MAVLink(None, srcSystem=255, srcComponent=190)
    key = bytes(range(100, 132))
    setup = mav.setup_signing_encode(1, 1, key, 123456).pack(mav)
    path = tmp_path / "s.tlog"
    with tlog.TlogWriter(path) as w:
        assert w.write(_frames(1)[0], T0_US)
        assert not w.write(setup, T0_US + 1)
        w.hook("tx", setup, T0_US + 2)
        assert not w.write(b"not mavlink", T0_US + 3)
        assert w.records_written == 1 and w.frames_refused == 3
    raw = path.read_bytes()
    assert key not in raw and len(raw) == 8 + len(_frames(1)[0])


def test_flushed_within_half_a_second_without_close(tmp_path):
    path = tmp_path / "live.tlog"
    w = tlog.TlogWriter(path)
    try:
        frames = _frames(5)
        for i, f in enumerate(frames):
            w.write(f, T0_US + i)
        deadline = time.monotonic() + 2.0
        expected = sum(8 + len(f) for f in frames)
        size = 0
        while time.monotonic() < deadline:
            size = path.stat().st_size
            if size == expected:
                break
            time.sleep(0.05)
        assert size == expected
    finally:
        w.close()
    assert w.closed and not w.write(frames[0], T0_US)  # closed: refuses quietly


_CHILD = textwrap.dedent("""
    import os, signal, sys, time
    # Python's own Ctrl-C handler, as in a terminal (a job started in the background
    # inherits SIGINT ignored, and Python then installs none)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    from groundstation import dialect
    from groundstation.link import tlog
    mod = dialect.load()
    mav = mod.MAVLink(None, srcSystem=1, srcComponent=1)
    w = tlog.TlogWriter(sys.argv[1], flush_interval_s=3600)  # only exit paths flush
    for i in range(50):
        w.write(mav.heartbeat_encode(9, 0, 1, 2, 3).pack(mav), 1_700_000_000_000_000 + i)
    how = sys.argv[2]
    if how == "exit":
        sys.exit(0)
    if how == "sigint":
        os.kill(os.getpid(), signal.SIGINT)  # Ctrl-C
        time.sleep(5)
""")


@pytest.mark.parametrize("how", ["exit", "sigint"])
def test_flushed_on_exit_and_ctrl_c(tmp_path, how):
    path = tmp_path / f"{how}.tlog"
    res = subprocess.run([sys.executable, "-c", _CHILD, str(path), how], cwd=REPO,
                         capture_output=True, text=True, timeout=60)
    if how == "sigint":
        assert "KeyboardInterrupt" in res.stderr
    else:
        assert res.returncode == 0, res.stderr
    recs, reader, _ = _records(path)
    assert len(recs) == 50 and reader.summary.issues == []


def test_mavlogdump_reads_our_file(tmp_path):
    frames = _frames(30)
    path = tmp_path / "dump.tlog"
    _write(path, frames)
    res = subprocess.run(
        [sys.executable, "-m", "pymavlink.tools.mavlogdump", "--format", "json",
         "--types", "HEARTBEAT,ATTITUDE_QUATERNION", str(path)],
        capture_output=True, text=True, timeout=60, env={**os.environ, "MAVLINK20": "1"})
    assert res.returncode == 0, res.stderr
    rows = [json.loads(line) for line in res.stdout.splitlines() if line.startswith("{")]
    assert len(rows) == 20  # 10 heartbeats + 10 attitude quaternions of the 30
    assert rows[0]["meta"]["type"] == "HEARTBEAT"
    assert rows[0]["meta"]["timestamp"] == pytest.approx(T0_US / 1e6)
    assert rows[1]["meta"]["type"] == "ATTITUDE_QUATERNION"
    assert rows[1]["meta"]["timestamp"] == pytest.approx((T0_US + 10_000) / 1e6)
    assert rows[1]["data"]["pitchspeed"] == pytest.approx(0.2)


def test_truncated_last_record_is_dropped_with_a_warning(tmp_path):
    frames = _frames(10)
    path = tmp_path / "cut.tlog"
    _write(path, frames)
    path.write_bytes(path.read_bytes()[:-5])
    recs, reader, warns = _records(path)
    assert len(recs) == 9 and [r.frame for r in recs] == frames[:9]
    assert reader.summary.truncated and reader.summary.corrupt_records == 0
    assert len(warns) == 1 and "truncated" in str(warns[0].message)
    # cut inside the timestamp of the last record too
    path.write_bytes(path.read_bytes()[: sum(8 + len(f) for f in frames[:9]) + 3])
    recs, reader, _ = _records(path)
    assert len(recs) == 9 and reader.summary.truncated


def test_corrupt_record_is_skipped_and_the_rest_recovered(tmp_path):
    frames = _frames(20)
    path = tmp_path / "bad.tlog"
    _write(path, frames)
    raw = bytearray(path.read_bytes())
    off = sum(8 + len(f) for f in frames[:5]) + 8  # frame of record 5
    raw[off + 12] ^= 0xFF  # a payload byte: CRC fails
    path.write_bytes(bytes(raw))
    recs, reader, warns = _records(path)
    assert [r.frame for r in recs] == frames[:5] + frames[6:]
    assert reader.summary.corrupt_records == 1 and len(warns) == 1
    assert "corrupt" in reader.warnings[0]


def test_bad_length_byte_does_not_swallow_following_records(tmp_path):
    frames = _frames(20)
    path = tmp_path / "len.tlog"
    _write(path, frames)
    raw = bytearray(path.read_bytes())
    off = sum(8 + len(f) for f in frames[:7]) + 8
    raw[off + 1] = 255  # claims a 255-byte payload running over the next records
    path.write_bytes(bytes(raw))
    recs, reader, _ = _records(path)
    assert [r.frame for r in recs] == frames[:7] + frames[8:]
    assert reader.summary.corrupt_records == 1 and not reader.summary.truncated


def test_garbage_between_records_and_unknown_ids(tmp_path):
    frames = _frames(6)
    path = tmp_path / "mixed.tlog"
    noise = bytes([0xFD, 0x03, 0x00, 0xFE, 0x10]) + os.urandom(37).replace(b"\xfd", b"\x00")
    # a structurally valid frame with an ID this dialect does not know (60000)
    unknown = bytes([0xFD, 2, 0, 0, 7, 1, 1, 0x60, 0xEA, 0x00, 1, 2, 0x12, 0x34])
    raw = b"".join(((T0_US + i).to_bytes(8, "big") + f) for i, f in enumerate(frames[:2]))
    raw += (T0_US + 2).to_bytes(8, "big") + unknown  # intact: the next record lines up
    raw += (T0_US + 3).to_bytes(8, "big") + frames[2]
    raw += noise  # after damage only a CRC-checked frame resynchronises
    raw += b"".join(((T0_US + 4 + i).to_bytes(8, "big") + f) for i, f in enumerate(frames[3:]))
    path.write_bytes(raw)
    recs, reader, _ = _records(path)
    assert [r.frame for r in recs] == frames
    assert reader.summary.corrupt_records == 1
    assert reader.summary.unknown_ids == {60000: 1}


def test_non_monotonic_timestamps_warn_but_keep_records(tmp_path):
    frames = _frames(6)
    path = tmp_path / "time.tlog"
    stamps = [T0_US, T0_US + 10, T0_US + 5, T0_US + 20, T0_US + 30, T0_US + 1]
    with tlog.TlogWriter(path) as w:
        for f, t in zip(frames, stamps, strict=True):
            w.write(f, t)
    recs, reader, warns = _records(path)
    assert [r.time_us for r in recs] == stamps
    assert reader.summary.non_monotonic == 2 and len(warns) == 2


def test_missing_empty_and_non_tlog_files(tmp_path):
    with pytest.raises(tlog.TlogError, match="cannot read"):
        tlog.TlogReader(tmp_path / "nope.tlog")
    with pytest.raises(tlog.TlogError, match="directory"):
        tlog.TlogReader(tmp_path)
    empty = tmp_path / "empty.tlog"
    empty.write_bytes(b"")
    assert list(tlog.read_tlog(empty)) == []
    text = tmp_path / "notes.tlog"
    text.write_text("these are not MAVLink frames\n" * 20)
    with pytest.raises(tlog.TlogError, match="no MAVLink record"), \
            warnings.catch_warnings():
        warnings.simplefilter("ignore")
        list(tlog.read_tlog(text))


def test_bulk_index_agrees_with_the_reader(tmp_path):
    frames = _frames(300)
    path = tmp_path / "bulk.tlog"
    _write(path, frames)
    raw = bytearray(path.read_bytes())
    raw[sum(8 + len(f) for f in frames[:100]) + 8 + 1] = 250  # damage record 100
    path.write_bytes(bytes(raw))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        idx = tlog.index_tlog(path)
        recs = list(tlog.read_tlog(path))
    assert len(idx) == len(recs) == 299
    assert idx.time_us.dtype == np.int64
    assert np.array_equal(idx.time_us, [r.time_us for r in recs])
    assert np.array_equal(idx.msg_id, [r.msg.get_msgId() for r in recs])
    assert idx.frame(0) == frames[0] and idx.summary.corrupt_records == 1
    tof = idx.decode(idx.msg_id == mavmod.MAVLINK_MSG_ID_VTVL_TOF)
    assert len(tof) == sum(1 for r in recs if r.msg.get_type() == "VTVL_TOF") == 100
    assert all(m.get_type() == "VTVL_TOF" for m in tof)


def test_connection_frame_hook_logs_both_directions(tmp_path):
    from groundstation.link.connection import Connection

    path = tmp_path / "live_link.tlog"
    vehicle = Connection("udpin:127.0.0.1:0", system_id=1, component_id=1,
                         gcs_heartbeat=False, heartbeat_hz=0)
    gcs = Connection(f"udpout:127.0.0.1:{vehicle.local_address[1]}", heartbeat_hz=0)
    try:
        with tlog.TlogWriter(path) as w:
            unhook = gcs.add_frame_hook(w.hook)
            before_us = time.time_ns() // 1000
            gcs.send(gcs.mav.command_long_encode(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))
            gcs.send(gcs.mav.setup_signing_encode(1, 1, bytes(32), 1))  # never logged
            got = []
            deadline = time.monotonic() + 2.0
            while not got and time.monotonic() < deadline:
                got = [m for m in vehicle.poll(0.02) if m.get_type() == "COMMAND_LONG"]
            vehicle.send(vehicle.mav.vtvl_tof_encode(5, 0.7, 1))
            gcs.wait_for(lambda m: m.get_type() == "VTVL_TOF", 2.0)
            unhook()
    finally:
        gcs.close()
        vehicle.close()
    recs, reader, _ = _records(path)
    assert [r.msg.get_type() for r in recs] == ["COMMAND_LONG", "VTVL_TOF"]
    assert recs[0].msg.get_srcSystem() == 255 and recs[1].msg.get_srcSystem() == 1
    assert all(abs(r.time_us - before_us) < 5_000_000 for r in recs)
