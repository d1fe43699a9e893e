"""The statistics of a sweep: per grid point the failed share and mean with its 95 % t interval,
and the critical range. Pure functions of result rows (dicts, as read from ``results.csv``)."""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

RANGE_PATH = "sensing.range"
AGGREGATED = ("E_desired", "E_nominal", "rmse_position", "visible_mean", "blind_fraction", "nees_mean", "nees_in_band",
              "nis_mean", "nis_in_band")  # fmt: skip


def t_quantile_975(dof: int) -> float:
    from scipy.special import stdtrit

    return float(stdtrit(dof, 0.975))


def summarize_group(coords: dict[str, Any], runs: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """One grid point: runs, failed share, and mean and 95 % CI half-width of each aggregated metric
    over the runs that did not fail (Student t, n - 1 degrees of freedom)."""
    ok = [r for r in runs if r["status"] == "ok"]
    entry: dict[str, Any] = dict(coords)
    entry.update({"runs": len(runs), "failed": (len(runs) - len(ok)) / len(runs) if runs else float("nan")})
    for m in AGGREGATED:
        x = np.array([float(r[m]) for r in ok])
        mean = float(x.mean()) if x.size else float("nan")
        half = float(t_quantile_975(x.size - 1) * x.std(ddof=1) / math.sqrt(x.size)) if x.size > 1 else float("nan")
        entry[m], entry[m + "_ci95"] = mean, half
    return entry


def critical_ranges(points: list[dict[str, Any]], axes: list[str], tolerance: float) -> list[dict[str, Any]]:
    """Per combination of the other swept fields: the smallest grid range r such that at r and every
    larger range the median E_nominal is at most ``tolerance`` x the best median.

    The true threshold lies in ``interval`` = (the next smaller grid range, r]; its lower end is None
    when even the smallest range on the grid qualifies.
    """
    if RANGE_PATH not in axes:
        return []
    others = [a for a in axes if a != RANGE_PATH]
    by_other: dict[str, list[dict[str, Any]]] = {}
    for p in points:
        by_other.setdefault(json.dumps([p[a] for a in others]), []).append(p)
    out = []
    for group in by_other.values():
        group = sorted(group, key=lambda p: p[RANGE_PATH])
        medians = [p["E_nominal_median"] for p in group]
        best = min((m for m in medians if math.isfinite(m)), default=float("nan"))
        critical, lower = None, None
        for i in range(len(group) - 1, -1, -1):
            if math.isfinite(medians[i]) and medians[i] <= tolerance * best:
                critical = group[i][RANGE_PATH]
                lower = group[i - 1][RANGE_PATH] if i > 0 else None
            else:
                break
        entry = {a: group[0][a] for a in others}
        entry.update({"critical_range": critical, "interval": [lower, critical], "best_median_E_nominal": best})
        out.append(entry)
    return out
