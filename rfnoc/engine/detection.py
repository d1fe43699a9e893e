"""Detection models, compiled: the probability P_d(d) that a sensor at distance d is heard.

``hard`` is the paper's (heard exactly when d <= range); ``logistic`` is a smooth edge of width
``width`` around the range, ``1 / (1 + exp((d - range) / width))``. Either is scaled by
``1 - miss``, a missed-detection probability inside range. The simulated truth draws heard /
not heard from P_d; the estimators that use negative information use the same P_d in their
likelihood, through :func:`log_heard` / :func:`log_not_heard`.
"""

from __future__ import annotations

import math

from .jit import step

HARD, LOGISTIC = 0, 1  # sensing.detection.model in the scenario
# The filters' floor on P_d and 1 - P_d: their model allows one mistaken detection in a million,
# so a particle (or a Gaussian) on the wrong side of the rim is weighted down, never to zero.
FLOOR = 1e-6
# The logistic edge as the Gaussian filters' probit sees it: logistic(t) ~ Phi(t / 1.702), within 0.01 everywhere
LOGISTIC_AS_PROBIT = 1.702


@step
def probability(kind: int, d2: float, range_: float, range2: float, width: float, miss: float) -> float:
    if kind == HARD:
        p = 1.0 if d2 <= range2 else 0.0
    else:
        p = 1.0 / (1.0 + math.exp((math.sqrt(d2) - range_) / width))
    return (1.0 - miss) * p


@step
def is_random(kind: int, miss: float) -> bool:
    """Whether hearing needs a draw (else a sensor is heard exactly when within range)."""
    return kind != HARD or miss > 0.0


@step
def log_heard(p: float) -> float:
    return math.log(max(p, FLOOR))


@step
def log_not_heard(p: float) -> float:
    return math.log(max(1.0 - p, FLOOR))
