"""Figures of runs, sweeps and calibrations (matplotlib, the ``plot`` extra).

By subject: :mod:`.run` (the paper's Fig. 2), :mod:`.estimation` (estimate error, RMSE against the
PCRB, consistency), :mod:`.sweep` (tracking against the range, paired comparisons),
:mod:`.calibration`, :mod:`.layout` (bound maps and designed layouts),
:mod:`.animation`. Those take data (a :class:`~rfnoc.log.RunLog`, a
:class:`~rfnoc.report.SweepReport`, a :class:`~rfnoc.calibration.Calibration`) and return Figures;
the functions here, their front, also take what the API hands out (a RunResult written to a log, a
Sweep, their paths) and read it. Figures are made without pyplot, so importing this package leaves
the user's backend and pyplot's figure list alone (a notebook shows a returned Figure inline all
the same).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

try:
    from matplotlib.figure import Figure
except ImportError as e:  # pragma: no cover - exercised only without the extra
    raise ImportError("figures need matplotlib: pip install 'rfnoc[plot]'") from e

from ..files import atomic_path
from ..log import RunLog, read_run
from ..report import SweepReport, sweep_report
from . import animation, calibration, estimation, layout, run, sweep
from .common import DPI

RunLike = Any  # a RunLog, a RunResult with a log, or the path of a run log
SweepLike = Any  # a SweepReport, a Sweep, or the path of a sweep directory


def as_log(x: RunLike) -> RunLog:
    """A run log from what the API hands out: a log's path, a RunResult written to a log, a RunLog."""
    if isinstance(x, RunLog):
        return x
    if isinstance(x, (str, Path)):
        return read_run(x)
    path: str | Path | None = getattr(x, "path", None)
    if path is None:
        raise ValueError("this run wrote no log: run it with out=... to draw it (the figures read the log)")
    return read_run(path)


def as_report(x: SweepLike) -> SweepReport:
    """A sweep report from a SweepReport, a Sweep or a sweep directory's path."""
    if isinstance(x, SweepReport):
        return x
    return sweep_report(Path(x.directory if hasattr(x, "directory") else x))


def run_figure(log: RunLike, snapshot_times: Sequence[float] | None = None) -> Figure:
    """The paper's Fig. 2 (:func:`.run.run_figure`)."""
    return run.run_figure(as_log(log), snapshot_times)


def estimation_figure(log: RunLike) -> Figure:
    """Sensors heard, and the estimate's error with its 2σ band (:func:`.estimation.estimation_figure`)."""
    return estimation.estimation_figure(as_log(log))


def sweep_figure(report: SweepLike) -> Figure:
    """Tracking against the sensing range (:func:`.sweep.sweep_figure`)."""
    return sweep.sweep_figure(as_report(report))


def paired_figure(report: SweepLike) -> Figure:
    """The baseline comparisons (:func:`.sweep.paired_figure`)."""
    return sweep.paired_figure(as_report(report))


def bound_figure(report: SweepLike) -> Figure:
    """Median RMSE and the PCRB against the range (:func:`.estimation.bound_figure`)."""
    return estimation.bound_figure(as_report(report))


def consistency_figure(report: SweepLike) -> Figure:
    """RMSE, PCRB, NEES and NIS over time per grid point (:func:`.estimation.consistency_figure`)."""
    return estimation.consistency_figure(as_report(report))


def calibration_figure(cal: Any) -> Figure:
    """How the fits of a calibration match its data (:func:`.calibration.calibration_figure`)."""
    return calibration.calibration_figure(cal)


def map_figure(field_map: Any) -> Figure:
    """The bound maps of a :class:`~rfnoc.layouts.FieldMap` (:func:`.layout.map_figure`)."""
    return layout.map_figure(field_map)


def design_figure(designed: Any, field_map: Any) -> Figure:
    """A :class:`~rfnoc.layouts.Layout` on its bound map (:func:`.layout.design_figure`)."""
    return layout.design_figure(designed, field_map)


def animate(log: RunLike, path: Path, seconds_per_frame: float = 1.0, fps: int = 10, force: bool = False) -> int:
    """Replay the run into the GIF ``path``, written atomically (:func:`.animation.animation`); the
    number of frames."""
    from matplotlib.animation import PillowWriter

    movie, frames = animation.animation(as_log(log), seconds_per_frame)
    with atomic_path(path, force, keep_suffix=True) as part:  # Pillow takes the format from the suffix
        movie.save(str(part), writer=PillowWriter(fps=fps), dpi=80)
    return frames


def save(fig: Figure, path: Path, force: bool = False) -> Path:
    """Write ``fig`` as the PNG ``path`` atomically (:mod:`rfnoc.files`): never a truncated file."""
    with atomic_path(path, force) as part:
        fig.savefig(part, dpi=DPI, format="png")
    return path
