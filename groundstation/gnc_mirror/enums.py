"""The dialect's enums mirrored as Python ``IntEnum``/``IntFlag`` (no pymavlink here).

Values equal ``dialects/vtvl.xml`` (``tests/gnc_mirror/test_enums.py`` parses the XML and
checks every entry), so a mode or flag can go on the wire as ``int(value)``.
"""

from __future__ import annotations

from enum import IntEnum, IntFlag


class FlightMode(IntEnum):
    """VTVL_FLIGHT_MODE."""

    DISARMED = 0
    ARMED_IDLE = 1
    ATTITUDE = 2
    ALT_HOLD = 3
    POS_HOLD = 4
    LAND = 5
    KILL = 6


class Axis(IntEnum):
    """VTVL_AXIS: the axis of a controller record."""

    ROLL = 0
    PITCH = 1
    YAW = 2
    ALTITUDE = 3
    EAST = 4
    NORTH = 5


class Loop(IntEnum):
    """VTVL_LOOP: the loop of the cascade a controller record belongs to."""

    ANGLE = 0
    RATE = 1
    POSITION = 2


class SetpointMask(IntFlag):
    """VTVL_SETPOINT_MASK."""

    ATTITUDE_QUAT = 1
    ATTITUDE_EULER = 2
    ALTITUDE = 4
    POSITION = 8
    THROTTLE = 16


class Saturation(IntFlag):
    """VTVL_SATURATION."""

    TVC_PITCH = 1
    TVC_YAW = 2
    MAIN = 4
    ROLL_LEFT = 8
    ROLL_RIGHT = 16
    RATE_SETPOINT = 32
    TILT_SETPOINT = 64


class EstimatorFlags(IntFlag):
    """VTVL_ESTIMATOR_FLAGS (the enum's entries are named VTVL_ESTIMATOR_<NAME>)."""

    IMU_HEALTHY = 1
    AHRS_CONVERGED = 2
    TOF_VALID = 4
    GNSS_VALID = 8
    CALIBRATED = 16
    MEKF = 32
    TOF_REJECTED = 64
    GNSS_REJECTED = 128


class Failsafe(IntFlag):
    """VTVL_FAILSAFE."""

    IMU_STALE = 1
    LINK_LOST = 2
    TILT = 4
    LOW_BATTERY = 8
    GNSS_LOST = 16
    TOF_INVALID = 32
    THRUST_LOST = 64


#: (Python enum, dialect enum name, prefix of its entries' names)
DIALECT_ENUMS = (
    (FlightMode, "VTVL_FLIGHT_MODE", "VTVL_FLIGHT_MODE_"),
    (Axis, "VTVL_AXIS", "VTVL_AXIS_"),
    (Loop, "VTVL_LOOP", "VTVL_LOOP_"),
    (SetpointMask, "VTVL_SETPOINT_MASK", "VTVL_SETPOINT_MASK_"),
    (Saturation, "VTVL_SATURATION", "VTVL_SATURATION_"),
    (EstimatorFlags, "VTVL_ESTIMATOR_FLAGS", "VTVL_ESTIMATOR_"),
    (Failsafe, "VTVL_FAILSAFE", "VTVL_FAILSAFE_"),
)
