"""Choosing n sensor positions out of C candidates so that the single-fix bound along a path is small
(``rfnoc design``): a greedy pass, then swaps until none improves.

The information of a layout at a path point is the sum of its sensors' (:mod:`.single_fix`), so a
layout's bound at every point is a sum and one 2x2 inverse, and all C candidates are tried at once.
The objective is the worst (or mean) bound over the points, ties broken by the mean; a small prior
information (``prior``, 1 / m^2: "somewhere in the field") keeps the bounds of layouts too small to
fix a position finite, so that the greedy pass can still tell its first choices apart.
Greedy then 1-swap local search is the classic heuristic for sensor selection (e.g. Krause, Singh &
Guestrin 2008); the worst-case bound is not submodular, so neither step is guaranteed optimal, and the
bound with every candidate used is what no choice of n can beat.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .single_fix import bound

Array = NDArray[np.float64]
IMPROVES = 1e-9  # relative: a swap must lower the objective by more than this
MAX_PASSES = 100  # of swaps over every chosen position (a pass without a better swap ends it sooner)


def scores(total: Array, objective: str) -> tuple[Array, Array]:
    """The (objective, mean) of layouts whose information along the path is ``total`` ``[..., K, 3]``."""
    b = bound(total)
    mean = np.mean(b, axis=-1)
    return (np.max(b, axis=-1) if objective == "worst" else mean), mean


def _best(value: Array, mean: Array) -> int:
    """The index with the least value, ties (within :data:`IMPROVES`) to the least mean."""
    low = np.min(value)
    tied = np.flatnonzero(value <= low + IMPROVES * abs(low))
    return int(tied[np.argmin(mean[tied])])


def _better(a: tuple[float, float], b: tuple[float, float]) -> bool:
    """Objective, then mean: lower by more than :data:`IMPROVES`."""
    if a[0] < b[0] * (1 - IMPROVES):
        return True
    return bool(a[0] <= b[0] * (1 + IMPROVES) and a[1] < b[1] * (1 - IMPROVES))


def choose(info: Array, n: int, objective: str, prior: float) -> Array:
    """Indices ``[n]`` (sorted) of the candidates, from their information ``[C, K, 3]`` along the path; the
    prior (> 0) keeps every layout's bound finite, so that ties are only ties."""
    assert prior > 0
    C = info.shape[0]
    base = np.zeros(info.shape[1:])
    base[:, 0] = base[:, 2] = prior
    chosen: list[int] = []
    total = base.copy()
    for _ in range(n):  # greedy: the candidate that lowers the objective most
        value, mean = scores(total + info, objective)
        value[chosen], mean[chosen] = np.inf, np.inf
        j = _best(value, mean)
        chosen.append(j)
        total += info[j]
    value0, mean0 = scores(total, objective)
    current = (float(value0), float(mean0))
    for _ in range(MAX_PASSES):  # swaps: each chosen one against every other candidate, the best swap taken
        improved = False
        for i in range(n):
            rest = total - info[chosen[i]]
            value, mean = scores(rest + info, objective)
            value[chosen], mean[chosen] = np.inf, np.inf
            j = _best(value, mean)
            if _better((value[j], mean[j]), current):
                chosen[i], total, current = j, rest + info[j], (float(value[j]), float(mean[j]))
                improved = True
        if not improved:
            break
    assert len(set(chosen)) == n <= C
    return np.sort(np.array(chosen))
