"""The statistics of a sweep: per grid point the failed share and mean with its 95 % t interval,
the critical range, and paired comparisons of settings (by repetition, scipy.stats' intervals and
tests). Pure functions of result rows (dicts, as read from ``results.csv``)."""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from .sweeps.grid import GridPoint, Point

RANGE_PATH = "sensing.range"
# The fields that set the sensing range: the quartic's d_bar, and what the log-distance model's
# emergent range (50 % heard) comes from. A point's range is its ``sensing.range`` entry.
RANGE_FIELDS = (RANGE_PATH, "sensing.sensitivity", "sensing.rss_at_ref", "sensing.exponent", "sensing.ref_distance",
                "sensing.height")  # fmt: skip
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
    larger range the median E_nominal is at most ``tolerance`` x the best median. A point's range is
    its ``sensing.range`` entry: the swept d_bar, or for the log-distance model the emergent range
    (the distance at which half the packets are heard), when an axis of :data:`RANGE_FIELDS` sets it.

    The true threshold lies in ``interval`` = (the next smaller grid range, r]; its lower end is None
    when even the smallest range on the grid qualifies.
    """
    if not any(a in RANGE_FIELDS for a in axes):
        return []
    others = [a for a in axes if a not in RANGE_FIELDS]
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


# ---------------------------------------------------------------- paired comparisons

PAIRED_CONFIDENCE = 0.95
BOOTSTRAP_RESAMPLES = 4999


@dataclass(frozen=True)
class Paired:
    """One setting against the baseline on a metric, run by run: repetition r of both saw the same
    noise (common random numbers), so the difference of a pair is free of what they share.

    pairs: repetitions present on both sides; compared: those with the metric finite on both sides
    (the sample of the statistics below: a run that diverged keeps its real error, one that stopped
    with no metric is left out and counted, pairs - compared); failed_*: runs whose status is not
    ok, per side, with McNemar's exact p-value for a difference in failure rates (binomial test on
    the pairs where only one side failed). difference: mean of setting - baseline with its 95 %
    t interval, and the unpaired (Welch) interval of the same difference of means; narrowing: how
    many times narrower the paired interval is. median_ratio: median(setting) / median(baseline),
    95 % percentile bootstrap interval resampling pairs. wilcoxon_p, sign_p: two-sided p-values of
    the signed-rank and sign tests of no difference (1 when no pair differs)."""

    pairs: int
    compared: int
    failed_baseline: int
    failed_setting: int
    failure_p: float
    baseline_mean: float
    setting_mean: float
    difference: float
    ci: tuple[float, float]
    unpaired_ci: tuple[float, float]
    narrowing: float
    median_ratio: float
    median_ratio_ci: tuple[float, float]
    wilcoxon_p: float
    sign_p: float


def _finite_or_nan(v: Any) -> float:
    try:
        x = float(v)
    except (TypeError, ValueError):
        return float("nan")
    return x if math.isfinite(x) else float("nan")


def paired(baseline: Sequence[dict[str, Any]], setting: Sequence[dict[str, Any]], metric: str) -> Paired:
    """Compare result rows of two settings (keys ``rep``, ``status`` and ``metric``), paired by repetition."""
    from scipy import stats

    base = {int(r["rep"]): r for r in baseline}
    other = {int(r["rep"]): r for r in setting}
    reps = sorted(base.keys() & other.keys())
    failed_b = np.array([base[r]["status"] != "ok" for r in reps], dtype=bool)
    failed_s = np.array([other[r]["status"] != "ok" for r in reps], dtype=bool)
    only_b, only_s = int(np.sum(failed_b & ~failed_s)), int(np.sum(failed_s & ~failed_b))
    failure_p = float(stats.binomtest(only_s, only_b + only_s).pvalue) if only_b + only_s else 1.0
    x = np.array([_finite_or_nan(base[r][metric]) for r in reps])
    y = np.array([_finite_or_nan(other[r][metric]) for r in reps])
    keep = np.isfinite(x) & np.isfinite(y)
    x, y = x[keep], y[keep]
    nan, nan2 = float("nan"), (float("nan"), float("nan"))
    d = y - x
    n = d.size
    ci = unpaired = ratio_ci = nan2
    narrowing = wilcoxon_p = sign_p = ratio = nan
    if n >= 2:
        if np.all(d == 0):  # the same numbers on both sides: nothing to test
            ci, narrowing, wilcoxon_p, sign_p = (0.0, 0.0), float("inf"), 1.0, 1.0
        else:
            ci = _interval(stats.ttest_1samp(d, 0.0).confidence_interval(PAIRED_CONFIDENCE))
            wilcoxon_p = float(stats.wilcoxon(d).pvalue)
            sign_p = float(stats.binomtest(int(np.sum(d > 0)), int(np.sum(d != 0))).pvalue)
        unpaired = _interval(stats.ttest_ind(y, x, equal_var=False).confidence_interval(PAIRED_CONFIDENCE))
        if ci[1] > ci[0]:
            narrowing = (unpaired[1] - unpaired[0]) / (ci[1] - ci[0])
        ratio = float(np.median(y) / np.median(x))
        ratio_ci = _ratio_interval(x, y) if not np.all(d == 0) else (ratio, ratio)
    return Paired(
        len(reps), n, int(failed_b.sum()), int(failed_s.sum()), failure_p,
        float(x.mean()) if n else nan, float(y.mean()) if n else nan, float(d.mean()) if n else nan,
        ci, unpaired, narrowing, ratio, ratio_ci, wilcoxon_p, sign_p,
    )  # fmt: skip


def _interval(ci: Any) -> tuple[float, float]:
    return float(ci.low), float(ci.high)


def _ratio_interval(x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """Percentile bootstrap of median(y) / median(x), resampling the pairs (a fixed generator, so a
    report is the same every time it is made)."""
    from scipy import stats

    def ratio(a: np.ndarray, b: np.ndarray, axis: int = -1) -> np.ndarray:
        return np.asarray(np.median(b, axis=axis) / np.median(a, axis=axis))

    with np.errstate(all="ignore"):
        res = stats.bootstrap(
            (x, y), ratio, paired=True, vectorized=True, n_resamples=BOOTSTRAP_RESAMPLES,
            confidence_level=PAIRED_CONFIDENCE, method="percentile", rng=np.random.default_rng(0),
        )  # fmt: skip
    return _interval(res.confidence_interval)


def paired_comparisons(
    rows: Sequence[dict[str, Any]], axes: Sequence[str], field: str, baseline: Any, metric: str
) -> list[dict[str, Any]]:
    """Per combination of the axes other than ``field``: each other value of ``field`` against
    ``field = baseline`` (:func:`paired`). Rows as read from ``results.csv``, their axis cells parsed
    (numbers as numbers). Entries: the other axes' values, ``field``'s value, and :class:`Paired`."""
    others = [a for a in axes if a != field]
    groups: dict[str, list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault(json.dumps([r[a] for a in others]), []).append(r)
    out = []
    for key in sorted(groups, key=lambda k: [(str(type(v)), str(v)) for v in json.loads(k)]):
        group = groups[key]
        base = [r for r in group if r[field] == baseline]
        values: list[Any] = []
        for r in group:
            if r[field] != baseline and r[field] not in values:
                values.append(r[field])
        for v in values:
            entry = dict(zip(others, json.loads(key), strict=True))
            entry[field] = v
            entry["comparison"] = paired(base, [r for r in group if r[field] == v], metric)
            out.append(entry)
    return out


def aggregate(rows: Sequence[dict[str, Any]], points: Sequence[Point] | Sequence[GridPoint]) -> list[dict[str, Any]]:
    """:func:`summarize_group` for every grid point, in grid order."""
    by_point: dict[str, list[dict[str, Any]]] = {}
    for r in rows:
        by_point.setdefault(r["point"], []).append(r)
    return [summarize_group(dict(pt.coords), by_point.get(pt.point_id, [])) for pt in points]
