"""The UKF for a tag without odometry (``estimator.motion: random_walk``): the UKF's update, and the
random walk's predict of :mod:`.ekf_walk` (linear: the unscented transform of it is exact, so it is
the same step)."""

from __future__ import annotations

from .ekf_walk import predict
from .gaussian import init, size, summary
from .ukf import update

__all__ = ["init", "predict", "size", "summary", "update"]
