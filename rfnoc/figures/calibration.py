"""Calibration: how the fitted sensing models match the measurements (the statistics drawn are the
calibration's: :func:`rfnoc.core.calibration.heard_share` and :meth:`rfnoc.calibration.Calibration.pit`)."""

from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib.figure import Figure

from ..core.calibration import heard_share


def calibration_figure(cal: Any) -> Figure:
    """How the fits of ``rfnoc calibrate`` (a :class:`rfnoc.calibration.Calibration`) match the data:
    (a) RSS against distance, the log-distance mean with its ±sigma band, the sensitivity and the
    quartic (in dBm), misses as ticks at the bottom; (b) the share of packets heard per distance bin
    with its 95 % interval against each model's detection probability; (c) the heard readings'
    probability integral transform under the fitted truncated normal against the uniform."""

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

    mid, share, low, high = heard_share(D, heard)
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

    pit = np.sort(cal.pit())
    uniform = (np.arange(pit.size) + 0.5) / pit.size
    c.plot(uniform, pit, color="tab:blue", lw=1.4)
    c.plot([0, 1], [0, 1], color="0.5", ls=":", lw=1)
    c.set_xlabel("uniform quantile")
    c.set_ylabel("PIT of the heard readings")
    rounded = f", randomised for the {f.quantization:g} dB steps" if f.quantization > 0 else ""
    c.set_title(f"(c) heard readings: truncated normal at s{rounded}\nKolmogorov-Smirnov p = {f.ks_pvalue:.2g}",
                fontsize=9)  # fmt: skip
    return fig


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
    mid, share, low, high = heard_share(d, heard)
    b.errorbar(mid, share, yerr=[low, high], fmt="o", color="0.2", ms=3, capsize=2, label="heard (95 % CI)")
    b.plot(grid, (grid < q.range).astype(float), color="tab:orange", lw=1.2, label="quartic: hard edge")
    b.set_ylim(-0.03, 1.03)
    b.set_xlabel("horizontal distance to the sensor (m)")
    b.set_ylabel("share heard")
    b.set_title("(b) detection", fontsize=10)
    b.legend(fontsize=7, loc="lower left")
    return fig
