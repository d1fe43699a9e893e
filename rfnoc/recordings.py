"""Recorded runs and RSS measurements as CSV: what ``rfnoc replay`` and ``rfnoc calibrate`` read
and ``rfnoc export`` writes (the formats are in the README's "Sensing models").

- A **recording**: ``t`` (s, increasing), the inputs as wheel speeds ``uR, uL`` (rad/s, row k held
  from t_k to t_k+1; the last row's are not used) or odometry increments ``dx, dy, dtheta`` (robot
  frame, row k the motion from t_k-1 to t_k; the first row's are not used), one ``rss_<id>`` column
  per sensor (empty or NaN: not heard) and optionally the true pose ``x, y, theta``.
- **Measurements**: ``x, y`` (receiver position, m) and the ``rss_<id>`` columns; a recording with
  its truth is also a measurement file (its other columns are ignored).
- **Sensors**: ``id, x, y[, z]`` (z: height above the receiver's antenna, m).

Numbers are written with Python's shortest round-trip repr, so a file read back gives the same
floats to the bit.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .core.kinematics import Robot, odometry_wheel_speeds

WHEELS, ODOMETRY, TRUTH = ("uR", "uL"), ("dx", "dy", "dtheta"), ("x", "y", "theta")


class CsvError(ValueError):
    """A CSV file that does not hold what its format says, naming the file, line and column."""


@dataclass(frozen=True)
class Table:
    """A CSV file's numeric columns: values ``[rows]`` by name (NaN for an empty cell)."""

    path: Path
    columns: dict[str, np.ndarray]

    @property
    def rss_ids(self) -> list[str]:
        return [c.removeprefix("rss_") for c in self.columns if c.startswith("rss_")]

    def rss(self) -> np.ndarray:
        """``[rows, S]`` readings in column order, NaN where nothing was heard."""
        return np.column_stack([self.columns[f"rss_{i}"] for i in self.rss_ids])

    def require_complete(self, names: Sequence[str], rows: slice = slice(None)) -> None:
        for name in names:
            v = self.columns[name][rows]
            bad = np.flatnonzero(~np.isfinite(v))
            if bad.size:
                line = int(bad[0]) + (rows.start or 0) + 2
                raise CsvError(f"{self.path}:{line}: column {name!r} is empty or not finite")


def read_table(
    path: Path, allowed: Sequence[str], what: str, text_columns: Sequence[str] = ()
) -> tuple[Table, dict[str, list[str]]]:
    """Read ``path`` (a header, then rows): the columns in ``allowed`` or ``rss_<id>`` as numbers, those
    in ``text_columns`` as text. Unknown columns, ragged rows and non-numbers are :class:`CsvError`."""
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise CsvError(f"{path}: no such file") from None
    except UnicodeDecodeError:
        raise CsvError(f"{path}: not a text (UTF-8) CSV file") from None
    reader = csv.reader(io.StringIO(text))
    header = [h.strip() for h in next(reader, [])]
    if not header or header == [""]:
        raise CsvError(f"{path}: empty: {what} needs a header line")
    unknown = [h for h in header if h not in allowed and h not in text_columns and not h.startswith("rss_")]
    if unknown:
        raise CsvError(f"{path}: unknown column(s) {', '.join(map(repr, unknown))}; {what} has "
                       f"{', '.join([*text_columns, *allowed])} and rss_<id>")  # fmt: skip
    twice = sorted({h for h in header if header.count(h) > 1})
    if twice:
        raise CsvError(f"{path}: column(s) {', '.join(map(repr, twice))} given twice")
    values: dict[str, list[float]] = {h: [] for h in header if h not in text_columns}
    texts: dict[str, list[str]] = {h: [] for h in header if h in text_columns}
    for row in reader:
        if not row or all(not c.strip() for c in row):
            continue
        line = reader.line_num
        if len(row) != len(header):
            raise CsvError(f"{path}:{line}: {len(row)} fields where the header has {len(header)}")
        for name, cell in zip(header, row, strict=True):
            cell = cell.strip()
            if name in texts:
                texts[name].append(cell)
                continue
            try:
                values[name].append(float(cell) if cell else math.nan)
            except ValueError:
                raise CsvError(f"{path}:{line}: column {name!r}: {cell!r} is not a number") from None
    return Table(path, {k: np.array(v, dtype=float) for k, v in values.items()}), texts


@dataclass(frozen=True)
class Recording:
    """A recorded run on its own sample times ``t`` ``[N+1]``: the wheel speeds held over each step
    ``[N, 2]`` (from odometry when the file gave increments), the readings ``[N+1, S]`` (NaN: not
    heard) in sensor id order, and the true pose ``[N+1, 3]`` or None."""

    path: Path
    t: np.ndarray
    control: np.ndarray
    readings: np.ndarray
    truth: np.ndarray | None
    inputs: str  # "wheel speeds" or "odometry"

    @property
    def dt(self) -> np.ndarray:
        return np.diff(self.t)


def read_recording(path: Path, robot: Robot, sensors: int) -> Recording:
    """Read a recording for a scenario with ``sensors`` sensors, whose ids are their indices 0..S-1
    (the scenario's order); odometry increments are turned into wheel speeds with ``robot``."""
    table, _ = read_table(path, ("t", *WHEELS, *ODOMETRY, *TRUTH), "a recording")
    cols = table.columns
    if "t" not in cols:
        raise CsvError(f"{path}: no column 't' (sample time, s)")
    t = cols["t"]
    if t.size < 2:
        raise CsvError(f"{path}: {t.size} sample(s); a recording needs at least two")
    table.require_complete(["t"])
    steps = np.diff(t)
    if np.any(steps <= 0):
        k = int(np.argmax(steps <= 0))
        raise CsvError(f"{path}:{k + 3}: t = {t[k + 1]:g} s does not follow {t[k]:g} s: sample times must increase")
    if t[0] < 0:
        raise CsvError(f"{path}:2: t = {t[0]:g} s: sample times start at 0 or later")
    wheels, odometry = [c in cols for c in WHEELS], [c in cols for c in ODOMETRY]
    if all(wheels) == all(odometry) or (any(wheels) and not all(wheels)) or (any(odometry) and not all(odometry)):
        found = ", ".join(c for c in (*WHEELS, *ODOMETRY) if c in cols) or "neither"
        raise CsvError(f"{path}: give the inputs as wheel speeds (uR, uL) or as odometry increments "
                       f"(dx, dy, dtheta), one of the two in full; found {found}")  # fmt: skip
    if all(wheels):
        table.require_complete(WHEELS, slice(0, t.size - 1))
        control, inputs = np.column_stack([cols["uR"], cols["uL"]])[:-1], "wheel speeds"
    else:
        table.require_complete(ODOMETRY, slice(1, None))
        increments = np.column_stack([cols[c] for c in ODOMETRY])[1:]
        control, inputs = odometry_wheel_speeds(robot, increments, steps), "odometry"
    given = [c for c in TRUTH if c in cols]
    if given and len(given) < 3:
        raise CsvError(f"{path}: the true pose needs x, y and theta; only {', '.join(given)} given")
    truth = None
    if given:
        table.require_complete(TRUTH)
        truth = np.column_stack([cols[c] for c in TRUTH])
    ids = table.rss_ids
    want = [str(j) for j in range(sensors)]
    if sorted(ids, key=lambda i: (len(i), i)) != want:
        raise CsvError(f"{path}: rss columns {', '.join('rss_' + i for i in ids) or 'none'}; the scenario has "
                       f"{sensors} sensors, named by their index: rss_0 .. rss_{sensors - 1}")  # fmt: skip
    readings = np.column_stack([cols[f"rss_{j}"] for j in want])
    readings[~np.isfinite(readings)] = np.nan
    return Recording(path, t, control, readings, truth, inputs)


@dataclass(frozen=True)
class Sensors:
    ids: list[str]
    positions: np.ndarray  # [S, 2], m
    heights: np.ndarray  # [S], m above the receiver's antenna


def read_sensors(path: Path) -> Sensors:
    table, texts = read_table(path, ("x", "y", "z"), "a sensors file", text_columns=("id",))
    cols = table.columns
    missing = [c for c in ("x", "y") if c not in cols] + ([] if "id" in texts else ["id"])
    if missing:
        raise CsvError(f"{path}: no column(s) {', '.join(missing)}; a sensors file has id, x, y[, z]")
    ids = texts["id"]
    if not ids:
        raise CsvError(f"{path}: lists no sensor")
    if "" in ids:
        raise CsvError(f"{path}:{ids.index('') + 2}: column 'id' is empty")
    dup = sorted({i for i in ids if ids.count(i) > 1})
    if dup:
        raise CsvError(f"{path}: sensor id(s) {', '.join(dup)} listed twice")
    table.require_complete([c for c in ("x", "y", "z") if c in cols])
    z = cols.get("z", np.zeros(len(ids)))
    if np.any(z < 0):
        raise CsvError(f"{path}:{int(np.argmax(z < 0)) + 2}: column 'z' is negative; it is the sensor's height "
                       "above the receiver's antenna")  # fmt: skip
    return Sensors(ids, np.column_stack([cols["x"], cols["y"]]), z)


@dataclass(frozen=True)
class Measurements:
    """Receiver positions ``[M, 2]`` and readings ``[M, S]`` (NaN: not heard) of the sensors ``ids``."""

    position: np.ndarray
    ids: list[str]
    rss: np.ndarray


def read_measurements(path: Path) -> Measurements:
    table, _ = read_table(path, ("x", "y", "t", "theta", *WHEELS, *ODOMETRY), "a measurements file")
    if "x" not in table.columns or "y" not in table.columns:
        raise CsvError(f"{path}: no columns x, y (the receiver's position, m)")
    if not table.rss_ids:
        raise CsvError(f"{path}: no rss_<id> column")
    table.require_complete(["x", "y"])
    rss = table.rss()
    rss[~np.isfinite(rss)] = np.nan
    return Measurements(np.column_stack([table.columns["x"], table.columns["y"]]), table.rss_ids, rss)


def _cell(v: float) -> str:
    return repr(float(v)) if math.isfinite(v) else ""


def recording_csv(t: np.ndarray, control: np.ndarray, readings: np.ndarray, heard: np.ndarray,
                  truth: np.ndarray | None) -> str:  # fmt: skip
    """A run as a recording: wheel speeds (the last row's empty), readings where heard, the truth."""
    S = readings.shape[1]
    header = ["t", *WHEELS, *(f"rss_{j}" for j in range(S)), *(TRUTH if truth is not None else ())]
    lines = [",".join(header)]
    for k in range(t.size):
        u = control[k] if k < control.shape[0] else (math.nan, math.nan)
        z = np.where(heard[k], readings[k], math.nan)
        row = [t[k], *u, *z, *(truth[k] if truth is not None else ())]
        lines.append(",".join(_cell(v) for v in row))
    return "\n".join(lines) + "\n"


def measurements_csv(position: np.ndarray, readings: np.ndarray, heard: np.ndarray) -> str:
    S = readings.shape[1]
    lines = [",".join(["x", "y", *(f"rss_{j}" for j in range(S))])]
    for p, z, h in zip(position, readings, heard, strict=True):
        lines.append(",".join(_cell(v) for v in (*p, *np.where(h, z, math.nan))))
    return "\n".join(lines) + "\n"


def sensors_csv(positions: np.ndarray, heights: np.ndarray) -> str:
    lines = ["id,x,y,z"] + [f"{j},{_cell(p[0])},{_cell(p[1])},{_cell(h)}" for j, (p, h) in
                            enumerate(zip(positions, heights, strict=True))]  # fmt: skip
    return "\n".join(lines) + "\n"
