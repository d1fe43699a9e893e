"""A validated scenario turned into the core's objects (done once per scenario): the model, the
trajectory, the weights and the estimator and controller settings. Its source is part of the plan
cache's key (:mod:`rfnoc.plan_cache`): a change here never reuses a stale plan."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..core import trajectories as traj
from ..core.biases import BiasModel
from ..core.kinematics import Robot
from ..core.model import Controller, Estimator, EstimatorStart, Model
from ..core.noise import NoiseModel
from ..core.nominal import TrackingGains
from ..core.riccati import Weights
from ..core.sensing import Detection, PathLoss, Sensing
from .sensing import OffsetsConfig

if TYPE_CHECKING:
    from .schema import Scenario
    from .sensing import NoiseConfig


def model(sc: Scenario) -> Model:
    rb = sc.robot
    robot = Robot(rb.wheel_radius, rb.wheel_base, (rb.u_max_right, rb.u_max_left))
    sensing = Sensing(sc.sensors.positions_array(), sc.sensing.peak, sc.sensing.emergent_range(),
                      sc.path_loss())  # fmt: skip
    d = sc.sensing.detection
    return Model(robot, sensing, noise(sc.noise.actuator), noise(sc.noise.measurement), sc.time.dt,
                 Detection(d.model, d.width or 0.0, d.miss))  # fmt: skip


def noise(c: NoiseConfig) -> NoiseModel:
    scale = c.std if c.model == "gaussian" else c.radius
    assert scale is not None
    return NoiseModel(c.model, c.mean, scale)


def path_loss(sc: Scenario) -> PathLoss | None:
    c, S = sc.sensing, sc.sensors.count()
    if c.model != "log_distance":
        return None
    assert c.rss_at_ref is not None and c.exponent is not None and c.shadowing_std is not None
    assert c.sensitivity is not None
    heights = np.broadcast_to(np.asarray(c.height, dtype=float), (S,)).copy()
    known = np.asarray(c.offsets, dtype=float) if isinstance(c.offsets, list) else np.zeros(S)
    drawn = c.offsets.std if not isinstance(c.offsets, (list, type(None))) else 0.0
    return PathLoss(c.rss_at_ref, c.ref_distance, c.exponent, c.shadowing_std, c.correlation_distance,
                    c.sensitivity, c.packet_loss, c.quantization, heights, known, drawn)  # fmt: skip


def desired(sc: Scenario) -> traj.Trajectory:
    c = sc.trajectory
    if c.type == "line":
        return traj.Line((c.start[0], c.start[1]), c.heading, c.speed)
    if c.type == "circle":
        return traj.Circle((c.center[0], c.center[1]), c.radius, c.speed, c.phase, c.clockwise)
    if c.type == "lemniscate":
        return traj.Lemniscate((c.center[0], c.center[1]), c.half_width, c.half_height, c.period)
    if c.type == "sinusoid":
        return traj.Sinusoid((c.start[0], c.start[1]), c.heading, c.speed, c.amplitude, c.wavelength)
    return traj.Waypoints(tuple((p[0], p[1]) for p in c.points), sc.time.horizon)


def weights(sc: Scenario) -> Weights:
    c = sc.controller
    return Weights(np.asarray(c.Q), np.asarray(c.R), np.asarray(c.Pf))


def tracking_gains(sc: Scenario) -> TrackingGains:
    g = sc.nominal.gains
    return TrackingGains(g.k_x, g.k_y, g.k_theta)


def estimator_start(sc: Scenario) -> EstimatorStart:
    e = sc.estimator
    if e.motion != "inputs":  # the position (and velocity): a heading the tag's model neither moves nor observes
        P = np.eye(3)
        P[:2, :2] = np.asarray(e.initial_covariance)[:2, :2]
        return EstimatorStart(np.array([*e.initial_estimate[:2], 0.0]), P, e.sample_initial_truth)
    return EstimatorStart(np.asarray(e.initial_estimate), np.asarray(e.initial_covariance), e.sample_initial_truth)


def controller_settings(sc: Scenario) -> Controller:
    c = sc.controller
    return Controller(c.law, c.feedback, sc.tracking_gains())


def estimator_settings(sc: Scenario) -> Estimator:
    e = sc.estimator
    return Estimator(e.kind, e.negative_information, e.particles, e.resample_threshold, e.roughening, bias_model(sc),
                     e.motion)  # fmt: skip


def bias_model(sc: Scenario) -> BiasModel | None:
    """The estimator's bias states (:mod:`rfnoc.core.biases`), None when it has none."""
    e, c = sc.estimator, sc.sensing
    if e.shadowing == "white" and e.offsets == "known":
        return None
    assert c.shadowing_std is not None
    s2, markov = c.shadowing_std**2, e.shadowing == "gauss_markov"
    drawn = c.offsets.std if isinstance(c.offsets, OffsetsConfig) else 0.0
    offset_std = (e.offset_std or drawn) if e.offsets == "estimate" else 0.0
    return BiasModel((1.0 - e.white_fraction) * s2 if markov else 0.0, e.correlation_distance or c.correlation_distance,
                     offset_std**2, (e.white_fraction if markov else 1.0) * s2 + c.quantization**2 / 12.0)  # fmt: skip
