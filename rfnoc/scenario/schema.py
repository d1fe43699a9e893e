"""The scenario file's schema: every field with its unit, default and checks (pydantic, strict:
unknown keys, wrong types and non-finite numbers are errors). Conversion to the core's objects is
in :mod:`.convert`, loading in :mod:`.loading`."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Annotated, Any, Literal

import numpy as np
import yaml
from pydantic import BaseModel, Field, field_validator, model_validator

from .fields import MAX_STEPS, Matrix, Pair, Pos, Pose, _Strict
from .sensing import NoisesConfig, OffsetsConfig, SensingConfig, SensorsConfig

if TYPE_CHECKING:
    from ..core import trajectories as traj
    from ..core.model import Controller, Estimator, EstimatorStart, Model
    from ..core.nominal import TrackingGains
    from ..core.riccati import Weights
    from ..core.sensing import PathLoss


class TimeConfig(_Strict):
    horizon: Pos = Field(60.0, description="t_f, s")
    dt: Pos = Field(0.1, description="sample time, s; must divide the horizon")

    @field_validator("dt")
    @classmethod
    def _divides(cls, dt: float, info: Any) -> float:
        horizon = info.data.get("horizon")
        if horizon is not None:
            n = horizon / dt
            if not n <= MAX_STEPS:
                raise ValueError(f"horizon / dt = {n:.3g} samples; rfnoc simulates at most {MAX_STEPS:.0e}")
            if abs(n - round(n)) > 1e-9 * max(1.0, n) or round(n) < 1:
                raise ValueError(f"dt = {dt} does not divide horizon = {horizon} (ratio {n:.6g})")
        return dt

    @property
    def steps(self) -> int:
        return int(round(self.horizon / self.dt))


class RobotConfig(_Strict):
    wheel_radius: Pos = Field(0.0825, description="r, m")
    wheel_base: Pos = Field(0.30, description="l, full axle length, m")
    u_max_right: Pos = Field(10.0, description="right wheel speed limit, rad/s")
    u_max_left: Pos = Field(10.0, description="left wheel speed limit, rad/s")


class LineTrajectory(_Strict):
    type: Literal["line"]
    start: Pair = Field(description="m")
    heading: float = Field(0.0, description="rad")
    speed: Pos = Field(description="m/s")


class CircleTrajectory(_Strict):
    type: Literal["circle"]
    center: Pair = Field(description="m")
    radius: Pos = Field(description="m")
    speed: Pos = Field(description="m/s")
    phase: float = Field(0.0, description="polar angle of the start about the center, rad")
    clockwise: bool = False


class LemniscateTrajectory(_Strict):
    type: Literal["lemniscate"]
    center: Pair = Field(description="m")
    half_width: Pos = Field(description="m")
    half_height: Pos = Field(description="m")
    period: Pos = Field(description="s")


class SinusoidTrajectory(_Strict):
    type: Literal["sinusoid"]
    start: Pair = Field(description="m")
    heading: float = Field(0.0, description="axis direction, rad")
    speed: Pos = Field(description="speed along the axis, m/s")
    amplitude: float = Field(description="lateral offset amplitude, m")
    wavelength: Pos = Field(description="m")


class WaypointsTrajectory(_Strict):
    type: Literal["waypoints"]
    points: Annotated[list[Pair], Field(min_length=3)] = Field(
        description="[[x, y], ...] in m; the path spans the horizon"
    )

    @field_validator("points")
    @classmethod
    def _distinct(cls, v: list[list[float]]) -> list[list[float]]:
        for i in range(len(v) - 1):
            if v[i] == v[i + 1]:
                raise ValueError(f"points {i} and {i + 1} are the same, {v[i]}: consecutive waypoints must differ")
        return v


TrajectoryConfig = Annotated[
    LineTrajectory | CircleTrajectory | LemniscateTrajectory | SinusoidTrajectory | WaypointsTrajectory,
    Field(discriminator="type"),
]


class TrackingGainsConfig(_Strict):
    k_x: Pos = Field(1.0, description="1/s")
    k_y: Pos = Field(10.0, description="1/m^2")
    k_theta: Pos = Field(5.0, description="1/m")


class NominalConfig(_Strict):
    method: Literal["flatness", "tracking"] = Field("flatness", description="feed-forward, or Kanayama tracking")
    start: Pose = Field(description="nominal (and true) start pose")
    gains: TrackingGainsConfig = TrackingGainsConfig()


def _spd(value: Matrix, n: int, name: str) -> list[list[float]]:
    # A diagonal matrix (as entries or written out, as a resolved scenario holds it) without numpy:
    # its entries are its eigenvalues. (A sweep validates a scenario per grid point.)
    diagonal: list[list[float]] = []
    if len(value) == n and all(type(v) is float for v in value):
        diagonal = [[v if i == j else 0.0 for j in range(n)] for i, v in enumerate(value)]  # type: ignore[misc]
    elif len(value) == n and all(type(row) is list and len(row) == n and all(type(v) is float for v in row)
                                 and all(v == 0.0 for j, v in enumerate(row) if j != i)
                                 for i, row in enumerate(value)):  # fmt: skip
        diagonal = [list(row) for row in value]  # type: ignore[arg-type]
    if diagonal:
        smallest = min(diagonal[i][i] for i in range(n))
        if smallest <= 0:
            raise ValueError(f"{name} is not positive definite (smallest eigenvalue {smallest:.3g})")
        return diagonal
    M = np.diag(value) if np.ndim(value) == 1 else np.asarray(value, dtype=float)
    if M.shape != (n, n):
        raise ValueError(f"{name} must be {n} diagonal entries or a {n}x{n} matrix, got shape {np.shape(value)}")
    if not np.allclose(M, M.T, rtol=1e-12, atol=1e-12):
        raise ValueError(f"{name} is not symmetric")
    if np.min(np.linalg.eigvalsh(M)) <= 0:
        raise ValueError(f"{name} is not positive definite (smallest eigenvalue {np.min(np.linalg.eigvalsh(M)):.3g})")
    return M.tolist()


class ControllerConfig(_Strict):
    riccati: Literal["continuous", "discrete"] = Field("continuous", description="Riccati flavour")
    feedback: Literal["estimate", "truth", "none"] = Field(
        "estimate", description="the pose the law is fed: the estimate, the true pose, or none (u = u_o)"
    )
    gain: Literal["riccati", "frozen", "constant"] = Field(
        "riccati", description="neighbouring law's gain: time-varying, C(0) held, or the ARE's at each step"
    )
    law: Literal["neighbouring", "kanayama"] = Field(
        "neighbouring", description="u_o - C (q - q_o), or Kanayama's law (gains: nominal.gains)"
    )
    Q: Matrix = Field(description="state weight, 3 diagonal entries or 3x3")
    R: Matrix = Field(description="input weight, 2 diagonal entries or 2x2")
    Pf: Matrix = Field(description="terminal weight, 3 diagonal entries or 3x3")

    @field_validator("Q", "Pf")
    @classmethod
    def _three(cls, v: Matrix, info: Any) -> list[list[float]]:
        return _spd(v, 3, info.field_name)

    @field_validator("R")
    @classmethod
    def _two(cls, v: Matrix) -> list[list[float]]:
        return _spd(v, 2, "R")

    @property
    def solver(self) -> str:
        """How the plan's gains are solved (what the solve costs): "constant" or the Riccati flavour."""
        return "constant" if self.gain == "constant" else self.riccati


class EstimatorConfig(_Strict):
    kind: Literal["ekf", "ukf", "pf", "dead_reckoning"] = Field(
        "ekf", description="extended or unscented Kalman, particle filter, or dead reckoning (never updated)"
    )
    negative_information: bool = Field(False, description="use the heard / not-heard state of every sensor")
    initial_estimate: Annotated[list[float], Field(min_length=2, max_length=3)] = Field(
        description="q_hat(0): x, y (m), theta (rad); x, y for a tag (motion random_walk)"
    )
    initial_covariance: Matrix = Field(description="P(0), 3 diagonal entries or 3x3 (m^2, rad^2); 2 or 2x2 for a tag")
    sample_initial_truth: bool = Field(False, description="draw the true start from N(q_hat(0), P(0))")
    particles: Annotated[int, Field(ge=10, le=1_000_000)] = Field(1000, description="pf: number of particles")
    resample_threshold: Annotated[float, Field(gt=0.0, le=1.0)] = Field(
        0.5, description="pf: resample (systematic) when the ESS falls below this share of the particles"
    )
    roughening: Annotated[float, Field(ge=0.0)] = Field(
        0.2, description="pf: K of roughening after resampling, jitter K E n^(-1/3); 0: none"
    )
    shadowing: Literal["white", "gauss_markov"] = Field(
        "white", description="log_distance: white, or each sensor's shadowing a Gauss-Markov state"
    )
    correlation_distance: Pos | None = Field(
        None, description="gauss_markov: m of path over which the shadowing decorrelates (default: the sensing's)"
    )
    offsets: Literal["known", "estimate"] = Field(
        "known", description="log_distance: estimate each sensor's unknown offset as a constant state"
    )
    offset_std: Pos | None = Field(None, description="estimate: the offsets' prior std, dB (default: the sensing's)")
    white_fraction: Annotated[float, Field(ge=0.0, lt=1.0)] = Field(
        0.2, description="gauss_markov: the share of the shadowing's variance taken as white, per reading"
    )
    motion: Literal["inputs", "random_walk", "constant_velocity"] = Field(
        "inputs",
        description="how the belief moves: by the inputs (a robot's), or for a tag without odometry by a random walk "
        "or at a constant velocity",
    )
    motion_std: Pos = Field(
        1.0, description="random_walk: m/√s, the position's spread per square-root second; constant_velocity: m/s², "
        "the white acceleration's (per √Hz)",
    )  # fmt: skip
    miss_window: Pos | None = Field(
        None, description="packets: s of a sensor's silence that count as one miss (default: its advertising interval)"
    )

    @field_validator("initial_covariance")
    @classmethod
    def _square(cls, v: Matrix) -> list[list[float]]:
        return _spd(v, 2 if len(v) == 2 else 3, "initial_covariance")

    @model_validator(mode="after")
    def _motion(self) -> EstimatorConfig:
        if self.motion == "inputs" and (len(self.initial_estimate) != 3 or len(self.initial_covariance) != 3):
            raise ValueError("initial_estimate and initial_covariance need x, y and theta (2 entries are for a tag "
                             "without odometry: estimator.motion: random_walk or constant_velocity)")  # fmt: skip
        if self.motion != "inputs":
            if self.kind == "dead_reckoning":
                raise ValueError(f"dead_reckoning has no motion but the inputs: {self.motion} is for ekf, ukf and pf")
            if self.shadowing != "white" or self.offsets != "known":
                raise ValueError(
                    f"{self.motion} with bias states (shadowing: gauss_markov, offsets: estimate) is not "
                    "supported yet: their decorrelation runs along a path the tag's model does not have"
                )
        return self


class Scenario(_Strict):
    """One experiment: robot, sensors, sensing, noise, trajectory, nominal, controller, estimator."""

    name: Annotated[str, Field(min_length=1, pattern=r"^[A-Za-z0-9_.-]+$")] = Field(description="used in file names")
    description: str = ""
    seed: int = Field(0, ge=0, description="root seed of the run's random stream")
    time: TimeConfig = TimeConfig()
    robot: RobotConfig = RobotConfig()
    sensors: SensorsConfig
    sensing: SensingConfig = SensingConfig()
    noise: NoisesConfig = NoisesConfig()
    trajectory: TrajectoryConfig
    nominal: NominalConfig
    controller: ControllerConfig
    estimator: EstimatorConfig

    @model_validator(mode="after")
    def _per_sensor(self) -> Scenario:
        c, S = self.sensing, self.sensors.count()
        for name, value in (("height", c.height), ("offsets", c.offsets)):
            if isinstance(value, list) and len(value) != S:
                raise ValueError(f"sensing.{name} lists {len(value)} values for {S} sensors: give one per sensor")
        return self

    @model_validator(mode="after")
    def _bias_states(self) -> Scenario:
        e, c = self.estimator, self.sensing
        field = "estimator.shadowing" if e.shadowing == "gauss_markov" else "estimator.offsets"
        if e.shadowing == "white" and e.offsets == "known":
            return self
        if c.model != "log_distance":
            raise ValueError(f"{field}: bias states are in dB and need sensing.model: log_distance")
        if e.kind == "dead_reckoning":
            raise ValueError(f"{field}: dead reckoning has no readings to estimate biases from")
        if e.shadowing == "gauss_markov" and e.correlation_distance is None and c.correlation_distance == 0.0:
            raise ValueError("estimator.correlation_distance: gauss_markov needs one (m), and "
                             "sensing.correlation_distance is 0 (white)")  # fmt: skip
        if e.offsets == "estimate" and e.offset_std is None and not isinstance(c.offsets, OffsetsConfig):
            raise ValueError("estimator.offset_std: estimating offsets needs their prior std (dB), and "
                             "sensing.offsets draws none")  # fmt: skip
        return self

    # -- conversion to the core (:mod:`.convert`), done once per scenario --
    def model(self) -> Model:
        return convert.model(self)

    def path_loss(self) -> PathLoss | None:
        return convert.path_loss(self)

    def desired(self) -> traj.Trajectory:
        return convert.desired(self)

    def weights(self) -> Weights:
        return convert.weights(self)

    def tracking_gains(self) -> TrackingGains:
        return convert.tracking_gains(self)

    def estimator_start(self) -> EstimatorStart:
        return convert.estimator_start(self)

    def controller_settings(self) -> Controller:
        return convert.controller_settings(self)

    def estimator_settings(self) -> Estimator:
        return convert.estimator_settings(self)

    def particles(self) -> int:
        """The particle filter's particles, 0 for a Gaussian filter (what a run-step costs)."""
        from ..engine.estimators import ESTIMATORS

        return self.estimator.particles if ESTIMATORS[self.estimator.kind].particles else 0

    def times(self) -> np.ndarray:
        return np.arange(self.time.steps + 1) * self.time.dt

    # -- variants and text --
    def override(self, changes: Mapping[str, Any]) -> Scenario:
        """A re-validated variant with dotted-path fields changed (``{"sensing.range": 3.0}``); a path
        that names no field, or a value that does not validate, is a :class:`ScenarioError` naming it."""
        from ..checks import mapping
        from .overrides import override

        return override(self, mapping(changes, "changes"))

    def model_copy(self, *, update: Mapping[str, Any] | None = None, deep: bool = False) -> Scenario:
        """pydantic's copy, re-validated: ``update`` replaces whole top-level sections (a partial
        section gets its defaults for the rest); :meth:`override` changes single fields."""
        if not update:
            return super().model_copy(deep=deep)
        data = self.model_dump(mode="json")
        for key, value in update.items():
            data[key] = value.model_dump(mode="json") if isinstance(value, BaseModel) else value
        from .errors import validate_data

        return validate_data(data)

    def to_yaml(self) -> str:
        """The resolved scenario (every default filled in) as YAML that :func:`load_scenario` reads back."""
        return yaml.safe_dump(self.model_dump(mode="json"), sort_keys=False, allow_unicode=True)


from . import convert  # noqa: E402 - after Scenario, which it converts
