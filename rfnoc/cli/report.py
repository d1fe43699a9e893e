"""``rfnoc report``: metrics, comparisons and figures of run logs and sweeps."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from .app import err, fail, out, warn
from .errors import command, said
from .options import baseline_of
from .tables import paired_table, run_tables, sweep_tables


@command("report")
def report_command(
    paths: Annotated[list[Path], typer.Argument(help="run logs, directories of logs, or sweep directories")],
    format_: Annotated[str, typer.Option("--format", help="table, json or csv (json and csv to stdout)")] = "table",
    compare: Annotated[bool, typer.Option(help="runs side by side, one column each, differences highlighted")] = False,
    plot: Annotated[Path | None, typer.Option(help="write PNG figures into this directory")] = None,
    animate: Annotated[Path | None, typer.Option(help="replay one run into a GIF file")] = None,
    frame_every: Annotated[float, typer.Option(help="simulated seconds between animation frames")] = 1.0,
    tolerance: Annotated[float, typer.Option(help="critical range: median E_nominal within this x the best")] = 2.0,
    baseline: Annotated[
        str | None,
        typer.Option(
            help="sweeps: compare every other value of this axis with it, run by run: FIELD=VALUE",
            metavar="FIELD=VALUE",
            show_default=False,
        ),
    ] = None,
    metric: Annotated[str, typer.Option(help="the metric of the --baseline comparisons")] = "E_nominal",
    force: Annotated[bool, typer.Option(help="overwrite existing figure files")] = False,
) -> None:
    """Metrics, comparisons and figures from run logs and sweeps (recomputed from what they hold)."""
    from .. import api

    if format_ not in ("table", "json", "csv"):
        fail(f"--format must be table, json or csv, not {format_!r}")
    if tolerance < 1.0:
        fail("--tolerance must be at least 1 (a multiple of the best median E_nominal)")
    with said():
        if plot is not None or animate is not None:
            api.check_figures()
        against = None if baseline is None else baseline_of(baseline)
        result = api.report(paths, tolerance, against, metric)
    for w in result.warnings:
        warn(w)
    if format_ == "json":
        print(json.dumps(result.to_json()))
    elif format_ == "csv":
        if result.runs and result.sweeps:
            fail("--format csv takes run logs or sweeps, not both at once")
        print(result.to_csv(), end="")
    else:
        for table in run_tables(result.runs, compare) if result.runs else []:
            out.print(table)
        for sr in result.sweeps:
            for table in sweep_tables(sr):
                out.print(table)
            if sr.paired is not None:
                out.print(paired_table(sr))
    if plot is not None or animate is not None:
        listing = out if format_ == "table" else err  # the files written are listed on stderr under json or csv
        with said(writing="the figures"):
            for line in api.write_figures(result, plot, animate, frame_every, force):
                listing.print(line, highlight=False)
