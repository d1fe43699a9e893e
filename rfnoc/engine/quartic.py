"""The paper's sensing model (eqs. 5-6), compiled: rho = k (d^2 - range^2)^2 within range, k = peak / range^4.

A sensing model answers what the estimators ask: is a sensor at squared distance d2 heard,
the mean reading there, and the slope factor c of its gradient, d rho / d(x, y) = c (dx, dy).
"""

from __future__ import annotations

from .jit import step


@step
def heard(d2: float, range2: float) -> bool:
    return d2 <= range2


@step
def mean(d2: float, range2: float, k: float) -> float:
    if d2 <= range2:
        return k * ((d2 - range2) * (d2 - range2))
    return 0.0


@step
def slope(d2: float, range2: float, k: float) -> float:
    if d2 <= range2:
        return 4.0 * k * (d2 - range2)
    return 0.0
