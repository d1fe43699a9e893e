"""Before deploying sensors: maps of what the robot will hear and how well one sample fixes its position
(``rfnoc map``), and layouts chosen to make that bound small along the nominal path (``rfnoc design``).
The information is :mod:`rfnoc.core.single_fix`'s; the nominal and its PCRB are the scenario's own.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .core import pcrb, single_fix
from .errors import CsvError
from .experiment import prepare
from .scenario import Scenario
from .scenario.sensing import GridLayout, SensorsConfig

Array = np.ndarray
PAIRS = 500_000  # position-sensor pairs per block: a block's per-sensor information takes some 30 MB


@dataclass(frozen=True)
class FieldMap:
    """Maps on a grid of cell centres ``x [nx]``, ``y [ny]`` (m; arrays ``[ny, nx]``, row i at y[i]):
    ``expected_heard`` (the sum of P_d), ``at_least`` ``[3, ny, nx]`` (P of hearing at least 1, 2, 3
    sensors), the single-fix bounds in m (``readings_bound`` from the readings alone, ``bound`` with the
    heard set's information too, ``heard_set_bound`` from the heard set alone; inf: no fix). Along the
    nominal path (``path_t`` ``[K]``, ``path`` ``[K, 2]``): the same bounds there and ``pcrb``, the
    readings-only PCRB's position RMS (``rfnoc.core.pcrb.along_nominal``)."""

    x: Array
    y: Array
    sensors: Array
    sensor_ids: list[str]
    expected_heard: Array
    at_least: Array
    readings_bound: Array
    bound: Array
    heard_set_bound: Array
    path_t: Array
    path: Array
    path_readings_bound: Array
    path_bound: Array
    pcrb: Array
    resolution: float = field(default=0.0)

    def arrays(self) -> dict[str, Array]:
        """Every array by name (for ``.npz``); the ids as an array of text."""
        return {k: np.asarray(v) for k, v in self.__dict__.items()}

    def summary(self) -> dict[str, float]:
        """The numbers a person checks first: coverage shares of the field, and the bounds along the path."""
        finite = np.isfinite(self.bound)
        out = {f"share heard >= {n}": float(np.mean(self.at_least[n - 1] >= 0.5)) for n in (1, 2, 3)}
        out["share with a fix"] = float(np.mean(finite))
        out["median bound over the field (m)"] = float(np.median(self.bound))
        out["worst bound along the path (m)"] = float(np.max(self.path_bound))
        out["mean bound along the path (m)"] = float(np.mean(self.path_bound))
        out["worst readings-only bound along the path (m)"] = float(np.max(self.path_readings_bound))
        out["worst PCRB along the path (m)"] = float(np.max(self.pcrb))
        return out


def information(scenario: Scenario, positions: Array, candidates: Array | None = None) -> tuple[Array, Array, Array]:
    """:func:`rfnoc.core.single_fix.sensor_information` for the scenario's sensors (or ``candidates``),
    a block of positions at a time."""
    model = scenario.model()
    step = _step(scenario.sensors.count() if candidates is None else len(candidates))
    parts = [single_fix.sensor_information(model, positions[i : i + step], candidates)
             for i in range(0, positions.shape[0], step)]  # fmt: skip
    return tuple(np.concatenate([p[n] for p in parts]) for n in range(3))  # type: ignore[return-value]


def _step(sensors: int) -> int:
    return max(1, PAIRS // max(sensors, 1))


def default_bounds(scenario: Scenario, path: Array) -> tuple[float, float, float, float]:
    """The sensors' and the path's bounding box, with half the sensing range around it."""
    pts = np.vstack([scenario.sensors.positions_array(), path])
    margin = 0.5 * scenario.sensing.emergent_range()
    (x0, y0), (x1, y1) = pts.min(axis=0) - margin, pts.max(axis=0) + margin
    return float(x0), float(x1), float(y0), float(y1)


def nominal_path(scenario: Scenario) -> tuple[Array, Array, Array]:
    """The nominal's times ``[K]``, positions ``[K, 2]`` and the readings-only PCRB's position RMS ``[K]``."""
    p = prepare(scenario, cache=True)
    B = pcrb.along_nominal(p.model, p.plan.nominal, p.start.covariance)
    return p.plan.nominal.t, p.plan.nominal.pose[:, :2], pcrb.position_rms(B)


def field_map(scenario: Scenario, resolution: float = 0.1,
              bounds: tuple[float, float, float, float] | None = None) -> FieldMap:  # fmt: skip
    """The maps of :class:`FieldMap` over ``bounds`` (x0, x1, y0, y1 in m; default :func:`default_bounds`)
    at ``resolution`` m."""
    if not resolution > 0:
        raise ValueError(f"the map's resolution must be a positive number of m (got {resolution})")
    t, path, B = nominal_path(scenario)
    x0, x1, y0, y1 = bounds if bounds is not None else default_bounds(scenario, path)
    if not (x0 < x1 and y0 < y1):
        raise ValueError(f"the map's bounds must be x0 < x1 and y0 < y1 (got {x0:g}, {x1:g}, {y0:g}, {y1:g})")
    nx, ny = max(1, round((x1 - x0) / resolution)), max(1, round((y1 - y0) / resolution))
    if nx * ny > 25_000_000:
        raise ValueError(f"a {nx} x {ny} map is past 25 million cells: give a coarser resolution")
    x = x0 + resolution * (np.arange(nx) + 0.5)
    y = y0 + resolution * (np.arange(ny) + 0.5)
    grid = np.stack(np.meshgrid(x, y), axis=-1).reshape(-1, 2)
    heard_n = np.empty((3, grid.shape[0]))
    expected, Jr, Jh = np.empty(grid.shape[0]), np.empty((grid.shape[0], 3)), np.empty((grid.shape[0], 3))
    model, step = scenario.model(), _step(scenario.sensors.count())
    for i in range(0, grid.shape[0], step):  # summed over the sensors a block at a time
        block = slice(i, i + step)
        r, h, pd = single_fix.sensor_information(model, grid[block])
        expected[block], heard_n[:, block] = pd.sum(axis=-1), single_fix.at_least(pd)
        Jr[block], Jh[block] = r.sum(axis=-2), h.sum(axis=-2)
    pr, ph, _ = information(scenario, path)
    Jr_path, Jh_path = pr.sum(axis=-2), ph.sum(axis=-2)
    shape = (ny, nx)
    return FieldMap(
        x, y, scenario.sensors.positions_array(), scenario.sensors.id_list(), expected.reshape(shape),
        heard_n.reshape(3, *shape), single_fix.bound(Jr).reshape(shape), single_fix.bound(Jr + Jh).reshape(shape),
        single_fix.bound(Jh).reshape(shape), t, path, single_fix.bound(Jr_path), single_fix.bound(Jr_path + Jh_path),
        B, float(resolution),
    )  # fmt: skip


@dataclass(frozen=True)
class Layout:
    """A layout chosen by :func:`design`: ``positions`` ``[N, 2]`` (m) and their ``ids``; ``objective``
    ("worst" or "mean": of the single-fix bound, readings and heard set, over the nominal path) and its
    ``value`` (m), beside the scenario's own layout, a regular grid of N over the sensors' bounding box,
    and every candidate at once (a bound the best N cannot beat); the bound along the path (``path_t``,
    ``path``) of each; ``bounds`` the field the candidates were drawn in."""

    positions: Array
    ids: list[str]
    objective: str
    values: dict[str, float]
    grid: Array
    candidates: Array
    path_t: Array
    path: Array
    path_bounds: dict[str, Array]
    bounds: tuple[float, float, float, float]  # x0, x1, y0, y1

    def sensors_block(self) -> dict[str, object]:
        """The scenario's ``sensors:`` section for this layout."""
        return {"positions": [[round(float(a), 6), round(float(b), 6)] for a, b in self.positions], "ids": self.ids}


def candidates_of(spec: str | Path, bounds: tuple[float, float, float, float]) -> Array:
    """``grid:SPACING`` (a square grid of cell centres over ``bounds``) or a CSV file with columns x, y."""
    text = str(spec)
    if text.startswith("grid:"):
        try:
            spacing = float(text.removeprefix("grid:"))
        except ValueError:
            spacing = math.nan
        if not spacing > 0:
            raise ValueError(f"candidates {text!r}: write grid:SPACING with SPACING a positive number of m")
        x0, x1, y0, y1 = bounds
        xs = x0 + spacing * (np.arange(max(1, round((x1 - x0) / spacing))) + 0.5)
        ys = y0 + spacing * (np.arange(max(1, round((y1 - y0) / spacing))) + 0.5)
        return np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)
    path = Path(text)
    try:
        with open(path, newline="", encoding="utf-8-sig") as f:
            rows = list(csv.DictReader(f))
    except OSError as e:
        raise CsvError(f"{path}: cannot be read ({e.strerror or e})") from None
    if not rows or not {"x", "y"} <= set(rows[0]):
        raise CsvError(f"{path}: a candidates file has a header with columns x, y (m), then one row per position")
    out = []
    for k, row in enumerate(rows):
        try:
            out.append((float(row["x"]), float(row["y"])))
        except (TypeError, ValueError):
            raise CsvError(f"{path}:{k + 2}: x, y must be numbers (got {row['x']!r}, {row['y']!r})") from None
    pts = np.array(out)
    if not np.all(np.isfinite(pts)):
        raise CsvError(f"{path}: a candidate position is not finite")
    return pts


def regular_grid(n: int, box: tuple[float, float, float, float]) -> Array:
    """n sensors on the most nearly square grid nx x ny = n over ``box`` (corners included, as a
    scenario's ``sensors.grid``); a prime n gives one line, through the middle."""
    x0, x1, y0, y1 = box
    aspect = (x1 - x0) / (y1 - y0) if y1 > y0 else 1.0
    nx = min((d for d in range(1, n + 1) if n % d == 0), key=lambda d: abs(math.log(d / (n / d) / aspect)))
    ny = n // nx
    grid = GridLayout(x=_span(x0, x1, nx), y=_span(y0, y1, ny), count=[nx, ny])
    return SensorsConfig(grid=grid).positions_array()


def _span(low: float, high: float, count: int) -> list[float]:
    """A grid axis' first and last values: the box's edges, or its middle for a single row."""
    return [low, high] if count > 1 else [(low + high) / 2] * 2


def design(scenario: Scenario, sensors: int, candidates: str | Path | Array = "grid:1.0", objective: str = "worst",
           bounds: tuple[float, float, float, float] | None = None) -> Layout:  # fmt: skip
    """Choose ``sensors`` positions out of ``candidates`` (a :func:`candidates_of` spec or an array ``[C, 2]``)
    minimising the worst or mean single-fix bound along the nominal path (:mod:`rfnoc.core.layout_design`)."""
    from .core import layout_design

    if objective not in ("worst", "mean"):
        raise ValueError(f"objective {objective!r}: the worst or the mean bound along the path")
    t, path, _ = nominal_path(scenario)
    box = bounds if bounds is not None else default_bounds(scenario, path)
    cand = np.asarray(candidates, dtype=float) if isinstance(candidates, np.ndarray) else candidates_of(candidates, box)
    if not 1 <= sensors <= cand.shape[0]:
        raise ValueError(f"{sensors} sensors: choose between 1 and the {cand.shape[0]} candidates")
    r, h, _ = information(scenario, path, cand)
    info = np.swapaxes(r + h, 0, 1)  # [C, K, 3]
    prior = 1.0 / ((box[1] - box[0]) ** 2 + (box[3] - box[2]) ** 2)  # "somewhere in the field": no inf to compare
    chosen = layout_design.choose(info, sensors, objective, prior)
    own = scenario.sensors.positions_array()
    spread = own if own.shape[0] > 1 else path  # the grid spans the scenario's sensors, as a sensors.grid does
    grid = regular_grid(sensors, (spread[:, 0].min(), spread[:, 0].max(), spread[:, 1].min(), spread[:, 1].max()))
    path_bounds = {
        "designed": single_fix.bound(info[chosen].sum(axis=0)),
        "scenario": _path_bound(scenario, path, None),
        "grid": _path_bound(scenario, path, grid),
        "every candidate": single_fix.bound(info.sum(axis=0)),
    }
    reduce = np.max if objective == "worst" else np.mean
    values = {k: float(reduce(v)) for k, v in path_bounds.items()}
    ids = [f"D{i}" for i in range(sensors)]
    return Layout(cand[chosen], ids, objective, values, grid, cand, t, path, path_bounds, box)


def _path_bound(scenario: Scenario, path: Array, positions: Array | None) -> Array:
    r, h, _ = information(scenario, path, positions)
    return single_fix.bound((r + h).sum(axis=-2))
