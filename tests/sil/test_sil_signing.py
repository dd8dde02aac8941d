"""SIL vehicle signing: provisioning over USB (a serial line) only and disarmed, the link
kind taken from the transport, unsigned commands rejected, unsigned traffic never counted
as the ground station, the timestamp resuming above the stored bound after a reboot."""

from __future__ import annotations

import os
import time

import pytest

from groundstation.gnc_mirror.enums import Failsafe, FlightMode
from groundstation.gnc_mirror.params import ParamTable
from groundstation.link.commands import CommandClient, CommandTimeout
from groundstation.link.connection import Connection
from groundstation.link.signing import SigningConfig, key_from_passphrase, signing_timestamp_now
from groundstation.link.tlog import TlogReader, TlogWriter
from groundstation.sil.serve import ServedVehicle, ServeOptions
from groundstation.sil.signing_store import SigningRecord, SigningStore

KEY = bytes(range(1, 33))
WRONG = key_from_passphrase("not the key")
FAST = {"CAL_TIME": 0.2}


def _serve(storage, url="udpin:127.0.0.1:0", link_kind="usb", **kw) -> ServedVehicle:
    served = ServedVehicle(url, options=ServeOptions(
        speed=2.0, params=ParamTable(FAST), link_kind=link_kind, storage_dir=storage, **kw))
    return served.start()


def _udp_url(served: ServedVehicle) -> str:
    return f"udpout:127.0.0.1:{served.conn.local_address[1]}"


def _gcs(url: str, signing=None) -> Connection:
    gcs = Connection(url, heartbeat_hz=5.0, signing=signing)
    gcs.wait_for(lambda m: m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 1, 5.0)
    return gcs


def _provision(gcs: Connection, key: bytes) -> str:
    gcs.send(gcs.mav.setup_signing_encode(1, 1, key, signing_timestamp_now()))
    text = gcs.wait_for(lambda m: m.get_type() == "STATUSTEXT" and "sign" in m.text.lower(),
                        3.0)
    return text.text


def _provisioned_store(storage) -> SigningStore:
    """A store holding KEY, as a vehicle provisioned earlier leaves it."""
    store = SigningStore(storage / "signing.json")
    store.save(SigningRecord(KEY, signing_timestamp_now()))
    return store


def _ready(served: ServedVehicle) -> bool:
    """Calibrated, converged, hearing a ground station: arming would be accepted."""
    return not served.vehicle.fs.prearm_failures()


def _wait(cond, wall_s: float, *conns: Connection) -> bool:
    """Poll ``conns`` (their heartbeats go out) until ``cond()`` or the wall deadline."""
    deadline = time.monotonic() + wall_s
    while not cond():
        if time.monotonic() > deadline:
            return False
        for c in conns:
            c.poll(0.01)
    return True


def test_provision_over_usb_then_unsigned_arm_rejected_signed_accepted(tmp_path):
    tty = tmp_path / "ttyVTVL"
    served = _serve(tmp_path, url=f"pty:{tty}")
    try:
        assert served.vehicle.protocol.link_kind == "usb"
        tlog = tmp_path / "gcs.tlog"
        gcs = _gcs(f"serial:{tty}")
        writer = TlogWriter(tlog)
        gcs.add_frame_hook(writer.hook)
        assert _provision(gcs, KEY) == "signing enabled"
        assert served.vehicle.protocol.signing_enabled
        rejected_before = served.conn.stats.snapshot()["signing_rejected"]
        with pytest.raises(CommandTimeout):
            CommandClient(gcs).arm(timeout_s=0.3, retries=1)
        assert served.conn.stats.snapshot()["signing_rejected"] > rejected_before
        assert not served.vehicle.fs.state.armed
        gcs.close()
        writer.close()
        signed = _gcs(f"serial:{tty}", signing=SigningConfig(KEY, link_id=1))
        assert CommandClient(signed).arm(timeout_s=1.0).accepted
        signed.close()
        ids = {r.msg.get_type() for r in TlogReader(tlog) if r.msg is not None}
        assert "SETUP_SIGNING" not in ids and "HEARTBEAT" in ids
        assert KEY not in tlog.read_bytes()
        stored = SigningStore(tmp_path / "signing.json").load()
        assert stored is not None and stored.key == KEY
        assert oct(os.stat(tmp_path / "signing.json").st_mode & 0o777) == "0o600"
    finally:
        served.stop()


def test_setup_signing_refused_on_a_network_link_even_when_usb_is_asked(tmp_path):
    """A stranger on the UDP port cannot provision a key and lock the ground station out:
    the transport makes the link radio, whatever ``link_kind`` says."""
    served = _serve(tmp_path, link_kind="usb")
    try:
        assert served.vehicle.protocol.link_kind == "radio"
        stranger = _gcs(_udp_url(served))
        assert _provision(stranger, KEY) == "signing setup refused: USB only"
        assert not served.vehicle.protocol.signing_enabled
        assert SigningStore(tmp_path / "signing.json").load() is None
        stranger.close()
        genuine = _gcs(_udp_url(served))   # unsigned, as before: still in command
        cmd = CommandClient(genuine)
        assert _wait(lambda: _ready(served), 10.0, genuine)
        assert cmd.arm(timeout_s=1.0).accepted
        genuine.close()
    finally:
        served.stop()


def test_setup_signing_refused_over_serial_marked_radio_and_while_armed(tmp_path):
    served = _serve(tmp_path / "radio", url=f"pty:{tmp_path / 'ttyR'}", link_kind="radio")
    try:
        assert served.vehicle.protocol.link_kind == "radio"   # stricter than the transport
        gcs = _gcs(f"serial:{tmp_path / 'ttyR'}")
        assert _provision(gcs, KEY) == "signing setup refused: USB only"
        assert not served.vehicle.protocol.signing_enabled
        gcs.close()
    finally:
        served.stop()
    served = _serve(tmp_path / "usb", url=f"pty:{tmp_path / 'ttyU'}")
    try:
        gcs = _gcs(f"serial:{tmp_path / 'ttyU'}")
        assert _wait(lambda: _ready(served), 10.0, gcs)
        assert CommandClient(gcs).arm(timeout_s=1.0).accepted
        assert _provision(gcs, KEY) == "signing setup refused: disarm first"
        assert not served.vehicle.protocol.signing_enabled
        gcs.close()
    finally:
        served.stop()


def test_unsigned_setup_signing_over_usb_replaces_a_lost_key(tmp_path):
    """USB while disarmed is the way back when the key is lost (as on the firmware)."""
    _provisioned_store(tmp_path)
    tty = tmp_path / "ttyVTVL"
    served = _serve(tmp_path, url=f"pty:{tty}")
    try:
        assert served.vehicle.protocol.signing_enabled
        gcs = _gcs(f"serial:{tty}")       # without the old key
        new_key = key_from_passphrase("the new key")
        assert _provision(gcs, new_key) == "signing enabled"
        assert SigningStore(tmp_path / "signing.json").load().key == new_key
        gcs.close()
    finally:
        served.stop()


def test_only_heartbeat_and_radio_status_pass_unsigned_on_a_radio_link(tmp_path):
    """What pymavlink's allow_unsigned_callback lets through to a signed vehicle on a
    network link: HEARTBEAT and RADIO_STATUS, nothing that commands it."""
    _provisioned_store(tmp_path)
    served = _serve(tmp_path)
    try:
        mav = served.conn.mav
        module = served.conn.module
        admitted = {cls.msgname for msg_id, cls in module.mavlink_map.items()
                    if mav.signing.allow_unsigned_callback(mav, msg_id)}
        assert admitted == {"HEARTBEAT", "RADIO_STATUS"}
    finally:
        served.stop()


def test_unsigned_gcs_heartbeats_do_not_hold_off_the_link_failsafe(tmp_path):
    """Armed on the pad with signing on: the genuine ground station falls silent while a
    stranger sends GCS heartbeats, unsigned and signed with a wrong key, under the genuine
    station's own IDs. The vehicle counts none of them: the link-loss failsafe disarms it."""
    _provisioned_store(tmp_path)
    served = _serve(tmp_path)
    url = _udp_url(served)
    fs = served.vehicle.fs
    try:
        genuine = _gcs(url, signing=SigningConfig(KEY))
        assert _wait(lambda: _ready(served), 10.0, genuine)
        assert CommandClient(genuine).arm(timeout_s=1.0).accepted
        strangers = [Connection(url, heartbeat_hz=5.0),
                     Connection(url, heartbeat_hz=5.0, signing=SigningConfig(WRONG))]
        try:
            assert _wait(lambda: served.conn.stats.snapshot()["signing_rejected"] > 0
                         and fs.state.armed, 5.0, *strangers)
            genuine.close()
            assert _wait(lambda: fs.state.mode == FlightMode.DISARMED, 10.0, *strangers), \
                "the stranger's heartbeats kept the vehicle armed"
            assert fs.state.failsafe_flags & Failsafe.LINK_LOST
        finally:
            for s in strangers:
                s.close()
    finally:
        served.stop()


def test_reboot_resumes_above_the_stored_bound_and_link_recovers(tmp_path):
    store = _provisioned_store(tmp_path)
    before = store.load().timestamp
    served = _serve(tmp_path)
    try:
        assert served.vehicle.protocol.signing_enabled
        assert served.conn.mav.signing.timestamp > before
        assert store.load().timestamp >= served.conn.mav.signing.timestamp
        signed = _gcs(_udp_url(served), signing=SigningConfig(KEY, link_id=1))
        msg = signed.wait_for(lambda m: m.get_type() == "VTVL_STATE", 3.0)
        assert msg.get_signed()
        signed.close()
    finally:
        served.stop()


def test_setup_that_cannot_be_stored_changes_nothing(tmp_path):
    """The store is a file where a directory should be: the key is not taken (a vehicle
    that signed until its next reboot only would fail open)."""
    storage = tmp_path / "not-a-directory"
    storage.write_text("")
    tty = tmp_path / "ttyVTVL"
    served = _serve(storage, url=f"pty:{tty}")
    try:
        gcs = _gcs(f"serial:{tty}")
        assert _provision(gcs, KEY) == "signing setup failed: storage write"
        assert not served.vehicle.protocol.signing_enabled
        gcs.close()
    finally:
        served.stop()
