"""Sweeps: one scenario over a grid of parameters x Monte Carlo repetitions, resumable.

- The grid is the Cartesian product of the axes (``sensing.range`` first, then every
  ``--set``); each point's scenario is re-validated from the dict, and every invalid
  point is reported before anything runs.
- Nominal and Riccati depend only on robot, time, trajectory, nominal and controller,
  so they are solved once per distinct *plan*, not per point or run.
- Run (point, rep) draws from ``SeedSequence([root_seed, rep])``: the same stream for
  rep r at every grid point (common random numbers, so differences between points are
  paired), and the same whatever the worker count, order or resume.
- Work goes out in chunks of one point's runs, simulated as one batch. Rows come back
  to the parent, which alone appends them to ``results.csv`` (one write per chunk,
  flushed to disk); the finished table is rewritten sorted. Logs are named by run
  identity and written atomically, so a run executed twice writes the same file twice.
"""

from __future__ import annotations

import csv
import errno
import functools
import hashlib
import io
import itertools
import json
import math
import os
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from . import __version__, budget
from . import steps as step_stats
from .core.closed_loop import EstimatorStart, Model
from .core.metrics import METRICS, summarize
from .core.noise import NoiseModel
from .core.riccati import RiccatiFailure
from .core.sensing import Sensing
from .experiment import Prepared, prepare, repetition_stream, run_logged
from .plan_cache import PLAN_FIELDS, plan_key
from .scenario import Scenario, ScenarioError, set_path, validate_data, yaml_load
from .stats import RANGE_PATH, summarize_group

LOG_POLICIES = ("none", "first", "all")
NOT_SWEPT = {
    "seed": "repetitions draw their seeds from the root seed and the repetition number",
    "name": "it names the sweep and its files, and changes no result",
    "description": "it changes no result",
}
MAX_AXIS_VALUES = 1_000_000
LOCK_NAME = ".lock"


class SweepError(ValueError):
    """A sweep that cannot run as asked (bad axis, invalid points, a directory in use)."""


class DiskFull(Exception):
    """The disk filled while the sweep wrote; what was written before is kept consistent."""


def disk_full(e: OSError) -> bool:
    return e.errno in (errno.ENOSPC, errno.EDQUOT)


def raise_if_disk_full(e: OSError, what: str) -> None:
    if disk_full(e):
        raise DiskFull(f"no space left on the device holding {what}") from None


# ---------------------------------------------------------------- axes and the grid


@dataclass(frozen=True)
class Axis:
    """One swept field: its dotted path and values."""

    path: str
    values: tuple[Any, ...]


def _number(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise SweepError(f"--range: {text!r} is not a number") from None
    if not math.isfinite(value):
        raise SweepError(f"--range: {text!r} is not finite")
    return value


def parse_range(text: str) -> Axis:
    """``start:stop:step`` (stop included) or a comma list, for the sensing range."""
    if not text.strip():
        raise SweepError("--range is empty: give start:stop:step (e.g. 1:8:0.5) or a list (e.g. 2,3,4)")
    if ":" in text:
        parts = text.split(":")
        if len(parts) != 3:
            raise SweepError(f"--range {text!r}: write start:stop:step, e.g. 1:8:0.5")
        start, stop, step = (_number(p) for p in parts)
        if step <= 0 or stop < start:
            raise SweepError(f"--range {text!r}: need step > 0 and stop >= start")
        if not (stop - start) / step < MAX_AXIS_VALUES:
            raise SweepError(f"--range {text!r}: {(stop - start) / step + 1:.3g} values; an axis has at most 1e6")
        n = int(math.floor((stop - start) / step + 1e-9)) + 1
        values = [float(f"{start + i * step:.12g}") for i in range(n)]
    else:
        values = [_number(v) for v in split_values(text)]
    return Axis(RANGE_PATH, tuple(values))


def split_values(text: str) -> list[str]:
    """Split on commas outside brackets, so ``[1,2],[3,4]`` gives two values."""
    out, depth, cur = [], 0, ""
    for ch in text:
        depth += ch in "[{"
        depth -= ch in "]}"
        if ch == "," and depth == 0:
            out.append(cur)
            cur = ""
        else:
            cur += ch
    out.append(cur)
    if any(not v.strip() for v in out):
        raise SweepError(f"empty value in {text!r}")
    return [v.strip() for v in out]


def parse_set(text: str) -> Axis:
    """``dotted.path=v1,v2,...``; each value is read as YAML (numbers, lists, strings)."""
    path, sep, values = text.partition("=")
    if not sep or not path.strip():
        raise SweepError(f"--set {text!r}: write FIELD=V1,V2,... e.g. noise.measurement.std=0.1,0.2")
    try:
        parsed = tuple(yaml_load(v) for v in split_values(values))
    except yaml.YAMLError as e:
        raise SweepError(f"--set {text!r}: a value is not valid YAML ({e})") from None
    return Axis(path.strip(), parsed)


def check_axes(axes: Sequence[Axis]) -> None:
    """Refuse axes that cannot mean anything: a field swept twice, a value given twice, an unsweepable field."""
    paths = [a.path for a in axes]
    if len(set(paths)) != len(paths):
        raise SweepError(f"a field is swept twice: {', '.join(sorted({p for p in paths if paths.count(p) > 1}))}")
    for a in axes:
        if a.path in NOT_SWEPT:
            raise SweepError(f"'{a.path}' cannot be swept: {NOT_SWEPT[a.path]}")
        seen: dict[str, int] = {}
        for v in a.values:
            key = json.dumps(v, sort_keys=True)
            seen[key] = seen.get(key, 0) + 1
        repeated = [k for k, n in seen.items() if n > 1]
        if repeated:
            raise SweepError(f"{a.path}: {repeated[0]} is given {seen[repeated[0]]} times; give each value once")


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


def expand(defn: SweepDefinition) -> list[Point]:
    """All grid points, each re-validated; raise SweepError listing every invalid one."""
    for axis in defn.axes:
        set_path(json.loads(json.dumps(defn.scenario)), axis.path, None)  # the path exists
    points, bad = [], []
    for combo in itertools.product(*(a.values for a in defn.axes)):
        coords = tuple(zip((a.path for a in defn.axes), combo, strict=True))
        data = json.loads(json.dumps(defn.scenario))
        for path, value in coords:
            set_path(data, path, value)
        try:
            sc = validate_data(data)
        except ScenarioError as e:
            bad.append(f"  {_coords_text(coords)}: {e.field}: {e.message}" if e.field else f"  {e.message}")
            continue
        resolved = sc.model_dump(mode="json")
        resolved.pop("seed")
        resolved.pop("description")  # free text: changes no result, so no run's identity
        points.append(Point(coords, sc, _digest(resolved)[:12], plan_key(sc), _digest(_shared_part(resolved))[:16]))
    if bad:
        raise SweepError(f"{len(bad)} grid point{'s are' if len(bad) > 1 else ' is'} invalid:\n" + "\n".join(bad))
    return points


# The scenario fields that may differ between the runs of one batch (the engine takes them per run);
# every other field, the estimator's kind and settings among them, splits batches.
PER_RUN_FIELDS = (
    "name", "sensing.range", "sensing.peak", "noise.actuator.mean", "noise.actuator.std", "noise.actuator.radius",
    "noise.measurement.mean", "noise.measurement.std", "noise.measurement.radius", "estimator.initial_estimate",
    "estimator.initial_covariance",
)  # fmt: skip


def _shared_part(resolved: dict[str, Any]) -> dict[str, Any]:
    """What runs of one batch must share: all but :data:`PER_RUN_FIELDS`."""
    shared = json.loads(json.dumps(resolved))
    for path in PER_RUN_FIELDS:
        *parents, leaf = path.split(".")
        node = shared
        for key in parents:
            node = node[key]
        node[leaf] = None
    return shared


def _coords_text(coords: Iterable[tuple[str, Any]]) -> str:
    return ", ".join(f"{p}={v}" for p, v in coords)


def prepare_points(points: Sequence[Point]) -> tuple[dict[str, Prepared], dict[str, str]]:
    """Prepared scenario per point, solving each distinct plan once.

    A point the wheels cannot follow is an error (reported before anything runs); a point
    whose Riccati solve fails is a result: its reason is returned by point id.
    """
    plans: dict[str, Prepared | RiccatiFailure] = {}
    out, failed, bad = {}, {}, []
    for pt in points:
        try:
            if pt.plan_key not in plans:
                try:
                    plans[pt.plan_key] = prepare(pt.scenario, cache=True)
                except RiccatiFailure as e:
                    plans[pt.plan_key] = e
            base = plans[pt.plan_key]
            if isinstance(base, RiccatiFailure):
                failed[pt.point_id] = str(base)
                continue
            out[pt.point_id] = Prepared(pt.scenario, pt.scenario.model(), base.plan, pt.scenario.estimator_start())
        except ScenarioError as e:
            bad.append(f"  {_coords_text(pt.coords)}: {e.field}: {e.message}")
    if bad:
        raise SweepError(f"{len(bad)} grid point{'s' if len(bad) > 1 else ''} cannot run:\n" + "\n".join(bad))
    return out, failed


# ---------------------------------------------------------------- chunks of work


def run_seed(root_seed: int, rep: int) -> np.random.SeedSequence:
    return repetition_stream(root_seed, rep)[0]


def run_id(point_id: str, rep: int) -> str:
    return f"{point_id}-r{rep:05d}"


@dataclass(frozen=True)
class Chunk:
    """Runs ``(point, rep)`` of grid points that share a batch key, simulated as one batch."""

    runs: tuple[tuple[Point, int], ...]
    prepared: dict[str, Prepared]  # by point id; the points share one plan
    root_seed: int
    logs: tuple[tuple[Point, int], ...]
    log_dir: str | None
    viz: bool = False
    steps_dir: str | None = None  # where its per-step statistics go (rfnoc.steps)

    @property
    def key(self) -> str:
        point, rep = self.runs[0]
        return f"{run_id(point.point_id, rep)}-{len(self.runs)}"


def batch_inputs(runs: Sequence[tuple[Point, int]], prepared: dict[str, Prepared]) -> tuple[Model, EstimatorStart]:
    """One model and start for a batch: the shared parts, plus the per-run parameters as arrays."""
    preps = [prepared[pt.point_id] for pt, _ in runs]
    first = preps[0].model

    def per_run(get: Callable[[Prepared], Any]) -> np.ndarray:
        return np.array([get(p) for p in preps], dtype=float)

    sensing = Sensing(first.sensing.positions, per_run(lambda p: p.model.sensing.peak),
                      per_run(lambda p: p.model.sensing.range))  # fmt: skip

    def noise(name: str) -> NoiseModel:
        return NoiseModel(
            getattr(first, name).kind,
            per_run(lambda p: getattr(p.model, name).mean),
            per_run(lambda p: getattr(p.model, name).scale),
        )

    model = Model(first.robot, sensing, noise("actuator_noise"), noise("measurement_noise"), first.dt, first.detection)
    start = EstimatorStart(per_run(lambda p: p.start.estimate), per_run(lambda p: p.start.covariance),
                           preps[0].start.sample_truth)  # fmt: skip
    return model, start


def run_chunk(chunk: Chunk) -> str:
    """Simulate a chunk and write the logs it asks for; its ``results.csv`` lines, one per run
    (formatted here, in the worker, so the sweep's process only appends them)."""
    model, start = batch_inputs(chunk.runs, chunk.prepared)
    plan = chunk.prepared[chunk.runs[0][0].point_id].plan
    from .engine import simulate

    first = chunk.prepared[chunk.runs[0][0].point_id]
    seeds = [run_seed(chunk.root_seed, rep) for _, rep in chunk.runs]
    outcome = simulate(model, plan, start, seeds, estimator=first.estimator, controller=first.controller)
    metrics = summarize(outcome.errors, model.dt)
    if chunk.steps_dir is not None:
        by_point: dict[str, list[int]] = {}
        for i, (pt, _) in enumerate(chunk.runs):
            by_point.setdefault(pt.point_id, []).append(i)
        sums = {pid: step_stats.sums(outcome.errors, np.array(idx)) for pid, idx in by_point.items()}
        step_stats.write(
            Path(chunk.steps_dir) / f"{chunk.key}.npz", [run_id(pt.point_id, r) for pt, r in chunk.runs], sums
        )
    rows = [
        make_row(
            pt, rep, chunk.root_seed, outcome.status[i], {k: float(v[i]) for k, v in metrics.items()}, outcome.reason[i]
        )  # fmt: skip
        for i, (pt, rep) in enumerate(chunk.runs)
    ]
    if chunk.log_dir is not None:
        for pt, rep in chunk.logs:
            path = Path(chunk.log_dir) / f"{run_id(pt.point_id, rep)}.mcap"
            seed, record = repetition_stream(chunk.root_seed, rep)
            run_logged(chunk.prepared[pt.point_id], seed, record, path, force=True, viz=chunk.viz)
    return csv_lines(rows)


def make_row(
    point: Point, rep: int, root_seed: int, status: str, metrics: dict[str, float], reason: str = ""
) -> dict[str, Any]:
    row: dict[str, Any] = {"run_id": run_id(point.point_id, rep), "point": point.point_id}
    row.update({path: value for path, value in point.coords})
    row.update({"rep": rep, "seed": root_seed, "status": status, "reason": reason})
    row.update(metrics)
    row["rerun"] = rerun_command(point, rep, root_seed)
    return row


def error_rows(chunk: Chunk, message: str) -> str:
    """The ``results.csv`` lines of a chunk that failed: status ``error`` and the first line of the reason."""
    nan = {k: float("nan") for k in METRICS}
    first_line = message.strip().splitlines()[0] if message.strip() else "unknown error"
    return csv_lines([make_row(pt, r, chunk.root_seed, "error", nan, first_line) for pt, r in chunk.runs])


def csv_lines(rows: Sequence[dict[str, Any]]) -> str:
    """Rows made by :func:`make_row` (their keys in the order of :func:`columns`) as CSV lines."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    for r in rows:
        w.writerow([_cell(v) for v in r.values()])
    return buf.getvalue()


def make_chunks(
    points: Sequence[Point],
    prepared: dict[str, Prepared],
    todo: dict[str, list[int]],
    root_seed: int,
    chunk_runs: int,
    logs: str,
    log_dir: Path,
    viz: bool = False,
    steps_dir: Path | None = None,
) -> list[Chunk]:
    """Chunks of at most ``chunk_runs`` runs, each from points of one batch key."""
    groups: dict[str, list[tuple[Point, int]]] = {}
    for pt in points:
        groups.setdefault(pt.batch_key, []).extend((pt, r) for r in todo.get(pt.point_id, []))
    chunks = []
    for runs in groups.values():
        for i in range(0, len(runs), chunk_runs):
            part = tuple(runs[i : i + chunk_runs])
            wanted = tuple((pt, r) for pt, r in part if logs == "all" or (logs == "first" and r == 0))
            used = {pt.point_id: prepared[pt.point_id] for pt, _ in part}
            chunks.append(Chunk(part, used, root_seed, wanted, str(log_dir) if wanted else None, viz,
                                None if steps_dir is None else str(steps_dir)))  # fmt: skip
    return chunks


def chunk_size(total_runs: int, workers: int, steps: int = 600, sensors: int = 25) -> int:
    """One chunk per worker when that is 32 to 1000 runs: the batch engine's throughput rises
    with the batch up to about 1000 runs, so large chunks beat fine-grained balance here.
    Fewer when a batch that size would take more than :data:`budget.BATCH_BYTES`."""
    fits = max(1, budget.BATCH_BYTES // budget.batch_bytes_per_run(steps, sensors))
    return min(fits, max(32, min(1000, math.ceil(total_runs / max(1, workers)))))


# ---------------------------------------------------------------- the results table


def columns(defn: SweepDefinition) -> list[str]:
    return ["run_id", "point", *(a.path for a in defn.axes), "rep", "seed", "status", "reason", *METRICS, "rerun"]


def rerun_command(point: Point, rep: int, root_seed: int) -> str:
    """The command that reruns this row alone with its full log, from the sweep's directory."""
    return f"rfnoc run scenario.yaml --seed {root_seed} --rep {rep}{point.set_options}"


def _cell(v: Any) -> str:
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, (list, dict, bool)):  # JSON, so that a reader gets the value back (true, not "True")
        return json.dumps(v)
    return str(v)


def read_results(path: Path) -> tuple[list[dict[str, str]], bool]:
    """The rows of a ``results.csv`` and whether its last line was torn (cut by a crash: dropped)."""
    header, rows, torn = _read_lines(path)
    return [dict(zip(header, r, strict=True)) for r in rows], torn


def _read_lines(path: Path) -> tuple[list[str], list[list[str]], bool]:
    """Header, the complete rows (as many cells as the header) and whether a torn last line was dropped."""
    text = path.read_text(encoding="utf-8")
    torn = bool(text) and not text.endswith("\n")
    if torn:
        text = text[: text.rfind("\n") + 1]
    lines = csv.reader(io.StringIO(text))
    header = next(lines, [])
    return header, [r for r in lines if len(r) == len(header)], torn


class ResultsTable:
    """``results.csv``: appended one chunk at a time, read back tolerating a torn last line."""

    def __init__(self, path: Path, header: list[str]):
        self.path, self.header = path, header

    def read(self) -> dict[str, dict[str, str]]:
        """Rows by run id; a row cut short by a crash is dropped (it will run again)."""
        if not self.path.exists():
            return {}
        return {r["run_id"]: r for r in read_results(self.path)[0]}

    def cut_torn_tail(self) -> None:
        """Drop a last line left incomplete by a crash, so appends start on a fresh line."""
        if self.path.exists():
            data = self.path.read_bytes()
            if data and not data.endswith(b"\n"):
                with open(self.path, "r+b") as f:
                    f.truncate(data.rfind(b"\n") + 1)

    def append(self, lines: str) -> None:
        """Append whole CSV lines (:func:`csv_lines`), flushed to disk; a failed write (a full disk) is
        undone, so the table never holds a torn line, and raises :class:`DiskFull` or the OSError."""
        header = "" if self.path.exists() else ",".join(self.header) + "\n"
        with open(self.path, "ab") as f:
            size = f.tell()
            try:
                f.write((header + lines).encode("utf-8"))
                f.flush()
                os.fsync(f.fileno())
            except OSError as e:
                _truncate(f, size)
                raise_if_disk_full(e, str(self.path))
                raise

    def rewrite_sorted(self, order: dict[str, int]) -> list[dict[str, str]]:
        """Rewrite atomically, one row per run (the latest), in grid then repetition order."""
        header, lines, _ = _read_lines(self.path)
        rid, pt, rep = header.index("run_id"), header.index("point"), header.index("rep")
        latest = {r[rid]: r for r in lines}
        rows = sorted(latest.values(), key=lambda r: (order[r[pt]], int(r[rep])))
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(header)
        w.writerows(rows)
        write_atomic(self.path, buf.getvalue())
        return [dict(zip(header, r, strict=True)) for r in rows]


def _truncate(f: Any, size: int) -> None:
    try:
        f.truncate(size)
    except OSError:
        pass  # the torn tail then goes at the next open (cut_torn_tail)


def write_atomic(path: Path, text: str) -> None:
    """Replace ``path`` with ``text`` all at once; on a full disk the old file stays as it was."""
    tmp = path.with_name(path.name + ".tmp")
    try:
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except OSError as e:
        tmp.unlink(missing_ok=True)
        raise_if_disk_full(e, str(path))
        raise


# ---------------------------------------------------------------- aggregate


def aggregate(rows: Sequence[dict[str, Any]], points: Sequence[Point]) -> list[dict[str, Any]]:
    """:func:`summarize_group` for every grid point, in grid order."""
    by_point: dict[str, list[dict[str, Any]]] = {}
    for r in rows:
        by_point.setdefault(r["point"], []).append(r)
    return [summarize_group(dict(pt.coords), by_point.get(pt.point_id, [])) for pt in points]


# ---------------------------------------------------------------- the sweep


@dataclass(frozen=True)
class SweepPlan:
    """A sweep ready to execute: its directory (locked while the plan lives), points and the chunks still to run."""

    out_dir: Path
    definition: SweepDefinition
    points: list[Point]
    chunks: list[Chunk]
    done: int
    total: int
    table: ResultsTable
    lock: DirectoryLock


class DirectoryLock:
    """An exclusive ``flock`` on ``DIR/.lock``: one sweep per directory at a time. The OS releases
    it when the process dies, so a killed sweep never blocks its own ``--resume``."""

    def __init__(self, directory: Path):
        import fcntl

        self._file = open(directory / LOCK_NAME, "a+")  # noqa: SIM115 - held for the sweep's life
        try:
            fcntl.flock(self._file.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self._file.seek(0)
            holder = self._file.read().strip() or "another process"
            self._file.close()
            raise SweepError(f"{directory} is in use by another rfnoc sweep ({holder}); wait for it to end") from None
        self._file.truncate(0)
        self._file.write(f"pid {os.getpid()}\n")
        self._file.flush()

    def release(self) -> None:
        """Release the lock (again: a no-op)."""
        self._file.close()  # closing the file releases the lock


def plan_sweep(
    scenario: Scenario,
    scenario_text: bytes | None,
    axes: Sequence[Axis],
    seeds: int,
    root_seed: int,
    out_dir: Path | None,
    logs: str,
    resume: bool,
    workers: int,
    chunk_runs: int | None = None,
    viz: bool = False,
    allow_large: bool = False,
) -> SweepPlan:
    """Validate the grid, prepare each plan once, lock and set up (or reopen) the sweep directory.

    Raises :class:`budget.TooLarge` (unless ``allow_large``) before anything is allocated when
    the sweep's estimated memory or time is beyond the limits of :func:`budget.check`.
    """
    if seeds < 1:
        raise SweepError("--seeds must be at least 1")
    if root_seed < 0:
        raise SweepError(f"the root seed must be a non-negative integer (got {root_seed})")
    if chunk_runs is not None and chunk_runs < 1:
        raise SweepError("--chunk must be at least 1")
    if logs not in LOG_POLICIES:
        raise SweepError(f"--logs must be one of {', '.join(LOG_POLICIES)}")
    check_axes(axes)
    n_points = math.prod(len(a.values) for a in axes)

    def estimate(steps: int, sensors: int, particles: int) -> None:
        size = chunk_runs or chunk_size(n_points * seeds, workers, steps, sensors)
        if not allow_large:
            plans = n_points if any(a.path.split(".")[0] in PLAN_FIELDS for a in axes) else 1
            estimate = budget.sweep_estimate(n_points, seeds, steps, sensors, workers, size, plans, riccati, particles)
            budget.check(estimate)

    riccati = scenario.controller.solver
    estimate(scenario.time.steps, scenario.sensors.count(), scenario.particles())  # before the grid is expanded
    base = scenario.model_dump(mode="json")
    defn = SweepDefinition(base, tuple(axes), seeds, root_seed)
    points = expand(defn)
    steps = max(pt.scenario.time.steps for pt in points)
    sensors = max(pt.scenario.sensors.count() for pt in points)
    estimate(steps, sensors, max(pt.scenario.particles() for pt in points))  # an axis may change them
    prepared, failed = prepare_points(points)
    out = out_dir or Path("runs") / f"{scenario.name}-sweep-{defn.digest()[:8]}"
    out.mkdir(parents=True, exist_ok=True)
    lock = DirectoryLock(out)
    try:
        plan = _open_directory(out, defn, points, prepared, failed, scenario_text, resume, workers, chunk_runs,
                               logs, viz, steps, sensors, lock)  # fmt: skip
    except BaseException:
        lock.release()
        raise
    return plan


def _open_directory(
    out: Path, defn: SweepDefinition, points: list[Point], prepared: dict[str, Prepared], failed: dict[str, str],
    scenario_text: bytes | None, resume: bool, workers: int, chunk_runs: int | None, logs: str, viz: bool,
    steps: int, sensors: int, lock: DirectoryLock,
) -> SweepPlan:  # fmt: skip
    """Under the directory's lock: check what it holds, write the definition, find what is left to run."""
    stored = out / "sweep.json"
    if stored.exists():
        if not resume:
            raise SweepError(f"{out} holds a sweep already: pass --resume to continue it, or another --out")
        if _without_description(json.loads(stored.read_text()).get("definition", {})) != defn.identity():
            raise SweepError(f"{out} holds a different sweep (scenario, axes or seeds differ): use another --out")
    elif any(p.name != LOCK_NAME for p in out.iterdir()):
        raise SweepError(f"{out} exists and is not a sweep directory: choose another --out")
    if not stored.exists():
        if scenario_text is not None:
            (out / "scenario.yaml").write_bytes(scenario_text)
        from .core.noise import STREAM_VERSION

        record = {"definition": defn.to_json(), "version": __version__, "stream_version": STREAM_VERSION}
        write_atomic(stored, json.dumps(record, indent=1))
    for stale in out.glob("logs/*.part"):  # left by a sweep that was killed; we hold the lock, so none is live
        stale.unlink()
    table = ResultsTable(out / "results.csv", columns(defn))
    if table.path.exists() and table.path.open(encoding="utf-8").readline().rstrip("\n") != ",".join(table.header):
        raise SweepError(
            f"{table.path} has other columns than this rfnoc writes (an older version?): use another --out"
        )
    table.cut_torn_tail()
    have = {rid for rid, r in table.read().items() if r["status"] != "error"}
    seeds, root_seed = defn.seeds, defn.root_seed
    todo = {pt.point_id: [r for r in range(seeds) if run_id(pt.point_id, r) not in have] for pt in points}
    nan = {k: float("nan") for k in METRICS}
    for pt in points:  # a failed Riccati solve fails every run of its points: rows now, no work
        if pt.point_id in failed and todo[pt.point_id]:
            table.append(
                csv_lines([make_row(pt, r, root_seed, "riccati", nan, failed[pt.point_id]) for r in todo[pt.point_id]])
            )
            todo[pt.point_id] = []
    remaining = sum(len(v) for v in todo.values())
    size = chunk_runs or chunk_size(remaining, workers, steps, sensors)
    chunks = make_chunks(points, prepared, todo, root_seed, size, logs, out / "logs", viz, out / "steps")
    if any(c.logs for c in chunks):
        (out / "logs").mkdir(exist_ok=True)
    return SweepPlan(out, defn, points, chunks, len(points) * seeds - remaining, len(points) * seeds, table, lock)


def finish_sweep(plan: SweepPlan) -> tuple[list[dict[str, str]], list[dict[str, Any]]]:
    """Rewrite the results sorted and write ``aggregate.csv``; return both tables and release the lock."""
    try:
        order = {pt.point_id: i for i, pt in enumerate(plan.points)}
        rows = plan.table.rewrite_sorted(order) if plan.table.path.exists() else []
        agg = aggregate(rows, plan.points)
        if agg:
            buf = io.StringIO()
            w = csv.DictWriter(buf, list(agg[0]), lineterminator="\n")
            w.writeheader()
            w.writerows({k: _cell(v) for k, v in a.items()} for a in agg)
            write_atomic(plan.out_dir / "aggregate.csv", buf.getvalue())
    finally:
        plan.lock.release()
    return rows, agg
