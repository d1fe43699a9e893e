"""The UKF for a tag with a constant-velocity model (``estimator.motion: constant_velocity``): the UKF's
update of the position, the velocity carried by its regression on it, the constant-velocity predict
(:mod:`.velocity`)."""

from __future__ import annotations

from ..jit import jit
from . import ukf, velocity
from .velocity import init, predict, size, summary

__all__ = ["init", "predict", "size", "summary", "update"]


@jit
def update(b, st, f, z, heard, heard_ids, count, z_mean, z_var, est):
    velocity.keep(b)
    nis, ess = ukf.update(b, st, f, z, heard, heard_ids, count, z_mean, z_var, est)
    velocity.carry(b)
    return nis, ess
