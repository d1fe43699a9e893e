"""Differential-drive kinematics (paper eqs. 1-4): exact sampled motion and its Jacobians.

All functions broadcast over leading axes, so one call advances a whole batch of runs.
Poses are ``[..., 3]`` arrays ``(x, y, theta)`` in m, m, rad; wheel inputs ``[..., 2]``
arrays ``(uR, uL)`` in rad/s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Robot:
    """Geometry and wheel limits of a differential-drive robot.

    Parameters
    ----------
    wheel_radius : float
        r, in m.
    wheel_base : float
        l, the full axle length between the wheels, in m.
    u_max : tuple of float
        (uR_max, uL_max), wheel speed limits in rad/s.
    """

    wheel_radius: float
    wheel_base: float
    u_max: tuple[float, float]


def wrap_angle(a: Array | float) -> Array:
    """Wrap angles to [-pi, pi)."""
    return np.mod(np.asarray(a) + np.pi, 2.0 * np.pi) - np.pi


def body_rates(robot: Robot, u: Array) -> tuple[Array, Array]:
    """Forward speed v (m/s) and turn rate omega (rad/s) from wheel speeds ``u[..., 2]``."""
    r, l = robot.wheel_radius, robot.wheel_base
    return 0.5 * r * (u[..., 0] + u[..., 1]), (r / l) * (u[..., 0] - u[..., 1])


def wheel_speeds(robot: Robot, v: Array, omega: Array) -> Array:
    """Inverse of :func:`body_rates`: wheel speeds ``[..., 2]`` (rad/s) for v, omega."""
    r, l = robot.wheel_radius, robot.wheel_base
    return np.stack([(v + 0.5 * l * omega) / r, (v - 0.5 * l * omega) / r], axis=-1)


def odometry_wheel_speeds(robot: Robot, increments: Array, dt: Array | float) -> Array:
    """The constant wheel speeds ``[..., 2]`` whose arc over ``dt`` makes the robot-frame odometry
    increments ``(dx, dy, dtheta)`` ``[..., 3]``: the turn rate from dtheta, the speed from the
    increment's projection on the arc's chord (at dtheta / 2). Exact for an increment on an arc,
    the inverse of :func:`arc`; a sideways slip, which a differential drive cannot make, is dropped."""
    dx, dy, dth = increments[..., 0], increments[..., 1], increments[..., 2]
    half = 0.5 * dth
    chord = dx * np.cos(half) + dy * np.sin(half)
    return wheel_speeds(robot, chord / (dt * np.sinc(half / np.pi)), dth / dt)


def odometry_noise_scale(control: Array, dt: Array, wheel_variance: float, per_radian: float,
                         wheel_speed_variance: float) -> Array:  # fmt: skip
    """``[N]``: for the steps of a recording given as odometry increments (``control`` ``[N, 2]`` their
    wheel speeds over ``dt`` ``[N]``), the factor c on the wheel noise's spread (its mean and scale;
    its variance ``wheel_speed_variance`` c²) that makes each wheel's rotation noise over the step,
    the wheel speed's held over it, (c dt)² ``wheel_speed_variance``, the increment's own:
    ``wheel_variance`` + ``per_radian`` |Δφ|, |Δφ| the wheels' mean rotation over the step. So a
    step's noise depends on its increment, not on how long it took (a robot standing still for 20 s
    has not turned its wheels 20 s worth of noise)."""
    turned = 0.5 * (np.abs(control[:, 0]) + np.abs(control[:, 1])) * dt
    return np.sqrt((wheel_variance + per_radian * turned) / wheel_speed_variance) / dt


def saturate(robot: Robot, u: Array) -> Array:
    """Clip each wheel to its own limit (paper eq. 3)."""
    u_max = np.asarray(robot.u_max)
    return np.clip(u, -u_max, u_max)


# Below |a| = 0.5 (a = omega dt / 2: always, for a robot turning under 10 rad/s at dt = 0.1 s),
# s(a) = sin(a)/a and ds/da come from their Taylor series, the coefficients (-1)^k / (2k+1)! and
# (-1)^k 2k / (2k+1)!, k = 1..7 and 1..8 (the next terms are below 1e-18 of the sum there): within
# an ulp or two of the closed forms and no sin or cos to call, three libm calls per step in the
# compiled loop (rfnoc.engine.motion writes the same expressions, so the two agree to the bit).
SERIES_BELOW = 0.5
SINC_SERIES = tuple((-1.0) ** k / math.factorial(2 * k + 1) for k in range(1, 8))
DSINC_SERIES = tuple((-1.0) ** k * 2 * k / math.factorial(2 * k + 1) for k in range(1, 9))


def _sinc(a: Array) -> Array:
    """s(a) = sin(a)/a, smooth through a = 0."""
    a = np.asarray(a, dtype=float)
    c1, c2, c3, c4, c5, c6, c7 = SINC_SERIES
    x2 = a * a
    series = 1.0 + x2 * (c1 + x2 * (c2 + x2 * (c3 + x2 * (c4 + x2 * (c5 + x2 * (c6 + x2 * c7))))))
    return np.where(np.abs(a) < SERIES_BELOW, series, np.sinc(a / np.pi))


def _sinc_half(a: Array) -> tuple[Array, Array]:
    """s(a) = sin(a)/a and ds/da, smooth through a = 0."""
    a = np.asarray(a, dtype=float)
    d1, d2, d3, d4, d5, d6, d7, d8 = DSINC_SERIES
    x2 = a * a
    near = np.abs(a) < SERIES_BELOW
    series = a * (d1 + x2 * (d2 + x2 * (d3 + x2 * (d4 + x2 * (d5 + x2 * (d6 + x2 * (d7 + x2 * d8)))))))
    far = np.where(near, 1.0, a)
    return _sinc(a), np.where(near, series, (far * np.cos(far) - np.sin(far)) / far**2)


def arc(robot: Robot, x: Array, y: Array, theta: Array, uR: Array, uL: Array, dt: float) -> tuple[Array, Array, Array]:
    """Pose after ``dt`` seconds at constant wheel speeds, per component (the batch kernel).

    With v, omega constant the unicycle moves on a circular arc; written with
    sinc(omega dt / 2) the same formula covers the straight line without a branch.
    """
    r, l = robot.wheel_radius, robot.wheel_base
    v, w = 0.5 * r * (uR + uL), (r / l) * (uR - uL)
    half = 0.5 * w * dt
    step = v * dt * _sinc(half)
    heading = theta + half
    return x + step * np.cos(heading), y + step * np.sin(heading), wrap_angle(theta + w * dt)


def arc_with_jacobians(
    robot: Robot, x: Array, y: Array, theta: Array, uR: Array, uL: Array, dt: float
) -> tuple[tuple[Array, Array, Array], tuple[Array, ...]]:
    """:func:`arc` and the non-trivial entries of its Jacobians, sharing one evaluation.

    ``A = d q+/d q`` is the identity but for ``A[0, 2] = a02`` and ``A[1, 2] = a12``;
    ``B = d q+/d u`` has columns ``(bx_R, by_R, bt)`` and ``(bx_L, by_L, -bt)``.
    Returns ``(x+, y+, theta+), (a02, a12, bx_R, by_R, bx_L, by_L, bt)``.
    """
    r, l = robot.wheel_radius, robot.wheel_base
    v, w = 0.5 * r * (uR + uL), (r / l) * (uR - uL)
    half = 0.5 * w * dt
    s, ds = _sinc_half(half)
    heading = theta + half
    c, sn = np.cos(heading), np.sin(heading)
    vds = v * dt * s
    pose = (x + vds * c, y + vds * sn, wrap_angle(theta + w * dt))
    # d/dv and d/domega of the new position, then the chain rule through (v, omega)(u).
    dx_dv, dy_dv = dt * s * c, dt * s * sn
    dstep_dw = v * dt * ds * 0.5 * dt
    dx_dw = dstep_dw * c - vds * sn * 0.5 * dt
    dy_dw = dstep_dw * sn + vds * c * 0.5 * dt
    kv, kw = 0.5 * r, r / l
    jac = (
        -vds * sn,
        vds * c,
        kv * dx_dv + kw * dx_dw,
        kv * dy_dv + kw * dy_dw,
        kv * dx_dv - kw * dx_dw,
        kv * dy_dv - kw * dy_dw,
        np.broadcast_to(kw * dt, np.shape(theta)),
    )
    return pose, jac


def motion(robot: Robot, q: Array, u: Array, dt: float) -> Array:
    """:func:`arc` on poses ``q[..., 3]`` and wheel speeds ``u[..., 2]``."""
    return np.stack(arc(robot, q[..., 0], q[..., 1], q[..., 2], u[..., 0], u[..., 1], dt), axis=-1)


def motion_jacobians(robot: Robot, q: Array, u: Array, dt: float) -> tuple[Array, Array]:
    """Jacobians of :func:`motion`: ``A = d q+/d q`` ``[..., 3, 3]`` and ``B = d q+/d u`` ``[..., 3, 2]``."""
    _, jac = arc_with_jacobians(robot, q[..., 0], q[..., 1], q[..., 2], u[..., 0], u[..., 1], dt)
    a02, a12, bxR, byR, bxL, byL, bt = jac
    A = np.zeros(q.shape[:-1] + (3, 3))
    A[..., 0, 0] = A[..., 1, 1] = A[..., 2, 2] = 1.0
    A[..., 0, 2], A[..., 1, 2] = a02, a12
    B = np.stack([np.stack([bxR, bxL], -1), np.stack([byR, byL], -1), np.stack([bt, -bt], -1)], axis=-2)
    return A, B


def continuous_jacobians(robot: Robot, theta: Array, v: Array) -> tuple[Array, Array]:
    """F = df/dq ``[..., 3, 3]`` and G = df/du ``[..., 3, 2]`` of the continuous model (eq. 14)."""
    r, l = robot.wheel_radius, robot.wheel_base
    theta = np.asarray(theta, dtype=float)
    shape = theta.shape
    c, s = np.cos(theta), np.sin(theta)
    F = np.zeros(shape + (3, 3))
    F[..., 0, 2] = -v * s
    F[..., 1, 2] = v * c
    G = np.zeros(shape + (3, 2))
    G[..., 0, :] = 0.5 * r * c[..., None]
    G[..., 1, :] = 0.5 * r * s[..., None]
    G[..., 2, 0] = r / l
    G[..., 2, 1] = -r / l
    return F, G


def saturated(control: Array, u_max: Array, atol: float = 1e-12) -> NDArray[np.bool_]:
    """Per input ``control[..., 2]``: whether a wheel was saturated, read off the applied speeds (a
    command exactly at its limit, to ``atol``, was clipped there)."""
    return np.any(np.isclose(np.abs(control), u_max, rtol=0, atol=atol), axis=-1)
