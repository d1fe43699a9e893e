"""How tracking degrades as the sensing range shrinks, with and without negative information:
build a scenario in Python, sweep two fields, plot a curve from the DataFrame, open one run.

    python examples/range_sweep.py        (RFNOC_EXAMPLE_SEEDS=50, RFNOC_EXAMPLE_OUT=runs/example)
"""

import json
import os
from pathlib import Path

from matplotlib.figure import Figure

import rfnoc

seeds = int(os.environ.get("RFNOC_EXAMPLE_SEEDS", "50"))
out = Path(os.environ.get("RFNOC_EXAMPLE_OUT", "runs/example"))

# The paper's scenario, with a noisier radio: a re-validated variant (a bad field is a clear error).
scenario = rfnoc.load("paper", {"noise.measurement.std": 0.25})

# Two fields swept, every repetition drawing the same noise at every point (paired comparisons).
sweep = rfnoc.sweep(
    scenario,
    {"sensing.range": [2.0, 3.0, 4.0], "estimator.negative_information": [False, True]},
    seeds=seeds,
    out=out / "sweep",
    logs="none",
)
df = sweep.to_pandas()  # one row per run; sensing.range is a float column, the flag a bool column
medians = df.groupby(["estimator.negative_information", "sensing.range"])["E_nominal"].median()
print(medians)

fig = Figure(figsize=(6, 4), layout="constrained")  # no pyplot: the caller's backend is left alone
ax = fig.subplots()
for negative, curve in medians.groupby(level=0):
    ranges = curve.index.get_level_values("sensing.range")
    ax.plot(ranges, curve.values, "o-", label="negative information" if negative else "readings only (the paper's)")
ax.set_xlabel("sensing range (m)")
ax.set_ylabel("median E_nominal (m s)")
ax.set_yscale("log")
ax.legend()
figure = out / "range_sweep.png"
fig.savefig(figure, dpi=120)

# One run again, with its whole trace: the worst EKF run at 2 m.
worst = df[(df["sensing.range"] == 2.0) & ~df["estimator.negative_information"]].sort_values("E_nominal").iloc[-1]
run = sweep.run({"sensing.range": 2.0, "estimator.negative_information": False}, rep=int(worst["rep"]))
print(f"the worst readings-only run at 2 m, repetition {int(worst['rep'])}: {run.status} {run.reason}")
print(json.dumps({"rows": len(df), "figure": str(figure), "worst_E_nominal": run.metrics["E_nominal"]}))
