"""The wire contract (dialects/vtvl.xml): validation, units, ID range, and round trips of
every custom message in Python and across languages (C headers from the same XML)."""

from __future__ import annotations

import random
import re
import shutil
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from groundstation import dialect

mavmod = dialect.load()
XML = ET.parse(dialect.DIALECT_XML).getroot()
CUSTOM_MESSAGES = XML.findall("./messages/message")
ROUNDTRIP_C = Path(__file__).parent / "c" / "roundtrip.c"


# --- the XML itself ------------------------------------------------------------------
def test_xml_passes_mavgen_validation(tmp_path, monkeypatch):
    monkeypatch.setenv("VTVL_CACHE_DIR", str(tmp_path))  # force a fresh, validated generation
    path = dialect.python_bindings_path()
    assert path.is_relative_to(tmp_path) and "VTVL_STATE" in path.read_text()


def test_validation_is_really_on(tmp_path):
    """An element the schema does not allow must be refused. mavgen's parser alone
    ignores it, so only schema validation (needs lxml) catches it."""
    bad = dialect.DIALECT_XML.read_text().replace(
        '<message id="42504" name="VTVL_TOF">', '<message id="42504" name="VTVL_TOF"><bogus/>', 1)
    assert "<bogus/>" in bad
    bad_xml = tmp_path / "vtvl.xml"
    bad_xml.write_text(bad)
    with pytest.raises(dialect.DialectError):
        dialect.generate_c_headers(tmp_path / "out", xml_path=bad_xml)


def test_custom_ids_in_documented_range():
    ids = [int(m.get("id")) for m in CUSTOM_MESSAGES]
    assert ids and all(42500 <= i <= 42599 for i in ids)
    assert len(set(ids)) == len(ids)
    cmds = [int(e.get("value")) for e in XML.findall("./enums/enum[@name='MAV_CMD']/entry")]
    assert cmds and all(44500 <= c <= 44599 for c in cmds)
    assert sorted(ids) == [i for i, _ in dialect.custom_messages()]


# A field without units= must say why in its description: an enum/bitmask, a 0/1 flag,
# an ID, an explicit "dimensionless", or (VTVL_CONTROLLER) "the loop's input/output
# unit", which that message's description defines per loop.
_UNITLESS_OK = re.compile(
    r"dimensionless|\b1 when\b|\bID\b|in the loop's (input|output) unit", re.I)


@pytest.mark.parametrize("message", CUSTOM_MESSAGES, ids=lambda m: m.get("name"))
def test_every_field_has_units_or_says_why_not(message):
    for field in message.findall("field"):
        desc = (field.text or "").strip()
        assert desc, f"{message.get('name')}.{field.get('name')} has no description"
        ok = field.get("units") or field.get("enum") or _UNITLESS_OK.search(desc)
        assert ok, f"{message.get('name')}.{field.get('name')}: no units= and no reason"


@pytest.mark.parametrize("message", CUSTOM_MESSAGES, ids=lambda m: m.get("name"))
def test_vector_fields_name_their_frame(message):
    for field in message.findall("field"):
        if re.fullmatch(r"float\[[34]\]", field.get("type")):
            assert re.search(r"ENU|x_B|body", field.text or ""), field.get("name")


# --- Python round trip ----------------------------------------------------------------
_INT_RANGES = {"uint8_t": (0, 255), "int8_t": (-128, 127), "uint16_t": (0, 0xFFFF),
               "int16_t": (-0x8000, 0x7FFF), "uint32_t": (0, 2**32 - 1),
               "int32_t": (-2**31, 2**31 - 1), "uint64_t": (0, 2**64 - 1),
               "int64_t": (-2**63, 2**63 - 1)}


def _value(rng: random.Random, ftype: str):
    if ftype == "float":
        return float(np.float32(rng.uniform(-1e3, 1e3)))
    if ftype == "double":
        return rng.uniform(-1e6, 1e6)
    lo, hi = _INT_RANGES[ftype]
    return rng.choice([lo, hi, rng.randint(lo, hi)])


def random_fields(cls, rng: random.Random) -> dict:
    """Every field of a generated message class, arrays included, with random values."""
    return {name: [_value(rng, ftype) for _ in range(n)] if n else _value(rng, ftype)
            for name, ftype, n in fields(cls)}


def fields(cls) -> list[tuple[str, str, int]]:
    """(name, C type, array length or 0) in XML order; pymavlink keeps
    ``array_lengths`` in wire order (``ordered_fieldnames``)."""
    lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths, strict=True))
    return [(n, t, lengths[n]) for n, t in zip(cls.fieldnames, cls.fieldtypes, strict=True)]


def _custom_classes():
    return [mavmod.mavlink_map[i] for i, _ in dialect.custom_messages()]


def test_every_custom_message_is_generated():
    assert sorted(c.msgname for c in _custom_classes()) == sorted(
        m.get("name") for m in CUSTOM_MESSAGES)


@pytest.mark.parametrize("cls", _custom_classes(), ids=lambda c: c.msgname)
def test_python_pack_decode_every_field(cls):
    rng = random.Random(cls.id)
    tx = mavmod.MAVLink(None, srcSystem=1, srcComponent=1)
    for _ in range(20):
        values = random_fields(cls, rng)
        frame = cls(**values).pack(tx)
        rx = mavmod.MAVLink(None, srcSystem=255, srcComponent=190)
        msg = rx.parse_char(bytearray(frame))
        assert msg is not None and msg.get_type() == cls.msgname
        for name, expected in values.items():
            assert getattr(msg, name) == expected, name
    # all-zero message: MAVLink 2 trims the trailing zeros and the parser restores them
    zeros = {n: [0] * k if k else 0 for n, _, k in fields(cls)}
    frame = cls(**zeros).pack(tx)
    assert frame[1] == 1  # payload length byte: trimmed to the one byte MAVLink 2 keeps
    msg = mavmod.MAVLink(None).parse_char(bytearray(frame))
    assert all(getattr(msg, n) == v for n, v in zeros.items())


# --- C round trip ----------------------------------------------------------------------
@pytest.fixture(scope="module")
def roundtrip_exe(tmp_path_factory) -> Path:
    gcc = shutil.which("gcc")
    if gcc is None:
        pytest.skip("gcc not installed (CI installs it)")
    work = tmp_path_factory.mktemp("c-roundtrip")
    dialect.generate_c_headers(work / "gen")
    exe = work / "roundtrip"
    res = subprocess.run(
        [gcc, "-std=c99", "-Wall", "-Wextra", "-Wno-address-of-packed-member",
         "-I", str(work / "gen"), "-o", str(exe), str(ROUNDTRIP_C)],
        capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr[-3000:]
    # our own source must compile cleanly (the generated headers may warn on some gccs)
    assert "roundtrip.c:" not in res.stderr, res.stderr[-3000:]
    return exe


def _f(x: float) -> float:
    return float(np.float32(x))


#: What tests/c/roundtrip.c packs (keep the two in step: the test fails if a custom
#: message or field is missing on either side).
C_PACKED = {
    "VTVL_STATE": dict(time_usec=1234567890123, pos_enu=[1.5, -2.25, 0.75],
                       vel_enu=[0.125, -0.5, 3.0], q=[_f(0.70710677), 0.0, _f(-0.70710677), 0.0],
                       rates_body=[_f(0.01), _f(-0.02), _f(0.03)], tilt=_f(0.1),
                       estimator_flags=0x1F, failsafe_flags=0x0004, flight_mode=3, armed=1),
    "VTVL_ACTUATORS": dict(time_usec=42, tvc_pitch_cmd=_f(0.2), tvc_yaw_cmd=_f(-0.3),
                           main_throttle=_f(0.55), roll_left_throttle=_f(0.4),
                           roll_right_throttle=_f(0.6), tvc_pitch_pwm=1620, tvc_yaw_pwm=1380,
                           main_pwm=1550, roll_left_pwm=1400, roll_right_pwm=1600,
                           saturation=0x15),
    "VTVL_CONTROLLER": dict(time_usec=99, axis=2, loop=1, setpoint=0.5, measurement=0.25,
                            error=0.25, p=_f(0.03), i=_f(0.004), d=_f(-0.002), ff=0.0,
                            output=_f(0.032), saturated=1),
    "VTVL_SETPOINT": dict(target_system=1, target_component=1, mask=0x0E,
                          q=[1.0, 0.0, 0.0, 0.0], roll=_f(0.05), pitch=_f(-0.1), yaw=1.25,
                          alt=_f(0.8), east=2.0, north=-3.5, throttle=_f(0.45)),
    "VTVL_TOF": dict(time_usec=555, range=_f(1.234), valid=1),
    "VTVL_POWER": dict(time_usec=777, voltage=_f(29.6), current=70.25),
}


def test_c_packs_python_decodes(roundtrip_exe, tmp_path):
    out = tmp_path / "from_c.bin"
    res = subprocess.run([str(roundtrip_exe), "pack", str(out)], capture_output=True,
                         text=True, timeout=30)
    assert res.returncode == 0, res.stderr
    rx = mavmod.MAVLink(None)
    msgs = rx.parse_buffer(bytearray(out.read_bytes())) or []
    assert rx.total_receive_errors == 0
    seen = {}
    for m in msgs:
        assert m.get_type() != "BAD_DATA"
        assert (m.get_srcSystem(), m.get_srcComponent()) == (1, 1)
        seen[m.get_type()] = m
    assert sorted(seen) == sorted(name for _, name in dialect.custom_messages())
    assert sorted(C_PACKED) == sorted(seen)
    for name, fields in C_PACKED.items():
        cls = mavmod.mavlink_map[seen[name].get_msgId()]
        assert sorted(fields) == sorted(cls.fieldnames), f"{name}: C_PACKED misses fields"
        for field, expected in fields.items():
            assert getattr(seen[name], field) == expected, f"{name}.{field}"


def _parse_c_line(line: str) -> tuple[str, dict[str, list[str]]]:
    name, *pairs = line.split(" ")
    return name, {k: v.split(",") for k, v in (p.split("=", 1) for p in pairs)}


def _same(ftype: str, expected, text: str) -> bool:
    if ftype in ("float", "double"):
        width = np.float32 if ftype == "float" else np.float64
        return width(float(text)) == width(expected)
    return int(text) == expected


def test_python_packs_c_decodes(roundtrip_exe, tmp_path):
    rng = random.Random(2024)
    tx = mavmod.MAVLink(None, srcSystem=1, srcComponent=1)
    sent = []
    for cls in _custom_classes():
        for k in range(3):
            values = random_fields(cls, rng)
            if k == 2:  # trailing zeros: MAVLink 2 trims them, C must restore them
                values = {n: ([0] * len(v) if isinstance(v, list) else 0)
                          for n, v in values.items()}
                values[cls.fieldnames[0]] = 1 if cls.fieldtypes[0] != "float" else 1.0
            sent.append((cls, values))
    blob = b"".join(cls(**v).pack(tx) for cls, v in sent)
    path = tmp_path / "from_python.bin"
    path.write_bytes(blob)
    res = subprocess.run([str(roundtrip_exe), "unpack", str(path)], capture_output=True,
                         text=True, timeout=30)
    assert res.returncode == 0, res.stderr
    lines = res.stdout.strip().splitlines()
    assert lines[-1] == "END bad=0"
    assert len(lines) - 1 == len(sent)
    for line, (cls, values) in zip(lines, sent, strict=False):
        name, got = _parse_c_line(line)
        assert name == cls.msgname
        assert got["sys"] == ["1"] and got["comp"] == ["1"]
        for fname, ftype, n in fields(cls):
            expected = values[fname] if n else [values[fname]]
            assert len(got[fname]) == len(expected), f"{name}.{fname}"
            for e, g in zip(expected, got[fname], strict=True):
                assert _same(ftype, e, g), f"{name}.{fname}: sent {e}, C decoded {g}"
