"""The posterior Cramer-Rao bound of the pose from the readings (Tichavsky, Muravchik & Nehorai 1998).

Information recursion in the form that needs no inverse of the process noise, which is of rank 2
(the two wheels drive three pose components):

    J_0 = P(0)^-1 + E[J_z(q_0)],    J_{k+1} = (Q_k + F_k J_k^-1 F_k')^-1 + E[J_z(q_{k+1})],

F_k the motion Jacobian and Q_k = var_u B_k B_k' the wheel noise through the input Jacobian, both
along the nominal; J_z(q) = sum_j P_d(d_j) grad rho_j grad rho_j' / var_z (position block), the
expected Fisher information of the readings. E[J_z] is J_z along the nominal, or its average over
runs' truths (Monte Carlo). The bound is on readings only: the heard indicator is not a regular
likelihood (its support moves with the pose), so an estimator that uses the heard set can beat it.

:func:`with_biases` is the bound when each sensor's reading also carries an unknown bias that evolves
as :mod:`rfnoc.core.biases` says (the simulator's correlated shadowing and drawn offsets): the same
recursion on the pose augmented with every sensor's bias components, marginalised to the pose. It is
written in covariance form, P+ = P - P G' (G P G' + D)^-1 G P with D = diag(var / P_d), the information
form's (P^-1 + sum P_d g g' / var)^-1 by the matrix inversion lemma, so that a reading with no white
noise left (fully correlated shadowing, no rounding) is no singular information; P_d there is averaged
over the drawn offsets too (a sensor with a high offset is heard from farther).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..core.model import Model
from . import single_fix
from .biases import BiasModel, of_truth
from .kinematics import motion_jacobians
from .nominal import Nominal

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


def readings_information(model: Model, poses: Array, sensors: Array | None = None) -> Array:
    """E[J_z] at poses ``[K, 3]``: ``[K, 3, 3]`` with only the position block non-zero; ``sensors``
    ``[K, S]``: only those read at each pose (packets at their own times; default all)."""
    delta = poses[:, None, :2] - model.sensing.positions
    w = single_fix.readings_weight(model, np.sum(delta**2, axis=-1))[0]
    if sensors is not None:
        w = w * sensors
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


def random_walk(model: Model, positions: Array, dt: Array, P0: Array, motion_std: float,
                advertising: Array | None = None) -> Array:  # fmt: skip
    """The bound ``[N+1, 2, 2]`` on a tag's position along its path ``positions`` ``[N+1, 2]`` (steps
    ``dt`` ``[N]``) when it moves by a random walk (``estimator.motion: random_walk``): F = I, Q = σ_w² dt
    I, E[J_z] the readings' information at each position; P0 the position block of P(0). ``advertising``
    ``[N+1, S]``: which sensors send a packet at each sample (packets at their own times; default all)."""
    Jz = _position_information(model, positions, advertising)
    F = np.broadcast_to(np.eye(2), (positions.shape[0] - 1, 2, 2))
    Q = motion_std**2 * np.asarray(dt, dtype=float)[:, None, None] * np.eye(2)
    return bound(np.asarray(P0, dtype=float)[:2, :2], F, Q, Jz)


def constant_velocity(model: Model, positions: Array, dt: Array, P0: Array, motion_std: float,
                      advertising: Array | None = None) -> Array:  # fmt: skip
    """The bound ``[N+1, 4, 4]`` on a tag's (x, y, vx, vy) along its path when it moves at a constant
    velocity perturbed by a white acceleration of spectral density q = ``motion_std``² (``estimator.motion:
    constant_velocity``): per axis F = [1, dt; 0, 1], Q = q [dt³/3, dt²/2; dt²/2, dt]; P0 ``[4, 4]``."""
    dt = np.asarray(dt, dtype=float)
    N = dt.size
    F = np.tile(np.eye(4), (N, 1, 1))
    F[:, 0, 2] = F[:, 1, 3] = dt
    Q = np.zeros((N, 4, 4))
    q = motion_std**2
    for a in range(2):
        Q[:, a, a], Q[:, a, a + 2] = q * dt**3 / 3.0, q * dt**2 / 2.0
        Q[:, a + 2, a], Q[:, a + 2, a + 2] = q * dt**2 / 2.0, q * dt
    Jz = np.zeros((N + 1, 4, 4))
    Jz[:, :2, :2] = _position_information(model, positions, advertising)
    return bound(np.asarray(P0, dtype=float), F, Q, Jz)


def _position_information(model: Model, positions: Array, advertising: Array | None) -> Array:
    """E[J_z] ``[K, 2, 2]`` at positions ``[K, 2]``, of every sensor or, with ``advertising`` ``[K, S]``,
    of those sending a packet there (:func:`readings_information`)."""
    poses = np.column_stack([positions, np.zeros(positions.shape[0])])
    return readings_information(model, poses, advertising)[:, :2, :2]


def position_rms(B: Array) -> Array:
    """sqrt(trace of the position block) of bounds ``[..., 3, 3]``: the bound on the position RMSE."""
    return np.sqrt(B[..., 0, 0] + B[..., 1, 1])


def with_biases(model: Model, nominal: Nominal, P0: Array, biases: BiasModel | None = None) -> Array:
    """The bound ``[N+1, 3, 3]`` on the pose along the nominal when the readings' biases are unknown states
    (module docstring): ``biases`` their model, by default the simulator's (:func:`rfnoc.core.biases.of_truth`).
    A model without bias components gives :func:`along_nominal`."""
    pl = model.sensing.path_loss
    if pl is None:
        return along_nominal(model, nominal, P0)
    m = biases or of_truth(pl.shadowing_std, pl.correlation_distance, pl.offset_std, pl.quantization)
    pos, var = model.sensing.positions, np.asarray(m.components)
    S, C = pos.shape[0], var.size
    n = 3 + S * C
    a = model.actuator_noise
    u = nominal.u + np.asarray(a.mean)
    F3, B = motion_jacobians(model.robot, nominal.pose[:-1], u, model.dt)
    Q3 = float(a.variance(2)) * B @ np.swapaxes(B, -1, -2)
    paths = np.hypot(*np.diff(nominal.pose[:, :2], axis=0).T)
    bias_of = np.zeros((S, n))  # each sensor's bias: the sum of its components
    for c in range(C):
        bias_of[np.arange(S), 3 + np.arange(S) * C + c] = 1.0
    from scipy.special import ndtr

    spread = np.sqrt(pl.shadowing_std**2 + pl.offset_std**2)  # of a reading about its mean, drawn offset included
    P = np.zeros((n, n))
    P[:3, :3] = P0
    P[3:, 3:] = np.diag(np.tile(var, S))
    out = np.empty((nominal.pose.shape[0], 3, 3))
    for k in range(nominal.pose.shape[0]):
        if k > 0:
            rho, noise = m.transition(paths[k - 1])
            F, Q = np.eye(n), np.zeros((n, n))
            F[:3, :3], Q[:3, :3] = F3[k - 1], Q3[k - 1]
            F[3:, 3:], Q[3:, 3:] = np.diag(np.tile(rho, S)), np.diag(np.tile(noise, S))
            P = F @ P @ F.T + Q
        delta = nominal.pose[k, :2] - pos
        d2 = np.sum(delta * delta, axis=1)
        p_d = (1.0 - pl.packet_loss) * ndtr((pl.mean(d2) - pl.sensitivity) / spread)  # over the biases' prior too
        heard = p_d > 1e-12
        if heard.any():
            G = bias_of[heard].copy()
            G[:, :2] = pl.slope(d2)[heard, None] * delta[heard]
            PG = P @ G.T
            D = np.diag(m.white_var / p_d[heard])
            P = P - PG @ np.linalg.solve(G @ PG + D, PG.T)
            P = 0.5 * (P + P.T)
        out[k] = P[:3, :3]
    return out
