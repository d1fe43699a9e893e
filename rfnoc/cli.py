"""The command line: thin shells over :mod:`rfnoc.experiment`; errors become messages and exit codes."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated, NoReturn

import typer
from rich.console import Console
from rich.table import Table

from .core.metrics import METRICS
from .experiment import RunResult, prepare, run
from .log import LogExists
from .scenario import ScenarioError, load_scenario, read_text

app = typer.Typer(add_completion=False, no_args_is_help=True, help=__doc__)
out = Console()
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


def main() -> None:
    try:
        app()
    except KeyboardInterrupt:
        err.print("interrupted")
        sys.exit(130)
