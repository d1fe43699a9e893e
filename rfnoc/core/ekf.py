"""Extended Kalman filter for the pose, on a batch of runs.

Predict through the exact sampled motion; update with the heard sensors only. The
update is the Joseph form of the stacked Kalman update over the heard sensors. Because
every row of H is zero in theta, it reduces exactly to 2x2 algebra in the information of
the heard set, ``Lam = H'H / var`` and ``g = H' nu / var``:

    Kp = P E (I + Lam P_pp)^-1,   K = Kp H' / var,   x+ = x + Kp g,
    P+ = (I - Kp Lam E') P (I - Kp Lam E')' + Kp Lam Kp'

with E = [I2; 0]. A sensor not heard contributes nothing, so one masked formula serves
every run whatever subset it hears, and with nothing heard it leaves (x, P) unchanged.

The kernels work on a :class:`Belief`: each pose component and each of the six distinct
entries of the symmetric P is its own ``[R]`` array, so every operation is a flat
vectorised one (stacked 3x3 matrix products cost several times more). :func:`predict`
and :func:`update` are the same kernels on ``[R, 3]`` and ``[R, 3, 3]`` arrays.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from .kinematics import Robot, arc_with_jacobians, wrap_angle
from .noise import heard_sum
from .sensing import Sensing, range_terms, rho, rho_slope

Array = NDArray[np.float64]
Mask = NDArray[np.bool_]


class Belief(NamedTuple):
    """Estimates and covariances of a batch, one ``[R]`` array per component."""

    x: Array
    y: Array
    th: Array
    p00: Array
    p01: Array
    p02: Array
    p11: Array
    p12: Array
    p22: Array

    @classmethod
    def from_arrays(cls, x: Array, P: Array) -> Belief:
        return cls(x[..., 0], x[..., 1], x[..., 2], *(P[..., i, j] for i, j in _UPPER))

    def pose(self) -> Array:
        return np.stack([self.x, self.y, self.th], axis=-1)

    def covariance(self) -> Array:
        p = (self.p00, self.p01, self.p02, self.p11, self.p12, self.p22)
        P = np.empty(np.shape(self.x) + (3, 3))
        for (i, j), v in zip(_UPPER, p, strict=True):
            P[..., i, j] = P[..., j, i] = v
        return P


_UPPER = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))


def predict_belief(robot: Robot, b: Belief, uR: Array, uL: Array, dt: float, u_var: Array) -> Belief:
    """Propagate through the exact arc at wheel speeds (uR, uL).

    ``P+ = A P A' + u_var B B'``: the wheel noise, held over the sample with per-wheel
    variance ``u_var``, enters like the input. A is the identity but for its theta column.
    """
    (x, y, th), (a02, a12, bxR, byR, bxL, byL, bt) = arc_with_jacobians(robot, b.x, b.y, b.th, uR, uL, dt)
    q = u_var
    return Belief(
        x,
        y,
        th,
        b.p00 + 2.0 * a02 * b.p02 + a02 * a02 * b.p22 + q * (bxR * bxR + bxL * bxL),
        b.p01 + a02 * b.p12 + a12 * b.p02 + a02 * a12 * b.p22 + q * (bxR * byR + bxL * byL),
        b.p02 + a02 * b.p22 + q * bt * (bxR - bxL),
        b.p11 + 2.0 * a12 * b.p12 + a12 * a12 * b.p22 + q * (byR * byR + byL * byL),
        b.p12 + a12 * b.p22 + q * bt * (byR - byL),
        b.p22 + q * 2.0 * bt * bt,
    )


def update_belief(
    sensors: Array, b: Belief, z: Array, heard: Mask, range2: Array, k: Array, z_mean: Array, z_var: Array
) -> Belief:
    """Update with readings ``z[R, S]`` of the sensors marked in ``heard[R, S]``.

    ``sensors[S, 2]`` are the positions; ``range2 = range^2``, ``k = peak / range^4`` and the
    known noise mean ``z_mean`` are ``[R, 1]`` columns (one value per run), ``z_var[R]`` the
    per-component measurement variance.
    """
    dx, dy = b.x[:, None] - sensors[:, 0], b.y[:, None] - sensors[:, 1]
    d2 = dx * dx + dy * dy
    nu = np.where(heard, z - z_mean - rho(d2, range2, k), 0.0)
    scale = np.where(heard, rho_slope(d2, range2, k), 0.0)  # rows of H: scale (dx, dy, 0), zero where not heard
    gx, gy = scale * dx, scale * dy
    w = 1.0 / z_var
    l00, l01, l11 = heard_sum(gx * gx, heard) * w, heard_sum(gx * gy, heard) * w, heard_sum(gy * gy, heard) * w
    g0, g1 = heard_sum(gx * nu, heard) * w, heard_sum(gy * nu, heard) * w

    P = ((b.p00, b.p01, b.p02), (b.p01, b.p11, b.p12), (b.p02, b.p12, b.p22))
    m00, m01 = 1.0 + l00 * b.p00 + l01 * b.p01, l00 * b.p01 + l01 * b.p11  # M = I + Lam P_pp
    m10, m11 = l01 * b.p00 + l11 * b.p01, 1.0 + l01 * b.p01 + l11 * b.p11
    det = m00 * m11 - m01 * m10
    i00, i01, i10, i11 = m11 / det, -m01 / det, -m10 / det, m00 / det
    K = [(P[i][0] * i00 + P[i][1] * i10, P[i][0] * i01 + P[i][1] * i11) for i in range(3)]  # Kp = P E M^-1
    G = [(Ki0 * l00 + Ki1 * l01, Ki0 * l01 + Ki1 * l11) for Ki0, Ki1 in K]  # Kp Lam
    T = [(1.0 - G[0][0], -G[0][1]), (-G[1][0], 1.0 - G[1][1]), (-G[2][0], -G[2][1])]  # I - Kp Lam E', cols 0-1
    U = [[T[i][0] * P[0][j] + T[i][1] * P[1][j] + (P[2][j] if i == 2 else 0.0) for j in range(3)] for i in range(3)]

    def joseph(i: int, j: int) -> Array:  # (T P T')_ij + (Kp Lam Kp')_ij
        tpt = U[i][0] * T[j][0] + U[i][1] * T[j][1] + (U[i][2] if j == 2 else 0.0)
        return tpt + K[i][0] * G[j][0] + K[i][1] * G[j][1]

    return Belief(
        b.x + K[0][0] * g0 + K[0][1] * g1,
        b.y + K[1][0] * g0 + K[1][1] * g1,
        wrap_angle(b.th + K[2][0] * g0 + K[2][1] * g1),
        *(joseph(i, j) for i, j in _UPPER),
    )


def predict(robot: Robot, x: Array, P: Array, u: Array, dt: float, u_var: Array) -> tuple[Array, Array]:
    """:func:`predict_belief` on estimates ``x[R, 3]``, covariances ``P[R, 3, 3]``, inputs ``u[R, 2]``."""
    b = predict_belief(robot, Belief.from_arrays(x, P), u[:, 0], u[:, 1], dt, u_var)
    return b.pose(), b.covariance()


def update(
    sensing: Sensing, x: Array, P: Array, z: Array, heard: Mask, z_mean: float | Array, z_var: Array
) -> tuple[Array, Array]:
    """:func:`update_belief` on estimates ``x[R, 3]`` and covariances ``P[R, 3, 3]``."""
    range2, k = range_terms(sensing)
    col = lambda v: np.broadcast_to(np.asarray(v, dtype=float), (x.shape[0],))[:, None]  # noqa: E731
    b = update_belief(sensing.positions, Belief.from_arrays(x, P), z, heard, col(range2), col(k), col(z_mean), z_var)
    return b.pose(), b.covariance()
