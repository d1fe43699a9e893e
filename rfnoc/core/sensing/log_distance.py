"""The log-distance path-loss radio: its mean RSS, defined once here for the numpy oracle, the
scenario and calibration (the compiled engine's jitted copy, :mod:`rfnoc.engine.log_distance`, is
pinned to it by a test)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def mean_rss(D: Array | float, level: Array | float, exponent: float, ref_distance: float) -> Array:
    """The mean RSS (dBm) at 3-D distance ``D`` (m): ``level - 10 n log10(D / d0)``; ``level`` is the
    RSS at ``d0`` (plus a sensor's offset)."""
    return level - 10.0 * exponent * np.log10(np.asarray(D) / ref_distance)


def half_heard_distance(level: Array | float, sensitivity: float, exponent: float, ref_distance: float) -> Array:
    """The 3-D distance at which the mean RSS equals ``sensitivity`` (half the packets above the loss
    are heard): :func:`mean_rss` solved for D."""
    return ref_distance * 10.0 ** ((np.asarray(level) - sensitivity) / (10.0 * exponent))


@dataclass(frozen=True)
class PathLoss:
    """The log-distance path-loss model (scenario ``sensing.model: log_distance``), in dBm.

    Mean RSS of sensor j at 3-D distance D_j = sqrt(d^2 + h_j^2): ``rss_at_ref + offset_j - 10 n
    log10(D_j / d0)``; a reading adds log-normal shadowing (std ``shadowing_std``, exponentially
    correlated over ``correlation_distance`` m of path, 0: white); a packet is heard when its RSS is
    at or above ``sensitivity`` and it is not lost (``packet_loss``), so P_d = (1 - loss) Phi((mean -
    sensitivity) / std). Readings are rounded to ``quantization`` dB (0: not). ``offsets`` are the
    sensors' known calibration offsets (the estimators use them); ``offset_std`` draws further,
    unknown ones once per run."""

    rss_at_ref: float
    ref_distance: float
    exponent: float
    shadowing_std: float
    correlation_distance: float
    sensitivity: float
    packet_loss: float
    quantization: float
    heights: Array  # [S], m
    offsets: Array  # [S], dB, known
    offset_std: float = 0.0

    def reading_variance(self) -> float:
        """What the estimators take for a reading's variance: shadowing, and the rounding's q^2 / 12."""
        return self.shadowing_std**2 + self.quantization**2 / 12.0

    def mean(self, d2: Array) -> Array:
        """Mean RSS ``[..., S]`` at squared horizontal distances ``d2[..., S]``."""
        D = np.sqrt(d2 + self.heights**2)
        return mean_rss(D, self.rss_at_ref + self.offsets, self.exponent, self.ref_distance)

    def slope(self, d2: Array) -> Array:
        """c with d mean / d(x, y) = c (x - x_j, y - y_j): -10 n / (ln 10 D^2)."""
        return -10.0 * self.exponent / (np.log(10.0) * (d2 + self.heights**2))

    def detection_probability(self, d2: Array) -> Array:
        from scipy.special import ndtr

        return (1.0 - self.packet_loss) * ndtr((self.mean(d2) - self.sensitivity) / self.shadowing_std)

    def horizontal_ranges(self) -> Array:
        """Per sensor, the horizontal distance at which half the packets above the loss are heard
        (:func:`half_heard_distance` less the sensor's height; 0 for a sensor too high to reach)."""
        d50 = half_heard_distance(self.rss_at_ref + self.offsets, self.sensitivity, self.exponent, self.ref_distance)
        return np.sqrt(np.maximum(d50 * d50 - self.heights**2, 0.0))
