"""The posterior Cramer-Rao bound of the pose from the readings (Tichavsky, Muravchik & Nehorai 1998).

Information recursion in the form that needs no inverse of the process noise, which is of rank 2
(the two wheels drive three pose components):

    J_0 = P(0)^-1 + E[J_z(q_0)],    J_{k+1} = (Q_k + F_k J_k^-1 F_k')^-1 + E[J_z(q_{k+1})],

F_k the motion Jacobian and Q_k = var_u B_k B_k' the wheel noise through the input Jacobian, both
along the nominal; J_z(q) = sum_j P_d(d_j) grad rho_j grad rho_j' / var_z (position block), the
expected Fisher information of the readings. E[J_z] is J_z along the nominal, or its average over
runs' truths (Monte Carlo). The bound is on readings only: the heard indicator is not a regular
likelihood (its support moves with the pose), so an estimator that uses the heard set can beat it.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..core.model import Model
from .kinematics import motion_jacobians
from .nominal import Nominal
from .sensing import detection_probability, range_terms, rho_slope

Array = NDArray[np.float64]


def bound(P0: Array, F: Array, Q: Array, Jz: Array) -> Array:
    """The bound ``[N+1, 3, 3]`` (covariance form, J_k^-1) from P0, F and Q ``[N, 3, 3]``, Jz ``[N+1, 3, 3]``."""
    out = np.empty_like(Jz)
    J = np.linalg.inv(P0) + Jz[0]
    out[0] = np.linalg.inv(J)
    for k in range(F.shape[0]):
        J = np.linalg.inv(Q[k] + F[k] @ out[k] @ F[k].T) + Jz[k + 1]
        out[k + 1] = np.linalg.inv(J)
    return out


def readings_information(model: Model, poses: Array) -> Array:
    """E[J_z] at poses ``[K, 3]``: ``[K, 3, 3]`` with only the position block non-zero."""
    s = model.sensing
    delta = poses[:, None, :2] - s.positions
    d2 = np.sum(delta**2, axis=-1)
    if s.path_loss is not None:  # log_distance: its slope and P_d, the shadowing (and rounding) as noise
        pl = s.path_loss
        c = pl.slope(d2)
        w = pl.detection_probability(d2) * c * c / pl.reading_variance()
    else:
        range2, k = range_terms(s)
        c = rho_slope(d2, range2, k)
        w = detection_probability(model.detection, d2, s.range) * c * c / model.measurement_noise.variance(1)
    J = np.zeros((poses.shape[0], 3, 3))
    J[:, :2, :2] = np.einsum("ks,ksi,ksj->kij", w, delta, delta)
    return J


def from_information(model: Model, nominal: Nominal, P0: Array, info: Array) -> Array:
    """The bound with E[J_z] given as its position block ``[N+1, 3]`` (xx, xy, yy), F and Q along the nominal."""
    a = model.actuator_noise
    u = nominal.u + np.asarray(a.mean)
    F, B = motion_jacobians(model.robot, nominal.pose[:-1], u, model.dt)
    Q = float(a.variance(2)) * B @ np.swapaxes(B, -1, -2)
    Jz = np.zeros((info.shape[0], 3, 3))
    Jz[:, 0, 0], Jz[:, 0, 1], Jz[:, 1, 0], Jz[:, 1, 1] = info[:, 0], info[:, 1], info[:, 1], info[:, 2]
    return bound(P0, F, Q, Jz)


def along_nominal(model: Model, nominal: Nominal, P0: Array) -> Array:
    """The bound with E[J_z] taken along the nominal poses."""
    J = readings_information(model, nominal.pose)
    return from_information(model, nominal, P0, np.stack([J[:, 0, 0], J[:, 0, 1], J[:, 1, 1]], axis=-1))


def position_rms(B: Array) -> Array:
    """sqrt(trace of the position block) of bounds ``[..., 3, 3]``: the bound on the position RMSE."""
    return np.sqrt(B[..., 0, 0] + B[..., 1, 1])
