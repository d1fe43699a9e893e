"""What the figures share: colours, the sensor field, paths, snapshots, covariance ellipses."""

from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib.patches import Circle, Ellipse

from ..log import RunLog

COLORS = {"desired": "0.55", "nominal": "tab:blue", "truth": "tab:red", "estimate": "tab:green"}
DPI = 150


def sensor_field(ax: Any, log: RunLog) -> np.ndarray:
    sensors = np.asarray(log.model["sensors"])
    ax.scatter(sensors[:, 0], sensors[:, 1], marker="x", color="k", s=30, lw=1.2, label="RF sensor", zorder=3)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    return sensors


def paths(ax: Any, log: RunLog, until: int | None = None) -> None:
    k = slice(None, None if until is None else until + 1)
    ax.plot(log.desired[k, 0], log.desired[k, 1], color=COLORS["desired"], lw=1.2, ls=":", label="desired")
    ax.plot(log.nominal[k, 0], log.nominal[k, 1], color=COLORS["nominal"], lw=1.6, label="nominal")
    ax.plot(log.truth[k, 0], log.truth[k, 1], color=COLORS["truth"], lw=1.2, ls="--", label="true")
    ax.plot(log.estimate[k, 0], log.estimate[k, 1], color=COLORS["estimate"], lw=0.9, alpha=0.8, label="estimate")


def snapshot(ax: Any, log: RunLog, k: int) -> None:
    sensors = sensor_field(ax, log)
    paths(ax, log, until=k)
    heard = log.visible[k]
    ax.scatter(sensors[heard, 0], sensors[heard, 1], s=90, facecolors="none", edgecolors="tab:orange", lw=1.8,
               label="heard", zorder=4)  # fmt: skip
    x, y = log.truth[k, :2] if np.all(np.isfinite(log.truth[k, :2])) else log.estimate[k, :2]  # a recording: no truth
    ax.add_patch(Circle((x, y), log.model["sensing_range"], fill=False, color="tab:orange", lw=1, ls="-."))
    for j in heard:
        ax.plot([x, sensors[j, 0]], [y, sensors[j, 1]], color="tab:orange", lw=0.6, alpha=0.7)
    ax.plot([x], [y], "o", color=COLORS["truth"], ms=6)
    field_limits(ax, sensors, log)
    ax.set_title(f"t = {log.t[k]:.1f} s, {len(heard)} sensors heard")


def field_limits(ax: Any, sensors: np.ndarray, log: RunLog) -> None:
    pts = np.vstack([sensors, log.truth[:, :2], log.nominal[:, :2], log.estimate[:, :2]])
    pts = pts[np.all(np.isfinite(pts), axis=1)]  # a replayed recording has no nominal, maybe no truth
    lo, hi = pts.min(axis=0) - 1.0, pts.max(axis=0) + 1.0
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])


def ellipse(P: np.ndarray, center: np.ndarray) -> Ellipse:
    """The 2-sigma ellipse of the position block of P."""
    vals, vecs = np.linalg.eigh(P[:2, :2])
    vals = np.maximum(vals, 0.0)
    angle = float(np.degrees(np.arctan2(vecs[1, 1], vecs[0, 1])))
    xy = (float(center[0]), float(center[1]))
    return Ellipse(xy, 4 * np.sqrt(vals[1]), 4 * np.sqrt(vals[0]), angle=angle, fill=False, color="tab:green")
