"""SIL vehicle signing (issue 8 rows 3, 5, 6): provisioning over USB only and disarmed,
unsigned commands rejected, the timestamp resuming past the stored one after a reboot."""

from __future__ import annotations

import os

import pytest

from groundstation.gnc_mirror.params import ParamTable
from groundstation.link.commands import CommandClient, CommandTimeout
from groundstation.link.connection import Connection
from groundstation.link.signing import SigningConfig, signing_timestamp_now
from groundstation.link.tlog import TlogReader, TlogWriter
from groundstation.sil.serve import ServedVehicle, ServeOptions
from groundstation.sil.signing_store import SigningStore

KEY = bytes(range(1, 33))
FAST = {"CAL_TIME": 0.2}


def _serve(tmp_path, link_kind="usb", **kw) -> tuple[ServedVehicle, int]:
    served = ServedVehicle("udpin:127.0.0.1:0", options=ServeOptions(
        speed=2.0, params=ParamTable(FAST), link_kind=link_kind, storage_dir=tmp_path, **kw))
    return served.start(), served.conn.local_address[1]


def _gcs(port: int, signing=None) -> Connection:
    gcs = Connection(f"udpout:127.0.0.1:{port}", heartbeat_hz=5.0, signing=signing)
    gcs.wait_for(lambda m: m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 1, 5.0)
    return gcs


def _provision(gcs: Connection, key: bytes) -> str:
    gcs.send(gcs.mav.setup_signing_encode(1, 1, key, signing_timestamp_now()))
    text = gcs.wait_for(lambda m: m.get_type() == "STATUSTEXT" and "sign" in m.text.lower(),
                        3.0)
    return text.text


def test_provision_then_unsigned_arm_rejected_signed_accepted(tmp_path):
    served, port = _serve(tmp_path)
    try:
        tlog = tmp_path / "gcs.tlog"
        gcs = _gcs(port)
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
        signed = _gcs(port, signing=SigningConfig(KEY, link_id=1))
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


def test_setup_signing_refused_over_radio_and_while_armed(tmp_path):
    served, port = _serve(tmp_path / "radio", link_kind="radio")
    try:
        gcs = _gcs(port)
        assert "only over USB" in _provision(gcs, KEY)
        assert not served.vehicle.protocol.signing_enabled
        gcs.close()
    finally:
        served.stop()
    served, port = _serve(tmp_path / "usb")
    try:
        gcs = _gcs(port)
        cmd = CommandClient(gcs)
        gcs.wait_for(lambda m: m.get_type() == "HEARTBEAT" and served.vehicle.t_s > 0.4, 5.0)
        assert cmd.arm(timeout_s=1.0).accepted
        assert "armed" in _provision(gcs, KEY)
        assert not served.vehicle.protocol.signing_enabled
        gcs.close()
    finally:
        served.stop()


def test_reboot_resumes_past_the_stored_timestamp_and_link_recovers(tmp_path):
    served, port = _serve(tmp_path)
    gcs = _gcs(port)
    _provision(gcs, KEY)
    gcs.close()
    served.stop()
    before = SigningStore(tmp_path / "signing.json").load().timestamp
    rebooted, port = _serve(tmp_path)
    try:
        assert rebooted.vehicle.protocol.signing_enabled
        assert rebooted.conn.mav.signing.timestamp > before
        signed = _gcs(port, signing=SigningConfig(KEY, link_id=1))
        msg = signed.wait_for(lambda m: m.get_type() == "VTVL_STATE", 3.0)
        assert msg.get_signed()
        signed.close()
    finally:
        rebooted.stop()
