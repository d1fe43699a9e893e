"""The particle filter for a tag with a constant-velocity model (``estimator.motion: constant_velocity``):
each particle a position and a velocity, weighted and resampled as the particle filter's (:mod:`.pf`;
its velocity goes with it), moved by the exact discretisation of a white acceleration of spectral
density q = ``estimator.motion_std``² over dt: per axis (Δp, Δv) ~ N(0, q [dt³/3, dt²/2; dt²/2, dt])
added to (p + v dt, v). The heading is not observed (as it started). The velocity's prior is
:data:`.velocity.INITIAL_SPEED_STD` per axis.

State ``b``: the particle filter's ``8 n``, then vx, vy ``[n]``, ``n`` ancestors (scratch), n."""

from __future__ import annotations

import math

from .. import random
from ..jit import jit
from . import pf
from .velocity import INITIAL_SPEED_STD

__all__ = ["init", "predict", "size", "summary", "update"]


@jit
def size(est) -> int:
    return 11 * est[1] + 1


@jit
def init(b, x0, P0, st, est) -> None:
    n = est[1]
    pf.init(b[: 8 * n], x0, P0, st, est)
    for i in range(n):
        b[8 * n + i] = INITIAL_SPEED_STD * random.standard_normal(st)
        b[9 * n + i] = INITIAL_SPEED_STD * random.standard_normal(st)
    b[b.shape[0] - 1] = n


@jit
def summary(b, out) -> None:
    pf.summary_of(b, out, int(b[b.shape[0] - 1]))


@jit
def update(b, st, f, z, heard, heard_ids, count, z_mean, z_var, est):
    n = est[1]
    cloud = b[: 8 * n]
    nis = pf.likelihood(cloud, f, z, heard, heard_ids, count, z_mean, z_var, est)
    ancestors = b[10 * n : 11 * n]
    ess, resampled = pf.reweigh(cloud, st, n, cloud[7 * n :], est[2], est[3], ancestors)
    if resampled:
        for k in (8, 9):  # each particle's velocity goes with it
            v = b[k * n : (k + 1) * n].copy()
            for m in range(n):
                b[k * n + m] = v[int(ancestors[m])]
    return nis, ess


@jit
def predict(b, st, r, l, uR, uL, dt, a_kind, a_mean, a_scale, q, est) -> None:  # noqa: E741
    n = est[1]
    # Cholesky of q [dt^3/3, dt^2/2; dt^2/2, dt]: [sqrt(q dt^3/3), 0; sqrt(3 q dt)/2, sqrt(q dt)/2]
    l00, l10, l11 = math.sqrt(q * dt**3 / 3.0), 0.5 * math.sqrt(3.0 * q * dt), 0.5 * math.sqrt(q * dt)
    for i in range(n):
        for axis in range(2):
            e0, e1 = random.standard_normal(st), random.standard_normal(st)
            p, v = axis * n + i, (8 + axis) * n + i
            b[p] += b[v] * dt + l00 * e0
            b[v] += l10 * e0 + l11 * e1
