"""Recorded runs and RSS measurements as CSV: what ``rfnoc replay`` and ``rfnoc calibrate`` read
and ``rfnoc export`` writes (the formats are in the README's "Sensing models").

- A **recording**: ``t`` (s, increasing), the inputs as wheel speeds ``uR, uL`` (rad/s, row k held
  from t_k to t_k+1; the last row's are not used) or odometry increments ``dx, dy, dtheta`` (robot
  frame, row k the motion from t_k-1 to t_k; the first row's are not used), one reading column per
  sensor (empty or NaN: not heard) and optionally the true pose ``x, y, theta``.
- **Measurements**: ``x, y`` (receiver position, m) and the reading columns; a recording with its
  truth is also a measurement file (its other columns are ignored).
- **Sensors**: ``id, x, y[, z]`` (z: height above the receiver's antenna, m; negative below it).

Readings are ``rss_<id>`` in dBm (what radios report) or ``mw_<id>`` in mW (a linear power, the
unit of the paper's quartic model, which may be negative with its Gaussian noise), never both in
one file: the column names carry the unit. Numbers are decimal (``-50``, ``1.5e-3``); ``inf``,
non-ASCII digits and ``_`` groupings are refused, not read. Numbers are written with Python's
shortest round-trip repr, so a file read back gives the same floats to the bit.
"""

from __future__ import annotations

import csv
import io
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .core.kinematics import Robot, odometry_wheel_speeds
from .errors import CsvError, ReplayError
from .files import destination, write_file
from .scenario.sensing import ID

WHEELS, ODOMETRY, TRUTH = ("uR", "uL"), ("dx", "dy", "dtheta"), ("x", "y", "theta")
UNITS = {"rss_": "dBm", "mw_": "mW"}  # a reading column's prefix names its unit
PLAUSIBLE = {"dBm": (-200.0, 60.0), "mW": (-1e6, 1e6)}  # -200 dBm is far below thermal noise; 60 dBm is 1 kW
MAX_CSV_BYTES = 256 << 20  # larger is a wrong path (/dev/zero, a log); allow_large reads it anyway
_DECIMAL = re.compile(r"[-+]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][-+]?[0-9]+)?", re.ASCII)
_NOT_HEARD = ("", "nan", "NaN", "NAN")


def column_unit(column: str) -> str | None:
    """The unit of a reading column (``rss_3``: dBm), None for a column that holds no reading."""
    return next((unit for prefix, unit in UNITS.items() if column.startswith(prefix)), None)


def prefix_of(unit: str) -> str:
    """The column prefix of readings in ``unit`` (dBm: ``rss_``)."""
    return next(p for p, u in UNITS.items() if u == unit)


def to_unit(z: np.ndarray, unit: str, wanted: str, where: str) -> np.ndarray:
    """Readings (NaN: not heard) converted from ``unit`` to ``wanted`` (dBm <-> mW); a reading of 0 mW
    or less, which has no dBm value, is a :class:`CsvError` naming ``where``."""
    if unit == wanted:
        return z
    if wanted == "mW":
        return 10.0 ** (z / 10.0)
    bad = np.isfinite(z) & ~(z > 0)
    if np.any(bad):
        raise CsvError(f"{where}: {int(bad.sum())} reading(s) of 0 mW or less (the first {z[bad][0]:g} mW) have no "
                       "value in dBm, which this model needs")  # fmt: skip
    with np.errstate(invalid="ignore"):
        return 10.0 * np.log10(z)


def read_text(path: Path, allow_large: bool = False) -> str:
    """A CSV file's text (at most :data:`MAX_CSV_BYTES` unless ``allow_large``), or a CsvError saying why not."""
    try:
        if path.is_dir():
            raise CsvError(f"{path}: is a directory, not a CSV file")
        with open(path, "rb") as f:
            data = f.read() if allow_large else f.read(MAX_CSV_BYTES + 1)
    except FileNotFoundError:
        raise CsvError(f"{path}: no such file") from None
    except OSError as e:
        raise CsvError(f"{path}: cannot be read: {e.strerror or e}") from None
    if len(data) > MAX_CSV_BYTES and not allow_large:
        raise CsvError(f"{path}: larger than {MAX_CSV_BYTES >> 20} MiB: not a recording or measurements file? "
                       "(allow_large, --allow-large, reads it anyway)")  # fmt: skip
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise CsvError(f"{path}: not a text (UTF-8) CSV file") from None


@dataclass(frozen=True)
class Table:
    """A CSV file's numeric columns: values ``[rows]`` by name (NaN for an empty cell)."""

    path: Path
    columns: dict[str, np.ndarray]
    unit: str = "dBm"  # of the readings

    @property
    def prefix(self) -> str:
        return prefix_of(self.unit)

    @property
    def rss_ids(self) -> list[str]:
        return [c.removeprefix(self.prefix) for c in self.columns if c.startswith(self.prefix)]

    def rss(self) -> np.ndarray:
        """``[rows, S]`` readings in column order (in :attr:`unit`), NaN where nothing was heard."""
        return np.column_stack([self.columns[self.prefix + i] for i in self.rss_ids])

    def require_complete(self, names: Sequence[str], rows: slice = slice(None)) -> None:
        for name in names:
            v = self.columns[name][rows]
            bad = np.flatnonzero(~np.isfinite(v))
            if bad.size:
                line = int(bad[0]) + (rows.start or 0) + 2
                raise CsvError(f"{self.path}:{line}: column {name!r} is empty or not finite")


def read_table(
    path: Path, allowed: Sequence[str], what: str, text_columns: Sequence[str] = (), readings: bool = True,
    allow_large: bool = False, hint: str = "",
) -> tuple[Table, dict[str, list[str]]]:  # fmt: skip
    """Read ``path`` (a header, then rows): the columns in ``allowed`` (and, with ``readings``, the reading
    columns ``rss_<id>`` or ``mw_<id>``) as decimal numbers, those in ``text_columns`` as text. Unknown
    columns, ragged rows, non-numbers, infinities and implausible readings are :class:`CsvError`
    (``hint`` ends the unknown columns' message)."""
    reader = csv.reader(io.StringIO(read_text(path, allow_large)))
    header = [h.strip() for h in next(reader, [])]
    if not header or header == [""]:
        raise CsvError(f"{path}: empty: {what} needs a header line")
    is_reading = [readings and column_unit(h) is not None for h in header]
    known = {*allowed, *text_columns}
    unknown = [h for h, r in zip(header, is_reading, strict=True) if h not in known and not r]
    if unknown:
        more = (" and rss_<id> (dBm) or mw_<id> (mW)" if readings else "") + hint
        raise CsvError(f"{path}: unknown column(s) {', '.join(map(repr, unknown))}; {what} has "
                       f"{', '.join([*text_columns, *allowed])}{more}")  # fmt: skip
    twice = sorted({h for h in header if header.count(h) > 1})
    if twice:
        raise CsvError(f"{path}: column(s) {', '.join(map(repr, twice))} given twice")
    units = sorted({str(column_unit(h)) for h, r in zip(header, is_reading, strict=True) if r})
    if len(units) > 1:
        raise CsvError(f"{path}: readings in dBm (rss_<id>) and in mW (mw_<id>) at once; give one unit")
    unit = units[0] if units else "dBm"
    low, high = PLAUSIBLE[unit]
    values: dict[str, list[float]] = {h: [] for h in header if h not in text_columns}
    texts: dict[str, list[str]] = {h: [] for h in header if h in text_columns}
    for row in reader:
        if not row or all(not c.strip() for c in row):
            continue
        line = reader.line_num
        if len(row) != len(header):
            raise CsvError(f"{path}:{line}: {len(row)} fields where the header has {len(header)}")
        for name, cell, reading in zip(header, row, is_reading, strict=True):
            cell = cell.strip()
            if name in texts:
                texts[name].append(cell)
                continue
            if cell in _NOT_HEARD:
                values[name].append(math.nan)
                continue
            if not _DECIMAL.fullmatch(cell):
                raise CsvError(f"{path}:{line}: column {name!r}: {cell!r} is not a decimal number")
            v = float(cell)
            if not math.isfinite(v):
                raise CsvError(f"{path}:{line}: column {name!r}: {cell!r} is not a finite number")
            if reading and not low <= v <= high:
                raise CsvError(f"{path}:{line}: column {name!r}: a reading of {cell} {unit} is not a received power "
                               f"(plausible: {low:g} to {high:g} {unit})")  # fmt: skip
            values[name].append(v)
    return Table(path, {k: np.array(v, dtype=float) for k, v in values.items()}, unit), texts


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
    inputs: str  # "wheel speeds", "odometry", "none" (a tag's) or "packets" (a tag's, rfnoc.packets)
    unit: str = "dBm"  # of the readings
    unknown: np.ndarray | None = None  # [N+1, S]: neither heard nor missed (packets)

    @property
    def dt(self) -> np.ndarray:
        return np.diff(self.t)


def read_recording(path: Path, robot: Robot, ids: Sequence[str], allow_large: bool = False,
                   tag: bool = False) -> Recording:  # fmt: skip
    """Read a recording for a scenario whose sensors are ``ids`` (in its order: ``sensors.ids``, or the
    indices 0..S-1), each reading column ``rss_<id>`` matched to its sensor; odometry increments are
    turned into wheel speeds with ``robot``, and wheel speeds beyond ``robot``'s limits are refused.
    ``tag``: a tag without odometry (``estimator.motion`` not ``inputs``): no inputs needed (any given
    are not used: the control is zeros), and the truth is ``x, y`` (a ``theta`` is not used)."""
    table, _ = read_table(path, ("t", *WHEELS, *ODOMETRY, *TRUTH), "a recording", allow_large=allow_large)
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
    if tag:
        control, inputs = np.zeros((t.size - 1, 2)), "none"
    elif all(wheels) == all(odometry) or (any(wheels) and not all(wheels)) or (any(odometry) and not all(odometry)):
        found = ", ".join(c for c in (*WHEELS, *ODOMETRY) if c in cols) or "neither"
        raise CsvError(f"{path}: give the inputs as wheel speeds (uR, uL) or as odometry increments "
                       f"(dx, dy, dtheta), one of the two in full; found {found}")  # fmt: skip
    elif all(wheels):
        table.require_complete(WHEELS, slice(0, t.size - 1))
        control, inputs = np.column_stack([cols["uR"], cols["uL"]])[:-1], "wheel speeds"
    else:
        table.require_complete(ODOMETRY, slice(1, None))
        increments = np.column_stack([cols[c] for c in ODOMETRY])[1:]
        control, inputs = odometry_wheel_speeds(robot, increments, steps), "odometry"
    if not tag:
        _check_wheel_limits(path, control, robot, inputs)
    needed = TRUTH[:2] if tag else TRUTH
    given = [c for c in needed if c in cols]
    if given and len(given) < len(needed):
        raise CsvError(f"{path}: the true {'position' if tag else 'pose'} needs {', '.join(needed)}; only "
                       f"{', '.join(given)} given")  # fmt: skip
    truth = None
    if given:
        table.require_complete(needed)
        truth = np.column_stack([cols[c] for c in needed] + ([] if not tag else [np.full(t.size, np.nan)]))
    given, prefix = table.rss_ids, table.prefix
    unknown, missing = [i for i in given if i not in ids], [i for i in ids if i not in given]
    if unknown or missing:
        named = "named by their index" if list(ids) == [str(j) for j in range(len(ids))] else "with ids"
        listed = f"{prefix}{ids[0]} .. {prefix}{ids[-1]}" if len(ids) > 4 else ", ".join(prefix + i for i in ids)
        what = (f"column(s) {', '.join(prefix + i for i in unknown[:5])} name no sensor of the scenario"
                if unknown else f"no column for sensor(s) {', '.join(missing[:5])}")  # fmt: skip
        raise CsvError(f"{path}: {what}; the scenario has {len(ids)} sensors, {named}: {listed} (sensors.ids "
                       "names them)")  # fmt: skip
    readings = np.column_stack([cols[f"{prefix}{j}"] for j in ids])
    return Recording(path, t, control, readings, truth, inputs, table.unit)


def _check_wheel_limits(path: Path, control: np.ndarray, robot: Robot, inputs: str) -> None:
    """Wheel speeds the robot cannot turn are a wrong unit or a wrong robot, not a recording of it."""
    beyond = np.abs(control) > np.asarray(robot.u_max) * (1 + 1e-9)
    if np.any(beyond):
        k, w = (int(v) for v in np.argwhere(beyond)[0])
        row = k + 2 if inputs == "wheel speeds" else k + 3  # odometry row k+1 is the motion of step k
        given = f"column {WHEELS[w]!r}" if inputs == "wheel speeds" else "the odometry increments need"
        raise CsvError(f"{path}:{row}: {given} {control[k, w]:.6g} rad/s, beyond the robot's limit of "
                       f"{robot.u_max[w]:g} rad/s (a wrong unit, or another robot than the scenario's?)")  # fmt: skip


@dataclass(frozen=True)
class Sensors:
    ids: list[str]
    positions: np.ndarray  # [S, 2], m
    heights: np.ndarray  # [S], m above the receiver's antenna (negative: below it)


def read_sensors(path: Path, allow_large: bool = False) -> Sensors:
    table, texts = read_table(path, ("x", "y", "z"), "a sensors file", ("id",), readings=False,
                              allow_large=allow_large, hint=" (readings belong in a measurements file)")  # fmt: skip
    cols = table.columns
    missing = [c for c in ("x", "y") if c not in cols] + ([] if "id" in texts else ["id"])
    if missing:
        raise CsvError(f"{path}: no column(s) {', '.join(missing)}; a sensors file has id, x, y[, z]")
    ids = texts["id"]
    if not ids:
        raise CsvError(f"{path}: lists no sensor")
    if "" in ids:
        raise CsvError(f"{path}:{ids.index('') + 2}: column 'id' is empty")
    bad = [k for k, i in enumerate(ids) if not ID.fullmatch(i)]
    if bad:
        raise CsvError(f"{path}:{bad[0] + 2}: sensor id {ids[bad[0]]!r} is not a name a reading column rss_<id> can "
                       "carry (letters, digits, '-', '_', '.', ':')")  # fmt: skip
    dup = sorted({i for i in ids if ids.count(i) > 1})
    if dup:
        raise CsvError(f"{path}: sensor id(s) {', '.join(dup)} listed twice")
    table.require_complete([c for c in ("x", "y", "z") if c in cols])
    z = cols.get("z", np.zeros(len(ids)))
    xyz = np.column_stack([cols["x"], cols["y"], z])
    _, first, count = np.unique(xyz, axis=0, return_index=True, return_counts=True)
    if np.any(count > 1):
        same = [ids[k] for k in np.flatnonzero((xyz == xyz[first[np.argmax(count > 1)]]).all(axis=1))]
        raise CsvError(f"{path}: sensors {', '.join(same)} are at the same position: one sensor listed twice?")
    return Sensors(ids, xyz[:, :2], z)


@dataclass(frozen=True)
class Measurements:
    """Receiver positions ``[M, 2]`` and readings ``[M, S]`` (NaN: not heard) of the sensors ``ids``."""

    position: np.ndarray
    ids: list[str]
    rss: np.ndarray
    unit: str = "dBm"  # of the readings


def read_measurements(path: Path, allow_large: bool = False) -> Measurements:
    table, _ = read_table(path, ("x", "y", "t", "theta", *WHEELS, *ODOMETRY), "a measurements file",
                          allow_large=allow_large)  # fmt: skip
    if "x" not in table.columns or "y" not in table.columns:
        raise CsvError(f"{path}: no columns x, y (the receiver's position, m)")
    if not table.rss_ids:
        raise CsvError(f"{path}: no reading column (rss_<id> in dBm or mw_<id> in mW)")
    table.require_complete(["x", "y"])
    return Measurements(np.column_stack([table.columns["x"], table.columns["y"]]), table.rss_ids, table.rss(),
                        table.unit)  # fmt: skip


def _cell(v: float) -> str:
    return repr(float(v)) if math.isfinite(v) else ""


def recording_csv(t: np.ndarray, control: np.ndarray, readings: np.ndarray, heard: np.ndarray,
                  truth: np.ndarray | None, unit: str = "dBm", ids: Sequence[str] | None = None) -> str:  # fmt: skip
    """A run as a recording: wheel speeds (the last row's empty), readings (in ``unit``) where heard,
    in columns named by the sensors' ``ids`` (default: their indices), the truth."""
    ids = _ids(ids, readings.shape[1])
    header = ["t", *WHEELS, *(f"{prefix_of(unit)}{i}" for i in ids), *(TRUTH if truth is not None else ())]
    lines = [",".join(header)]
    for k in range(t.size):
        u = control[k] if k < control.shape[0] else (math.nan, math.nan)
        z = np.where(heard[k], readings[k], math.nan)
        row = [t[k], *u, *z, *(truth[k] if truth is not None else ())]
        lines.append(",".join(_cell(v) for v in row))
    return "\n".join(lines) + "\n"


def packets_csv(t: np.ndarray, heard: np.ndarray, readings: np.ndarray, ids: Sequence[str],
                truth: np.ndarray | None) -> str:  # fmt: skip
    """A run's heard readings as packets (:mod:`rfnoc.packets`), one row each in time order."""
    lines = [",".join(["t", "sensor", "rss", *(("x", "y") if truth is not None else ())])]
    for k, j in zip(*np.nonzero(heard), strict=True):
        xy = [_cell(truth[k, 0]), _cell(truth[k, 1])] if truth is not None else []
        lines.append(",".join([_cell(t[k]), ids[j], _cell(readings[k, j]), *xy]))
    return "\n".join(lines) + "\n"


def measurements_csv(position: np.ndarray, readings: np.ndarray, heard: np.ndarray, unit: str = "dBm",
                     ids: Sequence[str] | None = None) -> str:  # fmt: skip
    lines = [",".join(["x", "y", *(f"{prefix_of(unit)}{i}" for i in _ids(ids, readings.shape[1]))])]
    for p, z, h in zip(position, readings, heard, strict=True):
        lines.append(",".join(_cell(v) for v in (*p, *np.where(h, z, math.nan))))
    return "\n".join(lines) + "\n"


def sensors_csv(positions: np.ndarray, heights: np.ndarray, ids: Sequence[str] | None = None) -> str:
    lines = ["id,x,y,z"] + [f"{i},{_cell(p[0])},{_cell(p[1])},{_cell(h)}" for i, p, h in
                            zip(_ids(ids, len(positions)), positions, heights, strict=True)]  # fmt: skip
    return "\n".join(lines) + "\n"


def _ids(ids: Sequence[str] | None, S: int) -> list[str]:
    return list(ids) if ids is not None else [str(j) for j in range(S)]


def export_run(run: Any, source: Path, out_dir: Path | None = None, force: bool = False,
               packets: bool = False) -> list[Path]:  # fmt: skip
    """A run (a :class:`rfnoc.experiment.RunResult`, read from the log ``source``) as the CSV files of
    a real run: ``<stem>.recording.csv`` (t, the applied wheel speeds, the readings heard, the true
    pose; with ``packets`` ``<stem>.packets.csv`` instead: t, sensor, rss, x, y, a packet per reading
    heard), ``<stem>.measurements.csv`` (the true positions and the readings) and
    ``<stem>.sensors.csv`` (id, x, y, z), in ``out_dir`` (default: beside the log). So ``rfnoc
    calibrate`` and ``rfnoc replay`` can be checked on a run whose model is known."""
    if run.t.size == 0:
        raise ReplayError(f"{source}: a run log without samples (its run never started)")
    sensors = run.scenario.sensors.positions_array()
    heights = np.broadcast_to(np.asarray(run.scenario.sensing.height, dtype=float), (sensors.shape[0],))
    scored = bool(np.all(np.isfinite(run.truth[:, :2])))  # (a tag's log has no true heading)
    stem, where = source.name.removesuffix(".mcap"), out_dir or source.parent
    unit = "dBm" if run.scenario.sensing.model == "log_distance" else "mW"
    ids = run.scenario.sensors.id_list()
    if packets and unit != "dBm":
        raise ReplayError(f"{source}: packets carry rss in dBm, a log_distance run's readings, not the quartic's mW")
    truth = run.truth if scored else None
    recording = (packets_csv(run.t, run.heard, run.readings, ids, truth) if packets else
                 recording_csv(run.t, run.control, run.readings, run.heard, truth, unit, ids))  # fmt: skip
    files = {where / f"{stem}.{'packets' if packets else 'recording'}.csv": recording,
             where / f"{stem}.sensors.csv": sensors_csv(sensors, heights, ids)}  # fmt: skip
    if scored:
        files[where / f"{stem}.measurements.csv"] = measurements_csv(run.truth[:, :2], run.readings, run.heard, unit,
                                                                     ids)  # fmt: skip
    for path in files:
        destination(path, force)  # every target checked before any is written
    for path, text in files.items():
        write_file(path, text, force)
    return list(files)
