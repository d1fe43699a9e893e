"""Runs in batches: which grid points may share one engine call (the batch key), each run's random
stream, the chunks sent to workers, and what a chunk returns (its ``results.csv`` lines)."""

from __future__ import annotations

import collections
import json
import math
import re
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import budget
from .. import steps as step_stats
from ..core.metrics import METRICS, summarize
from ..core.model import EstimatorStart, Model
from ..core.noise import NoiseModel
from ..core.sensing import Sensing
from ..errors import RiccatiFailure, ScenarioError, SweepError
from ..experiment import Prepared, prepare, repetition_seed, repetition_stream, run_logged
from ..provenance import provenance
from ..stats import RANGE_PATH
from .grid import Point, _coords_text
from .store import csv_lines


class Preparer:
    """Each point's prepared scenario, solving each distinct plan once. A point the wheels cannot follow
    raises ScenarioError; for a point whose Riccati solve fails it returns the reason (a result)."""

    def __init__(self) -> None:
        self.plans: dict[str, Prepared | RiccatiFailure] = {}

    def __call__(self, pt: Point) -> Prepared | str:
        if pt.plan_key not in self.plans:
            try:
                self.plans[pt.plan_key] = prepare(pt.scenario, cache=True)
            except RiccatiFailure as e:
                self.plans[pt.plan_key] = e
        base = self.plans[pt.plan_key]
        if isinstance(base, RiccatiFailure):
            return str(base)
        return Prepared(pt.scenario, pt.scenario.model(), base.plan, pt.scenario.estimator_start())


def prepare_points(points: Sequence[Point]) -> tuple[dict[str, Prepared], dict[str, str]]:
    """Prepared scenario per point (:class:`Preparer`); every point that cannot run is a SweepError
    before anything runs; the Riccati failures' reasons by point id."""
    preparer = Preparer()
    out, failed, bad = {}, {}, []
    for pt in points:
        try:
            got = preparer(pt)
        except ScenarioError as e:
            bad.append(f"  {_coords_text(pt.coords)}: {e.field}: {e.message}")
            continue
        if isinstance(got, str):
            failed[pt.point_id] = got
        else:
            out[pt.point_id] = got
    if bad:
        raise SweepError(f"{len(bad)} grid point{'s' if len(bad) > 1 else ''} cannot run:\n" + "\n".join(bad))
    return out, failed


def run_seed(root_seed: int, rep: int) -> np.random.SeedSequence:
    return repetition_seed(root_seed, rep)


def run_id(point_id: str, rep: int) -> str:
    return f"{point_id}-r{rep:05d}"


def log_stems(points: Sequence[Point]) -> dict[str, str]:
    """Readable log names per point, from its coordinates (``range4.0-kindpf``; the scenario's name
    without axes), with the point id added where two would be the same or a name is too long."""

    names = {pt.point_id: readable_stem(pt) for pt in points}
    counts = collections.Counter(names.values())
    return {pid: name if counts[name] == 1 else f"{name}-{pid[:8]}" for pid, name in names.items()}


def readable_stem(pt: Point) -> str:
    """A point's coordinates as a file name (``range4.0-kindpf``)."""

    def text(v: Any) -> str:
        return "x".join(text(x) for x in v) if isinstance(v, list) else json.dumps(v).strip('"')

    leaf = lambda path: "range" if path == RANGE_PATH else path.split(".")[-1]  # noqa: E731
    parts = [f"{leaf(p)}{text(v)}" for p, v in pt.coords]
    return re.sub(r"[^A-Za-z0-9_.=+-]+", "_", "-".join(parts) or pt.scenario.name)[:120]


def log_name(stem: str, rep: int) -> str:
    return f"{stem}-rep{rep:04d}.mcap"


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
    provenance: dict[str, str] | None = None  # the sweep's, for the logs it writes
    log_stems: dict[str, str] | None = None  # log names by point id (log_stems)
    reason: str = ""  # the points' Riccati solve failed: its runs are rows with this reason, not simulated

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
                      per_run(lambda p: p.model.sensing.range), first.sensing.path_loss)  # fmt: skip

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
    if chunk.reason:
        nan = {k: float("nan") for k in METRICS}
        return csv_lines([make_row(pt, r, chunk.root_seed, "riccati", nan, chunk.reason) for pt, r in chunk.runs])
    model, start = batch_inputs(chunk.runs, chunk.prepared)
    plan = chunk.prepared[chunk.runs[0][0].point_id].plan
    from ..engine import simulate

    first = chunk.prepared[chunk.runs[0][0].point_id]
    seeds = [run_seed(chunk.root_seed, rep) for _, rep in chunk.runs]
    outcome = simulate(model, plan, start, seeds, estimator=first.estimator, controller=first.controller)
    metrics = summarize(outcome.errors, model.dt)
    if chunk.steps_dir is not None:
        by_point: dict[str, list[int]] = {}
        for i, (pt, _) in enumerate(chunk.runs):
            by_point.setdefault(pt.point_id, []).append(i)
        sums = {pid: step_stats.sums(outcome.errors, np.array(idx)) for pid, idx in by_point.items()}
        nominals = {pid: chunk.prepared[pid].plan.nominal for pid in by_point}
        ids = [run_id(pt.point_id, r) for pt, r in chunk.runs]
        step_stats.write(Path(chunk.steps_dir) / f"{chunk.key}.npz", ids, sums, nominals)
    values = {k: np.asarray(v, dtype=float).tolist() for k, v in metrics.items()}  # Python floats, at once
    rows = [
        make_row(pt, rep, chunk.root_seed, outcome.status[i], {k: v[i] for k, v in values.items()}, outcome.reason[i])
        for i, (pt, rep) in enumerate(chunk.runs)
    ]
    if chunk.log_dir is not None:
        for pt, rep in chunk.logs:
            stems = chunk.log_stems or {}
            path = Path(chunk.log_dir) / log_name(stems.get(pt.point_id, pt.point_id), rep)
            seed, record = repetition_stream(chunk.root_seed, rep)
            run_logged(chunk.prepared[pt.point_id], seed, record, path, force=True, viz=chunk.viz,
                       provenance_record=chunk.provenance)  # fmt: skip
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


OPEN_GROUPS = 64  # batch keys gathering runs at once while a grid streams; past it, the oldest is sent out


def stream_chunks(
    points: Iterable[Point],
    prepare: Callable[[Point], Prepared | str],
    todo: Callable[[Point], list[int]],
    root_seed: int,
    chunk_runs: int,
    logs: str,
    log_dir: Path,
    stem: Callable[[Point], str],
    viz: bool = False,
    steps_dir: Path | None = None,
    open_groups: int | None = None,
) -> Iterator[Chunk]:
    """Chunks of at most ``chunk_runs`` runs of points of one batch key, as the points come: a key's runs
    go out as soon as they fill a chunk, the rest at the end (or, past ``open_groups`` keys gathering at
    once, the oldest key's as they are). A point whose plan failed (``prepare`` gave its reason) is a
    chunk of its own, of rows without runs. ``todo``: a point's repetitions still to run."""
    record = provenance() if logs != "none" else None
    groups: dict[str, list[tuple[Point, int]]] = {}
    prepared: dict[str, Prepared] = {}
    left: dict[str, int] = {}  # a point's runs not yet in a chunk (its prepared scenario is kept until then)

    def cut(runs: list[tuple[Point, int]], everything: bool) -> Iterator[Chunk]:
        while runs and (everything or len(runs) >= chunk_runs):
            part = tuple(runs[:chunk_runs])
            del runs[:chunk_runs]
            wanted = tuple((pt, r) for pt, r in part if logs == "all" or (logs == "first" and r == 0))
            used = {pt.point_id: prepared[pt.point_id] for pt, _ in part}
            for pt, _ in part:
                left[pt.point_id] -= 1
                if not left[pt.point_id]:
                    del left[pt.point_id], prepared[pt.point_id]
            if wanted:
                log_dir.mkdir(exist_ok=True)
            stems = {pt.point_id: stem(pt) for pt, _ in wanted} if wanted else None
            yield Chunk(part, used, root_seed, wanted, str(log_dir) if wanted else None, viz,
                        None if steps_dir is None else str(steps_dir), record, stems)  # fmt: skip

    for pt in points:
        reps = todo(pt)
        if not reps:
            continue
        got = prepare(pt)
        if isinstance(got, str):
            yield Chunk(tuple((pt, r) for r in reps), {}, root_seed, (), None, reason=got)
            continue
        prepared[pt.point_id], left[pt.point_id] = got, len(reps)
        runs = groups.setdefault(pt.batch_key, [])
        runs.extend((pt, r) for r in reps)
        yield from cut(runs, everything=False)
        if open_groups is not None and len(groups) > open_groups:
            yield from cut(groups.pop(next(iter(groups))), everything=True)
    for runs in groups.values():
        yield from cut(runs, everything=True)


def chunk_size(total_runs: int, workers: int, steps: int = 600, sensors: int = 25) -> int:
    """One chunk per worker when that is 32 to 1000 runs: the batch engine's throughput rises
    with the batch up to about 1000 runs, so large chunks beat fine-grained balance here.
    Fewer when a batch that size would take more than :data:`budget.BATCH_BYTES`."""
    fits = max(1, budget.BATCH_BYTES // budget.batch_bytes_per_run(steps, sensors))
    return min(fits, max(32, min(1000, math.ceil(total_runs / max(1, workers)))))


def rerun_command(point: Point, rep: int, root_seed: int) -> str:
    """The command that reruns this row alone with its full log, from the sweep's directory."""
    return f"rfnoc run scenario.yaml --seed {root_seed} --rep {rep}{point.set_options}"
