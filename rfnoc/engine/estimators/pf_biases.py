"""The Rao-Blackwellised particle filter with per-sensor bias states (``estimator.shadowing: gauss_markov``
and/or ``estimator.offsets: estimate``; the model of :mod:`rfnoc.core.biases`), compiled.

Given a particle's pose the readings are linear-Gaussian in the biases, z_j = P_j(D) + b_j + v_j, so
each particle carries a Kalman filter over them (the bias is marginalised, not sampled): per sensor,
the mean of each component per particle, and one covariance (C x C) for all particles, which is exact:
the biases' covariance given the poses depends on the readings' times, not on where the particles are
(a reading touches its own sensor's bias only, so the sensors' biases stay independent given the
pose). A sensor's shadowing component decorrelates over the commanded path since it was last brought
up to date (ρ = exp(-Δs / d_c), applied when the sensor is next used: a sensor not used costs nothing).

Update: each particle weighted by the readings' predictive likelihood N(z_j; P_j(D_i) + 1'μ_ij,
1'Σ_j 1 + v) (the Gaussian's normalisation is the same for every particle), each particle's bias means
updated by its own innovation with the shared gain Σ_j 1 / S_j; with negative information a miss
weighs a particle by loss + (1 - loss) Φ((s - P_j(D_i) - 1'μ_ij) / √S_j), the bias's current belief
(a miss does not update the bias: its posterior would not be Gaussian). Resampling copies the
particles' bias means with them. Prediction, the pose summary, resampling and roughening are the
particle filter's own (:mod:`.pf`).

State ``b``: the particle filter's ``8 n``, then the bias means [C][S][n], each sensor's covariance
(C x C), the path since it was brought up to date, whether it was ever heard, ``n`` ancestors, and n.
"""

from __future__ import annotations

import math

import numpy as np

from .. import detection, sensing
from ..jit import jit
from . import pf

__all__ = ["init", "predict", "size", "summary", "update"]

_SQRT2 = math.sqrt(2.0)


@jit
def _dims(est):
    """(n, S, C) and the offsets of the means, covariances, since, heard, ancestors."""
    n = est[1]
    S, _, m_var, _, o_var, _ = est[4]
    C = (1 if m_var > 0.0 else 0) + (1 if o_var > 0.0 else 0)
    means = 8 * n
    cov = means + C * S * n
    since = cov + S * C * C
    heard = since + S
    anc = heard + S
    return n, S, C, means, cov, since, heard, anc


@jit
def size(est) -> int:
    n, S, C, means, cov, since, heard, anc = _dims(est)
    return anc + n + 1  # the last: n, for summary


@jit
def _variance(est, c):
    _, _, m_var, _, o_var, _ = est[4]
    return m_var if (c == 0 and m_var > 0.0) else o_var


@jit
def init(b, x0, P0, st, est) -> None:
    n, S, C, means, cov, since, heard, anc = _dims(est)
    pf.init(b[:means], x0, P0, st, est)
    b[means:] = 0.0
    for j in range(S):
        for c in range(C):
            b[cov + j * C * C + c * C + c] = _variance(est, c)
    b[b.shape[0] - 1] = n


@jit
def summary(b, out) -> None:
    pf.summary_of(b, out, int(b[b.shape[0] - 1]))  # n, stored (summary has no est)


@jit
def _bring_up(b, est, j):
    """Sensor j's biases decorrelated over the path since it was last brought up to date."""
    n, S, C, means, cov, since, heard, anc = _dims(est)
    _, _, m_var, corr, _, _ = est[4]
    if m_var <= 0.0 or b[since + j] == 0.0:
        b[since + j] = 0.0
        return
    rho = math.exp(-b[since + j] / corr)
    b[since + j] = 0.0
    q = cov + j * C * C
    for c in range(C):  # the shadowing component is the first: row and column 0 scaled
        b[q + c] *= rho
        b[q + c * C] *= rho
    b[q] += (1.0 - rho * rho) * m_var
    if b[heard + j] != 0.0:  # (a sensor never heard has its means at 0)
        mu = b[means + j * n : means + (j + 1) * n]
        for i in range(n):
            mu[i] *= rho


@jit
def update(b, st, f, z, heard, heard_ids, count, z_mean, z_var, est):
    """The seam's update (module docstring); returns (NIS, ESS)."""
    negative, _, threshold, roughening, bias = est
    n, S, C, means, cov, since, heard_at, anc = _dims(est)
    r = bias[5]
    x, y, w, ll = b[:n], b[n : 2 * n], b[3 * n : 4 * n], b[7 * n : 8 * n]
    h = np.empty((count, n))  # the particles' predicted readings
    var = np.empty(count)
    ll[:] = 0.0
    for a in range(count):
        j = heard_ids[a]
        _bring_up(b, est, j)
        q = cov + j * C * C
        s = r
        for c in range(C):
            for c2 in range(C):
                s += b[q + c * C + c2]
        var[a] = s
        sx, sy, zj, half = f.sx[j], f.sy[j], z[j] - z_mean, 0.5 / s
        for i in range(n):
            dx, dy = x[i] - sx, y[i] - sy
            h[a, i] = sensing.mean(f, j, dx * dx + dy * dy)
        for c in range(C):
            mu = b[means + (c * S + j) * n : means + (c * S + j + 1) * n]
            for i in range(n):
                h[a, i] += mu[i]
        for i in range(n):
            nu = zj - h[a, i]
            ll[i] -= half * nu * nu
    if negative:
        _add_misses(b, est, f, heard, ll)
    nis = pf.nis_of(h, w, z, heard_ids, count, z_mean, var) if count > 0 else np.nan
    for a in range(count):  # each particle's bias means, by its own innovation; the shared covariance
        j = heard_ids[a]
        q = cov + j * C * C
        gain = np.empty(C)
        for c in range(C):
            g = 0.0
            for c2 in range(C):
                g += b[q + c * C + c2]
            gain[c] = g / var[a]
        for c in range(C):
            mu = b[means + (c * S + j) * n : means + (c * S + j + 1) * n]
            for i in range(n):
                mu[i] += gain[c] * (z[j] - z_mean - h[a, i])
        for c in range(C):
            for c2 in range(C):
                b[q + c * C + c2] -= gain[c] * gain[c2] * var[a]
        b[heard_at + j] = 1.0
    ancestors = b[anc : anc + n]
    ess, resampled = pf.reweigh(b[:means], st, n, ll, threshold, roughening, ancestors)
    if resampled:
        tmp = np.empty(n)
        for row in range(C * S):
            mu = b[means + row * n : means + (row + 1) * n]
            for i in range(n):
                tmp[i] = mu[int(ancestors[i])]
            mu[:] = tmp
    return nis, ess


@jit
def _add_misses(b, est, f, heard, ll) -> None:
    """A miss's log-likelihood per particle, with the bias's current belief (module docstring)."""
    n, S, C, means, cov, since, heard_at, anc = _dims(est)
    level, loss = sensing.threshold(f)
    r = est[4][5]
    x, y = b[:n], b[n : 2 * n]
    for j in range(S):
        if heard[j]:
            continue
        _bring_up(b, est, j)
        q = cov + j * C * C
        s = r
        for c in range(C):
            for c2 in range(C):
                s += b[q + c * C + c2]
        inv = 1.0 / (math.sqrt(s) * _SQRT2)
        ever = b[heard_at + j] != 0.0
        for i in range(n):
            dx, dy = x[i] - f.sx[j], y[i] - f.sy[j]
            m = sensing.mean(f, j, dx * dx + dy * dy)
            if ever:
                for c in range(C):
                    m += b[means + (c * S + j) * n + i]
            p = (1.0 - loss) * 0.5 * math.erfc((level - m) * inv)  # P_d
            ll[i] += detection.log_not_heard(p)


@jit
def predict(b, st, r, l, uR, uL, dt, a_kind, a_mean, a_scale, q, est) -> None:  # noqa: E741
    """The particles as the particle filter's; each sensor's path since it was brought up to date grows by
    the commanded path."""
    n, S, C, means, cov, since, heard, anc = _dims(est)
    pf.predict(b[:means], st, r, l, uR, uL, dt, a_kind, a_mean, a_scale, q, est)
    path = abs(0.5 * r * (uR + uL + 2.0 * a_mean)) * dt
    for j in range(S):
        b[since + j] += path
