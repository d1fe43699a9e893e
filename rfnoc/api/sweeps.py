"""Sweeps: a scenario over a grid of fields x seeds, in parallel or on Dask, into a directory
that can be resumed, read back and rerun row by row."""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import checks
from ..experiment import Notify, RunResult, compile_kernels
from ..scenario import Scenario
from .runs import read, run

if TYPE_CHECKING:
    from ..sweeps import Point

Progress = Callable[[int, int, Path], None]  # (runs done, runs in the sweep, its directory)


class Sweep:
    """A sweep directory: its definition, its results table, statistics and reruns.

    ``results``: one dict per run (the axes' values, ``rep``, ``status``, ``reason``, every metric),
    swept values typed as they were given (numbers as numbers, lists as lists)."""

    def __init__(self, directory: str | Path):
        from ..sweeps import SweepDefinition, SweepError

        self.directory = checks.path(directory, "directory")
        stored = self.directory / "sweep.json"
        if not self.directory.is_dir():
            raise SweepError(f"{self.directory}: no such directory")
        try:
            meta = json.loads(stored.read_text(encoding="utf-8"))
            self.definition = SweepDefinition.from_json(meta["definition"])
            self.provenance: dict[str, str] = dict(meta.get("provenance", {}))
        except OSError as e:
            raise SweepError(f"{self.directory}: not a sweep directory ({e.strerror or e}: {stored.name})") from None
        except (ValueError, KeyError, TypeError, AttributeError, IndexError) as e:
            what = f"no {e}" if isinstance(e, KeyError) else str(e).splitlines()[0]
            raise SweepError(f"{stored}: not the definition of a sweep ({what})") from None
        self.axes = [a.path for a in self.definition.axes]
        self._aggregate: list[dict[str, Any]] | None = None  # as the sweep that made it finished (api.sweep)

    def __repr__(self) -> str:
        return f"Sweep({str(self.directory)!r}, axes={self.axes}, seeds={self.definition.seeds})"

    @property
    def points(self) -> list[Point]:
        from ..sweeps import expand

        return expand(self.definition)

    @property
    def results(self) -> list[dict[str, Any]]:
        """The rows of ``results.csv`` (none before the first chunk finished), typed."""
        from ..sweeps import SweepError, read_results

        if not self.directory.is_dir():
            raise SweepError(f"{self.directory}: the sweep's directory is gone")
        path = self.directory / "results.csv"
        if not path.exists():
            return []
        return _typed(read_results(path)[0], self.axes, path)

    def aggregate(self) -> list[dict[str, Any]]:
        """Per grid point: runs, failed share, and mean and 95 % t half-width of each aggregated metric
        over the ok runs (``rfnoc.stats.summarize_group``)."""
        from ..sweeps import aggregate

        if self._aggregate is not None:
            return [dict(a) for a in self._aggregate]
        return aggregate(self.results, self.points)

    def compare(self, field: str, baseline: Any, metric: str = "E_nominal") -> list[dict[str, Any]]:
        """Every other value of the axis ``field`` against ``field = baseline``, paired by repetition,
        per combination of the other axes (``rfnoc report --baseline``): one flat dict per comparison,
        the other axes' values, ``field``'s, and the statistics of ``rfnoc.stats.Paired`` (intervals
        split into ``_low`` and ``_high``)."""
        from ..core.metrics import METRICS
        from ..report import flat_rows
        from ..stats import paired_comparisons
        from ..sweeps import SweepError

        if field not in self.axes:
            raise SweepError(f"{field} is not an axis of the sweep (axes: {', '.join(self.axes)})")
        if metric not in METRICS:
            raise SweepError(f"no metric {metric!r}: one of {', '.join(METRICS)}")
        rows = self.results
        if not any(_same(r[field], baseline) for r in rows):
            raise SweepError(f"{field} has no value {baseline!r} in the sweep")
        return flat_rows(paired_comparisons(rows, self.axes, field, baseline, metric))

    def errors(self) -> tuple[int, int, str]:
        """The runs in ``results.csv``, how many of them failed with an error (a fault of rfnoc or of the
        machine, not of the scenario: rerun by resuming), and the first such error."""
        from ..sweeps.store import count_errors

        return count_errors(self.directory / "results.csv")

    @property
    def streamed(self) -> bool:
        """Whether the grid has too many points for a table of them (their statistics are a file)."""
        from .. import sweeps

        return math.prod(len(a.values) for a in self.definition.axes) > sweeps.STREAMED

    def to_pandas(self) -> Any:
        """``results`` as a pandas DataFrame (pandas is an extra: ``pip install 'rfnoc[pandas]'``)."""
        try:
            import pandas as pd
        except ImportError as e:
            raise ImportError("Sweep.to_pandas needs pandas: pip install 'rfnoc[pandas]'") from e
        return pd.DataFrame(self.results)

    def point(self, point: str | int | Mapping[str, Any]) -> Point:
        """A grid point by its id, its index in grid order, or its coordinates ``{"sensing.range": 3}``."""
        from ..sweeps import SweepError

        points = self.points
        if isinstance(point, int):
            if not 0 <= point < len(points):
                raise SweepError(f"no point {point}: the sweep has {len(points)}")
            return points[point]
        if isinstance(point, str):
            for p in points:
                if p.point_id == point:
                    return p
            raise SweepError(f"no point with id {point!r} in {self.directory}")
        wanted = dict(point)
        if set(wanted) != set(self.axes):
            raise SweepError(f"give a value for each axis ({', '.join(self.axes)}), not {', '.join(wanted) or 'none'}")
        for p in points:
            if all(_same(dict(p.coords)[a], wanted[a]) for a in self.axes):
                return p
        raise SweepError(f"no point {wanted} in {self.directory}")

    def run(self, point: str | int | Mapping[str, Any], rep: int, out: str | Path | None = None) -> RunResult:
        """Rerun one row with its full trace: the same numbers as its row in ``results``."""
        from ..sweeps import SweepError

        rep = checks.integer(rep, "rep")
        if not rep < self.definition.seeds:
            n = self.definition.seeds
            raise SweepError(f"no repetition {rep}: the sweep has {n}, 0 to {n - 1}")
        return run(self.point(point).scenario, seed=self.definition.root_seed, rep=rep, out=out)


def _same(a: Any, b: Any) -> bool:
    return bool(a == b) or json.dumps(a) == json.dumps(b)


def _typed(rows: list[dict[str, str]], axes: Sequence[str], path: Path) -> list[dict[str, Any]]:
    """results.csv rows with their values typed: axes as JSON values, metrics as floats, rep and seed as ints;
    a cell that is not what its column holds is a SweepError naming the file, line and column."""
    from ..core.metrics import METRICS
    from ..sweeps import SweepError, parse_cell

    scalars: dict[str, Any] = {}  # an axis takes a few values: each parsed once (lists anew: rows own them)
    nan, out, line, column = float("nan"), [], 1, ""
    try:
        for line, row in enumerate(rows, start=2):  # noqa: B007 - the error names the line
            typed: dict[str, Any] = dict(row)
            for column in axes:
                text = row[column]
                value = scalars.get(text)
                if value is None:
                    value = parse_cell(text)
                    if not isinstance(value, (list, dict)):
                        scalars[text] = value
                typed[column] = value
            for column in ("rep", "seed"):
                typed[column] = int(row[column])
            for column in METRICS:
                text = row[column]
                typed[column] = float(text) if text else nan
            out.append(typed)
    except KeyError:
        raise SweepError(f"{path}: no column {column!r}: not the results table of this sweep") from None
    except ValueError:
        raise SweepError(f"{path}:{line}: column {column!r}: {rows[line - 2][column]!r} is not a number") from None
    return out


def open_sweep(directory: str | Path) -> Sweep:
    """A sweep directory written by :func:`sweep` or ``rfnoc sweep`` (finished or not)."""
    return Sweep(directory)


def sweep(
    scenario: Scenario | str | Path,
    axes: Mapping[str, Sequence[Any]],
    seeds: int = 100,
    workers: int | None = None,
    out: str | Path | None = None,
    *,
    seed: int | None = None,
    logs: str = "first",
    resume: bool = True,
    executor: str = "local",
    scheduler: str | None = None,
    chunk: int | None = None,
    viz: bool = False,
    allow_large: bool = False,
    progress: Progress | None = None,
    notify: Notify | None = None,
) -> Sweep:
    """Run ``scenario`` at every point of the grid ``axes`` (dotted path -> values) x ``seeds``
    repetitions, on ``workers`` processes (default: the number of cores; ``executor="dask"`` for a
    Dask cluster at ``scheduler``), into ``out`` (default ``runs/NAME-sweep-HASH``). A directory that
    already holds this sweep is completed (``resume``), not run again; one holding another sweep is
    refused. ``logs``: MCAP logs to keep, ``none``, ``first`` (repetition 0 of each point) or
    ``all``. ``progress(done, total, directory)`` is called once the sweep is planned and as chunks
    finish. On Ctrl-C the finished runs are kept (the results table is complete up to them) and
    KeyboardInterrupt propagates. Once the sweep is planned and before any run, the kernels of its
    (estimator kind, sensing model) pairs not cached yet are compiled, here, telling ``notify``.
    ``scenario`` may be a file or a shipped scenario's name (then the file is kept in the sweep's
    directory)."""
    from .. import budget, executors
    from ..engine.estimators import ESTIMATORS
    from ..sweeps import LOG_POLICIES, Axis, finish_sweep, plan_sweep

    scenario, file = read(scenario)
    seeds = checks.integer(seeds, "seeds", 1)
    workers = checks.optional_integer(workers, "workers", 1) or os.cpu_count() or 1
    out, seed, chunk = checks.output_directory(out, "out"), checks.optional_integer(seed, "seed"), \
        checks.optional_integer(chunk, "chunk", 1)  # fmt: skip
    logs, executor = checks.choice(logs, "logs", LOG_POLICIES), checks.choice(executor, "executor", ("local", "dask"))
    for name, value in (("resume", resume), ("viz", viz), ("allow_large", allow_large)):
        checks.flag(value, name)
    grid = [Axis(p, checks.values(v, f"axes[{p!r}]")) for p, v in checks.mapping(axes, "axes").items()]
    if executor == "local" and workers > 1:
        runs = int(np.prod([len(a.values) for a in grid])) * seeds
        kinds = {str(v) for a in grid if a.path == "estimator.kind" for v in a.values}
        swept = any(k in ESTIMATORS and ESTIMATORS[k].particles for k in kinds)
        particles = scenario.estimator.particles if swept else scenario.particles()
        if budget.serial_is_faster(runs, scenario.time.steps, scenario.sensors.count(), particles):
            workers = 1  # starting worker processes would cost more than they save
        else:
            executors.start_local_workers()  # its start-up overlaps the planning below
    directory = Path(out) if out is not None else None
    text = None if file is None else file[1]
    root = scenario.seed if seed is None else seed
    plan = plan_sweep(scenario, text, grid, seeds, root, directory, logs, resume, workers, chunk, viz, allow_large)
    try:
        if plan.done < plan.total:  # compiled once, here, not in every worker
            compile_kernels(sorted(plan.kinds), False, notify)
        done = plan.done
        if progress:
            progress(done, plan.total, plan.out_dir)

        def on_done(chunk_: Any, lines: str) -> None:
            nonlocal done
            plan.table.append(lines)
            done += len(chunk_.runs)
            if progress:
                progress(done, plan.total, plan.out_dir)

        if plan.done < plan.total:
            if executor == "dask":
                executors.run_dask(plan.chunks, on_done, workers, scheduler)
            elif workers == 1:
                executors.run_serial(plan.chunks, on_done)
            else:
                executors.run_local(plan.chunks, on_done, workers)
        _, aggregated = finish_sweep(plan)
    except KeyboardInterrupt:
        finish_sweep(plan)
        raise
    finally:
        plan.lock.release()
    result = Sweep(plan.out_dir)
    result._aggregate = aggregated  # computed once, from the table just written
    return result
