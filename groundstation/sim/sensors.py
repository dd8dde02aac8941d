"""Sensor models: MPU-9250 gyro/accel, VL53L0X ToF, GNSS, propulsion battery monitor.

Outputs are the flight-software sample types of ``gnc_mirror.types`` in body axes
(x_B nose, FRD = MAVLink HIL_SENSOR axes; VEHICLE.md "Frames and state"). Numbers from
VEHICLE.md "Avionics" and "Defaults"; the rest *assumed* and named here.

IMU timing: the MPU-9250 samples at 1 kHz (``ImuConfig.rate_hz``); every sample is
returned (with its own timestamp) and the 500 Hz fast loop consumes the latest one every
2 ms. White noise per sample has ``sigma = density * sqrt(bandwidth)``, bandwidth the
Nyquist band of the 1 kHz sampling (500 Hz) unless ``noise_bandwidth_hz`` says
otherwise (a DLPF setting). The DLPF's group delay is not modelled.

IMU truth: ``gyro = omega_B``; ``accel = f_B + omega_dot x r + omega x (omega x r)``
with ``f_B = C^T (a_E - g_E)`` the specific force at the CG and ``r`` the IMU's offset
from the CG (0.10 m up the axis): off the CG it feels tangential and centripetal
acceleration. Measured ``= saturate((1 + s) * truth + bias + noise)``, bias = initial
turn-on bias plus a random walk (stepped at ``bias_update_hz``), scale error ``s`` drawn
once per axis.

Noise is drawn from one numpy ``Generator`` per sensor (seeded from the config seed),
pre-drawn in batches and consumed as plain floats.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from groundstation.gnc_mirror.types import GnssSample, ImuSample, PowerSample, TofSample
from groundstation.vehicle import G_M_S2

EARTH_RADIUS_M = 6378137.0      # flat-earth radius, VEHICLE.md "Frames and state"
_BATCH = 8192


class Normals:
    """Standard normal draws from a seeded numpy Generator, in pre-drawn batches."""

    __slots__ = ("rng", "buf", "i")

    def __init__(self, seed_seq: np.random.SeedSequence) -> None:
        self.rng = np.random.default_rng(seed_seq)
        self.buf: list[float] = []
        self.i = 0

    def take(self, n: int) -> list[float]:
        i = self.i
        if i + n > len(self.buf):
            self.buf = self.rng.standard_normal(_BATCH).tolist()
            i = 0
        self.i = i + n
        return self.buf[i:i + n]

    def one(self) -> float:
        return self.take(1)[0]


@dataclass(frozen=True)
class ImuConfig:
    """MPU-9250 model parameters (VEHICLE.md "Defaults": MPU-9250 row)."""

    rate_hz: float = 1000.0
    noise_bandwidth_hz: float | None = None          # None: rate / 2
    gyro_noise_density_rad_s_rthz: float = math.radians(0.01)
    gyro_bias_sigma_rad_s: float = math.radians(1.0)  # turn-on bias, per axis
    gyro_bias_rw_rad_s_rts: float = 3.9e-5           # assumed (PX4 Gazebo IMU default)
    gyro_scale_sigma: float = 0.01                   # assumed (datasheet +-3 % as 3 sigma)
    gyro_range_rad_s: float = math.radians(2000.0)   # FS_SEL = 3, assumed
    accel_noise_density_m_s2_rthz: float = 300e-6 * G_M_S2
    accel_bias_sigma_m_s2: float = 0.05
    accel_bias_rw_m_s2_rts: float = 0.006            # assumed (PX4 Gazebo IMU default)
    accel_scale_sigma: float = 0.01                  # assumed
    accel_range_m_s2: float = 16.0 * G_M_S2          # AFS_SEL = 3, assumed
    bias_update_hz: float = 100.0

    @property
    def bandwidth_hz(self) -> float:
        return self.noise_bandwidth_hz if self.noise_bandwidth_hz else 0.5 * self.rate_hz

    @property
    def gyro_sigma_rad_s(self) -> float:
        """White-noise standard deviation per sample, rad/s."""
        return self.gyro_noise_density_rad_s_rthz * math.sqrt(self.bandwidth_hz)

    @property
    def accel_sigma_m_s2(self) -> float:
        return self.accel_noise_density_m_s2_rthz * math.sqrt(self.bandwidth_hz)


@dataclass(frozen=True)
class TofConfig:
    """VL53L0X (VEHICLE.md "Defaults": ToF row)."""

    rate_hz: float = 30.0
    min_range_m: float = 0.03
    max_range_m: float = 2.0
    sigma_min_m: float = 0.005
    sigma_fraction: float = 0.02
    out_of_range_m: float = 8.19    # what the chip reports with no target (8190 mm)


@dataclass(frozen=True)
class GnssConfig:
    """BK-252Q (VEHICLE.md "Defaults": GNSS row)."""

    rate_hz: float = 5.0
    gm_sigma_m: float = 1.5
    gm_tau_s: float = 60.0
    white_sigma_m: float = 0.3


@dataclass(frozen=True)
class PowerConfig:
    """Propulsion pack monitor (*assumed* ADC noise)."""

    rate_hz: float = 50.0
    voltage_sigma_v: float = 0.02
    current_sigma_a: float = 0.1


@dataclass(frozen=True)
class SensorConfig:
    imu: ImuConfig = ImuConfig()
    tof: TofConfig = TofConfig()
    gnss: GnssConfig = GnssConfig()
    power: PowerConfig = PowerConfig()


def _clip(x: float, lim: float) -> float:
    return lim if x > lim else (-lim if x < -lim else x)


class Imu:
    """MPU-9250 gyro + accelerometer (module docstring)."""

    __slots__ = ("cfg", "noise", "normals", "gyro_bias", "accel_bias", "gyro_scale",
                 "accel_scale", "sg", "sa", "rw_g", "rw_a", "bias_period_us", "next_bias_us",
                 "offset_m", "last", "_gyro_lim", "_accel_lim")

    def __init__(self, cfg: ImuConfig, seed_seq: np.random.SeedSequence, noise: bool = True,
                 offset_m: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> None:
        self.cfg = cfg
        self.noise = noise
        self.offset_m = offset_m
        self.normals = Normals(seed_seq)
        n = self.normals.take(12)
        if noise:
            gb, ab = cfg.gyro_bias_sigma_rad_s, cfg.accel_bias_sigma_m_s2
            self.gyro_bias = [gb * n[0], gb * n[1], gb * n[2]]
            self.accel_bias = [ab * n[3], ab * n[4], ab * n[5]]
            self.gyro_scale = tuple(1.0 + cfg.gyro_scale_sigma * v for v in n[6:9])
            self.accel_scale = tuple(1.0 + cfg.accel_scale_sigma * v for v in n[9:12])
        else:
            self.gyro_bias = [0.0, 0.0, 0.0]
            self.accel_bias = [0.0, 0.0, 0.0]
            self.gyro_scale = self.accel_scale = (1.0, 1.0, 1.0)
        self.sg = cfg.gyro_sigma_rad_s if noise else 0.0
        self.sa = cfg.accel_sigma_m_s2 if noise else 0.0
        dtb = 1.0 / cfg.bias_update_hz
        self.rw_g = cfg.gyro_bias_rw_rad_s_rts * math.sqrt(dtb) if noise else 0.0
        self.rw_a = cfg.accel_bias_rw_m_s2_rts * math.sqrt(dtb) if noise else 0.0
        self.bias_period_us = int(round(dtb * 1e6))
        self.next_bias_us = self.bias_period_us
        self.last: ImuSample | None = None
        self._gyro_lim = cfg.gyro_range_rad_s
        self._accel_lim = cfg.accel_range_m_s2

    def step_bias(self) -> None:
        """One random-walk step of both biases (``bias_update_hz``)."""
        n = self.normals.take(6)
        g, a, rg, ra = self.gyro_bias, self.accel_bias, self.rw_g, self.rw_a
        g[0] += rg * n[0]
        g[1] += rg * n[1]
        g[2] += rg * n[2]
        a[0] += ra * n[3]
        a[1] += ra * n[4]
        a[2] += ra * n[5]

    def sample(self, t_us: int, omega: tuple[float, float, float],
               omega_dot: tuple[float, float, float],
               specific_force_cg_body: tuple[float, float, float]) -> ImuSample:
        """One sample at ``t_us`` from the truth at the CG (rad/s, rad/s^2, m/s^2)."""
        if self.noise and t_us >= self.next_bias_us:
            self.next_bias_us += self.bias_period_us
            self.step_bias()
        wx, wy, wz = omega
        rx, ry, rz = self.offset_m
        fx, fy, fz = specific_force_cg_body
        if rx or ry or rz:
            ax, ay, az = omega_dot
            # tangential alpha x r + centripetal omega x (omega x r)
            ux, uy, uz = wy * rz - wz * ry, wz * rx - wx * rz, wx * ry - wy * rx
            fx += ay * rz - az * ry + wy * uz - wz * uy
            fy += az * rx - ax * rz + wz * ux - wx * uz
            fz += ax * ry - ay * rx + wx * uy - wy * ux
        gs, as_, gb, ab = self.gyro_scale, self.accel_scale, self.gyro_bias, self.accel_bias
        if self.noise:
            nm = self.normals                       # Normals.take(6), inlined
            i = nm.i
            if i + 6 > len(nm.buf):
                nm.buf = nm.rng.standard_normal(_BATCH).tolist()
                i = 0
            nm.i = i + 6
            n0, n1, n2, n3, n4, n5 = nm.buf[i:i + 6]
            sg, sa = self.sg, self.sa
            gx = gs[0] * wx + gb[0] + sg * n0
            gy = gs[1] * wy + gb[1] + sg * n1
            gz = gs[2] * wz + gb[2] + sg * n2
            mx = as_[0] * fx + ab[0] + sa * n3
            my = as_[1] * fy + ab[1] + sa * n4
            mz = as_[2] * fz + ab[2] + sa * n5
        else:
            gx, gy, gz, mx, my, mz = wx, wy, wz, fx, fy, fz
        gl, al = self._gyro_lim, self._accel_lim
        if not (-gl < gx < gl and -gl < gy < gl and -gl < gz < gl):   # full scale
            gx, gy, gz = _clip(gx, gl), _clip(gy, gl), _clip(gz, gl)
        if not (-al < mx < al and -al < my < al and -al < mz < al):
            mx, my, mz = _clip(mx, al), _clip(my, al), _clip(mz, al)
        s = ImuSample(t_us, (gx, gy, gz), (mx, my, mz))
        self.last = s
        return s


class Tof:
    """VL53L0X looking along -x_B from its mount point, flat ground at z_E = 0."""

    __slots__ = ("cfg", "noise", "normals")

    def __init__(self, cfg: TofConfig, seed_seq: np.random.SeedSequence, noise: bool = True):
        self.cfg = cfg
        self.noise = noise
        self.normals = Normals(seed_seq)

    @staticmethod
    def true_range_m(mount_z_m: float, look_down_z: float) -> float:
        """Slant range (m) along the look direction to the plane z=0; inf if not facing it.

        ``mount_z_m`` height of the sensor, ``look_down_z`` the ENU z of the unit look
        direction (-x_B), negative when the sensor faces the ground.
        """
        if look_down_z > -1e-6 or mount_z_m <= 0.0:
            return math.inf
        return mount_z_m / -look_down_z

    def sample(self, t_us: int, mount_z_m: float, look_down_z: float,
               force_invalid: bool = False) -> TofSample:
        cfg = self.cfg
        r = self.true_range_m(mount_z_m, look_down_z)
        if force_invalid or not cfg.min_range_m <= r <= cfg.max_range_m:
            return TofSample(t_us, cfg.out_of_range_m, False)
        if self.noise:
            sigma = max(cfg.sigma_min_m, cfg.sigma_fraction * r)
            r += sigma * self.normals.one()
        return TofSample(t_us, r, True)


class Gnss:
    """Lat/lon of the antenna with Gauss-Markov plus white error, flat earth about home."""

    __slots__ = ("cfg", "noise", "normals", "lat0_rad", "lon0_rad", "cos_lat0", "gm_e",
                 "gm_n", "a", "b", "last_lat", "last_lon")

    def __init__(self, cfg: GnssConfig, seed_seq: np.random.SeedSequence, home_lat_deg: float,
                 home_lon_deg: float, noise: bool = True) -> None:
        self.cfg = cfg
        self.noise = noise
        self.normals = Normals(seed_seq)
        self.lat0_rad = math.radians(home_lat_deg)
        self.lon0_rad = math.radians(home_lon_deg)
        self.cos_lat0 = math.cos(self.lat0_rad)
        dt = 1.0 / cfg.rate_hz
        self.a = math.exp(-dt / cfg.gm_tau_s)
        self.b = cfg.gm_sigma_m * math.sqrt(1.0 - self.a * self.a)
        n = self.normals.take(2)
        self.gm_e = cfg.gm_sigma_m * n[0] if noise else 0.0
        self.gm_n = cfg.gm_sigma_m * n[1] if noise else 0.0
        self.last_lat = home_lat_deg
        self.last_lon = home_lon_deg

    def enu_to_latlon(self, east_m: float, north_m: float) -> tuple[float, float]:
        """Flat earth (VEHICLE.md): x_E = R cos(lat0) dlon, y_E = R dlat."""
        lat = self.lat0_rad + north_m / EARTH_RADIUS_M
        lon = self.lon0_rad + east_m / (EARTH_RADIUS_M * self.cos_lat0)
        return math.degrees(lat), math.degrees(lon)

    def error_step(self) -> tuple[float, float]:
        """Advance the correlated error one sample; returns the total (E, N) error, m."""
        if not self.noise:
            return 0.0, 0.0
        n = self.normals.take(4)
        self.gm_e = self.a * self.gm_e + self.b * n[0]
        self.gm_n = self.a * self.gm_n + self.b * n[1]
        w = self.cfg.white_sigma_m
        return self.gm_e + w * n[2], self.gm_n + w * n[3]

    def sample(self, t_us: int, east_m: float, north_m: float,
               fix_lost: bool = False) -> GnssSample:
        ee, en = self.error_step()
        if fix_lost:
            return GnssSample(t_us, self.last_lat, self.last_lon, False)
        lat, lon = self.enu_to_latlon(east_m + ee, north_m + en)
        self.last_lat, self.last_lon = lat, lon
        return GnssSample(t_us, lat, lon, True)


class PowerMonitor:
    """Pack voltage and current with ADC noise."""

    __slots__ = ("cfg", "noise", "normals")

    def __init__(self, cfg: PowerConfig, seed_seq: np.random.SeedSequence, noise: bool = True):
        self.cfg = cfg
        self.noise = noise
        self.normals = Normals(seed_seq)

    def sample(self, t_us: int, voltage_v: float, current_a: float) -> PowerSample:
        if self.noise:
            n = self.normals.take(2)
            voltage_v += self.cfg.voltage_sigma_v * n[0]
            current_a = max(0.0, current_a + self.cfg.current_sigma_a * n[1])
        return PowerSample(t_us, voltage_v, current_a)
