"""The estimators of the compiled engine: one file each, behind one seam, listed in :data:`ESTIMATORS`.

An estimator keeps its belief in a flat array ``b`` (its own layout) and is five compiled functions
of its module, which the loop (:mod:`rfnoc.engine.kernel`) calls with the kind's module a constant:

- ``size(est) -> int``: the length of ``b``;
- ``init(b, x0, P0, st, est)``: the belief at the start, from N(x0, P0);
- ``update(b, st, f, z, heard, heard_ids, count, z_mean, z_var, est) -> (nis, ess)``: with what was
  heard at this sample (the :class:`~rfnoc.engine.sensing.Field` ``f`` answers mean, slope and P_d);
  NIS of the readings against the prior (NaN when none), ESS (NaN but for a particle filter);
- ``predict(b, st, r, l, uR, uL, dt, a_kind, a_mean, a_scale, q, est)``: over one sample with the
  commanded wheel speeds and the actuator noise (kind, mean, scale; q its per-wheel variance);
- ``summary(b, m)``: the pose mean and covariance into ``m[9]`` (x, y, theta, P's upper triangle),
  all that metrics, logs and figures need.

``st`` is the run's estimator stream (PCG64 state), ``est`` = (negative information, particles,
resample threshold, roughening, and for a variant with bias states a fifth: (sensors, slots, shadowing
variance, correlation distance, offset variance, white variance), :mod:`rfnoc.core.biases`). A
variant for a tag without odometry (``*_walk``: a random walk, ``*_cv``: constant velocity) takes the
inputs as zeros and its motion noise's variance per second as the wheel noise's (kind, scale
``estimator.motion_std``). Adding an
estimator: its file here, one line in :data:`ESTIMATORS`, the literal of ``estimator.kind`` in
:mod:`rfnoc.scenario`, and its tests.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Kind:
    """What the engine needs to know about an estimator without compiling it."""

    draws: bool = False  # draws from the run's estimator stream (else it is not seeded)
    particles: bool = False  # sized by ``estimator.particles`` (its cost per step, for the size budget)
    biases: bool = False  # a kind's variant with per-sensor bias states (core.model.Estimator.kernel): dB only
    tag: bool = False  # a kind's variant for a tag without odometry (estimator.motion: random_walk or
    # constant_velocity, core.model.TAG_MOTIONS): replay only


# estimator.kind, or its variant with bias states -> what it is; the module of the same name holds its steps
ESTIMATORS = {
    "ekf": Kind(),
    "ukf": Kind(),
    "pf": Kind(draws=True, particles=True),
    "dead_reckoning": Kind(),
    "ekf_biases": Kind(biases=True),
    "ukf_biases": Kind(biases=True),
    "pf_biases": Kind(draws=True, particles=True, biases=True),
    "ekf_walk": Kind(tag=True),
    "ukf_walk": Kind(tag=True),
    "pf_walk": Kind(draws=True, particles=True, tag=True),
    "ekf_cv": Kind(tag=True),
    "ukf_cv": Kind(tag=True),
    "pf_cv": Kind(draws=True, particles=True, tag=True),
}
