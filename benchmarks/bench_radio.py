"""The engine's throughput with the log-distance model against the quartic (the issue's target, 1.5x,
is not met: 2.64x measured, see the README's "Sensing models").

    python benchmarks/bench_radio.py [--runs 1000] [--repeat 5]

Paper scenario, EKF, metrics only, one process; the log-distance radio has the paper's emergent
range (4 m: rss_at_ref -40 dBm, n 2.5, sensitivity -55 dBm, 3 dB shadowing). Not a test.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

import rfnoc
from rfnoc.engine import simulate
from rfnoc.experiment import prepare

ROOT = Path(__file__).resolve().parent.parent
RADIO = {"sensing.model": "log_distance", "sensing.rss_at_ref": -40.0, "sensing.exponent": 2.5,
         "sensing.shadowing_std": 3.0, "sensing.sensitivity": -55.0}  # fmt: skip
VARIANTS = {
    "quartic (the paper's)": {},
    "log_distance, white shadowing": RADIO,
    "log_distance, correlated (2 m), 10 % loss, 1 dB steps, drawn offsets": {
        **RADIO, "sensing.correlation_distance": 2.0, "sensing.packet_loss": 0.1, "sensing.quantization": 1.0,
        "sensing.offsets": {"std": 2.0},
    },
}  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--repeat", type=int, default=5)
    a = ap.parse_args()
    base = rfnoc.load(ROOT / "rfnoc" / "scenarios" / "paper.yaml")
    seeds = [np.random.SeedSequence([1, r]) for r in range(a.runs)]
    prepared = {name: prepare(base.override(changes) if changes else base) for name, changes in VARIANTS.items()}
    for p in prepared.values():
        simulate(p.model, p.plan, p.start, seeds[:2])  # compile or load the kernel
    best = dict.fromkeys(prepared, np.inf)
    for _ in range(a.repeat):  # the variants in turn, so that a slow spell of the machine hits them all
        for name, p in prepared.items():
            best[name] = min(best[name], _timed(lambda p=p: simulate(p.model, p.plan, p.start, seeds)))
    rates = {name: a.runs / t for name, t in best.items()}
    quartic = rates["quartic (the paper's)"]
    print(f"{'':70s} runs/s   x quartic")
    for name, rate in rates.items():
        print(
            f"{name:70s} {rate:7,.0f}   {quartic / rate:.2f}x slower" if rate != quartic else f"{name:70s} {rate:7,.0f}"
        )


def _timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


if __name__ == "__main__":
    main()
