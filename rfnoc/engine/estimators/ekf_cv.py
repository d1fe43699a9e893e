"""The EKF for a tag with a constant-velocity model (``estimator.motion: constant_velocity``): the EKF's
update of the position, the velocity carried by its regression on it, the constant-velocity predict
(:mod:`.velocity`)."""

from __future__ import annotations

from ..jit import step
from . import ekf, velocity
from .velocity import init, predict, size, summary

__all__ = ["init", "predict", "size", "summary", "update"]


@step
def update(b, st, f, z, heard, heard_ids, count, z_mean, z_var, est):
    velocity.keep(b)
    nis, ess = ekf.update(b, st, f, z, heard, heard_ids, count, z_mean, z_var, est)
    velocity.carry(b)
    return nis, ess
