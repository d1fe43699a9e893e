"""The scenario's sensor layout, sensing model and noise sections."""

from __future__ import annotations

import re
from typing import Annotated, Literal

import numpy as np
from pydantic import Field, field_validator, model_validator

from ..core.sensing import half_heard_distance
from .fields import MAX_SENSORS, Pair, Pos, _Strict

ID = re.compile(r"[A-Za-z0-9_.:-]+")  # a sensor id: what a column name rss_<id> can carry, unquoted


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
    """Exactly one of ``grid``, ``positions`` or ``random``; ``ids`` names the sensors in layout order."""

    grid: GridLayout | None = None
    positions: Annotated[list[Pair], Field(min_length=1)] | None = Field(None, description="[[x, y], ...] in m")
    random: RandomLayout | None = None
    ids: list[str] | None = Field(
        None, description="the sensors' ids in layout order, as a recording's rss_<id> columns name them "
        "(default: their indices 0, 1, ...)",
    )  # fmt: skip

    @model_validator(mode="after")
    def _one(self) -> SensorsConfig:
        given = [k for k in ("grid", "positions", "random") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError(f"give exactly one sensor layout of grid, positions, random (got {given or 'none'})")
        if self.count() > MAX_SENSORS:
            raise ValueError(f"{self.count():,} sensors; rfnoc simulates at most {MAX_SENSORS:,}")
        if self.ids is not None:
            if len(self.ids) != self.count():
                raise ValueError(f"ids lists {len(self.ids)} ids for {self.count()} sensors: give one per sensor")
            bad = [i for i in self.ids if not ID.fullmatch(i)]
            if bad:
                raise ValueError(f"sensor id {bad[0]!r} is not a name a CSV column can carry (letters, digits, "
                                 "'-', '_', '.', ':')")  # fmt: skip
            twice = sorted({i for i in self.ids if self.ids.count(i) > 1})
            if twice:
                raise ValueError(f"sensor id(s) {', '.join(twice)} given twice")
        return self

    def id_list(self) -> list[str]:
        """The sensors' ids in layout order: ``ids``, or the indices as text."""
        return list(self.ids) if self.ids is not None else [str(j) for j in range(self.count())]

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
    height: float | list[float] = Field(
        0.0,
        description="log_distance: sensor height above the tag's antenna, m, negative below it (one, or one per "
        "sensor)",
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
        (the mean RSS equals the sensitivity: :func:`rfnoc.core.sensing.half_heard_distance`), the
        largest over the sensors' heights (the one nearest the antenna's, above or below); quartic: ``range``."""
        if self.model == "quartic":
            return self.range
        assert self.rss_at_ref is not None and self.exponent is not None and self.sensitivity is not None
        d50 = float(half_heard_distance(self.rss_at_ref, self.sensitivity, self.exponent, self.ref_distance))
        h = min(abs(v) for v in self.height) if isinstance(self.height, list) else self.height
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


class OdometryNoiseConfig(_Strict):
    """How noisy a recording's odometry increments (dx, dy, dtheta) are, per increment: each wheel's
    rotation over it has variance wheel_std² + per_radian |Δφ|, |Δφ| the wheels' mean rotation over it,
    whatever time the increment took."""

    wheel_std: Pos | None = Field(
        None, description="rad, each wheel's rotation noise per increment (default: noise.actuator's over time.dt)"
    )
    per_radian: Annotated[float, Field(ge=0.0)] = Field(
        0.0, description="rad² per rad a wheel turns: the noise growing with the increment (0: none)"
    )


class NoisesConfig(_Strict):
    actuator: NoiseConfig = Field(NoiseConfig(std=0.1), description="wheel speed noise xi, rad/s")
    measurement: NoiseConfig = Field(NoiseConfig(std=0.2), description="signal strength noise zeta")
    odometry: OdometryNoiseConfig = Field(
        OdometryNoiseConfig(), description="replay of odometry increments: their noise, per increment"
    )
