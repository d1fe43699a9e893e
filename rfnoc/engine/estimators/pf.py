"""The particle filter, compiled: a bootstrap (sampling importance resampling) filter on one run.

State ``b[8 n]`` for n particles: x[n], y[n], theta[n], weights[n], their logarithms[n] (carried, so
that an update takes no logarithm per particle), then 3 n of scratch (the wheel noise of a predict, the
log-likelihood of an update, the resampled cloud). Each step is a few loops over the particles that
LLVM vectorises (no calls in them: :mod:`rfnoc.engine.vector_math` for the sine, cosine and exponential). Particles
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

from ...core.kinematics import SERIES_BELOW
from .. import detection, linalg, noise, random, sensing, vector_math
from ..jit import jit
from ..motion import PI, TWO_PI, arc, sinc_polynomial, wrap_angle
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
def _heading_mean(b: np.ndarray, n: int) -> float:
    """The mean of the headings' residuals about the first particle's, added to it and wrapped: the mean
    on the circle for any cloud narrower than a half turn, without a sine per particle."""
    ref, s = b[2 * n], 0.0
    for i in range(n):
        s += (1.0 / n) * _near_wrap(b[2 * n + i] - ref)
    return wrap_angle(ref + s)


@jit
def summary(b: np.ndarray, out: np.ndarray) -> None:
    summary_of(b, out, b.shape[0] // 8)


@jit
def summary_of(b: np.ndarray, out: np.ndarray, n: int) -> None:
    """The weighted mean and covariance of the n particles, in one pass: the moments of their offsets
    from the first particle (headings: residuals wrapped, as in :func:`_heading_mean`), E[d] and
    E[d d'] - E[d] E[d]' (offsets within the cloud, so the difference loses no more than a few ulps)."""
    x0, y0, t0 = b[0], b[n], b[2 * n]
    m0 = m1 = m2 = p0 = p1 = p2 = p3 = p4 = p5 = 0.0
    for i in range(n):
        w = b[3 * n + i]
        d0, d1, d2 = b[i] - x0, b[n + i] - y0, _near_wrap(b[2 * n + i] - t0)
        wd0, wd1, wd2 = w * d0, w * d1, w * d2
        m0, m1, m2 = m0 + wd0, m1 + wd1, m2 + wd2
        p0, p1, p2 = p0 + wd0 * d0, p1 + wd0 * d1, p2 + wd0 * d2
        p3, p4, p5 = p3 + wd1 * d1, p4 + wd1 * d2, p5 + wd2 * d2
    out[0], out[1], out[2] = x0 + m0, y0 + m1, wrap_angle(t0 + m2)
    out[3], out[4], out[5] = p0 - m0 * m0, p1 - m0 * m1, p2 - m0 * m2
    out[6], out[7], out[8] = p3 - m1 * m1, p4 - m1 * m2, p5 - m2 * m2


@jit
def update(
    b: np.ndarray, st: np.ndarray, f: Field, z: np.ndarray, heard: np.ndarray, heard_ids: np.ndarray, count: int,
    z_mean: float, z_var: float, est,
):  # fmt: skip
    """Weight by the likelihood (module docstring), resample if needed; returns (NIS, ESS). The NIS
    is of the readings against the prior cloud's predicted readings: mean z_hat and covariance
    S = Cov(h) + var I over the prior weights. Sensor by sensor over the particles (loops LLVM
    vectorises), each particle's log-likelihood summed in the scratch in the same order as one by one."""
    n = b.shape[0] // 8
    nis = likelihood(b, f, z, heard, heard_ids, count, z_mean, z_var, est)
    ess, _ = reweigh(b, st, n, b[7 * n : 8 * n], est[2], est[3], b[:0])
    return nis, ess


@jit
def likelihood(
    b: np.ndarray, f: Field, z: np.ndarray, heard: np.ndarray, heard_ids: np.ndarray, count: int, z_mean: float,
    z_var: float, est,
) -> float:  # fmt: skip
    """Each particle's log-likelihood of the readings (and with negative information, of the heard set)
    into the scratch's last n; returns the NIS (:func:`update`)."""
    negative = est[0]
    n = b.shape[0] // 8
    x, y, w, ll = b[:n], b[n : 2 * n], b[3 * n : 4 * n], b[7 * n : 8 * n]
    h = np.empty((count, n))  # the particles' predicted readings
    half_w = 0.5 / z_var
    ll[:] = 0.0
    for a in range(count):
        j = heard_ids[a]
        sx, sy, zj = f.sx[j], f.sy[j], z[j] - z_mean
        for i in range(n):
            dx, dy = x[i] - sx, y[i] - sy
            h[a, i] = sensing.mean(f, j, dx * dx + dy * dy)
            nu = zj - h[a, i]
            ll[i] -= half_w * nu * nu
    if negative:
        _add_heard_set(f, x, y, heard, ll)
    return nis_of(h, w, z, heard_ids, count, z_mean, np.full(count, z_var)) if count > 0 else np.nan


@jit
def reweigh(b: np.ndarray, st: np.ndarray, n: int, ll: np.ndarray, threshold: float, roughening: float,
            ancestors: np.ndarray) -> tuple[float, bool]:  # fmt: skip
    """Add each particle's log-likelihood ``ll`` to its log-weight, normalise, and resample when the ESS
    falls below ``threshold`` x n (the resampled particles' ancestors into ``ancestors`` unless it is
    empty); returns (ESS, whether it resampled)."""
    w, logw = b[3 * n : 4 * n], b[4 * n : 5 * n]
    top = -np.inf
    for i in range(n):
        logw[i] += ll[i]
        top = max(top, logw[i])
    for i in range(n):  # (the sum apart: a loop that sums in order is not vectorised)
        w[i] = vector_math.exp_nonpositive(logw[i] - top)
    total = 0.0
    for i in range(n):
        total += w[i]
    sq, shift = 0.0, top + math.log(total)
    for i in range(n):
        w[i] /= total
        sq += w[i] * w[i]
        logw[i] -= shift  # normalised as the weights are
    ess = 1.0 / sq
    if ess < threshold * n:
        resample(b, st, n, roughening, ancestors)
        return ess, True
    return ess, False


@jit
def _add_heard_set(f: Field, x: np.ndarray, y: np.ndarray, heard: np.ndarray, ll: np.ndarray) -> None:
    """Add every particle's log-likelihood of the heard set to ``ll``. With a hard edge, P_d is 1 - miss
    within range and 0 beyond: four constants, and only the sensors near the cloud's bounding box (or
    heard) can give a factor other than 1."""
    n, S = x.shape[0], f.sx.shape[0]
    hard, range2, miss = sensing.hard_edge(f)
    if not hard:
        for j in range(S):
            for i in range(n):
                dx, dy = x[i] - f.sx[j], y[i] - f.sy[j]
                ll[i] += sensing.log_heard_state(f, j, dx * dx + dy * dy, heard[j])
        return
    in_heard, out_heard = detection.log_heard(1.0 - miss), detection.log_heard(0.0)
    in_unheard = detection.log_not_heard(1.0 - miss)
    x0, x1, y0, y1 = x.min(), x.max(), y.min(), y.max()
    for j in range(S):
        gx = max(x0 - f.sx[j], 0.0, f.sx[j] - x1)  # the cloud's bounding box to the sensor
        gy = max(y0 - f.sy[j], 0.0, f.sy[j] - y1)
        if not heard[j] and gx * gx + gy * gy > range2:
            continue
        inside, outside = (in_heard, out_heard) if heard[j] else (in_unheard, 0.0)
        sx, sy = f.sx[j], f.sy[j]
        for i in range(n):
            dx, dy = x[i] - sx, y[i] - sy
            ll[i] += inside if dx * dx + dy * dy <= range2 else outside


@jit
def nis_of(h: np.ndarray, w: np.ndarray, z: np.ndarray, heard_ids: np.ndarray, count: int, z_mean: float,
           z_var: np.ndarray) -> float:  # fmt: skip
    """The readings' NIS against the cloud's predicted readings h (weights w): z_hat = sum w h,
    S = sum w h h' - z_hat z_hat' + diag(z_var); NaN if S is not positive definite."""
    hw = h * w
    zhat = np.empty(count)
    E2 = np.zeros((count, count))  # (the lower triangle)
    for a in range(count):
        zhat[a] = linalg.dot(w, h[a])
        for c in range(a + 1):
            E2[a, c] = linalg.dot(hw[a], h[c])
    for a in range(count):
        for c in range(a + 1):
            E2[a, c] -= zhat[a] * zhat[c]
        E2[a, a] += z_var[a]
    if not linalg.cholesky(E2, count):
        return np.nan
    nu = np.empty(count)
    for a in range(count):
        nu[a] = z[heard_ids[a]] - z_mean - zhat[a]
    linalg.forward_solve(E2, nu, count)
    nis = 0.0
    for a in range(count):
        nis += nu[a] * nu[a]
    return nis


@jit
def resample(b: np.ndarray, st: np.ndarray, n: int, roughening: float, ancestors: np.ndarray) -> None:
    """Systematic resampling into the scratch half, copied back with equal weights (each one's ancestor
    into ``ancestors`` unless it is empty); then roughening, with the spread E of the cloud before
    resampling (so a cloud resampled onto one particle is still jittered, and its covariance stays
    positive definite)."""
    mt = _heading_mean(b, n)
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
        if ancestors.shape[0] > 0:
            ancestors[m] = i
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
    """Move every particle with its own wheel-noise draw added to the commanded input: the draws first,
    in the stream's order, into the scratch; then the arcs (motion.arc's arithmetic, the sine and cosine
    from vector_math) in a loop without calls or branches, which LLVM vectorises. A particle that turns
    too sharply for the sinc series, or lands more than a turn out of [-pi, pi), keeps its pose there and
    moves by motion.arc after."""
    n = b.shape[0] // 8
    x, y, th, xi_R, xi_L = b[:n], b[n : 2 * n], b[2 * n : 3 * n], b[5 * n : 6 * n], b[6 * n : 7 * n]
    for i in range(n):
        xi_R[i], xi_L[i] = noise.actuator(st, a_kind, a_mean, a_scale)
    any_slow = False
    for i in range(n):
        wR, wL = uR + xi_R[i], uL + xi_L[i]
        v, w = 0.5 * r * (wR + wL), (r / l) * (wR - wL)
        half = 0.5 * w * dt
        step = v * dt * sinc_polynomial(half)
        sn, cs = vector_math.sincos(th[i] + half)
        turned = th[i] + w * dt + PI  # wrap_angle: numpy's mod, for a value within a turn of [0, 2 pi)
        slow = not (abs(half) < SERIES_BELOW and -TWO_PI <= turned < 2.0 * TWO_PI)
        turned = turned - TWO_PI if turned >= TWO_PI else (turned + TWO_PI if turned < 0.0 else turned)
        x[i] = x[i] if slow else x[i] + step * cs
        y[i] = y[i] if slow else y[i] + step * sn
        th[i] = th[i] if slow else turned - PI
        any_slow |= slow
    if any_slow:
        for i in range(n):  # (the same test, on the same numbers)
            wR, wL = uR + xi_R[i], uL + xi_L[i]
            w = (r / l) * (wR - wL)
            half, turned = 0.5 * w * dt, th[i] + w * dt + PI
            if not (abs(half) < SERIES_BELOW and -TWO_PI <= turned < 2.0 * TWO_PI):
                x[i], y[i], th[i] = arc(r, l, x[i], y[i], th[i], wR, wL, dt)
