"""The estimators' targets (issue "Why tracking fails at short range"), measured with rfnoc sweep.

    python benchmarks/bench_estimators.py [--seeds 200] [--workers 2]

1. ``rfnoc sweep paper --range 2,3,4 --set estimator.kind=ekf,ukf,pf
   --set estimator.negative_information=false,true --seeds 200``: diverged share, median run RMSE
   (position), the readings-only PCRB, consistency; and the bound figure for the README. Then the
   same for dead reckoning (``estimator.kind=dead_reckoning``), the baseline without the radio.
2. The PF with the initial estimate 2.8 m off (P(0) = diag(4, 4, 0.01)) at 2 m.
3. Cost: runs/s of the EKF and of the PF (1,000 particles, negative information) on 2 workers, and
   per run-step, from the sweeps' wall time. Not a test.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PAPER = ROOT / "rfnoc" / "scenarios" / "paper.yaml"
RFNOC = str(Path(sys.executable).parent / "rfnoc")


def sweep(out: Path, seeds: int, workers: int, *args: str) -> float:
    cmd = [RFNOC, "sweep", str(PAPER), "--seeds", str(seeds), "--workers", str(workers), "--logs", "none",
           "--out", str(out), *args]  # fmt: skip
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True)
    return time.perf_counter() - t0


def points(out: Path) -> list[dict]:
    res = subprocess.run([RFNOC, "report", str(out), "--format", "json"], check=True, capture_output=True, text=True)
    return json.loads(res.stdout)["sweeps"][0]["points"]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=200)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--figure", type=Path, default=ROOT / "docs" / "estimators.png")
    a = ap.parse_args()
    tmp = Path(tempfile.mkdtemp())
    subprocess.run([RFNOC, "sweep", str(PAPER), "--seeds", "1", "--range", "4", "--out", str(tmp / "warm")],
                   check=True, capture_output=True)  # compile the engine first  # fmt: skip

    grid = [
        "--range",
        "2,3,4",
        "--set",
        "estimator.kind=ekf,ukf,pf",
        "--set",
        "estimator.negative_information=false,true",
    ]
    sweep(tmp / "grid", a.seeds, a.workers, *grid)
    print(f"## {' '.join(['rfnoc sweep paper', *grid, '--seeds', str(a.seeds)])}")
    print("| d̄ | estimator | negative information | diverged | failed | median run RMSE (m) | PCRB (m) "
          "| NEES avg in band | NIS per dof |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|---|")
    for p in sorted(points(tmp / "grid"), key=lambda p: (-p["sensing.range"], p["estimator.kind"])):
        print(f"| {p['sensing.range']:g} m | {p['estimator.kind']} | {p['estimator.negative_information']} "
              f"| {p['diverged']:.1%} | {p['failed']:.1%} | {p['rmse_position_median']:.3f} | {p['pcrb_position']:.3f} "
              f"| {p['nees_avg_in_band']:.0%} | {p['nis_mean']:.2f} |")  # fmt: skip
    dead_reckoning(tmp / "dr", a.seeds, a.workers)
    a.figure.parent.mkdir(parents=True, exist_ok=True)
    subprocess.run([RFNOC, "report", str(tmp / "grid"), "--plot", str(tmp / "fig")], check=True, capture_output=True)
    shutil.copy(tmp / "fig" / "grid-bound.png", a.figure)
    print(f"figure: {a.figure}")

    far = ["--range", "2", "--set", "estimator.kind=ekf,pf", "--set", "estimator.negative_information=true",
           "--set", "estimator.initial_estimate=[-8.0,-4.0,0.0995]",
           "--set", "estimator.initial_covariance=[4,4,0.01]"]  # fmt: skip
    sweep(tmp / "far", a.seeds, a.workers, *far)
    print("\n## initial estimate 2.8 m off, P(0) = diag(4, 4, 0.01), d̄ = 2 m")
    for p in points(tmp / "far"):
        print(f"{p['estimator.kind']} + negative information: diverged {p['diverged']:.1%}, failed {p['failed']:.1%}, "
              f"median run RMSE {p['rmse_position_median']:.3f} m")  # fmt: skip

    print(f"\n## cost on {a.workers} workers, {a.seeds * 2} runs of 600 steps each (wall time of the sweep)")
    for kind in ("ekf", "pf"):
        args = ["--range", "2,4", "--set", f"estimator.kind={kind}", "--set", "estimator.negative_information=true"]
        s = sweep(tmp / f"cost-{kind}", a.seeds, a.workers, *args)
        runs = 2 * a.seeds
        print(f"{kind}: {runs / s:,.0f} runs/s, {s / runs / 600 * a.workers * 1e6:.2f} us per run-step per worker")
    print("(the EKF's 400 runs take a fraction of a second: the sweep's start-up dominates its figure)")
    in_process()
    shutil.rmtree(tmp)


def dead_reckoning(out: Path, seeds: int, workers: int) -> None:
    """The rows of dead reckoning, the baseline without the radio, in the table's format."""
    sweep(out, seeds, workers, "--range", "2,3,4", "--set", "estimator.kind=dead_reckoning")
    for p in sorted(points(out), key=lambda p: -p["sensing.range"]):
        print(f"| {p['sensing.range']:g} m | dead_reckoning | no | {p['diverged']:.1%} | {p['failed']:.1%} "
              f"| {p['rmse_position_median']:.3f} | {p['pcrb_position']:.3f} | {p['nees_avg_in_band']:.0%} "
              "| — (no readings used) |")  # fmt: skip


def in_process(runs: int = 100) -> None:
    """Per run-step in this process, the compiled engine alone (best of 3), paper scenario at 2 and 4 m."""
    import numpy as np

    from rfnoc.core.model import Estimator
    from rfnoc.engine import simulate
    from rfnoc.experiment import prepare
    from rfnoc.scenario import load_scenario, override

    print(f"\n## in-process cost per run-step (compiled engine, {runs} runs of 600 steps, best of 3, 1 core)")
    seeds = [np.random.SeedSequence([1, r]) for r in range(runs)]
    base = {}
    for rng in (4.0, 2.0):
        p = prepare(override(load_scenario(PAPER), {"sensing.range": rng}))
        for kind, neg in (("ekf", False), ("ekf", True), ("ukf", False), ("ukf", True), ("pf", False), ("pf", True)):
            est = Estimator(kind, neg)
            simulate(p.model, p.plan, p.start, seeds[:2], estimator=est)
            best = float("inf")
            for _ in range(3):
                t0 = time.perf_counter()
                simulate(p.model, p.plan, p.start, seeds, estimator=est)
                best = min(best, time.perf_counter() - t0)
            us = best / runs / 600 * 1e6
            base.setdefault(rng, us)
            print(f"d = {rng:g} m, {kind}{' + negative information' if neg else ''}: {us:.2f} us per run-step, "
                  f"{us / base[rng]:.0f}x the EKF")  # fmt: skip


if __name__ == "__main__":
    main()
