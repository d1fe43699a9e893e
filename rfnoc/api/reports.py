"""Reading results back: reports of run logs and sweeps, their figures, and calibration from
measurements."""

from __future__ import annotations

import csv
import io
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .. import checks
from ..errors import FileExists, ReportError
from ..files import destination

if TYPE_CHECKING:
    from ..calibration import Calibration
    from ..report import RunReport, SweepReport


@dataclass(frozen=True)
class Report:
    """Run logs and sweeps, their metrics recomputed from what they hold, and what a reader should
    be warned of (an incomplete sweep, a torn last line, results of different software)."""

    runs: list[RunReport]
    sweeps: list[SweepReport]
    warnings: list[str] = field(default_factory=list)

    def to_json(self) -> dict[str, Any]:
        return {"runs": [r.to_json() for r in self.runs], "sweeps": [s.to_json() for s in self.sweeps]}

    def to_csv(self) -> str:
        """Runs: one row each (parameters and metrics); sweeps: one row per grid point, or with a
        baseline one per comparison."""
        from ..core.metrics import METRICS

        if self.runs and self.sweeps:
            raise ReportError("a CSV report takes run logs or sweeps, not both at once")
        buf = io.StringIO()
        rows: list[dict[str, Any]] = []
        if self.runs:
            fields = ["path", "status", *self.runs[0].parameters, *METRICS]
            rows = [{"path": str(r.path), "status": r.status, **r.parameters, **r.metrics} for r in self.runs]
        elif self.sweeps and self.sweeps[0].paired is not None:  # a baseline: the comparisons
            rows = [{"sweep": str(s.path), **r} for s in self.sweeps for r in s.paired_rows()]
            fields = list(rows[0]) if rows else ["sweep"]
        elif self.sweeps:
            rows = [{"sweep": str(s.path), **p} for s in self.sweeps for p in s.points]
            fields = list(rows[0])
        else:
            return ""
        w = csv.DictWriter(buf, fields, lineterminator="\n")
        w.writeheader()
        w.writerows(rows)
        return buf.getvalue()


def report(
    paths: Sequence[str | Path], tolerance: float = 2.0, baseline: tuple[str, Any] | None = None,
    metric: str = "E_nominal",
) -> Report:  # fmt: skip
    """A report of run logs, directories of logs and sweep directories: each run's metrics recomputed
    from its messages; each sweep's statistics per grid point, its critical range (median E_nominal
    within ``tolerance`` x the best) and, with ``baseline`` (field, value), every other value of
    that axis compared with it run by run on ``metric``."""
    from .. import report as rep
    from ..provenance import differences

    if not tolerance >= 1.0:
        raise ReportError("the tolerance must be at least 1 (a multiple of the best median E_nominal)")
    try:
        logs, sweeps = rep.classify([checks.path(p, "paths") for p in paths])
        if baseline is not None and not sweeps:
            raise ReportError("a baseline compares the settings of a sweep: give a sweep directory")
        runs = [rep.run_report(p) for p in logs]
        sweep_reports = [rep.sweep_report(p, tolerance, baseline, metric) for p in sweeps]
    except (OSError, ValueError, KeyError) as e:
        if isinstance(e, ReportError):
            raise
        raise ReportError(f"cannot read the report's input: {e}") from None
    warnings = []
    for sr in sweep_reports:
        if not sr.complete:
            state = f"still running ({sr.running})" if sr.running else "stopped before it finished"
            hint = "its numbers will change as runs finish" if sr.running else "rfnoc sweep --resume completes it"
            warnings.append(f"{sr.path}: the sweep is incomplete, {state}: {sr.progress()}; {hint}")
        if sr.torn:
            warnings.append(f"{sr.path / 'results.csv'}: its last line was cut short (a sweep killed mid-write?) "
                            "and is left out; --resume runs it again")  # fmt: skip
    differ = differences([r.provenance for r in runs] + [s.provenance for s in sweep_reports])
    if differ:
        what = "; ".join(f"{k}: {' vs '.join(v)}" for k, v in differ.items())
        warnings.append(f"the compared results were made by different software ({what}): numbers may differ for "
                        "that reason alone")  # fmt: skip
    for r in runs:
        for k, (recorded, again) in r.disagreements.items():
            warnings.append(f"{r.path}: {k} is {recorded} in the summary record, {again} from the messages")
    return Report(runs, sweep_reports, warnings)


def check_figures() -> None:
    """Refuse now, before any work, figures that cannot be drawn: ImportError saying what to install."""
    import importlib.util

    if importlib.util.find_spec("matplotlib") is None:
        raise ImportError("figures need matplotlib: pip install 'rfnoc[plot]'")


def check_targets(paths: Sequence[str | Path | None], force: bool = False) -> None:
    """Refuse now, before any work, a target that exists (without ``force``: FileExists naming the
    first and how many more) or that is not a regular file (UnsafeTarget)."""
    taken = []
    for target in paths:
        if target is not None:
            try:
                destination(Path(target), force)
            except FileExists:
                taken.append(target)
    if taken:
        raise FileExists(f"{taken[0]} exists{f' (and {len(taken) - 1} more)' if len(taken) > 1 else ''}")


def write_figures(
    result: Report, directory: str | Path | None = None, animate: str | Path | None = None,
    frame_every: float = 1.0, force: bool = False,
) -> list[str]:  # fmt: skip
    """The report's figures as PNG files in ``directory`` (per run: the paper's fig. 2 and the
    estimation; per sweep: tracking against the range, and with the PCRB the bound and consistency,
    with a baseline the paired comparisons), and with ``animate`` one run replayed into a GIF.
    Every target is checked before any is drawn; returns what was written."""
    from .. import figures
    from ..log import read_run

    plot = checks.optional_path(directory, "directory")
    gif = checks.optional_path(animate, "animate")
    drawn: list[tuple[str, Any]] = []  # (file name, figure maker), in the order they are listed
    for r in result.runs:
        drawn.append((f"{r.path.stem}-fig2.png", lambda r=r: figures.run_figure(read_run(r.path))))
        drawn.append((f"{r.path.stem}-estimation.png", lambda r=r: figures.estimation_figure(read_run(r.path))))
    for s in result.sweeps:
        drawn.append((f"{s.path.name}-sweep.png", lambda s=s: figures.sweep_figure(s)))
        if s.timelines:
            drawn += [(f"{s.path.name}-bound.png", lambda s=s: figures.bound_figure(s)),
                      (f"{s.path.name}-consistency.png", lambda s=s: figures.consistency_figure(s))]  # fmt: skip
        if s.paired is not None:
            drawn.append((f"{s.path.name}-paired.png", lambda s=s: figures.paired_figure(s)))
    targets = [plot / name for name, _ in drawn] if plot is not None else []
    check_targets([*targets, gif], force)
    if gif is not None:
        if len(result.runs) != 1:
            raise ReportError(f"an animation replays one run log; {len(result.runs)} were given")
        if gif.suffix.lower() != ".gif":
            raise ReportError(f"an animation is a GIF: name the file .gif, not {gif.name!r}")
        if not frame_every > 0:
            raise ReportError("the simulated seconds between animation frames must be positive")
    written = []
    if plot is not None:
        plot.mkdir(parents=True, exist_ok=True)
        for target, (_, make) in zip(targets, drawn, strict=True):
            written.append(str(figures.save(make(), target, force)))
    if gif is not None:
        frames = figures.animate(read_run(result.runs[0].path), gif, seconds_per_frame=frame_every, force=force)
        written.append(f"{gif} ({frames} frames)")
    return written


def calibrate(
    measurements: str | Path, sensors: str | Path, ref_distance: float = 1.0, quantization: float | None = None,
    offsets: bool = False, *, allow_large: bool = False,
) -> Calibration:  # fmt: skip
    """Fit the log-distance and the quartic sensing models to RSS measurements (CSV files, see
    :mod:`rfnoc.recordings`), the readings' rounding ``quantization`` dB (default: detected), with
    ``offsets`` each sensor's calibration offset too: :class:`rfnoc.calibration.Calibration`
    (``write_block`` writes the ``sensing:`` block of a scenario). ``allow_large`` reads files beyond
    the 256 MiB cap."""
    from ..calibration import calibrate as fit

    m, s = checks.path(measurements, "measurements"), checks.path(sensors, "sensors")
    d0, q = checks.number(ref_distance, "ref_distance"), checks.optional_number(quantization, "quantization")
    return fit(m, s, d0, q, checks.flag(offsets, "offsets"), checks.flag(allow_large, "allow_large"))


def calibration_figure(cal: Calibration, path: str | Path, force: bool = False) -> Path:
    """The goodness-of-fit figure of a calibration, as a PNG file."""
    from .. import figures

    return figures.save(figures.calibration_figure(cal), checks.path(path, "path"), checks.flag(force, "force"))
