"""The Rao-Blackwellised particle filter with per-sensor bias states (``estimator.shadowing: gauss_markov``
and/or ``estimator.offsets: estimate``; the model of :mod:`rfnoc.core.biases`), compiled.

Given a particle's pose the readings are linear-Gaussian in the biases, z_j = P_j(D) + b_j + v_j, so
each particle carries a Kalman filter over them (the biases are marginalised, not sampled): per
sensor and particle, the mean of each component and their C x C covariance. A reading touches its
own sensor's bias only, so the sensors' biases stay independent given the pose. A sensor's shadowing
component decorrelates over the commanded path since it was last brought up to date (ρ = exp(-Δs /
d_c), applied when the sensor is next used: a sensor never used costs nothing).

Update: each particle weighted by its readings' predictive likelihood N(z_j; P_j(D_i) + 1'μ_ij, S_ij),
S_ij = 1'Σ_ij 1 + v, then its biases updated by its own Kalman gain. With negative information a miss
weighs a particle by loss + (1 - loss) Φ((s - P_j(D_i) - 1'μ_ij) / √S_ij), with the bias's current
belief, and then conditions that belief on the miss (its moments, as the EKF's; the same low bias
missed step after step is then one piece of evidence, not one per step). Resampling copies each
particle's biases with it. Prediction, the pose summary, resampling and roughening are the particle
filter's own (:mod:`.pf`).

State ``b``: the particle filter's ``8 n``, then the bias means [C][S][n], their covariances [C*C][S][n],
each sensor's path since it was brought up to date and whether it was ever used, ``n`` ancestors, n.
"""

from __future__ import annotations

import math

import numpy as np

from .. import detection, sensing
from ..jit import jit
from . import bias_slots, pf
from .gaussian import VARIANCE_FLOOR, probit_moments

__all__ = ["init", "predict", "size", "summary", "update"]


@jit
def _dims(est):
    """(n, S, C) and the offsets of the means, covariances, since, used, ancestors."""
    n, S, C = est[1], est[4][0], bias_slots.components(est)
    means = 8 * n
    cov = means + C * S * n
    since = cov + C * C * S * n
    used = since + S
    anc = used + S
    return n, S, C, means, cov, since, used, anc


@jit
def size(est) -> int:
    n, S, C, means, cov, since, used, anc = _dims(est)
    return anc + n + 1  # the last: n, for summary


@jit
def init(b, x0, P0, st, est) -> None:
    n, S, C, means, cov, since, used, anc = _dims(est)
    pf.init(b[:means], x0, P0, st, est)
    b[means:] = 0.0
    for c in range(C):
        for j in range(S):
            _cov(b, est, c, c, j)[:] = bias_slots.component_variance(est, c)
    b[b.shape[0] - 1] = n


@jit
def summary(b, out) -> None:
    pf.summary_of(b, out, int(b[b.shape[0] - 1]))  # n, stored (summary has no est)


@jit
def _mean(b, est, c, j):
    n, S, C, means, cov, since, used, anc = _dims(est)
    return b[means + (c * S + j) * n : means + (c * S + j + 1) * n]


@jit
def _cov(b, est, c, c2, j):
    n, S, C, means, cov, since, used, anc = _dims(est)
    return b[cov + ((c * C + c2) * S + j) * n : cov + ((c * C + c2) * S + j + 1) * n]


@jit
def _bring_up(b, est, j):
    """Sensor j's biases decorrelated over the path since it was last brought up to date (a sensor never
    used is still at its prior, which the decay leaves as it is)."""
    n, S, C, means, cov, since, used, anc = _dims(est)
    _, _, m_var, corr, _, _ = est[4]
    path = b[since + j]
    b[since + j] = 0.0
    if m_var <= 0.0 or path == 0.0 or b[used + j] == 0.0:
        return
    rho = math.exp(-path / corr)
    top = (1.0 - rho * rho) * m_var
    mu = _mean(b, est, 0, j)
    for i in range(n):
        mu[i] *= rho
    for c in range(C):  # the shadowing component is the first: its row and column scaled
        row, col = _cov(b, est, 0, c, j), _cov(b, est, c, 0, j)
        for i in range(n):
            row[i] *= rho
        if c > 0:
            for i in range(n):
                col[i] *= rho
    s00 = _cov(b, est, 0, 0, j)
    for i in range(n):
        s00[i] += top


@jit
def _predicted(b, est, f, j, x, y, h, var):
    """Each particle's predicted reading of sensor j (its mean plus its biases' means) into h, and its
    variance S (the biases' plus the white part) into var."""
    _predicted_bias(b, est, j, h, var)
    for i in range(h.shape[0]):
        dx, dy = x[i] - f.sx[j], y[i] - f.sy[j]
        h[i] += sensing.mean(f, j, dx * dx + dy * dy)


@jit
def _predicted_bias(b, est, j, h, var):
    """The bias part of :func:`_predicted`: 1'μ into h, 1'Σ1 + v into var."""
    n, S, C, means, cov, since, used, anc = _dims(est)
    r = est[4][5]
    for i in range(n):
        h[i] = 0.0
        var[i] = r
    for c in range(C):
        mu = _mean(b, est, c, j)
        for i in range(n):
            h[i] += mu[i]
        for c2 in range(C):
            s = _cov(b, est, c, c2, j)
            for i in range(n):
                var[i] += s[i]


@jit
def _condition(b, est, j, shift, shrink, s2):
    """Condition each particle's biases of sensor j on their sum 1'b, whose mean moves by ``shift[i]``
    and whose variance ``s2[i]`` shrinks by ``shrink[i]``: μ += Σ1 shift / s2, Σ -= Σ1 1'Σ shrink / s2²."""
    n, S, C, means, cov, since, used, anc = _dims(est)
    g = np.zeros((C, n))  # Σ 1, per particle
    for c in range(C):
        for c2 in range(C):
            s = _cov(b, est, c, c2, j)
            for i in range(n):
                g[c, i] += s[i]
    for c in range(C):
        mu = _mean(b, est, c, j)
        for i in range(n):
            mu[i] += g[c, i] * shift[i] / s2[i]
        for c2 in range(C):
            s = _cov(b, est, c, c2, j)
            for i in range(n):
                s[i] -= g[c, i] * g[c2, i] * shrink[i] / (s2[i] * s2[i])
    b[used + j] = 1.0


@jit
def update(b, st, f, z, heard, heard_ids, count, z_mean, z_var, est):
    """The seam's update (module docstring); returns (NIS, ESS)."""
    negative, _, threshold, roughening, bias = est
    n, S, C, means, cov, since, used, anc = _dims(est)
    r = bias[5]
    x, y, w, ll = b[:n], b[n : 2 * n], b[3 * n : 4 * n], b[7 * n : 8 * n]
    h = np.empty((count, n))  # the particles' predicted readings
    var = np.empty((count, n))
    ll[:] = 0.0
    for a in range(count):
        j = heard_ids[a]
        _bring_up(b, est, j)
        _predicted(b, est, f, j, x, y, h[a], var[a])
        zj = z[j] - z_mean
        for i in range(n):
            nu = zj - h[a, i]
            ll[i] -= 0.5 * (nu * nu / var[a, i] + math.log(var[a, i]))
    if negative:
        _add_misses(b, est, f, heard, ll)
    spread = np.empty(count)  # the NIS's white part: the biases' variance over the cloud, and v
    for a in range(count):
        spread[a] = _weighted_mean(var[a], w)
    nis = pf.nis_of(h, w, z, heard_ids, count, z_mean, spread) if count > 0 else np.nan
    for a in range(count):  # each particle's biases, by its own innovation (conditioning on 1'b + v = z)
        j = heard_ids[a]
        s2 = var[a] - r
        shift = (z[j] - z_mean - h[a]) * s2 / var[a]
        _condition(b, est, j, shift, s2 * s2 / var[a], s2)
    ancestors = b[anc : anc + n]
    ess, resampled = pf.reweigh(b[:means], st, n, ll, threshold, roughening, ancestors)
    if resampled:
        tmp = np.empty(n)
        for row in range(C * S + C * C * S):
            v = b[means + row * n : means + (row + 1) * n]
            for i in range(n):
                tmp[i] = v[int(ancestors[i])]
            v[:] = tmp
    return nis, ess


@jit
def _weighted_mean(v, w):
    s = 0.0
    for i in range(v.shape[0]):
        s += w[i] * v[i]
    return s


@jit
def _add_misses(b, est, f, heard, ll) -> None:
    """Each miss: its log-likelihood per particle with the bias's current belief, then that belief
    conditioned on it (module docstring)."""
    n, S, C, means, cov, since, used, anc = _dims(est)
    level, loss = sensing.threshold(f)
    e = math.sqrt(est[4][5])
    x, y = b[:n], b[n : 2 * n]
    h, var = np.empty(n), np.empty(n)
    shift, shrink, s2 = np.empty(n), np.empty(n), np.empty(n)
    x0, x1, y0, y1 = x.min(), x.max(), y.min(), y.max()
    for j in range(S):
        if heard[j]:
            continue
        _bring_up(b, est, j)
        # every particle's P_d at most that of the cloud's nearest point with the highest bias and widest
        # belief: below 1e-9 (the miss a factor within 1e-9 of 1) the sensor is passed over
        gx, gy = max(x0 - f.sx[j], 0.0, f.sx[j] - x1), max(y0 - f.sy[j], 0.0, f.sy[j] - y1)
        _predicted_bias(b, est, j, h, var)
        if (sensing.mean(f, j, gx * gx + gy * gy) + h.max() - level) / math.sqrt(var.max()) < -6.0:
            continue
        _predicted(b, est, f, j, x, y, h, var)
        news = False
        for i in range(n):
            p = (1.0 - loss) * 0.5 * math.erfc((level - h[i]) / (math.sqrt(var[i]) * math.sqrt(2.0)))  # P_d
            ll[i] += detection.log_not_heard(p)
            news |= p > 0.02
        if not news:
            continue  # a miss is what every particle expects: its biases keep their belief
        for i in range(n):  # y' = -y, heard when y' <= -level: the not-heard side of probit_moments' edge
            s2[i] = var[i] - e * e
            mm, v = probit_moments(-h[i], s2[i], -level, e, 1.0, loss)
            shift[i], shrink[i] = -(mm + h[i]), s2[i] - max(v, VARIANCE_FLOOR * s2[i])
        _condition(b, est, j, shift, shrink, s2)


@jit
def predict(b, st, r, l, uR, uL, dt, a_kind, a_mean, a_scale, q, est) -> None:  # noqa: E741
    """The particles as the particle filter's; each sensor's path since it was brought up to date grows by
    the commanded path."""
    n, S, C, means, cov, since, used, anc = _dims(est)
    pf.predict(b[:means], st, r, l, uR, uL, dt, a_kind, a_mean, a_scale, q, est)
    path = abs(0.5 * r * (uR + uL + 2.0 * a_mean)) * dt
    for j in range(S):
        b[since + j] += path
