"""Signing: signed traffic accepted, unsigned rejected but for the allowlist, the far-future
forged timestamp guard, and SETUP_SIGNING kept away from frame hooks (never logged)."""

from __future__ import annotations

import socket

import pytest
from linkkit import mod, pump

from groundstation.link.connection import Connection
from groundstation.link.signing import (
    KeyFileError,
    SigningConfig,
    TimestampBound,
    guarded_mavlink_class,
    key_from_hex,
    key_from_passphrase,
    link_kind_for,
    load_key_file,
    signing_timestamp_now,
    write_key_file,
)
from groundstation.link.urls import parse_url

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


# ---------------------------------------------------------------- the timestamp bound
class _Store:
    """The bound a vehicle persisted (a list: what survives a power loss is the last)."""

    def __init__(self, fail: bool = False) -> None:
        self.saved: list[int] = []
        self.fail = fail

    def persist(self, bound: int) -> bool:
        if self.fail:
            return False
        self.saved.append(bound)
        return True


def _bounded_vehicle(store: _Store, floor: int, margin: int = 1000):
    """A vehicle-side connection (1/1) signing with KEY and a TimestampBound."""
    veh = Connection("udpin:127.0.0.1:0", system_id=1, component_id=1, gcs_heartbeat=False,
                     signing=SigningConfig(KEY, initial_timestamp=floor + 1))
    bound = TimestampBound(floor=floor, bound=floor, persist=store.persist,
                           margin_ticks=margin, clock=None)
    veh.mav.timestamp_bound = bound
    return veh, bound


def test_new_stream_at_or_below_the_floor_is_a_replay():
    store = _Store()
    floor = signing_timestamp_now()
    veh, bound = _bounded_vehicle(store, floor)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        collect(veh)
        # within pymavlink's 60 s new-stream window, but not above the stored bound
        old = signed_encoder(KEY, timestamp=floor - 100)
        sock.sendto(frame(old, tof(old, 1)), veh.local_address)
        assert pump([veh], lambda: veh.stats.signing_rejected == 1)
        assert bound.replays_rejected == 1 and not delivered_tof(veh)
        assert veh.mav.signing.timestamp == floor + 1   # a rejected frame moves nothing
        fresh = signed_encoder(KEY, timestamp=floor + 1)
        sock.sendto(frame(fresh, tof(fresh, 2)), veh.local_address)
        assert pump([veh], lambda: delivered_tof(veh) == [2])
    finally:
        sock.close()
        veh.close()


def test_a_frame_past_the_bound_is_acted_on_only_after_the_new_bound_is_stored():
    store = _Store()
    floor = signing_timestamp_now()
    veh, bound = _bounded_vehicle(store, floor, margin=1000)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    stored_when_delivered: list[tuple[int, int]] = []
    veh.subscribe(lambda m: stored_when_delivered.append(
        (m.time_usec, store.saved[-1] if store.saved else floor))
        if m.get_type() == "VTVL_TOF" else None)
    try:
        gcs = signed_encoder(KEY, timestamp=floor + 10)
        stamps = []
        for i, jump in enumerate((0, 500, 5000, 1)):   # the third is past the bound
            gcs.signing.timestamp += jump
            stamps.append(gcs.signing.timestamp)
            sock.sendto(frame(gcs, tof(gcs, i)), veh.local_address)
        assert pump([veh], lambda: len(stored_when_delivered) == 4)
        for (_, stored), stamp in zip(stored_when_delivered, stamps, strict=True):
            assert stamp <= stored    # a power loss here leaves a bound above the frame
        assert bound.saves == 2 and store.saved == [floor + 10 + 1000, stamps[2] + 1000]
    finally:
        sock.close()
        veh.close()


def test_a_bound_that_cannot_be_stored_drops_the_frame_in_and_out():
    store = _Store(fail=True)
    floor = signing_timestamp_now()
    veh, bound = _bounded_vehicle(store, floor)
    peer = Connection(f"udpout:127.0.0.1:{veh.local_address[1]}", signing=SigningConfig(KEY))
    try:
        collect(veh)
        collect(peer)
        peer.mav.signing.timestamp = floor + 5000   # past the bound: needs a save
        peer.send(peer.mav.vtvl_tof_encode(1, 1.0, 1))
        assert pump([veh], lambda: veh.stats.signing_rejected >= 1)
        assert not delivered_tof(veh) and bound.store_failures >= 1
        # outgoing: a frame past the bound never reaches the wire
        veh.mav.signing.timestamp = floor + 5000
        sent = veh.stats.snapshot()["tx_messages"]
        veh.send(veh.mav.vtvl_tof_encode(2, 1.0, 1))
        assert veh.stats.snapshot()["tx_messages"] == sent   # never written
        store.fail = False
        veh.send(veh.mav.vtvl_tof_encode(3, 1.0, 1))
        assert pump([peer], lambda: delivered_tof(peer) == [3])
        assert store.saved == [floor + 5000 + 1000]
    finally:
        peer.close()
        veh.close()


def test_outgoing_timestamps_follow_the_clock_within_the_bound():
    store = _Store()
    now = signing_timestamp_now()
    bound = TimestampBound(floor=0, bound=0, persist=store.persist, margin_ticks=10_000,
                           clock=lambda: now + 50_000)
    enc = guarded_mavlink_class(mod)(None, srcSystem=1, srcComponent=1)
    enc.signing.secret_key = KEY
    enc.signing.sign_outgoing = True
    enc.signing.timestamp = 7
    enc.timestamp_bound = bound
    frames: list[bytes] = []
    enc.file = type("Sink", (), {"write": lambda self, b: frames.append(bytes(b))})()
    enc.send(enc.vtvl_tof_encode(1, 1.0, 1))
    enc.send(enc.vtvl_tof_encode(2, 1.0, 1))
    stamps = [int.from_bytes(f[-12:-6], "little") for f in frames]
    assert stamps == [now + 50_000, now + 50_000 + 1]
    assert store.saved == [now + 50_000 + 10_000]


# ---------------------------------------------------------------- keys and link kinds
def test_key_files_raw_and_hex(tmp_path):
    raw = tmp_path / "raw.key"
    raw.write_bytes(KEY)
    assert load_key_file(raw) == KEY
    hexed = tmp_path / "hex.key"
    hexed.write_text(f"  {KEY.hex().upper()}\n")
    assert load_key_file(hexed) == KEY
    written = tmp_path / "new.key"
    write_key_file(written, KEY)
    assert load_key_file(written) == KEY
    assert oct(written.stat().st_mode & 0o777) == "0o600"
    with pytest.raises(FileExistsError):
        write_key_file(written, WRONG)
    write_key_file(written, WRONG, overwrite=True)
    assert load_key_file(written) == WRONG
    for content in (b"", b"abc", KEY.hex()[:-1].encode(), ("z" * 64).encode(),
                    bytes(range(200, 233)), KEY + b"\n"):
        bad = tmp_path / "bad.key"
        bad.write_bytes(content)
        with pytest.raises(KeyFileError) as exc:
            load_key_file(bad)
        assert "\n" not in str(exc.value)
    with pytest.raises(KeyFileError):
        load_key_file(tmp_path / "missing.key")
    with pytest.raises(KeyFileError):
        load_key_file(tmp_path)   # a directory
    assert key_from_hex(KEY.hex()) == KEY
    with pytest.raises(KeyFileError):
        key_from_hex("00")


def test_link_kind_comes_from_the_transport_and_can_only_get_stricter():
    cases = {("serial:/dev/ttyACM0", None): "usb", ("pty:/tmp/x", "usb"): "usb",
             ("serial:/dev/ttyUSB0", "radio"): "radio", ("udpin:127.0.0.1:1", None): "radio",
             ("udpin:127.0.0.1:1", "usb"): "radio", ("tcpin:127.0.0.1:1", "usb"): "radio",
             ("udpout:127.0.0.1:1", None): "radio", ("tcp:127.0.0.1:1", "usb"): "radio"}
    for (url, asked), kind in cases.items():
        assert link_kind_for(parse_url(url), asked) == kind, (url, asked)
    with pytest.raises(ValueError):
        link_kind_for(parse_url("serial:/dev/ttyACM0"), "wifi")
