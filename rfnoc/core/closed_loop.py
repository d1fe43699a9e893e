"""The closed loop of the paper on a batch of independent runs.

At every sample t_k: the robot hears the sensors within range of its true position,
the EKF updates with them, the controller applies ``u = sat(u_o - C (q_hat - q_o))``
(or an ablation of it, :func:`command`) over the sample, the truth moves on the exact
arc with noisy wheels, and the EKF predicts with the commanded input. Arrays run over
the batch, so one call simulates one run or thousands.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from . import ekf
from .ekf import Belief
from .kinematics import Robot, arc, wrap_angle
from .metrics import StepErrors, initial_spread
from .model import Controller, Estimator, EstimatorStart, Model, Outcome, Plan, Trace
from .noise import NoiseStreams, actuator_noise, measurement_noise
from .sensing import in_range, rho

Array = NDArray[np.float64]


class NotModelled(ValueError):
    """A scenario this numpy engine (the test oracle) does not model: it is refused, never approximated."""


def simulate(
    model: Model,
    plan: Plan,
    start: EstimatorStart,
    seeds: Sequence[np.random.SeedSequence],
    record: bool = False,
    controller: Controller | None = None,
    estimator: Estimator | None = None,
) -> Outcome:
    """Run ``len(seeds)`` independent closed loops; run i draws only from ``seeds[i]``.

    Every operation is elementwise over the runs (no matrix product mixes them, and
    none changes kernel with the batch size), so a run's numbers are the same to the
    bit alone or in a batch of any size. It models the EKF without negative information, the
    quartic with the hard detection rule and a start at the nominal's; anything else raises
    :class:`NotModelled`, naming it.
    """
    refuse_unmodelled(model, start, estimator or Estimator())
    robot, sensing, dt = model.robot, model.sensing, model.dt
    controller = controller or Controller()
    nom, C = plan.nominal, plan.gains.C
    R, N, S = len(seeds), nom.u.shape[0], sensing.positions.shape[0]
    streams = NoiseStreams(seeds, model.measurement_noise.kind == "bounded", model.actuator_noise.kind == "bounded")
    # Every scenario parameter that may differ between runs of a batch, as an [R, 1] column.
    column = lambda v: np.broadcast_to(np.asarray(v, dtype=float), (R,))[:, None].copy()  # noqa: E731
    rng = column(sensing.range)
    range2 = rng * rng
    rho_gain = column(sensing.peak) / (range2 * range2)  # peak / range^4
    actuator, measurement = model.actuator_noise.per_run(R), model.measurement_noise.per_run(R)
    u_var = model.actuator_noise.variance(np.full(R, 2))
    xi_mean, z_mean = np.asarray(actuator.mean)[:, 0], np.asarray(measurement.mean)
    sx, sy = sensing.positions[:, 0], sensing.positions[:, 1]
    uR_max, uL_max = robot.u_max
    desired, nominal, u_nom = nom.desired.T, nom.pose.T, nom.u

    tx, ty, tth = (np.full(R, v) for v in nom.pose[0])
    x0 = np.broadcast_to(np.asarray(start.estimate, dtype=float), (R, 3))
    b = Belief.from_arrays(x0, np.broadcast_to(np.asarray(start.covariance, dtype=float), (R, 3, 3)))
    b = Belief(*(np.array(v, dtype=float) for v in b))  # own, contiguous arrays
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

    # A run that blows up is reported by its status (see StepErrors.status), not by numpy warnings.
    with np.errstate(all="ignore"):
        for k in range(N + 1):
            dx, dy = tx[:, None] - sx, ty[:, None] - sy
            d2 = dx * dx + dy * dy
            heard = in_range(d2, range2)
            count = heard.sum(axis=1)
            z: Array = np.where(heard, rho(d2, range2, rho_gain), 0.0)
            z += measurement_noise(measurement, *streams.measurement(heard), heard)
            z_var = model.measurement_noise.variance(count)
            b = ekf.update_belief(sensing.positions, b, z, heard, range2, rho_gain, z_mean, z_var)
            err.record(k, (tx, ty, tth), b, desired[:, k], nominal[:, k], count)
            if record:
                tr.truth[:, k] = np.stack([tx, ty, tth], axis=-1)
                tr.estimate[:, k], tr.covariance[:, k] = b.pose(), b.covariance()
                tr.heard[:, k], tr.readings[:, k] = heard, z
            if k == N:
                break
            uR_raw, uL_raw = command(controller, robot, k, (b.x, b.y, b.th), (tx, ty, tth), nominal, u_nom, C)
            uR, uL = np.clip(uR_raw, -uR_max, uR_max), np.clip(uL_raw, -uL_max, uL_max)
            err.saturated[:, k] = (np.abs(uR_raw) > uR_max) | (np.abs(uL_raw) > uL_max)  # NaN: not clipped
            xi = actuator_noise(actuator, *streams.actuator())
            tx, ty, tth = arc(robot, tx, ty, tth, uR + xi[:, 0], uL + xi[:, 1], dt)
            b = ekf.predict_belief(robot, b, uR + xi_mean, uL + xi_mean, dt, u_var)
            if record:
                tr.control[:, k, 0], tr.control[:, k, 1] = uR, uL

    verdicts = err.status(rng[:, 0], dt, initial_spread(np.broadcast_to(np.asarray(start.covariance), (R, 3, 3))))
    return Outcome(err, [v[0] for v in verdicts], [v[1] for v in verdicts], tr if record else None)


def refuse_unmodelled(model: Model, start: EstimatorStart, estimator: Estimator) -> None:
    d = model.detection
    unmodelled = [
        (model.sensing.path_loss is not None, "the log-distance radio (sensing.model: log_distance)"),
        (d.kind != "hard" or d.miss > 0, f"random hearing (detection {d.kind!r}, miss {d.miss})"),
        (estimator.kind != "ekf", f"the estimator {estimator.kind!r} (only the EKF)"),
        (estimator.negative_information, "negative information"),
        (start.sample_truth, "a sampled initial truth (estimator.sample_initial_truth)"),
    ]
    what = [name for no, name in unmodelled if no]
    if what:
        raise NotModelled(f"the numpy engine (the test oracle) does not model {', '.join(what)}")


def command(
    c: Controller, robot: Robot, k: int, estimate: tuple[Array, Array, Array], truth: tuple[Array, Array, Array],
    nominal: Array, u_nom: Array, C: Array,
) -> tuple[Array, Array]:  # fmt: skip
    """The law's raw wheel speeds ``[R]`` at sample k (``nominal`` ``[3, N+1]``): by default the paper's
    u = u_o - C (q_hat - q_o), the 3-term products written out per wheel; fed the truth, or nothing
    (u = u_o); or Kanayama's law, written as a correction to u_o (``rfnoc.engine.kanayama``)."""
    R = estimate[0].shape[0]
    if c.feedback == "none":
        return np.full(R, u_nom[k, 0]), np.full(R, u_nom[k, 1])
    x, y, th = estimate if c.feedback == "estimate" else truth
    if c.law == "kanayama":
        g, r, l = c.tracking_gains, robot.wheel_radius, robot.wheel_base
        dx, dy = nominal[0, k] - x, nominal[1, k] - y
        cos, sin = np.cos(th), np.sin(th)
        ex, ey = cos * dx + sin * dy, -sin * dx + cos * dy
        eth = wrap_angle(nominal[2, k] - th)
        v_o = 0.5 * r * (u_nom[k, 0] + u_nom[k, 1])
        dv = v_o * (np.cos(eth) - 1.0) + g.k_x * ex
        dw = v_o * (g.k_y * ey + g.k_theta * np.sin(eth))
        return u_nom[k, 0] + (dv + 0.5 * l * dw) / r, u_nom[k, 1] + (dv - 0.5 * l * dw) / r
    e0, e1, e2 = x - nominal[0, k], y - nominal[1, k], wrap_angle(th - nominal[2, k])
    Ck = C[k]
    uR = u_nom[k, 0] - (e0 * Ck[0, 0] + e1 * Ck[0, 1] + e2 * Ck[0, 2])
    uL = u_nom[k, 1] - (e0 * Ck[1, 0] + e1 * Ck[1, 1] + e2 * Ck[1, 2])
    return uR, uL
