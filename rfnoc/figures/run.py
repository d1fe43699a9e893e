"""The paper's Fig. 2 of one run: paths, tracking error, wheel speeds and three snapshots."""

from __future__ import annotations

import json
from collections.abc import Sequence

import numpy as np
from matplotlib.figure import Figure

from ..core.kinematics import wrap_angle
from ..log import RunLog
from .common import field_limits, paths, sensor_field, snapshot


def run_figure(log: RunLog, snapshot_times: Sequence[float] | None = None) -> Figure:
    """The paper's Fig. 2: (a) paths, (c) pose error to the nominal, (e) wheel speeds; (b, d, f) snapshots."""
    horizon = float(log.t[-1])
    times = snapshot_times or (min(0.2, horizon), horizon / 2, max(horizon - 1.0, 0.0))
    fig = Figure(figsize=(12, 14), layout="constrained")
    axes = fig.subplots(3, 2)
    ax = axes[0, 0]
    sensors = sensor_field(ax, log)
    paths(ax, log)
    field_limits(ax, sensors, log)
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
        snapshot(ax, log, k)
        ax.set_title(f"({tag}) " + ax.get_title())
    scenario = json.loads(log.metadata["rfnoc.scenario"]["json"])["name"]
    fig.suptitle(f"{scenario}, seed {log.metadata['rfnoc.scenario'].get('seed')}: range {log.model['sensing_range']} m")
    return fig
