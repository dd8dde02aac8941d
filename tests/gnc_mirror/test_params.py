"""The parameter table: names, indices, ranges, named sets, validation."""

from __future__ import annotations

import math

import pytest

from groundstation.gnc_mirror import params as P


def test_names_fit_mavlink_and_are_unique():
    names = [d.name for d in P.PARAM_DEFS]
    assert len(names) == len(set(names))
    assert all(1 <= len(n) <= P.NAME_MAX_LEN for n in names)
    assert all(n.isascii() and n == n.upper() for n in names)


def test_indices_unique_positive_and_stable():
    idx = [d.index for d in P.PARAM_DEFS]
    assert len(idx) == len(set(idx)) and min(idx) > 0
    # stability: a few pinned indices the firmware table and saved files rely on
    assert P.PARAM_BY_NAME["ATT_ROLL_P"].index == 1
    assert P.PARAM_BY_NAME["RATE_PITCH_P"].index == 13
    assert P.PARAM_BY_NAME["FS_IMU_TIMEOUT"].index == 70
    assert P.PARAM_BY_NAME["SERVO_US_DEG"].index == 51


def test_defaults_within_range_and_typed():
    for d in P.PARAM_DEFS:
        assert d.min <= d.default <= d.max, d.name
        assert d.type in ("float", "int")
        if d.type == "int":
            assert d.default == round(d.default)
        assert d.description and d.unit is not None


def test_dialect_failsafe_names_exist():
    for name in ("FS_IMU_TIMEOUT", "FS_LINK_TIMEOUT", "FS_LINK_ACT", "FS_TILT_MAX",
                 "FS_TILT_TIME", "FS_BATT_LOW"):
        assert name in P.PARAM_BY_NAME
    assert P.PARAM_BY_NAME["FS_IMU_TIMEOUT"].default == pytest.approx(0.2)


def test_paper_set_matches_vehicle_md_and_toml():
    paper = P.ParamTable.from_set("paper")
    assert (paper["ATT_ROLL_P"], paper["ATT_PITCH_P"], paper["ATT_YAW_P"]) == (3.0, 3.0, 2.0)
    assert (paper["RATE_PITCH_P"], paper["RATE_PITCH_I"], paper["RATE_PITCH_D"]) == \
        (0.12, 0.02, 0.002)
    assert (paper["RATE_YAW_P"], paper["RATE_YAW_I"], paper["RATE_YAW_D"]) == \
        (0.10, 0.01, 0.001)
    assert paper["AHRS_BETA"] == 0.08 and paper["ROLL_MIX_SCALE"] == 0.15
    assert P.load_param_set_file("paper") == P.PARAM_SETS["paper"]
    with pytest.raises(KeyError):
        P.ParamTable.from_set("nope")


def test_vehicle_derived_defaults():
    from groundstation.vehicle import DEFAULT_VEHICLE as V
    t = P.ParamTable()
    assert t["HOVER_THR"] == pytest.approx(V.hover_thrust_fraction)
    assert t["SERVO_US_DEG"] == pytest.approx(1000.0 / 180.0)
    assert t["TVC_MAX"] == pytest.approx(math.radians(20.0))
    assert P.roll_fan_ff_default() == pytest.approx(0.3426, abs=1e-3)


@pytest.mark.parametrize("name, value, why", [
    ("NOPE", 1.0, "unknown"),
    ("ATT_ROLL_P", math.nan, "finite"),
    ("ATT_ROLL_P", math.inf, "finite"),
    ("ATT_ROLL_P", -1.0, "outside"),
    ("ATT_ROLL_P", "abc", "not a number"),
    ("FS_LINK_ACT", 0.5, "integer"),
    ("TVC_P_REV", 0, "+1 or -1"),
])
def test_refusals_keep_old_value(name, value, why):
    t = P.ParamTable()
    before = t.as_dict()
    ok, reason, kept = t.set(name, value)
    assert not ok and why in reason
    assert t.as_dict() == before and t.version == 0
    if name in before:
        assert kept == before[name]


def test_armed_refusal_and_accept():
    t = P.ParamTable()
    ok, reason, kept = t.set("SERVO_US_DEG", 6.0, armed=True)
    assert not ok and "armed" in reason and kept == pytest.approx(1000 / 180)
    ok, _, v = t.set("ATT_ROLL_P", 5.0, armed=True)
    assert ok and v == 5.0 and t.version == 1
    ok, _, v = t.set("FS_LINK_ACT", 1.0)
    assert ok and v == 1.0
    assert t.diff_from_defaults() == {"ATT_ROLL_P": 5.0, "FS_LINK_ACT": 1.0}


def test_constructor_rejects_bad_values():
    with pytest.raises(ValueError):
        P.ParamTable({"ATT_ROLL_P": -3.0})
