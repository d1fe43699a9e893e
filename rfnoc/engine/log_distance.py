"""The log-distance path-loss model (scenario ``sensing.model: log_distance``), compiled: the mean
RSS of sensor j at horizontal squared distance d2, rss + offset_j - 5 n log10((d2 + h_j^2) / d0^2)
(dBm), the slope factor c of its gradient, d mean / d(x, y) = c (dx, dy) = -10 n / (ln 10 D^2)
(dx, dy), and the probability that its packet is heard, (1 - loss) Phi((mean - sensitivity) / std).
The formulas of :class:`rfnoc.core.sensing.PathLoss`."""

from __future__ import annotations

import math

from .jit import inlined

LN10 = math.log(10.0)
SQRT2 = math.sqrt(2.0)


@inlined
def mean(rss: float, offset: float, n5: float, d0sq: float, h2: float, d2: float) -> float:
    return rss + offset - n5 * math.log10((d2 + h2) / d0sq)


@inlined
def slope(n5: float, h2: float, d2: float) -> float:
    return -2.0 * n5 / (LN10 * (d2 + h2))


@inlined
def reading_variance(sigma: float, quantization: float) -> float:
    """What the estimators take for a reading's variance: the shadowing's, and rounding's q^2 / 12."""
    return sigma * sigma + quantization * quantization / 12.0


@inlined
def probability(mean_rss: float, sensitivity: float, sigma: float, loss: float) -> float:
    return (1.0 - loss) * 0.5 * math.erfc(-(mean_rss - sensitivity) / (sigma * SQRT2))
