"""Time `rfnoc run` on a scenario: the whole command in fresh processes, and each stage in-process.

    python benchmarks/bench_run.py [paper] [--repeat 5]

Not a test: run it by hand and read the table. Times are wall seconds, median of repeats.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def median_time(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("scenario", nargs="?", default="paper")
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    out = Path(tempfile.mkdtemp())

    def whole(*extra: str, cache: str) -> None:
        cmd = [sys.executable, "-m", "rfnoc", "run", args.scenario, "--out", str(out), "--force", *extra]
        subprocess.run(cmd, check=True, capture_output=True, env={**os.environ, "RFNOC_CACHE_DIR": cache})

    warm = tempfile.mkdtemp()
    whole(cache=warm)  # fill the plan cache once
    rows = [
        ("rfnoc run, whole process, plan cache cold", median_time(lambda: whole(cache=""), args.repeat)),
        ("rfnoc run, whole process, plan cache warm", median_time(lambda: whole(cache=warm), args.repeat)),
        (
            "rfnoc run --no-viz, whole process, cache cold",
            median_time(lambda: whole("--no-viz", cache=""), args.repeat),
        ),
        (
            "rfnoc run --no-viz, whole process, cache warm",
            median_time(lambda: whole("--no-viz", cache=warm), args.repeat),
        ),  # fmt: skip
        (
            "  start-up: python + imports",
            median_time(lambda: subprocess.run([sys.executable, "-c", "import rfnoc.cli"], check=True), args.repeat),
        ),  # fmt: skip
        (
            "  import scipy.integrate (continuous Riccati only)",
            median_time(
                lambda: subprocess.run([sys.executable, "-c", "import scipy.integrate"], check=True), args.repeat
            ),
        ),  # fmt: skip
    ]

    import numpy as np

    from rfnoc import engine
    from rfnoc.core.nominal import flatness_nominal, tracking_nominal
    from rfnoc.core.riccati import nominal_gains
    from rfnoc.engine import simulate
    from rfnoc.experiment import prepare, run
    from rfnoc.scenario import load_scenario

    sc = load_scenario(args.scenario)
    p = prepare(sc)
    engine.warm_up()
    model, t, start = sc.model(), sc.times(), np.asarray(sc.nominal.start)

    def build_nominal() -> object:
        if sc.nominal.method == "flatness":
            return flatness_nominal(model.robot, sc.desired(), t, start)
        return tracking_nominal(model.robot, sc.desired(), t, start, sc.tracking_gains())

    rows += [
        (
            "  import rfnoc.engine (numba) + load the cached kernel",
            median_time(
                lambda: subprocess.run([sys.executable, "-c", "import rfnoc.engine as e; e.warm_up()"], check=True),
                args.repeat,
            ),
        ),
        ("  load + validate scenario", median_time(lambda: load_scenario(args.scenario), args.repeat)),
        (f"  nominal ({sc.nominal.method})", median_time(build_nominal, args.repeat)),
        (
            "  Riccati, continuous",
            median_time(lambda: nominal_gains(model.robot, p.plan.nominal, sc.weights(), "continuous"), args.repeat),
        ),
        (
            "  Riccati, discrete",
            median_time(lambda: nominal_gains(model.robot, p.plan.nominal, sc.weights(), "discrete"), args.repeat),
        ),
        (
            "  closed loop, 1 run recorded",
            median_time(
                lambda: simulate(p.model, p.plan, p.start, [np.random.SeedSequence(1)], record=True), args.repeat
            ),
        ),
        (
            "  simulate + write the log, --no-viz",
            median_time(lambda: run(p, 1, out, force=True, viz=False), args.repeat),
        ),
        (
            "  simulate + write the log, with viz",
            median_time(lambda: run(p, 1, out, force=True, viz=True), args.repeat),
        ),
    ]
    size_viz = (out / f"{sc.name}-seed1.mcap").stat().st_size
    run(p, 1, out, force=True, viz=False)
    size = (out / f"{sc.name}-seed1.mcap").stat().st_size
    print(f"{'stage':50s} {'seconds':>8s}")
    for name, sec in rows:
        print(f"{name:50s} {sec:8.3f}")
    print(f"log size: {size / 1024:.0f} KiB without viz, {size_viz / 1024:.0f} KiB with")


if __name__ == "__main__":
    main()
