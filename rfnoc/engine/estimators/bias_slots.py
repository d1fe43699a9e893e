"""The state of a Gaussian filter with per-sensor bias states (:mod:`.ekf_biases`, :mod:`.ukf_biases`): its
layout and its slots, and the biases' motion along the path.

State ``b``: the mean (pose, then each slot's components), the covariance n_max x n_max (row-major,
the slots in use first), each slot's sensor and path since its last reading, each sensor's slot (-1:
none), the slots in use, then scratch. ``est[4]`` = (sensors, slots, shadowing variance, correlation
distance, offset variance, white variance).

Bias states live in *slots*: a sensor gets one at its first reading (mean 0, the components'
stationary variances, uncorrelated with the rest), and a slot whose components are all Gauss-Markov is
given back once the path since its last reading exceeds :data:`FORGET` correlation distances (its
correlation with the rest is then e^-10 of what it was: dropping it is marginalising it out). When every
slot is taken, the one heard longest ago is dropped. So a step costs O(n²) in n = 3 + the slots in use,
bounded by the sensors heard recently, never by all sensors.
"""

from __future__ import annotations

import math

import numpy as np

from ..jit import jit, step

__all__ = ["init", "size", "summary"]

FORGET = 10.0  # correlation distances of path after which a shadowing-only slot is given back (e^-10)


@step
def dims(est):
    """(S, K, C, n_max) and the offsets of the covariance, slot sensor, since, map, used, scratch."""
    S, K = est[4][0], est[4][1]
    C = components(est)
    n = 3 + K * C
    p = n
    slot = p + n * n
    since = slot + K
    smap = since + K
    used = smap + S
    scratch = used + 1
    return S, K, C, n, p, slot, since, smap, used, scratch


@step
def size(est) -> int:
    S, K, C, n, p, slot, since, smap, used, scratch = dims(est)
    return scratch + 3 * n + n * n + 5 * S + 1  # scratch: x0, ph, a kept mean and covariance, rows; n_max


@step
def init(b: np.ndarray, x0: np.ndarray, P0: np.ndarray, st: np.ndarray, est) -> None:
    S, K, C, n, p, slot, since, smap, used, scratch = dims(est)
    b[:] = 0.0
    for i in range(3):
        b[i] = x0[i]
        for c in range(3):
            b[p + i * n + c] = P0[i, c]
    for j in range(S):
        b[smap + j] = -1.0
    b[b.shape[0] - 1] = n


@step
def summary(b: np.ndarray, out: np.ndarray) -> None:
    """Pose mean and its covariance's upper triangle (the biases stay inside)."""
    n = int(b[b.shape[0] - 1])  # n_max (summary has no est), which is also the covariance's offset
    out[0], out[1], out[2] = b[0], b[1], b[2]
    out[3], out[4], out[5] = b[n], b[n + 1], b[n + 2]
    out[6], out[7], out[8] = b[2 * n + 1], b[2 * n + 2], b[3 * n + 2]


@step
def components(est):
    """How many bias components each sensor has: the shadowing's (first), the offset's."""
    _, _, m_var, _, o_var, _ = est[4]
    return (1 if m_var > 0.0 else 0) + (1 if o_var > 0.0 else 0)


@step
def component_variance(est, c):
    """Component c's stationary variance (the shadowing's first, if it has one)."""
    _, _, m_var, _, o_var, _ = est[4]
    return m_var if (c == 0 and m_var > 0.0) else o_var


@step
def drop(b, est, s):
    """Give slot s back: marginalise its components out (the last slot in use moves into its place)."""
    S, K, C, n, p, slot, since, smap, used, scratch = dims(est)
    last = int(b[used]) - 1
    b[smap + int(b[slot + s])] = -1.0
    if s != last:
        for c in range(C):
            a, z = 3 + s * C + c, 3 + last * C + c
            b[a] = b[z]
            for i in range(n):
                b[p + a * n + i] = b[p + z * n + i]
            for i in range(n):
                b[p + i * n + a] = b[p + i * n + z]
            b[p + a * n + a] = b[p + z * n + z]
        b[slot + s], b[since + s] = b[slot + last], b[since + last]
        b[smap + int(b[slot + s])] = s
    for c in range(C):
        z = 3 + last * C + c
        b[z] = 0.0
        for i in range(n):
            b[p + z * n + i] = 0.0
            b[p + i * n + z] = 0.0
    b[used] = last


@step
def slot_of(b, est, j):
    """Sensor j's slot, given one (its prior: mean 0, the stationary variances) if it has none."""
    S, K, C, n, p, slot, since, smap, used, scratch = dims(est)
    s = int(b[smap + j])
    if s >= 0:
        return s
    if int(b[used]) == K:  # full: drop the slot heard longest ago
        oldest = 0
        for t in range(K):
            if b[since + t] > b[since + oldest]:
                oldest = t
        drop(b, est, oldest)
    s = int(b[used])
    b[used] = s + 1
    b[slot + s], b[since + s], b[smap + j] = j, 0.0, s
    for c in range(C):
        a = 3 + s * C + c
        b[a] = 0.0
        b[p + a * n + a] = component_variance(est, c)
    return s


@step
def give_slots(b, est, heard_ids, count):
    """A slot for each sensor heard that has none."""
    for a in range(count):
        slot_of(b, est, heard_ids[a])


@step
def heard_now(b, est, heard_ids, count):
    """The heard sensors' paths since their last reading back to 0."""
    S, K, C, n, p, slot, since, smap, used, scratch = dims(est)
    for a in range(count):
        s = int(b[smap + heard_ids[a]])
        if s >= 0:
            b[since + s] = 0.0


@step
def keep(b, est, back):
    """Keep the belief in the scratch (``back``: put the kept one back)."""
    S, K, C, n, p, slot, since, smap, used, scratch = dims(est)
    m, keep, copy = 3 + int(b[used]) * C, scratch + 2 * n, scratch + 3 * n
    for i in range(m):
        if back:
            b[i] = b[keep + i]
        else:
            b[keep + i] = b[i]
        for c in range(m):
            if back:
                b[p + i * n + c] = b[copy + i * m + c]
            else:
                b[copy + i * m + c] = b[p + i * n + c]


@jit
def pose(b, est):
    """The pose's mean and covariance in the Gaussian layout (9), for the UKF's sigma points."""
    n = dims(est)[3]
    g = np.empty(9)
    g[0], g[1], g[2] = b[0], b[1], b[2]
    g[3], g[4], g[5], g[6], g[7], g[8] = b[n], b[n + 1], b[n + 2], b[2 * n + 1], b[2 * n + 2], b[3 * n + 2]
    return g


@step
def biases_across(b, est, A):
    """The pose-bias covariances through a step whose pose transition is (linearised as) A (row-major
    3 x 3): P_pb <- A P_pb."""
    S, K, C, n, p, slot, since, smap, used, scratch = dims(est)
    for i in range(3, 3 + int(b[used]) * C):
        v0, v1, v2 = b[p + i], b[p + n + i], b[p + 2 * n + i]
        for row in range(3):
            v = A[3 * row] * v0 + A[3 * row + 1] * v1 + A[3 * row + 2] * v2
            b[p + row * n + i] = v
            b[p + i * n + row] = v


@step
def biases_along(b, est, path):
    """The biases over ``path`` m: the shadowing components decorrelate (the first of each slot), the
    slots' paths since their last readings grow, and those past :data:`FORGET` are given back."""
    S, K, C, n, p, slot, since, smap, used, scratch = dims(est)
    _, _, m_var, corr, _, _ = est[4]
    m = 3 + int(b[used]) * C
    if m_var > 0.0:
        rho = math.exp(-path / corr)
        for s in range(int(b[used])):
            a = 3 + s * C
            b[a] *= rho
            for i in range(m):
                b[p + a * n + i] *= rho
                b[p + i * n + a] *= rho
            b[p + a * n + a] += (1.0 - rho * rho) * m_var
    s = 0
    while s < int(b[used]):
        b[since + s] += path
        if C == 1 and m_var > 0.0 and b[since + s] > FORGET * corr:
            drop(b, est, s)  # the last slot moves into s: look at s again
        else:
            s += 1
