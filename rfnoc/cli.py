"""The command line: thin shells over :mod:`rfnoc.api`; flags are parsed here, and errors become
messages (worded with the flags) and exit codes."""

from __future__ import annotations

import functools
import importlib
import json
import math
import os
import signal
import stat
import statistics
import sys
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, NamedTuple, NoReturn

import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from .budget import TooLarge
from .files import DiskFull, FileExists, UnsafeTarget, destination, disk_full

if TYPE_CHECKING:  # the rest is imported by the commands that use it: `rfnoc --help` loads no numpy
    from .experiment import RunResult
    from .sweeps import Axis

USER_HELP = """A differential-drive robot tracks a planned trajectory while it estimates its pose from the
signal strength of RF sensors it hears only within a limited range: run that closed loop, sweep it
over grids of parameters and seeds, and report how tracking degrades.

\b
  rfnoc run configs/paper.yaml                      one run: an MCAP log and its metrics
  rfnoc sweep configs/paper.yaml --range 2:6:0.5    a grid x 100 seeds, in parallel
  rfnoc report runs/paper-sweep-XXXXXXXX --plot figures/

From Python: import rfnoc (rfnoc.load, rfnoc.run, rfnoc.sweep). See rfnoc COMMAND --help."""

app = typer.Typer(add_completion=True, no_args_is_help=True, help=USER_HELP, pretty_exceptions_enable=False)
# Piped output (files, CI logs) is not cut to 80 columns: tables stay one line per row.
out = Console(width=None if sys.stdout.isatty() else 160)
err = Console(stderr=True)


def _closed_pipe() -> None:
    """stdout's reader closed the pipe (``rfnoc report ... | head``): it had enough, a clean exit (rich's
    own exits 1). Later writes and the final flush go to /dev/null."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    raise SystemExit(0)


out.on_broken_pipe = _closed_pipe  # type: ignore[method-assign]


DEBUG = False
ALLOW_LARGE_HELP = "run even if the estimated memory or time is beyond the limits"


@app.callback()
def _root(
    debug: Annotated[bool, typer.Option("--debug", help="show the traceback of an unexpected error")] = False,
    version: Annotated[
        bool,
        typer.Option("--version", help="print rfnoc's version and exit", callback=lambda v: _version(v), is_eager=True),
    ] = False,
) -> None:
    global DEBUG
    DEBUG = debug


def _version(asked: bool) -> None:
    if asked:
        from .provenance import made_by, provenance

        print(made_by(provenance([])))
        raise typer.Exit()


def fail(message: str, code: int = 2) -> NoReturn:
    # escaped: a message quoting brackets (a list, "rfnoc[plot]") is text, not console markup
    err.print(f"[bold red]error:[/] {escape(message)}", highlight=False, soft_wrap=True)
    raise typer.Exit(code)


ALLOW_LARGE = "pass --allow-large to run it anyway"


class Terminated(KeyboardInterrupt):
    """SIGTERM, handled like Ctrl-C: a clean stop."""


def _on_sigterm(signum: int, frame: Any) -> None:
    _SIGNALLED["terminate"] = True
    raise Terminated


# A Ctrl-C or a SIGTERM arrived; its one line was printed. (Raised inside a library's callback, e.g.
# numba's while it compiles, the signal's exception may come out as another error: it is still a stop.)
_SIGNALLED = {"interrupt": False, "terminate": False, "said": False}


def _on_sigint(signum: int, frame: Any) -> None:
    _SIGNALLED["interrupt"] = True
    raise KeyboardInterrupt


def _unraisable(u: Any) -> None:
    """Python's report of an exception in a finalizer, except after a Ctrl-C or SIGTERM: then it is an
    object the stop cut short while it was built (a ``ZipFile`` interrupted in its constructor, whose
    ``__del__`` then fails; seen in CI), part of the stop, not news (``--debug`` shows it)."""
    if DEBUG or not (_SIGNALLED["interrupt"] or _SIGNALLED["terminate"]):
        sys.__unraisablehook__(u)


def interrupted(e: KeyboardInterrupt, what: str = "") -> NoReturn:
    """Ctrl-C (exit 130) or SIGTERM (143): one line, no traceback."""
    terminated = isinstance(e, Terminated)
    err.print(f"{'terminated' if terminated else 'interrupted'}{': ' + what if what else ''}", highlight=False)
    _SIGNALLED["said"] = True
    raise typer.Exit(143 if terminated else 130)


@contextmanager
def library_errors() -> Iterator[None]:
    """The errors every command may meet, past its own handling, as messages and exit codes: a target
    that is not a regular file, a file that exists, a full disk, Ctrl-C and SIGTERM."""
    try:
        yield
    except UnsafeTarget as e:
        fail(str(e))
    except FileExists as e:
        fail(f"{e}; pass --force to overwrite it")
    except DiskFull as e:
        fail(str(e), code=1)
    except KeyboardInterrupt as e:
        interrupted(e)


def command(name: str) -> Callable[[Callable[..., None]], Callable[..., None]]:
    """``@app.command(name)`` with :func:`library_errors` around the command."""

    def register(f: Callable[..., None]) -> Callable[..., None]:
        @functools.wraps(f)
        def handled(*args: Any, **kwargs: Any) -> None:
            with library_errors():
                f(*args, **kwargs)

        return app.command(name)(handled)

    return register


class OptionError(ValueError):
    """A flag's value that cannot be read (--range, --set): said as it is, exit 2."""


def _number(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise OptionError(f"--range: {text!r} is not a number") from None
    if not math.isfinite(value):
        raise OptionError(f"--range: {text!r} is not finite")
    return value


def parse_range(text: str) -> Axis:
    """``start:stop:step`` (stop included) or a comma list, for the sensing range."""
    from .stats import RANGE_PATH
    from .sweeps import Axis
    from .sweeps.grid import MAX_AXIS_VALUES

    if not text.strip():
        raise OptionError("--range is empty: give start:stop:step (e.g. 1:8:0.5) or a list (e.g. 2,3,4)")
    if ":" in text:
        parts = text.split(":")
        if len(parts) != 3:
            raise OptionError(f"--range {text!r}: write start:stop:step, e.g. 1:8:0.5")
        start, stop, step = (_number(p) for p in parts)
        if step <= 0 or stop < start:
            raise OptionError(f"--range {text!r}: need step > 0 and stop >= start")
        if not (stop - start) / step < MAX_AXIS_VALUES:
            raise OptionError(f"--range {text!r}: {(stop - start) / step + 1:.3g} values; an axis has at most 1e6")
        n = int(math.floor((stop - start) / step + 1e-9)) + 1
        values = [float(f"{start + i * step:.12g}") for i in range(n)]
    else:
        values = [_number(v) for v in split_values(text, f"--range {text!r}")]
    return Axis(RANGE_PATH, tuple(values))


def split_values(text: str, where: str = "") -> list[str]:
    """Split on commas outside brackets and quotes, so ``[1,2],[3,4]`` gives two values and ``"a,b"`` one."""
    out, depth, quote, cur = [], 0, "", ""
    for ch in text:
        if quote:
            quote = "" if ch == quote else quote
        elif ch in "'\"" and not cur.strip():  # a quoted value, as YAML reads one (robot's is plain)
            quote = ch
        else:
            depth += ch in "[{"
            depth -= ch in "]}"
        if ch == "," and depth == 0 and not quote:
            out.append(cur)
            cur = ""
        else:
            cur += ch
    out.append(cur)
    where = where or repr(text)
    if quote:
        raise OptionError(f"{where}: a quote ({quote}) is not closed")
    if len(out) == 1 and not out[0].strip():
        raise OptionError(f"{where}: no value given")
    if any(not v.strip() for v in out):
        raise OptionError(f"{where}: an empty value between commas")
    return [v.strip() for v in out]


class Setting(NamedTuple):
    path: str
    values: tuple[Any, ...]


def parse_set(text: str) -> Setting:
    """``dotted.path=v1,v2,...``; each value is read as YAML (numbers, lists, strings), with the guards of
    a scenario file's YAML (decimal numbers, no alias expansion beyond a file's size)."""
    import yaml

    from .scenario import yaml_load

    path, sep, values = text.partition("=")
    if not sep or not path.strip():
        raise OptionError(f"--set {text!r}: write FIELD=V1,V2,... e.g. noise.measurement.std=0.1,0.2")
    try:
        parsed = tuple(yaml_load(v) for v in split_values(values, f"--set {text!r}"))
    except yaml.YAMLError as e:
        problem = getattr(e, "problem", None) or str(e).splitlines()[0]
        raise OptionError(f"--set {text!r}: a value is not valid YAML ({problem})") from None
    return Setting(path.strip(), parsed)


def single_values(texts: list[str] | None) -> dict[str, Any]:
    """``--set path=value`` of run, replay and validate: the sweep's syntax, one value each, each field once."""
    changes: dict[str, Any] = {}
    for text in texts or []:
        path, values = parse_set(text)
        if len(values) != 1:
            raise OptionError(f"--set {text!r}: give one value (a list of values is a sweep: rfnoc sweep --set)")
        if path in changes:
            raise OptionError(
                f"--set {path} is given twice ({changes[path]!r} and {values[0]!r}): give each field once"
            )
        changes[path] = values[0]
    return changes


def compile_engine(kernels: Iterable[tuple[str, str]] = (("ekf", "quartic"),), for_replay: bool = False) -> None:
    """Compile the engine's closed loop (``for_replay``: its replay kernel) for these (estimator kind,
    sensing model) pairs now, saying so and how long it took, if they are not in the cache yet (cached
    ones load on first use)."""
    from . import engine

    for kind, model in sorted(set(kernels)):
        if kind in engine.KINDS and model in engine.SENSING_MODELS and engine.needs_compile(kind, for_replay, model):
            where = engine.kernel_cache_dir() or "rfnoc/engine"
            what = "replay of the" if for_replay else "engine for the"
            name = kind.upper() if len(kind) <= 3 else kind.replace("_", " ")  # EKF, UKF, PF; dead reckoning
            radio = " with the log-distance radio" if model == "log_distance" else ""
            err.print(f"compiling the {what} {name}{radio} once (cached in {where}) ...", highlight=False)
            start = time.perf_counter()
            try:
                engine.warm_up(kind, for_replay, model)
            except Exception:  # a Ctrl-C inside numba's compiler can come out as its own error ("no compiled object")
                if _SIGNALLED["terminate"]:
                    raise Terminated from None
                if _SIGNALLED["interrupt"]:
                    raise KeyboardInterrupt from None
                raise
            err.print(f"compiled in {time.perf_counter() - start:.0f} s", highlight=False)


def _section(scenario: Any, name: str) -> dict[str, Any]:
    """A section of a logged scenario's JSON ({} where there is none, or the log is not what it should be)."""
    got = scenario.get(name, {}) if isinstance(scenario, dict) else {}
    return got if isinstance(got, dict) else {}


def input_file(path: Path) -> None:
    """Refuse (exit 2) an input that is not a file that can be read, saying which of the reasons it is."""
    try:
        st = path.stat()
    except FileNotFoundError:
        fail(f"{path}: no such file" + (" (a symlink to nothing)" if path.is_symlink() else ""))
    except OSError as e:  # a symlink loop, a permission
        fail(f"{path}: cannot be read: {e.strerror or e}")
    if stat.S_ISDIR(st.st_mode):
        fail(f"{path}: is a directory, not a file")


def _oserror(e: OSError) -> str:
    return f"{e.strerror or e}{f': {e.filename}' if e.filename else ''}"


def summary_table(result: RunResult) -> Table:
    from .core.metrics import METRICS, UNITS

    name = result.path.name if result.path else result.scenario.name
    title = f"{name}  (status: {result.status}{': ' + result.reason if result.reason else ''})"
    table = Table(title=title)
    table.add_column("metric")
    table.add_column("value", justify="right")
    table.add_column("unit")
    for name in METRICS:
        table.add_row(name, f"{result.metrics[name]:.4g}", UNITS[name])
    return table


@command("run")
def run_command(
    scenario: Annotated[Path, typer.Argument(help="scenario YAML file")],
    seed: Annotated[
        int | None, typer.Option(min=0, help="seed of the run's random stream \\[default: the scenario's]")
    ] = None,
    out_dir: Annotated[Path, typer.Option("--out", help="directory for the log")] = Path("runs"),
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
    from . import api, budget
    from .core.riccati import RiccatiFailure
    from .experiment import prepare, write_failed_run
    from .log import LogExists
    from .scenario import ScenarioError, read_scenario

    try:
        base, text = read_scenario(scenario)
        changes = single_values(set_)
        sc = base.override(changes) if changes else base
        run_seed = sc.seed if seed is None else seed
        if not allow_large:
            budget.check(budget.run_estimate(sc.time.steps, sc.sensors.count(), sc.controller.solver, viz,
                                             sc.particles()))  # fmt: skip
        try:
            prepare(sc, cache=True)  # a path the wheels cannot follow is said before a first compile, not after
            compile_engine([(sc.estimator.kind, sc.sensing.model)])
            result = api.run(base, run_seed, rep, out_dir, overrides=changes or None, force=force, viz=viz,
                             scenario_file=(scenario.name, text))  # fmt: skip
        except RiccatiFailure as e:
            failed = write_failed_run(sc, run_seed, out_dir, "riccati", str(e), (scenario.name, text), force)
            fail(f"{scenario}: {e}; the log {failed.path} records it", code=1)
    except ScenarioError as e:
        if e.source is None:
            e = ScenarioError(e.message, str(scenario), e.field, e.line)
        fail(str(e))
    except OptionError as e:
        fail(str(e))
    except TooLarge as e:
        fail(f"{scenario}: {e}; {ALLOW_LARGE}")
    except KeyboardInterrupt as e:
        interrupted(e, "no log written")
    except LogExists as e:
        fail(f"{e}; pass --force to overwrite it")
    except OSError as e:
        fail(f"cannot write the log: {_oserror(e)}", code=1 if disk_full(e) else 2)
    out.print(str(result.path), highlight=False)
    out.print(summary_table(result))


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
    t, uR, uL or dx, dy, dtheta, rss_0 .. rss_<S-1>, optionally x, y, theta (see the README)."""
    from . import api
    from .experiment import ReplayError
    from .log import LogCorrupt, LogExists, is_log, read_run
    from .recordings import CsvError
    from .scenario import ScenarioError, read_scenario

    input_file(source)
    recording = not is_log(source)  # by its first bytes, whatever its name (.csv, .txt)
    if recording and scenario is None:
        fail(f"{source}: not an MCAP log, so a recording (CSV), which is replayed with a scenario's model and "
             "estimator: pass --scenario S.yaml")  # fmt: skip
    if not recording and (scenario is not None or sensitivity is not None or seed is not None):
        fail(f"{source}: a log is replayed with its own scenario (change it with --set); --scenario, --sensitivity "
             "and --seed are for recordings (.csv)")  # fmt: skip
    try:
        changes = single_values(set_)
        if recording:
            assert scenario is not None
            from .recordings import read_recording

            sc = read_scenario(scenario)[0].override(changes)
            # a bad file is refused before compiling
            read_recording(source, sc.model().robot, sc.sensors.count(), allow_large)
            compile_engine([(sc.estimator.kind, sc.sensing.model)], for_replay=True)
            result = api.replay(source, None, out_dir, force, scenario=sc, sensitivity=sensitivity, seed=seed,
                                allow_large=allow_large)  # fmt: skip
        else:
            logged = json.loads(read_run(source).metadata.get("rfnoc.scenario", {}).get("json", "{}"))
            kind = changes.get("estimator.kind", _section(logged, "estimator").get("kind", "ekf"))
            model = changes.get("sensing.model", _section(logged, "sensing").get("model", "quartic"))
            compile_engine([(str(kind), str(model))], for_replay=True)
            result = api.replay(source, changes, out_dir, force)
    except ScenarioError as e:
        fail(str(e) if e.source else f"{scenario}: {e}")
    except (OptionError, ReplayError, LogCorrupt, CsvError) as e:
        fail(str(e))
    except LogExists as e:
        fail(f"{e}; pass --force to overwrite it")
    except KeyboardInterrupt as e:
        interrupted(e, "no log written")
    except OSError as e:
        fail(f"cannot write the log: {_oserror(e)}", code=1 if disk_full(e) else 2)
    out.print(str(result.path), highlight=False)
    out.print(summary_table(result))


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
) -> None:
    """Write a run log as the CSV files of a real run (recording, measurements, sensors).

    LOG.recording.csv is rfnoc replay's input, LOG.measurements.csv and LOG.sensors.csv rfnoc calibrate's:
    to check both on a run whose model is known."""
    from . import api
    from .experiment import ReplayError
    from .log import LogCorrupt, LogExists

    input_file(log)
    try:
        paths = api.export(log, out_dir, force)
    except (ReplayError, LogCorrupt) as e:
        fail(str(e))
    except LogExists as e:
        fail(f"{e}; pass --force to overwrite it")
    except OSError as e:
        fail(f"cannot write the files: {_oserror(e)}", code=1 if disk_full(e) else 2)
    for p in paths:
        out.print(str(p), highlight=False)


@command("calibrate")
def calibrate_command(
    measurements: Annotated[
        Path, typer.Argument(help="CSV: x, y (receiver, m) and rss_<id> (dBm) or mw_<id> (mW); empty: not heard")
    ],
    sensors: Annotated[Path, typer.Option(help="CSV: id, x, y[, z] (z: height above the receiver's antenna, m)")],
    out_path: Annotated[
        Path | None, typer.Option("--out", help="write the sensing: block for a scenario to this YAML file")
    ] = None,
    model: Annotated[str, typer.Option(help="the fit --out writes: log_distance or quartic")] = "log_distance",
    ref_distance: Annotated[float, typer.Option(help="d0 of rss_at_ref, m")] = 1.0,
    offsets: Annotated[bool, typer.Option(help="also fit each sensor's calibration offset (dB)")] = False,
    quantization: Annotated[
        float | None, typer.Option(help="the readings' rounding step, dB (0: none) \\[default: detected]")
    ] = None,
    plot: Annotated[Path | None, typer.Option(help="write the goodness-of-fit figure into this directory")] = None,
    format_: Annotated[str, typer.Option("--format", help="table or json (to stdout)")] = "table",
    force: Annotated[bool, typer.Option(help="overwrite existing output files")] = False,
    allow_large: Annotated[bool, typer.Option(help="read CSV files larger than 256 MiB")] = False,
) -> None:
    """Fit the log-distance and the paper's quartic sensing models to RSS measurements.

    log_distance by maximum likelihood, its misses explained by packet loss and by censoring below the sensitivity;
    the quartic by least squares in mW. --out writes the sensing: block of a scenario."""
    from . import api
    from .calibration import MAX_QUANTIZATION
    from .recordings import CsvError

    if model not in ("log_distance", "quartic"):
        fail(f"--model must be log_distance or quartic, not {model!r}")
    if format_ not in ("table", "json"):
        fail(f"--format must be table or json, not {format_!r}")
    if not (math.isfinite(ref_distance) and ref_distance > 0):
        fail(f"--ref-distance must be a finite distance above 0 m, not {ref_distance:g}")
    if quantization is not None and not 0 <= quantization <= MAX_QUANTIZATION:
        fail(f"--quantization must be 0 (not rounded) or a step of at most {MAX_QUANTIZATION:g} dB, "
             f"not {quantization:g}")  # fmt: skip
    figure = None if plot is None else plot / f"{measurements.stem}-calibration.png"
    try:
        for target in (out_path, figure):
            if target is not None:
                destination(target, force)  # refused now, not after the fit
        cal = api.calibrate(measurements, sensors, ref_distance, quantization, offsets, allow_large=allow_large)
    except (FileExists, UnsafeTarget):
        raise  # library_errors says it
    except (CsvError, ValueError) as e:
        fail(str(e))
    if out_path is not None and model == "log_distance" and cal.log_distance is None:
        fail(f"{measurements}: {' '.join(cal.notes)}: --out can write the quartic's block: pass --model quartic")
    if format_ == "json":
        print(json.dumps(cal.to_json()))
    else:
        out.print(calibration_table(cal))
    listing = out if format_ == "table" else err
    try:
        if out_path is not None:
            listing.print(str(cal.write_block(out_path, model, force)), highlight=False)  # type: ignore[arg-type]
        if figure is not None:
            from . import figures

            listing.print(str(figures.save(figures.calibration_figure(cal), figure, force)), highlight=False)
    except ImportError as e:
        fail(str(e))
    except OSError as e:
        fail(f"cannot write the output: {_oserror(e)}", code=1 if disk_full(e) else 2)


def calibration_table(cal: Any) -> Table:
    f, q = cal.log_distance, cal.quartic
    unit = "" if cal.unit == "dBm" else f" (readings in {cal.unit})"
    t = Table(title=f"{cal.measurements.name}: {cal.heard:,} readings heard, {cal.missed:,} missed{unit}",
              caption="\n".join(f"note: {n}" for n in cal.notes) or None)  # fmt: skip
    for col in ("model", "parameters", "residual std", "misses"):
        t.add_column(col)
    if f is None:
        t.add_row("log_distance (MLE)", "not fitted (see the note)", "", "")
    else:
        se = f.stderr
        t.add_row(
            "log_distance (MLE)",
            f"rss_at_ref {f.rss_at_ref:.2f} ± {se['rss_at_ref']:.2f} dBm at {f.ref_distance:g} m, "
            f"exponent {f.exponent:.3f} ± {se['exponent']:.3f}, shadowing_std {f.shadowing_std:.2f} ± "
            f"{se['shadowing_std']:.2f} dB, sensitivity {f.sensitivity:.1f} dBm, packet_loss {f.packet_loss:.3f} ± "
            f"{se['packet_loss']:.3f}"
            + (f"; readings rounded to {f.quantization:g} dB" if f.quantization > 0 else "")
            + (
                ""
                if f.offsets is None
                else f"; sensor offsets fitted, std {statistics.pstdev(f.offsets):.2f} dB, "
                f"{min(f.offsets):+.1f} to {max(f.offsets):+.1f}"
            ),
            f"{f.residual_std:.2f} dB (heard); KS p {f.ks_pvalue:.2g}",
            f"{f.explains_misses}: {f.misses_censored:,.0f} censored, {f.misses_lost:,.0f} lost",
        )
    t.add_row(
        "quartic (least squares, mW)",
        f"peak {q.peak:.4g} mW, range {q.range:.2f} m",
        f"{q.residual_std:.3g} mW",
        f"hard edge: {q.heard_beyond:,} heard beyond the range, {q.missed_within:,} missed within",
    )
    return t


@command("sweep")
def sweep_command(
    scenario: Annotated[Path, typer.Argument(help="scenario YAML file")],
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
    if executor == "local" and workers != 1:
        from .executors import start_local_workers

        start_local_workers()  # the workers' start-up (2 s: numpy, numba, the kernel) overlaps the loading below
    from . import api
    from .scenario import ScenarioError, read_scenario
    from .sweeps import LOG_POLICIES, STREAMED, Axis, SweepError, SweepExists, check_axes
    from .sweeps.store import count_errors

    if seeds < 1:
        fail("--seeds must be at least 1")
    if chunk is not None and chunk < 1:
        fail("--chunk must be at least 1")
    if logs not in LOG_POLICIES:
        fail(f"--logs must be one of {', '.join(LOG_POLICIES)}, not {logs!r}")
    if executor not in ("local", "dask"):
        fail(f"--executor must be local or dask, not {executor!r}")
    signal.signal(signal.SIGTERM, _on_sigterm)  # a clean stop, like Ctrl-C
    progress = SweepProgress()
    try:
        sc, text = read_scenario(scenario)
        axes: list[Axis] = ([parse_range(range_)] if range_ is not None else []) + [
            Axis(*parse_set(t)) for t in set_ or []
        ]
        check_axes(axes)  # here too: a field given twice would be lost in the mapping below
        result = api.sweep(
            sc, {a.path: a.values for a in axes}, seeds, workers, out_dir, seed=sc.seed if seed is None else seed,
            logs=logs, resume=resume, executor=executor, scheduler=scheduler, chunk=chunk, viz=viz,
            allow_large=allow_large, progress=progress, scenario_text=text, compile_kernels=compile_engine,
        )  # fmt: skip
    except SweepExists as e:
        fail(f"{e}: pass --resume to continue it, or another --out")
    except (ScenarioError, SweepError, OptionError) as e:
        fail(str(e))
    except TooLarge as e:
        fail(f"this sweep is too large: {e}; {ALLOW_LARGE}")
    except DiskFull as e:
        where = (
            f"; every run finished before is kept in {progress.directory / 'results.csv'}; free space, then --resume"
        )
        fail(f"{e}{where if progress.started else ''}", code=1)
    except OSError as e:
        fail(f"cannot write the sweep directory: {_oserror(e)}")
    except KeyboardInterrupt as e:
        progress.stop()
        if not progress.started:
            interrupted(e, "before any run started")
        interrupted(e, f"{progress.finished} finished runs kept in {progress.directory}; continue with --resume")
    except RuntimeError as e:
        fail(str(e), code=1)
    finally:
        progress.stop()
    out.print(str(result.directory / "results.csv"), highlight=False)
    n_points = math.prod(len(a.values) for a in result.definition.axes)
    if n_points > STREAMED:  # a table of every point would not be read: it is a file
        out.print(f"{n_points:,} grid points: their statistics are in {result.directory / 'aggregate.csv'}")
    else:
        out.print(aggregate_table(result))
    runs, errors, first = count_errors(result.directory / "results.csv")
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


SHORT = {"E_desired": "E_des", "E_nominal": "E_nom", "rmse_position": "RMSE_pos", "visible_mean": "heard",
         "blind_fraction": "blind", "nees_mean": "NEES", "nees_in_band": "NEES in band",
         "nis_mean": "NIS/dof", "nis_in_band": "NIS in band"}  # fmt: skip


def aggregate_table(result: Any) -> Table:
    from rich import box

    from .stats import AGGREGATED

    axes, agg = result.axes, result.aggregate()
    table = Table(
        title=f"per grid point: mean ± 95 % CI over ok runs ({result.definition.seeds} seeds)",
        box=box.SIMPLE_HEAD, pad_edge=False, caption=", ".join(f"{v}: {k}" for k, v in SHORT.items()),
    )  # fmt: skip
    for name in [*(a.split(".")[-1] for a in axes), "runs", "failed", *(SHORT[m] for m in AGGREGATED)]:
        table.add_column(name, justify="right", no_wrap=True)
    for a in agg:
        cells = [str(a[p]) for p in axes] + [str(a["runs"]), f"{a['failed']:.0%}"]
        cells += [f"{a[m]:.3g}±{a[m + '_ci95']:.1g}" for m in AGGREGATED]
        table.add_row(*cells)
    return table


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
    from . import report as rep

    if format_ not in ("table", "json", "csv"):
        fail(f"--format must be table, json or csv, not {format_!r}")
    if tolerance < 1.0:
        fail("--tolerance must be at least 1 (a multiple of the best median E_nominal)")
    against = None if baseline is None else baseline_of(baseline)
    try:
        logs, sweeps = rep.classify(paths)
        if against is not None and not sweeps:
            fail("--baseline compares the settings of a sweep: give a sweep directory")
        runs = [rep.run_report(p) for p in logs]
        sweep_reports = [rep.sweep_report(p, tolerance, against, metric) for p in sweeps]
    except (rep.ReportError, OSError, ValueError, KeyError) as e:
        fail(str(e) if isinstance(e, rep.ReportError) else f"cannot read the report's input: {e}")
    for sr in sweep_reports:
        if not sr.complete:
            state = f"still running ({sr.running})" if sr.running else "stopped before it finished"
            hint = "its numbers will change as runs finish" if sr.running else "rfnoc sweep --resume completes it"
            err.print(f"[yellow]warning:[/] {escape(str(sr.path))}: the sweep is incomplete, {state}: "
                      f"{sr.progress()}; {hint}", highlight=False)  # fmt: skip
        if sr.torn:
            err.print(f"[yellow]warning:[/] {sr.path / 'results.csv'}: its last line was cut short (a sweep killed "
                      "mid-write?) and is left out; --resume runs it again", highlight=False)  # fmt: skip
    from .provenance import differences

    differ = differences([r.provenance for r in runs] + [s.provenance for s in sweep_reports])
    if differ:
        what = "; ".join(f"{k}: {' vs '.join(v)}" for k, v in differ.items())
        err.print(f"[yellow]warning:[/] the compared results were made by different software ({what}): numbers may "
                  "differ for that reason alone", highlight=False)  # fmt: skip
    for r in runs:
        for k, (recorded, again) in r.disagreements.items():
            err.print(f"[yellow]warning:[/] {r.path}: {k} is {recorded} in the summary record, "
                      f"{again} from the messages", highlight=False)  # fmt: skip
    if format_ == "json":
        print(json.dumps({"runs": [r.to_json() for r in runs], "sweeps": [s.to_json() for s in sweep_reports]}))
    elif format_ == "csv":
        if runs and sweep_reports:
            fail("--format csv takes run logs or sweeps, not both at once")
        print(report_csv(runs, sweep_reports), end="")
    else:
        if runs:
            for table in run_tables(runs, compare):
                out.print(table)
        for sr in sweep_reports:
            for table in sweep_tables(sr):
                out.print(table)
            if sr.paired is not None:
                out.print(paired_table(sr))
    if plot is not None or animate is not None:
        # the files written are listed on stderr when stdout carries json or csv
        write_figures(runs, sweep_reports, plot, animate, frame_every, force, out if format_ == "table" else err)


def run_tables(runs: list[Any], compare: bool) -> list[Table]:
    from .core.metrics import METRICS

    if not compare:
        tables = []
        for r in runs:
            t = Table(title=f"{r.path}  (status: {r.status})")
            t.add_column("")
            t.add_column("value", justify="right")
            for k, v in r.parameters.items():
                t.add_row(k, str(v), style="dim")
            for k in METRICS:
                t.add_row(k, f"{r.metrics[k]:.4g}")
            tables.append(t)
        return tables
    t = Table(title="runs compared (rows that differ in bold)")
    t.add_column("")
    for r in runs:
        t.add_column(r.path.name, justify="right")
    for k in runs[0].parameters:
        cells = [str(r.parameters.get(k)) for r in runs]
        t.add_row(k, *cells, style="bold yellow" if len(set(cells)) > 1 else "dim")
    for k in METRICS:
        values = [r.metrics[k] for r in runs]
        differ = max(values) - min(values) > 1e-9 * max(1.0, max(abs(v) for v in values))
        t.add_row(k, *(f"{v:.4g}" for v in values), style="bold" if differ else None)
    return [t]


def sweep_tables(sr: Any) -> list[Table]:
    """A sweep report as two tables, tracking and estimation, one row per grid point each."""
    axes = sr.axes
    bound = bool(sr.timelines)
    keys = [a.split(".")[-1] for a in axes]
    ci = lambda p, m: f"{p[m]:.3g}±{p[m + '_ci95']:.1g}"  # noqa: E731
    track = Table(title=f"{sr.path}: tracking, mean ± 95 % CI over ok runs ({sr.seeds} seeds per point)")
    est = Table(title=f"{sr.path}: estimation, mean ± 95 % CI over ok runs")
    for name in [*keys, "runs", "failed", "diverged", "E_nom median", "E_nom", "E_des", "blind"]:
        track.add_column(name, justify="right", no_wrap=True)
    for name in [*keys, "RMSE median", "RMSE_pos", *(["PCRB"] if bound else []), "NEES", "NEES in band",
                 *(["NEES avg in band"] if bound else []), "NIS/dof", "NIS in band"]:  # fmt: skip
        est.add_column(name, justify="right", no_wrap=True)
    for p in sr.points:
        coords = [str(p[a]) for a in axes]
        track.add_row(
            *coords,
            str(p["runs"]),
            f"{p['failed']:.0%}",
            f"{p['diverged']:.0%}",
            f"{p['E_nominal_median']:.3g}",
            ci(p, "E_nominal"),
            ci(p, "E_desired"),
            ci(p, "blind_fraction"),
        )
        cells = [*coords, f"{p['rmse_position_median']:.3g}", ci(p, "rmse_position")]
        cells += [f"{p.get('pcrb_position', float('nan')):.3g}"] if bound else []
        cells += [ci(p, "nees_mean"), ci(p, "nees_in_band")]
        cells += [f"{p.get('nees_avg_in_band', float('nan')):.0%}"] if bound else []
        cells += [ci(p, "nis_mean"), ci(p, "nis_in_band")]
        est.add_row(*cells)
    captions = []
    for c in sr.critical:
        where = ", ".join(
            f"{k}={v}" for k, v in c.items() if k not in ("critical_range", "interval", "best_median_E_nominal")
        )
        lo, hi = c["interval"]
        g = lambda v: f"{v:.3g}"  # noqa: E731
        span = (
            "none on the grid"
            if hi is None
            else (f"in ({g(lo)}, {g(hi)}] m" if lo is not None else f"at or below {g(hi)} m")
        )
        best = c["best_median_E_nominal"]
        rule = f"median E_nominal within {sr.tolerance:g}x the best, {best:.3g}"
        emergent = (
            ""
            if "sensing.range" in sr.axes
            else "; the range of a log-distance radio: where half the packets are heard"
        )
        captions.append(f"critical range{' (' + where + ')' if where else ''}: {span} ({rule}{emergent})")
    if sr.provenance:
        from .provenance import made_by

        captions.append(f"made by {made_by(sr.provenance)}")
    track.caption = "\n".join(captions) or None
    est.caption = (
        "NEES: e' P^-1 e (3 when consistent); NIS/dof: 1 when consistent; in band: share of samples inside the "
        "95 % chi-square band" + ("; NEES avg in band: share of samples whose run-averaged NEES is inside its band; "
        "PCRB: the posterior Cramér-Rao bound from the readings alone (time RMS, over the runs' truths): an "
        "estimator that uses the heard set can beat it" if bound else "")
    )  # fmt: skip
    return [track, est]


def baseline_of(text: str) -> tuple[str, Any]:
    """``--baseline FIELD=VALUE``, the value read as YAML (as in --set)."""
    import yaml

    from .scenario import yaml_load

    field, sep, value = text.partition("=")
    if not sep or not field.strip() or not value.strip():
        fail(f"--baseline {text!r}: write FIELD=VALUE, e.g. controller.feedback=estimate")
    try:
        return field.strip(), yaml_load(value.strip())
    except yaml.YAMLError as e:
        fail(f"--baseline {text!r}: the value is not valid YAML ({str(e).splitlines()[0]})")


def paired_table(sr: Any) -> Table:
    """The paired comparisons with the baseline, one row per compared setting and point of the other axes."""
    field, value = sr.baseline
    others = [a for a in sr.axes if a != field]
    t = Table(title=f"{sr.path}: {sr.metric}, each {field} against {field}={value}, paired by repetition")
    for name in [*(a.split(".")[-1] for a in others), field.split(".")[-1], "pairs", "failed", "failed p",
                 "baseline", "setting", "difference (95 % CI)", "narrower", "median ratio (95 % CI)",
                 "Wilcoxon p"]:  # fmt: skip
        t.add_column(name, justify="right", no_wrap=True)
    for e in sr.paired:
        c = e["comparison"]
        left = f" ({c.pairs - c.compared} left out)" if c.compared < c.pairs else ""
        t.add_row(
            *(str(e[a]) for a in others), str(e[field]), f"{c.compared}{left}",
            f"{c.failed_baseline} / {c.failed_setting}", f"{c.failure_p:.2g}", f"{c.baseline_mean:.4g}",
            f"{c.setting_mean:.4g}", f"{c.difference:+.4g} [{c.ci[0]:+.3g}, {c.ci[1]:+.3g}]", f"{c.narrowing:.3g}x",
            f"{c.median_ratio:.3g} [{c.median_ratio_ci[0]:.3g}, {c.median_ratio_ci[1]:.3g}]", f"{c.wilcoxon_p:.2g}",
        )  # fmt: skip
    t.caption = (
        f"means over every run with a finite {sr.metric} (a diverged run keeps its error; failed: runs not ok, "
        "baseline / setting, with McNemar's exact p); difference: setting - baseline, t interval of the paired "
        "differences; narrower: how many times narrower than the unpaired (Welch) interval; median ratio: "
        "setting / baseline, paired percentile bootstrap; Wilcoxon: signed-rank test of the differences"
    )
    return t


def report_csv(runs: list[Any], sweeps: list[Any]) -> str:
    import csv
    import io

    from .core.metrics import METRICS

    buf = io.StringIO()
    if runs:
        fields = ["path", "status", *runs[0].parameters, *METRICS]
        w = csv.DictWriter(buf, fields, lineterminator="\n")
        w.writeheader()
        for r in runs:
            w.writerow({"path": str(r.path), "status": r.status, **r.parameters, **r.metrics})
    elif sweeps and sweeps[0].paired is not None:  # --baseline: the comparisons
        rows = [{"sweep": str(s.path), **r} for s in sweeps for r in s.paired_rows()]
        w = csv.DictWriter(buf, list(rows[0]) if rows else ["sweep"], lineterminator="\n")
        w.writeheader()
        w.writerows(rows)
    elif sweeps:
        rows = [{"sweep": str(s.path), **p} for s in sweeps for p in s.points]
        w = csv.DictWriter(buf, list(rows[0]), lineterminator="\n")
        w.writeheader()
        w.writerows(rows)
    return buf.getvalue()


def write_figures(
    runs: list[Any],
    sweeps: list[Any],
    plot: Path | None,
    animate: Path | None,
    frame_every: float,
    force: bool,
    listing: Console,
) -> None:
    try:
        from . import figures
    except ImportError as e:
        fail(str(e))
    from .log import read_run

    targets = [plot / f"{r.path.stem}-{kind}.png" for r in runs for kind in ("fig2", "estimation")] if plot else []
    kinds = ("sweep", "bound", "consistency")
    targets += [plot / f"{s.path.name}-{kind}.png" for s in sweeps for kind in kinds] if plot else []
    targets += [plot / f"{s.path.name}-paired.png" for s in sweeps if s.paired is not None] if plot else []
    taken = []
    for t in [*targets, *([animate] if animate else [])]:
        try:
            destination(t, force)  # a target that is not a regular file: library_errors says it
        except FileExists:
            taken.append(t)
    if taken:
        fail(f"{taken[0]} exists{f' (and {len(taken) - 1} more)' if len(taken) > 1 else ''}; pass --force to overwrite")
    if plot is not None:
        plot.mkdir(parents=True, exist_ok=True)

        def save(fig: Any, name: str) -> None:
            listing.print(str(figures.save(fig, plot / name, force)), highlight=False)

        for r in runs:
            log = read_run(r.path)
            save(figures.run_figure(log), f"{r.path.stem}-fig2.png")
            save(figures.estimation_figure(log), f"{r.path.stem}-estimation.png")
        for s in sweeps:
            save(figures.sweep_figure(s), f"{s.path.name}-sweep.png")
            if s.timelines:
                save(figures.bound_figure(s), f"{s.path.name}-bound.png")
                save(figures.consistency_figure(s), f"{s.path.name}-consistency.png")
            if s.paired is not None:
                save(figures.paired_figure(s), f"{s.path.name}-paired.png")
    if animate is not None:
        if len(runs) != 1:
            fail(f"--animate replays one run log; {len(runs)} were given")
        if animate.suffix.lower() != ".gif":
            fail(f"--animate writes a GIF: name the file .gif, not {animate.name!r}")
        if frame_every <= 0:
            fail("--frame-every must be positive")
        frames = figures.animate(read_run(runs[0].path), animate, seconds_per_frame=frame_every, force=force)
        listing.print(f"{animate} ({frames} frames)", highlight=False)


@command("recover")
def recover_command(
    part: Annotated[Path, typer.Argument(help="a log cut short, e.g. runs/NAME-seedN.mcap.1a2b3c4d.part")],
    out_path: Annotated[
        Path | None, typer.Option("--out", help="\\[default: NAME-seedN.recovered.mcap beside it]")
    ] = None,
    force: Annotated[bool, typer.Option(help="overwrite an existing output file")] = False,
) -> None:
    """Salvage the complete samples of a log that a crash cut short into a readable log."""
    from . import __version__
    from .log import LogExists, part_stem, recover

    input_file(part)
    target = out_path or part.with_name(f"{part_stem(part)}.recovered.mcap")
    try:
        kept, last, stopped = recover(part, target, __version__, force)
    except ValueError as e:
        fail(str(e))
    except LogExists as e:
        fail(f"{e}; pass --force to overwrite it")
    except OSError as e:
        fail(f"cannot recover {part} into {target}: {e.strerror or e}")
    upto = f" (up to t = {last:.10g} s)" if kept else ""
    out.print(f"{target}: {kept} complete samples recovered{upto}", highlight=False)
    if stopped:
        err.print(f"[yellow]warning:[/] salvage stopped{upto.replace(' (up to', ' after').rstrip(')')}: {stopped}",
                  highlight=False)  # fmt: skip


@command("validate")
def validate_command(
    scenario: Annotated[Path, typer.Argument(help="scenario YAML file")],
    set_: Annotated[
        list[str] | None, typer.Option("--set", help="change a field: dotted.path=value (repeatable)")
    ] = None,
) -> None:
    """Check SCENARIO (schema, wheel limits, Riccati) and print it resolved, every default filled in."""
    from . import budget
    from .core.riccati import RiccatiFailure
    from .experiment import prepare
    from .scenario import ScenarioError, read_scenario

    too_large = None
    try:
        sc = read_scenario(scenario)[0]
        changes = single_values(set_)
        if changes:
            sc = sc.override(changes)
        try:
            budget.check(budget.run_estimate(sc.time.steps, sc.sensors.count(), sc.controller.solver, False,
                                             sc.particles()))  # fmt: skip
        except TooLarge as e:
            too_large = e  # the wheel limits and the Riccati solve would take as long: not tried
        if too_large is None:
            prepare(sc)
    except ScenarioError as e:
        fail(str(e) if e.source else f"{scenario}: {e}")
    except OptionError as e:
        fail(str(e))
    except RiccatiFailure as e:
        fail(f"{scenario}: valid, but the Riccati solve fails: {e}", code=1)
    print(sc.to_yaml(), end="")
    if too_large is not None:
        err.print(f"[yellow]warning:[/] {scenario}: the schema holds, but {too_large}: the wheel limits and the "
                  f"Riccati solve were not checked, and rfnoc run refuses it unless given --allow-large",
                  highlight=False)  # fmt: skip
    err.print(f"{scenario}: valid", highlight=False)


@command("schema")
def schema_command() -> None:
    """Print the scenario file's JSON Schema (for editor completion and validation)."""
    from .scenario import Scenario

    print(json.dumps(Scenario.model_json_schema(), indent=2))


def main() -> None:
    signal.signal(signal.SIGINT, _on_sigint)
    signal.signal(signal.SIGTERM, _on_sigterm)  # every command stops as on Ctrl-C: part files removed, one line
    sys.unraisablehook = _unraisable
    try:
        app()  # usage errors, Exit and Abort are handled by typer; anything else comes here
    except KeyboardInterrupt as e:
        terminated = isinstance(e, Terminated)
        err.print("terminated" if terminated else "interrupted")
        sys.exit(143 if terminated else 130)
    except SystemExit as e:  # typer turns a Ctrl-C it catches into a silent exit 130: say it
        if e.code == 130 and not _SIGNALLED["said"]:
            err.print("interrupted")
        if e.code == 1 and type(sys.stdout).__name__ == "PacifyFlushWrapper":
            sys.exit(0)  # click met a closed pipe (rfnoc report ... | head): the reader had enough, a clean exit
        raise
    except Exception as e:
        if DEBUG:
            raise
        if _SIGNALLED["terminate"] or _SIGNALLED["interrupt"]:  # e.g. an import cut short by Ctrl-C: ImportError
            err.print("terminated" if _SIGNALLED["terminate"] else "interrupted")
            sys.exit(143 if _SIGNALLED["terminate"] else 130)
        if isinstance(e, OSError):
            full = "no space left on the device: " if disk_full(e) else ""
            err.print(f"[bold red]error:[/] {full}{escape(_oserror(e))}",
                      highlight=False)  # fmt: skip
            sys.exit(1)
        err.print(f"[bold red]internal error:[/] {type(e).__name__}: {escape(str(e))} (run with --debug for the "
                  "traceback)", highlight=False)  # fmt: skip
        sys.exit(1)
