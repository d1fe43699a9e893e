"""The log-distance path-loss model (scenario ``sensing.model: log_distance``), compiled: the mean
RSS of sensor j at horizontal squared distance d2, rss + offset_j - 5 n log10((d2 + h_j^2) / d0^2)
(dBm), the slope factor c of its gradient, d mean / d(x, y) = c (dx, dy) = -10 n / (ln 10 D^2)
(dx, dy), and the probability that its packet is heard, (1 - loss) Phi((mean - sensitivity) / std).
The formulas of :mod:`rfnoc.core.sensing.log_distance` (their one definition; this is the
engine's compiled copy, pinned to it by a test); the mean is computed as level_j - a ln D^2
(a = 5 n / ln 10, level_j = rss + offset_j + a ln d0^2), one natural logarithm (glibc's log10 is a
log and more), :func:`rfnoc.engine.vector_math.log`, so that the loops over the sensors in reach and
over a particle filter's particles vectorise.

A sensing model is one file behind the seam of :mod:`.sensing` (its questions are documented there).
Its draws (the run's radio stream): the unknown offsets once, then per sample and sensor within
reach a shadowing normal and, with packet loss, a uniform.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..core.sensing import PathLoss, Sensing
from . import detection, random, vector_math
from .fisher import information_terms
from .jit import inlined, inlined_step, jit, step

LN10 = math.log(10.0)
SQRT2 = math.sqrt(2.0)

# Phi and its density at knots 1/64 apart on [-9, 9], for the bound's P_d (probability_of_bound):
# cubic Hermite between knots is within 2e-10 of Phi (tested), where libm's erfc, slow in the tails
# (about 40 ns there), cost half of a radio run computing the expected information of every sensor
# in reach at every step. Phi(-9) = 1e-19: 0 and 1 beyond.
STEP, LOW, KNOTS, KNOTS_PER_UNIT = 1.0 / 64.0, -9.0, 18 * 64 + 1, 64.0
_Z = LOW + STEP * np.arange(KNOTS)
PHI = np.array([0.5 * math.erfc(-z / SQRT2) for z in _Z])  # libm's erfc: no scipy.special to import for a run
PDF = np.exp(-0.5 * _Z * _Z) / math.sqrt(2.0 * math.pi)


# A sensor whose mean RSS is this many shadowing stds below the sensitivity is out of reach: heard
# with probability < 1e-15, so not drawn and not heard
GATE_SIGMAS = 8.0


class Field(NamedTuple):
    """Sensor positions and one run's radio (dBm, m): per-sensor squared heights and levels, the
    shadowing, the receiver."""

    sx: np.ndarray
    sy: np.ndarray
    range_: float  # the emergent range (50 % heard)
    range2: float
    a: float  # 5 n / ln 10: the mean is level_j - a ln(d2 + h_j^2)
    sigma: float  # shadowing std, dB
    inv_sigma: float
    sensitivity: float
    loss: float  # packet loss
    h2: np.ndarray
    level: np.ndarray  # rss + offset_j (the known one) + a ln d0^2
    correlation: float  # the shadowing's correlation distance, m (0: white)
    quantization: float  # dB (0: not rounded)
    offset_std: float  # the unknown offsets' std, dB


def params(model) -> tuple:
    """The run-independent parameters of :func:`field`, from a core Model (Python, not compiled)."""
    pl = model.sensing.path_loss
    f64 = lambda a: np.array(a, dtype=float, order="C")  # noqa: E731 - one layout for numba
    return (
        float(pl.rss_at_ref), 5.0 * float(pl.exponent), float(pl.ref_distance) ** 2, float(pl.shadowing_std),
        float(pl.sensitivity), float(pl.packet_loss), f64(pl.heights**2), f64(pl.offsets),
        float(pl.correlation_distance), float(pl.quantization), float(pl.offset_std),
    )  # fmt: skip


def example() -> Sensing:
    """One sensor of this model (for engine.warm_up: numba specialises on types, not sizes)."""
    z = np.zeros
    return Sensing(z((1, 2)), 1.0, 1.0, PathLoss(-40.0, 1.0, 2.0, 3.0, 0.0, -60.0, 0.0, 0.0, z(1), z(1)))


def draws(model) -> tuple[bool, bool]:
    """Whether a run draws from its detection stream and from its radio stream."""
    return False, True


@jit
def field(sx, sy, range_, peak, params):
    """params = (rss, 5 n, d0^2, shadowing std, sensitivity, loss, h^2 [S], known offsets [S],
    correlation distance, quantization, unknown offsets' std)."""
    rss, n5, d0sq, sigma, sensitivity, loss, h2, offset, corr, quant, offset_std = params
    a = n5 / LN10
    level = rss + offset + a * math.log(d0sq)
    return Field(sx, sy, range_, range_ * range_, a, sigma, 1.0 / sigma, sensitivity, loss, h2, level, corr, quant,
                 offset_std)  # fmt: skip


@step
def mean(f, j, d2):
    # The jitted copy of rfnoc.core.sensing.log_distance.mean_rss (the one definition), pinned to it by
    # tests/test_radio.py::test_the_engines_jitted_mean_and_rim_are_the_cores.
    return f.level[j] - f.a * vector_math.log(d2 + f.h2[j])


@step
def slope(f, j, d2):
    return -2.0 * f.a / (d2 + f.h2[j])


@step
def slope_derivative(f, j, d2):
    D2 = d2 + f.h2[j]
    return 2.0 * f.a / (D2 * D2)


@step
def probability(f, j, d2):
    return (1.0 - f.loss) * 0.5 * math.erfc(-(mean(f, j, d2) - f.sensitivity) / (f.sigma * SQRT2))


@step
def normal_cdf(z: float) -> float:
    """Phi(z) by cubic Hermite interpolation of the table (within 2e-10)."""
    if z <= LOW:
        return 0.0
    t = (z - LOW) * KNOTS_PER_UNIT
    i = int(t)
    if i >= KNOTS - 1:
        return 1.0
    u = t - i
    u2 = u * u
    u3 = u2 * u
    return ((2.0 * u3 - 3.0 * u2 + 1.0) * PHI[i] + (u3 - 2.0 * u2 + u) * STEP * PDF[i]
            + (3.0 * u2 - 2.0 * u3) * PHI[i + 1] + (u3 - u2) * STEP * PDF[i + 1])  # fmt: skip


@step
def probability_of_bound(f, mean_rss):
    """P_d for the bound's expected information, from the mean RSS: :func:`probability` with Phi from
    the table (and the shadowing std's reciprocal: a division per sensor per step costs too)."""
    return (1.0 - f.loss) * normal_cdf((mean_rss - f.sensitivity) * f.inv_sigma)


@step
def log_heard_state(f, j, d2, heard):
    """A heard packet's RSS is its reading, censored at the sensitivity, so (heard, z) has likelihood
    (1 - loss) N(z; mean, std^2), a constant beside the readings' (0 here); a miss loss + (1 - loss)
    Phi((sensitivity - mean) / std) = 1 - P_d."""
    return 0.0 if heard else detection.log_not_heard(probability(f, j, d2))


@step
def rim(f, j):
    """Sensor j's horizontal 50 % distance r and the width e of the probit in distance its edge is,
    Phi((r - d) / e), linearised at the rim (ln D about D50, D about d = r)."""
    d50sq = math.exp((f.level[j] - f.sensitivity) / f.a)
    r2 = d50sq - f.h2[j]
    if r2 <= 0.0:
        return 0.0, 0.0
    r = math.sqrt(r2)
    return r, f.sigma * d50sq / (2.0 * f.a * r)


@step
def edge(f, j, heard):
    """A heard packet's state adds nothing (censoring); a miss is a probit at the rim, floored at the
    packet loss; a sensor heard from nowhere (edge 0) says nothing either."""
    if heard:
        return 0.0, 0.0, 0.0
    r, e = rim(f, j)
    return r, e, f.loss


@step
def hard_edge(f):
    return False, 0.0, 0.0


@step
def reading_noise(f, kind, mean, scale, count):
    """What the estimators take for a reading: unbiased, the shadowing's variance and rounding's q^2 / 12."""
    return 0.0, f.sigma * f.sigma + f.quantization * f.quantization / 12.0


@step
def bound_probability(f, j, d2):
    return probability_of_bound(f, mean(f, j, d2))


@step
def threshold(f):
    return f.sensitivity, f.loss


@inlined  # with observe: the loop's own arrays, its own code (jit.inlined)
def start(f, st, tx, ty):
    """The run's radio: each sensor's shadowing, the path since it was last drawn (its correlation is
    exp(-path / corr), so a draw skipped while a sensor is out of reach is made up exactly later), its
    unknown offset, the squared distance beyond which it is out of reach (GATE_SIGMAS), its mean RSS
    at this sample, and where the truth was at the last."""
    S = f.sx.shape[0]
    psi, since, unknown, gate2 = np.zeros(S), np.full(S, np.inf), np.zeros(S), np.full(S, np.inf)
    for j in range(S):
        if f.offset_std > 0.0:
            unknown[j] = f.offset_std * random.standard_normal(st)
        gate2[j] = math.exp((f.level[j] + unknown[j] - f.sensitivity + GATE_SIGMAS * f.sigma) / f.a) - f.h2[j]
    last = np.array([tx, ty])
    return psi, since, unknown, gate2, np.empty(S), last


@inlined_step  # see start
def observe(f, state, tx, ty, streams, z_noise, z, heard, heard_ids, work):
    """Hear at the truth (tx, ty): a packet is heard when its RSS (mean, unknown offset, shadowing)
    clears the sensitivity and it is not lost; its reading is that RSS, rounded."""
    _, _, sh_st = streams
    psi, since, unknown, gate2, mu_of, last = state
    moved = math.hypot(tx - last[0], ty - last[1])  # the path since the last sample
    last[0], last[1] = tx, ty
    S = f.sx.shape[0]
    for j in range(S):  # the mean RSS of every sensor in reach: a logarithm each, in a loop of their own
        dx, dy = tx - f.sx[j], ty - f.sy[j]
        d2 = dx * dx + dy * dy
        mu_of[j] = mean(f, j, d2) if d2 <= gate2[j] else -np.inf
    count = 0
    j00 = j01 = j11 = 0.0
    corr, quant = f.correlation, f.quantization
    for j in range(S):
        dx, dy = tx - f.sx[j], ty - f.sy[j]
        d2 = dx * dx + dy * dy
        since[j] += moved
        if d2 > gate2[j]:
            heard[j], z[j], p = False, 0.0, 0.0
        else:
            g = random.standard_normal(sh_st)
            if corr > 0.0:  # since is inf before a first draw
                rho = math.exp(-since[j] / corr)
                psi[j] = rho * psi[j] + math.sqrt(1.0 - rho * rho) * f.sigma * g
            else:  # white: the same number, without a square root on the way to the packet
                psi[j] = f.sigma * g
            since[j] = 0.0
            rss = mu_of[j] + unknown[j] + psi[j]
            heard[j] = rss >= f.sensitivity and (f.loss == 0.0 or random.next_double(sh_st) >= f.loss)
            z[j] = (math.floor(rss / quant + 0.5) * quant if quant > 0.0 else rss) if heard[j] else 0.0
            p = probability_of_bound(f, mu_of[j])
        a, c, e = information_terms(slope(f, j, d2), p, dx, dy) if p > 0.0 else (0.0, 0.0, 0.0)
        if a != 0.0 or e != 0.0:
            j00, j01, j11 = j00 + a, j01 + c, j11 + e
        if heard[j]:
            heard_ids[count] = j
            count += 1
    z_bias, z_var = reading_noise(f, 0, 0.0, 0.0, count)
    return count, z_bias, z_var, (j00, j01, j11)
