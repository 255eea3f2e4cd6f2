"""A vehicle's path over the site: where its front axle is, how fast, and how far across.

Every engine that makes traffic (the own generator, SUMO, a calibration campaign's scripted
runs) hands the site a :class:`Motion`; the site's wheels, boards and truth read positions from
it and nothing else, so the engines are interchangeable.

Conventions (docs/traffic.md):

* ``x(t)``: front-axle position along the carriageway, m, the same x as the sensors'
  ``position_m``; non-decreasing (vehicles may stop, never reverse).
* ``y(t)``: lateral position of the vehicle centre in the SITE frame
  (:mod:`sim_hw.traffic.geometry`: lanes side by side in index order, y = 0 at the left edge of
  the lowest-index lane, increasing to the right).
* ``t`` is site time, s since the run start.  Outside ``[t_first_s, t_last_s]`` a motion is
  extrapolated at its end speed, so a wheel can always be put on the run-in.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

Array = np.ndarray


@runtime_checkable
class Motion(Protocol):
    """The kinematics of one vehicle over the site (see the module docstring)."""

    @property
    def t_first_s(self) -> float: ...

    @property
    def t_last_s(self) -> float: ...

    def x(self, t: Array) -> Array: ...

    def v(self, t: Array) -> Array: ...

    def a(self, t: Array) -> Array: ...

    def y(self, t: Array) -> Array: ...

    def time_at(self, x: float) -> float: ...


@dataclass(frozen=True)
class ConstantSpeed:
    """Today's traffic: constant speed, constant lateral position (front axle at x = 0 at
    ``t_ref_s``).  ``x = v (t - t_ref)``, evaluated exactly as before so records stay
    bit-identical."""

    t_ref_s: float
    speed_mps: float
    y_m: float = 0.0
    t_first_s: float = -math.inf
    t_last_s: float = math.inf

    def x(self, t: Array) -> Array:
        return self.speed_mps * (np.asarray(t, dtype=float) - self.t_ref_s)

    def v(self, t: Array) -> Array:
        return np.full_like(np.asarray(t, dtype=float), self.speed_mps)

    def a(self, t: Array) -> Array:
        return np.zeros_like(np.asarray(t, dtype=float))

    def y(self, t: Array) -> Array:
        return np.full_like(np.asarray(t, dtype=float), self.y_m)

    def time_at(self, x: float) -> float:
        return self.t_ref_s + x / self.speed_mps


def min_jerk_inverse(f: float) -> float:
    """The ``s`` in [0, 1] where the minimum-jerk blend reaches ``f`` (clipped to [0, 1]): the
    blend rises monotonically, so bisection to 1e-9 (when a lane changer reaches a line)."""
    f = min(max(f, 0.0), 1.0)
    lo, hi = 0.0, 1.0
    while hi - lo > 1e-9:
        mid = 0.5 * (lo + hi)
        if float(_min_jerk(np.array(mid))) < f:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def _min_jerk(s: Array) -> Array:
    """The minimum-jerk blend 10 s^3 - 15 s^4 + 6 s^5 on s in [0, 1] (Flash & Hogan 1985),
    the usual smooth lateral profile of a lane change (docs/traffic.md)."""
    s = np.clip(s, 0.0, 1.0)
    return s * s * s * (10.0 + s * (-15.0 + 6.0 * s))


@dataclass(frozen=True)
class LateralShift:
    """One lateral manoeuvre: the centre moves by ``dy_m`` between ``t_start_s`` and
    ``t_start_s + duration_s`` along a minimum-jerk profile (a lane change, or a drift)."""

    t_start_s: float
    duration_s: float
    dy_m: float


@dataclass(frozen=True)
class LateralPath:
    """``y(t) = y0 + sum of shifts``: the lateral part of a :class:`PiecewiseMotion`."""

    y0_m: float
    shifts: tuple[LateralShift, ...] = ()

    def y(self, t: Array) -> Array:
        t = np.asarray(t, dtype=float)
        out = np.full_like(t, self.y0_m)
        for s in self.shifts:
            out = out + s.dy_m * _min_jerk((t - s.t_start_s) / s.duration_s)
        return out


class PiecewiseMotion:
    """Segments of constant acceleration, the speed clamped at 0 (a braking segment that would
    reverse the vehicle holds it stopped for the rest of that segment instead).

    ``segments``: ``(duration_s, accel_mps2)`` from ``(t0_s, x0_m, v0_mps)``.  Before ``t0`` and
    after the last segment the vehicle runs at its speed there (the span is ``t_first_s`` ..
    ``t_last_s``)."""

    def __init__(self, t0_s: float, x0_m: float, v0_mps: float,
                 segments: Sequence[tuple[float, float]], lateral: LateralPath | float = 0.0):
        if not v0_mps >= 0:
            raise ValueError(f"v0_mps {v0_mps!r} must be >= 0")
        ts, xs, vs, acc = [t0_s], [x0_m], [v0_mps], []
        for dur, a in segments:
            if not dur >= 0:
                raise ValueError(f"segment duration {dur!r} must be >= 0")
            if dur == 0:
                continue
            t, x, v = ts[-1], xs[-1], vs[-1]
            if a < 0 and v + a * dur < 0:          # stops inside the segment
                t_stop = -v / a if v > 0 else 0.0
                if t_stop > 0:
                    ts.append(t + t_stop)
                    xs.append(x + v * t_stop + 0.5 * a * t_stop * t_stop)
                    vs.append(0.0)
                    acc.append(a)
                ts.append(t + dur)
                xs.append(xs[-1])
                vs.append(0.0)
                acc.append(0.0)
                continue
            ts.append(t + dur)
            xs.append(x + v * dur + 0.5 * a * dur * dur)
            vs.append(max(v + a * dur, 0.0))
            acc.append(a)
        self._t = np.array(ts)
        self._x = np.maximum.accumulate(np.array(xs))
        self._v = np.array(vs)
        self._a = np.array(acc + [0.0])          # acceleration after each knot
        self.lateral = lateral if isinstance(lateral, LateralPath) else LateralPath(float(lateral))

    @property
    def t_first_s(self) -> float:
        return float(self._t[0])

    @property
    def t_last_s(self) -> float:
        return float(self._t[-1])

    def _seg(self, t: Array) -> tuple[Array, Array]:
        t = np.asarray(t, dtype=float)
        k = np.clip(np.searchsorted(self._t, t, side="right") - 1, 0, self._t.size - 1)
        return t, k

    def x(self, t: Array) -> Array:
        t, k = self._seg(t)
        dt = t - self._t[k]
        a = np.where(t < self._t[0], 0.0, self._a[k])
        return self._x[k] + self._v[k] * dt + 0.5 * a * dt * dt

    def v(self, t: Array) -> Array:
        t, k = self._seg(t)
        a = np.where(t < self._t[0], 0.0, self._a[k])
        return np.maximum(self._v[k] + a * (t - self._t[k]), 0.0)

    def a(self, t: Array) -> Array:
        t, k = self._seg(t)
        inside = (t >= self._t[0]) & (t < self._t[-1])
        return np.where(inside, self._a[k], 0.0)

    def y(self, t: Array) -> Array:
        return self.lateral.y(t)

    def time_at(self, x: float) -> float:
        xs = self._x
        if x <= xs[0]:
            v0 = self._v[0]
            return float(self._t[0] - (xs[0] - x) / v0) if v0 > 0 else (float(self._t[0]) if x == xs[0] else -math.inf)
        if x > xs[-1]:
            v1 = self._v[-1]
            return float(self._t[-1] + (x - xs[-1]) / v1) if v1 > 0 else math.inf
        k = int(np.searchsorted(xs, x, side="left")) - 1      # xs[k] < x <= xs[k+1]
        v, a, d = float(self._v[k]), float(self._a[k]), x - float(xs[k])
        if abs(a) < 1e-12:
            dt = d / v
        else:
            disc = max(v * v + 2 * a * d, 0.0)
            dt = (math.sqrt(disc) - v) / a if a > 0 else 2 * d / (v + math.sqrt(disc))
        return float(self._t[k] + dt)


@dataclass
class SampledMotion:
    """A motion sampled on a time grid (SUMO's steps): x and y interpolated linearly, v and a
    from their differences.  x is made non-decreasing; outside the samples the vehicle runs on
    at its end speed along its end y."""

    t: Array
    x_m: Array
    y_m: Array
    _v: Array = field(init=False, repr=False)
    _a: Array = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self.t = np.asarray(self.t, dtype=float)
        self.x_m = np.maximum.accumulate(np.asarray(self.x_m, dtype=float))
        self.y_m = np.asarray(self.y_m, dtype=float)
        if self.t.ndim != 1 or self.t.size < 2 or self.x_m.shape != self.t.shape or self.y_m.shape != self.t.shape:
            raise ValueError("SampledMotion needs t, x and y of the same length >= 2")
        if np.any(np.diff(self.t) <= 0):
            raise ValueError("SampledMotion: t must be strictly increasing")
        self._v = np.gradient(self.x_m, self.t)
        self._a = np.gradient(self._v, self.t)

    @property
    def t_first_s(self) -> float:
        return float(self.t[0])

    @property
    def t_last_s(self) -> float:
        return float(self.t[-1])

    def x(self, t: Array) -> Array:
        t = np.asarray(t, dtype=float)
        out = np.interp(t, self.t, self.x_m)
        out = np.where(t < self.t[0], self.x_m[0] + self._v[0] * (t - self.t[0]), out)
        return np.where(t > self.t[-1], self.x_m[-1] + self._v[-1] * (t - self.t[-1]), out)

    def v(self, t: Array) -> Array:
        return np.interp(np.asarray(t, dtype=float), self.t, self._v)

    def a(self, t: Array) -> Array:
        t = np.asarray(t, dtype=float)
        return np.where((t < self.t[0]) | (t > self.t[-1]), 0.0, np.interp(t, self.t, self._a))

    def y(self, t: Array) -> Array:
        return np.interp(np.asarray(t, dtype=float), self.t, self.y_m)

    def time_at(self, x: float) -> float:
        xs = self.x_m
        if x < xs[0]:
            return float(self.t[0] - (xs[0] - x) / self._v[0]) if self._v[0] > 0 else -math.inf
        if x > xs[-1]:
            return float(self.t[-1] + (x - xs[-1]) / self._v[-1]) if self._v[-1] > 0 else math.inf
        k = int(np.searchsorted(xs, x, side="left"))
        if k == 0 or xs[k] == x:
            return float(self.t[k])
        f = (x - xs[k - 1]) / (xs[k] - xs[k - 1])
        return float(self.t[k - 1] + f * (self.t[k] - self.t[k - 1]))
