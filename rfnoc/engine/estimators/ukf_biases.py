"""The UKF with per-sensor bias states: :mod:`.ekf_biases` (its slots, state layout, bias predict and
negative information) with the UKF's linearisations in place of the Jacobians.

The biases enter the readings and the motion linearly, so only the pose needs sigma points (7, as
:mod:`.ukf`'s): the readings' pose part is replaced by its statistical linear regression on them (the
form in which the UKF is a Kalman filter, Särkkä 2013, ch. 5.6): for a heard sensor, predicted
reading ẑ = Σ W_m h(X_i), row g = P_pp⁻¹ Σ W_c (X_i - x̂)(h(X_i) - ẑ), and the variance the
regression leaves, Σ W_c (h(X_i) - ẑ)² - g'P_pp g, added to the reading's; the readings then update
the augmented Gaussian one by one as the EKF's do. The predict moves the pose's sigma points through
the exact arc (the UKF's propagate), and the pose-bias covariances through the regression of the
moved points on the old, A = P_{x+ x} P_pp⁻¹.
"""

from __future__ import annotations

import numpy as np

from .. import sensing
from ..jit import jit
from ..motion import arc, wrap_angle
from . import ekf_biases, ukf
from .ekf_biases import init, size, summary

__all__ = ["init", "predict", "size", "summary", "update"]


@jit
def _pose(b, est):
    """The pose's mean and covariance in the Gaussian layout (9), for the UKF's sigma points."""
    n = ekf_biases._dims(est)[3]
    g = np.empty(9)
    g[0], g[1], g[2] = b[0], b[1], b[2]
    g[3], g[4], g[5], g[6], g[7], g[8] = b[n], b[n + 1], b[n + 2], b[2 * n + 1], b[2 * n + 2], b[3 * n + 2]
    return g


@jit
def _inverse(g):
    """P_pp⁻¹ of the Gaussian layout's covariance (3 x 3)."""
    P = np.empty((3, 3))
    P[0, 0], P[0, 1], P[0, 2], P[1, 1], P[1, 2], P[2, 2] = g[3], g[4], g[5], g[6], g[7], g[8]
    P[1, 0], P[2, 0], P[2, 1] = g[4], g[5], g[7]
    return np.linalg.inv(P)


@jit
def _rows(b, est, f, heard_ids, count):
    """The heard readings' statistical linear regression on the pose's sigma points, into the rows
    (:func:`.ekf_biases.readings`)."""
    S, K, C, n, p, slot, since, smap, used, scratch = ekf_biases._dims(est)
    rows = scratch + 3 * n + n * n
    g = _pose(b, est)
    X = np.empty((ukf.POINTS, 3))
    if not ukf.sigma_points(g, X):
        for a in range(count):
            b[rows + 5 * a : rows + 5 * a + 5] = np.nan
        return
    Pinv = _inverse(g)
    for a in range(count):
        j = heard_ids[a]
        Z = np.empty(ukf.POINTS)
        zhat = 0.0
        for i in range(ukf.POINTS):
            dx, dy = X[i, 0] - f.sx[j], X[i, 1] - f.sy[j]
            Z[i] = sensing.mean(f, j, dx * dx + dy * dy)
            zhat += ukf.W_MEAN[i] * Z[i]
        c = np.zeros(3)
        szz = 0.0
        for i in range(ukf.POINTS):
            dz = Z[i] - zhat
            c[0] += ukf.W_COV[i] * (X[i, 0] - g[0]) * dz
            c[1] += ukf.W_COV[i] * (X[i, 1] - g[1]) * dz
            c[2] += ukf.W_COV[i] * wrap_angle(X[i, 2] - g[2]) * dz
            szz += ukf.W_COV[i] * dz * dz
        row = Pinv @ c
        w = rows + 5 * a
        b[w], b[w + 1], b[w + 2], b[w + 3] = row[0], row[1], row[2], zhat
        b[w + 4] = max(szz - (row[0] * c[0] + row[1] * c[1] + row[2] * c[2]), 0.0)


@jit
def update(b, st, f, z, heard, heard_ids, count, z_mean, z_var, est):
    """The seam's update: :func:`.ekf_biases.update` with the statistical linearisation."""
    ekf_biases.give_slots(b, est, heard_ids, count)
    if est[0]:
        ekf_biases.keep(b, est, False)
    _rows(b, est, f, heard_ids, count)
    nis = ekf_biases.readings(b, est, z, heard_ids, count, z_mean)  # against the prior
    if est[0]:
        ekf_biases.keep(b, est, True)
        ekf_biases.misses(b, est, f, heard)
        _rows(b, est, f, heard_ids, count)
        ekf_biases.readings(b, est, z, heard_ids, count, z_mean)
    ekf_biases.heard_now(b, est, heard_ids, count)
    return nis, np.nan


@jit
def predict(b, st, r, l, uR, uL, dt, a_kind, a_mean, a_scale, q, est):  # noqa: E741
    """The pose's sigma points through the exact arc (plus the wheel noise as q B B'), the pose-bias
    covariances through their regression, the biases along the commanded path."""
    S, K, C, n, p, slot, since, smap, used, scratch = ekf_biases._dims(est)
    wR, wL = uR + a_mean, uL + a_mean
    g = _pose(b, est)
    X = np.empty((ukf.POINTS, 3))
    if not ukf.sigma_points(g, X):
        b[:3] = np.nan
        return
    Pinv = _inverse(g)
    moved = np.empty((ukf.POINTS, 3))
    for i in range(ukf.POINTS):
        moved[i, 0], moved[i, 1], moved[i, 2] = arc(r, l, X[i, 0], X[i, 1], X[i, 2], wR, wL, dt)
    after = g.copy()
    ukf.propagate(after, r, l, wR, wL, dt, q)  # the same sigma points, the same arcs: the UKF's predict
    cross = np.zeros((3, 3))  # P_{x+ x}
    for i in range(ukf.POINTS):
        d1 = (moved[i, 0] - after[0], moved[i, 1] - after[1], wrap_angle(moved[i, 2] - after[2]))
        d0 = (X[i, 0] - g[0], X[i, 1] - g[1], wrap_angle(X[i, 2] - g[2]))
        for u in range(3):
            for v in range(3):
                cross[u, v] += ukf.W_COV[i] * d1[u] * d0[v]
    A = cross @ Pinv
    ekf_biases.biases_across(b, est, (A[0, 0], A[0, 1], A[0, 2], A[1, 0], A[1, 1], A[1, 2], A[2, 0], A[2, 1],
                                      A[2, 2]))  # fmt: skip
    b[0], b[1], b[2] = after[0], after[1], after[2]
    b[p], b[p + 1], b[p + 2], b[p + n + 1] = after[3], after[4], after[5], after[6]
    b[p + n + 2], b[p + 2 * n + 2] = after[7], after[8]
    b[p + n], b[p + 2 * n], b[p + 2 * n + 1] = after[4], after[5], after[7]
    ekf_biases.biases_along(b, est, abs(0.5 * r * (wR + wL)) * dt)
