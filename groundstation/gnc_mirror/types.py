"""Plain-data samples crossing the flight-software boundary.

These are what the simulator (or the decoded telemetry) hands the flight software and
what the flight software writes to its pins. Body-frame vectors use the paper's body
axes (x_B up the nose, FRD), so they equal HIL_SENSOR / HIGHRES_IMU fields unchanged.
Times are integer microseconds on the vehicle's clock.
"""

from __future__ import annotations

from dataclasses import dataclass

from .quat import Vec3


@dataclass(slots=True)
class ImuSample:
    time_us: int
    gyro_rad_s: Vec3        # body rates (p, q, r)
    accel_m_s2: Vec3        # specific force, body axes (reads +g along x_B upright at rest)


@dataclass(slots=True)
class TofSample:
    time_us: int
    range_m: float          # slant range along -x_B
    valid: bool


@dataclass(slots=True)
class GnssSample:
    time_us: int
    lat_deg: float
    lon_deg: float
    fix: bool


@dataclass(slots=True)
class PowerSample:
    time_us: int
    voltage_v: float
    current_a: float


@dataclass(slots=True)
class ActuatorPwm:
    """What the flight software writes to its five PWM pins, microseconds.

    HIL_ACTUATOR_CONTROLS carries these as controls[0..4] (dialect "HIL" channel map).
    """

    main_us: float = 1000.0
    tvc_pitch_us: float = 1500.0
    tvc_yaw_us: float = 1500.0
    roll_left_us: float = 1000.0
    roll_right_us: float = 1000.0

    def to_hil_controls(self) -> tuple[float, float, float, float, float]:
        return (
            (self.main_us - 1000.0) / 1000.0,
            (self.tvc_pitch_us - 1500.0) / 500.0,
            (self.tvc_yaw_us - 1500.0) / 500.0,
            (self.roll_left_us - 1000.0) / 1000.0,
            (self.roll_right_us - 1000.0) / 1000.0,
        )

    @classmethod
    def from_hil_controls(cls, controls) -> ActuatorPwm:
        return cls(
            main_us=1000.0 + 1000.0 * controls[0],
            tvc_pitch_us=1500.0 + 500.0 * controls[1],
            tvc_yaw_us=1500.0 + 500.0 * controls[2],
            roll_left_us=1000.0 + 1000.0 * controls[3],
            roll_right_us=1000.0 + 1000.0 * controls[4],
        )
