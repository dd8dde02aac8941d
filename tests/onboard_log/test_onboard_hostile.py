"""The SIL vehicle's FTP and LOG_* servers under hostile input, over real UDP.

Every path, session, offset and id a peer can send is answered (FTP NAK with the right
error, LOG_DATA with count 0) and the vehicle loop keeps running; a link out of the card
is served by neither protocol; CalcFileCRC32 of a 2 GiB log is summed across loop steps
(heartbeats keep coming); idle FTP sessions expire, and a download that finds every
session taken exits 3 with the vehicle's reason. The table of cases is hostile_kit's,
shared with the firmware SITL's tests (tests/firmware/test_fw_log_servers_hostile.py).
"""

from __future__ import annotations

import os
import time

import pytest
from hostile_kit import (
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
from olkit import Live
from typer.testing import CliRunner

from groundstation.commands.main import app
from groundstation.link.log_download import LogDownloader
from groundstation.onboard_log.ftp_server import SESSION_IDLE_TIMEOUT_US
from groundstation.onboard_log.ftp_wire import Op

runner = CliRunner()
TWO_GIB = 2 << 30


@pytest.fixture(scope="module")
def hostile(tmp_path_factory):
    d = tmp_path_factory.mktemp("hostile")
    lay = build_card(d / "card", d / "outside")
    live = Live(lay.root)
    peer = Peer(f"udpout:127.0.0.1:{live.port}")
    try:
        assert peer.alive()
        yield live, peer, lay
    finally:
        peer.close()
        live.close()


def _still_running(live: Live, peer: Peer) -> None:
    assert live.served.error is None, live.served.error
    assert peer.alive(), "no heartbeat: the vehicle loop stopped"


@pytest.mark.parametrize("op", [Op.OPEN_FILE_RO, Op.CALC_FILE_CRC32, Op.LIST_DIRECTORY,
                                Op.REMOVE_FILE], ids=lambda o: o.name)
@pytest.mark.parametrize("case", PATH_CASES, ids=PATH_CASE_IDS)
def test_any_path_is_answered_never_raised(hostile, case, op):
    live, peer, lay = hostile
    _id, path, want_file, want_list, want_remove = case
    want = {Op.OPEN_FILE_RO: want_file, Op.CALC_FILE_CRC32: want_file,
            Op.LIST_DIRECTORY: want_list, Op.REMOVE_FILE: want_remove}[op]
    if want is None:
        pytest.skip("would remove a servable file")
    before = sorted(os.listdir(lay.logs))
    check_path(peer, op, path, want)
    _still_running(live, peer)
    assert sorted(os.listdir(lay.logs)) == before and lay.secret.read_bytes() == SECRET


@pytest.mark.parametrize("op", [Op.OPEN_FILE_RO, Op.CALC_FILE_CRC32, Op.LIST_DIRECTORY,
                                Op.REMOVE_FILE], ids=lambda o: o.name)
def test_a_host_absolute_path_is_card_relative(hostile, op):
    live, peer, lay = hostile
    check_path(peer, op, host_path_case(lay), NOT_FOUND)
    assert lay.secret.read_bytes() == SECRET
    _still_running(live, peer)


def test_listing_and_log_entries_show_what_is_served(hostile):
    live, peer, _lay = hostile
    assert listing(peer) == EXPECTED_LISTING
    entries = peer.log_list()
    assert {(m.num_logs, m.last_log_num) for m in entries} == {(4, 6)}
    assert len(entries) == 4
    for m, (log_id, size, time_utc) in zip(entries, EXPECTED_LOG_ENTRIES, strict=True):
        assert (m.id, m.size) == (log_id, size)
        if time_utc is not None:
            assert m.time_utc == time_utc
    _still_running(live, peer)


@pytest.mark.parametrize("case", LOG_DATA_CASES, ids=LOG_DATA_IDS)
def test_log_request_data_serves_what_ftp_serves(hostile, case):
    live, peer, _lay = hostile
    _id, log_id, ofs, count, want = case
    check_log_data(peer, log_id, ofs, count, want)
    _still_running(live, peer)


@pytest.mark.parametrize("case", FTP_FUZZ, ids=FTP_FUZZ_IDS)
def test_sessions_offsets_and_opcodes_fuzz(hostile, case):
    live, peer, _lay = hostile
    _id, op, session, offset, size, want, nbytes = case
    check_ftp_fuzz(peer, op, session, offset, size, want, nbytes)
    _still_running(live, peer)


# --- CalcFileCRC32 in slices; idle sessions ----------------------------------------------
@pytest.fixture(scope="module")
def spare(tmp_path_factory):
    """A vehicle whose card holds a small log, a 100 KiB log and a 2 GiB sparse one."""
    card = tmp_path_factory.mktemp("spare")
    logs = card / "logs"
    logs.mkdir()
    (logs / "00001.tlog").write_bytes(LOG1)
    (logs / "00002.tlog").write_bytes(os.urandom(100 * 1024))
    make_sparse(logs / "00007.tlog", TWO_GIB, head=b"head" * 1000, tail=b"tail" * 1000)
    live = Live(card)
    peer = Peer(f"udpout:127.0.0.1:{live.port}")
    try:
        yield live, peer, logs
    finally:
        peer.close()
        live.close()


def test_crc_of_a_2_gib_log_is_summed_across_loop_steps(spare):
    live, peer, logs = spare
    want = file_crc(logs / "00007.tlog")
    beats0 = peer.heartbeats
    crc_seq = send_raw(peer, Op.CALC_FILE_CRC32, b"/logs/00007.tlog")
    list_seq = send_raw(peer, Op.LIST_DIRECTORY, b"/logs")   # waits behind the CRC
    got = collect_replies(peer, {crc_seq: Op.CALC_FILE_CRC32, list_seq: Op.LIST_DIRECTORY},
                          wall_s=120.0)
    assert set(got) == {crc_seq, list_seq}, "no answer to the CRC or the listing"
    crc = got[crc_seq]
    assert answer(crc) == ACK and int.from_bytes(crc.data[:4], "little") == want
    beats_during_crc = peer.heartbeats - beats0
    # 2 GiB at 256 KiB per 2 ms step is 16 s of vehicle time: heartbeats at 1 Hz go on
    # (the loop never stalls; summed in one call the vehicle sent nothing meanwhile)
    assert beats_during_crc >= 5, beats_during_crc
    assert answer(got[list_seq]) == ACK
    assert live.served.error is None


def _wait_vehicle_s(live: Live, peer: Peer, t_s: float) -> None:
    """Poll the peer's link (never let its socket fill) until the vehicle clock is t_s."""
    assert peer.wait(lambda: live.vehicle.t_s >= t_s, 60.0), "the SIL vehicle stalled"


def test_idle_sessions_expire_and_a_full_house_is_a_refusal(spare, tmp_path):
    live, peer, logs = spare
    url = f"udpout:127.0.0.1:{live.port}"
    held = [peer.open(b"/logs/00001.tlog")[0] for _ in range(4)]
    opened_s = live.vehicle.t_s
    assert sorted(held) == [0, 1, 2, 3]
    out = tmp_path / "got.tlog"
    r = runner.invoke(app, ["log", "download", "1", "-o", str(out), "--connect", url])
    assert r.exit_code == 3, r.output
    assert "NO_SESSIONS_AVAILABLE" in r.output and "vtvl: error: FTP open" in r.output
    assert not out.exists()
    _wait_vehicle_s(live, peer, opened_s + SESSION_IDLE_TIMEOUT_US * 1e-6 + 0.5)
    r = runner.invoke(app, ["log", "download", "1", "-o", str(out), "--connect", url])
    assert r.exit_code == 0, r.output
    assert out.read_bytes() == LOG1
    for s in held:     # the vanished peer's sessions were closed
        assert answer(peer.request(Op.READ_FILE, session=s)) == INVALID


def test_a_session_in_use_outlives_the_idle_timeout(spare):
    live, peer, _logs = spare
    session, size = peer.open(b"/logs/00001.tlog")
    idle_s = SESSION_IDLE_TIMEOUT_US * 1e-6
    t0 = live.vehicle.t_s
    reads = 0
    while live.vehicle.t_s < t0 + 2 * idle_s:     # a read every idle/3 of vehicle time
        r = peer.request(Op.READ_FILE, session=session, offset=0)
        assert answer(r) == ACK and r.data == LOG1[:r.size], (reads, live.vehicle.t_s - t0, r)
        reads += 1
        _wait_vehicle_s(live, peer, live.vehicle.t_s + idle_s / 3)
    last_s = live.vehicle.t_s
    _wait_vehicle_s(live, peer, last_s + idle_s + 0.5)
    assert answer(peer.request(Op.READ_FILE, session=session)) == INVALID
    assert size == len(LOG1)


def test_a_download_continues_after_its_session_expired(spare, tmp_path):
    live, _peer, logs = spare
    ftp = live.vehicle.onboard_log.ftp
    want = (logs / "00002.tlog").read_bytes()
    paused = []

    def pause_once(done: int, total: int) -> None:
        """Stop asking (a link outage) until the vehicle closed the idle session."""
        if done > 20_000 and not paused:
            n = ftp.expired_sessions
            paused.append(n)
            deadline = time.monotonic() + 60.0
            while ftp.expired_sessions == n and time.monotonic() < deadline:
                time.sleep(0.01)

    with LogDownloader(live.gcs, protocol="ftp") as dl:
        res = dl.download(2, tmp_path / "two.tlog", progress=pause_once)
    assert paused and ftp.expired_sessions > paused[0], "the session never expired"
    assert (tmp_path / "two.tlog").read_bytes() == want and res.size == len(want)
