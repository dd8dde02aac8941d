"""The firmware's parameter header is generated from gnc_mirror/params.py, never by hand."""

from __future__ import annotations

import dataclasses
import importlib.util
import re
import sys
import types
from pathlib import Path

import pytest

from groundstation.gnc_mirror import params

FW = Path(__file__).resolve().parents[2] / "firmware" / "teensy"


def _load_generator():
    spec = importlib.util.spec_from_file_location("gen_params", FW / "tools" / "gen_params.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["gen_params"] = mod
    spec.loader.exec_module(mod)
    return mod


gen = _load_generator()


def test_header_carries_every_row_in_order(tmp_path):
    path = gen.generate(tmp_path)
    text = path.read_text()
    assert f"constexpr uint16_t kCount = {len(params.PARAM_DEFS)};" in text
    rows = re.findall(r'^\s+\{"([A-Z0-9_]+)", (\d+), ParamType::(\w+), ([^,]+), ([^,]+), ([^,]+), '
                      r"(true|false), (true|false)", text, re.M)
    assert [r[0] for r in rows] == [d.name for d in params.PARAM_DEFS]
    for row, d in zip(rows, params.PARAM_DEFS, strict=True):
        assert int(row[1]) == d.index
        assert row[2] == ("int32" if d.type == "int" else "real32")
        assert float(row[3].rstrip("f")) == pytest.approx(d.default, rel=1e-6, abs=1e-9)
        assert float(row[4].rstrip("f")) == pytest.approx(d.min, rel=1e-6, abs=1e-9)
        assert float(row[5].rstrip("f")) == pytest.approx(d.max, rel=1e-6, abs=1e-9)
        assert (row[6] == "true") == (not d.armed_ok)
    # The mirror refuses 0 for the servo directions; the firmware table says so too.
    rev = next(r for r in rows if r[0] == "TVC_P_REV")
    assert rev[7] == "true"
    assert f"{params.PARAM_BY_NAME['ATT_ROLL_P'].index}" == rows[0][1]


def test_unchanged_table_is_not_rewritten(tmp_path):
    path = gen.generate(tmp_path)
    stamp = path.stat().st_mtime_ns
    gen.generate(tmp_path)
    assert path.stat().st_mtime_ns == stamp


def _fake_module(defs):
    mod = types.ModuleType("fake_params")
    mod.PARAM_DEFS = tuple(defs)
    return mod


@pytest.mark.parametrize("change, message", [
    ({"name": "A_NAME_LONGER_THAN_16"}, "name"),
    ({"index": params.PARAM_DEFS[1].index}, "reused"),
    ({"default": 1e9}, "outside"),
    ({"type": "double"}, "type"),
])
def test_broken_tables_are_refused(change, message):
    defs = list(params.PARAM_DEFS)
    defs[0] = dataclasses.replace(defs[0], **change)
    with pytest.raises(gen.ParamTableError, match=message):
        gen.render(_fake_module(defs))
