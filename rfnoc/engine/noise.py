"""Per-run noise, compiled: the formulas of :mod:`rfnoc.core.noise`, drawing from the run's PCG64
state ``st`` (:mod:`rfnoc.engine.random`) in the order of its stream layout (version 2: what is
used, as it is used)."""

from __future__ import annotations

import math

import numpy as np

from . import random
from .jit import inlined_step, step

GAUSSIAN, BOUNDED = 0, 1


@inlined_step
def actuator(st, kind: int, mean: float, scale: float):
    """Wheel noise (xi_R, xi_L): two standard normals, and for the ball a uniform for its radius."""
    n0, n1 = random.standard_normal(st), random.standard_normal(st)
    if kind == GAUSSIAN:
        return mean + scale * n0, mean + scale * n1
    u0 = random.next_double(st)
    norm = math.sqrt(0.0 + ((0.0 + n0 * n0) + n1 * n1))
    k = scale * math.sqrt(u0)
    return mean + k * (n0 / norm), mean + k * (n1 / norm)


@step
def measurement(st, kind: int, mean: float, scale: float, heard_ids: np.ndarray, count: int, work: np.ndarray,
                out: np.ndarray) -> None:  # fmt: skip
    """Add the reading noise of the ``count`` heard sensors ``heard_ids[:count]`` (ascending) to ``out``:
    one standard normal each, and for the ball a uniform for its radius."""
    if kind == GAUSSIAN:
        for a in range(count):
            out[heard_ids[a]] += mean + scale * random.standard_normal(st)
        return
    s2 = 0.0
    for a in range(count):
        work[a] = random.standard_normal(st)
        s2 += work[a] * work[a]
    if count == 0:
        return
    norm = math.sqrt(s2)
    radius = scale * (random.next_double(st) ** (1.0 / count))
    sc = radius / (norm if norm > 0 else 1.0)
    for a in range(count):
        out[heard_ids[a]] += mean + sc * work[a]


@step
def variance(kind: int, scale: float, dim: int) -> float:
    """Per-component variance of a dim-dimensional draw (ball: radius^2 / (dim + 2))."""
    s2 = scale * scale
    if kind == GAUSSIAN:
        return s2
    return s2 / (dim + 2.0)
