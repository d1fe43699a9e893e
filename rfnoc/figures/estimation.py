"""Estimation: one run's estimate error with its band, and a sweep's RMSE against the PCRB and its
consistency over time."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from ..core.consistency import band, nees_in_band, nis_in_band
from ..core.kinematics import wrap_angle
from ..core.metrics import StepErrors
from ..log import RunLog
from ..report import SweepReport
from ..stats import RANGE_FIELDS, RANGE_PATH
from .sweep import by_others


def estimation_figure(log: RunLog) -> Figure:
    """Sensors heard against time, the estimate's error with its 2-sigma band, and the filter's
    consistency: NEES and NIS per dof at each sample with their 95 % chi-square bands (a simulated run
    or a replayed recording alike; samples without a truth are gaps)."""
    fig = Figure(figsize=(10, 15), layout="constrained")
    axes = fig.subplots(6, 1, sharex=True)
    heard = np.array([len(v) for v in log.visible])
    axes[0].step(log.t, heard, where="post", color="k", lw=1)
    axes[0].fill_between(log.t, 0, heard, step="post", color="tab:orange", alpha=0.3)
    axes[0].set_ylabel("sensors heard")
    axes[0].set_title("sensors heard, and the estimate's error with its 2σ band")
    err = log.truth - log.estimate
    err[:, 2] = wrap_angle(err[:, 2])
    for i, (ax, name, unit) in enumerate(zip(axes[1:4], ("x", "y", "θ"), ("m", "m", "rad"), strict=True)):
        sigma2 = 2 * np.sqrt(log.covariance[:, i, i])
        ax.fill_between(log.t, -sigma2, sigma2, color="tab:green", alpha=0.25, label="±2σ")
        ax.plot(log.t, err[:, i], color="k", lw=0.9, label="true − estimate")
        ax.set_ylabel(f"{name} error ({unit})")
        ax.legend(fontsize=8, loc="upper right")
    errors = StepErrors.from_poses(log.desired, log.nominal, log.truth, log.estimate, log.covariance,
                                   heard.astype(float), log.saturated(), log.nis, log.nees_dof)  # fmt: skip
    nees, nis = errors.nees[0], log.nis / np.where(heard > 0, heard, np.nan)
    dof = log.nees_dof
    lo, hi = band(dof)
    nis_lo, nis_hi = (b / np.where(heard > 0, heard, np.nan) for b in band(heard.astype(float)))
    for ax, value, (low, high), name, share in (
        (
            axes[4],
            nees,
            (np.full_like(nees, lo), np.full_like(nees, hi)),
            "NEES",
            nees_in_band(errors.nees, log.nees_dof)[0],
        ),
        (axes[5], nis, (nis_lo, nis_hi), "NIS / dof", nis_in_band(log.nis[None], heard[None].astype(float))[0]),
    ):
        ax.fill_between(log.t, low, high, color="tab:blue", alpha=0.15, lw=0, label="95 % band")
        ax.plot(log.t, value, color="k", lw=0.7)
        ax.set_yscale("log")
        ax.set_ylabel(name)
        ax.set_title(f"{name}: {share:.0%} of the samples inside the band", fontsize=9)
        ax.legend(fontsize=8, loc="upper right")
    axes[-1].set_xlabel("t (s)")
    return fig


def bound_figure(report: SweepReport) -> Figure:
    """Median run RMSE (position) and the readings-only PCRB against sensing range, one colour per
    combination of the other swept fields (e.g. the estimator): the bound dashed."""
    fig = Figure(figsize=(7.5, 4.8), layout="constrained")
    ax = fig.subplots()
    for label, pts in by_others(report).items():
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


def consistency_figure(report: SweepReport) -> Figure:
    """One row per value of the swept fields other than the range (every grid point of a sweep
    without a range axis; one row for a sweep of the range alone), one colour per range: the RMSE
    over the runs against time with the readings-only PCRB (dashed: over the runs' truths; dotted:
    along the nominal; dash-dotted: with the readings' biases as unknown states), and the run-averaged
    NEES and NIS per dof with their 95 % bands."""
    tls = report.timelines or {}
    ranges = [a for a in report.axes if a in RANGE_FIELDS]
    groups = {label: [p for p in pts if p["point"] in tls] for label, pts in by_others(report).items()}
    groups = {label: pts for label, pts in groups.items() if pts}
    fig = Figure(figsize=(16, 2.4 * max(1, len(groups)) + 0.6), layout="constrained")
    axes = fig.subplots(max(1, len(groups)), 3, squeeze=False)
    for row, (group, pts) in zip(axes, groups.items(), strict=False):
        for i, p in enumerate(pts):
            tl, color = tls[p["point"]], f"C{i % 10}"
            name = ", ".join(f"{a.split('.')[-1]}={p[a]}" for a in ranges) or f"{p['runs']} runs"
            row[0].plot(tl.t, tl.rmse, color=color, lw=0.8, label=name)
            row[0].plot(tl.t, tl.pcrb, color=color, lw=1, ls="--")
            row[0].plot(tl.t, tl.pcrb_nominal, color=color, lw=1, ls=":")
            if tl.pcrb_biases is not None:
                row[0].plot(tl.t, tl.pcrb_biases, color=color, lw=1.2, ls="-.")
            for ax, (avg, lo, hi) in zip(row[1:], (tl.nees, tl.nis), strict=True):
                ax.fill_between(tl.t, lo, hi, color=color, alpha=0.12, lw=0)
                ax.plot(tl.t, avg, color=color, lw=0.8)
        for ax, ylabel in zip(row, ("position RMSE, PCRB (m)", "NEES, run average", "NIS / dof, run average"),
                              strict=True):  # fmt: skip
            ax.set_yscale("log")
            ax.set_ylabel(ylabel)
            ax.set_title(group, fontsize=8)
        row[0].legend(fontsize=7, ncol=2)
    axes[0, 0].set_title(f"{axes[0, 0].get_title()}\nsolid: RMSE; dashed: PCRB (runs' truths); dotted: PCRB (nominal); "
                         "dash-dot: PCRB with biases",
                         fontsize=8)  # fmt: skip
    axes[0, 1].set_title(f"{axes[0, 1].get_title()}\nshaded: the 95 % band of each run average", fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    return fig
