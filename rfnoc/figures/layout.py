"""Figures of a sensor layout before it is deployed: the bound maps of ``rfnoc map`` and the layouts
of ``rfnoc design``."""

from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib.colors import LogNorm
from matplotlib.figure import Figure

from ..layouts import FieldMap, Layout
from .common import COLORS, DPI

CAP = 5.0  # m: bounds above this share the top colour (a fix that poor is no fix worth the name)


def _sensors(ax: Any, positions: np.ndarray, ids: list[str] | None, **kw: Any) -> None:
    ax.scatter(positions[:, 0], positions[:, 1], marker="x", color=kw.pop("color", "k"), s=30, lw=1.2, zorder=4, **kw)
    if ids is not None and len(ids) <= 60:
        for (x, y), i in zip(positions, ids, strict=True):
            ax.annotate(i, (x, y), xytext=(3, 3), textcoords="offset points", fontsize=6, zorder=5)


def _bound_panel(fig: Figure, ax: Any, m: FieldMap, values: np.ndarray, title: str) -> None:
    extent = (m.x[0] - m.resolution / 2, m.x[-1] + m.resolution / 2, m.y[0] - m.resolution / 2,
              m.y[-1] + m.resolution / 2)  # fmt: skip
    shown = np.where(np.isfinite(values), np.clip(values, 1e-3, CAP), np.nan)
    low = max(float(np.nanmin(shown)) if np.isfinite(shown).any() else 0.01, 1e-3)
    im = ax.imshow(shown, origin="lower", extent=extent, cmap="viridis", norm=LogNorm(low, CAP), aspect="equal")
    blind = (~np.isfinite(values)).astype(float)
    if blind.any():  # no fix: hatched
        ax.contourf(m.x, m.y, blind, levels=[0.5, 1.5], colors="none", hatches=["////"], zorder=2)
        ax.contour(m.x, m.y, blind, levels=[0.5], colors="0.3", linewidths=0.6, zorder=2)
    fig.colorbar(im, ax=ax, shrink=0.85, label=f"bound of one fix (m, capped at {CAP:g})")
    ax.plot(m.path[:, 0], m.path[:, 1], color="w", lw=2.4, zorder=3)
    ax.plot(m.path[:, 0], m.path[:, 1], color=COLORS["nominal"], lw=1.4, zorder=3, label="nominal")
    _sensors(ax, m.sensors, m.sensor_ids)
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def map_figure(m: FieldMap) -> Figure:
    """Four panels: sensors expected heard, the readings-only bound, the bound with the heard set (hatched:
    no fix), and along the nominal the single-fix bounds beside the readings-only PCRB."""
    fig = Figure(figsize=(11.5, 9.5), dpi=DPI, layout="constrained")
    axes = fig.subplots(2, 2)
    extent = (m.x[0] - m.resolution / 2, m.x[-1] + m.resolution / 2, m.y[0] - m.resolution / 2,
              m.y[-1] + m.resolution / 2)  # fmt: skip
    ax = axes[0, 0]
    im = ax.imshow(m.expected_heard, origin="lower", extent=extent, cmap="magma", aspect="equal")
    fig.colorbar(im, ax=ax, shrink=0.85, label="sensors heard, expected (sum of P_d)")
    cs = ax.contour(m.x, m.y, m.at_least[1], levels=[0.5], colors="c", linewidths=1.0)
    ax.clabel(cs, fmt={0.5: "P(>= 2 heard) = 0.5"}, fontsize=6)
    ax.plot(m.path[:, 0], m.path[:, 1], color=COLORS["nominal"], lw=1.4)
    _sensors(ax, m.sensors, m.sensor_ids, color="w")
    ax.set_title("what the robot will hear", fontsize=9)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    _bound_panel(fig, axes[0, 1], m, m.readings_bound, "one sample's readings: sqrt(tr J_z^-1)")
    _bound_panel(fig, axes[1, 0], m, m.bound, "readings and heard set: sqrt(tr (J_z + J_heard)^-1)")
    ax = axes[1, 1]
    ax.semilogy(m.path_t, np.clip(m.path_readings_bound, None, 1e3), color="tab:orange", label="one fix, readings")
    ax.semilogy(m.path_t, np.clip(m.path_bound, None, 1e3), color="tab:red", ls="--", label="one fix, with heard set")
    ax.semilogy(m.path_t, m.pcrb, color="k", label="PCRB along the nominal (readings)")
    blind = ~np.isfinite(m.path_bound)
    if blind.any():
        ax.fill_between(m.path_t, 0, 1, where=blind, transform=ax.get_xaxis_transform(), color="0.85",
                        hatch="////", edgecolor="0.5", lw=0, label="no fix from one sample")  # fmt: skip
    ax.set_xlabel("t (s)")
    ax.set_ylabel("position bound (m)")
    ax.set_title("along the nominal path", fontsize=9)
    ax.legend(fontsize=7)
    return fig


def design_figure(layout: Layout, m: FieldMap) -> Figure:
    """The designed layout on its bound map (``m``, the map of the designed scenario), the candidates
    and the regular grid it is compared with; and the bound along the path for each layout."""
    fig = Figure(figsize=(12, 5.2), dpi=DPI, layout="constrained")
    a, b = fig.subplots(1, 2, width_ratios=[1.1, 1])
    _bound_panel(fig, a, m, m.bound, f"designed: {len(layout.ids)} sensors, {layout.objective} bound "
                 f"{layout.values['designed']:.3g} m")  # fmt: skip
    a.scatter(layout.candidates[:, 0], layout.candidates[:, 1], s=2, color="0.6", zorder=1, label="candidates")
    a.scatter(layout.grid[:, 0], layout.grid[:, 1], marker="+", color="tab:red", s=30, zorder=4, label="grid")
    a.legend(fontsize=7, loc="upper right")
    t = layout.path_t
    for name, style in (("designed", "-"), ("scenario", ":"), ("grid", "--"), ("every candidate", "-.")):
        v = layout.path_bounds[name]
        b.semilogy(t, np.clip(v, None, 1e3), ls=style, label=f"{name}: {layout.values[name]:.3g} m")
    b.set_xlabel("t along the nominal (s)")
    b.set_ylabel("bound of one fix (m; no fix drawn at 1000)")
    b.set_title(f"{layout.objective} bound along the path", fontsize=9)
    b.legend(fontsize=7)
    return fig
