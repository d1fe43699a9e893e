"""The sensing-model seam of the engine: every step and estimator asks these questions (is a sensor
heard, with what probability, its mean reading, the slope of that mean), and each model (one file,
like ``quartic``; detection in ``detection``) answers them.

A :class:`Field` carries the sensors and the run's sensing parameters through the loop.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from . import detection, quartic
from .jit import inlined

QUARTIC = 0  # sensing.model in the scenario (the paper's)


class Field(NamedTuple):
    """Sensor positions and one run's sensing model: mean-reading model, range, gain, detection."""

    sx: np.ndarray
    sy: np.ndarray
    model: int
    range_: float
    range2: float
    k: float  # peak / range^4
    detection: int
    width: float
    miss: float


@inlined
def heard(kind: int, d2: float, range2: float) -> bool:
    """Whether a sensor at squared distance d2 is heard under the hard rule (d <= range)."""
    return quartic.heard(d2, range2)


@inlined
def mean(kind: int, d2: float, range2: float, k: float) -> float:
    """The mean reading of a sensor at squared distance d2."""
    return quartic.mean(d2, range2, k)


@inlined
def slope(kind: int, d2: float, range2: float, k: float) -> float:
    """c in d mean / d(x, y) = c (x - x_j, y - y_j)."""
    return quartic.slope(d2, range2, k)


@inlined
def probability(f: Field, d2: float) -> float:
    """P_d: the probability that a sensor at squared distance d2 is heard."""
    return detection.probability(f.detection, d2, f.range_, f.range2, f.width, f.miss)
