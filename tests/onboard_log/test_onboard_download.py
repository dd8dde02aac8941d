"""Download the on-board log over real UDP: byte for byte, FTP and LOG_*, and resume."""

from __future__ import annotations

from collections import Counter

import pytest
from olkit import Live

from groundstation.link.log_download import LogDownloader, LogDownloadError
from groundstation.link.tlog import TlogReader
from groundstation.onboard_log.ftp_wire import ftp_crc32


@pytest.fixture(scope="module")
def flown(tmp_path_factory):
    sd = tmp_path_factory.mktemp("card")
    live = Live(sd)
    try:
        # the link streams no IMU at all: the on-board log must still hold every sample
        assert live.cmd.set_message_interval(105, 0).accepted  # 0 Hz: off
        path = live.fly_one_log(armed_s=1.0)
        yield live, path
    finally:
        live.close()


class _Interrupt(Exception):
    pass


@pytest.mark.parametrize("protocol", ["ftp", "log"])
def test_download_equals_the_vehicle_file_byte_for_byte(flown, tmp_path, protocol):
    live, path = flown
    with LogDownloader(live.gcs, protocol=protocol) as dl:
        logs = dl.list()
        assert [e.name for e in logs] == [path.name]
        assert logs[0].size == path.stat().st_size
        res = dl.download(logs[0].id, tmp_path / "got.tlog")
    assert (tmp_path / "got.tlog").read_bytes() == path.read_bytes()
    assert not (tmp_path / "got.tlog.part").exists()
    assert res.protocol == protocol and res.size == path.stat().st_size
    if protocol == "ftp":
        assert res.crc32 == ftp_crc32(path.read_bytes())


@pytest.mark.parametrize("protocol", ["ftp", "log"])
def test_an_interrupted_download_resumes_from_the_bytes_on_disk(flown, tmp_path, protocol):
    live, path = flown
    size = path.stat().st_size
    out = tmp_path / "resumed.tlog"

    def stop_at_40_percent(done: int, total: int) -> None:
        if done > 0.4 * total:
            raise _Interrupt

    with LogDownloader(live.gcs, protocol=protocol) as dl:
        with pytest.raises(_Interrupt):
            dl.download(path.name, out, progress=stop_at_40_percent)
        part = out.with_name(out.name + ".part")
        have = part.stat().st_size
        assert 0.4 * size < have < size and not out.exists()
        seen: list[int] = []
        res = dl.download(path.name, out, progress=lambda d, t: seen.append(d))
    assert res.resumed_from == have and res.transferred == size - have
    assert seen[0] == have            # continued, not restarted
    assert out.read_bytes() == path.read_bytes()


def test_the_log_holds_full_rate_telemetry_commands_and_results(flown):
    live, path = flown
    recs = list(TlogReader(path))
    names = Counter(r.msg.get_type() for r in recs)
    t = [r.time_us for r in recs]
    assert t == sorted(t), "vehicle time is monotonic"
    span_s = (t[-1] - t[0]) / 1e6
    # HIGHRES_IMU was switched off on the link; the log has every fast-loop sample
    assert names["HIGHRES_IMU"] >= 0.95 * span_s * 500
    assert names["VTVL_STATE"] >= 0.95 * span_s * 500
    assert names["VTVL_STATE"] > 5 * span_s * 50    # far above the link's 50 Hz
    cmds = [r.msg for r in recs if r.msg.get_type() == "COMMAND_LONG"]
    acks = [r.msg for r in recs if r.msg.get_type() == "COMMAND_ACK"]
    assert {(c.command, c.param1) for c in cmds} >= {(400, 1.0), (400, 0.0)}
    assert [a.command for a in acks].count(400) >= 2 and all(a.result == 0 for a in acks)
    assert all(c.get_srcSystem() == 255 for c in cmds)   # received frames, as sent
    assert live.logger.dropped == 0


def test_delete_over_ftp_and_unknown_log(flown, tmp_path):
    live, path = flown
    with LogDownloader(live.gcs) as dl:
        with pytest.raises(LogDownloadError, match="no log 00099.tlog"):
            dl.download(99, tmp_path / "x.tlog")
        with pytest.raises(LogDownloadError, match="bad log"):
            dl.download("nonsense", tmp_path / "x.tlog")
    # delete a copy (the module's log stays for the other tests)
    copy = path.with_name("09999.tlog")
    copy.write_bytes(path.read_bytes()[:1000])
    with LogDownloader(live.gcs) as dl:
        assert 9999 in [e.id for e in dl.list()]
        dl.delete(9999)
        assert [e.id for e in dl.list()] == [int(path.stem)]
    assert not copy.exists()
