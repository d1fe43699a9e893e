"""What a run or a sweep will cost, estimated from its size before anything is allocated.

The estimates are rough (within a factor of two on the machine of the README's Speed
section), and are there to refuse work that cannot fit, or would run for hours, before it
takes gigabytes or minutes: steps x sensors x runs, the plan, the log, the results table.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

from .errors import TooLarge

# Measured on the README's machine (paper scenario, 25 sensors, bench_speed.py); rough on purpose.
ENGINE_RUN_STEP_S = 0.2e-6  # s per run-step of the compiled engine, plus ...
ENGINE_SENSOR_STEP_S = 0.003e-6  # ... s per sensor of a run-step (measured 0.28 us at 25 sensors)
PARTICLE_STEP_S = 2.5e-9  # s per particle and (sensor + 8) of a run-step of the particle filter (measured 70 us
# per step at 1,000 particles, 25 sensors, with negative information, 2 m range)
PLAN_STEP_S = {"continuous": 3e-4, "discrete": 2e-5, "constant": 6e-4}  # s per step of the gains' solve (ARE: scipy)
LOG_STEP_S, VIZ_STEP_S = 4e-4, 4e-4  # s per logged sample (JSON, MCAP), and with the Foxglove view
LOG_STEP_BYTES = 2500  # Python objects held per logged sample while the log is written
ROW_BYTES = 2000  # one results.csv row read back as a dict of strings
POINT_BYTES = 20_000  # one grid point: its validated scenario and prepared model
BATCH_BYTES = 256 << 20  # the memory a batch of runs may take; larger chunks are split

MAX_SECONDS = 600.0  # beyond this, a run or sweep needs an explicit yes
POOL_START_S = 0.6  # starting worker processes (forkserver, imports, the kernel): measured 0.5-0.6 s


def batch_bytes_per_run(steps: int, sensors: int) -> int:
    """Memory of one run in a batch (metrics only): its per-step error signals (eleven floats and two
    flags, then the metrics and per-step sums computed from them) and a little per sensor."""
    return 112 * (steps + 1) + 16 * sensors


def run_step_seconds(sensors: int, particles: int = 0) -> float:
    """One run-step of the compiled engine; ``particles`` of a particle filter (0: a Gaussian filter)."""
    return ENGINE_RUN_STEP_S + ENGINE_SENSOR_STEP_S * sensors + PARTICLE_STEP_S * particles * (sensors + 8)


def serial_is_faster(runs: int, steps: int, sensors: int, particles: int = 0) -> bool:
    """Whether a sweep's runs take less time in this process than starting worker processes costs."""
    return runs * steps * run_step_seconds(sensors, particles) < 2 * POOL_START_S


def physical_memory() -> int:
    try:
        return int(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return 8 << 30


@dataclass(frozen=True)
class Estimate:
    """Peak memory (bytes) and wall time (s) of some work, and what it is."""

    memory: float
    seconds: float
    what: str

    def text(self) -> str:
        return f"{self.what}: about {_bytes(self.memory)} and {_duration(self.seconds)}"


def check(estimate: Estimate, max_memory: float | None = None, max_seconds: float = MAX_SECONDS) -> None:
    """Raise :class:`TooLarge` if the estimate exceeds half the machine's memory or ``max_seconds``."""
    limit = physical_memory() / 2 if max_memory is None else max_memory
    if estimate.memory > limit:
        raise TooLarge(estimate, f"more than half of this machine's memory ({_bytes(limit)})")
    if estimate.seconds > max_seconds:
        raise TooLarge(estimate, f"more than {_duration(max_seconds)}")


def run_estimate(steps: int, sensors: int, riccati: str, viz: bool, particles: int = 0) -> Estimate:
    """One logged run: plan, closed loop with its full trace, and the log."""
    trace = 8 * (steps + 1) * (3 + 3 + 9 + 2 + 8) + 9 * (steps + 1) * sensors
    memory = 8 * 23 * (steps + 1) + trace + LOG_STEP_BYTES * (steps + 1) * (2 if viz else 1) + 100e6
    seconds = steps * (
        PLAN_STEP_S.get(riccati, PLAN_STEP_S["continuous"])
        + run_step_seconds(sensors, particles)
        + LOG_STEP_S
        + (VIZ_STEP_S if viz else 0.0)
    )
    return Estimate(memory, seconds, f"one run of {steps:,} steps x {sensors:,} sensors")


def sweep_estimate(
    points: int, seeds: int, steps: int, sensors: int, workers: int, chunk_runs: int, plans: int = 1,
    riccati: str = "continuous", particles: int = 0,
) -> Estimate:  # fmt: skip
    """A sweep of ``points x seeds`` runs in chunks of ``chunk_runs`` on ``workers`` processes, after
    solving ``plans`` distinct plans (nominal and Riccati, one process)."""
    runs = points * seeds
    per_run_step = run_step_seconds(sensors, particles)
    solve = plans * steps * PLAN_STEP_S.get(riccati, PLAN_STEP_S["continuous"])
    seconds = solve + runs * steps * per_run_step / max(1, workers)
    in_flight = batch_bytes_per_run(steps, sensors) * min(chunk_runs, runs) * max(1, workers)
    memory = in_flight + ROW_BYTES * runs + POINT_BYTES * points + 8 * 23 * (steps + 1) + 200e6
    what = f"{points:,} grid points x {seeds:,} seeds = {runs:,} runs of {steps:,} steps x {sensors:,} sensors"
    return Estimate(memory, seconds, what)


def _bytes(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if n < 1024 or unit == "PiB":
            return f"{n:.3g} {unit}"
        n /= 1024
    raise AssertionError


def _duration(s: float) -> str:
    if s < 120:
        return f"{s:.3g} s"
    if s < 7200:
        return f"{s / 60:.3g} min"
    if s < 2 * 86400:
        return f"{s / 3600:.3g} h"
    return f"{s / 86400:.3g} days"
