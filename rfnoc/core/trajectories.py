"""Desired trajectories q_d(t): position with analytic first and second derivatives.

Each trajectory is a frozen object whose ``evaluate(t)`` returns ``(p, dp, ddp)``, each
``[T, 2]`` (m, m/s, m/s^2). The desired heading is the direction of travel.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def _unit(heading: float) -> tuple[Array, Array]:
    return np.array([np.cos(heading), np.sin(heading)]), np.array([-np.sin(heading), np.cos(heading)])


@dataclass(frozen=True)
class Line:
    """Straight line from ``start`` along ``heading`` (rad) at ``speed`` (m/s)."""

    start: tuple[float, float]
    heading: float
    speed: float

    def evaluate(self, t: Array) -> tuple[Array, Array, Array]:
        e, _ = _unit(self.heading)
        t = t[:, None]
        return np.asarray(self.start) + self.speed * t * e, self.speed * e + 0 * t, 0 * t * e


@dataclass(frozen=True)
class Circle:
    """Circle of ``radius`` about ``center`` at ``speed`` (m/s); ``phase`` (rad) locates the start."""

    center: tuple[float, float]
    radius: float
    speed: float
    phase: float
    clockwise: bool

    def evaluate(self, t: Array) -> tuple[Array, Array, Array]:
        w = (-1.0 if self.clockwise else 1.0) * self.speed / self.radius
        a = self.phase + w * t
        c, s = np.cos(a), np.sin(a)
        p = np.asarray(self.center) + self.radius * np.stack([c, s], axis=-1)
        dp = self.radius * w * np.stack([-s, c], axis=-1)
        ddp = -self.radius * w**2 * np.stack([c, s], axis=-1)
        return p, dp, ddp


@dataclass(frozen=True)
class Lemniscate:
    """Figure-eight (lemniscate of Gerono) about ``center``: x = a sin(wt), y = b sin(wt) cos(wt).

    ``half_width`` a and ``half_height`` b in m, one loop of the eight every ``period`` s.
    """

    center: tuple[float, float]
    half_width: float
    half_height: float
    period: float

    def evaluate(self, t: Array) -> tuple[Array, Array, Array]:
        w = 2.0 * np.pi / self.period
        a, b = self.half_width, self.half_height
        s1, c1 = np.sin(w * t), np.cos(w * t)
        s2, c2 = np.sin(2 * w * t), np.cos(2 * w * t)
        p = np.asarray(self.center) + np.stack([a * s1, 0.5 * b * s2], axis=-1)
        dp = np.stack([a * w * c1, b * w * c2], axis=-1)
        ddp = np.stack([-a * w**2 * s1, -2.0 * b * w**2 * s2], axis=-1)
        return p, dp, ddp


@dataclass(frozen=True)
class Sinusoid:
    """Sinusoid along ``heading``: lateral offset ``amplitude (1 - cos(2 pi s / wavelength))``.

    s = ``speed`` t is the distance along the axis, so the path leaves ``start`` tangent
    to ``heading``.
    """

    start: tuple[float, float]
    heading: float
    speed: float
    amplitude: float
    wavelength: float

    def evaluate(self, t: Array) -> tuple[Array, Array, Array]:
        e, n = _unit(self.heading)
        k = 2.0 * np.pi / self.wavelength
        s = self.speed * t
        lat = self.amplitude * (1.0 - np.cos(k * s))
        dlat = self.amplitude * k * self.speed * np.sin(k * s)
        ddlat = self.amplitude * (k * self.speed) ** 2 * np.cos(k * s)
        p = np.asarray(self.start) + s[:, None] * e + lat[:, None] * n
        dp = self.speed * e + dlat[:, None] * n
        ddp = ddlat[:, None] * n
        return p, dp, ddp


@dataclass(frozen=True)
class Waypoints:
    """Smooth path through ``points`` (cubic spline), spanning ``duration`` s.

    Knot times are proportional to the chord length between points, so the speed is
    roughly uniform.
    """

    points: tuple[tuple[float, float], ...]
    duration: float

    def _spline(self) -> Any:
        from scipy.interpolate import CubicSpline  # imported here: it costs 0.3 s of start-up

        pts = np.asarray(self.points, dtype=float)
        chord = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))]
        return CubicSpline(chord / chord[-1] * self.duration, pts, axis=0)

    def evaluate(self, t: Array) -> tuple[Array, Array, Array]:
        sp = self._spline()
        return sp(t), sp(t, 1), sp(t, 2)


Trajectory = Line | Circle | Lemniscate | Sinusoid | Waypoints


def desired_poses(trajectory: Trajectory, t: Array) -> Array:
    """q_d at times ``t``: ``[T, 3]`` with heading along the velocity."""
    p, dp, _ = trajectory.evaluate(t)
    return np.column_stack([p, np.arctan2(dp[:, 1], dp[:, 0])])
