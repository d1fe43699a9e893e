"""The UKF with per-sensor bias states: :mod:`.ekf_biases` (its state and slots, :mod:`.bias_slots`; its
bias predict and negative information) with the UKF's linearisations in place of the Jacobians.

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

from ..jit import jit
from ..motion import arc, wrap_angle
from . import bias_slots, ekf_biases, ukf
from .bias_slots import init, size, summary

__all__ = ["init", "predict", "size", "summary", "update"]


@jit
def update(b, st, f, z, heard, heard_ids, count, z_mean, z_var, est):
    """The seam's update: :func:`.ekf_biases.update` with the statistical linearisation."""
    bias_slots.give_slots(b, est, heard_ids, count)
    if est[0]:
        bias_slots.keep(b, est, False)
    ekf_biases.regressions(b, est, f, heard_ids, count, False)
    nis = ekf_biases.readings(b, est, z, heard_ids, count, z_mean)  # against the prior
    if est[0]:
        bias_slots.keep(b, est, True)
        ekf_biases.misses(b, est, f, heard)
        ekf_biases.regressions(b, est, f, heard_ids, count, False)
        ekf_biases.readings(b, est, z, heard_ids, count, z_mean)
    bias_slots.heard_now(b, est, heard_ids, count)
    return nis, np.nan


@jit
def predict(b, st, r, l, uR, uL, dt, a_kind, a_mean, a_scale, q, est):  # noqa: E741
    """The pose's sigma points through the exact arc (plus the wheel noise as q B B'), the pose-bias
    covariances through their regression, the biases along the commanded path."""
    S, K, C, n, p, slot, since, smap, used, scratch = bias_slots.dims(est)
    wR, wL = uR + a_mean, uL + a_mean
    g = bias_slots.pose(b, est)
    X = np.empty((ukf.POINTS, 3))
    if not ukf.sigma_points(g, X):
        b[:3] = np.nan
        return
    Pinv = ekf_biases.inverse(g)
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
    bias_slots.biases_across(b, est, (A[0, 0], A[0, 1], A[0, 2], A[1, 0], A[1, 1], A[1, 2], A[2, 0], A[2, 1],
                                      A[2, 2]))  # fmt: skip
    b[0], b[1], b[2] = after[0], after[1], after[2]
    b[p], b[p + 1], b[p + 2], b[p + n + 1] = after[3], after[4], after[5], after[6]
    b[p + n + 2], b[p + 2 * n + 2] = after[7], after[8]
    b[p + n], b[p + 2 * n], b[p + 2 * n + 1] = after[4], after[5], after[7]
    bias_slots.biases_along(b, est, abs(0.5 * r * (wR + wL)) * dt)
