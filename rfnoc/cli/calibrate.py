"""``rfnoc calibrate``: the sensing models fitted to RSS measurements."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Annotated

import typer

from .app import err, fail, out
from .errors import command, said
from .tables import calibration_table


@command("calibrate")
def calibrate_command(
    measurements: Annotated[
        Path, typer.Argument(help="CSV: x, y (receiver, m) and rss_<id> (dBm) or mw_<id> (mW); empty: not heard")
    ],
    sensors: Annotated[Path, typer.Option(help="CSV: id, x, y[, z] (z: height above the receiver's antenna, m)")],
    out_path: Annotated[
        Path | None, typer.Option("--out", help="write the sensing: block for a scenario to this YAML file")
    ] = None,
    model: Annotated[str, typer.Option(help="the fit --out writes: log_distance or quartic")] = "log_distance",
    ref_distance: Annotated[float, typer.Option(help="d0 of rss_at_ref, m")] = 1.0,
    offsets: Annotated[bool, typer.Option(help="also fit each sensor's calibration offset (dB)")] = False,
    quantization: Annotated[
        float | None, typer.Option(help="the readings' rounding step, dB (0: none) \\[default: detected]")
    ] = None,
    plot: Annotated[Path | None, typer.Option(help="write the goodness-of-fit figure into this directory")] = None,
    format_: Annotated[str, typer.Option("--format", help="table or json (to stdout)")] = "table",
    force: Annotated[bool, typer.Option(help="overwrite existing output files")] = False,
    allow_large: Annotated[bool, typer.Option(help="read CSV files larger than 256 MiB")] = False,
) -> None:
    """Fit the log-distance and the paper's quartic sensing models to RSS measurements.

    log_distance by maximum likelihood, its misses explained by packet loss and by censoring below the sensitivity;
    the quartic by least squares in mW. --out writes the sensing: block of a scenario."""
    from .. import api

    if model not in ("log_distance", "quartic"):
        fail(f"--model must be log_distance or quartic, not {model!r}")
    if format_ not in ("table", "json"):
        fail(f"--format must be table or json, not {format_!r}")
    if not (math.isfinite(ref_distance) and ref_distance > 0):
        fail(f"--ref-distance must be a finite distance above 0 m, not {ref_distance:g}")
    if quantization is not None and not 0 <= quantization <= api.MAX_QUANTIZATION:
        fail(f"--quantization must be 0 (not rounded) or a step of at most {api.MAX_QUANTIZATION:g} dB, "
             f"not {quantization:g}")  # fmt: skip
    figure = None if plot is None else plot / f"{measurements.stem}-calibration.png"
    with said(values=True):
        if figure is not None:
            api.check_figures()
        api.check_targets([out_path, figure], force)  # refused now, not after the fit
        cal = api.calibrate(measurements, sensors, ref_distance, quantization, offsets, allow_large=allow_large)
    if out_path is not None and model == "log_distance" and cal.log_distance is None:
        fail(f"{measurements}: {' '.join(cal.notes)}: --out can write the quartic's block: pass --model quartic")
    if format_ == "json":
        print(json.dumps(cal.to_json()))
    else:
        out.print(calibration_table(cal))
    listing = out if format_ == "table" else err
    with said(writing="the output"):
        if out_path is not None:
            listing.print(str(cal.write_block(out_path, model, force)), highlight=False)  # type: ignore[arg-type]
        if figure is not None:
            listing.print(str(api.calibration_figure(cal, figure, force)), highlight=False)
