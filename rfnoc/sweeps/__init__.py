"""Sweeps: one scenario over a grid of parameters x Monte Carlo repetitions, resumable.

- The grid is the Cartesian product of the axes (``sensing.range`` first, then every
  ``--set``); each point's scenario is re-validated from the dict, and every invalid
  point is reported before anything runs; a grid of more than ``STREAMED`` points is
  validated as its chunks go out (each axis value alone first), see :func:`plan_sweep`.
- Nominal and Riccati depend only on robot, time, trajectory, nominal and controller,
  so they are solved once per distinct *plan*, not per point or run.
- Run (point, rep) draws from ``SeedSequence([root_seed, rep])``: the same stream for
  rep r at every grid point (common random numbers, so differences between points are
  paired), and the same whatever the worker count, order or resume.
- Work goes out in chunks of one point's runs, simulated as one batch. Rows come back
  to the parent, which alone appends them to ``results.csv`` (one write per chunk,
  flushed to disk); the finished table is rewritten sorted. Logs are named by the point's
  coordinates and the repetition and written atomically, so a run executed twice writes
  the same file twice.

The parts: :mod:`.grid` (axes, definition, points), :mod:`.batching` (batch keys, chunks and
what a worker does with one), :mod:`.store` (the directory: results table, atomic writes, lock);
here, planning a sweep and finishing it. The statistics are in :mod:`rfnoc.stats`.
"""

from __future__ import annotations

import csv
import io
import itertools
import json
import math
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .. import budget
from ..errors import DiskFull, ScenarioError, SweepError, SweepExists
from ..experiment import Prepared
from ..files import disk_full, raise_if_disk_full
from ..paths import RUNS_DIR
from ..plan_cache import PLAN_FIELDS
from ..provenance import provenance
from ..scenario import Scenario
from ..stats import aggregate
from ..version import __version__
from .batching import (
    OPEN_GROUPS,
    Chunk,
    Preparer,
    batch_inputs,
    chunk_size,
    error_rows,
    log_stems,
    make_row,
    prepare_points,
    readable_stem,
    run_chunk,
    run_id,
    run_seed,
    stream_chunks,
)
from .grid import (
    PER_RUN_FIELDS,
    STREAMED,
    Axis,
    GridPoint,
    Point,
    SweepDefinition,
    _coords_text,
    _without_description,
    check_axes,
    check_values,
    coords_at,
    expand,
    iter_points,
)
from .store import (
    LOCK_NAME,
    DirectoryLock,
    ResultsTable,
    _cell,
    columns,
    csv_lines,
    parse_cell,
    read_results,
    write_atomic,
)

__all__ = [
    "PER_RUN_FIELDS", "Axis", "Chunk", "DirectoryLock", "DiskFull", "Point", "ResultsTable", "SweepDefinition",
    "SweepError", "SweepExists", "SweepPlan", "batch_inputs", "check_axes", "chunk_size", "columns", "csv_lines",
    "default_directory", "disk_full", "error_rows", "expand", "finish_sweep", "make_row", "parse_cell",
    "STREAMED", "plan_sweep", "prepare_points", "raise_if_disk_full", "read_results", "run_chunk", "run_id", "run_seed",
    "stream_chunks", "write_atomic",
]  # fmt: skip

LOG_POLICIES = ("none", "first", "all")


@dataclass(frozen=True)
class SweepPlan:
    """A sweep ready to execute: its directory (locked while the plan lives), the chunks still to run (made
    as they are taken, for a streamed grid) and the ids of the grid points reached so far, in grid order."""

    out_dir: Path
    definition: SweepDefinition
    chunks: Iterable[Chunk]
    done: int
    total: int
    kinds: tuple[tuple[str, str], ...]  # the (estimator kind, sensing model) pairs the runs use: their kernels
    reached: list[str]
    table: ResultsTable
    lock: DirectoryLock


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

    A grid of more than :data:`grid.STREAMED` points streams: each axis value is validated alone on
    the base scenario first, and each point when its runs are sent out; a point found invalid then
    ends the sweep with a SweepError naming it (the runs before it are kept). Raises
    :class:`budget.TooLarge` (unless ``allow_large``) before anything is allocated when the sweep's
    estimated memory or time is beyond the limits of :func:`budget.check`.
    """
    if seeds < 1:
        raise SweepError(f"the number of seeds must be at least 1 (got {seeds})")
    if root_seed < 0:
        raise SweepError(f"the root seed must be a non-negative integer (got {root_seed})")
    if chunk_runs is not None and chunk_runs < 1:
        raise SweepError(f"the runs per chunk must be at least 1 (got {chunk_runs})")
    if logs not in LOG_POLICIES:
        raise SweepError(f"the logs to keep must be one of {', '.join(LOG_POLICIES)} (got {logs!r})")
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
    defn = SweepDefinition(scenario.model_dump(mode="json"), tuple(axes), seeds, root_seed)
    streamed = n_points > STREAMED
    points = check_values(defn) if streamed else expand(defn)  # streamed: the points of one value each
    steps = max(pt.scenario.time.steps for pt in points)
    sensors = max(pt.scenario.sensors.count() for pt in points)
    estimate(steps, sensors, max(pt.scenario.particles() for pt in points))  # an axis may change them
    # the grid is a product, so its kernels are too (streamed points vary one axis at a time)
    kinds = tuple(itertools.product(sorted({pt.scenario.estimator_settings().kernel for pt in points}),
                                    sorted({pt.scenario.sensing.model for pt in points})))  # fmt: skip
    listed = None if streamed else _listed(points)
    out = out_dir or default_directory(scenario, axes, seeds, root_seed)
    out.mkdir(parents=True, exist_ok=True)
    lock = DirectoryLock(out)
    try:
        table, have = _open_directory(out, defn, scenario_text, resume, lock)
        todo = lambda pt: [r for r in range(seeds) if run_id(pt.point_id, r) not in have]  # noqa: E731
        reached: list[str] = []
        size = chunk_runs or chunk_size(n_points * seeds - len(have), workers, steps, sensors)
        source, prepare, stem = listed or _streamed(defn, reached)
        if listed:
            reached.extend(pt.point_id for pt in points)
        chunks = stream_chunks(source, prepare, todo, root_seed, size, logs, out / "logs", stem, viz, out / "steps",
                               OPEN_GROUPS if streamed else None)  # fmt: skip
    except BaseException:
        lock.release()
        raise
    return SweepPlan(out, defn, chunks, len(have), n_points * seeds, kinds, reached, table, lock)


def _listed(points: list[Point]) -> tuple[Any, Any, Any]:
    """A grid validated whole: its points, prepared first (every point that cannot run is reported
    before anything runs), and log names made unique over the grid."""
    prepared, failed = prepare_points(points)
    stems = log_stems(points)
    return points, lambda pt: failed.get(pt.point_id) or prepared[pt.point_id], lambda pt: stems[pt.point_id]


def _streamed(defn: SweepDefinition, reached: list[str]) -> tuple[Any, Any, Any]:
    """A grid validated as it is reached: its points one at a time, each prepared when it is reached
    (plans solved once), and log names made unique by the point id."""
    preparer = Preparer()

    def points() -> Iterator[Point]:
        for point in iter_points(defn):
            if not isinstance(point, Point):
                raise SweepError(f"grid point {point.strip()} (a grid of more than {STREAMED:,} points is checked as "
                                 "it runs: the runs finished before are kept)")  # fmt: skip
            reached.append(point.point_id)
            yield point

    def prepare(pt: Point) -> Prepared | str:
        try:
            return preparer(pt)
        except ScenarioError as e:
            raise SweepError(f"grid point {_coords_text(pt.coords)} cannot run: {e.field}: {e.message}") from None

    return points(), prepare, lambda pt: f"{readable_stem(pt)}-{pt.point_id[:8]}"


def default_directory(scenario: Scenario, axes: Sequence[Axis], seeds: int, root_seed: int) -> Path:
    """``runs/NAME-sweep-HASH``, HASH from the sweep's definition."""
    defn = SweepDefinition(scenario.model_dump(mode="json"), tuple(axes), seeds, root_seed)
    return RUNS_DIR / f"{scenario.name}-sweep-{defn.digest()[:8]}"


def _open_directory(
    out: Path, defn: SweepDefinition, scenario_text: bytes | None, resume: bool, lock: DirectoryLock
) -> tuple[ResultsTable, set[str]]:
    """Under the directory's lock: check what it holds, write the definition; the results table and the
    ids of the runs it holds that need not run again (all but errors)."""
    stored = out / "sweep.json"
    if stored.exists():
        if _without_description(json.loads(stored.read_text()).get("definition", {})) != defn.identity():
            raise SweepError(f"{out} holds a different sweep (scenario, axes or seeds differ): use another directory")
        if not resume:
            raise SweepExists(f"{out} holds this sweep already")
    elif any(p.name != LOCK_NAME for p in out.iterdir()):
        raise SweepError(f"{out} exists and is not a sweep directory: choose another directory")
    if not stored.exists():
        if scenario_text is not None:
            (out / "scenario.yaml").write_bytes(scenario_text)
        from ..core.noise import STREAM_VERSION

        record = {"definition": defn.to_json(), "version": __version__, "stream_version": STREAM_VERSION,
                  "provenance": provenance()}  # fmt: skip
        write_atomic(stored, json.dumps(record, indent=1))
    for stale in out.glob("logs/*.part"):  # left by a sweep that was killed; we hold the lock, so none is live
        stale.unlink()
    table = ResultsTable(out / "results.csv", columns(defn))
    if table.path.exists() and table.path.open(encoding="utf-8").readline().rstrip("\n") != ",".join(table.header):
        raise SweepError(
            f"{table.path} has other columns than this rfnoc writes (an older version?): use another directory"
        )
    table.cut_torn_tail()
    return table, {rid for rid, r in table.read().items() if r["status"] != "error"}


def finish_sweep(plan: SweepPlan) -> tuple[list[dict[str, str]], list[dict[str, Any]]]:
    """Rewrite the results sorted and write ``aggregate.csv``; return both tables and release the lock."""
    try:
        order = {pid: i for i, pid in enumerate(plan.reached)}
        rows = plan.table.rewrite_sorted(order) if plan.table.path.exists() else []
        axes = plan.definition.axes
        agg = aggregate(rows, [GridPoint(coords_at(axes, i), pid) for i, pid in enumerate(plan.reached)])
        if agg:
            buf = io.StringIO()
            w = csv.DictWriter(buf, list(agg[0]), lineterminator="\n")
            w.writeheader()
            w.writerows({k: _cell(v) for k, v in a.items()} for a in agg)
            write_atomic(plan.out_dir / "aggregate.csv", buf.getvalue())
    finally:
        plan.lock.release()
    return rows, agg
