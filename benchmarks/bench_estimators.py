"""The estimators' targets (issue "Why tracking fails at short range"), measured with rfnoc sweep.

    python benchmarks/bench_estimators.py [--seeds 200] [--workers 2]

1. ``rfnoc sweep configs/paper.yaml --range 2,3,4 --set estimator.kind=ekf,ukf,pf
   --set estimator.negative_information=false,true --seeds 200``: diverged share, median run RMSE
   (position), the readings-only PCRB, consistency; and the bound figure for the README.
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
PAPER = ROOT / "configs" / "paper.yaml"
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
    print(f"## {' '.join(['rfnoc sweep configs/paper.yaml', *grid, '--seeds', str(a.seeds)])}")
    print("| d̄ | estimator | negative information | diverged | failed | median run RMSE (m) | PCRB (m) "
          "| NEES avg in band | NIS per dof |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|---|")
    for p in sorted(points(tmp / "grid"), key=lambda p: (-p["sensing.range"], p["estimator.kind"])):
        print(f"| {p['sensing.range']:g} m | {p['estimator.kind']} | {p['estimator.negative_information']} "
              f"| {p['diverged']:.1%} | {p['failed']:.1%} | {p['rmse_position_median']:.3f} | {p['pcrb_position']:.3f} "
              f"| {p['nees_avg_in_band']:.0%} | {p['nis_mean']:.2f} |")  # fmt: skip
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
    shutil.rmtree(tmp)


if __name__ == "__main__":
    main()
