"""Discrete low-pass filters in plain floats (the paper's IMU pre-filter and friends).

* :class:`LowPass` / :class:`LowPass3`: first-order, ``y += alpha (x - y)`` with
  ``alpha = 1 - exp(-2 pi f_c dt)`` (the exact discretisation of ``1/(1 + s/w_c)`` for a
  held input), the form of the paper's "LPF" and dRehmFlight's ``B_accel``/``B_gyro``.
* :class:`Biquad` / :class:`Biquad3`: second-order Butterworth by the bilinear
  transform with pre-warping (PX4/ArduPilot ``LowPassFilter2p``), for when a steeper
  roll-off is worth its extra phase lag.

The first sample initialises the output (no start-up transient from zero). Non-finite
inputs are ignored (the output holds). ``cutoff_hz <= 0`` or ``None`` passes through.
"""

from __future__ import annotations

import math

from .quat import Vec3


def first_order_alpha(cutoff_hz: float | None, dt_s: float) -> float:
    """Smoothing factor of a first-order low-pass: ``1 - exp(-2 pi f_c dt)`` (1 = pass)."""
    if cutoff_hz is None or cutoff_hz <= 0.0 or dt_s <= 0.0:
        return 1.0
    return 1.0 - math.exp(-2.0 * math.pi * cutoff_hz * dt_s)


class LowPass:
    """First-order low-pass of a scalar.

    Parameters
    ----------
    cutoff_hz
        -3 dB frequency, Hz.
    dt_s
        Sample period, s (fixed; the loop is deterministic).
    """

    __slots__ = ("cutoff_hz", "dt_s", "alpha", "value", "_init")

    def __init__(self, cutoff_hz: float | None, dt_s: float) -> None:
        self.cutoff_hz = cutoff_hz
        self.dt_s = dt_s
        self.alpha = first_order_alpha(cutoff_hz, dt_s)
        self.value = 0.0
        self._init = False

    def reset(self, value: float | None = None) -> None:
        """Forget the history; the next sample (or ``value``) initialises the output."""
        if value is None:
            self._init = False
            self.value = 0.0
        else:
            self._init = True
            self.value = float(value)

    def update(self, x: float) -> float:
        if not math.isfinite(x):
            return self.value
        if not self._init:
            self._init = True
            self.value = x
        else:
            self.value += self.alpha * (x - self.value)
        return self.value


class LowPass3:
    """First-order low-pass of a 3-vector (three independent channels, one alpha)."""

    __slots__ = ("cutoff_hz", "dt_s", "alpha", "value", "_init")

    def __init__(self, cutoff_hz: float | None, dt_s: float) -> None:
        self.cutoff_hz = cutoff_hz
        self.dt_s = dt_s
        self.alpha = first_order_alpha(cutoff_hz, dt_s)
        self.value: Vec3 = (0.0, 0.0, 0.0)
        self._init = False

    def reset(self, value: Vec3 | None = None) -> None:
        if value is None:
            self._init = False
            self.value = (0.0, 0.0, 0.0)
        else:
            self._init = True
            self.value = (float(value[0]), float(value[1]), float(value[2]))

    def update(self, x: Vec3) -> Vec3:
        x0, x1, x2 = x
        if not (math.isfinite(x0) and math.isfinite(x1) and math.isfinite(x2)):
            return self.value
        if not self._init:
            self._init = True
            self.value = (x0, x1, x2)
        else:
            a = self.alpha
            v0, v1, v2 = self.value
            self.value = (v0 + a * (x0 - v0), v1 + a * (x1 - v1), v2 + a * (x2 - v2))
        return self.value


def butterworth2_coefficients(cutoff_hz: float, dt_s: float):
    """(b0, b1, b2, a1, a2) of a 2nd-order Butterworth low-pass (bilinear, pre-warped)."""
    fs = 1.0 / dt_s
    fr = fs / cutoff_hz
    ohm = math.tan(math.pi / fr)
    c = 1.0 + 2.0 * math.cos(math.pi / 4.0) * ohm + ohm * ohm
    b0 = ohm * ohm / c
    b1 = 2.0 * b0
    b2 = b0
    a1 = 2.0 * (ohm * ohm - 1.0) / c
    a2 = (1.0 - 2.0 * math.cos(math.pi / 4.0) * ohm + ohm * ohm) / c
    return b0, b1, b2, a1, a2


class Biquad:
    """Second-order Butterworth low-pass of a scalar (direct form II).

    ``cutoff_hz`` must be below the Nyquist frequency ``0.5 / dt_s``; otherwise (or for
    ``None``/``<= 0``) the filter passes the input through.
    """

    __slots__ = ("cutoff_hz", "dt_s", "_c", "_d1", "_d2", "value", "_init", "_pass")

    def __init__(self, cutoff_hz: float | None, dt_s: float) -> None:
        self.cutoff_hz = cutoff_hz
        self.dt_s = dt_s
        if cutoff_hz is None or cutoff_hz <= 0.0 or dt_s <= 0.0 or cutoff_hz >= 0.5 / dt_s:
            self._pass = True
            self._c = (1.0, 0.0, 0.0, 0.0, 0.0)
        else:
            self._pass = False
            self._c = butterworth2_coefficients(cutoff_hz, dt_s)
        self._d1 = 0.0
        self._d2 = 0.0
        self.value = 0.0
        self._init = False

    def reset(self, value: float | None = None) -> None:
        self._init = value is not None
        v = 0.0 if value is None else float(value)
        b0, b1, b2, a1, a2 = self._c
        # steady-state delay elements for a constant input v (DC gain 1)
        self._d1 = self._d2 = v / (1.0 + a1 + a2) if not self._pass else 0.0
        self.value = v

    def update(self, x: float) -> float:
        if not math.isfinite(x):
            return self.value
        if self._pass:
            self.value = x
            return x
        if not self._init:
            self.reset(x)
            return x
        b0, b1, b2, a1, a2 = self._c
        d0 = x - a1 * self._d1 - a2 * self._d2
        y = b0 * d0 + b1 * self._d1 + b2 * self._d2
        self._d2 = self._d1
        self._d1 = d0
        self.value = y
        return y


class Biquad3:
    """Second-order Butterworth low-pass of a 3-vector."""

    __slots__ = ("_f",)

    def __init__(self, cutoff_hz: float | None, dt_s: float) -> None:
        self._f = (Biquad(cutoff_hz, dt_s), Biquad(cutoff_hz, dt_s), Biquad(cutoff_hz, dt_s))

    @property
    def value(self) -> Vec3:
        return (self._f[0].value, self._f[1].value, self._f[2].value)

    def reset(self, value: Vec3 | None = None) -> None:
        for i, f in enumerate(self._f):
            f.reset(None if value is None else value[i])

    def update(self, x: Vec3) -> Vec3:
        return (self._f[0].update(x[0]), self._f[1].update(x[1]), self._f[2].update(x[2]))
