"""One run at a time: scenarios (shipped, loaded, validated), a closed loop, a replay, an export, a
log read back or recovered."""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import budget, checks
from ..errors import ReplayError, RiccatiFailure, ScenarioError, TooLarge
from ..experiment import (
    Notify,
    RunResult,
    compile_kernels,
    log_name,
    prepare,
    repetition_stream,
    run_logged,
    simulate_run,
    write_failed_run,
)  # fmt: skip
from ..files import write_file
from ..provenance import provenance
from ..scenario import Scenario, read_scenario, resolve, shipped


def scenarios() -> dict[str, str]:
    """The scenarios shipped with rfnoc: name -> its one-line description (``rfnoc run NAME`` runs one)."""
    return {name: read_scenario(path)[0].description for name, path in shipped().items()}


def init(name: str, directory: str | Path = ".", force: bool = False) -> Path:
    """Copy the shipped scenario ``name`` into ``directory`` as ``NAME.yaml``, to edit; its path."""
    files, where = shipped(), checks.path(directory, "directory")
    if name not in files:
        raise ScenarioError(f"no scenario shipped with rfnoc is named {name!r}: one of {', '.join(files)}")
    checks.output_directory(where, "directory")
    where.mkdir(parents=True, exist_ok=True)
    return write_file(where / f"{name}.yaml", files[name].read_bytes(), checks.flag(force, "force"))


def _scenario(value: Any, name: str = "scenario") -> Scenario:
    if isinstance(value, Scenario):
        return value
    how = "a mapping: rfnoc.scenario.validate_data(d) validates it" if isinstance(value, Mapping) else ""
    raise TypeError(f"{name} must be a Scenario, a scenario file or a shipped scenario's name, not "
                    f"{type(value).__name__}{' (' + how + ')' if how else ''}")  # fmt: skip


def read(scenario: Scenario | str | Path, overrides: Mapping[str, Any] | None = None) -> tuple[Scenario, Any]:
    """A Scenario as given, or read from a file or by a shipped scenario's name, with dotted-path
    ``overrides`` applied (errors name the file); and (file name, bytes) of the file, or None."""
    changes = checks.mapping(overrides, "overrides")
    if not isinstance(scenario, (str, os.PathLike)):
        sc = _scenario(scenario)
        return (sc.override(changes) if changes else sc), None
    path = checks.path(scenario, "scenario")
    sc, text = read_scenario(path)
    try:
        return (sc.override(changes) if changes else sc), (resolve(path).name, text)
    except ScenarioError as e:
        raise e.located(str(path)) from None


def load(path: str | Path, overrides: Mapping[str, Any] | None = None) -> Scenario:
    """A scenario file, or a shipped scenario by its name (``"paper"``), with dotted-path
    ``overrides`` (``{"sensing.range": 3.0}``) re-validated."""
    checks.path(path, "path")
    return read(path, overrides)[0]


def read_value(text: str) -> Any:
    """A value written as in a scenario file (YAML, with its guards: decimal numbers, no alias bomb);
    ValueError saying what is wrong."""
    import yaml

    from ..scenario import yaml_load

    try:
        return yaml_load(text)
    except yaml.YAMLError as e:
        raise ValueError(getattr(e, "problem", None) or str(e).splitlines()[0]) from None


def _check_size(sc: Scenario, viz: bool) -> None:
    budget.check(budget.run_estimate(sc.time.steps, sc.sensors.count(), sc.controller.solver, viz, sc.particles()))


@dataclass(frozen=True)
class Validated:
    """A scenario checked: ``unchecked`` says why its wheel limits and Riccati solve were not tried
    (it is too large to run without being asked), or is None."""

    scenario: Scenario
    unchecked: str | None = None


def validate(scenario: Scenario | str | Path, overrides: Mapping[str, Any] | None = None) -> Validated:
    """Check a scenario: its schema, then (unless it is too large to run unasked) its wheel limits and
    Riccati solve. Raises ScenarioError, or RiccatiFailure for a valid scenario whose solve fails."""
    sc = read(scenario, overrides)[0]
    try:
        _check_size(sc, False)
    except TooLarge as e:
        return Validated(sc, str(e))  # the wheel limits and the Riccati solve would take as long: not tried
    prepare(sc)
    return Validated(sc)


def run(
    scenario: Scenario | str | Path, seed: int | None = None, rep: int | None = None, out: str | Path | None = None,
    *, overrides: Mapping[str, Any] | None = None, force: bool = False, viz: bool = False, allow_large: bool = False,
    notify: Notify | None = None,
) -> RunResult:  # fmt: skip
    """One closed loop of ``scenario`` (a Scenario, a file, or a shipped scenario's name): from
    ``SeedSequence(seed)`` (default: the scenario's seed), or with ``rep`` from repetition ``rep``'s
    stream ``SeedSequence([seed, rep])`` (a sweep row's). Writes its MCAP log only when ``out`` is
    given: a directory (the log is named ``NAME-seedS[-repR].mcap``) or a ``.mcap`` path; ``force``
    replaces an existing one, ``viz`` adds the Foxglove channels, a scenario file is attached.
    ``overrides`` (dotted paths) are applied and listed in the log's ``rfnoc.scenario`` record.

    Raises TooLarge for a run estimated beyond half the memory or 10 minutes (``allow_large`` runs
    it anyway), and RiccatiFailure when the plan cannot be solved (with ``out``, a log records the
    failed run: the error's ``log``). The first run of an estimator kind compiles its engine (tens
    of seconds, once per machine), telling ``notify``."""
    changes = checks.mapping(overrides, "overrides")
    sc, file = read(scenario, changes)
    seed, rep = checks.optional_integer(seed, "seed"), checks.optional_integer(rep, "rep")
    out, force, viz = checks.optional_path(out, "out"), checks.flag(force, "force"), checks.flag(viz, "viz")
    seed = sc.seed if seed is None else seed
    if not checks.flag(allow_large, "allow_large"):
        _check_size(sc, viz)
    if rep is None:
        stream, record = np.random.SeedSequence(seed), {"seed": str(seed)}
    else:
        stream, record = repetition_stream(seed, rep)
    if changes:
        record["overrides"] = json.dumps(changes)
    path = out
    if path is not None and path.suffix != ".mcap":
        checks.output_directory(path, "out")
        path.mkdir(parents=True, exist_ok=True)
        path = path / log_name(sc, seed, rep)
    try:
        p = prepare(sc, cache=True)  # a path the wheels cannot follow is said before a first compile, not after
    except RiccatiFailure as e:
        if path is not None:
            e.log = write_failed_run(sc, record, path, "riccati", str(e), file, force).path
        raise
    compile_kernels([(sc.estimator_settings().kernel, sc.sensing.model)], False, notify)
    if path is None:
        return simulate_run(p, stream)
    return run_logged(p, stream, record, path, file, force, viz, provenance())


def read_log(path: str | Path) -> RunResult:
    """A run log read back as the :class:`RunResult` of :func:`run` (the same arrays, to the bit)."""
    from ..experiment import result_of_log

    return result_of_log(checks.path(path, "path"))


def replay(
    log: str | Path, overrides: Mapping[str, Any] | None = None, out: str | Path | None = None, force: bool = False,
    *, scenario: Scenario | str | Path | None = None, sensitivity: float | None = None, seed: int | None = None,
    allow_large: bool = False, notify: Notify | None = None,
) -> RunResult:  # fmt: skip
    """Run an estimator over a logged run (its heard sets, readings and applied controls, open loop,
    scored against its truth): the log's own, or another through ``overrides`` such as
    ``{"estimator.kind": "pf"}``. Writes ``<log>-<kind>[-neg].mcap`` into ``out`` (default: beside
    the log) and returns its RunResult. Raises ``ReplayError`` for changes that alter what was
    recorded (sensors, time grid).

    ``log`` may also be a recording, a CSV (:mod:`rfnoc.recordings`, one row per sample, or
    :mod:`rfnoc.packets`, one per packet; a log is told by its MCAP bytes, whatever the names say),
    replayed with the estimator of ``scenario`` (a Scenario, a file or a shipped scenario's name;
    ``overrides`` applied to it), from ``seed`` (default the scenario's),
    with the threshold raised to ``sensitivity`` dBm if given. Raises ``CsvError`` for a recording
    that does not fit its format or the scenario (``allow_large`` reads one beyond the 256 MiB cap).
    A kernel compiled first tells ``notify``."""
    from ..log import is_log
    from ..replays import replay as replay_log
    from ..replays import replay_recording

    source, changes = checks.path(log, "log"), checks.mapping(overrides, "overrides")
    out_dir, force = checks.output_directory(out, "out"), checks.flag(force, "force")
    sensitivity, seed = checks.optional_number(sensitivity, "sensitivity"), checks.optional_integer(seed, "seed")
    if scenario is not None and not isinstance(scenario, (str, os.PathLike)):
        _scenario(scenario)
    if not source.is_file():
        raise ReplayError(f"{source}: no such file" if not source.exists() else f"{source}: not a file")
    if not is_log(source):  # a recording, whatever its name says (.csv, .txt)
        if scenario is None:
            raise ReplayError(f"{source}: not an MCAP log, so a recording (CSV), which is replayed with a scenario's "
                              "model and estimator: give a scenario")  # fmt: skip
        sc = read(scenario, changes)[0]
        return replay_recording(source, sc, out_dir, force, sensitivity, seed, checks.flag(allow_large, "allow_large"),
                                notify)  # fmt: skip
    if scenario is not None or sensitivity is not None or seed is not None:
        raise ReplayError(f"{source}: a log is replayed with its own scenario (change it with overrides); a "
                          "scenario, sensitivity and seed are for recordings (.csv)")  # fmt: skip
    return replay_log(source, changes, out_dir, force, notify)


def export(log: str | Path, out: str | Path | None = None, force: bool = False, packets: bool = False) -> list[Path]:
    """A run log as CSV files in the recording (``packets``: the packet recording's), measurement and
    sensor formats of a real run (:func:`rfnoc.recordings.export_run`); returns their paths."""
    from ..experiment import result_of_log
    from ..recordings import export_run

    source, out_dir, force = checks.path(log, "log"), checks.output_directory(out, "out"), checks.flag(force, "force")
    try:
        run = result_of_log(source)
    except ValueError as e:  # not an rfnoc run log
        raise ReplayError(str(e)) from None
    return export_run(run, source, out_dir, force, checks.flag(packets, "packets"))


@dataclass(frozen=True)
class Recovered:
    """What :func:`recover` salvaged: the log written, its complete samples, the last one's time, and
    why the salvage stopped early ("" if it read to the end)."""

    path: Path
    samples: int
    last: float
    stopped: str


def recover(part: str | Path, out: str | Path | None = None, force: bool = False) -> Recovered:
    """Salvage the complete samples of a log that a crash cut short (``NAME.mcap.XXXXXXXX.part``) into
    a readable log, by default ``NAME.recovered.mcap`` beside it. ValueError when nothing is salvageable."""
    from ..log import part_stem
    from ..log import recover as salvage
    from ..version import __version__

    source = checks.path(part, "part")
    target = checks.optional_path(out, "out") or source.with_name(f"{part_stem(source)}.recovered.mcap")
    return Recovered(target, *salvage(source, target, __version__, checks.flag(force, "force")))


def schema() -> dict[str, Any]:
    """The scenario file's JSON Schema (for editor completion and validation)."""
    return Scenario.model_json_schema()
