"""The sensing-model seam of the engine: every step and estimator asks these questions (is a sensor
heard, with what probability, its mean reading, the slope of that mean), and each model (one file,
like ``quartic``; detection in ``detection``) answers them.

A :class:`Field` carries the sensors and the run's sensing parameters through the loop.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from . import detection, log_distance, quartic
from .jit import step

QUARTIC, LOG_DISTANCE = 0, 1  # sensing.model in the scenario (quartic: the paper's)
_EMPTY = np.zeros(0)


class Field(NamedTuple):
    """Sensor positions and one run's sensing model: mean-reading model, range, gain, detection;
    for log_distance its parameters (dBm, m), per-sensor squared heights and known offsets, and the
    readings' variance the estimators assume."""

    sx: np.ndarray
    sy: np.ndarray
    model: int
    range_: float  # quartic: d_bar; log_distance: the emergent range (50 % heard)
    range2: float
    k: float  # peak / range^4
    detection: int
    width: float
    miss: float
    a: float = 0.0  # 5 n / ln 10: the mean is level_j - a ln(d2 + h_j^2) (log_distance.mean)
    sigma: float = 1.0  # shadowing std, dB
    sensitivity: float = 0.0
    loss: float = 0.0
    h2: np.ndarray = _EMPTY
    level: np.ndarray = _EMPTY  # rss + offset_j (the known one) + a ln d0^2


@step
def heard(kind: int, d2: float, range2: float) -> bool:
    """Whether a sensor at squared distance d2 is heard under the quartic's hard rule (d <= range)."""
    return quartic.heard(d2, range2)


@step
def mean(f: Field, j: int, d2: float) -> float:
    """The mean reading of sensor j at squared distance d2."""
    if f.model == LOG_DISTANCE:
        return log_distance.mean(f.level[j], f.a, f.h2[j], d2)
    return quartic.mean(d2, f.range2, f.k)


@step
def slope(f: Field, j: int, d2: float) -> float:
    """c in d mean / d(x, y) = c (x - x_j, y - y_j)."""
    if f.model == LOG_DISTANCE:
        return log_distance.slope(f.a, f.h2[j], d2)
    return quartic.slope(d2, f.range2, f.k)


@step
def probability(f: Field, j: int, d2: float) -> float:
    """P_d: the probability that sensor j at squared distance d2 is heard."""
    if f.model == LOG_DISTANCE:
        return log_distance.probability(mean(f, j, d2), f.sensitivity, f.sigma, f.loss)
    return detection.probability(f.detection, d2, f.range_, f.range2, f.width, f.miss)


@step
def probability_of_bound(f: Field, j: int, d2: float) -> float:
    """P_d as the bound's expected information weighs it: log_distance's Phi from a table (within
    2e-10, see log_distance.normal_cdf), the quartic's exact."""
    if f.model == LOG_DISTANCE:
        return log_distance.probability_of_bound(mean(f, j, d2), f.sensitivity, 1.0 / f.sigma, f.loss)
    return probability(f, j, d2)


@step
def log_heard_state(f: Field, j: int, d2: float, heard: bool) -> float:
    """log of the heard state's likelihood beside the readings'. Quartic: P_d or 1 - P_d (hearing is
    drawn apart from the reading). log_distance: a heard packet's RSS is its reading, censored at the
    sensitivity, so (heard, z) has likelihood (1 - loss) N(z; mean, std^2), a constant beside the
    readings' (0 here), and a miss loss + (1 - loss) Phi((sensitivity - mean) / std) = 1 - P_d."""
    p = probability(f, j, d2)
    if f.model == LOG_DISTANCE:
        return 0.0 if heard else detection.log_not_heard(p)
    return detection.log_heard(p) if heard else detection.log_not_heard(p)


@step
def rim(f: Field, j: int) -> tuple[float, float]:
    """log_distance: sensor j's horizontal 50 % distance r and the width e of the probit in distance
    its edge is, Phi((r - d) / e), linearised at the rim (ln D about D50, D about d = r)."""
    d50sq = math.exp((f.level[j] - f.sensitivity) / f.a)
    r2 = d50sq - f.h2[j]
    if r2 <= 0.0:
        return 0.0, 0.0
    r = math.sqrt(r2)
    return r, f.sigma * d50sq / (2.0 * f.a * r)
