"""The exact sampled motion of :mod:`rfnoc.core.kinematics`, compiled, scalar by scalar.

Every expression keeps the numpy engine's order of operations (no fastmath, no FMA), so the
results are the same to the bit; the numpy engine is the test oracle of this file.
"""

from __future__ import annotations

import math

from ..core.kinematics import DSINC_SERIES, SERIES_BELOW, SINC_SERIES
from .jit import step

PI = math.pi
TWO_PI = 2.0 * math.pi
EPS = 2.220446049250313e-16  # np.finfo(float).eps, numpy's sinc at 0


@step
def wrap_angle(a: float) -> float:
    """np.mod(a + pi, 2 pi) - pi: Python's % has numpy's sign rule for floats. An angle already in
    [-pi, pi) skips the % (np.mod of a value in [0, 2 pi) is that value): numba's is a call."""
    b = a + PI
    if 0.0 <= b < TWO_PI:
        return b - PI
    return (b % TWO_PI) - PI


@step
def sinc_of(half: float) -> float:
    """np.sinc(half / pi), written as numpy computes it."""
    y = PI * (half / PI)
    if y == 0.0:
        y = EPS
    return math.sin(y) / y


@step
def sinc_series(half: float) -> float:
    """sin(half) / half (kinematics._sinc: its Taylor series below SERIES_BELOW, no call to sin)."""
    if not abs(half) < SERIES_BELOW:
        return sinc_of(half)
    return sinc_polynomial(half)


@step
def sinc_polynomial(half: float) -> float:
    """The Taylor series of sin(half) / half, for |half| < SERIES_BELOW (no branch: loops over it vectorise)."""
    c1, c2, c3, c4, c5, c6, c7 = SINC_SERIES
    x2 = half * half
    return 1.0 + x2 * (c1 + x2 * (c2 + x2 * (c3 + x2 * (c4 + x2 * (c5 + x2 * (c6 + x2 * c7))))))


@step
def dsinc_series(a: float) -> float:
    """d/da sin(a) / a (kinematics._sinc_half: its Taylor series below SERIES_BELOW)."""
    if not abs(a) < SERIES_BELOW:
        return (a * math.cos(a) - math.sin(a)) / (a * a)
    d1, d2, d3, d4, d5, d6, d7, d8 = DSINC_SERIES
    x2 = a * a
    return a * (d1 + x2 * (d2 + x2 * (d3 + x2 * (d4 + x2 * (d5 + x2 * (d6 + x2 * (d7 + x2 * d8)))))))


@step
def arc(r: float, l: float, x: float, y: float, th: float, uR: float, uL: float, dt: float):  # noqa: E741
    """Pose after dt at constant wheel speeds (kinematics.arc)."""
    v, w = 0.5 * r * (uR + uL), (r / l) * (uR - uL)
    half = 0.5 * w * dt
    step = v * dt * sinc_series(half)
    heading = th + half
    return x + step * math.cos(heading), y + step * math.sin(heading), wrap_angle(th + w * dt)


@step
def arc_with_jacobians(r: float, l: float, x: float, y: float, th: float, uR: float, uL: float, dt: float):  # noqa: E741
    """kinematics.arc_with_jacobians: the pose and (a02, a12, bxR, byR, bxL, byL, bt)."""
    v, w = 0.5 * r * (uR + uL), (r / l) * (uR - uL)
    a = 0.5 * w * dt
    s, ds = sinc_series(a), dsinc_series(a)
    heading = th + a
    c, sn = math.cos(heading), math.sin(heading)
    vds = v * dt * s
    px, py, pth = x + vds * c, y + vds * sn, wrap_angle(th + w * dt)
    dx_dv, dy_dv = dt * s * c, dt * s * sn
    dstep_dw = v * dt * ds * 0.5 * dt
    dx_dw = dstep_dw * c - vds * sn * 0.5 * dt
    dy_dw = dstep_dw * sn + vds * c * 0.5 * dt
    kv, kw = 0.5 * r, r / l
    return (
        px, py, pth,
        -vds * sn, vds * c,
        kv * dx_dv + kw * dx_dw, kv * dy_dv + kw * dy_dw,
        kv * dx_dv - kw * dx_dw, kv * dy_dv - kw * dy_dw,
        kw * dt,
    )  # fmt: skip
