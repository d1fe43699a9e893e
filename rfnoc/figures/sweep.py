"""Sweeps: tracking against the sensing range, and the paired comparisons with a baseline."""

from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib.figure import Figure

from ..core.metrics import label as metric_label
from ..report import SweepReport
from ..stats import RANGE_FIELDS, RANGE_PATH


def sweep_figure(report: SweepReport) -> Figure:
    """E_nominal, estimate RMSE and blind fraction against sensing range, mean with 95 % CI,
    one line per combination of the other swept fields."""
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


def by_others(report: SweepReport) -> dict[str, list[dict[str, Any]]]:
    others = [a for a in report.axes if a not in RANGE_FIELDS]
    groups: dict[str, list[dict[str, Any]]] = {}
    for p in report.points:
        label = ", ".join(f"{a.split('.')[-1]}={p[a]}" for a in others) or "all"
        groups.setdefault(label, []).append(p)
    return groups


def paired_figure(report: SweepReport) -> Figure:
    """The ``--baseline`` comparisons against sensing range (or the grid's order, without a range axis):
    left the mean metric of the baseline (dashed) and of each setting, right each setting's paired
    difference from the baseline with its 95 % interval. With the baseline ``controller.feedback=truth``
    this is the split of the metric: the baseline is what the controller costs, the difference of
    ``estimate`` what the estimate costs."""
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
