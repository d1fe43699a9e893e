"""The command line: thin shells over :mod:`rfnoc.experiment`; errors become messages and exit codes."""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path
from typing import Annotated, Any, NoReturn

import typer
from rich.console import Console
from rich.table import Table

from .core.metrics import METRICS
from .experiment import RunResult, prepare, run
from .log import LogExists
from .scenario import ScenarioError, load_scenario, read_text
from .sweep import AGGREGATED, Axis, SweepError, SweepPlan, finish_sweep, parse_range, parse_set, plan_sweep

app = typer.Typer(add_completion=False, no_args_is_help=True, help=__doc__)
# Piped output (files, CI logs) is not cut to 80 columns: tables stay one line per row.
out = Console(width=None if sys.stdout.isatty() else 160)
err = Console(stderr=True)

UNITS = {
    "E_desired": "m s",
    "E_nominal": "m s",
    "error_nominal_mean": "m",
    "error_nominal_max": "m",
    "error_desired_mean": "m",
    "error_desired_max": "m",
    "rmse_position": "m",
    "rmse_heading": "rad",
    "nees_mean": "",
    "visible_mean": "sensors",
    "blind_fraction": "",
    "saturated_fraction": "",
}


@app.callback()
def _root() -> None:
    """rfnoc: the paper's closed loop as an experiment runner. See `rfnoc COMMAND --help`."""


def fail(message: str, code: int = 2) -> NoReturn:
    err.print(f"[bold red]error:[/] {message}", highlight=False, soft_wrap=True)
    raise typer.Exit(code)


def summary_table(result: RunResult) -> Table:
    table = Table(title=f"{result.path.name}  (status: {result.status})")
    table.add_column("metric")
    table.add_column("value", justify="right")
    table.add_column("unit")
    for name in METRICS:
        table.add_row(name, f"{result.metrics[name]:.4g}", UNITS[name])
    return table


@app.command("run")
def run_command(
    scenario: Annotated[Path, typer.Argument(help="scenario YAML file")],
    seed: Annotated[int | None, typer.Option(help="seed of the run's random stream [default: the scenario's]")] = None,
    out_dir: Annotated[Path, typer.Option("--out", help="directory for the log")] = Path("runs"),
    force: Annotated[bool, typer.Option(help="overwrite an existing log of the same name")] = False,
) -> None:
    """Run the closed loop of SCENARIO once, write its MCAP log and print its metrics."""
    try:
        sc = load_scenario(scenario)
        prepared = prepare(sc)
        text = read_text(scenario).encode()
        result = run(prepared, sc.seed if seed is None else seed, out_dir, (scenario.name, text), force)
    except ScenarioError as e:
        if e.source is None:
            e = ScenarioError(e.message, str(scenario), e.field, e.line)
        fail(str(e))
    except LogExists as e:
        fail(str(e))
    except OSError as e:
        fail(f"cannot write the log: {e}")
    out.print(str(result.path), highlight=False)
    out.print(summary_table(result))


@app.command("sweep")
def sweep_command(
    scenario: Annotated[Path, typer.Argument(help="scenario YAML file")],
    range_: Annotated[
        str | None, typer.Option("--range", help="sensing ranges: start:stop:step (stop included) or a,b,c")
    ] = None,
    seeds: Annotated[int, typer.Option(help="Monte Carlo repetitions per grid point")] = 100,
    set_: Annotated[
        list[str] | None, typer.Option("--set", help="sweep a field: dotted.path=v1,v2 (repeatable)")
    ] = None,
    workers: Annotated[int, typer.Option(help="worker processes [default: the number of cores]")] = 0,
    executor: Annotated[str, typer.Option(help="local (processes on this machine) or dask")] = "local",
    scheduler: Annotated[
        str | None, typer.Option(help="Dask scheduler address, e.g. tcp://host:8786 [default: a local cluster]")
    ] = None,
    out_dir: Annotated[
        Path | None, typer.Option("--out", help="sweep directory [default: runs/NAME-sweep-HASH]")
    ] = None,
    logs: Annotated[str, typer.Option(help="MCAP logs to keep: none, first (repetition 0 per point) or all")] = "first",
    resume: Annotated[bool, typer.Option(help="continue the sweep in --out, running only what is missing")] = False,
    seed: Annotated[int | None, typer.Option(help="root seed [default: the scenario's]")] = None,
    chunk: Annotated[int | None, typer.Option(help="runs per task [default: runs / workers, 32 to 1000]")] = None,
) -> None:
    """Run SCENARIO over a grid of sensing ranges (and other fields) x SEEDS repetitions, in parallel."""
    workers = workers or os.cpu_count() or 1
    if executor not in ("local", "dask"):
        fail(f"--executor must be local or dask, not {executor!r}")
    try:
        sc = load_scenario(scenario)
        axes: list[Axis] = ([parse_range(range_)] if range_ else []) + [parse_set(t) for t in set_ or []]
        plan = plan_sweep(
            sc, read_text(scenario).encode(), axes, seeds, sc.seed if seed is None else seed,
            out_dir, logs, resume, workers, chunk,
        )  # fmt: skip
    except (ScenarioError, SweepError) as e:
        fail(str(e))
    try:
        execute_with_progress(plan, executor, workers, scheduler)
    except KeyboardInterrupt:
        rows, _ = finish_sweep(plan)
        err.print(f"interrupted: {len(rows)} finished runs kept in {plan.out_dir}; continue with --resume")
        raise typer.Exit(130) from None
    except RuntimeError as e:
        fail(str(e))
    rows, agg = finish_sweep(plan)
    out.print(str(plan.out_dir / "results.csv"), highlight=False)
    out.print(aggregate_table(agg, plan))


def execute_with_progress(plan: SweepPlan, executor: str, workers: int, scheduler: str | None) -> None:
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    from . import executors

    todo = plan.total - plan.done
    columns = (
        TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
        TextColumn("{task.fields[rate]} runs/s"), TimeRemainingColumn(),
    )  # fmt: skip
    with Progress(*columns, console=err, transient=False) as progress:
        task = progress.add_task("sweep", total=plan.total, completed=plan.done, rate="-")
        start, finished = time.perf_counter(), 0

        def on_done(chunk: Any, rows: list[dict[str, Any]]) -> None:
            nonlocal finished
            plan.table.append(rows)
            finished += len(rows)
            rate = finished / max(time.perf_counter() - start, 1e-9)
            progress.update(task, advance=len(rows), rate=f"{rate:,.0f}")

        if todo == 0:
            return
        if executor == "dask":
            executors.run_dask(plan.chunks, on_done, workers, scheduler)
        elif workers == 1:
            executors.run_serial(plan.chunks, on_done)
        else:
            executors.run_local(plan.chunks, on_done, workers)


SHORT = {"E_desired": "E_des", "E_nominal": "E_nom", "rmse_position": "RMSE_pos", "visible_mean": "heard",
         "blind_fraction": "blind", "nees_mean": "NEES"}  # fmt: skip


def aggregate_table(agg: list[dict[str, Any]], plan: SweepPlan) -> Table:
    from rich import box

    axes = [a.path for a in plan.definition.axes]
    table = Table(
        title=f"per grid point: mean ± 95 % CI over ok runs ({plan.definition.seeds} seeds)",
        box=box.SIMPLE_HEAD, pad_edge=False, caption=", ".join(f"{v}: {k}" for k, v in SHORT.items()),
    )  # fmt: skip
    for name in [*(a.split(".")[-1] for a in axes), "runs", "failed", *(SHORT[m] for m in AGGREGATED)]:
        table.add_column(name, justify="right", no_wrap=True)
    for a in agg:
        cells = [str(a[p]) for p in axes] + [str(a["runs"]), f"{a['failed']:.0%}"]
        cells += [f"{a[m]:.3g}±{a[m + '_ci95']:.1g}" for m in AGGREGATED]
        table.add_row(*cells)
    return table


def main() -> None:
    try:
        app()
    except KeyboardInterrupt:
        err.print("interrupted")
        sys.exit(130)
