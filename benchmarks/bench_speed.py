"""Speed of rfnoc, side by side in one run: the naive baseline, the numpy engine (the oracle), the
compiled engine, sweeps end to end, and a worker's memory.

    python benchmarks/bench_speed.py [--quick]

Paper scenario, 600 steps, metrics only. Prints runs/s and the ratios to (a) and to (b). Not a test.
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

from rfnoc import engine
from rfnoc.core import closed_loop
from rfnoc.experiment import prepare
from rfnoc.scenario import load_scenario, validate_data

ROOT = Path(__file__).resolve().parent.parent
PAPER = ROOT / "rfnoc" / "scenarios" / "paper.yaml"


def best_of(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def sweep_seconds(ranges: str, seeds: int, workers: int) -> float:
    out = Path(tempfile.mkdtemp())
    cmd = [str(Path(sys.executable).parent / "rfnoc"), "sweep", str(PAPER), "--range", ranges, "--seeds", str(seeds),
           "--workers", str(workers), "--logs", "none", "--out", str(out / "s")]  # fmt: skip
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True)
    elapsed = time.perf_counter() - t0
    shutil.rmtree(out)
    return elapsed


WORKER = """
import sys
import numpy as np
from rfnoc.experiment import prepare
from rfnoc.scenario import load_scenario
from rfnoc.sweeps import Point, Chunk, run_chunk
sc = load_scenario(sys.argv[1])
p = prepare(sc)
pt = Point((), sc, "p", "plan", "batch")
done = 0
for target in map(int, sys.argv[2:]):
    while done < target:
        run_chunk(Chunk(tuple((pt, done + i) for i in range(1000)), {"p": p}, 1, (), None))
        done += 1000
    hwm = next(line.split()[1] for line in open("/proc/self/status") if line.startswith("VmHWM"))
    print(done, int(hwm) / 1024, flush=True)
"""


BASELINE_COMMIT = "cb2d3f3"  # the last commit with the numpy engine as the engine (stream version 1)


def numpy_engine_before() -> object | None:
    """The numpy engine as it was the engine (before the compiled one), from git: its ``simulate``."""
    import importlib
    import sys as _sys

    root = Path(tempfile.mkdtemp()) / "rfnoc_v1_core"
    root.mkdir()
    try:
        names = subprocess.run(["git", "ls-tree", "--name-only", f"{BASELINE_COMMIT}:rfnoc/core"], cwd=ROOT,
                               capture_output=True, text=True, check=True).stdout.split()  # fmt: skip
        for name in names:
            text = subprocess.run(["git", "show", f"{BASELINE_COMMIT}:rfnoc/core/{name}"], cwd=ROOT,
                                  capture_output=True, text=True, check=True).stdout  # fmt: skip
            (root / name).write_text(text)
    except (OSError, subprocess.CalledProcessError):
        return None  # not a git checkout with that history
    _sys.path.insert(0, str(root.parent))
    return importlib.import_module("rfnoc_v1_core.closed_loop").simulate


def worker_peak_rss(*after: int) -> list[tuple[int, float]]:
    """Peak RSS (MiB) of a process doing a sweep worker's job (chunks of 1000 runs) after so many runs."""
    res = subprocess.run([sys.executable, "-c", WORKER, str(PAPER), *map(str, after)], capture_output=True,
                         text=True, check=True)  # fmt: skip
    return [(int(a), float(b)) for a, b in (line.split() for line in res.stdout.splitlines())]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="skip the 10,000-run sweeps and the 100,000-run memory check")
    args = ap.parse_args()
    sc = load_scenario(PAPER)
    p = prepare(sc)
    w = sc.weights()
    engine.warm_up()
    rows: list[tuple[str, float]] = []

    def naive() -> None:
        C = naive_gains(p.model, p.plan.nominal, w.Q, w.R, w.Pf)
        naive_run(p.model, p.plan.nominal, C, p.start, np.random.SeedSequence(1))

    def batch(sim, R: int) -> float:
        seeds = [np.random.SeedSequence([1, i]) for i in range(R)]
        return R / best_of(lambda: sim(p.model, p.plan, p.start, seeds), 3)

    rows.append(("(a) naive per-run loop (solve_ivp Riccati + per-step EKF)", 1 / best_of(naive, 2)))
    before = numpy_engine_before()
    if before is not None:
        rows.append((f"(b) numpy engine as it was the engine ({BASELINE_COMMIT}), batch of 1000", batch(before, 1000)))
    rows.append(("(b') numpy engine now, the test oracle (per-run draws in Python), batch of 1000",
                 batch(closed_loop.simulate, 1000)))  # fmt: skip
    rows.append(("(c) rfnoc single run: prepare + simulate", 1 / best_of(lambda: engine.simulate(
        p.model, prepare(sc).plan, p.start, [np.random.SeedSequence(1)]), 3)))  # fmt: skip
    for R in (1, 10, 100, 1000):
        rows.append((f"(c) compiled engine, batch of {R}", batch(engine.simulate, R)))
    sweeps = [("4", 1000)] + ([] if args.quick else [("4", 10000)])
    for ranges, seeds in sweeps:
        for workers in (1, 2):
            rows.append((f"(d) rfnoc sweep --range {ranges} --seeds {seeds} --workers {workers}, end to end",
                         seeds / sweep_seconds(ranges, seeds, workers)))  # fmt: skip

    base, numpy_engine = rows[0][1], rows[1][1]
    print(f"machine: {platform.processor() or platform.machine()}, {len(os.sched_getaffinity(0))} cores, "
          f"Python {platform.python_version()}, numpy {np.__version__}, numba {engine.numba_version()}")  # fmt: skip
    print(f"{'':72s} {'runs/s':>10s} {'x (a)':>8s} {'x (b)':>8s}")
    for name, rate in rows:
        print(f"{name:72s} {rate:10.1f} {rate / base:8.0f} {rate / numpy_engine:8.2f}")

    print("\nlinearity of the compiled engine (batch of 1000): horizon -> run-steps per second")
    for horizon in (30.0, 60.0, 120.0):
        data = sc.model_dump(mode="json")
        data["time"]["horizon"] = horizon
        data["trajectory"]["speed"] = 0.2 * 60.0 / horizon  # same path, so the plan stays feasible
        q = prepare(validate_data(data))
        seeds = [np.random.SeedSequence([1, i]) for i in range(1000)]
        t = best_of(lambda q=q, seeds=seeds: engine.simulate(q.model, q.plan, q.start, seeds), 2)
        print(f"  {horizon:5.0f} s ({int(horizon / 0.1)} steps): {1000 * horizon / 0.1 / t:12,.0f} run-steps/s")
    after = (1000, 10000) if args.quick else (1000, 100000)
    print(
        "\na sweep worker's peak RSS: " + ", ".join(f"after {n:,} runs {m:.0f} MiB" for n, m in worker_peak_rss(*after))
    )


if __name__ == "__main__":
    main()
