"""The unscented Kalman filter, compiled, on the layout of :mod:`.gaussian`.

Scaled unscented transform (alpha = 1, beta = 2, kappa = 0, so lambda = 0): 2n + 1 = 7 sigma
points x and x +- sqrt(3) L e_i (L L' = P), mean weights 0 and 1/6, covariance weights 2 and 1/6.
The update pushes the sigma points through the sensing model's mean reading of each heard sensor;
the predict pushes them through the exact arc, with the wheel noise added as q B B' (B the
Jacobian in the wheel speeds at the mean). Heading residuals are wrapped.
"""

from __future__ import annotations

import math

import numpy as np

from .. import linalg, sensing
from ..jit import jit
from ..motion import arc, arc_with_jacobians, wrap_angle
from ..sensing import Field
from .gaussian import init, negative_information, size, summary

__all__ = ["init", "predict", "size", "summary", "update"]

POINTS = 7
SPREAD = math.sqrt(3.0)  # sqrt(n + lambda)
W_MEAN = (0.0, 1 / 6, 1 / 6, 1 / 6, 1 / 6, 1 / 6, 1 / 6)
W_COV = (2.0, 1 / 6, 1 / 6, 1 / 6, 1 / 6, 1 / 6, 1 / 6)


@jit
def sigma_points(b: np.ndarray, X: np.ndarray) -> bool:
    """X[7, 3]: the sigma points of the belief; False if P is not positive definite."""
    A = np.empty((3, 3))
    A[0, 0], A[1, 0], A[2, 0], A[1, 1], A[2, 1], A[2, 2] = b[3], b[4], b[5], b[6], b[7], b[8]
    if not linalg.cholesky(A, 3):
        return False
    for d in range(3):
        X[0, d] = b[d]
    for i in range(3):
        for d in range(3):
            s = SPREAD * A[d, i] if d >= i else 0.0
            X[1 + i, d] = b[d] + s
            X[4 + i, d] = b[d] - s
    return True


@jit
def correct(b: np.ndarray, X: np.ndarray, Z: np.ndarray, target: np.ndarray, count: int, var: float) -> float:
    """The Kalman update from sigma points X[7, 3] and their predicted readings Z[7, count], given
    the readings ``target[:count]`` (their noise mean removed) of variance ``var`` each; returns the NIS."""
    zhat = np.zeros(count)
    for i in range(POINTS):
        for a in range(count):
            zhat[a] += W_MEAN[i] * Z[i, a]
    S = np.zeros((count, count))
    Y = np.zeros((3, count))  # P_xz' rows, solved in place below
    for i in range(POINTS):
        dx = (X[i, 0] - b[0], X[i, 1] - b[1], wrap_angle(X[i, 2] - b[2]))
        for a in range(count):
            da = Z[i, a] - zhat[a]
            for c in range(a + 1):
                S[a, c] += W_COV[i] * da * (Z[i, c] - zhat[c])
            for d in range(3):
                Y[d, a] += W_COV[i] * dx[d] * da
    for a in range(count):
        S[a, a] += var
    if not linalg.cholesky(S, count):
        for d in range(9):
            b[d] = np.nan
        return np.nan
    nu = np.empty(count)
    for a in range(count):
        nu[a] = target[a] - zhat[a]
    linalg.forward_solve(S, nu, count)
    for d in range(3):
        linalg.forward_solve(S, Y[d], count)  # rows of L^-1 P_zx
    nis = 0.0
    for a in range(count):
        nis += nu[a] * nu[a]
    upper = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))
    for d in range(3):
        step = 0.0
        for a in range(count):
            step += Y[d, a] * nu[a]
        b[d] += step
    b[2] = wrap_angle(b[2])
    for e in range(6):
        r, c = upper[e]
        s = 0.0
        for a in range(count):
            s += Y[r, a] * Y[c, a]
        b[3 + e] -= s
    return nis


@jit
def update(b, st, f, z, heard, heard_ids, count, z_mean, z_var, est):
    """The seam's update (:mod:`rfnoc.engine.estimators`); negative information as in :func:`.ekf.update`."""
    if not est[0]:
        return readings_update(b, f, z, heard_ids, count, z_mean, z_var), np.nan
    nis = readings_update(b.copy(), f, z, heard_ids, count, z_mean, z_var) if count > 0 else np.nan
    negative_information(b, f, heard)
    readings_update(b, f, z, heard_ids, count, z_mean, z_var)
    return nis, np.nan


@jit
def predict(b, st, r, l, uR, uL, dt, a_kind, a_mean, a_scale, q, est):  # noqa: E741
    """The seam's predict: the commanded input plus the wheel noise's mean, its variance q."""
    propagate(b, r, l, uR + a_mean, uL + a_mean, dt, q)


@jit
def readings_update(b: np.ndarray, f: Field, z: np.ndarray, heard_ids: np.ndarray, count: int, z_mean: float,
                    z_var: float) -> float:  # fmt: skip
    """Update with the readings of the heard sensors; NaN (and no change) when nothing is heard."""
    if count == 0:
        return np.nan
    X = np.empty((POINTS, 3))
    if not sigma_points(b, X):
        for d in range(9):
            b[d] = np.nan
        return np.nan
    Z = np.empty((POINTS, count))
    target = np.empty(count)
    for a in range(count):
        j = heard_ids[a]
        target[a] = z[j] - z_mean
        for i in range(POINTS):
            dx, dy = X[i, 0] - f.sx[j], X[i, 1] - f.sy[j]
            Z[i, a] = sensing.mean(f, j, dx * dx + dy * dy)
    return correct(b, X, Z, target, count, z_var)


@jit
def propagate(b: np.ndarray, r: float, l: float, uR: float, uL: float, dt: float, q: float) -> None:  # noqa: E741
    X = np.empty((POINTS, 3))
    if not sigma_points(b, X):
        for d in range(9):
            b[d] = np.nan
        return
    _, _, _, _, _, bxR, byR, bxL, byL, bt = arc_with_jacobians(r, l, b[0], b[1], b[2], uR, uL, dt)
    for i in range(POINTS):
        X[i, 0], X[i, 1], X[i, 2] = arc(r, l, X[i, 0], X[i, 1], X[i, 2], uR, uL, dt)
    m0 = m1 = m2 = 0.0
    for i in range(POINTS):
        m0 += W_MEAN[i] * X[i, 0]
        m1 += W_MEAN[i] * X[i, 1]
        m2 += W_MEAN[i] * wrap_angle(X[i, 2] - X[0, 2])
    m2 = wrap_angle(X[0, 2] + m2)
    p = np.zeros(6)
    for i in range(POINTS):
        d0, d1, d2 = X[i, 0] - m0, X[i, 1] - m1, wrap_angle(X[i, 2] - m2)
        p[0] += W_COV[i] * d0 * d0
        p[1] += W_COV[i] * d0 * d1
        p[2] += W_COV[i] * d0 * d2
        p[3] += W_COV[i] * d1 * d1
        p[4] += W_COV[i] * d1 * d2
        p[5] += W_COV[i] * d2 * d2
    b[0], b[1], b[2] = m0, m1, m2
    b[3] = p[0] + q * (bxR * bxR + bxL * bxL)
    b[4] = p[1] + q * (bxR * byR + bxL * byL)
    b[5] = p[2] + q * bt * (bxR - bxL)
    b[6] = p[3] + q * (byR * byR + byL * byL)
    b[7] = p[4] + q * bt * (byR - byL)
    b[8] = p[5] + q * 2.0 * bt * bt
