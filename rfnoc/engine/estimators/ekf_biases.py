"""The EKF with per-sensor bias states (``estimator.shadowing: gauss_markov`` and/or ``estimator.offsets:
estimate``; the model of :mod:`rfnoc.core.biases`), compiled: the pose augmented with the biases of
the sensors in reach, one Gaussian over both.

A reading is z_j = P_j(D) + b_j + v_j, b_j the sum of the sensor's components (correlated shadowing,
constant offset); the state's layout and its slots are :mod:`.bias_slots`'.

Update: the heard readings one by one (scalar Kalman updates, exact for the batch when all are
linearised at the prior mean, which they are: :func:`_rows`, with the mean's second-order terms, and
by the UKF's regression for sensors within :data:`NEAR` position std of the mean, where the mean bends
too much for that; :mod:`.ukf_biases` makes every row by the regression), the NIS the sum of their squared standardised
innovations (the batch's nu' S^-1 nu). Predict: the pose through the exact arc as the EKF; each
shadowing component scaled by ρ = exp(-Δs / d_c) over the commanded path Δs = |v| dt, its variance
topped back up by (1 - ρ²) σ_m². Negative information: a miss of sensor j says its reading fell
below the sensitivity, y = P_j(D) + b_j + v < s; the belief is conditioned on that through the
probit moments of y (:func:`.gaussian.probit_moments`), with the bias's current belief, gated and
floored as the EKF's; a sensor without a slot whose miss is news (its prior gated in) gets one first.
"""

from __future__ import annotations

import math

import numpy as np

from .. import sensing
from ..jit import jit, step
from ..motion import arc_with_jacobians, wrap_angle
from . import ukf
from .bias_slots import (
    biases_across,
    biases_along,
    component_variance,
    dims,
    give_slots,
    heard_now,
    init,
    keep,
    pose,
    size,
    slot_of,
    summary,
)
from .gaussian import GATE, VARIANCE_FLOOR, probit_moments

__all__ = ["init", "predict", "size", "summary", "update"]

NEAR = 4.0  # position std within which a sensor's reading is linearised by regression (:func:`_rows`)


@step
def _condition(b, n, m, p, g0, g1, base, C, shift, shrink, ph):
    """Condition the belief (its first m entries in use) on a scalar y = g' x, g = (g0, g1, 0) on the pose
    and 1 on the C components from ``base``: y's mean moves by ``shift``, its variance s2 shrinks by
    ``shrink``."""
    for i in range(m):
        v = g0 * b[p + i * n] + g1 * b[p + i * n + 1]
        for c in range(C):
            v += b[p + i * n + base + c]
        ph[i] = v
    s2 = g0 * ph[0] + g1 * ph[1]
    for c in range(C):
        s2 += ph[base + c]
    if not s2 > 0.0:
        return
    k, f = shift / s2, shrink / (s2 * s2)
    for i in range(m):
        b[i] += ph[i] * k
    b[2] = wrap_angle(b[2])
    for i in range(m):
        for c in range(m):
            b[p + i * n + c] -= f * ph[i] * ph[c]


@jit
def inverse(g):
    """P_pp⁻¹ of the Gaussian layout's covariance (3 x 3)."""
    P = np.empty((3, 3))
    P[0, 0], P[0, 1], P[0, 2], P[1, 1], P[1, 2], P[2, 2] = g[3], g[4], g[5], g[6], g[7], g[8]
    P[1, 0], P[2, 0], P[2, 1] = g[4], g[5], g[7]
    return np.linalg.inv(P)


@jit
def regression(b, f, j, X, g, Pinv, w):
    """Sensor j's reading as the statistical linear regression of its mean on the pose's sigma points X
    (:mod:`.ukf_biases`), into the row at ``w``: ẑ = Σ W_m h(X_i), row P_pp⁻¹ Σ W_c (X_i - x̂)(h(X_i) - ẑ),
    and the variance the regression leaves."""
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
    b[w], b[w + 1], b[w + 2], b[w + 3] = row[0], row[1], row[2], zhat
    b[w + 4] = max(szz - (row[0] * c[0] + row[1] * c[1] + row[2] * c[2]), 0.0)


@jit
def regressions(b, est, f, heard_ids, count, near):
    """The rows of the heard readings by :func:`regression` (``near``: only those of sensors within
    :data:`NEAR` position std of the mean). False when the pose has no sigma points (rows NaN)."""
    S, K, C, n, p, slot, since, smap, used, scratch = dims(est)
    rows = scratch + 3 * n + n * n
    g = pose(b, est)
    b[scratch], b[scratch + 1], b[scratch + 2] = g[0], g[1], g[2]  # where the rows are made
    X = np.empty((ukf.POINTS, 3))
    if not ukf.sigma_points(g, X):
        for a in range(count):
            b[rows + 5 * a : rows + 5 * a + 5] = np.nan
        return
    Pinv = inverse(g)
    reach = NEAR * NEAR * (g[3] + g[6])
    for a in range(count):
        j = heard_ids[a]
        dx, dy = g[0] - f.sx[j], g[1] - f.sy[j]
        if near and dx * dx + dy * dy > reach:
            continue
        regression(b, f, j, X, g, Pinv, rows + 5 * a)


@jit
def _rows(b, est, f, heard_ids, count):
    """Each heard reading linearised at the belief's mean, into the scratch's rows (:func:`readings`):
    its gradient in the pose (g0, g1, 0), its predicted reading and, from the mean's second-order terms
    (a Gaussian second-order filter, all with this P, as a batch), the variance it adds: the Hessian
    c I + 2 c' d d' (c' = dc / d d2) gives the predicted reading 1/2 tr(H P) more and its variance
    1/2 tr(H P H P) more. Where the sensor is within :data:`NEAR` position std of the mean the mean
    bends too much within the belief for that (the belief would settle on one side of the ring of
    likely positions around it): those readings are linearised by :func:`regression` instead."""
    S, K, C, n, p, slot, since, smap, used, scratch = dims(est)
    rows = scratch + 3 * n + n * n
    b[scratch], b[scratch + 1], b[scratch + 2] = b[0], b[1], b[2]  # where the rows are made
    q00, q01, q11 = b[p], b[p + 1], b[p + n + 1]
    reach = NEAR * NEAR * (q00 + q11)
    near = False
    for a in range(count):
        j = heard_ids[a]
        dx, dy = b[0] - f.sx[j], b[1] - f.sy[j]
        d2 = dx * dx + dy * dy
        near = near or d2 <= reach
        c_ = sensing.slope(f, j, d2)
        c2 = 2.0 * sensing.slope_derivative(f, j, d2)
        h00, h01, h11 = c_ + c2 * dx * dx, c2 * dx * dy, c_ + c2 * dy * dy
        a00, a01 = h00 * q00 + h01 * q01, h00 * q01 + h01 * q11  # H P
        a10, a11 = h01 * q00 + h11 * q01, h01 * q01 + h11 * q11
        w = rows + 5 * a
        b[w], b[w + 1], b[w + 2] = c_ * dx, c_ * dy, 0.0
        b[w + 3] = sensing.mean(f, j, d2) + 0.5 * (a00 + a11)
        b[w + 4] = 0.5 * (a00 * a00 + 2.0 * a01 * a10 + a11 * a11)
    if near:
        regressions(b, est, f, heard_ids, count, True)


@step
def readings(b, est, z, heard_ids, count, z_mean):
    """The sequential update (module docstring) with the rows in the scratch: reading a is h_a + g_a'
    (q - q0) + 1'b_j + v, v of variance r + extra_a, q0 the pose on entry (where the rows were made).
    Returns the NIS (NaN when nothing is heard)."""
    S, K, C, n, p, slot, since, smap, used, scratch = dims(est)
    r = est[4][5]
    rows = scratch + 3 * n + n * n
    m = 3 + int(b[used]) * C
    x0, ph = b[scratch : scratch + n], b[scratch + n : scratch + 2 * n]  # x0: where the rows were made
    nis = 0.0
    for a in range(count):
        j = heard_ids[a]
        if b[smap + j] < 0.0:
            continue  # (more sensors heard at once than there are slots)
        base = 3 + int(b[smap + j]) * C
        w = rows + 5 * a
        g0, g1, g2 = b[w], b[w + 1], b[w + 2]
        nu = z[j] - z_mean - b[w + 3] - g0 * (b[0] - x0[0]) - g1 * (b[1] - x0[1]) - g2 * wrap_angle(b[2] - x0[2])
        for c in range(C):
            nu -= b[base + c]
        for i in range(m):
            v = g0 * b[p + i * n] + g1 * b[p + i * n + 1] + g2 * b[p + i * n + 2]
            for c in range(C):
                v += b[p + i * n + base + c]
            ph[i] = v
        s = g0 * ph[0] + g1 * ph[1] + g2 * ph[2] + r + b[w + 4]
        for c in range(C):
            s += ph[base + c]
        nis += nu * nu / s
        k = nu / s
        for i in range(m):
            b[i] += ph[i] * k
        b[2] = wrap_angle(b[2])
        inv = 1.0 / s
        for i in range(m):
            for c in range(i, m):
                v = b[p + i * n + c] - ph[i] * ph[c] * inv
                b[p + i * n + c] = v
                b[p + c * n + i] = v
    return nis if count > 0 else np.nan


@step
def misses(b, est, f, heard):
    """Negative information: condition on every sensor not heard (module docstring)."""
    S, K, C, n, p, slot, since, smap, used, scratch = dims(est)
    level, loss = sensing.threshold(f)
    e = math.sqrt(est[4][5])
    m = 3 + int(b[used]) * C
    ph = b[scratch + n : scratch + 2 * n]
    prior = 0.0
    for c in range(C):
        prior += component_variance(est, c)
    for j in range(S):
        if heard[j]:
            continue
        dx, dy = b[0] - f.sx[j], b[1] - f.sy[j]
        d2 = dx * dx + dy * dy
        c_ = sensing.slope(f, j, d2)
        g0, g1 = c_ * dx, c_ * dy
        mu = sensing.mean(f, j, d2)
        s2 = g0 * (b[p] * g0 + b[p + 1] * g1) + g1 * (b[p + n] * g0 + b[p + n + 1] * g1)
        s = int(b[smap + j])
        if s < 0:  # its bias is its prior: is the miss news?
            if not s2 + prior > 0.0 or (level - mu) > GATE * math.sqrt(s2 + prior + e * e):
                continue
            # a state for it, so that the miss is remembered (a sensor missed step after step is one
            # bias that is low, not as many independent pieces of evidence)
            s = slot_of(b, est, j)
            m = 3 + int(b[used]) * C
        base = 3 + s * C
        for c in range(C):
            mu += b[base + c]
            s2 += 2.0 * (g0 * b[p + base + c] + g1 * b[p + n + base + c])
            for c2 in range(C):
                s2 += b[p + (base + c) * n + base + c2]
        if not s2 > 0.0 or (level - mu) > GATE * math.sqrt(s2 + e * e):
            continue  # a miss is what the belief expects there
        # y' = -y, heard when y' <= -level: the not-heard side of probit_moments' edge
        mm, v = probit_moments(-mu, s2, -level, e, 1.0, loss)
        v = max(v, VARIANCE_FLOOR * s2)
        _condition(b, n, m, p, g0, g1, base, C, -(mm + mu), s2 - v, ph)


@jit
def update(b, st, f, z, heard, heard_ids, count, z_mean, z_var, est):
    """The seam's update (:mod:`rfnoc.engine.estimators`): slots for the sensors heard, the misses
    (with negative information), the readings; NIS against the prior."""
    give_slots(b, est, heard_ids, count)
    if est[0]:
        keep(b, est, False)
    _rows(b, est, f, heard_ids, count)
    nis = readings(b, est, z, heard_ids, count, z_mean)  # against the prior
    if est[0]:
        keep(b, est, True)
        misses(b, est, f, heard)
        _rows(b, est, f, heard_ids, count)
        readings(b, est, z, heard_ids, count, z_mean)
    heard_now(b, est, heard_ids, count)
    return nis, np.nan


@step
def predict(b, st, r, l, uR, uL, dt, a_kind, a_mean, a_scale, q, est):  # noqa: E741
    """The pose as the EKF's predict, the biases decorrelated over the commanded path (module docstring)."""
    S, K, C, n, p, slot, since, smap, used, scratch = dims(est)
    wR, wL = uR + a_mean, uL + a_mean
    x, y, th, a02, a12, bxR, byR, bxL, byL, bt = arc_with_jacobians(r, l, b[0], b[1], b[2], wR, wL, dt)
    biases_across(b, est, (1.0, 0.0, a02, 0.0, 1.0, a12, 0.0, 0.0, 1.0))
    p00, p01, p02, p11, p12, p22 = b[p], b[p + 1], b[p + 2], b[p + n + 1], b[p + n + 2], b[p + 2 * n + 2]
    b[0], b[1], b[2] = x, y, th
    b[p] = p00 + 2.0 * a02 * p02 + a02 * a02 * p22 + q * (bxR * bxR + bxL * bxL)
    b[p + 1] = b[p + n] = p01 + a02 * p12 + a12 * p02 + a02 * a12 * p22 + q * (bxR * byR + bxL * byL)
    b[p + 2] = b[p + 2 * n] = p02 + a02 * p22 + q * bt * (bxR - bxL)
    b[p + n + 1] = p11 + 2.0 * a12 * p12 + a12 * a12 * p22 + q * (byR * byR + byL * byL)
    b[p + n + 2] = b[p + 2 * n + 1] = p12 + a12 * p22 + q * bt * (byR - byL)
    b[p + 2 * n + 2] = p22 + q * 2.0 * bt * bt
    biases_along(b, est, abs(0.5 * r * (wR + wL)) * dt)
