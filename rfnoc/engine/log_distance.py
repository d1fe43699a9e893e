"""The log-distance path-loss model (scenario ``sensing.model: log_distance``), compiled: the mean
RSS of sensor j at horizontal squared distance d2, rss + offset_j - 5 n log10((d2 + h_j^2) / d0^2)
(dBm), the slope factor c of its gradient, d mean / d(x, y) = c (dx, dy) = -10 n / (ln 10 D^2)
(dx, dy), and the probability that its packet is heard, (1 - loss) Phi((mean - sensitivity) / std).
The formulas of :class:`rfnoc.core.sensing.PathLoss`; the mean is computed as level_j - a ln D^2
(a = 5 n / ln 10, level_j = rss + offset_j + a ln d0^2), one natural logarithm: glibc's log10 is a
log and more, and the radio takes one per sensor in reach per step.
"""

from __future__ import annotations

import math

import numpy as np

from .jit import step

LN10 = math.log(10.0)
SQRT2 = math.sqrt(2.0)

# Phi and its density at knots 1/64 apart on [-9, 9], for the bound's P_d (probability_of_bound):
# cubic Hermite between knots is within 2e-10 of Phi (tested), where libm's erfc, slow in the tails
# (about 40 ns there), cost half of a radio run computing the expected information of every sensor
# in reach at every step. Phi(-9) = 1e-19: 0 and 1 beyond.
STEP, LOW, KNOTS, KNOTS_PER_UNIT = 1.0 / 64.0, -9.0, 18 * 64 + 1, 64.0
_Z = LOW + STEP * np.arange(KNOTS)
PHI = np.array([0.5 * math.erfc(-z / SQRT2) for z in _Z])  # libm's erfc: no scipy.special to import for a run
PDF = np.exp(-0.5 * _Z * _Z) / math.sqrt(2.0 * math.pi)


@step
def mean(level: float, a: float, h2: float, d2: float) -> float:
    return level - a * math.log(d2 + h2)


@step
def slope(a: float, h2: float, d2: float) -> float:
    return -2.0 * a / (d2 + h2)


@step
def reading_variance(sigma: float, quantization: float) -> float:
    """What the estimators take for a reading's variance: the shadowing's, and rounding's q^2 / 12."""
    return sigma * sigma + quantization * quantization / 12.0


@step
def probability(mean_rss: float, sensitivity: float, sigma: float, loss: float) -> float:
    return (1.0 - loss) * 0.5 * math.erfc(-(mean_rss - sensitivity) / (sigma * SQRT2))


@step
def normal_cdf(z: float) -> float:
    """Phi(z) by cubic Hermite interpolation of the table (within 2e-10)."""
    if z <= LOW:
        return 0.0
    t = (z - LOW) * KNOTS_PER_UNIT
    i = int(t)
    if i >= KNOTS - 1:
        return 1.0
    u = t - i
    u2 = u * u
    u3 = u2 * u
    return ((2.0 * u3 - 3.0 * u2 + 1.0) * PHI[i] + (u3 - 2.0 * u2 + u) * STEP * PDF[i]
            + (3.0 * u2 - 2.0 * u3) * PHI[i + 1] + (u3 - u2) * STEP * PDF[i + 1])  # fmt: skip


@step
def probability_of_bound(mean_rss: float, sensitivity: float, inv_sigma: float, loss: float) -> float:
    """P_d for the bound's expected information: :func:`probability` with Phi from the table (and
    the shadowing std's reciprocal: a division per sensor per step costs too)."""
    return (1.0 - loss) * normal_cdf((mean_rss - sensitivity) * inv_sigma)
