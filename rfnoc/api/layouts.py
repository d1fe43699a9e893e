"""Layouts before deployment from Python: ``rfnoc.map`` (bound maps over the field) and ``rfnoc.design``
(sensor positions chosen for the nominal path), their files and figures."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from .. import checks
from ..layouts import FieldMap, Layout
from ..scenario import Scenario
from .runs import read

Bounds = tuple[float, float, float, float]


def map(  # noqa: A001 - rfnoc.map, as the command is named
    scenario: str | Path | Scenario, resolution: float = 0.1, bounds: Bounds | None = None,
    overrides: dict[str, Any] | None = None,
) -> FieldMap:  # fmt: skip
    """The bound maps of a scenario's layout over its field (:func:`rfnoc.layouts.field_map`):
    ``resolution`` m, ``bounds`` (x0, x1, y0, y1) m or the sensors' and the path's box with a margin."""
    from ..layouts import field_map

    return field_map(read(scenario, overrides)[0], checks.number(resolution, "resolution"), bounds)


def design(
    scenario: str | Path | Scenario, sensors: int, candidates: str | Path | np.ndarray = "grid:1.0",
    objective: str = "worst", bounds: Bounds | None = None, overrides: dict[str, Any] | None = None,
) -> Layout:  # fmt: skip
    """``sensors`` positions out of ``candidates`` (``"grid:SPACING"``, a CSV file of x, y, or an array)
    minimising the ``objective`` ("worst" or "mean") single-fix bound along the nominal path
    (:func:`rfnoc.layouts.design`)."""
    from ..layouts import design as choose

    return choose(read(scenario, overrides)[0], sensors, candidates, objective, bounds)


def designed_scenario(scenario: Scenario, layout: Layout) -> Scenario:
    """The scenario with the layout's sensors."""
    return scenario.override({"sensors": layout.sensors_block()})


def write_layout(layout: Layout, path: str | Path, force: bool = False) -> Path:
    """The layout's ``sensors:`` block as YAML (for a scenario, or ``--set sensors=@FILE``), atomically."""
    import yaml

    from ..files import write_file

    v = layout.values
    head = (f"# rfnoc design: {len(layout.ids)} sensors, {layout.objective} single-fix bound along the nominal "
            f"{v['designed']:.4g} m (the scenario's layout {v['scenario']:.4g} m, a regular grid {v['grid']:.4g} m, "
            f"every candidate {v['every candidate']:.4g} m)\n")  # fmt: skip
    return write_file(
        Path(path),
        head + yaml.safe_dump({"sensors": layout.sensors_block()}, sort_keys=False, default_flow_style=None),
        force,
    )


def write_map(field_map: FieldMap, path: str | Path, fmt: str, force: bool = False) -> Path:
    """The map's arrays as ``.npz`` (``fmt`` "npz") or JSON (infinite bounds as null), atomically."""
    import io

    from ..files import write_file

    arrays = field_map.arrays()
    if fmt == "npz":
        buf = io.BytesIO()
        np.savez_compressed(buf, allow_pickle=False, **arrays)
        return write_file(Path(path), buf.getvalue(), force)
    return write_file(Path(path), map_json(field_map), force)


def map_json(field_map: FieldMap) -> str:
    def plain(a: np.ndarray) -> Any:
        if a.dtype.kind == "f":
            out = a.astype(object)
            out[~np.isfinite(a)] = None
            return out.tolist()
        return a.tolist()

    summary = {k: (v if np.isfinite(v) else None) for k, v in field_map.summary().items()}
    return json.dumps({"summary": summary, **{k: plain(v) for k, v in field_map.arrays().items()}})


def map_figure(field_map: FieldMap, path: str | Path, force: bool = False) -> Path:
    """The map's figure (:func:`rfnoc.figures.map_figure`) as a PNG file, atomically."""
    from .. import figures

    return figures.save(figures.map_figure(field_map), checks.path(path, "path"), checks.flag(force, "force"))


def design_figure(scenario: Scenario, layout: Layout, path: str | Path, force: bool = False) -> Path:
    """The layout on the bound map of ``scenario`` with its sensors, over the candidates' field
    (:func:`rfnoc.figures.design_figure`), as a PNG file, atomically."""
    from .. import figures
    from ..layouts import field_map

    m = field_map(designed_scenario(scenario, layout), 0.1, layout.bounds)
    fig = figures.design_figure(layout, m)
    return figures.save(fig, checks.path(path, "path"), checks.flag(force, "force"))
