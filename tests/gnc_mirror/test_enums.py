"""The mirrored enums equal the dialect XML's, entry by entry (no pymavlink needed)."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from groundstation.gnc_mirror.enums import DIALECT_ENUMS

XML = Path(__file__).resolve().parents[2] / "dialects" / "vtvl.xml"


def _xml_enums() -> dict[str, dict[str, int]]:
    root = ET.parse(XML).getroot()
    return {e.get("name"): {x.get("name"): int(x.get("value")) for x in e.findall("entry")}
            for e in root.iter("enum")}


@pytest.mark.parametrize("py_enum, xml_name, prefix", DIALECT_ENUMS,
                         ids=[x[1] for x in DIALECT_ENUMS])
def test_enum_matches_dialect(py_enum, xml_name, prefix):
    entries = _xml_enums()[xml_name]
    expected = {name.removeprefix(prefix): value for name, value in entries.items()}
    assert all(name.startswith(prefix) for name in entries)
    got = {m.name: int(m.value) for m in py_enum}
    assert got == expected
