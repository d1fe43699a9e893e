"""Fitting a sensing model to RSS measurements (``rfnoc calibrate``): pure numerics, no files.

``log_distance`` by maximum likelihood. A reading z heard at 3-D distance D has mean mu(D) =
rss_at_ref - 10 n log10(D / d0) and density (1 - q) phi((z - mu) / sigma) / sigma, for z at or
above the sensitivity s; a miss has probability q + (1 - q) Phi((s - mu) / sigma): a packet lost
(q, whatever the distance) or censored below the sensitivity. The likelihood grows with s until
s reaches the weakest reading heard, so that reading is the MLE of s (given the others), and the
rest is a smooth problem in (rss_at_ref, n, log sigma, logit q). Readings rounded to a step of
q dB enter as the probability of their interval rather than a density, and s is fitted within
half a step of the weakest reading. Each miss is then split between
the two causes by its posterior odds, which says what explains the misses.

``quartic`` (the paper's rho(d) = peak (1 - d^2 / range^2)^2 inside the range, nothing beyond) by
least squares on the heard readings converted to a linear scale (mW).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import optimize, stats
from scipy.special import expit, log_ndtr, ndtr

from ..errors import CalibrationError
from .sensing.log_distance import mean_rss

Array = NDArray[np.float64]


@dataclass(frozen=True)
class LogDistanceFit:
    """The fitted parameters (``stderr``: their standard errors from the observed information; the
    sensitivity's is not defined, it sits on the boundary), what explains the misses, and the fit's
    quality: the heard readings' residual std about the fitted mean (below sigma when readings are
    censored), the Kolmogorov-Smirnov p-value of their probability integral transform under the
    fitted truncated normal (uniform when the model holds), the log-likelihood."""

    rss_at_ref: float
    ref_distance: float
    exponent: float
    shadowing_std: float
    sensitivity: float
    packet_loss: float
    quantization: float  # dB, the rounding the likelihood accounted for (0: none)
    stderr: dict[str, float]
    heard: int
    missed: int
    misses_lost: float  # expected number of misses that were packet losses; the rest were censored
    residual_std: float
    ks_pvalue: float
    log_likelihood: float
    offsets: tuple[float, ...] | None = None  # dB per sensor (summing to 0 over those fitted), when asked for

    def mean(self, D: Array, offset: Array | float = 0.0) -> Array:
        return mean_rss(D, self.rss_at_ref + offset, self.exponent, self.ref_distance)

    def detection_probability(self, D: Array) -> Array:
        return (1.0 - self.packet_loss) * ndtr((self.mean(D) - self.sensitivity) / self.shadowing_std)

    @property
    def misses_censored(self) -> float:
        return self.missed - self.misses_lost

    @property
    def explains_misses(self) -> str:
        """Which cause explains most misses (or that there are none)."""
        if self.missed == 0:
            return "no misses"
        return "censoring below the sensitivity" if self.misses_censored >= self.misses_lost else "packet loss"


@dataclass(frozen=True)
class QuarticFit:
    """The paper's model fitted to the heard readings on a linear scale (mW): peak and range, the
    residual std (what ``noise.measurement.std`` would be, in mW), and how often its hard edge
    disagrees with the data: readings heard beyond the range, misses within it."""

    peak: float
    range: float
    residual_std: float
    heard_beyond: int
    missed_within: int

    def mean(self, d: Array) -> Array:
        return np.where(d < self.range, self.peak * (1.0 - (d / self.range) ** 2) ** 2, 0.0)


def _log_interval(a: Array, b: Array) -> Array:
    """log(Phi(b) - Phi(a)) for a < b, accurate in both tails (upper ones by symmetry)."""
    upper = a > 0
    lo, hi = np.where(upper, -b, a), np.where(upper, -a, b)
    top, bottom = log_ndtr(hi), log_ndtr(lo)
    return top + np.log1p(-np.exp(np.minimum(bottom - top, 0.0)))


def _negative_log_likelihood(
    theta: Array, x_heard: Array, z: Array, x_missed: Array, s: float, step: float,
    off_heard: Array | float = 0.0, off_missed: Array | float = 0.0,
) -> float:  # fmt: skip
    """-log L at theta = (rss_at_ref, n, log sigma, logit q); x = -10 log10(D / d0), ``off_*`` each
    reading's sensor offset. With readings rounded to ``step`` dB a heard reading z stands for the
    RSS in [max(z - step/2, s), z + step/2)."""
    a, n, log_sigma, logit_q = theta
    sigma = np.exp(log_sigma)
    log_q, log_kept = -np.logaddexp(0.0, -logit_q), -np.logaddexp(0.0, logit_q)  # log q, log (1 - q)
    mu = a + off_heard + n * x_heard
    if step > 0:
        lo, hi = (np.maximum(z - 0.5 * step, s) - mu) / sigma, (z + 0.5 * step - mu) / sigma
        heard = z.size * log_kept + np.sum(_log_interval(lo, hi))
    else:
        r = (z - mu) / sigma
        heard = z.size * (log_kept - log_sigma) - 0.5 * np.sum(r * r) - 0.5 * z.size * np.log(2.0 * np.pi)
    c = (s - (a + off_missed + n * x_missed)) / sigma
    missed = np.sum(np.logaddexp(log_q, log_kept + log_ndtr(c)))
    return -(heard + missed)


def probability_integral_transform(
    fit: LogDistanceFit, D: Array, z: Array, offset: Array | float = 0.0, seed: int = 0
) -> Array:
    """The heard readings' values of the fitted truncated normal's CDF, uniform on (0, 1) when the
    model holds; for rounded readings the randomised transform (a uniform draw within each reading's
    interval, from a fixed ``seed``, so it is reproducible). ``offset``: each reading's sensor offset."""
    mu, sigma, s = fit.mean(D, offset), fit.shadowing_std, fit.sensitivity
    lower = ndtr((s - mu) / sigma)

    def F(v: Array) -> Array:
        return (ndtr((np.maximum(v, s) - mu) / sigma) - lower) / np.maximum(1.0 - lower, 1e-300)

    if fit.quantization <= 0:
        return F(z)
    lo, hi = F(z - 0.5 * fit.quantization), F(z + 0.5 * fit.quantization)
    return lo + np.random.default_rng(seed).random(z.size) * (hi - lo)


def _hessian(f: Callable[[Array], float], x: Array, h: Array) -> Array:
    """Central-difference Hessian of the scalar function f at x with steps h."""
    k = x.size
    H = np.empty((k, k))
    for i in range(k):
        for j in range(i, k):
            ei, ej = np.eye(k)[i] * h[i], np.eye(k)[j] * h[j]
            H[i, j] = H[j, i] = (f(x + ei + ej) - f(x + ei - ej) - f(x - ei + ej) + f(x - ei - ej)) / (4 * h[i] * h[j])
    return H


def fit_log_distance(
    distance: Array, rss: Array, ref_distance: float = 1.0, quantization: float = 0.0,
    sensor: NDArray[Any] | None = None,
) -> LogDistanceFit:  # fmt: skip
    """Fit the log-distance model to readings ``rss`` (dBm, NaN: not heard) at 3-D distances
    ``distance`` (m, the same shape), rounded to ``quantization`` dB (0: not rounded). Given
    ``sensor`` (each reading's sensor index, the same shape), also each sensor's offset, for the
    sensors with at least ``MIN_HEARD_FOR_OFFSET`` readings heard (the others' stay 0), summing to 0
    so that ``rss_at_ref`` stays the sensors' mean level. Needs at least three heard readings at two
    distances."""
    D, z_all = np.asarray(distance, dtype=float).ravel(), np.asarray(rss, dtype=float).ravel()
    heard = np.isfinite(z_all)
    if heard.sum() < 3 or np.ptp(D[heard]) <= 0:
        raise CalibrationError(f"{int(heard.sum())} readings heard: a fit needs at least three, at two distances or "
                               "more")  # fmt: skip
    if np.any(D <= 0):
        raise CalibrationError("a receiver position coincides with a sensor (distance 0, where the model has no mean)")
    x = mean_rss(D, 0.0, 1.0, ref_distance)  # the loss per unit exponent: the mean is rss_at_ref + n x
    xh, z, xm = x[heard], z_all[heard], x[~heard]
    s = float(z.min())
    # Start from least squares on the heard readings (biased by the censoring, but near).
    n0, a0 = np.polyfit(xh, z, 1)
    sigma0 = max(float(np.std(z - (a0 + n0 * xh))), 1e-3)
    q0 = min(max(0.5 * xm.size / D.size, 1e-4), 0.5)
    theta0 = np.array([a0, n0, np.log(sigma0), np.log(q0 / (1.0 - q0))])
    bounds = [(-1e3, 1e3), (-1e2, 1e2), (np.log(1e-3), np.log(1e3)), (-30.0, 30.0)]
    if quantization > 0:
        # Rounded, the weakest reading z_min only says s < z_min + q/2 (and s >= z_min - q/2, or a
        # lower reading would have been heard): s is fitted within that interval.
        theta0 = np.append(theta0, s)
        bounds.append((s - 0.5 * quantization, s + 0.499 * quantization))
    core = theta0.size
    # Offsets: one per fitted sensor but the first, whose offset is minus their sum.
    j = None if sensor is None else np.asarray(sensor).ravel()
    fitted = np.array([], dtype=int) if j is None else np.flatnonzero(
        np.bincount(j[heard], minlength=int(j.max()) + 1) >= MIN_HEARD_FOR_OFFSET)  # fmt: skip
    free = fitted.size - 1 if fitted.size > 1 else 0
    theta0 = np.append(theta0, np.zeros(free))
    bounds += [(-30.0, 30.0)] * free

    def offsets_of(th: Array) -> Array:
        out = np.zeros(0 if j is None else int(j.max()) + 1)
        if free:
            out[fitted[1:]] = th[core:]
            out[fitted[0]] = -th[core:].sum()
        return out

    def per_reading(th: Array) -> tuple[Array | float, Array | float]:
        if j is None:
            return 0.0, 0.0
        o = offsets_of(th)[j]
        return o[heard], o[~heard]

    def nll(th: Array) -> float:
        oh, om = per_reading(th)
        return _negative_log_likelihood(th[:4], xh, z, xm, float(th[4]) if core > 4 else s, quantization, oh, om)

    res = optimize.minimize(nll, theta0, method="L-BFGS-B", bounds=bounds,
                            options={"ftol": 1e-14, "gtol": 1e-9, "maxiter": 5000})  # fmt: skip
    offsets = offsets_of(res.x)
    oh, om = per_reading(res.x)

    def nll_core(th: Array) -> float:
        return _negative_log_likelihood(th[:4], xh, z, xm, float(th[4]) if core > 4 else s, quantization, oh, om)

    # Polish the core parameters (offsets held) with Nelder-Mead, robust on the likelihood's flat spots.
    polished = optimize.minimize(nll_core, res.x[:core], method="Nelder-Mead", bounds=bounds[:core],
                                 options={"xatol": 1e-9, "fatol": 1e-10, "maxiter": 6000})  # fmt: skip
    _check_interior(polished.x[:4], bounds[:4], ("rss_at_ref", "exponent", "shadowing_std", "packet_loss"),
                    ref_distance)  # fmt: skip
    if core > 4:
        s = float(polished.x[4])
    a, n, log_sigma, logit_q = polished.x[:4]
    sigma, q = float(np.exp(log_sigma)), float(expit(logit_q))
    stderr = _standard_errors(
        lambda th: _negative_log_likelihood(th, xh, z, xm, s, quantization, oh, om), polished.x[:4], sigma, q
    )
    # Stopped short of its bound on a ridge the data leave nearly flat: its 95 % interval still reaches
    # the bound, so the bound, not the data, holds it there (which of the two depends on the optimiser).
    for name, v, (lo, hi) in zip(("rss_at_ref", "exponent"), (a, n), bounds[:2], strict=True):
        if not lo < v - 2.0 * stderr[name] < v + 2.0 * stderr[name] < hi:
            raise CalibrationError(f"the fit of {name} is not set by the data: {v:.6g} ± {stderr[name]:.3g} reaches "
                                   f"its optimiser's bound ({lo:g} to {hi:g}) at ref_distance {ref_distance:g} m: "
                                   f"{_HINT[name]}; not a result")  # fmt: skip
    # Each miss: P(lost | missed) = q / (q + (1 - q) Phi((s - mu) / sigma)).
    censored = (1.0 - q) * ndtr((s - (a + om + n * xm)) / sigma)
    lost = float(np.sum(q / (q + censored))) if xm.size else 0.0
    fit = LogDistanceFit(float(a), ref_distance, float(n), sigma, s, q, quantization, stderr, int(z.size),
                         int(xm.size), lost, float(np.std(z - (a + oh + n * xh))), math.nan, float(-polished.fun),
                         None if j is None else tuple(float(v) for v in offsets))  # fmt: skip
    pit = probability_integral_transform(fit, D[heard], z, oh)
    return replace(fit, ks_pvalue=float(stats.kstest(pit, "uniform").pvalue))


MIN_HEARD_FOR_OFFSET = 5
_HINT = {
    "rss_at_ref": "the readings do not pin the level at ref_distance (is it far from the distances measured?)",
    "exponent": "the readings do not pin how the power falls with distance (measured at too narrow a span of "
    "distances, or the sensors' heights swamp the horizontal distances?)",
    "shadowing_std": "the readings scatter about the fitted mean by nothing (constant readings?) or by thousands of dB",
    "packet_loss": "every packet would be lost",
}


def _check_interior(theta: Array, bounds: list[tuple[float, float]], names: tuple[str, ...], d0: float) -> None:
    """Refuse a fit with a parameter on its optimiser's bound: the bound, not the data, set it. (No packet
    loss, q on its lower bound, is a real answer, not a failure.)"""
    for name, v, (lo, hi) in zip(names, theta, bounds, strict=True):
        tol = 1e-6 * (hi - lo)
        at_low, at_high = v - lo < tol, hi - v < tol
        if name == "packet_loss":
            at_low = False
        if at_low or at_high:
            shown = {"shadowing_std": math.exp, "packet_loss": lambda x: float(expit(x))}.get(name, float)(v)
            raise CalibrationError(f"the fit of {name} stopped on its bound ({shown:.6g}) at ref_distance {d0:g} m: "
                                   f"{_HINT[name]}; not a result")  # fmt: skip


def _standard_errors(nll: Callable[[Array], float], theta: Array, sigma: float, q: float) -> dict[str, float]:
    """From the inverse observed information, mapped from (log sigma, logit q) by the delta method;
    with q on its bound (no packet lost) the others' come from their own block and q's is 0."""
    free = [0, 1, 2] + ([3] if abs(theta[3]) < 25.0 else [])
    h = np.array([1e-3, 1e-4, 1e-4, 1e-3])[free]

    def sub(v: Array) -> float:
        full = theta.copy()
        full[free] = v
        return nll(full)

    names = ["rss_at_ref", "exponent", "shadowing_std", "packet_loss"]
    H = _hessian(sub, theta[free], h)
    try:
        variance = np.diag(np.linalg.inv(H)) if np.all(np.isfinite(H)) else np.full(len(free), np.nan)
    except np.linalg.LinAlgError:
        variance = np.full(len(free), np.nan)
    bad = [names[free[i]] for i, v in enumerate(variance) if not (np.isfinite(v) and v > 0)]
    if bad or np.any(np.linalg.eigvalsh(0.5 * (H + H.T)) <= 0):
        which = ", ".join(bad) or "a combination of the parameters"
        raise CalibrationError(f"the likelihood is flat in {which} (a singular information matrix): the data cannot "
                               "pin it, so it has no standard error; not a result")  # fmt: skip
    sd = np.sqrt(variance)
    sd_q = float(q * (1.0 - q) * sd[3]) if len(free) == 4 else 0.0
    return {"rss_at_ref": float(sd[0]), "exponent": float(sd[1]), "shadowing_std": float(sigma * sd[2]),
            "packet_loss": sd_q}  # fmt: skip


def fit_quartic(distance: Array, power: Array) -> QuarticFit:
    """Fit the quartic to readings ``power`` (mW, NaN: not heard) at horizontal distances ``distance``,
    by least squares."""
    d, z = np.asarray(distance, dtype=float).ravel(), np.asarray(power, dtype=float).ravel()
    heard = np.isfinite(z)
    if heard.sum() < 3:
        raise CalibrationError(f"{int(heard.sum())} readings heard: a fit needs at least three")
    dh, lin = d[heard], z[heard]

    def residual(p: Array) -> Array:
        peak, rng = p
        return np.where(dh < rng, peak * (1.0 - (dh / rng) ** 2) ** 2, 0.0) - lin

    start = np.array([max(float(lin.max()), 1e-12), max(float(dh.max()) * 1.05, 1e-3)])  # inside the bounds
    res = optimize.least_squares(residual, start, bounds=([0.0, 1e-6], [np.inf, np.inf]), x_scale=start)
    peak, rng = (float(v) for v in res.x)
    if not (peak > 1e-6 * np.abs(lin).max() and rng > 1e-5 and math.isfinite(peak) and math.isfinite(rng)):
        raise CalibrationError(f"the quartic's fit stopped at peak {peak:.3g} mW, range {rng:.3g} m: no quartic "
                               "fits these readings; not a result")  # fmt: skip
    return QuarticFit(peak, rng, float(np.sqrt(np.mean(res.fun**2))), int(np.sum(dh >= rng)),
                      int(np.sum(d[~heard] < rng)))  # fmt: skip


def heard_share(D: np.ndarray, heard: np.ndarray) -> tuple[list[float], ...]:
    """The share of readings heard in 20 distance bins of equal count: bin medians, shares, and the
    distances from each share to its 95 % (Clopper-Pearson) interval's ends."""
    from scipy import stats

    edges = np.quantile(D, np.linspace(0, 1, 21))
    which = np.clip(np.searchsorted(edges, D, side="right") - 1, 0, edges.size - 2)
    mid, share, low, high = [], [], [], []
    for i in range(edges.size - 1):
        inside = which == i
        n, k = int(inside.sum()), int(heard[inside].sum())
        if n == 0:
            continue
        ci = stats.binomtest(k, n).proportion_ci()
        mid.append(float(np.median(D[inside])))
        share.append(k / n)
        low.append(k / n - ci.low)
        high.append(ci.high - k / n)
    return mid, share, low, high
