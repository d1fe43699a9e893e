"""The closed loop of the paper on a batch of independent runs.

At every sample t_k: the robot hears the sensors within range of its true position,
the EKF updates with them, the controller applies ``u = sat(u_o - C (q_hat - q_o))``
over the sample, the truth moves on the exact arc with noisy wheels, and the EKF
predicts with the commanded input. Arrays run over the batch, so one call simulates
one run or thousands.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from . import ekf
from .kinematics import Robot, motion, saturate, wrap_angle
from .metrics import StepErrors
from .noise import NoiseModel, NoiseStreams, actuator_noise, measurement_noise
from .nominal import Nominal
from .riccati import Gains
from .sensing import Sensing, offsets, signal_strength

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Model:
    """Everything physical about a scenario: robot, sensors, noise, sample time (s)."""

    robot: Robot
    sensing: Sensing
    actuator_noise: NoiseModel
    measurement_noise: NoiseModel
    dt: float


@dataclass(frozen=True)
class Plan:
    """Seed-independent work for a scenario: the nominal and its Riccati gains."""

    nominal: Nominal
    gains: Gains


@dataclass(frozen=True)
class EstimatorStart:
    """Initial estimate ``[3]`` or ``[R, 3]`` and covariance ``[3, 3]``."""

    estimate: Array
    covariance: Array


@dataclass(frozen=True)
class Trace:
    """Every step of every run, for logs. Shapes: R runs, N samples, S sensors.

    truth, estimate ``[R, N+1, 3]``; covariance ``[R, N+1, 3, 3]``; heard ``[R, N+1, S]``;
    readings ``[R, N+1, S]`` (0 where not heard); control ``[R, N, 2]`` after saturation.
    """

    truth: Array
    estimate: Array
    covariance: Array
    heard: NDArray[np.bool_]
    readings: Array
    control: Array


@dataclass(frozen=True)
class Outcome:
    """Per-step errors for metrics, per-run status, and the full trace when recorded."""

    errors: StepErrors
    status: list[str]
    trace: Trace | None


def simulate(
    model: Model,
    plan: Plan,
    start: EstimatorStart,
    seeds: Sequence[np.random.SeedSequence],
    record: bool = False,
) -> Outcome:
    """Run ``len(seeds)`` independent closed loops; run i draws only from ``seeds[i]``."""
    robot, sensing, dt = model.robot, model.sensing, model.dt
    nom, C = plan.nominal, plan.gains.C
    R, N, S = len(seeds), nom.u.shape[0], sensing.positions.shape[0]
    streams = NoiseStreams(seeds, S, bounded="bounded" in (model.actuator_noise.kind, model.measurement_noise.kind))
    u_var = model.actuator_noise.variance(np.full(R, 2))
    z_noise = model.measurement_noise

    truth = np.repeat(nom.pose[:1], R, axis=0)
    x = np.broadcast_to(start.estimate, (R, 3)).astype(float)
    P = np.repeat(np.asarray(start.covariance, dtype=float)[None], R, axis=0)
    err = StepErrors.empty(R, N)
    if record:
        tr = Trace(
            np.empty((R, N + 1, 3)),
            np.empty((R, N + 1, 3)),
            np.empty((R, N + 1, 3, 3)),
            np.empty((R, N + 1, S), dtype=bool),
            np.empty((R, N + 1, S)),
            np.empty((R, N, 2)),
        )

    for k in range(N + 1):
        normal, uniform = streams.sample(k)
        delta = offsets(sensing, truth[:, :2])
        d2 = np.sum(delta**2, axis=-1)
        heard = d2 <= sensing.range**2
        count = heard.sum(axis=1)
        z = np.where(heard, signal_strength(sensing, d2), 0.0)
        z += measurement_noise(z_noise, normal[:, 2:], None if uniform is None else uniform[:, 1], heard)
        x, P = ekf.update(sensing, x, P, z, heard, z_noise.mean, z_noise.variance(count))
        err.record(k, truth, x, P, nom.desired[k], nom.pose[k], count)
        if record:
            tr.truth[:, k], tr.estimate[:, k], tr.covariance[:, k] = truth, x, P
            tr.heard[:, k], tr.readings[:, k] = heard, z
        if k == N:
            break
        dq = x - nom.pose[k]
        dq[:, 2] = wrap_angle(dq[:, 2])
        # Written out, not dq @ C.T: BLAS picks gemv for one run and gemm for many, which
        # round differently, and a run's result must not depend on its batch.
        Ck = C[k]
        u_raw = nom.u[k] - (dq[:, :1] * Ck[:, 0] + dq[:, 1:2] * Ck[:, 1] + dq[:, 2:] * Ck[:, 2])
        u = saturate(robot, u_raw)
        err.saturated[:, k] = np.any(u != u_raw, axis=1)
        xi = actuator_noise(model.actuator_noise, normal[:, :2], None if uniform is None else uniform[:, 0])
        truth = motion(robot, truth, u + xi, dt)
        x, P = ekf.predict(robot, x, P, u + model.actuator_noise.mean, dt, u_var)
        if record:
            tr.control[:, k] = u

    return Outcome(err, err.status(sensing.range), tr if record else None)
