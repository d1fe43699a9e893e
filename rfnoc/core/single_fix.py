"""How well one sample can fix a position: the Fisher information of one sample's readings and of its
heard set, per sensor, at positions in the plane (the bound maps of ``rfnoc map`` and the objective of
``rfnoc design``).

With the 2-D position p as the parameter and sensor j at distance d_j:

- the readings: J_z = sum_j P_d,j g_j g_j' / var, g_j = d mean_j / dp = c_j (p - s_j), the expected
  information of a reading heard with probability P_d,j (the PCRB's J_z, :func:`rfnoc.core.pcrb.readings_information`);
- the heard set: J_h = sum_j h_j h_j' / (P_d,j (1 - P_d,j)), h_j = d P_d,j / dp, the Fisher information of
  the Bernoulli "heard or not" (zero where a sensor is heard, or missed, with certainty, and for the
  hard edge, whose information is not a regular likelihood's: it sits on the rim alone).

The bound of a single fix is sqrt(trace J^-1), infinite where J is singular (fewer than two sensors
with information, or all of them on one line through p). Entries of a 2x2 symmetric matrix are kept
as (xx, xy, yy) in the last axis.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from .model import Model
from .sensing import PathLoss, detection_probability, range_terms, rho_slope

Array = NDArray[np.float64]
SINGULAR = 1e-12  # det J <= SINGULAR (trace J)^2: no fix (a condition number past 1e12)


def readings_weight(model: Model, d2: Array, path_loss: PathLoss | None = None) -> tuple[Array, Array, Array]:
    """At squared distances ``d2`` ``[..., S]``: the weight w = P_d c^2 / var of each reading's information
    (J_z = w (p - s)(p - s)'), the slope factor c (d mean / dp = c (p - s)) and P_d; ``path_loss`` the radio's
    (default the model's, None for the quartic)."""
    pl = model.sensing.path_loss if path_loss is None else path_loss
    if pl is not None:  # log_distance: its slope and P_d, the shadowing (and rounding) as noise
        c, pd = pl.slope(d2), pl.detection_probability(d2)
        return pd * c * c / pl.reading_variance(), c, pd
    range2, k = range_terms(model.sensing)
    c = rho_slope(d2, range2, k)
    pd = detection_probability(model.detection, d2, model.sensing.range)
    return pd * c * c / model.measurement_noise.variance(1), c, pd


def sensor_information(model: Model, positions: Array, sensors: Array | None = None) -> tuple[Array, Array, Array]:
    """Per position ``[..., 2]`` and sensor (``sensors`` ``[S, 2]``, default the model's, with the model's
    heights): the readings' information ``[..., S, 3]``, the heard set's ``[..., S, 3]`` and P_d ``[..., S]``."""
    s = model.sensing
    where = s.positions if sensors is None else np.asarray(sensors, dtype=float)
    delta = np.asarray(positions, dtype=float)[..., None, :] - where
    d2 = np.sum(delta**2, axis=-1)
    pl = s.path_loss
    if pl is not None and sensors is not None:  # candidates: the scenario's height (the first sensor's), no offsets
        pl = replace(pl, heights=np.full(where.shape[0], pl.heights[0]), offsets=np.zeros(where.shape[0]))
    readings, c, pd = readings_weight(model, d2, pl)
    if pl is not None:
        z = (pl.mean(d2) - pl.sensitivity) / pl.shadowing_std
        h = (1.0 - pl.packet_loss) * np.exp(-0.5 * z * z) / np.sqrt(2.0 * np.pi) * c / pl.shadowing_std
    else:
        h = np.zeros_like(d2)
        if model.detection.kind == "logistic":  # dP/dd = -(1 - miss) s (1 - s) / width, along (p - s_j) / d
            w, m = model.detection.width, model.detection.miss
            edge = pd / (1.0 - m)
            d = np.sqrt(d2)
            h = np.where(d > 0, -(1.0 - m) * edge * (1.0 - edge) / (w * np.where(d > 0, d, 1.0)), 0.0)
    spread = pd * (1.0 - pd)
    heard = np.where(spread > 0, h * h / np.where(spread > 0, spread, 1.0), 0.0)
    outer = np.stack([delta[..., 0] ** 2, delta[..., 0] * delta[..., 1], delta[..., 1] ** 2], axis=-1)
    return readings[..., None] * outer, heard[..., None] * outer, pd


def bound(J: Array) -> Array:
    """sqrt(trace J^-1) of 2x2 informations ``[..., 3]`` (xx, xy, yy); inf where J is singular."""
    trace, det = J[..., 0] + J[..., 2], J[..., 0] * J[..., 2] - J[..., 1] ** 2
    ok = det > SINGULAR * trace * trace
    return np.where(ok, np.sqrt(np.where(ok, trace, 1.0) / np.where(ok, det, 1.0)), np.inf)


def at_least(pd: Array, counts: int = 3) -> Array:
    """P(at least 1, ..., ``counts`` sensors heard) ``[counts, ...]`` from P_d ``[..., S]``, the sensors
    heard independently (the Poisson-binomial distribution, by its recursion over sensors)."""
    p = np.zeros((counts + 1, *pd.shape[:-1]))  # P(n heard) for n < counts, then P(n >= counts)
    p[0] = 1.0
    for j in range(pd.shape[-1]):
        q = pd[..., j]
        top = p[counts] + q * p[counts - 1]
        p[1:counts] = p[1:counts] * (1.0 - q) + p[: counts - 1] * q
        p[0] = p[0] * (1.0 - q)
        p[counts] = top
    return np.array([1.0 - p[:n].sum(axis=0) for n in range(1, counts + 1)])
