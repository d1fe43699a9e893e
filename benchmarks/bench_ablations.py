"""The README's ablation table and the split of E_nominal, measured with rfnoc sweep and rfnoc report.

    python benchmarks/bench_ablations.py [--seeds 200] [--workers 2]

1. One sweep per ablation on the paper scenario at 4, 3, 2 m, each reported against the paper's
   setting, paired by repetition:
   ``rfnoc sweep paper --range 2,3,4 --seeds 200 --set controller.feedback=estimate,truth,none``
   then ``rfnoc report DIR --baseline controller.feedback=estimate`` (and the same for controller.gain
   and controller.law).
2. The standard question: range x controller.feedback x estimator.kind, reported against
   ``controller.feedback=truth`` (the controller's own cost), whose paired difference for
   ``feedback=estimate`` is what the estimate costs; its figure goes to docs/split.png.
Prints markdown tables. Not a test.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PAPER = ROOT / "rfnoc" / "scenarios" / "paper.yaml"
RFNOC = str(Path(sys.executable).parent / "rfnoc")
ABLATIONS = {
    "controller.feedback": ("estimate", ["truth", "none"]),
    "controller.gain": ("riccati", ["frozen", "constant"]),
    "controller.law": ("neighbouring", ["kanayama"]),
}
RANGES = (4.0, 3.0, 2.0)


def run(*args: str) -> str:
    return subprocess.run([RFNOC, *args], check=True, capture_output=True, text=True).stdout


def sweep(out: Path, seeds: int, workers: int, *args: str) -> None:
    run("sweep", str(PAPER), "--seeds", str(seeds), "--workers", str(workers), "--logs", "none", "--out", str(out),
        *args)  # fmt: skip


def report(out: Path, baseline: str, *args: str) -> dict:
    return json.loads(run("report", str(out), "--format", "json", "--baseline", baseline, *args))["sweeps"][0]


def cell(c: dict) -> str:
    fail = f", {c['failed_setting']} failed" if c["failed_setting"] else ""
    return (f"{c['setting_mean']:.3g} ({c['difference']:+.3g} [{c['ci_low']:+.2g}, {c['ci_high']:+.2g}], "
            f"p {c['wilcoxon_p']:.1g}{fail})")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=200)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--figure", type=Path, default=ROOT / "docs" / "split.png")
    a = ap.parse_args()
    tmp = Path(tempfile.mkdtemp())
    ranges = ",".join(str(r) for r in RANGES)
    print(f"E_nominal (m s), mean over {a.seeds} runs; in brackets the paired difference from the paper's setting "
          "with its 95 % CI, and the Wilcoxon p-value\n")  # fmt: skip
    print("| setting | " + " | ".join(f"{r:g} m" for r in RANGES) + " |")
    print("|---|" + "---|" * len(RANGES))
    baseline_row = None
    for field, (base, others) in ABLATIONS.items():
        out = tmp / field
        sweep(out, a.seeds, a.workers, "--range", ranges, "--set", f"{field}={','.join([base, *others])}")
        rep = report(out, f"{field}={base}")
        comps = rep["paired"]["comparisons"]
        if baseline_row is None:
            by_range = {c["sensing.range"]: c for c in comps}
            failed = {r: by_range[r]["failed_baseline"] for r in RANGES}
            baseline_row = " | ".join(
                f"{by_range[r]['baseline_mean']:.3g}" + (f" ({failed[r]} failed)" if failed[r] else "") for r in RANGES
            )
            print(f"| paper (feedback estimate, gain riccati, law neighbouring) | {baseline_row} |")
        for value in others:
            by_range = {c["sensing.range"]: c for c in comps if c[field] == value}
            print(f"| {field.split('.')[-1]} {value} | " + " | ".join(cell(by_range[r]) for r in RANGES) + " |")
    print("\nThe split: E_nominal fed the truth (the controller's cost) and the paired difference of feeding it the "
          "estimate (the estimate's cost)\n")  # fmt: skip
    out = tmp / "split"
    sweep(out, a.seeds, a.workers, "--range", "2:4:0.5", "--set", "controller.feedback=estimate,truth",
          "--set", "estimator.kind=ekf,pf", "--set", "estimator.negative_information=false,true")  # fmt: skip
    figs = tmp / "figs"
    rep = report(out, "controller.feedback=truth", "--plot", str(figs))
    print("| estimator | range (m) | controller's cost | estimate's cost (95 % CI) | estimate failed |")
    print("|---|---|---|---|---|")
    for c in rep["paired"]["comparisons"]:
        name = c["estimator.kind"] + (" + negative information" if c["estimator.negative_information"] else "")
        print(f"| {name} | {c['sensing.range']:g} | {c['baseline_mean']:.3g} | "
              f"{c['difference']:.3g} [{c['ci_low']:.3g}, {c['ci_high']:.3g}] | {c['failed_setting']} |")  # fmt: skip
    a.figure.parent.mkdir(parents=True, exist_ok=True)
    shutil.copy(figs / "split-paired.png", a.figure)
    print(f"\nfigure: {a.figure}")
    shutil.rmtree(tmp)


if __name__ == "__main__":
    main()
