"""``rfnoc run``, ``replay``, ``export`` and ``recover``: one run at a time."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from .. import api
from .app import fail, out, say, warn
from .errors import command, said
from .options import input_file, single_values
from .tables import summary_table

ALLOW_LARGE_HELP = "run even if the estimated memory or time is beyond the limits"


def show(result: Any) -> None:
    """A run's log and its metrics, as run and replay print them."""
    out.print(str(result.path), highlight=False)
    out.print(summary_table(result))


@command("run")
def run_command(
    scenario: Annotated[Path, typer.Argument(help="scenario YAML file, or a shipped scenario's name")],
    seed: Annotated[
        int | None, typer.Option(min=0, help="seed of the run's random stream \\[default: the scenario's]")
    ] = None,
    out_dir: Annotated[Path, typer.Option("--out", help="directory for the log")] = api.RUNS_DIR,
    force: Annotated[bool, typer.Option(help="overwrite an existing log of the same name")] = False,
    viz: Annotated[bool, typer.Option(help="add the Foxglove channels (/tf, /scene, /events, ...) to the log")] = True,
    allow_large: Annotated[bool, typer.Option(help=ALLOW_LARGE_HELP)] = False,
    rep: Annotated[
        int | None,
        typer.Option(min=0, help="draw repetition REP's stream, SeedSequence(\\[seed, REP]), as sweeps do"),
    ] = None,
    set_: Annotated[
        list[str] | None, typer.Option("--set", help="change a field: dotted.path=value (repeatable)")
    ] = None,
) -> None:
    """Run the closed loop of SCENARIO once, write its MCAP log and print its metrics."""
    with said(scenario, writing="the log", stopped="no log written"):
        result = api.run(scenario, seed, rep, out_dir, overrides=single_values(set_), force=force, viz=viz,
                         allow_large=allow_large, notify=say)  # fmt: skip
    show(result)


@command("replay")
def replay_command(
    source: Annotated[Path, typer.Argument(help="a run log (.mcap) of rfnoc run or sweep, or a recording (.csv)")],
    scenario: Annotated[
        Path | None, typer.Option(help="a recording's scenario: its robot, sensors, sensing model and estimator")
    ] = None,
    sensitivity: Annotated[
        float | None, typer.Option(help="a recording: raise the threshold to this (dBm), a shorter range")
    ] = None,
    seed: Annotated[
        int | None, typer.Option(min=0, help="a recording: the particle filter's seed \\[default: the scenario's]")
    ] = None,
    set_: Annotated[
        list[str] | None, typer.Option("--set", help="change the estimator: dotted.path=value (repeatable)")
    ] = None,
    out_dir: Annotated[
        Path | None, typer.Option("--out", help="directory for the log \\[default: beside SOURCE]")
    ] = None,
    force: Annotated[bool, typer.Option(help="overwrite an existing log of the same name")] = False,
    allow_large: Annotated[bool, typer.Option(help="a recording: read a CSV file larger than 256 MiB")] = False,
) -> None:
    """Run an estimator over a logged or recorded run's readings and controls, into a new log.

    Open loop, scored against the run's truth: estimators compared on the very same data.
    SOURCE is a log (its own estimator, or another with --set), or a recorded run in CSV with --scenario:
    t, uR, uL or dx, dy, dtheta, rss_<id> per sensor, optionally x, y, theta (see the docs).
    A tag's (--set estimator.motion=random_walk): t, rss_<id>, x, y; or a packet a row: t, sensor, rss, x, y."""
    input_file(source)
    recording = not api.is_log(source)  # by its first bytes, whatever its name (.csv, .txt)
    if recording and scenario is None:
        fail(f"{source}: not an MCAP log, so a recording (CSV), which is replayed with a scenario's model and "
             "estimator: pass --scenario S.yaml")  # fmt: skip
    if not recording and (scenario is not None or sensitivity is not None or seed is not None):
        fail(f"{source}: a log is replayed with its own scenario (change it with --set); --scenario, --sensitivity "
             "and --seed are for recordings (.csv)")  # fmt: skip
    with said(scenario, writing="the log", stopped="no log written"):
        result = api.replay(source, single_values(set_), out_dir, force, scenario=scenario, sensitivity=sensitivity,
                            seed=seed, allow_large=allow_large, notify=say)  # fmt: skip
    show(result)


@command("export")
def export_command(
    log: Annotated[Path, typer.Argument(help="a run log (.mcap)")],
    csv: Annotated[
        bool, typer.Option("--csv", help="as CSV: the recording, measurement and sensor formats (the only format)")
    ] = True,
    out_dir: Annotated[
        Path | None, typer.Option("--out", help="directory for the files \\[default: beside LOG]")
    ] = None,
    force: Annotated[bool, typer.Option(help="overwrite existing files")] = False,
    format_: Annotated[
        str, typer.Option("--format", help="the recording as epochs (a row per sample) or packets (a row per reading)")
    ] = "epochs",
) -> None:
    """Write a run log as the CSV files of a real run (recording, measurements, sensors).

    LOG.recording.csv (or LOG.packets.csv) is rfnoc replay's input, LOG.measurements.csv and LOG.sensors.csv
    rfnoc calibrate's: to check both on a run whose model is known."""
    input_file(log)
    if format_ not in ("epochs", "packets"):
        fail(f"--format {format_!r}: epochs or packets")
    with said(writing="the files"):
        paths = api.export(log, out_dir, force, packets=format_ == "packets")
    for p in paths:
        out.print(str(p), highlight=False)


@command("recover")
def recover_command(
    part: Annotated[Path, typer.Argument(help="a log cut short, e.g. runs/NAME-seedN.mcap.1a2b3c4d.part")],
    out_path: Annotated[
        Path | None, typer.Option("--out", help="\\[default: NAME-seedN.recovered.mcap beside it]")
    ] = None,
    force: Annotated[bool, typer.Option(help="overwrite an existing output file")] = False,
) -> None:
    """Salvage the complete samples of a log that a crash cut short into a readable log."""
    input_file(part)
    with said(writing=f"the recovered log of {part}", values=True):
        r = api.recover(part, out_path, force)
    upto = f" (up to t = {r.last:.10g} s)" if r.samples else ""
    out.print(f"{r.path}: {r.samples} complete samples recovered{upto}", highlight=False)
    if r.stopped:
        warn(f"salvage stopped{upto.replace(' (up to', ' after').rstrip(')')}: {r.stopped}")
