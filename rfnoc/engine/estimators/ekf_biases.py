"""The EKF with per-sensor bias states (``estimator.shadowing: gauss_markov`` and/or ``estimator.offsets:
estimate``; the model of :mod:`rfnoc.core.biases`), compiled: the pose augmented with the biases of
the sensors in reach, one Gaussian over both.

A reading is z_j = P_j(D) + b_j + v_j, b_j the sum of the sensor's components (correlated shadowing,
constant offset). Bias states live in *slots*: a sensor gets one at its first reading (mean 0, the
components' stationary variances, uncorrelated with the rest), and a slot whose components are all
Gauss-Markov is given back once the path since its last reading exceeds :data:`FORGET` correlation
distances (its correlation with the rest is then e^-10 of what it was: dropping it is marginalising
it out). When every slot is taken, the one heard longest ago is dropped. So a step costs O(n²) in n = 3 + the slots in
use, bounded by the sensors heard recently, never by all sensors.

State ``b``: the mean (pose, then each slot's components), the covariance n_max x n_max (row-major,
the slots in use first), each slot's sensor and path since its last reading, each sensor's slot (-1:
none), the slots in use, then scratch. ``est[4]`` = (sensors, slots, shadowing variance, correlation
distance, offset variance, white variance).

Update: the heard readings one by one (scalar Kalman updates, exact for the batch when all are
linearised at the prior mean, which they are: :func:`_rows`, with the mean's second-order terms;
:mod:`.ukf_biases` makes the rows by the UKF's regression instead), the NIS the sum of their squared standardised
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
from ..jit import step
from ..motion import arc_with_jacobians, wrap_angle
from .gaussian import GATE, VARIANCE_FLOOR, probit_moments

__all__ = ["init", "predict", "size", "summary", "update"]

FORGET = 10.0  # correlation distances of path after which a shadowing-only slot is given back (e^-10)


@step
def _dims(est):
    """(S, K, C, n_max) and the offsets of the covariance, slot sensor, since, map, used, scratch."""
    S, K = est[4][0], est[4][1]
    C = components(est)
    n = 3 + K * C
    p = n
    slot = p + n * n
    since = slot + K
    smap = since + K
    used = smap + S
    scratch = used + 1
    return S, K, C, n, p, slot, since, smap, used, scratch


@step
def size(est) -> int:
    S, K, C, n, p, slot, since, smap, used, scratch = _dims(est)
    return scratch + 3 * n + n * n + 5 * S + 1  # scratch: x0, ph, a kept mean and covariance, rows; n_max


@step
def init(b: np.ndarray, x0: np.ndarray, P0: np.ndarray, st: np.ndarray, est) -> None:
    S, K, C, n, p, slot, since, smap, used, scratch = _dims(est)
    b[:] = 0.0
    for i in range(3):
        b[i] = x0[i]
        for c in range(3):
            b[p + i * n + c] = P0[i, c]
    for j in range(S):
        b[smap + j] = -1.0
    b[b.shape[0] - 1] = n


@step
def summary(b: np.ndarray, out: np.ndarray) -> None:
    """Pose mean and its covariance's upper triangle (the biases stay inside)."""
    n = int(b[b.shape[0] - 1])  # n_max (summary has no est), which is also the covariance's offset
    out[0], out[1], out[2] = b[0], b[1], b[2]
    out[3], out[4], out[5] = b[n], b[n + 1], b[n + 2]
    out[6], out[7], out[8] = b[2 * n + 1], b[2 * n + 2], b[3 * n + 2]


@step
def components(est):
    """How many bias components each sensor has: the shadowing's (first), the offset's."""
    _, _, m_var, _, o_var, _ = est[4]
    return (1 if m_var > 0.0 else 0) + (1 if o_var > 0.0 else 0)


@step
def component_variance(est, c):
    """Component c's stationary variance (the shadowing's first, if it has one)."""
    _, _, m_var, _, o_var, _ = est[4]
    return m_var if (c == 0 and m_var > 0.0) else o_var


@step
def _drop(b, est, s):
    """Give slot s back: marginalise its components out (the last slot in use moves into its place)."""
    S, K, C, n, p, slot, since, smap, used, scratch = _dims(est)
    last = int(b[used]) - 1
    b[smap + int(b[slot + s])] = -1.0
    if s != last:
        for c in range(C):
            a, z = 3 + s * C + c, 3 + last * C + c
            b[a] = b[z]
            for i in range(n):
                b[p + a * n + i] = b[p + z * n + i]
            for i in range(n):
                b[p + i * n + a] = b[p + i * n + z]
            b[p + a * n + a] = b[p + z * n + z]
        b[slot + s], b[since + s] = b[slot + last], b[since + last]
        b[smap + int(b[slot + s])] = s
    for c in range(C):
        z = 3 + last * C + c
        b[z] = 0.0
        for i in range(n):
            b[p + z * n + i] = 0.0
            b[p + i * n + z] = 0.0
    b[used] = last


@step
def _slot_of(b, est, j):
    """Sensor j's slot, given one (its prior: mean 0, the stationary variances) if it has none."""
    S, K, C, n, p, slot, since, smap, used, scratch = _dims(est)
    s = int(b[smap + j])
    if s >= 0:
        return s
    if int(b[used]) == K:  # full: drop the slot heard longest ago
        oldest = 0
        for t in range(K):
            if b[since + t] > b[since + oldest]:
                oldest = t
        _drop(b, est, oldest)
    s = int(b[used])
    b[used] = s + 1
    b[slot + s], b[since + s], b[smap + j] = j, 0.0, s
    for c in range(C):
        a = 3 + s * C + c
        b[a] = 0.0
        b[p + a * n + a] = component_variance(est, c)
    return s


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


@step
def _rows(b, est, f, heard_ids, count):
    """Each heard reading linearised at the belief's mean, into the scratch's rows (:func:`readings`):
    its gradient in the pose (g0, g1, 0), its predicted reading and, from the mean's second-order terms
    (a Gaussian second-order filter, all with this P, as a batch), the variance it adds: the Hessian
    c I + 2 c' d d' (c' = dc / d d2) gives the predicted reading 1/2 tr(H P) more and its variance
    1/2 tr(H P H P) more, where the mean bends most: near a sensor."""
    S, K, C, n, p, slot, since, smap, used, scratch = _dims(est)
    rows = scratch + 3 * n + n * n
    q00, q01, q11 = b[p], b[p + 1], b[p + n + 1]
    for a in range(count):
        j = heard_ids[a]
        dx, dy = b[0] - f.sx[j], b[1] - f.sy[j]
        d2 = dx * dx + dy * dy
        c_ = sensing.slope(f, j, d2)
        c2 = 2.0 * sensing.slope_derivative(f, j, d2)
        h00, h01, h11 = c_ + c2 * dx * dx, c2 * dx * dy, c_ + c2 * dy * dy
        a00, a01 = h00 * q00 + h01 * q01, h00 * q01 + h01 * q11  # H P
        a10, a11 = h01 * q00 + h11 * q01, h01 * q01 + h11 * q11
        w = rows + 5 * a
        b[w], b[w + 1], b[w + 2] = c_ * dx, c_ * dy, 0.0
        b[w + 3] = sensing.mean(f, j, d2) + 0.5 * (a00 + a11)
        b[w + 4] = 0.5 * (a00 * a00 + 2.0 * a01 * a10 + a11 * a11)


@step
def readings(b, est, z, heard_ids, count, z_mean):
    """The sequential update (module docstring) with the rows in the scratch: reading a is h_a + g_a'
    (q - q0) + 1'b_j + v, v of variance r + extra_a, q0 the pose on entry (where the rows were made).
    Returns the NIS (NaN when nothing is heard)."""
    S, K, C, n, p, slot, since, smap, used, scratch = _dims(est)
    r = est[4][5]
    rows = scratch + 3 * n + n * n
    m = 3 + int(b[used]) * C
    x0, ph = b[scratch : scratch + n], b[scratch + n : scratch + 2 * n]
    x0[0], x0[1], x0[2] = b[0], b[1], b[2]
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
    S, K, C, n, p, slot, since, smap, used, scratch = _dims(est)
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
            s = _slot_of(b, est, j)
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


@step
def keep(b, est, back):
    """Keep the belief in the scratch (``back``: put the kept one back)."""
    S, K, C, n, p, slot, since, smap, used, scratch = _dims(est)
    m, keep, copy = 3 + int(b[used]) * C, scratch + 2 * n, scratch + 3 * n
    for i in range(m):
        if back:
            b[i] = b[keep + i]
        else:
            b[keep + i] = b[i]
        for c in range(m):
            if back:
                b[p + i * n + c] = b[copy + i * m + c]
            else:
                b[copy + i * m + c] = b[p + i * n + c]


@step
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
def give_slots(b, est, heard_ids, count):
    """A slot for each sensor heard that has none."""
    for a in range(count):
        _slot_of(b, est, heard_ids[a])


@step
def heard_now(b, est, heard_ids, count):
    """The heard sensors' paths since their last reading back to 0."""
    S, K, C, n, p, slot, since, smap, used, scratch = _dims(est)
    for a in range(count):
        s = int(b[smap + heard_ids[a]])
        if s >= 0:
            b[since + s] = 0.0


@step
def predict(b, st, r, l, uR, uL, dt, a_kind, a_mean, a_scale, q, est):  # noqa: E741
    """The pose as the EKF's predict, the biases decorrelated over the commanded path (module docstring)."""
    S, K, C, n, p, slot, since, smap, used, scratch = _dims(est)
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


@step
def biases_across(b, est, A):
    """The pose-bias covariances through a step whose pose transition is (linearised as) A (row-major
    3 x 3): P_pb <- A P_pb."""
    S, K, C, n, p, slot, since, smap, used, scratch = _dims(est)
    for i in range(3, 3 + int(b[used]) * C):
        v0, v1, v2 = b[p + i], b[p + n + i], b[p + 2 * n + i]
        for row in range(3):
            v = A[3 * row] * v0 + A[3 * row + 1] * v1 + A[3 * row + 2] * v2
            b[p + row * n + i] = v
            b[p + i * n + row] = v


@step
def biases_along(b, est, path):
    """The biases over ``path`` m: the shadowing components decorrelate (the first of each slot), the
    slots' paths since their last readings grow, and those past :data:`FORGET` are given back."""
    S, K, C, n, p, slot, since, smap, used, scratch = _dims(est)
    _, _, m_var, corr, _, _ = est[4]
    m = 3 + int(b[used]) * C
    if m_var > 0.0:
        rho = math.exp(-path / corr)
        for s in range(int(b[used])):
            a = 3 + s * C
            b[a] *= rho
            for i in range(m):
                b[p + a * n + i] *= rho
                b[p + i * n + a] *= rho
            b[p + a * n + a] += (1.0 - rho * rho) * m_var
    s = 0
    while s < int(b[used]):
        b[since + s] += path
        if C == 1 and m_var > 0.0 and b[since + s] > FORGET * corr:
            _drop(b, est, s)  # the last slot moves into s: look at s again
        else:
            s += 1
