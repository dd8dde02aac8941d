"""Card states reported in telemetry, arming refused when LOG_REQUIRED, a queue that never
blocks the fast loop."""

from __future__ import annotations

import time

import pytest
from olkit import CAL_TIME_S, Live

from groundstation.link.commands import CommandRejected, MavResult
from groundstation.onboard_log.card import CardState, SdCard
from groundstation.onboard_log.logger import OnboardLogger

LOGGING_BIT = 16777216   # MAV_SYS_STATUS_LOGGING


def _refused_arm(live: Live) -> CommandRejected:
    live.wait_sim(CAL_TIME_S + 0.3)
    with pytest.raises(CommandRejected) as refused:
        live.cmd.arm(timeout_s=1.0)
    assert refused.value.result == MavResult.TEMPORARILY_REJECTED
    return refused.value


def test_missing_card_reported_and_arming_refused_when_required(tmp_path):
    live = Live(tmp_path / "no-card", params={"LOG_REQUIRED": 1})
    try:
        live.wait_for(lambda: live.named.get("LOG_STATE") == CardState.MISSING)
        live.wait_for(lambda: live.sys_status is not None)
        s = live.sys_status
        assert s.onboard_control_sensors_present & LOGGING_BIT
        assert s.onboard_control_sensors_enabled & LOGGING_BIT
        assert not s.onboard_control_sensors_health & LOGGING_BIT
        live.wait_for(lambda: any("card missing" in t for t in live.texts))
        refused = _refused_arm(live)
        assert "log required: card missing" in refused.reason
        assert not live.vehicle.fs.state.armed
        # the card goes in: ready, healthy, arming accepted
        (tmp_path / "no-card").mkdir()
        live.wait_for(lambda: live.named.get("LOG_STATE") == CardState.READY)
        live.wait_for(lambda: live.sys_status.onboard_control_sensors_health & LOGGING_BIT)
        assert live.cmd.arm(timeout_s=1.0).accepted
        assert live.cmd.disarm(timeout_s=1.0).accepted
    finally:
        live.close()


def test_missing_card_does_not_block_arming_unless_required(tmp_path):
    live = Live(tmp_path / "no-card")           # LOG_REQUIRED 0 (default)
    try:
        live.wait_sim(CAL_TIME_S + 0.3)
        assert live.cmd.arm(timeout_s=1.0).accepted
        live.wait_sim(live.vehicle.t_s + 1.5)
        # records that should have gone to the card are counted and reported
        live.wait_for(lambda: live.named.get("LOG_DROP", 0) > 100)
        assert any("records dropped" in t for t in live.texts)
        assert live.cmd.disarm(timeout_s=1.0).accepted
    finally:
        live.close()


def test_full_card_reported_and_arming_refused(tmp_path):
    sd = tmp_path / "card"
    (sd / "logs").mkdir(parents=True)
    (sd / "logs" / "00001.tlog").write_bytes(b"\0" * 5000)
    live = Live(sd, params={"LOG_REQUIRED": 1}, capacity=4000)
    try:
        live.wait_for(lambda: live.named.get("LOG_STATE") == CardState.FULL)
        live.wait_for(lambda: any("card full" in t for t in live.texts))
        assert "log required: card full" in _refused_arm(live).reason
    finally:
        live.close()


def test_card_filling_in_flight_and_write_error_are_reported(tmp_path):
    live = Live(tmp_path / "card", capacity=150_000)
    (tmp_path / "card").mkdir()
    try:
        live.wait_sim(CAL_TIME_S + 0.3)
        assert live.cmd.arm(timeout_s=1.0).accepted
        live.wait_for(lambda: live.named.get("LOG_STATE") == CardState.FULL)
        live.wait_for(lambda: live.named.get("LOG_DROP", 0) > 0)
        assert any("card full" in t for t in live.texts)
        assert live.vehicle.fs.state.armed, "a full card never disarms in flight"
        assert live.cmd.disarm(timeout_s=1.0).accepted
        f = live.vehicle.onboard_log.card.list_logs()[0]
        assert f.size <= 150_000
        # a write error on a fresh card: reported, then recovered into a new file
        live.vehicle.onboard_log.card.capacity_bytes = None
        live.vehicle.onboard_log.card.inject(CardState.WRITE_ERROR)
        live.wait_for(lambda: live.named.get("LOG_STATE") == CardState.WRITE_ERROR)
        assert any("write error" in t for t in live.texts)
        live.vehicle.onboard_log.card.inject(None)
        live.wait_for(lambda: live.named.get("LOG_STATE") == CardState.READY)
    finally:
        live.close()


def test_full_queue_drops_and_counts_without_blocking(tmp_path):
    (tmp_path / "logs").mkdir()
    lg = OnboardLogger(SdCard(tmp_path), queue_bytes=16 * 1024)
    try:
        lg.start_file()
        frame = bytes([0xFD, 9, 0, 0, 0, 1, 1, 0, 0, 0]) + bytes(11)  # heartbeat-sized
        t0 = time.perf_counter()
        for i in range(50_000):
            lg.record_frame(frame, i)
        per_record_us = (time.perf_counter() - t0) / 50_000 * 1e6
        assert per_record_us < 20, per_record_us      # O(1), no I/O on this thread
        assert lg.dropped_queue > 0
        lg.stop_file()
        assert lg.wait_idle()
        assert lg.records_written + lg.dropped == 50_000
        assert (tmp_path / "logs" / "00001.tlog").stat().st_size == lg.records_written * 29
    finally:
        lg.close()
