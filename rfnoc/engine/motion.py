"""The exact sampled motion of :mod:`rfnoc.core.kinematics`, compiled, scalar by scalar.

Every expression keeps the numpy engine's order of operations (no fastmath, no FMA), so the
results are the same to the bit; the numpy engine is the test oracle of this file.
"""

from __future__ import annotations

import math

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


# 1 / (2k + 1)!, k = 1..7: beyond, x^16 / 17! < 2e-20 for |x| < 0.5.
_SINC = tuple((-1.0) ** k / math.factorial(2 * k + 1) for k in range(1, 8))


@step
def sinc_series(half: float) -> float:
    """sin(half) / half by its Taylor series where |half| < 0.5, within an ulp or two of :func:`sinc_of`
    without a call to sin; :func:`sinc_of` beyond."""
    if not abs(half) < 0.5:
        return sinc_of(half)
    c1, c2, c3, c4, c5, c6, c7 = _SINC
    x2 = half * half
    return 1.0 + x2 * (c1 + x2 * (c2 + x2 * (c3 + x2 * (c4 + x2 * (c5 + x2 * (c6 + x2 * c7))))))


@step
def arc(r: float, l: float, x: float, y: float, th: float, uR: float, uL: float, dt: float):  # noqa: E741
    """Pose after dt at constant wheel speeds (kinematics.arc)."""
    return _arc(r, l, x, y, th, uR, uL, dt, False)


@step
def arc_of_particle(r: float, l: float, x: float, y: float, th: float, uR: float, uL: float, dt: float):  # noqa: E741
    """:func:`arc` with :func:`sinc_series`: within an ulp or two of it, for a particle filter, which moves
    each particle every step and needs no bit-for-bit agreement with the numpy engine (8 % of its run)."""
    return _arc(r, l, x, y, th, uR, uL, dt, True)


@step
def _arc(r: float, l: float, x: float, y: float, th: float, uR: float, uL: float, dt: float, series: bool):  # noqa: E741
    v, w = 0.5 * r * (uR + uL), (r / l) * (uR - uL)
    half = 0.5 * w * dt
    step = v * dt * (sinc_series(half) if series else sinc_of(half))
    heading = th + half
    return x + step * math.cos(heading), y + step * math.sin(heading), wrap_angle(th + w * dt)


@step
def arc_with_jacobians(r: float, l: float, x: float, y: float, th: float, uR: float, uL: float, dt: float):  # noqa: E741
    """kinematics.arc_with_jacobians: the pose and (a02, a12, bxR, byR, bxL, byL, bt)."""
    v, w = 0.5 * r * (uR + uL), (r / l) * (uR - uL)
    a = 0.5 * w * dt
    s = sinc_of(a)
    if abs(a) < 1e-4:
        ds = -a / 3.0 + a * a * a / 30.0
    else:
        ds = (a * math.cos(a) - math.sin(a)) / (a * a)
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
