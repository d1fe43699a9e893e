"""What the Gaussian filters for a tag with a constant-velocity model share (``estimator.motion:
constant_velocity``, :mod:`.ekf_cv`, :mod:`.ukf_cv`): the state, the velocity's update, the predict.

State ``b``: the pose belief in :mod:`.gaussian`'s layout (its heading uncorrelated with the rest and
never moved: not observed), then the velocity's mean (vx, vy), its cross-covariance with the position
P_vp (rows v, columns p), its covariance P_vv (upper triangle), then the position's prior kept for
the update. The readings depend on the position alone, so any Gaussian update of the position (the
EKF's, the UKF's, negative information) is the joint one with the velocity carried by its
regression on the position, A = P_vp P_pp⁻¹ (prior): m_v += A Δm_p, P_vp ← A P_pp', P_vv -= A (P_pp -
P_pp') Aᵀ (exact for the EKF's gain; for the UKF it is the joint UKF's with the sigma points of a
Cholesky factor taken position first).

Predict: white acceleration of spectral density q = ``estimator.motion_std``² (the seam's wheel noise
variance carries it) over dt, per axis p ← p + v dt, Q = q [dt³/3, dt²/2; dt²/2, dt]."""

from __future__ import annotations

import numpy as np

from ..jit import step
from . import gaussian
from .gaussian import summary

__all__ = ["init", "predict", "size", "summary"]

INITIAL_SPEED_STD = 1.0  # m/s: the velocity's prior per axis (a walking person's speed)
V, VP, VV, KEPT = 9, 11, 15, 18  # offsets: velocity mean, P_vp (row-major 2 x 2), P_vv (00, 01, 11), kept prior


@step
def size(est) -> int:
    return KEPT + 5


@step
def init(b: np.ndarray, x0: np.ndarray, P0: np.ndarray, st: np.ndarray, est) -> None:
    b[:] = 0.0
    gaussian.init(b, x0, P0, st, est)
    b[VV] = b[VV + 2] = INITIAL_SPEED_STD**2


@step
def keep(b: np.ndarray) -> None:
    """The position's prior mean and covariance, for :func:`carry`."""
    b[KEPT], b[KEPT + 1], b[KEPT + 2], b[KEPT + 3], b[KEPT + 4] = b[0], b[1], b[3], b[4], b[6]


@step
def carry(b: np.ndarray) -> None:
    """The velocity's update from the position's (module docstring)."""
    m0, m1, q00, q01, q11 = b[KEPT], b[KEPT + 1], b[KEPT + 2], b[KEPT + 3], b[KEPT + 4]
    det = q00 * q11 - q01 * q01
    if not det > 0.0:
        return
    i00, i01, i11 = q11 / det, -q01 / det, q00 / det  # P_pp^-1 (prior)
    c00, c01, c10, c11 = b[VP], b[VP + 1], b[VP + 2], b[VP + 3]
    a00, a01 = c00 * i00 + c01 * i01, c00 * i01 + c01 * i11  # A = P_vp P_pp^-1
    a10, a11 = c10 * i00 + c11 * i01, c10 * i01 + c11 * i11
    d0, d1 = b[0] - m0, b[1] - m1
    b[V] += a00 * d0 + a01 * d1
    b[V + 1] += a10 * d0 + a11 * d1
    p00, p01, p11 = b[3], b[4], b[6]  # P_pp (posterior)
    b[VP], b[VP + 1] = a00 * p00 + a01 * p01, a00 * p01 + a01 * p11
    b[VP + 2], b[VP + 3] = a10 * p00 + a11 * p01, a10 * p01 + a11 * p11
    e00, e01, e11 = q00 - p00, q01 - p01, q11 - p11  # what the update took from P_pp
    b[VV] -= a00 * (e00 * a00 + e01 * a01) + a01 * (e01 * a00 + e11 * a01)
    b[VV + 1] -= a00 * (e00 * a10 + e01 * a11) + a01 * (e01 * a10 + e11 * a11)
    b[VV + 2] -= a10 * (e00 * a10 + e01 * a11) + a11 * (e01 * a10 + e11 * a11)


@step
def predict(b, st, r, l, uR, uL, dt, a_kind, a_mean, a_scale, q, est):  # noqa: E741
    """The seam's predict: the constant-velocity model over ``dt`` (module docstring; inputs not used)."""
    c00, c01, c10, c11 = b[VP], b[VP + 1], b[VP + 2], b[VP + 3]
    v00, v01, v11 = b[VV], b[VV + 1], b[VV + 2]
    qpp, qpv, qvv = q * dt**3 / 3.0, q * dt**2 / 2.0, q * dt
    b[0] += b[V] * dt
    b[1] += b[V + 1] * dt
    # P_pp + dt (P_pv + P_vp) + dt^2 P_vv + Q_pp; P_pv[i, j] = P_vp[j, i]
    b[3] += 2.0 * dt * c00 + dt * dt * v00 + qpp
    b[4] += dt * (c10 + c01) + dt * dt * v01
    b[6] += 2.0 * dt * c11 + dt * dt * v11 + qpp
    b[VP] = c00 + dt * v00 + qpv
    b[VP + 1] = c01 + dt * v01
    b[VP + 2] = c10 + dt * v01
    b[VP + 3] = c11 + dt * v11 + qpv
    b[VV] = v00 + qvv
    b[VV + 2] = v11 + qvv
