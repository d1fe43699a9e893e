"""The particle filter, compiled: a bootstrap (sampling importance resampling) filter on one run.

State ``b[8 n]`` for n particles: x[n], y[n], theta[n], weights[n], their logarithms[n] (carried, so
that an update takes no logarithm per particle), then room for 3 n to resample into. Particles
start from N(q_hat(0), P(0)); predict moves each one on the exact arc (to an ulp) with its
own draw of the wheel noise (the scenario's actuator model); update weights them by the readings'
likelihood, N(z_j; rho(d_j), var) over the heard sensors, and with negative information also by
the heard-set likelihood of every sensor, P_d(d_j) if heard and 1 - P_d(d_j) if not (each
floored at :data:`detection.FLOOR`). When the effective sample size 1 / sum w^2 falls below
``threshold`` x n, systematic resampling, then roughening (Gordon et al. 1993): each component
jittered by K E n^(-1/3), E its spread (max - min) over the cloud before resampling. Every draw
comes from the estimator's own stream ``st``, so the truth's noise does not depend on the filter.
"""

from __future__ import annotations

import math

import numpy as np

from .. import detection, linalg, noise, random, sensing
from ..jit import jit
from ..motion import arc, wrap_angle
from ..sensing import Field


@jit
def size(est) -> int:
    return 8 * est[1]


@jit
def init(b: np.ndarray, x0: np.ndarray, P0: np.ndarray, st: np.ndarray, est) -> None:
    n = b.shape[0] // 8
    L = np.empty((3, 3))
    for i in range(3):
        for c in range(3):
            L[i, c] = P0[i, c]
    ok = linalg.cholesky(L, 3)
    for i in range(n):
        n0, n1, n2 = random.standard_normal(st), random.standard_normal(st), random.standard_normal(st)
        if not ok:
            n0 = n1 = n2 = np.nan
        b[i] = x0[0] + L[0, 0] * n0
        b[n + i] = x0[1] + L[1, 0] * n0 + L[1, 1] * n1
        b[2 * n + i] = wrap_angle(x0[2] + L[2, 0] * n0 + L[2, 1] * n1 + L[2, 2] * n2)
        b[3 * n + i] = 1.0 / n
        b[4 * n + i] = -math.log(n)


@jit
def _near_wrap(d: float) -> float:
    """The difference of two angles in [-pi, pi), wrapped into [-pi, pi] with a branch (no modulo)."""
    if d > math.pi:
        return d - 2.0 * math.pi
    if d < -math.pi:
        return d + 2.0 * math.pi
    return d


@jit
def _heading_mean(b: np.ndarray, n: int, weighted: bool) -> float:
    """The (weighted) mean of the headings' residuals about the first particle's, added to it and wrapped:
    the mean on the circle for any cloud narrower than a half turn, without a sine per particle."""
    ref, s = b[2 * n], 0.0
    for i in range(n):
        s += (b[3 * n + i] if weighted else 1.0 / n) * _near_wrap(b[2 * n + i] - ref)
    return wrap_angle(ref + s)


@jit
def summary(b: np.ndarray, out: np.ndarray) -> None:
    """The weighted mean (heading: see :func:`_heading_mean`) and covariance (heading residuals wrapped)."""
    n = b.shape[0] // 8
    mx = my = 0.0
    for i in range(n):
        mx += b[3 * n + i] * b[i]
        my += b[3 * n + i] * b[n + i]
    mt = _heading_mean(b, n, True)
    p = np.zeros(6)
    for i in range(n):
        w = b[3 * n + i]
        d0, d1, d2 = b[i] - mx, b[n + i] - my, _near_wrap(b[2 * n + i] - mt)
        p[0] += w * d0 * d0
        p[1] += w * d0 * d1
        p[2] += w * d0 * d2
        p[3] += w * d1 * d1
        p[4] += w * d1 * d2
        p[5] += w * d2 * d2
    out[0], out[1], out[2] = mx, my, mt
    for e in range(6):
        out[3 + e] = p[e]


@jit
def update(
    b: np.ndarray, st: np.ndarray, f: Field, z: np.ndarray, heard: np.ndarray, heard_ids: np.ndarray, count: int,
    z_mean: float, z_var: float, est,
):  # fmt: skip
    """Weight by the likelihood (module docstring), resample if needed; returns (NIS, ESS). The NIS
    is of the readings against the prior cloud's predicted readings: mean z_hat and covariance
    S = Cov(h) + var I over the prior weights."""
    negative, _, threshold, roughening = est
    n = b.shape[0] // 8
    S = f.sx.shape[0]
    zhat = np.zeros(count)
    E2 = np.zeros((count, count))
    h = np.empty(count)
    logw = b[4 * n : 5 * n]
    half_w = 0.5 / z_var
    top = -np.inf
    hard, range2, miss = sensing.hard_edge(f)  # P_d is 1 - miss within range2 or 0: four log factors
    in_heard, out_heard = detection.log_heard(1.0 - miss), detection.log_heard(0.0)
    in_unheard = detection.log_not_heard(1.0 - miss)
    near = np.empty(S, dtype=np.int64)  # the sensors whose factor can differ from 1 for some particle
    n_near = 0
    if negative and hard:
        x0, x1, y0, y1 = b[:n].min(), b[:n].max(), b[n : 2 * n].min(), b[n : 2 * n].max()
        for j in range(S):
            gx = max(x0 - f.sx[j], 0.0, f.sx[j] - x1)  # the cloud's bounding box to the sensor
            gy = max(y0 - f.sy[j], 0.0, f.sy[j] - y1)
            if heard[j] or gx * gx + gy * gy <= range2:
                near[n_near] = j
                n_near += 1
    for i in range(n):
        px, py, w = b[i], b[n + i], b[3 * n + i]
        ll = 0.0
        for a in range(count):
            j = heard_ids[a]
            dx, dy = px - f.sx[j], py - f.sy[j]
            h[a] = sensing.mean(f, j, dx * dx + dy * dy)
            nu = z[j] - z_mean - h[a]
            ll -= half_w * nu * nu
            zhat[a] += w * h[a]
            for c in range(a + 1):
                E2[a, c] += w * h[a] * h[c]
        if negative and hard:
            for a in range(n_near):
                j = near[a]
                dx, dy = px - f.sx[j], py - f.sy[j]
                if dx * dx + dy * dy <= range2:
                    ll += in_heard if heard[j] else in_unheard
                elif heard[j]:
                    ll += out_heard  # (not heard and out of range: log 1)
        elif negative:
            for j in range(S):
                dx, dy = px - f.sx[j], py - f.sy[j]
                ll += sensing.log_heard_state(f, j, dx * dx + dy * dy, heard[j])
        logw[i] += ll
        if logw[i] > top:
            top = logw[i]
    nis = np.nan
    if count > 0:
        for a in range(count):
            for c in range(a + 1):
                E2[a, c] -= zhat[a] * zhat[c]
            E2[a, a] += z_var
        if linalg.cholesky(E2, count):
            nu = np.empty(count)
            for a in range(count):
                nu[a] = z[heard_ids[a]] - z_mean - zhat[a]
            linalg.forward_solve(E2, nu, count)
            nis = 0.0
            for a in range(count):
                nis += nu[a] * nu[a]
    total = 0.0
    for i in range(n):
        b[3 * n + i] = math.exp(logw[i] - top)
        total += b[3 * n + i]
    sq, shift = 0.0, top + math.log(total)
    for i in range(n):
        b[3 * n + i] /= total
        sq += b[3 * n + i] * b[3 * n + i]
        logw[i] -= shift  # normalised as the weights are
    ess = 1.0 / sq
    if ess < threshold * n:
        resample(b, st, n, roughening)
    return nis, ess


@jit
def resample(b: np.ndarray, st: np.ndarray, n: int, roughening: float) -> None:
    """Systematic resampling into the scratch half, copied back with equal weights; then roughening,
    with the spread E of the cloud before resampling (so a cloud resampled onto one particle is still
    jittered, and its covariance stays positive definite)."""
    mt = _heading_mean(b, n, False)
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    for m in range(n):
        v = (b[m], b[n + m], wrap_angle(b[2 * n + m] - mt))
        for d in range(3):
            lo[d] = min(lo[d], v[d])
            hi[d] = max(hi[d], v[d])
    u = random.next_double(st) / n
    i, cum = 0, b[3 * n]
    for m in range(n):
        target = u + m / n
        while target > cum and i < n - 1:
            i += 1
            cum += b[3 * n + i]
        b[5 * n + m], b[6 * n + m], b[7 * n + m] = b[i], b[n + i], b[2 * n + i]
    equal = -math.log(n)
    for m in range(n):
        b[m], b[n + m], b[2 * n + m] = b[5 * n + m], b[6 * n + m], b[7 * n + m]
        b[3 * n + m], b[4 * n + m] = 1.0 / n, equal
    if roughening <= 0.0:
        return
    k = roughening * n ** (-1.0 / 3.0)
    for m in range(n):
        b[m] += k * (hi[0] - lo[0]) * random.standard_normal(st)
        b[n + m] += k * (hi[1] - lo[1]) * random.standard_normal(st)
        b[2 * n + m] = wrap_angle(b[2 * n + m] + k * (hi[2] - lo[2]) * random.standard_normal(st))


@jit
def predict(b: np.ndarray, st: np.ndarray, r: float, l: float, uR: float, uL: float, dt: float,  # noqa: E741
            a_kind: int, a_mean: float, a_scale: float, q: float, est) -> None:  # fmt: skip
    """Move every particle with its own wheel-noise draw added to the commanded input."""
    n = b.shape[0] // 8
    for i in range(n):
        xiR, xiL = noise.actuator(st, a_kind, a_mean, a_scale)
        b[i], b[n + i], b[2 * n + i] = arc(r, l, b[i], b[n + i], b[2 * n + i], uR + xiR, uL + xiL, dt)
