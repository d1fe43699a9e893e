"""The grid of a sweep: axes (a dotted path and its values), the definition that decides the results
(``sweep.json``), and the points, each with its re-validated scenario and stable ids."""

from __future__ import annotations

import collections
import functools
import hashlib
import itertools
import json
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

from ..errors import ScenarioError, SweepError
from ..plan_cache import plan_key
from ..scenario import Scenario, set_path, validate_data

NOT_SWEPT = {
    "seed": "repetitions draw their seeds from the root seed and the repetition number",
    "name": "it names the sweep and its files, and changes no result",
    "description": "it changes no result",
}


MAX_AXIS_VALUES = 1_000_000
# A grid of more points streams: each point is validated when its runs are sent out, not all first (at
# about a millisecond a point, a million would take a quarter of an hour before the first run).
STREAMED = 10_000


@dataclass(frozen=True)
class Axis:
    """One swept field: its dotted path and values."""

    path: str
    values: tuple[Any, ...]


def check_axes(axes: Sequence[Axis]) -> None:
    """Refuse axes that cannot mean anything: a field swept twice, a value given twice, an unsweepable field."""
    paths = [a.path for a in axes]
    if len(set(paths)) != len(paths):
        raise SweepError(f"a field is swept twice: {', '.join(sorted({p for p in paths if paths.count(p) > 1}))}")
    for a in axes:
        if a.path in NOT_SWEPT:
            raise SweepError(f"'{a.path}' cannot be swept: {NOT_SWEPT[a.path]}")
        seen = collections.Counter(map(_value_key, a.values))
        if len(seen) < len(a.values):
            key, n = seen.most_common(1)[0]
            value = next(v for v in a.values if _value_key(v) == key)
            raise SweepError(f"{a.path}: {json.dumps(value)} is given {n} times; give each value once")


def _value_key(v: Any) -> tuple[type, Any]:
    """What makes two axis values the same: their JSON (1 and 1.0, True and 1 differ), without encoding
    every scalar (an axis may hold a million)."""
    if type(v) is float and v == v and v != 0.0 or type(v) in (int, str, bool) or v is None:
        return type(v), v
    if type(v) is float:
        return float, repr(v)  # as in JSON: -0.0 and 0.0 differ, NaN equals NaN
    return type(v), json.dumps(v, sort_keys=True)


@dataclass(frozen=True)
class SweepDefinition:
    """Everything that decides a sweep's results; stored as ``sweep.json``."""

    scenario: dict[str, Any]  # the resolved base scenario
    axes: tuple[Axis, ...]
    seeds: int
    root_seed: int

    def to_json(self) -> dict[str, Any]:
        return {
            "scenario": self.scenario,
            "axes": [{"path": a.path, "values": list(a.values)} for a in self.axes],
            "seeds": self.seeds,
            "root_seed": self.root_seed,
        }

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> SweepDefinition:
        """The definition as ``sweep.json`` holds it (:meth:`to_json`)."""
        axes = tuple(Axis(a["path"], tuple(a["values"])) for a in data["axes"])
        return cls(data["scenario"], axes, int(data["seeds"]), int(data["root_seed"]))

    def digest(self) -> str:
        return _digest(self.to_json())

    def identity(self) -> dict[str, Any]:
        """What decides results: the definition without the free-text description."""
        return _without_description(self.to_json())


def _without_description(defn: dict[str, Any]) -> dict[str, Any]:
    out = json.loads(json.dumps(defn))
    out.get("scenario", {}).pop("description", None)
    return out


def _digest(obj: Any) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


@dataclass(frozen=True)
class Point:
    """One grid point: its coordinates, its validated scenario and stable ids."""

    coords: tuple[tuple[str, Any], ...]
    scenario: Scenario
    point_id: str
    plan_key: str
    batch_key: str  # points with the same key can run in one batch (per-run parameters differ)

    @functools.cached_property
    def set_options(self) -> str:
        """`` --set path=value`` for each coordinate: this point from the sweep's base scenario."""
        import shlex

        return "".join(f" --set {shlex.quote(f'{p}={json.dumps(v)}')}" for p, v in self.coords)


class GridPoint(NamedTuple):
    """A grid point as the finished sweep needs it: coordinates and id, without its scenario."""

    coords: tuple[tuple[str, Any], ...]
    point_id: str


def expand(defn: SweepDefinition) -> list[Point]:
    """All grid points, each re-validated; raise SweepError listing every invalid one."""
    return _all_valid(iter_points(defn), "grid point")


def iter_points(defn: SweepDefinition) -> Iterator[Point | str]:
    """The grid points in grid order, each validated when it is reached: its Point, or (invalid) the line
    that says why. Two values that validate to one point are a SweepError."""
    base = json.dumps(defn.scenario)  # each point's scenario starts as a fresh copy of it
    for axis in defn.axes:
        set_path(json.loads(base), axis.path, None)  # the path exists
    seen: dict[str, int] = {}
    for index, combo in enumerate(itertools.product(*(a.values for a in defn.axes))):
        coords = tuple(zip((a.path for a in defn.axes), combo, strict=True))
        point = _point(json.loads(base), coords)
        if isinstance(point, Point):
            if point.point_id in seen:  # e.g. 3 and 3.0: two values, one scenario, its runs counted twice
                first = _coords_text(coords_at(defn.axes, seen[point.point_id]))
                raise SweepError(f"{first} and {_coords_text(coords)} are the same point once validated; give each "
                                 "value once")  # fmt: skip
            seen[point.point_id] = index
        yield point


def coords_at(axes: Sequence[Axis], index: int) -> tuple[tuple[str, Any], ...]:
    """The coordinates of the grid's point ``index`` (grid order: the last axis fastest)."""
    values = []
    for axis in reversed(axes):
        index, k = divmod(index, len(axis.values))
        values.append(axis.values[k])
    return tuple(zip((a.path for a in axes), reversed(values), strict=True))


def check_values(defn: SweepDefinition) -> list[Point]:
    """Each axis value alone on the base scenario, validated (the other axes at the base's values): raise
    SweepError listing every invalid one. What a streamed grid checks before it starts."""
    base = json.dumps(defn.scenario)
    for axis in defn.axes:
        set_path(json.loads(base), axis.path, None)  # the path exists
    return _all_valid((_point(json.loads(base), ((a.path, v),)) for a in defn.axes for v in a.values), "value")


def _all_valid(points: Iterable[Point | str], what: str) -> list[Point]:
    """The points, or a SweepError listing the lines of every invalid one (``what``: how to name one)."""
    valid, bad = [], []
    for point in points:
        if isinstance(point, Point):
            valid.append(point)
        else:
            bad.append(point)
    if bad:
        raise SweepError(f"{len(bad)} {what}{'s are' if len(bad) > 1 else ' is'} invalid:\n" + "\n".join(bad))
    return valid


def _point(data: dict[str, Any], coords: tuple[tuple[str, Any], ...]) -> Point | str:
    for path, value in coords:
        set_path(data, path, value)
    try:
        sc = validate_data(data)
    except ScenarioError as e:
        return f"  {_coords_text(coords)}: {e.field}: {e.message}" if e.field else f"  {e.message}"
    resolved = sc.model_dump(mode="json")
    resolved.pop("seed")
    resolved.pop("description")  # free text: changes no result, so no run's identity
    return Point(coords, sc, _digest(resolved)[:12], plan_key(sc, resolved), _digest(_shared_part(resolved))[:16])


# The scenario fields that may differ between the runs of one batch (the engine takes them per run);
# every other field, the estimator's kind and settings among them, splits batches.


def _coords_text(coords: Iterable[tuple[str, Any]]) -> str:
    return ", ".join(f"{p}={v}" for p, v in coords)


PER_RUN_FIELDS = (
    "name", "sensing.range", "sensing.peak", "noise.actuator.mean", "noise.actuator.std", "noise.actuator.radius",
    "noise.measurement.mean", "noise.measurement.std", "noise.measurement.radius", "estimator.initial_estimate",
    "estimator.initial_covariance",
)  # fmt: skip


def _shared_part(resolved: dict[str, Any]) -> dict[str, Any]:
    """What runs of one batch must share: all but :data:`PER_RUN_FIELDS` (the dicts on their paths copied)."""
    shared = dict(resolved)
    for path in PER_RUN_FIELDS:
        *parents, leaf = path.split(".")
        node = shared
        for key in parents:
            node[key] = dict(node[key])
            node = node[key]
        node[leaf] = None
    return shared
