"""The firmware's FTP and LOG_* servers under hostile input: ``vtvl_sitl --sd-dir DIR``
over real UDP, with the same card and the same table of requests and answers as the SIL
vehicle's tests (tests/onboard_log/hostile_kit.py, test_onboard_hostile.py), so both
vehicles behave the same.

Every path, session, offset and id is answered (FTP NAK with the right error, LOG_DATA
with count 0) and the process keeps running; a link out of the card is served by
neither protocol; CalcFileCRC32 of a large log is summed across loop passes; idle FTP
sessions expire, and a download that finds every session taken exits 3 with the
vehicle's reason.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from groundstation.commands.main import app
from groundstation.hil.sitl import SitlProcess
from groundstation.onboard_log.ftp_wire import Op

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "onboard_log"))
from hostile_kit import (  # noqa: E402
    ACK,
    EXPECTED_LISTING,
    EXPECTED_LOG_ENTRIES,
    FTP_FUZZ,
    FTP_FUZZ_IDS,
    INVALID,
    LOG1,
    LOG_DATA_CASES,
    LOG_DATA_IDS,
    NOT_FOUND,
    PATH_CASE_IDS,
    PATH_CASES,
    SECRET,
    Peer,
    answer,
    build_card,
    check_ftp_fuzz,
    check_log_data,
    check_path,
    collect_replies,
    file_crc,
    host_path_case,
    listing,
    make_sparse,
    send_raw,
)

runner = CliRunner()
SESSION_IDLE_TIMEOUT_MS = 5000      # ftp::kSessionIdleTimeoutUs
BIG_BYTES = 512 << 20


def _sitl(firmware_build, card: Path) -> SitlProcess:
    return SitlProcess(firmware_build.exe("vtvl_sitl"), extra_args=["--sd-dir", str(card)])


def _url(proc: SitlProcess) -> str:
    return f"udpout:127.0.0.1:{proc.port}"


@pytest.fixture(scope="module")
def hostile(firmware_build, tmp_path_factory):
    d = tmp_path_factory.mktemp("fw_hostile")
    lay = build_card(d / "card", d / "outside")
    proc = _sitl(firmware_build, lay.root)
    proc.start()
    peer = Peer(_url(proc))
    try:
        assert peer.alive()
        yield proc, peer, lay
    finally:
        peer.close()
        proc.stop()


def _still_running(proc: SitlProcess, peer: Peer) -> None:
    assert proc.proc.poll() is None, "vtvl_sitl exited"
    assert peer.alive(), "no heartbeat: the SITL loop stopped"


@pytest.mark.parametrize("op", [Op.OPEN_FILE_RO, Op.CALC_FILE_CRC32, Op.LIST_DIRECTORY,
                                Op.REMOVE_FILE], ids=lambda o: o.name)
@pytest.mark.parametrize("case", PATH_CASES, ids=PATH_CASE_IDS)
def test_any_path_is_answered(hostile, case, op):
    proc, peer, lay = hostile
    _id, path, want_file, want_list, want_remove = case
    want = {Op.OPEN_FILE_RO: want_file, Op.CALC_FILE_CRC32: want_file,
            Op.LIST_DIRECTORY: want_list, Op.REMOVE_FILE: want_remove}[op]
    if want is None:
        pytest.skip("would remove a servable file")
    before = sorted(os.listdir(lay.logs))
    check_path(peer, op, path, want)
    _still_running(proc, peer)
    assert sorted(os.listdir(lay.logs)) == before and lay.secret.read_bytes() == SECRET


@pytest.mark.parametrize("op", [Op.OPEN_FILE_RO, Op.CALC_FILE_CRC32, Op.LIST_DIRECTORY,
                                Op.REMOVE_FILE], ids=lambda o: o.name)
def test_a_host_absolute_path_is_card_relative(hostile, op):
    proc, peer, lay = hostile
    check_path(peer, op, host_path_case(lay), NOT_FOUND)
    assert lay.secret.read_bytes() == SECRET
    _still_running(proc, peer)


def test_listing_and_log_entries_show_what_is_served(hostile):
    proc, peer, _lay = hostile
    assert listing(peer) == EXPECTED_LISTING
    entries = peer.log_list()
    assert {(m.num_logs, m.last_log_num) for m in entries} == {(4, 6)}
    assert len(entries) == 4
    for m, (log_id, size, time_utc) in zip(entries, EXPECTED_LOG_ENTRIES, strict=True):
        assert (m.id, m.size) == (log_id, size)
        if time_utc is not None:
            assert m.time_utc == time_utc
    _still_running(proc, peer)


@pytest.mark.parametrize("case", LOG_DATA_CASES, ids=LOG_DATA_IDS)
def test_log_request_data_serves_what_ftp_serves(hostile, case):
    proc, peer, _lay = hostile
    _id, log_id, ofs, count, want = case
    check_log_data(peer, log_id, ofs, count, want)
    _still_running(proc, peer)


@pytest.mark.parametrize("case", FTP_FUZZ, ids=FTP_FUZZ_IDS)
def test_sessions_offsets_and_opcodes_fuzz(hostile, case):
    proc, peer, _lay = hostile
    _id, op, session, offset, size, want, nbytes = case
    check_ftp_fuzz(peer, op, session, offset, size, want, nbytes)
    _still_running(proc, peer)


# --- CalcFileCRC32 in slices; idle sessions ----------------------------------------------
@pytest.fixture
def spare(firmware_build, tmp_path):
    card = tmp_path / "card"
    (card / "logs").mkdir(parents=True)
    (card / "logs" / "00001.tlog").write_bytes(LOG1)
    make_sparse(card / "logs" / "00007.tlog", BIG_BYTES, head=b"head" * 1000,
                tail=b"tail" * 1000)
    with _sitl(firmware_build, card) as proc:
        yield proc, card / "logs"


def test_crc_of_a_large_log_is_summed_across_loop_passes(spare):
    proc, logs = spare
    want = file_crc(logs / "00007.tlog")
    peer = Peer(_url(proc))
    try:
        assert peer.alive()
        beats0 = peer.heartbeats
        crc_seq = send_raw(peer, Op.CALC_FILE_CRC32, b"/logs/00007.tlog")
        list_seq = send_raw(peer, Op.LIST_DIRECTORY, b"/logs")   # waits behind the CRC
        got = collect_replies(peer, {crc_seq: Op.CALC_FILE_CRC32,
                                     list_seq: Op.LIST_DIRECTORY}, wall_s=120.0)
        assert set(got) == {crc_seq, list_seq}, "no answer to the CRC or the listing"
        assert answer(got[crc_seq]) == ACK
        assert int.from_bytes(got[crc_seq].data[:4], "little") == want
        assert answer(got[list_seq]) == ACK
        assert peer.heartbeats - beats0 >= 2     # the loop kept its heartbeat
    finally:
        peer.close()


def test_idle_sessions_expire_and_a_full_house_is_a_refusal(spare, tmp_path):
    proc, _logs = spare
    url = _url(proc)
    peer = Peer(url)
    try:
        held = [peer.open(b"/logs/00001.tlog")[0] for _ in range(4)]
        opened_ms = peer.vehicle_ms
    finally:
        peer.close()      # a client that vanished with every session open
    assert sorted(held) == [0, 1, 2, 3]
    out = tmp_path / "got.tlog"
    r = runner.invoke(app, ["log", "download", "1", "-o", str(out), "--connect", url])
    assert r.exit_code == 3, r.output
    assert "NO_SESSIONS_AVAILABLE" in r.output and "vtvl: error: FTP open" in r.output
    watcher = Peer(url)
    try:
        watcher.wait_vehicle_ms(opened_ms + SESSION_IDLE_TIMEOUT_MS + 2000)
        for s in held:
            assert answer(watcher.request(Op.READ_FILE, session=s)) == INVALID
    finally:
        watcher.close()
    r = runner.invoke(app, ["log", "download", "1", "-o", str(out), "--connect", url])
    assert r.exit_code == 0, r.output
    assert out.read_bytes() == LOG1


def test_a_session_in_use_outlives_the_idle_timeout(spare):
    proc, _logs = spare
    peer = Peer(_url(proc))
    try:
        assert peer.alive()
        session, size = peer.open(b"/logs/00001.tlog")
        assert size == len(LOG1)
        t0 = peer.vehicle_ms
        while peer.vehicle_ms < t0 + 2 * SESSION_IDLE_TIMEOUT_MS:
            r = peer.request(Op.READ_FILE, session=session, offset=0)
            assert answer(r) == ACK and r.data == LOG1[:r.size]
            peer.wait_vehicle_ms(peer.vehicle_ms + SESSION_IDLE_TIMEOUT_MS // 3)
        peer.wait_vehicle_ms(peer.vehicle_ms + SESSION_IDLE_TIMEOUT_MS + 2000)
        assert answer(peer.request(Op.READ_FILE, session=session)) == INVALID
    finally:
        peer.close()
