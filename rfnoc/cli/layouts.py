"""``rfnoc map`` and ``rfnoc design``: what a layout lets the robot hear and fix, before it is deployed."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated

import typer

from .. import api
from .app import err, fail, out
from .errors import OptionError, command, said
from .options import single_values
from .tables import design_table, map_table

SET_HELP = "change a field: dotted.path=value (repeatable)"


def bounds_of(text: str | None) -> tuple[float, float, float, float] | None:
    if text is None:
        return None
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        values = []
    if len(values) != 4 or not all(math.isfinite(v) for v in values) or not (values[0] < values[1]
                                                                            and values[2] < values[3]):  # fmt: skip
        raise OptionError(f"--bounds {text!r}: write X0,X1,Y0,Y1 in m, with X0 < X1 and Y0 < Y1")
    return values[0], values[1], values[2], values[3]


@command("map")
def map_command(
    scenario: Annotated[Path, typer.Argument(help="scenario YAML file, or a shipped scenario's name")],
    resolution: Annotated[float, typer.Option(help="grid spacing, m")] = 0.1,
    bounds: Annotated[
        str | None, typer.Option(help="X0,X1,Y0,Y1 in m \\[default: the sensors and the path, and half the range]")
    ] = None,
    plot: Annotated[Path | None, typer.Option(help="write the map figure into this directory")] = None,
    format_: Annotated[str, typer.Option("--format", help="table (to stdout), json or npz (to --out)")] = "table",
    out_path: Annotated[Path | None, typer.Option("--out", help="json or npz: the file for the maps' arrays")] = None,
    force: Annotated[bool, typer.Option(help="overwrite existing output files")] = False,
    set_: Annotated[list[str] | None, typer.Option("--set", help=SET_HELP)] = None,
) -> None:
    """Map over the field how many sensors the robot hears and how well one sample fixes its position.

    The bound of a single fix, sqrt(tr J^-1), from the Fisher information of one sample's readings
    (P_d-weighted, as the PCRB's J_z) and of its heard set, with the nominal path and its PCRB."""
    if format_ not in ("table", "json", "npz"):
        fail(f"--format must be table, json or npz, not {format_!r}")
    if format_ == "npz" and out_path is None:
        fail("--format npz writes a file: give --out FILE.npz")
    if not (math.isfinite(resolution) and resolution > 0):
        fail(f"--resolution must be a positive number of m, not {resolution:g}")
    figure = None if plot is None else plot / f"{Path(scenario).stem}-map.png"
    with said(scenario, values=True):
        if figure is not None:
            api.check_figures()
        api.check_targets([out_path, figure], force)
        m = api.map(scenario, resolution, bounds_of(bounds), overrides=single_values(set_))
    if format_ == "table":
        out.print(map_table(m, str(scenario)))
    elif out_path is None:
        print(api.map_json(m))
    listing = out if format_ == "table" else err
    with said(writing="the output"):
        if out_path is not None:
            listing.print(str(api.write_map(m, out_path, format_, force)), highlight=False)
        if figure is not None:
            listing.print(str(api.map_figure(m, figure, force)), highlight=False)


@command("design")
def design_command(
    scenario: Annotated[Path, typer.Argument(help="scenario YAML file, or a shipped scenario's name")],
    sensors: Annotated[int, typer.Option(min=1, help="how many sensors to place")],
    candidates: Annotated[
        str, typer.Option(help="grid:SPACING (m, over the map's bounds) or a CSV file with columns x, y")
    ] = "grid:1.0",
    objective: Annotated[str, typer.Option(help="worst or mean single-fix bound along the nominal path")] = "worst",
    bounds: Annotated[str | None, typer.Option(help="X0,X1,Y0,Y1 in m: where grid candidates go")] = None,
    out_path: Annotated[Path | None, typer.Option("--out", help="write the sensors: block to this YAML file")] = None,
    plot: Annotated[Path | None, typer.Option(help="write the design figure into this directory")] = None,
    force: Annotated[bool, typer.Option(help="overwrite existing output files")] = False,
    set_: Annotated[list[str] | None, typer.Option("--set", help=SET_HELP)] = None,
) -> None:
    """Choose SENSORS positions out of the candidates so that one sample fixes the position well all along
    the nominal path (greedy, then swaps); compared with the scenario's layout, a regular grid of as many
    sensors, and every candidate at once (a bound no choice beats)."""
    if objective not in ("worst", "mean"):
        fail(f"--objective must be worst or mean, not {objective!r}")
    if not candidates.startswith("grid:") and not Path(candidates).is_file():
        fail(f"--candidates {candidates!r}: neither grid:SPACING nor a file")
    figure = None if plot is None else plot / f"{Path(scenario).stem}-design.png"
    with said(scenario, values=True):
        if figure is not None:
            api.check_figures()
        api.check_targets([out_path, figure], force)
        sc = api.load(scenario, single_values(set_))
        layout = api.design(sc, sensors, candidates, objective, bounds_of(bounds))
    out.print(design_table(layout, str(scenario)))
    with said(writing="the output"):
        if out_path is not None:
            out.print(str(api.write_layout(layout, out_path, force)), highlight=False)
        if figure is not None:
            out.print(str(api.design_figure(sc, layout, figure, force)), highlight=False)
