"""Every Rerun entity path and timeline the dashboard writes: the one place they live.

The live logger (:mod:`.live`), the batch replay (:mod:`.replay`), the blueprint
(:mod:`.blueprint`) and the tests all take their names from here; nothing else spells a
path. Conventions:

* ``world/...`` is the 3-D scene in ENU metres (x East, y North, z Up, right-handed),
  with the ground at z = 0, so the vehicle's CG sits at its standing height (0.55 m) on
  the pad. Telemetry altitude (CG height minus standing height, VEHICLE.md) is shifted
  by that height when drawn.
* ``world/vehicle`` carries the estimated pose (Transform3D: CG position, body->ENU
  rotation); its children are drawn in body axes (x_B up the nose), so the body, the TVC
  thrust at the gimbal and the roll fans' thrusts move with it. ``world/truth`` is the
  same for the simulator's true state (the ghost).
* ``timeseries/<group>/<signal>/<source>``: one entity per line source, so a plot
  compares sources (estimate, setpoint, truth, ...) of one signal. Angles are in
  degrees, body rates in deg/s, PWM in microseconds, as the series names say.
* ``log/...`` are text logs (Rerun ``TextLog``).

Timelines: :data:`TIMELINE_VEHICLE` is the vehicle clock (a duration since its boot, from
the messages' own ``time_usec``/``time_boot_ms``; messages without a time field are
placed on it through the receive-time offset of the nearest timed message), and
:data:`TIMELINE_RECEIVE` is when the ground station received the message (the tlog
stamp; Unix time). The simulator's truth is on the vehicle timeline only.
"""

from __future__ import annotations

TIMELINE_VEHICLE = "vehicle_time"
TIMELINE_RECEIVE = "receive_time"

APP_ID = "vtvl"

# --- 3-D scene -------------------------------------------------------------------------
WORLD = "world"
GROUND = "world/ground"
VEHICLE = "world/vehicle"
VEHICLE_BODY = "world/vehicle/body"
VEHICLE_AXES = "world/vehicle/axes"
TVC_THRUST = "world/vehicle/tvc_thrust"
ROLL_FANS = "world/vehicle/roll_fans"
TRAJECTORY = "world/trajectory"
GNSS_FIXES = "world/gnss"
SETPOINT = "world/setpoint"
SETPOINT_MARKER = "world/setpoint/marker"
TRUTH = "world/truth"
TRUTH_BODY = "world/truth/body"
TRUTH_TRAJECTORY = "world/truth_trajectory"

# --- time series -------------------------------------------------------------------------
AXES = ("roll", "pitch", "yaw")
RATE_AXES = ("p", "q", "r")


def attitude(axis: str, source: str) -> str:
    """Display angle (deg, relative to upright) ``axis`` in roll/pitch/yaw from ``source``
    in estimate/setpoint/truth."""
    return f"timeseries/attitude/{axis}/{source}"


def body_rate(axis: str, source: str) -> str:
    """Body rate (deg/s) ``axis`` in p/q/r from ``source`` in estimate/setpoint/truth
    (setpoint = the rate loop's setpoint from VTVL_CONTROLLER)."""
    return f"timeseries/rates/{axis}/{source}"


def tvc(axis: str, source: str = "vehicle") -> str:
    """TVC ``axis`` in pitch/yaw (deg). ``vehicle``: [commanded gimbal, servo crank angle
    from the PWM, gimbal angle the linkage gives for that servo angle] (one entity: they
    come from one message); ``truth``: the simulator's gimbal angle."""
    return f"timeseries/tvc/{axis}/{source}"


THROTTLE = "timeseries/edf/throttle"          # [main, roll left, roll right], 0..1
PWM = "timeseries/edf/pwm"                    # [main, TVC pitch, TVC yaw, roll L, roll R] us
SERVO_OUTPUTS = "timeseries/edf/servo_outputs"  # SERVO_OUTPUT_RAW channels (other tools)
THRUST_TRUTH = "timeseries/edf/thrust_truth"  # [main, roll left, roll right] N (simulator)


def altitude(source: str) -> str:
    """Altitude (m, CG height minus standing height) from tof/estimate/setpoint/truth."""
    return f"timeseries/altitude/{source}"


def position(source: str) -> str:
    """ENU position [east, north, up] (m) from estimate/gnss/setpoint/truth."""
    return f"timeseries/position/{source}"


def pid(axis: str, loop: str) -> str:
    """One PID loop's terms [P, I, D, FF, output], e.g. ``pid("pitch", "rate")``."""
    return f"timeseries/pid/{axis}_{loop}"


PID_LOOPS = (("roll", "angle"), ("pitch", "angle"), ("yaw", "angle"),
             ("roll", "rate"), ("pitch", "rate"), ("yaw", "rate"),
             ("altitude", "position"), ("east", "position"), ("north", "position"))

IMU_GYRO = "timeseries/imu/gyro"      # body axes, deg/s
IMU_ACCEL = "timeseries/imu/accel"    # body axes, m/s^2
TOF_RANGE = "timeseries/altitude/tof_range"  # raw slant range along -x_B, m

BATTERY_VOLTAGE = "timeseries/battery/voltage"
BATTERY_CURRENT = "timeseries/battery/current"
BATTERY_VOLTAGE_TRUTH = "timeseries/battery/voltage_truth"

LINK_RATE = "timeseries/link/rate_hz"
LINK_LOSS = "timeseries/link/loss_pct"
LINK_LATENCY = "timeseries/link/latency_ms"

MIRROR_ATTITUDE = "timeseries/mirror/attitude_deg"
MIRROR_PWM = "timeseries/mirror/pwm_us"

FLIGHT_STATE = "timeseries/state/mode_armed"   # [flight mode number, armed 0/1]

# --- text logs -------------------------------------------------------------------------
LOG_EVENTS = "log/events"        # flight mode and arm state changes
LOG_STATUS = "log/statustext"    # STATUSTEXT from the vehicle
LOG_COMMANDS = "log/commands"    # command results (COMMAND_ACK, CLI)
LOG_MIRROR = "log/mirror"        # mirror divergence alarms and summary
LOG_REPLAY = "log/replay"        # what a replay found (warnings, frame convention)
LOG_ROOT = "log"
