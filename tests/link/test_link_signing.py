"""Signing: signed traffic accepted, unsigned rejected but for the allowlist, the far-future
forged timestamp guard, and SETUP_SIGNING kept away from frame hooks (never logged)."""

from __future__ import annotations

import socket

import pytest
from linkkit import mod, pump

from groundstation.link.connection import Connection
from groundstation.link.signing import (
    SigningConfig,
    guarded_mavlink_class,
    key_from_passphrase,
    signing_timestamp_now,
)

KEY = key_from_passphrase("vtvl test key")
WRONG = key_from_passphrase("attacker")


def signed_encoder(key: bytes | None, timestamp: int | None = None, link_id: int = 0):
    """A vehicle-side encoder (1/1) signing with ``key`` (None: unsigned)."""
    mav = mod.MAVLink(None, srcSystem=1, srcComponent=1)
    if key is not None:
        mav.signing.secret_key = key
        mav.signing.sign_outgoing = True
        mav.signing.link_id = link_id
        mav.signing.timestamp = signing_timestamp_now() if timestamp is None else timestamp
    return mav


def frame(mav, msg) -> bytes:
    buf = msg.pack(mav)
    mav.seq = (mav.seq + 1) & 0xFF
    return buf


@pytest.fixture
def gcs_and_sender():
    gcs = Connection("udpin:127.0.0.1:0", signing=SigningConfig(key=KEY))
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    addr = gcs.local_address
    yield gcs, (lambda data: sock.sendto(data, addr))
    gcs.close()
    sock.close()


def tof(mav, t: int):
    return mav.vtvl_tof_encode(t, 1.0, 1)


#: what each connection delivered, by connection (a compiled Connection takes no new
#: attributes)
_GOT: dict[int, list] = {}


def got(gcs) -> list:
    return _GOT[id(gcs)]


def delivered_tof(gcs) -> list[int]:
    return [m.time_usec for m in got(gcs) if m.get_type() == "VTVL_TOF"]


def collect(gcs):
    _GOT[id(gcs)] = []
    gcs.subscribe(_GOT[id(gcs)].append)


def test_signed_accepted_unsigned_rejected_allowlist_passes(gcs_and_sender):
    gcs, send = gcs_and_sender
    collect(gcs)
    good = signed_encoder(KEY)
    plain = signed_encoder(None)
    send(frame(good, tof(good, 1)))
    send(frame(plain, tof(plain, 2)))  # unsigned: rejected
    send(frame(plain, plain.heartbeat_encode(mod.MAV_TYPE_ROCKET, 0, 0, 0, 4)))  # allowlisted
    send(frame(plain, plain.radio_status_encode(1, 2, 3, 4, 5, 6, 7)))  # allowlisted
    bad = signed_encoder(WRONG)
    send(frame(bad, tof(bad, 3)))  # wrong key: rejected
    assert pump([gcs], lambda: gcs.stats.signing_rejected >= 2 and gcs.presence.is_up(1, 1))
    pump([gcs], lambda: False, timeout_s=0.1)
    assert delivered_tof(gcs) == [1]
    assert gcs.stats.signing_rejected == 2
    assert {m.get_type() for m in got(gcs)} >= {"HEARTBEAT", "RADIO_STATUS", "VTVL_TOF"}
    assert gcs.stats.bad_crc == 0


def test_far_future_forged_timestamp_does_not_lock_out_genuine_traffic(gcs_and_sender):
    gcs, send = gcs_and_sender
    collect(gcs)
    good = signed_encoder(KEY)
    send(frame(good, tof(good, 1)))
    assert pump([gcs], lambda: delivered_tof(gcs) == [1])
    # A forged frame on the same stream (link 0, sysid 1, compid 1), valid CRC, wrong
    # signature, timestamp a year ahead.
    forger = signed_encoder(WRONG, timestamp=good.signing.timestamp + 100_000 * 86400 * 365)
    send(frame(forger, tof(forger, 666)))
    for t in (2, 3, 4):
        send(frame(good, tof(good, t)))
    assert pump([gcs], lambda: len(delivered_tof(gcs)) >= 4)
    assert delivered_tof(gcs) == [1, 2, 3, 4]
    assert gcs.stats.signing_rejected == 1

    # the same sequence through pymavlink's own class locks the stream out (why the guard exists)
    def run(cls) -> list[int]:
        rx = cls(None)
        rx.signing.secret_key = KEY
        rx.signing.allow_unsigned_callback = lambda _m, _id: False
        g = signed_encoder(KEY)
        f = signed_encoder(WRONG, timestamp=g.signing.timestamp + 10**13)
        out = []
        for buf in (
            frame(g, tof(g, 1)),
            frame(f, tof(f, 666)),
            frame(g, tof(g, 2)),
            frame(g, tof(g, 3)),
        ):
            try:
                out.append(rx.decode(bytearray(buf)).time_usec)
            except mod.MAVError:
                pass
        return out

    assert run(guarded_mavlink_class(mod)) == [1, 2, 3]
    assert run(mod.MAVLink) == [1]


def test_replayed_old_signed_frame_is_rejected(gcs_and_sender):
    gcs, send = gcs_and_sender
    collect(gcs)
    good = signed_encoder(KEY)
    first = frame(good, tof(good, 1))
    send(first)
    send(frame(good, tof(good, 2)))
    assert pump([gcs], lambda: len(delivered_tof(gcs)) == 2)
    send(first)  # a replay of an old genuine frame
    assert pump([gcs], lambda: gcs.stats.signing_rejected == 1)
    assert delivered_tof(gcs) == [1, 2]


def test_connections_sign_both_ways_and_setup_signing_is_never_hooked():
    veh = Connection("udpin:127.0.0.1:0", system_id=1, component_id=1, gcs_heartbeat=False)
    host, port = veh.local_address
    gcs = Connection(f"udpout:{host}:{port}")
    gcs_frames: list = []
    veh_frames: list = []
    gcs.add_frame_hook(lambda d, raw, t: gcs_frames.append(raw))
    veh.add_frame_hook(lambda d, raw, t: veh_frames.append(raw))
    got: list = []
    veh.subscribe(got.append)
    try:
        # provisioning: the GCS sends the key, the vehicle adopts it
        gcs.send(gcs.mav.setup_signing_encode(1, 1, list(KEY), signing_timestamp_now()))
        msg = veh.wait_for(lambda m: m.get_type() == "SETUP_SIGNING", timeout_s=2.0)
        assert bytes(msg.secret_key) == KEY
        veh.setup_signing(bytes(msg.secret_key))
        gcs.setup_signing(SigningConfig(key=KEY, link_id=3))
        for raw in gcs_frames + veh_frames:  # no hook ever saw the key
            assert KEY not in bytes(raw)
            assert raw[7:10] != bytes([0, 1, 0])  # msgid 256 = SETUP_SIGNING
        gcs.send(gcs.mav.vtvl_tof_encode(7, 1.0, 1))
        m = veh.wait_for(lambda m: m.get_type() == "VTVL_TOF", timeout_s=2.0)
        assert m._signed and m._link_id == 3
        veh.send(veh.mav.vtvl_tof_encode(8, 1.0, 1))
        m = gcs.wait_for(lambda m: m.get_type() == "VTVL_TOF", timeout_s=2.0)
        assert m._signed and m.time_usec == 8
        assert veh.stats.signing_rejected == gcs.stats.signing_rejected == 0
    finally:
        gcs.close()
        veh.close()


def test_signing_config_validates_and_hides_the_key():
    with pytest.raises(ValueError):
        SigningConfig(key=b"short")
    assert KEY.hex() not in repr(SigningConfig(key=KEY))
