"""Range-limited RF signal strength (paper eqs. 5-6) and its gradient.

Functions broadcast: positions ``[..., 2]`` against sensors ``[S, 2]`` give ``[..., S]``.
"""

from __future__ import annotations

from dataclasses import dataclass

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


def offsets(sensing: Sensing, p: Array) -> Array:
    """Robot-minus-sensor offsets ``[..., S, 2]`` for positions ``p[..., 2]``."""
    return p[..., None, :] - sensing.positions


def rho(d2: Array, range2: Array | float, k: Array | float) -> Array:
    """``k (d^2 - range^2)^2`` inside range, else 0, with ``k = peak / range^4`` (the engine's form)."""
    return np.where(d2 <= range2, k * (d2 - range2) ** 2, 0.0)


def signal_strength(sensing: Sensing, d2: Array) -> Array:
    """rho as a function of squared distance: ``peak/range^4 (d^2 - range^2)^2`` inside range, else 0."""
    R2 = sensing.range * sensing.range
    return rho(d2, R2, sensing.peak / (R2 * R2))


def gradient_scale(sensing: Sensing, d2: Array) -> Array:
    """The factor c with ``d rho / d(x, y) = c (x - x_j, y - y_j)``: ``4 peak/range^4 (d^2 - range^2)``
    inside range, else 0. It vanishes at d = 0 and at the rim, where a sensor carries no information.
    """
    R2 = sensing.range * sensing.range
    return np.where(d2 <= R2, 4.0 * sensing.peak / (R2 * R2) * (d2 - R2), 0.0)


def signal_gradient(sensing: Sensing, delta: Array) -> Array:
    """d rho / d(x, y) ``[..., S, 2]`` given robot-minus-sensor offsets ``delta[..., S, 2]``."""
    return gradient_scale(sensing, np.sum(delta**2, axis=-1))[..., None] * delta


def visible(sensing: Sensing, p: Array) -> Array:
    """Boolean ``[..., S]``: sensors within range (d <= range, inclusive) of positions ``p``."""
    d2 = np.sum(offsets(sensing, p) ** 2, axis=-1)
    return d2 <= sensing.range * sensing.range
