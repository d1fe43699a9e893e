"""Filter consistency (Bar-Shalom, Li & Kirubarajan 2001, ch. 5.4): NEES and NIS against their
chi-square bands.

For a consistent filter, NEES_k = e' P^-1 e is chi-square with 3 degrees of freedom (the pose),
NIS_k = nu' S^-1 nu chi-square with as many as sensors heard; averaged over M independent runs,
M x the average is chi-square with 3 M (or sum of heard) degrees of freedom. The bands are the
two-sided 95 % intervals of these laws (scipy's chi-square quantiles; tested against scipy.stats.chi2).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]
POSE_DOF = 3
LEVEL = 0.95


def band(dof: Array | float, level: float = LEVEL) -> tuple[Array, Array]:
    """The two-sided ``level`` interval of chi-square with ``dof`` degrees of freedom (NaN for dof 0).

    Many integer dof (numbers of sensors heard, over a whole sweep) are looked up in a table of
    0 .. max: the quantile function costs microseconds per call."""
    dof = np.asarray(dof, dtype=float)
    if dof.size > 64 and np.all((dof >= 0) & (dof == np.round(dof))) and dof.max() < dof.size:
        lo, hi = _band(np.arange(int(dof.max()) + 1, dtype=float), level)
        index = dof.astype(np.int64)
        return lo[index], hi[index]
    return _band(dof, level)


def _band(dof: Array, level: float) -> tuple[Array, Array]:
    # scipy.special's inverse survival function (scipy.stats.chi2.ppf's, without importing scipy.stats,
    # which takes half a second of every command)
    from scipy.special import chdtri

    with np.errstate(invalid="ignore"):
        good = dof > 0
        safe = np.where(good, dof, 1)
        lo = np.where(good, chdtri(safe, (1 + level) / 2), np.nan)
        hi = np.where(good, chdtri(safe, (1 - level) / 2), np.nan)
    return lo, hi


def averaged_band(dof: Array | float, runs: Array | int, level: float = LEVEL) -> tuple[Array, Array]:
    """The band of the average of ``runs`` independent chi-square(dof) values: chi2(runs dof) / runs."""
    runs = np.asarray(runs, dtype=float)
    lo, hi = band(np.asarray(dof, dtype=float) * runs, level)
    return lo / runs, hi / runs


def inside(value: Array, lo: Array, hi: Array) -> NDArray[np.bool_]:
    """lo <= value <= hi; NaN (nothing to test, or a blown-up filter) is not inside."""
    with np.errstate(invalid="ignore"):
        return (value >= lo) & (value <= hi)


def nees_in_band(nees: Array, dof: int = POSE_DOF) -> Array:
    """Per run (rows): the share of steps whose NEES lies inside the 95 % chi-square(``dof``) band."""
    lo, hi = band(dof)
    return inside(nees, lo, hi).mean(axis=-1)


def estimated_dof(motion: str) -> int:
    """The dimensions of the pose an estimator estimates: all 3, or a tag's position (its motion not the
    inputs: random_walk, constant_velocity)."""
    return POSE_DOF if motion == "inputs" else 2


def position_nees(estimate: Array, covariance: Array, truth: Array) -> Array:
    """e' P_pp^-1 e of the position alone, ``[..., N]`` from ``[..., N, 3]`` and ``[..., N, 3, 3]``."""
    e = estimate[..., :2] - truth[..., :2]
    P = covariance[..., :2, :2]
    det = P[..., 0, 0] * P[..., 1, 1] - P[..., 0, 1] * P[..., 1, 0]
    q = P[..., 1, 1] * e[..., 0] ** 2 - 2.0 * P[..., 0, 1] * e[..., 0] * e[..., 1] + P[..., 0, 0] * e[..., 1] ** 2
    return q / det


def nis_in_band(nis: Array, dof: Array) -> Array:
    """Per run: the share of the steps with something heard whose NIS lies inside its chi-square(dof) band."""
    lo, hi = band(dof)
    heard = dof > 0
    with np.errstate(invalid="ignore"):
        return np.sum(inside(nis, lo, hi) & heard, axis=-1) / np.sum(heard, axis=-1)


def nis_per_dof(nis: Array, dof: Array) -> Array:
    """Per run: the NIS summed over the steps with something heard over the degrees of freedom summed,
    1 for a consistent filter (the time average of Bar-Shalom's test, for a varying heard set)."""
    heard = dof > 0
    with np.errstate(invalid="ignore"):
        return np.sum(np.where(heard, nis, 0.0), axis=-1) / np.sum(np.where(heard, dof, 0.0), axis=-1)
