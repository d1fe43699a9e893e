"""The types every part of rfnoc shares: what a run is made of (model, plan, estimator start,
estimator and controller settings) and what it gives (trace, outcome). Here, not beside either
engine, so the compiled engine, the numpy oracle, the scenario and the experiment all stand on them."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from .biases import BiasModel
from .kinematics import Robot
from .metrics import StepErrors
from .noise import NoiseModel
from .nominal import Nominal, TrackingGains
from .riccati import Gains
from .sensing import Detection, Sensing

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Model:
    """Everything physical about a scenario: robot, sensors, noise, sample time (s).

    Sensing peak and range and the noise means and scales may be ``[R]`` arrays: one
    batch then runs several grid points that share robot, sensors and plan.
    """

    robot: Robot
    sensing: Sensing
    actuator_noise: NoiseModel
    measurement_noise: NoiseModel
    dt: float
    detection: Detection = Detection()  # this numpy engine (the test oracle) knows only the hard rule


@dataclass(frozen=True)
class Plan:
    """Seed-independent work for a scenario: the nominal and its Riccati gains."""

    nominal: Nominal
    gains: Gains


@dataclass(frozen=True)
class EstimatorStart:
    """Initial estimate ``[3]`` or ``[R, 3]`` and covariance ``[3, 3]`` or ``[R, 3, 3]``; with
    ``sample_truth`` the true start is drawn from N(estimate, covariance), else it is the nominal's."""

    estimate: Array
    covariance: Array
    sample_truth: bool = False


# estimator.motion for a tag without odometry -> the suffix of its estimators' variants (engine.estimators)
TAG_MOTIONS = {"random_walk": "walk", "constant_velocity": "cv"}


@dataclass(frozen=True)
class Estimator:
    """Which estimator, and its settings (the scenario's ``estimator`` section; see the README):
    ``kind`` one of the engine's (``rfnoc.engine.estimators.ESTIMATORS``)."""

    kind: str = "ekf"
    negative_information: bool = False
    particles: int = 1000
    resample_threshold: float = 0.5  # resample when the ESS falls below this share of the particles
    roughening: float = 0.2  # K of Gordon's roughening; 0: none
    biases: BiasModel | None = None  # per-sensor bias states (rfnoc.core.biases), None: none
    motion: str = "inputs"  # or one of TAG_MOTIONS: a tag without odometry (replay only)

    @property
    def kernel(self) -> str:
        """The engine's estimator module: the kind's own, or its variant with bias states or for a tag."""
        if self.biases is not None:
            return f"{self.kind}_biases"
        return f"{self.kind}_{TAG_MOTIONS[self.motion]}" if self.motion in TAG_MOTIONS else self.kind


@dataclass(frozen=True)
class Controller:
    """Which control law, fed which pose (the scenario's ``controller.law`` and ``controller.feedback``;
    the gain ablations are in the plan's gains). ``tracking_gains``: Kanayama's."""

    law: Literal["neighbouring", "kanayama"] = "neighbouring"
    feedback: Literal["estimate", "truth", "none"] = "estimate"
    tracking_gains: TrackingGains = TrackingGains()


@dataclass(frozen=True)
class Trace:
    """Every step of every run, for logs. Shapes: R runs, N samples, S sensors.

    truth, estimate ``[R, N+1, 3]``; covariance ``[R, N+1, 3, 3]``; heard ``[R, N+1, S]``;
    readings ``[R, N+1, S]`` (0 where not heard); control ``[R, N, 2]`` after saturation;
    prior, prior_covariance: the belief before each update (after the predict), like estimate.
    """

    truth: Array
    estimate: Array
    covariance: Array
    heard: NDArray[np.bool_]
    readings: Array
    control: Array
    prior: Array | None = None
    prior_covariance: Array | None = None


@dataclass(frozen=True)
class Outcome:
    """Per-step errors for metrics, per-run status and its reason, and the full trace when recorded."""

    errors: StepErrors
    status: list[str]
    reason: list[str]
    trace: Trace | None
