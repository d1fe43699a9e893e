"""The sensing-model seam of the engine: every step and estimator asks these three questions,
and each model (one file, like ``quartic``) answers them; ``kind`` picks the model."""

from __future__ import annotations

from . import quartic
from .jit import inlined

QUARTIC = 0  # sensing.model in the scenario (the paper's)


@inlined
def heard(kind: int, d2: float, range2: float) -> bool:
    """Whether a sensor at squared distance d2 is heard (the simulated truth's rule)."""
    return quartic.heard(d2, range2)


@inlined
def mean(kind: int, d2: float, range2: float, k: float) -> float:
    """The mean reading of a sensor at squared distance d2."""
    return quartic.mean(d2, range2, k)


@inlined
def slope(kind: int, d2: float, range2: float, k: float) -> float:
    """c in d mean / d(x, y) = c (x - x_j, y - y_j)."""
    return quartic.slope(d2, range2, k)
