"""Range-limited RF signal strength (paper eqs. 5-6) and its gradient.

Functions broadcast: positions ``[..., 2]`` against sensors ``[S, 2]`` give ``[..., S]``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Sensing:
    """Sensor field and sensing model.

    Parameters
    ----------
    positions : ndarray, shape (S, 2)
        Sensor positions in m, in id order.
    peak : float or ndarray, shape (R,)
        m_bar, the reading right at a sensor (per run in a batch of mixed scenarios).
    range : float or ndarray, shape (R,)
        d_bar, the sensing range in m.
    """

    positions: Array
    peak: float | Array
    range: float | Array
    path_loss: PathLoss | None = None  # log_distance; then ``range`` is the emergent one (50 % heard)

    @property
    def model(self) -> str:
        """The scenario's ``sensing.model``: which of the compiled engine's models (``engine.sensing``)."""
        return "quartic" if self.path_loss is None else "log_distance"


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
        D2 = d2 + self.heights**2
        return self.rss_at_ref + self.offsets - 5.0 * self.exponent * np.log10(D2 / self.ref_distance**2)

    def slope(self, d2: Array) -> Array:
        """c with d mean / d(x, y) = c (x - x_j, y - y_j): -10 n / (ln 10 D^2)."""
        return -10.0 * self.exponent / (np.log(10.0) * (d2 + self.heights**2))

    def detection_probability(self, d2: Array) -> Array:
        from scipy.special import ndtr

        return (1.0 - self.packet_loss) * ndtr((self.mean(d2) - self.sensitivity) / self.shadowing_std)


@dataclass(frozen=True)
class Detection:
    """The probability P_d(d) that a sensor at distance d is heard: ``hard`` (d <= range, the paper's)
    or a ``logistic`` edge of ``width`` m around the range; either times ``1 - miss``."""

    kind: Literal["hard", "logistic"] = "hard"
    width: float = 0.0
    miss: float = 0.0


def detection_probability(detection: Detection, d2: Array, range_: Array | float) -> Array:
    """P_d at squared distance d2 (the compiled engine's :mod:`rfnoc.engine.detection`, in numpy)."""
    if detection.kind == "hard":
        p = np.where(d2 <= np.asarray(range_) ** 2, 1.0, 0.0)
    else:
        with np.errstate(over="ignore"):
            p = 1.0 / (1.0 + np.exp((np.sqrt(d2) - range_) / detection.width))
    return (1.0 - detection.miss) * p


def offsets(sensing: Sensing, p: Array) -> Array:
    """Robot-minus-sensor offsets ``[..., S, 2]`` for positions ``p[..., 2]``."""
    return p[..., None, :] - sensing.positions


def in_range(d2: Array, range2: Array | float) -> NDArray[np.bool_]:
    """The robot hears a sensor when their distance is at most the range (inclusive)."""
    return d2 <= range2


def rho(d2: Array, range2: Array | float, k: Array | float) -> Array:
    """Signal strength from squared distance: ``k (d^2 - range^2)^2`` in range, else 0; ``k = peak / range^4``."""
    return np.where(in_range(d2, range2), k * (d2 - range2) ** 2, 0.0)


def rho_slope(d2: Array, range2: Array | float, k: Array | float) -> Array:
    """The factor c with ``d rho / d(x, y) = c (x - x_j, y - y_j)``: ``4 k (d^2 - range^2)`` in range, else 0.

    It vanishes at d = 0 and at the rim, where a sensor carries no information.
    """
    return np.where(in_range(d2, range2), 4.0 * k * (d2 - range2), 0.0)


def range_terms(sensing: Sensing) -> tuple[Array | float, Array | float]:
    """``range^2`` and ``k = peak / range^4``, computed the way the engine does."""
    range2 = sensing.range * sensing.range
    return range2, sensing.peak / (range2 * range2)


def signal_strength(sensing: Sensing, d2: Array) -> Array:
    """rho as a function of squared distance: ``peak/range^4 (d^2 - range^2)^2`` inside range, else 0."""
    return rho(d2, *range_terms(sensing))


def signal_gradient(sensing: Sensing, delta: Array) -> Array:
    """d rho / d(x, y) ``[..., S, 2]`` given robot-minus-sensor offsets ``delta[..., S, 2]``."""
    return rho_slope(np.sum(delta**2, axis=-1), *range_terms(sensing))[..., None] * delta


def visible(sensing: Sensing, p: Array) -> NDArray[np.bool_]:
    """Boolean ``[..., S]``: sensors within range (d <= range, inclusive) of positions ``p``."""
    return in_range(np.sum(offsets(sensing, p) ** 2, axis=-1), sensing.range * sensing.range)
