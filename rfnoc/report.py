"""Reports: metrics from run logs and sweep directories, read only from what run and sweep wrote.

A run's metrics are recomputed from its logged messages (the log is the source of truth)
and checked against its ``rfnoc.summary`` record. A sweep is summarised from its
``results.csv``; the critical range is the smallest sensing range from which on the
median E_nominal stays within a tolerance of the best. Given a baseline (an axis and one of
its values), every other value of that axis is compared with it run by run (paired by
repetition: the sweep gives repetition r the same noise at every grid point).
"""

from __future__ import annotations

import functools
import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .core.metrics import METRICS, StepErrors, summarize
from .errors import ReportError
from .log import RunLog, read_run
from .provenance import made_by
from .stats import RANGE_FIELDS, RANGE_PATH, Paired, critical_ranges, paired_comparisons, summarize_group
from .sweeps import parse_cell, read_results


def recompute_metrics(log: RunLog) -> dict[str, float]:
    """The metrics of a run from its logged messages alone."""
    model = log.model
    heard = np.array([len(v) for v in log.visible], dtype=float)
    saturated = log.saturated()
    errors = StepErrors.from_poses(log.desired, log.nominal, log.truth, log.estimate, log.covariance, heard, saturated,
                                   log.nis, log.nees_dof)  # fmt: skip
    return {k: float(v[0]) for k, v in summarize(errors, float(model["dt"]), log.nees_dof).items()}


@dataclass(frozen=True)
class RunReport:
    path: Path
    parameters: dict[str, Any]
    metrics: dict[str, float]
    status: str
    disagreements: dict[str, tuple[float | None, float]]  # metric -> (summary record, recomputed)
    provenance: dict[str, str] = field(default_factory=dict)  # rfnoc.provenance (empty in older logs)

    def to_json(self) -> dict[str, Any]:
        return {
            "path": str(self.path),
            "parameters": self.parameters,
            "status": self.status,
            "metrics": {k: _finite(v) for k, v in self.metrics.items()},
            "disagreements": {k: {"summary": a, "recomputed": _finite(b)} for k, (a, b) in self.disagreements.items()},
            "provenance": self.provenance,
        }


def _finite(v: float) -> float | None:
    return v if math.isfinite(v) else None


def run_report(path: Path) -> RunReport:
    try:
        log = read_run(path)
    except Exception as e:  # any reader failure means "not a complete rfnoc log"
        raise ReportError(f"{path}: not a readable rfnoc log ({type(e).__name__}: {e})") from None
    if "rfnoc.model" not in log.metadata or "rfnoc.scenario" not in log.metadata:
        raise ReportError(f"{path}: an MCAP file, but not an rfnoc run log (no rfnoc.model record)")
    scenario = json.loads(log.metadata["rfnoc.scenario"]["json"])
    summary_meta = log.metadata.get("rfnoc.summary", {})
    if log.t.size == 0:  # a run that never started (its Riccati solve failed): nothing to recompute
        metrics = {k: float("nan") for k in METRICS}
    else:
        metrics = recompute_metrics(log)
    summary = log.summary if "json" in summary_meta else {}
    disagreements = {}
    for k in METRICS:
        if not summary:
            break
        recorded, again = summary.get(k), metrics[k]
        same = (recorded is None and not math.isfinite(again)) or (
            recorded is not None and math.isclose(recorded, again, rel_tol=1e-9, abs_tol=1e-12)
        )
        if not same:
            disagreements[k] = (recorded, again)
    model = log.model
    parameters = {
        "scenario": scenario["name"],
        "seed": log.metadata["rfnoc.scenario"].get("seed"),
        "trajectory": scenario["trajectory"]["type"],
        "nominal": scenario["nominal"]["method"],
        "riccati": model["riccati"],
        "sensors": len(model["sensors"]),
        "sensing_range": model["sensing_range"],
        "noise": model["noise_model"],
        "dt": model["dt"],
        "horizon": model["horizon"],
    }
    prov = dict(log.metadata.get("rfnoc.provenance", {}))
    if prov:
        parameters["made by"] = made_by(prov)
    status = summary_meta.get("status", "incomplete")
    if summary_meta.get("reason"):
        status += f": {summary_meta['reason']}"
    return RunReport(path, parameters, metrics, status, disagreements, prov)


@dataclass(frozen=True)
class PointTimeline:
    """Per step over a grid point's runs: RMSE, the readings-only bound (Monte Carlo over the runs'
    truths, and along the nominal), the run-averaged NEES and NIS per dof with their 95 % bands, and
    for a radio whose readings carry biases (correlated shadowing, drawn offsets) the bound with them as
    unknown states (along the nominal)."""

    t: np.ndarray
    rmse: np.ndarray
    pcrb: np.ndarray
    pcrb_nominal: np.ndarray
    nees: tuple[np.ndarray, np.ndarray, np.ndarray]
    nis: tuple[np.ndarray, np.ndarray, np.ndarray]
    pcrb_biases: np.ndarray | None = None


@dataclass(frozen=True)
class SweepReport:
    path: Path
    axes: list[str]
    seeds: int
    points: list[dict[str, Any]]
    critical: list[dict[str, Any]]
    tolerance: float
    torn: bool = False  # results.csv ended in a line cut short by a crash (it was left out)
    timelines: dict[str, PointTimeline] | None = None  # by point id, where the sweep kept per-step statistics
    baseline: tuple[str, Any] | None = None  # (axis, value) the paired comparisons are against
    metric: str = "E_nominal"  # of the paired comparisons
    paired: list[dict[str, Any]] | None = None  # stats.paired_comparisons: other axes, the axis' value, comparison
    provenance: dict[str, str] = field(default_factory=dict)  # sweep.json's (empty in older sweeps)
    expected_points: int = 0  # the grid's size (0: not known)
    running: str | None = None  # who holds the sweep's lock ("pid 123") while the sweep still runs

    @property
    def complete(self) -> bool:
        """Every point of the grid has all its repetitions (a sweep stopped or still running has not)."""
        return len(self.points) >= self.expected_points and all(p["runs"] >= self.seeds for p in self.points)

    def progress(self) -> str:
        """How far an incomplete sweep got: its runs against the grid's, and the runs of each point."""
        done = sum(p["runs"] for p in self.points)
        runs = ", ".join(str(p["runs"]) for p in self.points) or "none"
        missing = self.expected_points - len(self.points)
        absent = f", {missing} point(s) with no run yet" if missing > 0 else ""
        return (f"{done:,} of {self.expected_points * self.seeds:,} runs ({self.seeds} per point; runs per point "
                f"reported: {runs}{absent})")  # fmt: skip

    def paired_rows(self) -> list[dict[str, Any]]:
        """The paired comparisons as flat rows (the other axes, the compared value, every statistic)."""
        return flat_rows(self.paired or [])

    def to_json(self) -> dict[str, Any]:
        clean = lambda d: {k: (_finite(v) if isinstance(v, float) else v) for k, v in d.items()}  # noqa: E731
        out = {
            "path": str(self.path),
            "axes": self.axes,
            "seeds": self.seeds,
            "tolerance": self.tolerance,
            "points": [clean(p) for p in self.points],
            "critical_range": [clean(c) for c in self.critical],
            "provenance": self.provenance,
            "complete": self.complete,
            "running": self.running,
        }
        if self.baseline is not None:
            field, value = self.baseline
            out["paired"] = {"baseline": {field: value}, "metric": self.metric,
                             "comparisons": [clean(r) for r in self.paired_rows()]}  # fmt: skip
        return out


def flat_rows(entries: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """``stats.paired_comparisons`` entries as flat rows: the other axes, the compared value, and every
    statistic of the comparison (:func:`flat`)."""
    return [{**{k: v for k, v in e.items() if k != "comparison"}, **flat(e["comparison"])} for e in entries]


def flat(c: Paired) -> dict[str, Any]:
    """A comparison's fields, intervals split into _low and _high."""
    out: dict[str, Any] = {}
    for k, v in vars(c).items():
        if isinstance(v, tuple):
            out[k + "_low"], out[k + "_high"] = v
        else:
            out[k] = v
    return out


def sweep_report(
    path: Path, tolerance: float = 2.0, baseline: tuple[str, Any] | None = None, metric: str = "E_nominal"
) -> SweepReport:
    """A sweep's report; with ``baseline`` = (axis, value), also the paired comparisons of the axis'
    other values with it on ``metric``, per combination of the other axes."""
    try:
        stored = json.loads((path / "sweep.json").read_text(encoding="utf-8"))
        definition = stored["definition"]
        axes = [a["path"] for a in definition["axes"]]
        grid = math.prod(len(a["values"]) for a in definition["axes"])
        seeds = int(definition["seeds"])
    except (ValueError, KeyError, TypeError, AttributeError) as e:
        what = f"no {e}" if isinstance(e, KeyError) else str(e).splitlines()[0]
        raise ReportError(f"{path / 'sweep.json'}: not the definition of a sweep ({what})") from None
    results = path / "results.csv"
    if not results.exists():
        raise ReportError(f"{path}: the sweep has no results yet")
    if metric not in METRICS:
        raise ReportError(f"no metric {metric!r}: one of {', '.join(METRICS)}")
    rows, torn = read_results(results)
    for line, r in enumerate(rows, start=2):
        for m in METRICS:
            try:
                float(r[m] or "nan")
            except ValueError:
                raise ReportError(f"{results}:{line}: column {m!r}: {r[m]!r} is not a number") from None
            except KeyError:
                raise ReportError(f"{results}: no column {m!r}: not a results table of rfnoc") from None
    paired = None
    if baseline is not None:
        paired = _paired(path, rows, axes, baseline, metric)
    groups: dict[tuple[str, ...], list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault(tuple(r[a] for a in axes), []).append(r)  # the cells: a list value is hashable there

    def order(key: tuple[str, ...]) -> list[tuple[str, Any]]:
        return [(str(type(v)), v if not isinstance(v, (list, dict)) else json.dumps(v, sort_keys=True))
                for v in map(parse_cell, key)]  # fmt: skip

    scenarios = _lazy_scenarios(definition)
    ranges = _ranges(scenarios, axes)
    points = []
    for key in sorted(groups, key=order):
        entry = summarize_group(dict(zip(axes, map(parse_cell, key), strict=True)), groups[key])
        entry["point"] = groups[key][0]["point"]
        if RANGE_PATH not in axes and entry["point"] in ranges:  # the emergent range of a log-distance radio
            entry[RANGE_PATH] = ranges[entry["point"]]
        for m in ("E_nominal", "rmse_position"):
            finite = [float(r[m]) for r in groups[key] if math.isfinite(float(r[m]))]
            entry[m + "_median"] = float(np.median(finite)) if finite else float("nan")
        entry["diverged"] = sum(r["status"] == "diverged" for r in groups[key]) / len(groups[key])
        points.append(entry)
    critical = critical_ranges(points, axes, tolerance)
    timelines = _timelines(path, scenarios, points)
    return SweepReport(path, axes, seeds, points, critical, tolerance, torn, timelines, baseline, metric, paired,
                       stored.get("provenance", {}), grid, _lock_holder(path))  # fmt: skip


def _lock_holder(path: Path) -> str | None:
    """Who holds the sweep directory's lock ("pid 123"), if a sweep is running in it now."""
    import fcntl

    from .files import LOCK_NAME

    try:
        with open(path / LOCK_NAME) as f:
            try:
                fcntl.flock(f.fileno(), fcntl.LOCK_SH | fcntl.LOCK_NB)
            except BlockingIOError:
                return f.read().strip() or "another process"
    except OSError:
        pass
    return None


def _lazy_scenarios(definition: dict[str, Any]) -> Callable[[], dict[str, Any]]:
    """The grid points' scenarios by point id, expanded (and validated) once, when first asked for."""

    @functools.cache
    def by_id() -> dict[str, Any]:
        from .sweeps import SweepDefinition, expand

        return {pt.point_id: pt.scenario for pt in expand(SweepDefinition.from_json(definition))}

    return by_id


def _ranges(scenarios: Callable[[], dict[str, Any]], axes: list[str]) -> dict[str, float]:
    """Each point's sensing range when the grid sets it through the log-distance model (by point id)."""
    if RANGE_PATH in axes or not any(a in RANGE_FIELDS for a in axes):
        return {}
    return {pid: sc.sensing.emergent_range() for pid, sc in scenarios().items()}


def _paired(
    path: Path, rows: list[dict[str, str]], axes: list[str], baseline: tuple[str, Any], metric: str
) -> list[dict[str, Any]]:
    field, value = baseline
    if field not in axes:
        raise ReportError(
            f"{path}: the baseline's field {field} is not an axis of the sweep (its axes: {', '.join(axes)})"
        )
    parsed = [{**r, **{a: parse_cell(r[a]) for a in axes}} for r in rows]
    values = list(dict.fromkeys(json.dumps(r[field]) for r in parsed))
    if value not in [json.loads(v) for v in values]:
        raise ReportError(f"{path}: {field} has no value {value!r} in the sweep (its values: {', '.join(values)})")
    if len(values) < 2:
        raise ReportError(f"{path}: {field} takes one value only, nothing to compare with the baseline")
    return paired_comparisons(parsed, axes, field, value, metric)


def _timelines(
    path: Path, scenarios_: Callable[[], dict[str, Any]], points: list[dict[str, Any]]
) -> dict[str, PointTimeline]:
    """Per-step statistics and the bound of each point, from ``steps/`` and the nominal stored there
    (none in sweeps of earlier versions: no plan is solved again here); adds to each point the time
    averages: RMSE and bound (RMS over time), the share of steps whose run-averaged NEES and NIS lie
    in their bands."""
    from . import steps as step_stats
    from .core import pcrb
    from .core.consistency import inside

    stats = step_stats.read(path)
    if not stats:
        return {}
    scenarios = scenarios_()
    out = {}
    for entry in points:
        pid = entry["point"]
        if pid not in stats or pid not in scenarios or stats[pid].nominal is None:
            continue
        st, sc = stats[pid], scenarios[pid]
        nom, model = st.nominal, sc.model()
        assert nom is not None
        P0 = np.asarray(sc.estimator_start().covariance, dtype=float)
        mc = pcrb.position_rms(pcrb.from_information(model, nom, P0, st.information()))
        along = pcrb.position_rms(pcrb.along_nominal(model, nom, P0))
        pl = model.sensing.path_loss
        biased = pl is not None and (pl.correlation_distance > 0.0 or pl.offset_std > 0.0)
        with_biases = pcrb.position_rms(pcrb.with_biases(model, nom, P0)) if biased else None
        tl = PointTimeline(nom.t, st.rmse(), mc, along, st.nees_average(), st.nis_average(), with_biases)
        out[pid] = tl
        rms = lambda a: float(np.sqrt(np.mean(a * a)))  # noqa: E731
        entry.update(rmse_time=rms(tl.rmse), pcrb_position=rms(mc), pcrb_nominal=rms(along))
        if with_biases is not None:
            entry["pcrb_biases"] = rms(with_biases)
        for name, (avg, lo, hi) in (("nees", tl.nees), ("nis", tl.nis)):
            judged = np.isfinite(lo)
            entry[f"{name}_avg_in_band"] = float(inside(avg, lo, hi)[judged].mean()) if judged.any() else float("nan")
    return out


def classify(paths: list[Path]) -> tuple[list[Path], list[Path]]:
    """Run logs and sweep directories named by ``paths`` (a directory of logs gives its logs)."""
    logs, sweeps = [], []
    for p in paths:
        if p.is_dir() and (p / "sweep.json").exists():
            sweeps.append(p)
        elif p.is_dir():
            found = sorted(p.glob("*.mcap"))
            if not found:
                raise ReportError(f"{p}: a directory with no .mcap logs and no sweep.json")
            logs.extend(found)
        elif p.is_file():
            logs.append(p)
        else:
            raise ReportError(f"{p}: no such file or directory")
    return logs, sweeps
