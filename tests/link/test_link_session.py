"""Session clock, presence up/down on a fast SimClock, replay of a tlog, frame hooks."""

from __future__ import annotations

import struct
import time

import pytest
from linkkit import mod, pump, sample_frames

from groundstation.link.clock import SimClock, WallClock
from groundstation.link.connection import Connection
from groundstation.link.errors import LinkClosed, LinkTimeout


def test_sim_clock_rules():
    c = SimClock(start_s=5.0, unix_epoch_s=1000.0)
    assert c.now_s() == 5.0 and c.unix_time_us() == 1_005_000_000
    assert c.advance(0.5) == 5.5
    c.set(7.0)
    with pytest.raises(ValueError):
        c.set(6.0)
    with pytest.raises(ValueError):
        c.advance(-1)
    w = WallClock()
    assert w.now_s() <= w.now_s()


def test_presence_on_a_sim_clock_at_20x_real_time():
    clock = SimClock()
    veh = Connection(
        "udpin:127.0.0.1:0", system_id=1, component_id=1, gcs_heartbeat=False, clock=clock
    )
    veh.set_heartbeat(
        lambda: veh.mav.heartbeat_encode(mod.MAV_TYPE_ROCKET, mod.MAV_AUTOPILOT_GENERIC, 0, 0, 4)
    )
    host, port = veh.local_address
    gcs = Connection(f"udpout:{host}:{port}", clock=clock, link_timeout_s=2.0)
    try:
        step_s = 0.05  # 50 ms of simulation per 1-2.5 ms of wall time: 20x or faster
        wall_t0 = time.monotonic()
        for _ in range(800):  # 40 simulated seconds
            clock.advance(step_s)
            veh.poll(0.0)
            gcs.poll(0.001)
        assert time.monotonic() - wall_t0 < 40.0 / 2  # the link really ran faster than real time
        assert gcs.presence.is_up(1, 1)
        assert [e.kind for e in gcs.events] == ["up"]  # never seen as lost
        assert 35 <= gcs.presence[(1, 1)].heartbeats <= 42  # 1 Hz in simulated time
        assert 35 <= veh.presence[(255, 190)].heartbeats <= 42
        assert gcs.stats.rtt_count > 30

        veh.set_heartbeat(None)
        veh.heartbeat_hz = 0.0  # the vehicle falls silent
        last_s = gcs.presence[(1, 1)].last_heartbeat_s
        for _ in range(80):
            clock.advance(step_s)
            veh.poll(0.0)
            gcs.poll(0.001)
        down = [e for e in gcs.events if e.kind == "down"]
        assert len(down) == 1 and down[0].reason == "timeout"
        assert 2.0 < down[0].time_s - last_s <= 2.0 + step_s + 1e-9
        # wait_for times out on the session clock, not on the wall
        clock_start = clock.now_s()

        def tick(_m=None):
            clock.advance(0.5)
            return False

        gcs.subscribe(tick)
        with pytest.raises(LinkTimeout):
            gcs.wait_for(lambda m: False, timeout_s=1.0, wall_timeout_s=2.0)
        assert clock.now_s() >= clock_start
    finally:
        gcs.close()
        veh.close()


def test_wait_for_on_a_stalled_sim_clock_is_bounded_by_wall_time():
    gcs = Connection("udpin:127.0.0.1:0", clock=SimClock())
    try:
        with pytest.raises(LinkTimeout):
            gcs.wait_for(lambda m: True, timeout_s=1.0, wall_timeout_s=0.1)
    finally:
        gcs.close()


def test_tlog_replay_delivers_frames_on_log_time(tmp_path):
    frames = sample_frames(100, seed=7)
    t0_us = 1_700_000_000_000_000
    path = tmp_path / "flight.tlog"
    with open(path, "wb") as f:
        for k, fr in enumerate(frames):
            f.write(struct.pack(">Q", t0_us + 10_000 * k) + fr)
        f.write(struct.pack(">Q", t0_us + 10_000 * 100) + frames[0][:7])  # truncated last record
    conn = Connection(f"file:{path}")
    got: list = []
    conn.subscribe(got.append)
    hook_frames: list = []
    conn.add_frame_hook(lambda d, raw, t_us: hook_frames.append((d, raw, t_us)))
    with pytest.raises(LinkClosed):
        conn.wait_for(lambda m: False, timeout_s=100.0)
    assert len(got) == 100
    assert [h[1] for h in hook_frames if h[0] == "rx"] == frames
    assert conn.clock.unix_time_us() == t0_us + 10_000 * 99
    assert conn.presence.is_up(1, 1)
    assert conn.stats.tx_dropped_bytes > 0  # our heartbeat had nowhere to go; no error
    conn.close()


def test_frame_hooks_see_tx_and_rx_frames_with_time():
    veh = Connection("udpin:127.0.0.1:0", system_id=1, component_id=1, gcs_heartbeat=False)
    host, port = veh.local_address
    gcs = Connection(f"udpout:{host}:{port}")
    seen: list = []
    remove = gcs.add_frame_hook(lambda d, raw, t: seen.append((d, bytes(raw), t)))
    try:
        veh_seen: list = []
        veh.add_frame_hook(lambda d, raw, t: veh_seen.append((d, raw)))
        assert pump([gcs, veh], lambda: len(veh_seen) >= 2)
        tx = [s for s in seen if s[0] == "tx"]
        assert tx and tx[0][1][0] == 0xFD
        assert abs(tx[0][2] - WallClock().unix_time_us()) < 5_000_000
        assert {raw for d, raw in veh_seen if d == "rx"} <= {raw for d, raw, t in tx}
        assert any(d == "tx" for d, raw in veh_seen)  # its TIMESYNC reply
        veh.send(veh.mav.vtvl_tof_encode(1, 2.0, 1))
        assert pump([gcs, veh], lambda: any(s[0] == "rx" for s in seen))
        remove()
        n = len(seen)
        gcs.send(gcs.mav.vtvl_tof_encode(1, 2.0, 1))
        assert len(seen) == n
    finally:
        gcs.close()
        veh.close()


def test_send_fields_writes_what_send_writes_signed_or_not():
    """``send_fields`` (no message object) and ``send`` (pymavlink's) put the same frames,
    sequence numbers and counters on a real UDP socket, unsigned and signed."""
    from groundstation.link import codec

    veh = Connection("udpin:127.0.0.1:0", system_id=1, component_id=1, gcs_heartbeat=False)
    host, port = veh.local_address
    gcs = Connection(f"udpout:{host}:{port}", heartbeat_hz=0)
    tx: list[bytes] = []
    gcs.add_frame_hook(lambda d, raw, t: d == "tx" and tx.append(bytes(raw)))
    rx: list = []
    veh.subscribe(rx.append)
    data = [codec.Imu(5, (0.1, 0.2, 9.8), (0.01, -0.02, 0.03), fields_updated=0x3F),
            codec.Gnss(7, 3, 37.5, 127.0, 20.0, h_acc_m=1.5),
            codec.VehicleState(9, (1, 2, 3), (0, 0, 1), (1, 0, 0, 0), (0, 0, 0), 0.1, 3, 0,
                               codec.FlightMode.ALT_HOLD, True)]
    try:
        for key in (None, bytes(range(32))):
            if key is not None:   # the unsigned round is read before the key is set
                assert pump([gcs, veh], lambda: len(rx) >= 6)
                gcs.setup_signing(key)
                veh.setup_signing(key)
            for d in data:
                seq = gcs.mav.seq
                gcs.send_fields(*codec.encode_fields(d))
                fast = tx[-1]
                gcs.mav.seq = seq
                if key is not None:   # a signed frame carries the next timestamp
                    gcs.mav.signing.timestamp -= 1
                gcs.send(codec.encode(gcs.mav, d))
                assert fast == tx[-1], type(d).__name__
                assert (fast[0], fast[2] & 1) == (0xFD, int(key is not None))
        assert gcs.mav.total_packets_sent == 12
        assert gcs.stats.snapshot()["tx_messages"] == 12
        # all six unsigned frames arrive; of each signed pair (one timestamp) the second
        # is a replay to the receiver and refused
        assert pump([gcs, veh], lambda: len(rx) >= 9)
        plain = mod.MAVLink(None)
        want = [codec.decode(plain.decode(bytearray(f))) for f in tx[0:6:2]]
        assert [type(w) for w in want] == [type(d) for d in data]
        pairs = [w for w in want for _ in range(2)]
        assert [repr(codec.decode(m)) for m in rx] == [repr(w) for w in pairs + want]
        assert [m._signed for m in rx] == [False] * 6 + [True] * 3
    finally:
        gcs.close()
        veh.close()
