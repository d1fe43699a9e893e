"""Speed of rfnoc, side by side in one run: the naive baseline, the single run, the batch engine, sweeps.

    python benchmarks/bench_speed.py [--quick]

Paper scenario, 600 steps, metrics only. Prints runs/s and the ratio to (a). Not a test.
"""

from __future__ import annotations

import argparse
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from naive import naive_gains, naive_run

from rfnoc.core.closed_loop import simulate
from rfnoc.experiment import prepare
from rfnoc.scenario import load_scenario, validate_data

ROOT = Path(__file__).resolve().parent.parent
PAPER = ROOT / "configs" / "paper.yaml"


def best_of(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def sweep_seconds(ranges: str, seeds: int, workers: int) -> float:
    out = Path(tempfile.mkdtemp())
    cmd = [sys.executable, "-m", "rfnoc", "sweep", str(PAPER), "--range", ranges, "--seeds", str(seeds),
           "--workers", str(workers), "--logs", "none", "--out", str(out / "s")]  # fmt: skip
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True)
    elapsed = time.perf_counter() - t0
    shutil.rmtree(out)
    return elapsed


def peak_rss_mib(runs: int) -> float:
    """Peak RSS of a fresh process that prepares the scenario and simulates ``runs`` runs at once.

    Read from VmHWM: ru_maxrss survives execve on Linux, so a child would report this process's peak.
    """
    code = f"""
import numpy as np
from rfnoc.core.closed_loop import simulate
from rfnoc.experiment import prepare
from rfnoc.scenario import load_scenario
p = prepare(load_scenario({str(PAPER)!r}))
simulate(p.model, p.plan, p.start, [np.random.SeedSequence([1, i]) for i in range({runs})])
print(next(line.split()[1] for line in open("/proc/self/status") if line.startswith("VmHWM")))
"""
    return int(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout) / 1024


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="skip the 10,000-run sweeps")
    args = ap.parse_args()
    sc = load_scenario(PAPER)
    p = prepare(sc)
    w = sc.weights()
    rows: list[tuple[str, float]] = []

    def naive() -> None:
        C = naive_gains(p.model, p.plan.nominal, w.Q, w.R, w.Pf)
        naive_run(p.model, p.plan.nominal, C, p.start, np.random.SeedSequence(1))

    rows.append(("(a) naive per-run loop (solve_ivp Riccati + per-step EKF)", 1 / best_of(naive, 2)))
    rows.append(("(b) rfnoc single run: prepare + simulate", 1 / best_of(lambda: simulate(
        p.model, prepare(sc).plan, p.start, [np.random.SeedSequence(1)]), 3)))  # fmt: skip
    for R in (1, 10, 100, 1000):
        seeds = [np.random.SeedSequence([1, i]) for i in range(R)]
        rate = R / best_of(lambda seeds=seeds: simulate(p.model, p.plan, p.start, seeds), 3)
        rows.append((f"(c) batch engine, batch of {R}", rate))
    sweeps = [("2:6:1", 200)] + ([] if args.quick else [("1.5:7.2:0.3", 500)])
    for ranges, seeds in sweeps:
        start, stop, step = map(float, ranges.split(":"))
        runs = (int(round((stop - start) / step)) + 1) * seeds
        for workers in (1, 2):
            rows.append((f"(d) rfnoc sweep, {runs} runs, {workers} worker{'s' if workers > 1 else ''}, end to end",
                         runs / sweep_seconds(ranges, seeds, workers)))  # fmt: skip

    base = rows[0][1]
    print(f"machine: {platform.processor() or platform.machine()}, {len(os.sched_getaffinity(0))} cores, "
          f"Python {platform.python_version()}, numpy {np.__version__}")  # fmt: skip
    print(f"{'':66s} {'runs/s':>10s} {'x (a)':>10s}")
    for name, rate in rows:
        print(f"{name:66s} {rate:10.1f} {rate / base:10.0f}")

    print("\nlinearity (batch of 1000): horizon -> run-steps per second")
    for horizon in (30.0, 60.0, 120.0):
        data = sc.model_dump(mode="json")
        data["time"]["horizon"] = horizon
        data["trajectory"]["speed"] = 0.2 * 60.0 / horizon  # same path, so the plan stays feasible
        q = prepare(validate_data(data))
        seeds = [np.random.SeedSequence([1, i]) for i in range(1000)]
        t = best_of(lambda q=q, seeds=seeds: simulate(q.model, q.plan, q.start, seeds), 2)
        print(f"  {horizon:5.0f} s ({int(horizon / 0.1)} steps): {1000 * horizon / 0.1 / t:12,.0f} run-steps/s")
    base_rss, rss = peak_rss_mib(1), peak_rss_mib(1000)
    print(f"\npeak RSS: 1 run {base_rss:.0f} MiB, 1000-run batch {rss:.0f} MiB "
          f"({(rss - base_rss) * 1024 / 999:.0f} KiB per extra run)")  # fmt: skip


if __name__ == "__main__":
    main()
