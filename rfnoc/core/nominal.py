"""Nominal, noise-free trajectory (q_o, u_o) from a desired trajectory.

Two methods, both integrated with the same exact sampled motion as the truth:

- ``flatness``: feed-forward by differential flatness. Over each sample the wheels are
  held at the speeds whose arc covers the desired arc length and heading change, so
  starting on q_d(0) the nominal stays on q_d up to the arc-versus-curve difference.
- ``tracking``: the same feed-forward plus Kanayama's feedback on the error in the
  robot's frame, which converges when the nominal start differs from q_d(0).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..errors import InfeasibleTrajectory
from .kinematics import Robot, motion, saturate, wheel_speeds, wrap_angle
from .trajectories import Trajectory, desired_poses

Array = NDArray[np.float64]

# Gauss-Legendre nodes and weights on [0, 1] for the arc length over one sample.
_GL_X = 0.5 + 0.5 * np.array([-np.sqrt(3 / 5), 0.0, np.sqrt(3 / 5)])
_GL_W = np.array([5 / 18, 8 / 18, 5 / 18])


@dataclass(frozen=True)
class TrackingGains:
    """Kanayama gains: k_x (1/s), k_y (1/m^2), k_theta (1/m)."""

    k_x: float = 1.0
    k_y: float = 10.0
    k_theta: float = 5.0


@dataclass(frozen=True)
class Nominal:
    """Nominal trajectory on the sample grid t_k = k dt, k = 0..N.

    Attributes
    ----------
    t : ndarray, shape (N+1,)
    desired : ndarray, shape (N+1, 3)
        q_d(t_k).
    pose : ndarray, shape (N+1, 3)
        q_o(t_k).
    u : ndarray, shape (N, 2)
        u_o held over [t_k, t_k+1), rad/s.
    """

    t: Array
    desired: Array
    pose: Array
    u: Array


def feedforward(trajectory: Trajectory, t: Array) -> tuple[Array, Array]:
    """Per-sample forward speed v_k (m/s) and turn rate omega_k (rad/s) of the desired path.

    v_k is the desired arc length over [t_k, t_k+1] divided by dt (3-point Gauss-Legendre),
    omega_k the desired heading change over it divided by dt: the exact sampled version
    of v_d = |p_d'|, omega_d = (x' y'' - y' x'') / v_d^2.
    """
    dt = np.diff(t)
    nodes = t[:-1, None] + dt[:, None] * _GL_X
    _, dp, _ = trajectory.evaluate(nodes.ravel())
    speed = np.linalg.norm(dp, axis=1).reshape(nodes.shape)
    _, dp_all, _ = trajectory.evaluate(t)
    v_all = np.linalg.norm(dp_all, axis=1)
    if min(speed.min(), v_all.min()) < 1e-9:
        k = int(np.argmin(v_all))
        raise InfeasibleTrajectory(
            f"desired speed is zero near t = {t[k]:.3f} s: the heading is undefined there "
            "(a differential-drive robot cannot follow a path that stops and turns)"
        )
    v = speed @ _GL_W
    heading = desired_poses(trajectory, t)[:, 2]
    w = wrap_angle(np.diff(heading)) / dt
    return v, w


def _check_wheels(robot: Robot, t: Array, u: Array, what: str) -> None:
    excess = np.abs(u) - np.asarray(robot.u_max)
    if np.any(excess > 1e-9):
        k, wheel = np.unravel_index(int(np.argmax(excess)), excess.shape)
        name = ("right", "left")[wheel]
        raise InfeasibleTrajectory(
            f"{what} needs the {name} wheel at {u[k, wheel]:.5g} rad/s at t = {t[k]:.2f} s, "
            f"beyond its limit of {robot.u_max[wheel]:g} rad/s: slow the trajectory down or "
            "widen its curves"
        )


def flatness_nominal(robot: Robot, trajectory: Trajectory, t: Array, start: Array) -> Nominal:
    """Feed-forward nominal from pose ``start``; refuses a path that breaks a wheel limit."""
    v, w = feedforward(trajectory, t)
    u = wheel_speeds(robot, v, w)
    _check_wheels(robot, t, u, "the desired trajectory")
    dt = t[1] - t[0]
    pose = np.empty((t.size, 3))
    pose[0] = start
    for k in range(t.size - 1):
        pose[k + 1] = motion(robot, pose[k], u[k], dt)
    return Nominal(t, desired_poses(trajectory, t), pose, u)


def tracking_nominal(robot: Robot, trajectory: Trajectory, t: Array, start: Array, gains: TrackingGains) -> Nominal:
    """Noise-free Kanayama tracking from pose ``start`` (saturated, sampled, exact arcs).

    The feed-forward alone must respect the wheel limits; the feedback may saturate
    while it converges, as the real robot would.
    """
    v_d, w_d = feedforward(trajectory, t)
    _check_wheels(robot, t, wheel_speeds(robot, v_d, w_d), "the desired trajectory")
    desired = desired_poses(trajectory, t)
    dt = t[1] - t[0]
    pose = np.empty((t.size, 3))
    pose[0] = start
    u = np.empty((t.size - 1, 2))
    for k in range(t.size - 1):
        x, y, th = pose[k]
        dx, dy = desired[k, 0] - x, desired[k, 1] - y
        ex = np.cos(th) * dx + np.sin(th) * dy
        ey = -np.sin(th) * dx + np.cos(th) * dy
        eth = wrap_angle(desired[k, 2] - th)
        v = v_d[k] * np.cos(eth) + gains.k_x * ex
        w = w_d[k] + v_d[k] * (gains.k_y * ey + gains.k_theta * np.sin(eth))
        u[k] = saturate(robot, wheel_speeds(robot, np.asarray(v), np.asarray(w)))
        pose[k + 1] = motion(robot, pose[k], u[k], dt)
    return Nominal(t, desired, pose, u)
