"""What the Gaussian estimators (EKF, UKF) share: the state layout, and negative information.

State ``b[9]``: x, y, theta, then P's upper triangle p00, p01, p02, p11, p12, p22.

Negative information (``estimator.negative_information``) for a Gaussian belief is assumed
density filtering on each sensor's linearised distance. For sensor j at estimated distance
mu = |p_hat - s_j|, along the unit vector u from the sensor, d ~ N(mu, s2 = u' P_pp u). The
heard state's likelihood (P_d(d) if heard, 1 - P_d(d) if not), with the detection edge
written as a probit, ``P_d(d) = (1 - miss) Phi((range - d) / e)`` (e = 0: the hard rule, a
truncation; e = 1.702 width: the logistic edge), gives d's posterior mean and variance in closed
form; the belief is then conditioned on that, exactly as a scalar Kalman update of d would.
A sensor is used only where the belief comes within :data:`GATE` standard deviations of the rim
on the side its state rules out; farther, the factor is flat over the belief (above 0.977).
Conditioning on the same constraint at every step over-counts it (each moment match truncates the
tail the last one left), so the variance of d may shrink at most to :data:`VARIANCE_FLOOR` of its
prior per sensor and step and never, through a detection edge, below :data:`MIN_STD` squared:
the covariance cannot collapse on a rim. Measured with the EKF on the paper scenario, 100 seeds:
with the gate at 1, 2, 3 sigma and no absolute floor, 1 %, 0 %, 3 % of the runs diverged at 2 m
and 1 in 50 collapsed at 3 m; with the floor, none at 2, 3 and 4 m (and using a sensor only when
the estimate is on the wrong side of its rim, 15 % of 200 diverged at 2 m). A heard sensor whose
estimated distance is beyond the range pulls the estimate back inside it.
"""

from __future__ import annotations

import math

import numpy as np

from .. import sensing
from ..jit import step
from ..motion import wrap_angle
from ..sensing import Field

STATE_SIZE = 9
VARIANCE_FLOOR = 0.1
GATE = 2.0
MIN_STD = 0.02  # m
_SQRT2, _SQRT2PI = math.sqrt(2.0), math.sqrt(2.0 * math.pi)


@step
def size(est) -> int:
    return STATE_SIZE


@step
def init(b: np.ndarray, x0: np.ndarray, P0: np.ndarray, st: np.ndarray, est) -> None:
    b[0], b[1], b[2] = x0[0], x0[1], x0[2]
    b[3], b[4], b[5], b[6], b[7], b[8] = P0[0, 0], P0[0, 1], P0[0, 2], P0[1, 1], P0[1, 2], P0[2, 2]


@step
def summary(b: np.ndarray, out: np.ndarray) -> None:
    """Mean (3) and the 6 upper entries of the covariance."""
    for i in range(9):
        out[i] = b[i]


@step
def condition_on_position(b: np.ndarray, hx: float, hy: float, shift: float, shrink: float) -> None:
    """Condition on a scalar h'p (h = (hx, hy, 0)) whose mean moves by ``shift`` and whose variance
    s2 = h' P h becomes s2 - shrink: x += P h shift / s2, P -= P h h' P shrink / s2^2."""
    p00, p01, p02, p11, p12, p22 = b[3], b[4], b[5], b[6], b[7], b[8]
    c0, c1, c2 = p00 * hx + p01 * hy, p01 * hx + p11 * hy, p02 * hx + p12 * hy  # P h
    s2 = hx * c0 + hy * c1
    if not s2 > 0.0:
        return
    g, f = shift / s2, shrink / (s2 * s2)
    b[0] += c0 * g
    b[1] += c1 * g
    b[2] = wrap_angle(b[2] + c2 * g)
    b[3], b[4], b[5] = p00 - f * c0 * c0, p01 - f * c0 * c1, p02 - f * c0 * c2
    b[6], b[7], b[8] = p11 - f * c1 * c1, p12 - f * c1 * c2, p22 - f * c2 * c2


@step
def probit_moments(mu: float, s2: float, edge: float, e: float, sign: float, miss: float):
    """Mean and variance of d ~ N(mu, s2) times the likelihood L(d): for ``sign = -1`` (heard)
    Phi((edge - d) / e), for ``sign = +1`` (not heard) miss + (1 - miss) Phi((d - edge) / e)."""
    t = math.sqrt(s2 + e * e)
    beta = max(sign * (mu - edge) / t, -30.0)
    Z1 = 0.5 * math.erfc(-beta / _SQRT2)
    r = math.exp(-0.5 * beta * beta) / _SQRT2PI / Z1
    m1 = mu + sign * s2 * r / t
    v1 = s2 - s2 * s2 * r * (beta + r) / (t * t)
    if sign < 0.0 or miss == 0.0:
        return m1, v1
    a, c = miss, (1.0 - miss) * Z1  # the mixture of the prior (weight a) and the tilted one
    m = (a * mu + c * m1) / (a + c)
    second = (a * (s2 + mu * mu) + c * (v1 + m1 * m1)) / (a + c)
    return m, second - m * m


@step
def negative_information(b: np.ndarray, f: Field, heard: np.ndarray) -> None:
    """Condition the belief on every sensor's heard / not-heard state (module docstring), as the
    sensing model gives its likelihood: (1 - miss) Phi((edge - d) / e) (``sensing.edge``; with the
    log-distance model a heard packet's state adds nothing to its reading, and a miss is a probit at
    the sensor's 50 % distance)."""
    for j in range(f.sx.shape[0]):
        edge, e, miss = sensing.edge(f, j, heard[j])
        if edge == 0.0:
            continue  # nothing to condition on (or a sensor so high it is heard from nowhere but by luck)
        dx, dy = b[0] - f.sx[j], b[1] - f.sy[j]
        mu = math.sqrt(dx * dx + dy * dy)
        if mu == 0.0:
            continue
        ux, uy = dx / mu, dy / mu
        s2 = ux * (b[3] * ux + b[4] * uy) + uy * (b[4] * ux + b[6] * uy)
        if not s2 > 0.0:
            continue
        sign = -1.0 if heard[j] else 1.0
        if sign * (mu - edge) > GATE * math.sqrt(s2 + e * e):
            continue  # the belief lies well on the side the heard state implies
        m, v = probit_moments(mu, s2, edge, e, sign, miss)
        v = max(v, VARIANCE_FLOOR * s2, min(s2, MIN_STD * MIN_STD))
        condition_on_position(b, ux, uy, m - mu, s2 - v)


@step
def walk(b: np.ndarray, var: float) -> None:
    """A random walk of the position: var (m²) added to each of its variances, the rest unchanged."""
    b[3] += var
    b[6] += var
