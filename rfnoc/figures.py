"""Figures from run logs and sweep reports (matplotlib, the ``plot`` extra).

Each function returns a Figure (for tests and notebooks) and does no I/O; the CLI saves them.
Figures are made without pyplot, so importing this module leaves the user's backend and
pyplot's figure list alone (a notebook shows a returned Figure inline all the same).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .core.kinematics import wrap_angle
from .core.metrics import label as metric_label
from .files import atomic_path
from .log import RunLog
from .report import SweepReport

try:
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle, Ellipse
except ImportError as e:  # pragma: no cover - exercised only without the extra
    raise ImportError("figures need matplotlib: pip install 'rfnoc[plot]'") from e

COLORS = {"desired": "0.55", "nominal": "tab:blue", "truth": "tab:red", "estimate": "tab:green"}
DPI = 150


RunLike = Any  # a RunLog, a RunResult with a log, or the path of a run log
SweepLike = Any  # a SweepReport, a Sweep, or the path of a sweep directory


def as_log(x: RunLike) -> RunLog:
    """A run log from what the API hands out: a log's path, a RunResult written to a log, a RunLog."""
    from .log import read_run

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
    from .report import sweep_report

    if isinstance(x, SweepReport):
        return x
    return sweep_report(Path(x.directory if hasattr(x, "directory") else x))


def _sensor_field(ax: Any, log: RunLog) -> np.ndarray:
    sensors = np.asarray(log.model["sensors"])
    ax.scatter(sensors[:, 0], sensors[:, 1], marker="x", color="k", s=30, lw=1.2, label="RF sensor", zorder=3)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    return sensors


def _paths(ax: Any, log: RunLog, until: int | None = None) -> None:
    k = slice(None, None if until is None else until + 1)
    ax.plot(log.desired[k, 0], log.desired[k, 1], color=COLORS["desired"], lw=1.2, ls=":", label="desired")
    ax.plot(log.nominal[k, 0], log.nominal[k, 1], color=COLORS["nominal"], lw=1.6, label="nominal")
    ax.plot(log.truth[k, 0], log.truth[k, 1], color=COLORS["truth"], lw=1.2, ls="--", label="true")
    ax.plot(log.estimate[k, 0], log.estimate[k, 1], color=COLORS["estimate"], lw=0.9, alpha=0.8, label="estimate")


def _snapshot(ax: Any, log: RunLog, k: int) -> None:
    sensors = _sensor_field(ax, log)
    _paths(ax, log, until=k)
    heard = log.visible[k]
    ax.scatter(sensors[heard, 0], sensors[heard, 1], s=90, facecolors="none", edgecolors="tab:orange", lw=1.8,
               label="heard", zorder=4)  # fmt: skip
    x, y = log.truth[k, :2] if np.all(np.isfinite(log.truth[k, :2])) else log.estimate[k, :2]  # a recording: no truth
    ax.add_patch(Circle((x, y), log.model["sensing_range"], fill=False, color="tab:orange", lw=1, ls="-."))
    for j in heard:
        ax.plot([x, sensors[j, 0]], [y, sensors[j, 1]], color="tab:orange", lw=0.6, alpha=0.7)
    ax.plot([x], [y], "o", color=COLORS["truth"], ms=6)
    _field_limits(ax, sensors, log)
    ax.set_title(f"t = {log.t[k]:.1f} s, {len(heard)} sensors heard")


def _field_limits(ax: Any, sensors: np.ndarray, log: RunLog) -> None:
    pts = np.vstack([sensors, log.truth[:, :2], log.nominal[:, :2], log.estimate[:, :2]])
    pts = pts[np.all(np.isfinite(pts), axis=1)]  # a replayed recording has no nominal, maybe no truth
    lo, hi = pts.min(axis=0) - 1.0, pts.max(axis=0) + 1.0
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])


def run_figure(log: RunLike, snapshot_times: Sequence[float] | None = None) -> Figure:
    """The paper's Fig. 2: (a) paths, (c) pose error to the nominal, (e) wheel speeds; (b, d, f) snapshots."""
    log = as_log(log)
    horizon = float(log.t[-1])
    times = snapshot_times or (min(0.2, horizon), horizon / 2, max(horizon - 1.0, 0.0))
    fig = Figure(figsize=(12, 14), layout="constrained")
    axes = fig.subplots(3, 2)
    ax = axes[0, 0]
    sensors = _sensor_field(ax, log)
    _paths(ax, log)
    _field_limits(ax, sensors, log)
    ax.set_title("(a) paths over the sensor field")
    ax.legend(loc="best", fontsize=8)

    err = log.truth - log.nominal
    err[:, 2] = wrap_angle(err[:, 2])
    ax = axes[1, 0]
    ax.plot(log.t, err[:, 0], label="x - x_o (m)")
    ax.plot(log.t, err[:, 1], label="y - y_o (m)")
    ax.plot(log.t, err[:, 2], label="θ - θ_o (rad)")
    ax.axhline(0, color="0.7", lw=0.8)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("pose error to the nominal")
    ax.set_title("(c) tracking error")
    ax.legend(fontsize=8)

    ax = axes[2, 0]
    ax.plot(log.control_t, log.control[:, 0], label="u_R", lw=1)
    ax.plot(log.control_t, log.control[:, 1], label="u_L", lw=1)
    ax.plot(log.t, log.u_nominal[:, 0], color="tab:blue", lw=0.8, ls=":", label="u_R nominal")
    ax.plot(log.t, log.u_nominal[:, 1], color="tab:orange", lw=0.8, ls=":", label="u_L nominal")
    for limit, name in ((log.model["u_max_right"], "u_max"), (-log.model["u_max_left"], None)):
        ax.axhline(limit, color="tab:red", lw=1, ls="--", label=name)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("wheel speed (rad/s)")
    ax.set_title("(e) wheel speeds and their limits")
    ax.legend(fontsize=8, ncol=3)

    for ax, when, tag in zip(axes[:, 1], times, "bdf", strict=True):
        k = int(np.argmin(np.abs(log.t - when)))
        _snapshot(ax, log, k)
        ax.set_title(f"({tag}) " + ax.get_title())
    scenario = json.loads(log.metadata["rfnoc.scenario"]["json"])["name"]
    fig.suptitle(f"{scenario}, seed {log.metadata['rfnoc.scenario'].get('seed')}: range {log.model['sensing_range']} m")
    return fig


def estimation_figure(log: RunLike) -> Figure:
    """Sensors heard against time, and the estimate's error with its 2-sigma band."""
    log = as_log(log)
    fig = Figure(figsize=(10, 11), layout="constrained")
    axes = fig.subplots(4, 1, sharex=True)
    heard = np.array([len(v) for v in log.visible])
    axes[0].step(log.t, heard, where="post", color="k", lw=1)
    axes[0].fill_between(log.t, 0, heard, step="post", color="tab:orange", alpha=0.3)
    axes[0].set_ylabel("sensors heard")
    axes[0].set_title("sensors heard, and the estimate's error with its 2σ band")
    err = log.truth - log.estimate
    err[:, 2] = wrap_angle(err[:, 2])
    for i, (ax, name, unit) in enumerate(zip(axes[1:], ("x", "y", "θ"), ("m", "m", "rad"), strict=True)):
        sigma2 = 2 * np.sqrt(log.covariance[:, i, i])
        ax.fill_between(log.t, -sigma2, sigma2, color="tab:green", alpha=0.25, label="±2σ")
        ax.plot(log.t, err[:, i], color="k", lw=0.9, label="true − estimate")
        ax.set_ylabel(f"{name} error ({unit})")
        ax.legend(fontsize=8, loc="upper right")
    axes[-1].set_xlabel("t (s)")
    return fig


def sweep_figure(report: SweepLike) -> Figure:
    """E_nominal, estimate RMSE and blind fraction against sensing range, mean with 95 % CI,
    one line per combination of the other swept fields."""
    report = as_report(report)
    from .stats import RANGE_FIELDS, RANGE_PATH

    others = [a for a in report.axes if a not in RANGE_FIELDS]
    groups: dict[str, list[dict[str, Any]]] = {}
    for p in report.points:
        label = ", ".join(f"{a.split('.')[-1]}={p[a]}" for a in others) or "all"
        groups.setdefault(label, []).append(p)
    panels = [(m, metric_label(m)) for m in ("E_nominal", "rmse_position", "blind_fraction")]
    fig = Figure(figsize=(15, 4.6), layout="constrained")
    axes = fig.subplots(1, 3)
    for ax, (metric, ylabel) in zip(axes, panels, strict=True):
        for label, pts in groups.items():
            pts = sorted(pts, key=lambda p: p[RANGE_PATH])
            r = np.array([p[RANGE_PATH] for p in pts], dtype=float)
            m = np.array([p[metric] for p in pts], dtype=float)
            ci = np.nan_to_num(np.array([p[metric + "_ci95"] for p in pts], dtype=float))
            (line,) = ax.plot(r, m, "o-", ms=4, label=label)
            ax.fill_between(r, m - ci, m + ci, color=line.get_color(), alpha=0.2)
        ax.set_xlabel("sensing range d̄ (m)")
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, title=", ".join(o.split(".")[-1] for o in others) or None)
    fig.suptitle(f"{report.path.name}: mean ± 95 % CI over {report.seeds} seeds per point (ok runs)")
    return fig


def _by_others(report: SweepReport) -> dict[str, list[dict[str, Any]]]:
    from .stats import RANGE_FIELDS

    others = [a for a in report.axes if a not in RANGE_FIELDS]
    groups: dict[str, list[dict[str, Any]]] = {}
    for p in report.points:
        label = ", ".join(f"{a.split('.')[-1]}={p[a]}" for a in others) or "all"
        groups.setdefault(label, []).append(p)
    return groups


def bound_figure(report: SweepLike) -> Figure:
    """Median run RMSE (position) and the readings-only PCRB against sensing range, one colour per
    combination of the other swept fields (e.g. the estimator): the bound dashed."""
    report = as_report(report)
    from .stats import RANGE_PATH

    fig = Figure(figsize=(7.5, 4.8), layout="constrained")
    ax = fig.subplots()
    for label, pts in _by_others(report).items():
        pts = sorted((p for p in pts if "pcrb_position" in p), key=lambda p: p[RANGE_PATH])
        r = np.array([p[RANGE_PATH] for p in pts], dtype=float)
        (line,) = ax.plot(r, [p["rmse_position_median"] for p in pts], "o-", ms=4, label=f"{label}: median RMSE")
        ax.plot(r, [p["pcrb_position"] for p in pts], "--", color=line.get_color(), lw=1, label=f"{label}: PCRB")
    ax.set_yscale("log")
    ax.set_xlabel("sensing range d̄ (m)")
    ax.set_ylabel("position error (m)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    ax.set_title("RMSE and the readings-only PCRB (the heard set can beat it)", fontsize=10)
    return fig


def paired_figure(report: SweepLike) -> Figure:
    """The ``--baseline`` comparisons against sensing range (or the grid's order, without a range axis):
    left the mean metric of the baseline (dashed) and of each setting, right each setting's paired
    difference from the baseline with its 95 % interval. With the baseline ``controller.feedback=truth``
    this is the split of the metric: the baseline is what the controller costs, the difference of
    ``estimate`` what the estimate costs."""
    report = as_report(report)
    from .stats import RANGE_PATH

    field, value = report.baseline or ("", None)
    others = [a for a in report.axes if a != field]
    rest = [a for a in others if a != RANGE_PATH]
    x_of = (lambda e: float(e[RANGE_PATH])) if RANGE_PATH in others else None
    lines: dict[str, list[dict[str, Any]]] = {}
    for e in report.paired or []:
        where = ", ".join(f"{a.split('.')[-1]}={e[a]}" for a in rest)
        lines.setdefault(f"{field.split('.')[-1]}={e[field]}" + (f", {where}" if where else ""), []).append(e)
    fig = Figure(figsize=(12, 4.6), layout="constrained")
    left, right = fig.subplots(1, 2)
    baselines_drawn: set[tuple[float, ...]] = set()
    for label, entries in lines.items():
        entries = sorted(entries, key=x_of) if x_of else entries
        x = np.array([x_of(e) for e in entries]) if x_of else np.arange(len(entries), dtype=float)
        cs = [e["comparison"] for e in entries]
        (line,) = left.plot(x, [c.setting_mean for c in cs], "o-", ms=4, label=label)
        where = ", ".join(f"{a.split('.')[-1]}={entries[0][a]}" for a in rest)
        base = tuple(c.baseline_mean for c in cs)
        if base not in baselines_drawn:  # once per distinct curve (fed the truth, the estimator does not matter)
            baselines_drawn.add(base)
            left.plot(x, base, "s--", ms=3, color="0.3", lw=1,
                      label=f"baseline {field.split('.')[-1]}={value}" + (f", {where}" if where else ""))  # fmt: skip
        d = np.array([c.difference for c in cs])
        lo, hi = np.array([c.ci[0] for c in cs]), np.array([c.ci[1] for c in cs])
        right.errorbar(x, d, yerr=np.nan_to_num(np.vstack([d - lo, hi - d])), fmt="o-", ms=4, capsize=3,
                       color=line.get_color(), label=label)  # fmt: skip
    right.axhline(0.0, color="k", lw=0.8)
    means = [v for e in report.paired or [] for v in (e["comparison"].baseline_mean, e["comparison"].setting_mean)]
    if means and min(means) > 0:
        left.set_yscale("log")
    split = field == "controller.feedback" and value == "truth"
    for ax in (left, right):
        ax.set_xlabel("sensing range d̄ (m)" if x_of else "grid point")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    left.set_ylabel(f"mean {metric_label(report.metric)}")
    right.set_ylabel(f"{metric_label(report.metric)}: setting - baseline")
    left.set_title("fed the truth (dashed): what the controller costs" if split else "means", fontsize=10)
    right.set_title(("paired difference: what the estimate costs (feedback=estimate)" if split else
                     "paired difference, 95 % CI"), fontsize=10)  # fmt: skip
    fig.suptitle(f"{report.path.name}: {report.metric} against {field}={value}, paired by repetition")
    return fig


def consistency_figure(report: SweepLike) -> Figure:
    """Per grid point (a row): the RMSE over its runs against time with the readings-only PCRB (over
    the runs' truths, and along the nominal), and the run-averaged NEES and NIS per dof with their
    95 % bands."""
    report = as_report(report)
    tls = report.timelines or {}
    pts = [p for p in report.points if p["point"] in tls]
    fig = Figure(figsize=(16, 2.2 * max(1, len(pts)) + 0.6), layout="constrained")
    axes = fig.subplots(max(1, len(pts)), 3, squeeze=False)
    for row, p in zip(axes, pts, strict=False):
        tl = tls[p["point"]]
        name = ", ".join(f"{a.split('.')[-1]}={p[a]}" for a in report.axes)
        ax = row[0]
        ax.plot(tl.t, tl.rmse, color="k", lw=0.8, label="RMSE over the runs")
        ax.plot(tl.t, tl.pcrb, color="tab:red", lw=1, ls="--", label="PCRB (runs' truths)")
        ax.plot(tl.t, tl.pcrb_nominal, color="tab:blue", lw=1, ls=":", label="PCRB (nominal)")
        ax.set_yscale("log")
        ax.set_ylabel("position (m)")
        ax.set_title(name, fontsize=8)
        for ax, (label, (avg, lo, hi)) in zip(row[1:], (("NEES", tl.nees), ("NIS / dof", tl.nis)), strict=True):
            ax.fill_between(tl.t, lo, hi, color="tab:green", alpha=0.25, lw=0, label="95 % band")
            ax.plot(tl.t, avg, color="k", lw=0.8, label=f"run average ({p['runs']} runs)")
            ax.set_yscale("log")
            ax.set_ylabel(label)
            ax.set_title(name, fontsize=8)
    axes[0, 0].legend(fontsize=7)
    axes[0, 1].legend(fontsize=7)
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    return fig


def calibration_figure(cal: Any) -> Figure:
    """How the fits of ``rfnoc calibrate`` (a :class:`rfnoc.calibration.Calibration`) match the data:
    (a) RSS against distance, the log-distance mean with its ±sigma band, the sensitivity and the
    quartic (in dBm), misses as ticks at the bottom; (b) the share of packets heard per distance bin
    with its 95 % interval against each model's detection probability; (c) the heard readings'
    probability integral transform under the fitted truncated normal against the uniform."""

    from .core.calibration import probability_integral_transform

    f, q = cal.log_distance, cal.quartic
    if f is None:
        return _quartic_calibration_figure(cal)
    D, offset = cal.distance.ravel(), cal.reading_offsets().ravel()
    z = cal.rss.ravel() - offset  # with fitted offsets: each reading less its sensor's
    heard = np.isfinite(z)
    fig = Figure(figsize=(15, 4.6), layout="constrained")
    a, b, c = fig.subplots(1, 3)
    grid = np.geomspace(max(D.min(), 1e-2), D.max(), 300)
    h = float(np.median(cal.sensors.heights))
    flat = np.sqrt(np.maximum(grid**2 - h * h, 0.0))
    a.scatter(D[heard], z[heard], s=3, color="0.3", alpha=0.35, lw=0, label="heard")
    bottom = min(float(z[heard].min()), f.sensitivity) - 6.0
    a.plot(D[~heard], np.full((~heard).sum(), bottom + 1.0), "|", color="tab:red", ms=6, alpha=0.3, label="missed")
    mu = f.mean(grid)
    a.plot(grid, mu, color="tab:blue", lw=1.6, label=f"log-distance, n = {f.exponent:.2f}")
    a.fill_between(grid, mu - f.shadowing_std, mu + f.shadowing_std, color="tab:blue", alpha=0.15, label="± σ")
    a.axhline(f.sensitivity, color="tab:blue", ls="--", lw=1, label=f"sensitivity {f.sensitivity:.1f} dBm")
    quartic = q.mean(flat)
    with np.errstate(divide="ignore"):
        a.plot(grid, np.where(quartic > 0, 10 * np.log10(quartic), np.nan), color="tab:orange", lw=1.4,
               label=f"quartic, range {q.range:.2f} m")  # fmt: skip
    a.set_xscale("log")
    a.set_ylim(bottom, None)
    a.set_xlabel("distance to the sensor (m)")
    a.set_ylabel("RSS less its sensor's fitted offset (dBm)" if f.offsets is not None else "RSS (dBm)")
    a.set_title("(a) readings and the fitted means", fontsize=10)
    a.legend(fontsize=7, loc="upper right")

    mid, share, low, high = _heard_share(D, heard)
    b.errorbar(mid, share, yerr=[low, high], fmt="o", color="0.2", ms=3, capsize=2, label="heard (95 % CI)")
    b.plot(grid, f.detection_probability(grid), color="tab:blue", lw=1.6,
           label=f"log-distance: (1 − {f.packet_loss:.3f}) Φ((μ − s)/σ)")  # fmt: skip
    b.plot(grid, (flat < q.range).astype(float), color="tab:orange", lw=1.2, label="quartic: hard edge")
    b.set_xscale("log")
    b.set_ylim(-0.03, 1.03)
    b.set_xlabel("distance to the sensor (m)")
    b.set_ylabel("share heard")
    b.set_title(f"(b) detection: misses explained by {f.explains_misses}", fontsize=10)
    b.legend(fontsize=7, loc="lower left")

    pit = np.sort(probability_integral_transform(f, D[heard], cal.rss.ravel()[heard], offset[heard]))
    uniform = (np.arange(pit.size) + 0.5) / pit.size
    c.plot(uniform, pit, color="tab:blue", lw=1.4)
    c.plot([0, 1], [0, 1], color="0.5", ls=":", lw=1)
    c.set_xlabel("uniform quantile")
    c.set_ylabel("PIT of the heard readings")
    rounded = f", randomised for the {f.quantization:g} dB steps" if f.quantization > 0 else ""
    c.set_title(f"(c) heard readings: truncated normal at s{rounded}\nKolmogorov-Smirnov p = {f.ks_pvalue:.2g}",
                fontsize=9)  # fmt: skip
    return fig


def _heard_share(D: np.ndarray, heard: np.ndarray) -> tuple[list[float], ...]:
    """The share of readings heard in 20 distance bins of equal count: bin medians, shares, and the
    distances from each share to its 95 % (Clopper-Pearson) interval's ends."""
    from scipy import stats

    edges = np.quantile(D, np.linspace(0, 1, 21))
    which = np.clip(np.searchsorted(edges, D, side="right") - 1, 0, edges.size - 2)
    mid, share, low, high = [], [], [], []
    for i in range(edges.size - 1):
        inside = which == i
        n, k = int(inside.sum()), int(heard[inside].sum())
        if n == 0:
            continue
        ci = stats.binomtest(k, n).proportion_ci()
        mid.append(float(np.median(D[inside])))
        share.append(k / n)
        low.append(k / n - ci.low)
        high.append(ci.high - k / n)
    return mid, share, low, high


def _quartic_calibration_figure(cal: Any) -> Figure:
    """Readings in mW that have no dBm value (a quartic run's): (a) the readings and the fitted quartic
    against the horizontal distance, (b) the share heard against its hard edge."""
    q, d, z = cal.quartic, cal.horizontal.ravel(), cal.rss.ravel()
    heard = np.isfinite(z)
    fig = Figure(figsize=(10, 4.6), layout="constrained")
    a, b = fig.subplots(1, 2)
    grid = np.linspace(0.0, d.max(), 300)
    a.scatter(d[heard], z[heard], s=3, color="0.3", alpha=0.35, lw=0, label="heard")
    label = f"quartic: peak {q.peak:.3g} mW, range {q.range:.2f} m"
    a.plot(grid, q.mean(grid), color="tab:orange", lw=1.6, label=label)
    a.set_xlabel("horizontal distance to the sensor (m)")
    a.set_ylabel("reading (mW)")
    a.set_title(f"(a) readings and the fitted quartic (residual std {q.residual_std:.3g} mW)", fontsize=10)
    a.legend(fontsize=7, loc="upper right")
    mid, share, low, high = _heard_share(d, heard)
    b.errorbar(mid, share, yerr=[low, high], fmt="o", color="0.2", ms=3, capsize=2, label="heard (95 % CI)")
    b.plot(grid, (grid < q.range).astype(float), color="tab:orange", lw=1.2, label="quartic: hard edge")
    b.set_ylim(-0.03, 1.03)
    b.set_xlabel("horizontal distance to the sensor (m)")
    b.set_ylabel("share heard")
    b.set_title("(b) detection", fontsize=10)
    b.legend(fontsize=7, loc="lower left")
    return fig


def _ellipse(P: np.ndarray, center: np.ndarray) -> Ellipse:
    """The 2-sigma ellipse of the position block of P."""
    vals, vecs = np.linalg.eigh(P[:2, :2])
    vals = np.maximum(vals, 0.0)
    angle = float(np.degrees(np.arctan2(vecs[1, 1], vecs[0, 1])))
    xy = (float(center[0]), float(center[1]))
    return Ellipse(xy, 4 * np.sqrt(vals[1]), 4 * np.sqrt(vals[0]), angle=angle, fill=False, color="tab:green")


def animate(log: RunLike, path: Path, seconds_per_frame: float = 1.0, fps: int = 10, force: bool = False) -> int:
    """Replay the run into a GIF: robot, estimate with its 2σ ellipse, heard sensors lit, trails.

    Returns the number of frames.
    """
    log = as_log(log)
    from matplotlib.animation import FuncAnimation, PillowWriter

    fig = Figure(figsize=(7, 7))  # no constrained layout: it would be re-solved every frame
    ax = fig.subplots()
    fig.subplots_adjust(left=0.1, right=0.97, bottom=0.08, top=0.94)
    sensors = _sensor_field(ax, log)
    _field_limits(ax, sensors, log)
    ax.plot(log.nominal[:, 0], log.nominal[:, 1], color=COLORS["nominal"], lw=1, alpha=0.6, label="nominal")
    lit = ax.scatter([], [], s=120, color="tab:orange", alpha=0.6, label="heard", zorder=2)
    (trail,) = ax.plot([], [], color=COLORS["truth"], lw=1.2, label="true")
    (est_trail,) = ax.plot([], [], color=COLORS["estimate"], lw=1, label="estimate")
    (robot,) = ax.plot([], [], "o", color=COLORS["truth"], ms=7)
    (est,) = ax.plot([], [], "s", color=COLORS["estimate"], ms=5)
    ring = Circle((0, 0), log.model["sensing_range"], fill=False, color="tab:orange", ls="-.")
    ax.add_patch(ring)
    ell = ax.add_patch(_ellipse(log.covariance[0], log.estimate[0, :2]))
    ax.legend(loc="upper right", fontsize=8)
    step = max(1, int(round(seconds_per_frame / float(log.model["dt"]))))
    frames = list(range(0, log.t.size, step))

    def draw(k: int) -> list[Any]:
        nonlocal ell
        heard = log.visible[k]
        lit.set_offsets(sensors[heard] if heard else np.empty((0, 2)))
        trail.set_data(log.truth[: k + 1, 0], log.truth[: k + 1, 1])
        est_trail.set_data(log.estimate[: k + 1, 0], log.estimate[: k + 1, 1])
        robot.set_data([log.truth[k, 0]], [log.truth[k, 1]])
        est.set_data([log.estimate[k, 0]], [log.estimate[k, 1]])
        ring.center = tuple(log.truth[k, :2])
        ell.remove()
        ell = ax.add_patch(_ellipse(log.covariance[k], log.estimate[k, :2]))
        ax.set_title(f"t = {log.t[k]:5.1f} s   heard: {len(heard)}")
        return [lit, trail, est_trail, robot, est, ring, ell]

    with atomic_path(path, force, keep_suffix=True) as part:  # Pillow takes the format from the suffix
        FuncAnimation(fig, draw, frames=frames, blit=False).save(str(part), writer=PillowWriter(fps=fps), dpi=80)
    return len(frames)


def save(fig: Figure, path: Path, force: bool = False) -> Path:
    """Write ``fig`` as the PNG ``path`` atomically (:mod:`rfnoc.files`): never a truncated file."""
    with atomic_path(path, force) as part:
        fig.savefig(part, dpi=DPI, format="png")
    return path
