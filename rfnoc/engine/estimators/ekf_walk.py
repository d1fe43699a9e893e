"""The EKF for a tag without odometry (``estimator.motion: random_walk``): the EKF's update, and a
predict that moves the position by a random walk, P_pp += q dt I (q = ``estimator.motion_std``² in
m²/s: the seam's wheel-noise variance carries it), the mean where it was. The heading is not
observed: uncorrelated with the position from the start, it stays so and stays as it started (the
readings and the walk leave it alone), so the belief on the position is the 2-D filter's exactly."""

from __future__ import annotations

from ..jit import step
from .ekf import update
from .gaussian import init, size, summary, walk

__all__ = ["init", "predict", "size", "summary", "update"]


@step
def predict(b, st, r, l, uR, uL, dt, a_kind, a_mean, a_scale, q, est):  # noqa: E741
    """The seam's predict: the random walk over ``dt`` (the inputs are not used)."""
    walk(b, q * dt)
