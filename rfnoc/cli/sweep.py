"""``rfnoc sweep``: a scenario over a grid x seeds, with its progress on stderr."""

from __future__ import annotations

import importlib
import math
import signal
import threading
import time
from pathlib import Path
from typing import Annotated, Any

import typer

from .app import err, fail, out, say
from .errors import OptionError, command, on_sigterm, said
from .options import parse_range, parse_set
from .runs import ALLOW_LARGE_HELP
from .tables import aggregate_table


@command("sweep")
def sweep_command(
    scenario: Annotated[Path, typer.Argument(help="scenario YAML file, or a shipped scenario's name")],
    range_: Annotated[
        str | None, typer.Option("--range", help="sensing ranges: start:stop:step (stop included) or a,b,c")
    ] = None,
    seeds: Annotated[int, typer.Option(help="Monte Carlo repetitions per grid point")] = 100,
    set_: Annotated[
        list[str] | None, typer.Option("--set", help="sweep a field: dotted.path=v1,v2 (repeatable)")
    ] = None,
    workers: Annotated[
        int | None, typer.Option(min=1, help="worker processes \\[default: the number of cores]", show_default=False)
    ] = None,
    executor: Annotated[str, typer.Option(help="local (processes on this machine) or dask")] = "local",
    scheduler: Annotated[
        str | None, typer.Option(help="Dask scheduler address, e.g. tcp://host:8786 \\[default: a local cluster]")
    ] = None,
    out_dir: Annotated[
        Path | None, typer.Option("--out", help="sweep directory \\[default: runs/NAME-sweep-HASH]")
    ] = None,
    logs: Annotated[str, typer.Option(help="MCAP logs to keep: none, first (repetition 0 per point) or all")] = "first",
    resume: Annotated[bool, typer.Option(help="continue the sweep in --out, running only what is missing")] = False,
    seed: Annotated[int | None, typer.Option(min=0, help="root seed \\[default: the scenario's]")] = None,
    chunk: Annotated[int | None, typer.Option(help="runs per task \\[default: runs / workers, 32 to 1000]")] = None,
    viz: Annotated[bool, typer.Option(help="add the Foxglove channels to the logs kept")] = False,
    allow_large: Annotated[bool, typer.Option(help=ALLOW_LARGE_HELP)] = False,
) -> None:
    """Run SCENARIO over a grid of sensing ranges (and other fields) x SEEDS repetitions, in parallel."""
    from .. import api

    if seeds < 1:
        fail("--seeds must be at least 1")
    if chunk is not None and chunk < 1:
        fail("--chunk must be at least 1")
    if logs not in api.LOG_POLICIES:
        fail(f"--logs must be one of {', '.join(api.LOG_POLICIES)}, not {logs!r}")
    if executor not in ("local", "dask"):
        fail(f"--executor must be local or dask, not {executor!r}")
    signal.signal(signal.SIGTERM, on_sigterm)  # a clean stop, like Ctrl-C
    progress = SweepProgress()

    def kept() -> str:
        progress.stop()
        if not progress.started:
            return "before any run started"
        return f"{progress.finished} finished runs kept in {progress.directory}; continue with --resume"

    def full() -> str:
        where = (
            f"; every run finished before is kept in {progress.directory / 'results.csv'}; free space, then --resume"
        )
        return where if progress.started else ""

    try:
        with said(writing="the sweep directory", stopped=kept, full=full):
            axes = ([parse_range(range_)] if range_ is not None else []) + [parse_set(t) for t in set_ or []]
            paths = [a.path for a in axes]  # a field given twice would be lost in the mapping below
            if len(set(paths)) != len(paths):
                twice = ", ".join(sorted({p for p in paths if paths.count(p) > 1}))
                raise OptionError(f"a field is swept twice: {twice}")
            try:
                result = api.sweep(
                    scenario, {a.path: a.values for a in axes}, seeds, workers, out_dir, seed=seed, logs=logs,
                    resume=resume, executor=executor, scheduler=scheduler, chunk=chunk, viz=viz,
                    allow_large=allow_large, progress=progress, notify=say,
                )  # fmt: skip
            except RuntimeError as e:  # a worker or the Dask cluster failed
                fail(str(e), code=1)
    finally:
        progress.stop()
    out.print(str(result.directory / "results.csv"), highlight=False)
    if result.streamed:  # a table of every point would not be read: it is a file
        n_points = math.prod(len(a.values) for a in result.definition.axes)
        out.print(f"{n_points:,} grid points: their statistics are in {result.directory / 'aggregate.csv'}")
    else:
        out.print(aggregate_table(result))
    runs, errors, first = result.errors()
    if errors:
        fail(f"{errors} of {runs} runs failed with an error (a fault of rfnoc or of this machine, not of the "
             f"scenario); the first: {first}; --resume runs them again", code=1)  # fmt: skip


class SweepProgress:
    """The sweep's progress bar on stderr (``api.sweep``'s progress callback)."""

    def __init__(self) -> None:
        self.started, self.finished, self.directory = False, 0, Path(".")
        self._bar: Any = None

    def __call__(self, done: int, total: int, directory: Path) -> None:
        if self._bar is None:
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

            self.started, self.directory, self._first = True, directory, done
            # The statistics at the end need scipy.special (0.2 s to import): load it while the workers run.
            threading.Thread(target=importlib.import_module, args=("scipy.special",), daemon=True).start()
            columns = (
                TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                TextColumn("{task.fields[rate]} runs/s"), TimeRemainingColumn(),
            )  # fmt: skip
            self._bar = Progress(*columns, console=err, transient=False)
            self._bar.start()
            self._task = self._bar.add_task("sweep", total=total, completed=done, rate="-")
            self._start = time.perf_counter()
            return
        self.finished = done - self._first
        rate = self.finished / max(time.perf_counter() - self._start, 1e-9)
        self._bar.update(self._task, completed=done, rate=f"{rate:,.0f}")

    def stop(self) -> None:
        if self._bar is not None:
            self._bar.stop()
