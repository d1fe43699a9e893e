"""The paper's sensing model (eqs. 5-6), compiled: rho = k (d^2 - range^2)^2 within range, k = peak / range^4,
heard with the detection model's P_d (:mod:`.detection`: the paper's hard rule by default), the reading
plus the scenario's measurement noise.

A sensing model is one file behind the seam of :mod:`.sensing` (its questions are documented there).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..core.sensing import Sensing
from . import detection, noise, random
from .fisher import information_terms
from .jit import jit, step


class Field(NamedTuple):
    """Sensor positions and one run's quartic: range, gain k = peak / range^4, detection model."""

    sx: np.ndarray
    sy: np.ndarray
    range_: float
    range2: float
    k: float
    detection: int  # detection.HARD | LOGISTIC
    width: float
    miss: float


def params(model) -> tuple[int, float, float]:
    """The run-independent parameters of :func:`field`, from a core Model (Python, not compiled)."""
    d = model.detection
    return (detection.HARD if d.kind == "hard" else detection.LOGISTIC), float(d.width), float(d.miss)


def example() -> Sensing:
    """One sensor of this model (for engine.warm_up: numba specialises on types, not sizes)."""
    return Sensing(np.zeros((1, 2)), 1.0, 1.0)


def draws(model) -> tuple[bool, bool]:
    """Whether a run draws from its detection stream and from its radio stream."""
    d = model.detection
    return d.kind != "hard" or d.miss > 0, False


@jit
def field(sx, sy, range_, peak, params):
    detection_kind, width, miss = params
    range2 = range_ * range_
    return Field(sx, sy, range_, range2, peak / (range2 * range2), detection_kind, width, miss)


@step
def mean(f, j, d2):
    if d2 <= f.range2:
        return f.k * ((d2 - f.range2) * (d2 - f.range2))
    return 0.0


@step
def slope(f, j, d2):
    if d2 <= f.range2:
        return 4.0 * f.k * (d2 - f.range2)
    return 0.0


@step
def slope_derivative(f, j, d2):
    return 4.0 * f.k if d2 <= f.range2 else 0.0


@step
def probability(f, j, d2):
    return detection.probability(f.detection, d2, f.range_, f.range2, f.width, f.miss)


@step
def log_heard_state(f, j, d2, heard):
    p = probability(f, j, d2)
    return detection.log_heard(p) if heard else detection.log_not_heard(p)


@step
def edge(f, j, heard):
    e = 0.0 if f.detection == detection.HARD else detection.LOGISTIC_AS_PROBIT * f.width
    return f.range_, e, f.miss


@step
def hard_edge(f):
    return f.detection == detection.HARD, f.range2, f.miss


@step
def reading_noise(f, kind, mean, scale, count):
    return mean, noise.variance(kind, scale, count)


@step
def bound_probability(f, j, d2):
    return probability(f, j, d2)


@step
def threshold(f):
    return np.nan, f.miss  # heard by distance, not by a reading's level


@step
def start(f, st, tx, ty):
    return ()  # nothing carried from sample to sample


@step
def observe(f, state, tx, ty, streams, z_noise, z, heard, heard_ids, work):
    """Hear at the truth (tx, ty): within range, or drawn from P_d on the detection stream; each heard
    sensor's reading, plus the measurement noise on the truth's stream."""
    st, det_st, _ = streams
    z_kind, z_mean, z_scale = z_noise
    random_hearing = detection.is_random(f.detection, f.miss)
    count = 0
    j00 = j01 = j11 = 0.0
    for j in range(f.sx.shape[0]):
        dx, dy = tx - f.sx[j], ty - f.sy[j]
        d2 = dx * dx + dy * dy
        if random_hearing:
            p = probability(f, j, d2)
            heard[j] = p > 0.0 and (p >= 1.0 or random.next_double(det_st) < p)
        else:
            heard[j] = d2 <= f.range2
            p = 1.0 if heard[j] else 0.0  # the hard rule's P_d (the slope is 0 beyond the range)
        a, c, e = information_terms(slope(f, j, d2), p, dx, dy) if p > 0.0 else (0.0, 0.0, 0.0)
        if a != 0.0 or e != 0.0:
            j00, j01, j11 = j00 + a, j01 + c, j11 + e
        z[j] = mean(f, j, d2) if heard[j] else 0.0
        if heard[j]:
            heard_ids[count] = j
            count += 1
    noise.measurement(st, z_kind, z_mean, z_scale, heard_ids, count, work, z)
    z_bias, z_var = reading_noise(f, z_kind, z_mean, z_scale, count)
    return count, z_bias, z_var, (j00, j01, j11)
