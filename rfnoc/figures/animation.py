"""One run replayed as an animation (the front, :func:`rfnoc.figures.animate`, writes it as a GIF)."""

from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib.animation import FuncAnimation
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from ..log import RunLog
from .common import COLORS, ellipse, field_limits, sensor_field


def animation(log: RunLog, seconds_per_frame: float = 1.0) -> tuple[FuncAnimation, int]:
    """The run replayed: robot, estimate with its 2σ ellipse, heard sensors lit, trails; and its
    number of frames (one per ``seconds_per_frame`` simulated seconds)."""

    fig = Figure(figsize=(7, 7))  # no constrained layout: it would be re-solved every frame
    ax = fig.subplots()
    fig.subplots_adjust(left=0.1, right=0.97, bottom=0.08, top=0.94)
    sensors = sensor_field(ax, log)
    field_limits(ax, sensors, log)
    ax.plot(log.nominal[:, 0], log.nominal[:, 1], color=COLORS["nominal"], lw=1, alpha=0.6, label="nominal")
    lit = ax.scatter([], [], s=120, color="tab:orange", alpha=0.6, label="heard", zorder=2)
    (trail,) = ax.plot([], [], color=COLORS["truth"], lw=1.2, label="true")
    (est_trail,) = ax.plot([], [], color=COLORS["estimate"], lw=1, label="estimate")
    (robot,) = ax.plot([], [], "o", color=COLORS["truth"], ms=7)
    (est,) = ax.plot([], [], "s", color=COLORS["estimate"], ms=5)
    ring = Circle((0, 0), log.model["sensing_range"], fill=False, color="tab:orange", ls="-.")
    ax.add_patch(ring)
    ell = ax.add_patch(ellipse(log.covariance[0], log.estimate[0, :2]))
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
        ell = ax.add_patch(ellipse(log.covariance[k], log.estimate[k, :2]))
        ax.set_title(f"t = {log.t[k]:5.1f} s   heard: {len(heard)}")
        return [lit, trail, est_trail, robot, est, ring, ell]

    return FuncAnimation(fig, draw, frames=frames, blit=False), len(frames)
