"""The particle filter for a tag without odometry (``estimator.motion: random_walk``): the PF's update,
and a predict that moves each particle's position by its own draw of the random walk over ``dt``
(the seam's wheel noise, kind and scale ``estimator.motion_std`` in m/√s, times √dt), the heading
as it is (not observed)."""

from __future__ import annotations

import math

import numpy as np

from .. import noise
from ..jit import step
from .pf import init, size, summary, update

__all__ = ["init", "predict", "size", "summary", "update"]


@step
def predict(b: np.ndarray, st: np.ndarray, r: float, l: float, uR: float, uL: float, dt: float,  # noqa: E741
            a_kind: int, a_mean: float, a_scale: float, q: float, est) -> None:  # fmt: skip
    n = b.shape[0] // 8
    root = math.sqrt(dt)
    for i in range(n):
        ex, ey = noise.actuator(st, a_kind, 0.0, a_scale)
        b[i] += root * ex
        b[n + i] += root * ey
