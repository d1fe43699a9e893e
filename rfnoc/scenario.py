"""Scenario files: YAML -> validated, frozen :class:`Scenario` -> the core's objects.

Every field has a unit in its description and a documented default; unknown keys, wrong
types and non-finite numbers are errors. Errors are :class:`ScenarioError`, carrying the
file, the field's dotted path and, where YAML gives it, the line.
"""

from __future__ import annotations

import difflib
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Annotated, Any, Literal, get_args

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from .core import trajectories as traj
from .core.closed_loop import Controller, Estimator, EstimatorStart, Model
from .core.kinematics import Robot
from .core.noise import NoiseModel
from .core.nominal import TrackingGains
from .core.riccati import Weights
from .core.sensing import Detection, PathLoss, Sensing

Pos = Annotated[float, Field(gt=0)]
Pair = Annotated[list[float], Field(min_length=2, max_length=2)]
Pose = Annotated[list[float], Field(min_length=3, max_length=3, description="x (m), y (m), theta (rad)")]
Matrix = list[float] | list[list[float]]
Count = Annotated[int, Field(ge=1)]


MAX_FILE_BYTES = 1 << 20  # a scenario is a page of YAML; more is a wrong path (/dev/zero, a log)
MAX_SENSORS = 100_000  # every sensor is examined at every step of every run
MAX_STEPS = 10**8  # horizon / dt beyond this cannot be held in memory on any machine (23 floats per step)
_INT, _FLOAT = "tag:yaml.org,2002:int", "tag:yaml.org,2002:float"


class YamlLoader(yaml.SafeLoader):
    """PyYAML's safe loader with the YAML 1.1 traps closed: numbers are decimal as a reader reads them
    (``010`` is 10, not octal 8; ``0x10``, ``0b1``, ``1_0`` are refused, not 16, 1 and 10), ``1e-3`` is
    a float (as in YAML 1.2), ``1:00`` is not the sexagesimal number 60 but a string, a key given twice
    is an error, and aliases may not expand a document beyond :data:`MAX_NODES` nodes."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        first: dict[Any, int] = {}
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            if not isinstance(key, (str, int, float, bool)):
                continue  # unhashable keys are refused by construct_mapping itself
            line = key_node.start_mark.line + 1
            if key in first:
                raise yaml.constructor.ConstructorError(
                    None, None, f"duplicate key '{key}' on lines {first[key]} and {line}", key_node.start_mark
                )
            first[key] = line
        return super().construct_mapping(node, deep)


def _not_decimal(loader: yaml.SafeLoader, node: yaml.ScalarNode) -> Any:
    raise yaml.constructor.ConstructorError(
        None, None, f"{node.value!r} is not a decimal number (hexadecimal, octal, binary and digits grouped with _ "
        "are not read as numbers); write it in decimal, or quote it if it is text", node.start_mark)  # fmt: skip


# The resolvers of SafeLoader, with int and float replaced by decimal forms only.
YamlLoader.yaml_implicit_resolvers = {
    first: [(tag, rx) for tag, rx in resolvers if tag not in (_INT, _FLOAT)]
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
YamlLoader.add_implicit_resolver(_INT, re.compile(r"^[-+]?[0-9]+$"), list("-+0123456789"))
YamlLoader.add_constructor(_INT, lambda loader, node: int(str(node.value), 10))  # 010 is 10, not octal 8
YamlLoader.add_implicit_resolver(
    _FLOAT,
    re.compile(
        r"""^(?:[-+]?[0-9]+\.[0-9]*(?:[eE][-+]?[0-9]+)?
        |[-+]?[0-9]+(?:[eE][-+]?[0-9]+)
        |[-+]?\.[0-9]+(?:[eE][-+]?[0-9]+)?
        |[-+]?\.(?:inf|Inf|INF)
        |\.(?:nan|NaN|NAN))$""",
        re.X,
    ),
    list("-+0123456789."),
)
_NOT_DECIMAL = "tag:rfnoc,2026:not-decimal"
YamlLoader.add_implicit_resolver(
    _NOT_DECIMAL, re.compile(r"^[-+]?(?:0[xXoObB][0-9a-fA-F_]*|[0-9._]*_[0-9._]*(?:[eE][-+]?[0-9_]+)?)$"),
    list("-+0123456789."),
)  # fmt: skip
YamlLoader.add_constructor(_NOT_DECIMAL, _not_decimal)
MAX_NODES = 2_000_000  # a 1 MiB file holds fewer; beyond, aliases are expanding it (a "billion laughs")


def _expanded_size(root: yaml.Node) -> int:
    """The number of nodes of the document with every alias expanded, counted without expanding it."""
    sizes: dict[int, int] = {}

    def size(node: yaml.Node) -> int:
        if id(node) in sizes:
            return sizes[id(node)]
        children: list[yaml.Node] = []
        if isinstance(node, yaml.SequenceNode):
            children = node.value
        elif isinstance(node, yaml.MappingNode):
            children = [n for pair in node.value for n in pair]
        sizes[id(node)] = n = 1 + sum(size(c) for c in children)
        return n

    return size(root)


def yaml_load(text: str) -> Any:
    """Parse YAML text (see :class:`YamlLoader`); every failure is a ``yaml.YAMLError``."""
    return _parse(text)[0]


def _parse(text: str) -> tuple[Any, yaml.Node | None]:
    """The data and the node tree (for line numbers) of a YAML document, from one parse."""
    loader = YamlLoader(text)
    try:
        root = loader.get_single_node()
        if root is not None and _expanded_size(root) > MAX_NODES:
            raise yaml.YAMLError(f"aliases expand the document beyond {MAX_NODES:,} values: refused")
        return (loader.construct_document(root) if root is not None else None), root
    except RecursionError:
        raise yaml.YAMLError("nested too deeply") from None
    except ValueError as e:  # e.g. an integer of more than 4300 digits
        raise yaml.YAMLError(str(e).split(";")[0]) from None
    finally:
        loader.dispose()


class ScenarioError(ValueError):
    """A scenario that cannot be used, with where and why."""

    def __init__(self, message: str, source: str | None = None, field: str | None = None, line: int | None = None):
        self.message, self.source, self.field, self.line = message, source, field, line
        where = ":".join(str(p) for p in (source, line) if p is not None)
        super().__init__(": ".join(p for p in (where, field, message) if p))


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False, frozen=True)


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


class GridLayout(_Strict):
    x: Pair = Field(description="first and last column, m")
    y: Pair = Field(description="first and last row, m")
    count: (
        Annotated[int, Field(ge=1)] | Annotated[list[Annotated[int, Field(ge=1)]], Field(min_length=2, max_length=2)]
    ) = Field(description="sensors per axis, or [nx, ny]")


class RandomLayout(_Strict):
    x: Pair = Field(description="x bounds, m")
    y: Pair = Field(description="y bounds, m")
    count: Annotated[int, Field(ge=1)] = Field(description="number of sensors")
    seed: int = Field(0, ge=0, description="seed of the layout, independent of the run seed")

    @field_validator("x", "y")
    @classmethod
    def _ordered(cls, v: list[float]) -> list[float]:
        if not v[0] < v[1]:
            raise ValueError(f"the lower bound must come first and be below the upper one (got {v})")
        return v


class SensorsConfig(_Strict):
    """Exactly one of ``grid``, ``positions`` or ``random``."""

    grid: GridLayout | None = None
    positions: Annotated[list[Pair], Field(min_length=1)] | None = Field(None, description="[[x, y], ...] in m")
    random: RandomLayout | None = None

    @model_validator(mode="after")
    def _one(self) -> SensorsConfig:
        given = [k for k in ("grid", "positions", "random") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError(f"give exactly one sensor layout of grid, positions, random (got {given or 'none'})")
        if self.count() > MAX_SENSORS:
            raise ValueError(f"{self.count():,} sensors; rfnoc simulates at most {MAX_SENSORS:,}")
        return self

    def count(self) -> int:
        """The number of sensors, from the layout alone (nothing allocated)."""
        if self.positions is not None:
            return len(self.positions)
        if self.grid is not None:
            c = self.grid.count
            return c * c if isinstance(c, int) else c[0] * c[1]
        assert self.random is not None
        return self.random.count

    def positions_array(self) -> np.ndarray:
        if self.positions is not None:
            return np.asarray(self.positions, dtype=float)
        if self.grid is not None:
            g = self.grid
            nx, ny = (g.count, g.count) if isinstance(g.count, int) else g.count
            xs, ys = np.linspace(g.x[0], g.x[1], nx), np.linspace(g.y[0], g.y[1], ny)
            return np.array([[x, y] for y in ys for x in xs])
        assert self.random is not None
        r = self.random
        rng = np.random.default_rng(r.seed)
        return np.column_stack([rng.uniform(r.x[0], r.x[1], r.count), rng.uniform(r.y[0], r.y[1], r.count)])


class DetectionConfig(_Strict):
    model: Literal["hard", "logistic"] = Field(
        "hard", description="hard: heard exactly when d <= range; logistic: 1 / (1 + exp((d - range) / width))"
    )
    width: Pos | None = Field(None, description="width of the logistic edge, m (logistic only)")
    miss: Annotated[float, Field(ge=0.0, lt=1.0)] = Field(0.0, description="missed-detection probability in range")

    @model_validator(mode="after")
    def _width(self) -> DetectionConfig:
        if self.model == "logistic" and self.width is None:
            raise ValueError("logistic detection needs 'width' (m)")
        if self.model == "hard" and self.width is not None:
            raise ValueError("hard detection takes no 'width'")
        return self

    def to_core(self) -> Detection:
        return Detection(self.model, self.width or 0.0, self.miss)


class OffsetsConfig(_Strict):
    std: Annotated[float, Field(ge=0.0)] = Field(description="dB: per-sensor offsets drawn once per run")


class SensingConfig(_Strict):
    model: Literal["quartic", "log_distance"] = Field(
        "quartic", description="quartic: the paper's rho(d); log_distance: path loss in dBm with shadowing"
    )
    peak: Pos = Field(1.0, description="quartic: m_bar, reading at a sensor")
    range: Pos = Field(4.0, description="quartic: d_bar, sensing range, m (log_distance: the range emerges)")
    detection: DetectionConfig = Field(DetectionConfig(), description="quartic: probability of hearing a sensor")
    rss_at_ref: float | None = Field(None, description="log_distance: mean RSS at ref_distance, dBm")
    ref_distance: Pos = Field(1.0, description="log_distance: d0, m")
    exponent: Pos | None = Field(None, description="log_distance: path-loss exponent n")
    shadowing_std: Pos | None = Field(None, description="log_distance: log-normal shadowing, dB")
    correlation_distance: Annotated[float, Field(ge=0.0)] = Field(
        0.0, description="log_distance: m, exponentially correlated shadowing along the path (0: white)"
    )
    sensitivity: float | None = Field(None, description="log_distance: dBm; a packet is heard above it")
    packet_loss: Annotated[float, Field(ge=0.0, lt=1.0)] = Field(0.0, description="log_distance: probability")
    quantization: Annotated[float, Field(ge=0.0, le=20.0)] = Field(
        0.0, description="log_distance: dB step of readings (0: none; radios round to 1 or 2 dB)"
    )
    height: Annotated[float, Field(ge=0.0)] | list[Annotated[float, Field(ge=0.0)]] = Field(
        0.0, description="log_distance: sensor height above the antenna, m (one, or one per sensor)"
    )
    offsets: OffsetsConfig | list[float] | None = Field(
        None, description="log_distance: per-sensor calibration offsets, dB: a list (known), or {std} (drawn)"
    )

    @model_validator(mode="after")
    def _model(self) -> SensingConfig:
        needed = ("rss_at_ref", "exponent", "shadowing_std", "sensitivity")
        if self.model == "quartic":
            given = [k for k in needed if getattr(self, k) is not None]
            if given or self.offsets is not None:
                extra = ", ".join(given or ["offsets"])
                raise ValueError(f"the quartic model takes no {extra}: set model: log_distance")
            return self
        missing = [k for k in needed if getattr(self, k) is None]
        if missing:
            raise ValueError(f"log_distance needs {', '.join(missing)}")
        assert self.rss_at_ref is not None and self.sensitivity is not None
        if self.sensitivity >= self.rss_at_ref:
            raise ValueError(
                f"sensitivity {self.sensitivity:g} dBm is not below rss_at_ref {self.rss_at_ref:g} dBm: "
                "no sensor would be heard beyond ref_distance"
            )
        return self

    def emergent_range(self) -> float:
        """log_distance: the horizontal distance at which half the packets above the loss are heard
        (the mean RSS equals the sensitivity), at the first sensor's height; quartic: ``range``."""
        if self.model == "quartic":
            return self.range
        assert self.rss_at_ref is not None and self.exponent is not None and self.sensitivity is not None
        d50 = self.ref_distance * 10.0 ** ((self.rss_at_ref - self.sensitivity) / (10.0 * self.exponent))
        h = self.height if isinstance(self.height, float) else self.height[0]
        return float(np.sqrt(max(d50 * d50 - h * h, 0.0)))


class NoiseConfig(_Strict):
    model: Literal["gaussian", "bounded"] = Field(
        "gaussian", description="gaussian (std) or uniform in a ball (radius)"
    )
    mean: float = Field(0.0, description="mean of every component (rad/s for wheels)")
    std: Pos | None = Field(None, description="standard deviation, for gaussian")
    radius: Pos | None = Field(None, description="ball radius, for bounded")

    @model_validator(mode="after")
    def _scale(self) -> NoiseConfig:
        need, other = ("std", "radius") if self.model == "gaussian" else ("radius", "std")
        if getattr(self, need) is None:
            raise ValueError(f"{self.model} noise needs '{need}'")
        if getattr(self, other) is not None:
            raise ValueError(f"{self.model} noise takes '{need}', not '{other}'")
        return self

    def to_core(self) -> NoiseModel:
        scale = self.std if self.model == "gaussian" else self.radius
        assert scale is not None
        return NoiseModel(self.model, self.mean, scale)


class NoisesConfig(_Strict):
    actuator: NoiseConfig = Field(NoiseConfig(std=0.1), description="wheel speed noise xi, rad/s")
    measurement: NoiseConfig = Field(NoiseConfig(std=0.2), description="signal strength noise zeta")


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
    initial_estimate: Pose = Field(description="q_hat(0)")
    initial_covariance: Matrix = Field(description="P(0), 3 diagonal entries or 3x3 (m^2, rad^2)")
    sample_initial_truth: bool = Field(False, description="draw the true start from N(q_hat(0), P(0))")
    particles: Annotated[int, Field(ge=10, le=1_000_000)] = Field(1000, description="pf: number of particles")
    resample_threshold: Annotated[float, Field(gt=0.0, le=1.0)] = Field(
        0.5, description="pf: resample (systematic) when the ESS falls below this share of the particles"
    )
    roughening: Annotated[float, Field(ge=0.0)] = Field(
        0.2, description="pf: K of roughening after resampling, jitter K E n^(-1/3); 0: none"
    )

    @field_validator("initial_covariance")
    @classmethod
    def _three(cls, v: Matrix) -> list[list[float]]:
        return _spd(v, 3, "initial_covariance")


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

    # -- conversion to the core, done once per scenario --
    def model(self) -> Model:
        rb = self.robot
        robot = Robot(rb.wheel_radius, rb.wheel_base, (rb.u_max_right, rb.u_max_left))
        sensing = Sensing(self.sensors.positions_array(), self.sensing.peak, self.sensing.emergent_range(),
                          self.path_loss())  # fmt: skip
        return Model(robot, sensing, self.noise.actuator.to_core(), self.noise.measurement.to_core(), self.time.dt,
                     self.sensing.detection.to_core())  # fmt: skip

    def path_loss(self) -> PathLoss | None:
        c, S = self.sensing, self.sensors.count()
        if c.model != "log_distance":
            return None
        assert c.rss_at_ref is not None and c.exponent is not None and c.shadowing_std is not None
        assert c.sensitivity is not None
        heights = np.broadcast_to(np.asarray(c.height, dtype=float), (S,)).copy()
        known = np.asarray(c.offsets, dtype=float) if isinstance(c.offsets, list) else np.zeros(S)
        drawn = c.offsets.std if isinstance(c.offsets, OffsetsConfig) else 0.0
        return PathLoss(c.rss_at_ref, c.ref_distance, c.exponent, c.shadowing_std, c.correlation_distance,
                        c.sensitivity, c.packet_loss, c.quantization, heights, known, drawn)  # fmt: skip

    def desired(self) -> traj.Trajectory:
        c = self.trajectory
        if isinstance(c, LineTrajectory):
            return traj.Line((c.start[0], c.start[1]), c.heading, c.speed)
        if isinstance(c, CircleTrajectory):
            return traj.Circle((c.center[0], c.center[1]), c.radius, c.speed, c.phase, c.clockwise)
        if isinstance(c, LemniscateTrajectory):
            return traj.Lemniscate((c.center[0], c.center[1]), c.half_width, c.half_height, c.period)
        if isinstance(c, SinusoidTrajectory):
            return traj.Sinusoid((c.start[0], c.start[1]), c.heading, c.speed, c.amplitude, c.wavelength)
        return traj.Waypoints(tuple((p[0], p[1]) for p in c.points), self.time.horizon)

    def weights(self) -> Weights:
        c = self.controller
        return Weights(np.asarray(c.Q), np.asarray(c.R), np.asarray(c.Pf))

    def tracking_gains(self) -> TrackingGains:
        g = self.nominal.gains
        return TrackingGains(g.k_x, g.k_y, g.k_theta)

    def estimator_start(self) -> EstimatorStart:
        e = self.estimator
        return EstimatorStart(np.asarray(e.initial_estimate), np.asarray(e.initial_covariance), e.sample_initial_truth)

    def particles(self) -> int:
        """The particle filter's particles, 0 for a Gaussian filter (what a run-step costs)."""
        from .engine.estimators import ESTIMATORS

        return self.estimator.particles if ESTIMATORS[self.estimator.kind].particles else 0

    def controller_settings(self) -> Controller:
        c = self.controller
        return Controller(c.law, c.feedback, self.tracking_gains())

    def estimator_settings(self) -> Estimator:
        e = self.estimator
        return Estimator(e.kind, e.negative_information, e.particles, e.resample_threshold, e.roughening)

    def times(self) -> np.ndarray:
        return np.arange(self.time.steps + 1) * self.time.dt

    # -- variants and text --
    def override(self, changes: Mapping[str, Any]) -> Scenario:
        """A re-validated variant with dotted-path fields changed (``{"sensing.range": 3.0}``); a path
        that names no field, or a value that does not validate, is a :class:`ScenarioError` naming it."""
        from .checks import mapping

        return override(self, mapping(changes, "changes"))

    def model_copy(self, *, update: Mapping[str, Any] | None = None, deep: bool = False) -> Scenario:
        """pydantic's copy, re-validated: ``update`` replaces whole top-level sections (a partial
        section gets its defaults for the rest); :meth:`override` changes single fields."""
        if not update:
            return super().model_copy(deep=deep)
        data = self.model_dump(mode="json")
        for key, value in update.items():
            data[key] = value.model_dump(mode="json") if isinstance(value, BaseModel) else value
        return validate_data(data)

    def to_yaml(self) -> str:
        """The resolved scenario (every default filled in) as YAML that :func:`load_scenario` reads back."""
        return yaml.safe_dump(self.model_dump(mode="json"), sort_keys=False, allow_unicode=True)


# ---------------------------------------------------------------- loading and errors


def _describe(err: dict[str, Any], data: Any) -> tuple[str, list[str]]:
    """Message and dotted path for one validation error.

    pydantic's ``loc`` also names union members (``sinusoid``, ``list[float]``); only the
    elements found in the data, and the last one (a missing or unknown key), are kept.
    """
    path: list[str] = []
    node = data
    loc = list(err["loc"])
    for i, key in enumerate(loc):
        if isinstance(node, dict) and key in node:
            node = node[key]
        elif isinstance(node, list) and isinstance(key, int) and key < len(node):
            node = node[key]
        elif i < len(loc) - 1 or not isinstance(node, dict):
            continue  # a union member's name, not a key of the file
        path.append(str(key))
    msg = err["msg"]
    if err["type"] == "union_tag_invalid":
        ctx = err["ctx"]
        path.append(ctx["discriminator"].strip("'"))
        msg = f"unknown {path[-1]} {ctx['tag']!r}; expected one of {ctx['expected_tags']}"
    elif err["type"] == "extra_forbidden":
        msg = "unknown key"
    elif err["type"] == "missing":
        msg = "required field is missing"
    elif msg.startswith("Value error, "):
        msg = msg[len("Value error, ") :]
    shown = ("extra_forbidden", "missing", "value_error", "union_tag_invalid")
    if err["type"] not in shown and not isinstance(err.get("input"), (dict, list, type(None))):
        msg += f" (got {err['input']!r})"
    return msg, path


def _suggest(path: list[str], data: Any) -> str:
    """'did you mean' for an unknown key, from the fields of the model it sits in (for a tagged
    union such as ``trajectory``, the member that the data's ``type`` names)."""
    models: list[Any] = [Scenario]
    node = data
    for key in path[:-1]:
        fields = [m.model_fields[key] for m in models if key in m.model_fields]
        args = [a for f in fields for a in getattr(f.annotation, "__args__", (f.annotation,))]
        models = [a for a in args if isinstance(a, type) and issubclass(a, BaseModel)]
        node = node.get(key) if isinstance(node, dict) else None
        tag = node.get("type") if isinstance(node, dict) else None
        tagged = [m for m in models if "type" in m.model_fields and tag in get_args(m.model_fields["type"].annotation)]
        models = tagged or models
        if not models:
            return ""
    names = sorted({n for m in models for n in m.model_fields})
    close = difflib.get_close_matches(path[-1], names, n=1)
    if close and close[0] != path[-1]:
        return f"; did you mean '{close[0]}'?"
    if len(path) > 1 and isinstance(node, dict) and "type" in node:
        return f"; a {path[-2]} of type '{node['type']}' takes: {', '.join(names)}"
    return f"; expected one of: {', '.join(names)}"


def _line_of(root: yaml.Node | None, path: list[str]) -> int | None:
    """1-based line of the deepest YAML node on ``path``."""
    node, line = root, None
    for key in path:
        if isinstance(node, yaml.MappingNode):
            for k, v in node.value:
                if k.value == key:
                    line, node = k.start_mark.line + 1, v
                    break
            else:
                return line
        elif isinstance(node, yaml.SequenceNode) and key.isdigit() and int(key) < len(node.value):
            node = node.value[int(key)]
            line = node.start_mark.line + 1
        else:
            return line
    return line


def validate_data(data: Any, source: str | None = None, root: yaml.Node | None = None) -> Scenario:
    """Validate parsed scenario data; raise :class:`ScenarioError` with the first error."""
    if not isinstance(data, dict):
        raise ScenarioError(
            "is empty" if data is None else f"must be a mapping of scenario fields, not {type(data).__name__}", source
        )
    try:
        return Scenario.model_validate(data)
    except ValidationError as e:
        # A misspelt key also makes the real one "missing": report the unknown key first.
        errors = sorted(e.errors(), key=lambda x: x["type"] != "extra_forbidden")
        err = errors[0]
        msg, path = _describe(dict(err), data)
        if err["type"] == "extra_forbidden":
            msg += _suggest(path, data)
        more = len({tuple(_describe(dict(x), data)[1]) for x in errors} - {tuple(path)})
        if more:
            msg += f" (and {more} more error{'s' if more > 1 else ''})"
        raise ScenarioError(msg, source, ".".join(path) or None, _line_of(root, path)) from None


def set_path(data: dict[str, Any], path: str, value: Any) -> None:
    """Set a dotted path in a resolved scenario dict; the path must already exist."""
    node: Any = data
    keys = path.split(".")
    for i, key in enumerate(keys):
        if not isinstance(node, dict) or key not in node:
            import difflib

            where = ".".join(keys[:i]) or "the scenario"
            options = list(node) if isinstance(node, dict) else []
            close = difflib.get_close_matches(key, options, n=1)
            hint = f"; did you mean '{'.'.join(keys[:i] + [close[0]])}'?" if close else ""
            raise ScenarioError(f"no field '{path}' in the scenario ('{key}' is not in {where}){hint}")
        if i == len(keys) - 1:
            node[key] = value
        else:
            node = node[key]


def override(scenario: Scenario, changes: dict[str, Any]) -> Scenario:
    """A re-validated variant of ``scenario`` with dotted-path fields changed (``{"sensing.range": 3.0}``)."""
    data = scenario.model_dump(mode="json")
    for path, value in changes.items():
        set_path(data, path, value)
    try:
        return validate_data(data)
    except ScenarioError as e:
        given = ", ".join(f"{p}={v}" for p, v in changes.items())
        raise ScenarioError(f"{e.message} (with {given})", None, e.field) from None


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file."""
    return read_scenario(path)[0]


def read_scenario(path: str | Path) -> tuple[Scenario, bytes]:
    """Read a scenario file once: the validated scenario and the very bytes it came from
    (a pipe or FIFO can be read only once, and the log attaches what was parsed)."""
    p = Path(path)
    data = read_bytes(p)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise ScenarioError(f"cannot be read: not UTF-8 text ({e.reason} at byte {e.start})", str(p)) from None
    try:
        parsed, root = _parse(text)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        problem = getattr(e, "problem", None) or str(e).splitlines()[0]
        raise ScenarioError(f"invalid YAML: {problem}", str(p), None, mark.line + 1 if mark else None) from None
    return validate_data(parsed, str(p), root), data


def read_bytes(p: Path) -> bytes:
    """A scenario file's bytes (at most :data:`MAX_FILE_BYTES`), or a ScenarioError saying why not."""
    try:
        with open(p, "rb") as f:
            data = f.read(MAX_FILE_BYTES + 1)
    except FileNotFoundError:
        raise ScenarioError("no such file", str(p)) from None
    except IsADirectoryError:
        raise ScenarioError("is a directory, not a scenario file", str(p)) from None
    except OSError as e:
        raise ScenarioError(f"cannot be read: {e.strerror or e}", str(p)) from None
    if len(data) > MAX_FILE_BYTES:
        raise ScenarioError(f"is larger than {MAX_FILE_BYTES >> 20} MiB: not a scenario file", str(p))
    return data
