"""Packets at their own times: a receiver network's recording, one packet per row, ``t, sensor, rss[, x,
y]`` (s, the sensor's id, dBm, the tag's true position), as ``rfnoc replay`` reads it and ``rfnoc export
--format packets`` writes it.

Each packet is an update at its own time, after a prediction to it (a tag's random walk). For negative
information, what is known of a sensor between its packets is said by its advertising interval ``W``
(``estimator.miss_window``, default estimated from its packets): a gap of g s between two of its packets
holds round(g / W) - 1 misses, spread evenly over the gap; before its first packet and after its last,
one miss every W s back to the recording's start and on to its end (a sensor never heard: one every W s
from the start). At any other time the sensor's state is unknown, and negative information passes over
it. So a sensor heard at every W counts nothing, one whose next 10 packets are lost counts 10 misses
(not one per packet of the others heard meanwhile), and the count follows each sensor's own clock: a
radio whose interval drifts, or that adds a random delay to each advertisement (BLE adds 0-10 ms), is
never out of phase with it, as it would be with a fixed grid of windows. Rows: the packets' times and
the misses', merged where they coincide; the truth at a miss's row is interpolated in time.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import CsvError
from .recordings import PLAUSIBLE, read_table

COLUMNS = ("t", "sensor", "rss", "x", "y")
MERGE = 1e-9  # s: times this close are one row


@dataclass(frozen=True)
class Packets:
    """Packets ``[P]``: their times (non-decreasing), sensors (indices into the scenario's ids),
    readings (dBm) and the true positions ``[P, 2]`` or None."""

    path: Path
    t: np.ndarray
    sensor: np.ndarray
    rss: np.ndarray
    truth: np.ndarray | None


def is_packets(path: Path) -> bool:
    """Whether a CSV file's header names the packet format's ``sensor`` column."""
    with open(path, encoding="utf-8-sig", errors="replace") as f:
        return "sensor" in [c.strip() for c in f.readline().split(",")]


def read_packets(path: Path, ids: Sequence[str], allow_large: bool = False) -> Packets:
    table, texts = read_table(path, ("t", "rss", "x", "y"), "a packet recording", ("sensor",), readings=False,
                              allow_large=allow_large)  # fmt: skip
    cols = table.columns
    missing = [c for c in ("t", "rss") if c not in cols] + ([] if "sensor" in texts else ["sensor"])
    if missing:
        raise CsvError(f"{path}: no column(s) {', '.join(missing)}; a packet recording has t, sensor, rss[, x, y]")
    t, names = cols["t"], texts["sensor"]
    if t.size == 0:
        raise CsvError(f"{path}: holds no packet")
    table.require_complete(["t", "rss"])
    back = np.flatnonzero(np.diff(t) < 0)
    if back.size:
        k = int(back[0])
        raise CsvError(f"{path}:{k + 3}: t = {t[k + 1]:g} s comes before {t[k]:g} s: packets in time order")
    index = {i: j for j, i in enumerate(ids)}
    unknown = [k for k, name in enumerate(names) if name not in index]
    if unknown:
        k = unknown[0]
        raise CsvError(f"{path}:{k + 2}: sensor {names[k]!r} is none of the scenario's (sensors.ids names them: "
                       f"{', '.join(ids[:5])}{' ...' if len(ids) > 5 else ''})")  # fmt: skip
    low, high = PLAUSIBLE["dBm"]
    bad = np.flatnonzero((cols["rss"] < low) | (cols["rss"] > high))
    if bad.size:
        k = int(bad[0])
        raise CsvError(f"{path}:{k + 2}: column 'rss': {cols['rss'][k]:g} dBm is not a received power")
    given = [c for c in ("x", "y") if c in cols]
    if len(given) == 1:
        raise CsvError(f"{path}: the true position needs x and y; only {given[0]} given")
    truth = None
    if given:
        table.require_complete(["x", "y"])
        truth = np.column_stack([cols["x"], cols["y"]])
    return Packets(path, t, np.array([index[n] for n in names], dtype=np.int64), cols["rss"], truth)


def windows(p: Packets, sensors: int, given: float | None) -> np.ndarray:
    """Each sensor's advertising interval W ``[S]``: ``given``, or estimated from its gaps: the median of
    those within 1.5x its 10th percentile (the gaps between packets sent back to back, not those across
    lost ones); the others' median for a sensor heard fewer than twice."""
    if given is not None:
        return np.full(sensors, float(given))
    own = np.full(sensors, math.nan)
    for j in range(sensors):
        gaps = np.diff(np.unique(p.t[p.sensor == j]))
        if gaps.size:
            own[j] = float(np.median(gaps[gaps <= 1.5 * np.percentile(gaps, 10)]))
    if not np.isfinite(own).any():
        raise CsvError(f"{p.path}: no sensor was heard twice, so its advertising interval cannot be estimated: "
                       "give estimator.miss_window (s)")  # fmt: skip
    return np.where(np.isfinite(own), own, np.nanmedian(own))


def misses(own: np.ndarray, W: float, t0: float, t1: float) -> np.ndarray:
    """The times of a sensor's misses (module docstring), from its packets' times ``own`` (sorted)."""
    if own.size == 0:
        return t0 + W * np.arange(int(math.floor((t1 - t0) / W + 1e-9)) + 1)
    before = own[0] - W * np.arange(int(math.floor((own[0] - t0) / W + 1e-9)), 0, -1)
    after = own[-1] + W * np.arange(1, int(math.floor((t1 - own[-1]) / W + 1e-9)) + 1)
    gaps = np.diff(own)
    count = np.maximum(np.rint(gaps / W).astype(np.int64) - 1, 0)
    at = np.repeat(np.arange(gaps.size), count)  # the gap each miss is in, and its place in the gap
    k = np.arange(at.size) - np.repeat(np.cumsum(count) - count, count) + 1
    between = own[at] + gaps[at] * k / (count[at] + 1)
    return np.concatenate([before, between, after])


@dataclass(frozen=True)
class Rows:
    """The samples a packet recording is replayed on: times ``[N+1]``, heard ``[N+1, S]``, readings
    (0 where not heard), unknown (neither heard nor missed), the truth ``[N+1, 3]`` (heading NaN)."""

    t: np.ndarray
    heard: np.ndarray
    readings: np.ndarray
    unknown: np.ndarray
    truth: np.ndarray


def rows(p: Packets, sensors: int, window: np.ndarray) -> Rows:
    """The module docstring's rows: each packet's, and each miss's."""
    t0, t1 = float(p.t[0]), float(p.t[-1])
    miss_t = [misses(np.sort(p.t[p.sensor == j]), float(window[j]), t0, t1) for j in range(sensors)]
    miss_j = [np.full(m.size, j) for j, m in enumerate(miss_t)]
    all_t = np.concatenate([p.t, *miss_t])
    order = np.argsort(all_t, kind="stable")
    sorted_t = all_t[order]
    new = np.r_[True, np.diff(sorted_t) > MERGE]
    row_of = np.empty(all_t.size, dtype=np.int64)
    row_of[order] = np.cumsum(new) - 1
    t = sorted_t[new]
    N1 = t.size
    heard, readings = np.zeros((N1, sensors), dtype=bool), np.zeros((N1, sensors))
    packet_rows = row_of[: p.t.size]
    heard[packet_rows, p.sensor] = True
    readings[packet_rows, p.sensor] = p.rss
    missed = np.zeros((N1, sensors), dtype=bool)
    missed[row_of[p.t.size :], np.concatenate(miss_j) if miss_j else np.zeros(0, dtype=np.int64)] = True
    truth = np.full((N1, 3), np.nan)
    if p.truth is not None:
        first = np.unique(packet_rows, return_index=True)
        at, xy = t[first[0]], p.truth[first[1]]
        truth[:, 0], truth[:, 1] = np.interp(t, at, xy[:, 0]), np.interp(t, at, xy[:, 1])
    return Rows(t, heard, readings, ~(heard | missed), truth)
