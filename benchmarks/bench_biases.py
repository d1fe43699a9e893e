"""Bias states against the radio they model (the README's radio on the paper scenario): median run RMSE,
E_nominal and NEES in band for white shadowing, correlated shadowing the EKF ignores, and the same with
``estimator.shadowing: gauss_markov``; unknown offsets told against estimated; the bounds; the cost.

    python benchmarks/bench_biases.py [--seeds 200] [--figure docs/screenshots/biases.png]

Not a test. Offsets told and estimated are paired in distribution, not run by run: a told run draws its
offsets from N(0, 4^2) itself and knows them (``sensing.offsets`` as a list), an estimating run has the
engine draw them (``sensing.offsets: {std: 4}``).
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import numpy as np

import rfnoc
from rfnoc.core import metrics, pcrb
from rfnoc.engine import simulate
from rfnoc.experiment import prepare

ROOT = Path(__file__).resolve().parent.parent
RADIO = {"sensing.model": "log_distance", "sensing.rss_at_ref": -40.0, "sensing.exponent": 2.5,
         "sensing.shadowing_std": 3.0, "sensing.sensitivity": -55.0}  # fmt: skip
CORRELATED = {"sensing.correlation_distance": 2.0}
MODELLED = {**CORRELATED, "estimator.shadowing": "gauss_markov"}
OFFSETS = {"sensing.offsets": {"std": 4.0}, "estimator.offsets": "estimate"}


def outcome(sc, seeds, model=None):
    p = prepare(sc)
    return simulate(model or p.model, p.plan, p.start, seeds, estimator=sc.estimator_settings()), p


def summary(o, sc) -> dict:
    """Medians over the runs of rfnoc's own per-run metrics, and the RMSE over the runs at each time."""
    m = metrics.summarize(o.errors, sc.time.dt)
    return {"rmse": float(np.median(m["rmse_position"])), "E_nominal": float(np.median(m["E_nominal"])),
            "nees_in_band": float(np.median(m["nees_in_band"])),
            "rmse_t": np.sqrt(np.mean(o.errors.est_position_sq, axis=0))}  # fmt: skip


def told_offsets(sc, seeds, std):
    """Each run with its own offsets drawn here, told to the estimator (known calibration)."""
    rng = np.random.default_rng(7)
    p = prepare(sc)
    S = p.model.sensing.positions.shape[0]
    rows = []
    for seed in seeds:
        pl = dataclasses.replace(p.model.sensing.path_loss, offsets=std * rng.standard_normal(S))
        model = dataclasses.replace(p.model, sensing=dataclasses.replace(p.model.sensing, path_loss=pl))
        rows.append(simulate(model, p.plan, p.start, [seed], estimator=sc.estimator_settings()).errors)
    return float(np.median([metrics.summarize(r, sc.time.dt)["rmse_position"][0] for r in rows]))


def rate(sc, seeds, repeat=3) -> float:
    """Runs per second, the best of ``repeat`` (compiled first)."""
    p = prepare(sc)
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        simulate(p.model, p.plan, p.start, seeds, estimator=sc.estimator_settings())
        best = min(best, time.perf_counter() - t0)
    return len(seeds) / best


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=200)
    ap.add_argument("--figure", type=Path)
    a = ap.parse_args()
    radio = rfnoc.load(ROOT / "rfnoc" / "scenarios" / "paper.yaml").override(RADIO)
    seeds = [np.random.SeedSequence([1, r]) for r in range(a.seeds)]
    P0 = np.asarray(radio.estimator_start().covariance)
    curves = {}
    print("estimator sensitivity | median RMSE: white, correlated, gauss_markov | median E_nominal: same |"
          " median NEES in band: same | bound RMS: readings only, with biases | offsets of 4 dB, median RMSE:"
          " told, estimated")  # fmt: skip
    for kind, sensitivities in (("ekf", (-62.0, -58.0, -55.0, -52.0, -50.0)), ("ukf", (-55.0, -50.0)),
                                ("pf", (-55.0, -50.0))):  # fmt: skip
        base = radio.override({"estimator.kind": kind})
        for sens in sensitivities:
            sc = base.override({"sensing.sensitivity": sens})
            rows = {}
            for name, changes in (("white", {}), ("correlated", CORRELATED), ("gauss_markov", MODELLED)):
                rows[name] = summary(outcome(sc.override(changes), seeds)[0], sc)
            corr = prepare(sc.override(CORRELATED))
            rms = lambda b: float(np.sqrt(np.mean(b * b)))  # noqa: E731
            plain = pcrb.position_rms(pcrb.along_nominal(corr.model, corr.plan.nominal, P0))
            biased = pcrb.position_rms(pcrb.with_biases(corr.model, corr.plan.nominal, P0))
            told = told_offsets(sc, seeds, 4.0)
            offsets = summary(outcome(sc.override(OFFSETS), seeds)[0], sc)
            est = offsets["rmse"]
            off = prepare(sc.override(OFFSETS))
            off_bound = pcrb.position_rms(pcrb.with_biases(off.model, off.plan.nominal, P0))
            print(f"{kind} {sens:6.0f} | " + " ".join(f"{rows[k]['rmse']:.3f}" for k in rows) + " | "
                  + " ".join(f"{rows[k]['E_nominal']:.1f}" for k in rows) + " | "
                  + " ".join(f"{rows[k]['nees_in_band']:.2f}" for k in rows)
                  + f" | {rms(plain):.3f} {rms(biased):.3f} | {told:.3f} {est:.3f} ({est / told:.2f}x;"
                  f" bound {rms(off_bound):.3f})")  # fmt: skip
            ratio = min(np.min(rows[k]["rmse_t"] / biased) for k in ("correlated", "gauss_markov"))
            print(f"    RMSE over the runs / the bound with biases, lowest at any time: correlated {ratio:.2f}, "
                  f"offsets {np.min(offsets['rmse_t'] / off_bound):.2f}")  # fmt: skip
            if sens == -55.0 and kind != "ukf":
                curves[kind] = {**{k: rows[k]["rmse_t"] for k in rows}, "PCRB, readings only": plain,
                                "PCRB with biases": biased, "t": sc.times()}  # fmt: skip
    for kind, runs in (("ekf", 400), ("ukf", 100), ("pf", 20)):
        sc = radio.override({"sensing.sensitivity": -55.0, "estimator.kind": kind, **CORRELATED})
        plain, biased = rate(sc, seeds[:runs]), rate(sc.override({"estimator.shadowing": "gauss_markov"}), seeds[:runs])
        print(f"cost per run-step, correlated radio: {kind} {plain:.1f} runs/s, with biases {biased:.1f} runs/s "
              f"({plain / biased:.2f}x)")  # fmt: skip
    if a.figure:
        _figure(curves, a.figure)


def _figure(curves, path: Path) -> None:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 4.2), layout="constrained")
    labels = {"white": "white shadowing", "correlated": "correlated over 2 m, not modelled",
              "gauss_markov": "correlated, gauss_markov states"}  # fmt: skip
    for ax, (kind, c) in zip(fig.subplots(1, len(curves), sharey=True), curves.items(), strict=True):
        t = c.pop("t")
        for k, y in c.items():
            ax.plot(t, y, lw=1.0 if k in labels else 1.4, ls="-" if k in labels else "--", label=labels.get(k, k))
        ax.set_yscale("log")
        ax.set_xlabel("t (s)")
        ax.set_title(f"{kind.upper()}, paper scenario, radio at -55 dBm (d50 = 3.98 m)", fontsize=10)
        ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.axes[0].set_ylabel("position RMSE over the runs (m)")
    fig.savefig(path, dpi=110)


if __name__ == "__main__":
    main()
