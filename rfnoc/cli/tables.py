"""The tables the commands print (rich): a run's metrics, a sweep's statistics per grid point, paired
comparisons, a calibration's fits."""

from __future__ import annotations

import hashlib
import json
import statistics
from typing import Any

from rich import box
from rich.table import Table

from .. import api


def value_text(v: Any) -> str:
    """An axis value as a table shows it: a number or word as it is; a layout (``sensors=@FILE``) or another
    long value by what it is and a digest of it (the CSV files hold it whole)."""
    if not isinstance(v, (dict, list)):
        return str(v)
    text = json.dumps(v, sort_keys=True)
    if len(text) <= 30:
        return text
    digest = hashlib.sha256(text.encode()).hexdigest()[:6]
    if isinstance(v, dict) and isinstance(v.get("positions"), list):
        return f"{len(v['positions'])} positions #{digest}"
    if isinstance(v, dict) and isinstance(v.get("grid"), dict):
        c = v["grid"].get("count")
        return f"grid {c}x{c} #{digest}" if isinstance(c, int) else f"grid {c} #{digest}"
    return f"{text[:24]}... #{digest}"


def summary_table(result: Any) -> Table:
    name = result.path.name if result.path else result.scenario.name
    title = f"{name}  (status: {result.status}{': ' + result.reason if result.reason else ''})"
    table = Table(title=title)
    table.add_column("metric")
    table.add_column("value", justify="right")
    table.add_column("unit")
    for name in api.METRICS:
        table.add_row(name, f"{result.metrics[name]:.4g}", api.UNITS[name])
    return table


def calibration_table(cal: Any) -> Table:
    f, q = cal.log_distance, cal.quartic
    unit = "" if cal.unit == "dBm" else f" (readings in {cal.unit})"
    t = Table(title=f"{cal.measurements.name}: {cal.heard:,} readings heard, {cal.missed:,} missed{unit}",
              caption="\n".join(f"note: {n}" for n in cal.notes) or None)  # fmt: skip
    for col in ("model", "parameters", "residual std", "misses"):
        t.add_column(col)
    if f is None:
        t.add_row("log_distance (MLE)", "not fitted (see the note)", "", "")
    else:
        se = f.stderr
        t.add_row(
            "log_distance (MLE)",
            f"rss_at_ref {f.rss_at_ref:.2f} ± {se['rss_at_ref']:.2f} dBm at {f.ref_distance:g} m, "
            f"exponent {f.exponent:.3f} ± {se['exponent']:.3f}, shadowing_std {f.shadowing_std:.2f} ± "
            f"{se['shadowing_std']:.2f} dB, sensitivity {f.sensitivity:.1f} dBm, packet_loss {f.packet_loss:.3f} ± "
            f"{se['packet_loss']:.3f}"
            + (f"; readings rounded to {f.quantization:g} dB" if f.quantization > 0 else "")
            + (
                ""
                if f.offsets is None
                else f"; sensor offsets fitted, std {statistics.pstdev(f.offsets):.2f} dB, "
                f"{min(f.offsets):+.1f} to {max(f.offsets):+.1f}"
            ),
            f"{f.residual_std:.2f} dB (heard); KS p {f.ks_pvalue:.2g}",
            f"{f.explains_misses}: {f.misses_censored:,.0f} censored, {f.misses_lost:,.0f} lost",
        )
    t.add_row(
        "quartic (least squares, mW)",
        f"peak {q.peak:.4g} mW, range {q.range:.2f} m",
        f"{q.residual_std:.3g} mW",
        f"hard edge: {q.heard_beyond:,} heard beyond the range, {q.missed_within:,} missed within",
    )
    return t


SHORT = {"E_desired": "E_des", "E_nominal": "E_nom", "rmse_position": "RMSE_pos", "visible_mean": "heard",
         "blind_fraction": "blind", "nees_mean": "NEES", "nees_in_band": "NEES in band",
         "nis_mean": "NIS/dof", "nis_in_band": "NIS in band"}  # fmt: skip


def aggregate_table(result: Any) -> Table:
    axes, agg = result.axes, result.aggregate()
    table = Table(
        title=f"per grid point: mean ± 95 % CI over ok runs ({result.definition.seeds} seeds)",
        box=box.SIMPLE_HEAD, pad_edge=False, caption=", ".join(f"{v}: {k}" for k, v in SHORT.items()),
    )  # fmt: skip
    for name in [*(a.split(".")[-1] for a in axes), "runs", "failed", *(SHORT[m] for m in api.AGGREGATED)]:
        table.add_column(name, justify="right", no_wrap=True)
    for a in agg:
        cells = [str(a[p]) for p in axes] + [str(a["runs"]), f"{a['failed']:.0%}"]
        cells += [f"{a[m]:.3g}±{a[m + '_ci95']:.1g}" for m in api.AGGREGATED]
        table.add_row(*cells)
    return table


def run_tables(runs: list[Any], compare: bool) -> list[Table]:
    if not compare:
        tables = []
        for r in runs:
            t = Table(title=f"{r.path}  (status: {r.status})")
            t.add_column("")
            t.add_column("value", justify="right")
            for k, v in r.parameters.items():
                t.add_row(k, str(v), style="dim")
            for k in api.METRICS:
                t.add_row(k, f"{r.metrics[k]:.4g}")
            tables.append(t)
        return tables
    t = Table(title="runs compared (rows that differ in bold)")
    t.add_column("")
    for r in runs:
        t.add_column(r.path.name, justify="right")
    for k in runs[0].parameters:
        cells = [str(r.parameters.get(k)) for r in runs]
        t.add_row(k, *cells, style="bold yellow" if len(set(cells)) > 1 else "dim")
    for k in api.METRICS:
        values = [r.metrics[k] for r in runs]
        differ = max(values) - min(values) > 1e-9 * max(1.0, max(abs(v) for v in values))
        t.add_row(k, *(f"{v:.4g}" for v in values), style="bold" if differ else None)
    return [t]


def sweep_tables(sr: Any) -> list[Table]:
    """A sweep report as two tables, tracking and estimation, one row per grid point each."""
    axes = sr.axes
    bound = bool(sr.timelines)
    biased = any("pcrb_biases" in p for p in sr.points)
    keys = [a.split(".")[-1] for a in axes]
    ci = lambda p, m: f"{p[m]:.3g}±{p[m + '_ci95']:.1g}"  # noqa: E731
    track = Table(title=f"{sr.path}: tracking, mean ± 95 % CI over ok runs ({sr.seeds} seeds per point)")
    est = Table(title=f"{sr.path}: estimation, mean ± 95 % CI over ok runs")
    for name in [*keys, "runs", "failed", "diverged", "E_nom median", "E_nom", "E_des", "blind"]:
        track.add_column(name, justify="right", no_wrap=True)
    for name in [*keys, "RMSE median", "RMSE_pos", *(["PCRB"] if bound else []),
                 *(["PCRB biases"] if biased else []), "NEES", "NEES in band",
                 *(["NEES avg in band"] if bound else []), "NIS/dof", "NIS in band"]:  # fmt: skip
        est.add_column(name, justify="right", no_wrap=True)
    for p in sr.points:
        coords = [value_text(p[a]) for a in axes]
        track.add_row(
            *coords,
            str(p["runs"]),
            f"{p['failed']:.0%}",
            f"{p['diverged']:.0%}",
            f"{p['E_nominal_median']:.3g}",
            ci(p, "E_nominal"),
            ci(p, "E_desired"),
            ci(p, "blind_fraction"),
        )
        cells = [*coords, f"{p['rmse_position_median']:.3g}", ci(p, "rmse_position")]
        cells += [f"{p.get('pcrb_position', float('nan')):.3g}"] if bound else []
        cells += [f"{p.get('pcrb_biases', float('nan')):.3g}"] if biased else []
        cells += [ci(p, "nees_mean"), ci(p, "nees_in_band")]
        cells += [f"{p.get('nees_avg_in_band', float('nan')):.0%}"] if bound else []
        cells += [ci(p, "nis_mean"), ci(p, "nis_in_band")]
        est.add_row(*cells)
    captions = []
    for c in sr.critical:
        where = ", ".join(
            f"{k}={value_text(v)}"
            for k, v in c.items()
            if k not in ("critical_range", "interval", "best_median_E_nominal")
        )
        lo, hi = c["interval"]
        g = lambda v: f"{v:.3g}"  # noqa: E731
        span = (
            "none on the grid"
            if hi is None
            else (f"in ({g(lo)}, {g(hi)}] m" if lo is not None else f"at or below {g(hi)} m")
        )
        best = c["best_median_E_nominal"]
        rule = f"median E_nominal within {sr.tolerance:g}x the best, {best:.3g}"
        emergent = (
            ""
            if "sensing.range" in sr.axes
            else "; the range of a log-distance radio: where half the packets are heard"
        )
        captions.append(f"critical range{' (' + where + ')' if where else ''}: {span} ({rule}{emergent})")
    if sr.provenance:
        captions.append(f"made by {api.made_by(sr.provenance)}")
    track.caption = "\n".join(captions) or None
    est.caption = (
        "NEES: e' P^-1 e (3 when consistent); NIS/dof: 1 when consistent; in band: share of samples inside the "
        "95 % chi-square band" + ("; NEES avg in band: share of samples whose run-averaged NEES is inside its band; "
        "PCRB: the posterior Cramér-Rao bound from the readings alone (time RMS, over the runs' truths): an "
        "estimator that uses the heard set can beat it" if bound else "") + ("; PCRB biases: the bound with each "
        "sensor's shadowing and unknown offset as unknown states (time RMS, along the nominal): what no estimator "
        "of this radio can beat" if biased else "")
    )  # fmt: skip
    return [track, est]


def paired_table(sr: Any) -> Table:
    """The paired comparisons with the baseline, one row per compared setting and point of the other axes."""
    field, value = sr.baseline
    others = [a for a in sr.axes if a != field]
    t = Table(title=f"{sr.path}: {sr.metric}, each {field} against {field}={value_text(value)}, paired by repetition")
    for name in [*(a.split(".")[-1] for a in others), field.split(".")[-1], "pairs", "failed", "failed p",
                 "baseline", "setting", "difference (95 % CI)", "narrower", "median ratio (95 % CI)",
                 "Wilcoxon p"]:  # fmt: skip
        t.add_column(name, justify="right", no_wrap=True)
    for e in sr.paired:
        c = e["comparison"]
        left = f" ({c.pairs - c.compared} left out)" if c.compared < c.pairs else ""
        t.add_row(
            *(value_text(e[a]) for a in others), value_text(e[field]), f"{c.compared}{left}",
            f"{c.failed_baseline} / {c.failed_setting}", f"{c.failure_p:.2g}", f"{c.baseline_mean:.4g}",
            f"{c.setting_mean:.4g}", f"{c.difference:+.4g} [{c.ci[0]:+.3g}, {c.ci[1]:+.3g}]", f"{c.narrowing:.3g}x",
            f"{c.median_ratio:.3g} [{c.median_ratio_ci[0]:.3g}, {c.median_ratio_ci[1]:.3g}]", f"{c.wilcoxon_p:.2g}",
        )  # fmt: skip
    t.caption = (
        f"means over every run with a finite {sr.metric} (a diverged run keeps its error; failed: runs not ok, "
        "baseline / setting, with McNemar's exact p); difference: setting - baseline, t interval of the paired "
        "differences; narrower: how many times narrower than the unpaired (Welch) interval; median ratio: "
        "setting / baseline, paired percentile bootstrap; Wilcoxon: signed-rank test of the differences"
    )
    return t


def map_table(m: Any, name: str) -> Table:
    t = Table(title=f"{name}: {m.x.size} x {m.y.size} cells of {m.resolution:g} m, {len(m.sensor_ids)} sensors")
    t.add_column("quantity")
    t.add_column("value", justify="right")
    for k, v in m.summary().items():
        t.add_row(k, f"{100 * v:.1f} %" if k.startswith("share") else f"{v:.3g}")
    return t


def design_table(layout: Any, name: str) -> Table:
    n = len(layout.ids)
    t = Table(title=f"{name}: {n} sensors, the {layout.objective} single-fix bound along the nominal path",
              caption="inf: somewhere on the path one sample cannot fix the position (fewer than two sensors "
              "with information, or all on one line)")  # fmt: skip
    for col in ("layout", "sensors", f"{layout.objective} bound (m)", "path without a fix"):
        t.add_column(col, justify="right" if col != "layout" else "left")
    counts = {"designed": n, "scenario": "its own", "grid": n, "every candidate": layout.candidates.shape[0]}
    for key in ("designed", "scenario", "grid", "every candidate"):
        blind = float((~(layout.path_bounds[key] < float("inf"))).mean())
        t.add_row(key + (" (no layout beats it)" if key == "every candidate" else ""), str(counts[key]),
                  f"{layout.values[key]:.4g}", f"{100 * blind:.1f} %")  # fmt: skip
    return t
