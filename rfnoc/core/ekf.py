"""Extended Kalman filter for the pose, on a batch of runs.

Predict through the exact sampled motion; update with the heard sensors only. The
update is the Joseph form of the stacked Kalman update over the heard sensors. Because
every row of H is zero in theta, it reduces exactly to 2x2 algebra in the information of
the heard set, ``Lam = H'H / var`` and ``g = H' nu / var``:

    Kp = P E (I + Lam P_pp)^-1,   K = Kp H' / var,   x+ = x + Kp g,
    P+ = (I - Kp Lam E') P (I - Kp Lam E')' + Kp Lam Kp'

with E = [I2; 0]. A sensor not heard contributes nothing, so one masked formula serves
every run whatever subset it hears, and with nothing heard it leaves (x, P) unchanged.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .kinematics import Robot, motion, motion_jacobians, wrap_angle
from .sensing import Sensing, offsets, signal_gradient, signal_strength

Array = NDArray[np.float64]


def predict(robot: Robot, x: Array, P: Array, u: Array, dt: float, u_var: Array) -> tuple[Array, Array]:
    """Propagate estimates ``x[R, 3]``, covariances ``P[R, 3, 3]`` with wheel speeds ``u[R, 2]``.

    The wheel noise, held over the sample with per-wheel variance ``u_var[R]``, enters
    like the input: process noise ``B diag(u_var) B'`` with B the exact input Jacobian.
    """
    A, B = motion_jacobians(robot, x, u, dt)
    P_next = A @ P @ np.swapaxes(A, -1, -2) + u_var[:, None, None] * (B @ np.swapaxes(B, -1, -2))
    return motion(robot, x, u, dt), 0.5 * (P_next + np.swapaxes(P_next, -1, -2))


def update(
    sensing: Sensing, x: Array, P: Array, z: Array, heard: Array, z_mean: float, z_var: Array
) -> tuple[Array, Array]:
    """Update with readings ``z[R, S]`` of the sensors marked in ``heard[R, S]``.

    ``z_mean`` is the known measurement-noise mean, ``z_var[R]`` its per-component variance.
    """
    delta = offsets(sensing, x[:, :2])
    predicted = signal_strength(sensing, np.sum(delta**2, axis=-1))
    H = signal_gradient(sensing, delta) * heard[..., None]
    nu = np.where(heard, z - z_mean - predicted, 0.0)
    w = 1.0 / z_var
    Lam = np.einsum("rsi,rsj->rij", H, H) * w[:, None, None]
    g = np.einsum("rsi,rs->ri", H, nu) * w[:, None]
    M = np.eye(2) + Lam @ P[:, :2, :2]
    det = M[:, 0, 0] * M[:, 1, 1] - M[:, 0, 1] * M[:, 1, 0]
    M_inv = np.stack([np.stack([M[:, 1, 1], -M[:, 0, 1]], -1), np.stack([-M[:, 1, 0], M[:, 0, 0]], -1)], -2)
    Kp = P[:, :, :2] @ (M_inv / det[:, None, None])
    x_new = x + np.einsum("rij,rj->ri", Kp, g)
    x_new[:, 2] = wrap_angle(x_new[:, 2])
    I_KH = np.repeat(np.eye(3)[None], x.shape[0], axis=0)
    I_KH[:, :, :2] -= Kp @ Lam
    P_new = I_KH @ P @ np.swapaxes(I_KH, -1, -2) + Kp @ Lam @ np.swapaxes(Kp, -1, -2)
    return x_new, 0.5 * (P_new + np.swapaxes(P_new, -1, -2))
