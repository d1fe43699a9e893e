"""Range-limited RF signal strength (paper eqs. 5-6) and its gradient; the log-distance radio in
:mod:`.log_distance`.

Functions broadcast: positions ``[..., 2]`` against sensors ``[S, 2]`` give ``[..., S]``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from .log_distance import PathLoss, half_heard_distance, mean_rss  # noqa: F401 - re-exported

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
