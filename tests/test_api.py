"""rfnoc from Python, through its public API only (``import rfnoc``, ``rfnoc.figures``): load and
override, run and read_log, sweep and open_sweep, the DataFrame, figures as objects, no side effects
on import, and the README's Python section and the example, run as written."""

import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import rfnoc

from .conftest import CONFIGS, ROOT

PAPER = CONFIGS / "paper.yaml"
ARRAYS = ("t", "truth", "estimate", "covariance", "heard", "readings", "control")


def test_the_package_offers_its_api():
    for name in ("load", "run", "read_log", "replay", "sweep", "open_sweep", "Sweep", "RunResult", "Scenario"):
        assert name in dir(rfnoc) and getattr(rfnoc, name) is not None
    assert re.fullmatch(r"\d+\.\d+\.\d+.*", rfnoc.__version__)


def test_load_with_overrides_and_variants_are_revalidated(tmp_path):
    sc = rfnoc.load(PAPER, {"sensing.range": 3.0, "controller.law": "kanayama"})
    assert isinstance(sc, rfnoc.Scenario) and sc.sensing.range == 3.0 and sc.controller.law == "kanayama"
    assert sc.sensing.peak == 1.0  # the rest of the section as in the file
    variant = sc.override({"noise.measurement.std": 0.3})
    assert variant.noise.measurement.std == 0.3 and sc.noise.measurement.std == 0.2  # a new scenario
    for bad, says in (({"sensing.rnage": 3}, "did you mean 'sensing.range'"), ({"sensing.range": -1}, "sensing.range"),
                      ({"controller.feedback": "estimated"}, "controller.feedback")):  # fmt: skip
        with pytest.raises(rfnoc.ScenarioError, match=re.escape(says)):
            sc.override(bad)
    copied = sc.model_copy(update={"sensing": {"range": 2.5}})  # pydantic's copy, re-validated
    assert copied.sensing.range == 2.5 and copied.sensing.detection.model == "hard"
    path = tmp_path / "variant.yaml"
    path.write_text(variant.to_yaml())
    assert rfnoc.load(path) == variant


def test_run_and_read_log_give_the_same_arrays(tmp_path):
    sc = rfnoc.load(PAPER, {"sensing.range": 3.0})
    alone = rfnoc.run(sc)
    assert alone.path is None and not list(tmp_path.iterdir())  # no log unless asked
    logged = rfnoc.run(sc, out=tmp_path)
    assert logged.path == tmp_path / "paper-seed1.mcap"
    back = rfnoc.read_log(logged.path)
    N, S = sc.time.steps, sc.sensors.count()
    shapes = {"t": (N + 1,), "truth": (N + 1, 3), "estimate": (N + 1, 3), "covariance": (N + 1, 3, 3),
              "heard": (N + 1, S), "readings": (N + 1, S), "control": (N, 2)}  # fmt: skip
    for name in ARRAYS:
        a, b, c = getattr(alone, name), getattr(logged, name), getattr(back, name)
        assert a.shape == shapes[name] and np.array_equal(a, b) and np.array_equal(a, c), name
    assert back.heard.dtype == bool and back.heard.sum() == (back.readings != 0).sum()
    assert np.array_equal(alone.gains.C, back.gains.C) and np.array_equal(alone.gains.P, back.gains.P)
    assert alone.metrics == logged.metrics == back.metrics and back.status == alone.status == "ok"
    assert back.scenario == sc and math.isclose(alone.metrics["E_nominal"], 8.505, rel_tol=1e-3)
    replayed = rfnoc.replay(logged.path, out=tmp_path / "replay")  # its own estimator over its data: the same
    assert np.array_equal(replayed.estimate, logged.estimate) and replayed.path.name == "paper-seed1-ekf.mcap"
    # a repetition's stream is a sweep row's; another seed is another run
    assert not np.array_equal(rfnoc.run(sc, rep=3).truth, alone.truth)
    assert rfnoc.run(sc, seed=1).metrics == alone.metrics


def test_sweep_to_pandas_with_typed_columns_and_rerun_of_a_row(tmp_path):
    pd = pytest.importorskip("pandas")
    sc = rfnoc.load(PAPER)
    axes = {"sensing.range": [3, 4.5], "controller.R": [[0.05, 0.05], [0.1, 0.1]],
            "estimator.negative_information": [False, True]}  # fmt: skip
    s = rfnoc.sweep(sc, axes, seeds=3, workers=1, out=tmp_path / "s", logs="none")
    df = s.to_pandas()
    assert len(df) == 2 * 2 * 2 * 3 and set(df["status"]) <= {"ok", "diverged"}
    assert pd.api.types.is_numeric_dtype(df["sensing.range"]) and sorted(set(df["sensing.range"])) == [3, 4.5]
    assert all(isinstance(v, list) for v in df["controller.R"]) and [0.1, 0.1] in list(df["controller.R"])
    assert df["estimator.negative_information"].dtype == bool
    assert pd.api.types.is_float_dtype(df["E_nominal"]) and pd.api.types.is_integer_dtype(df["rep"])
    again = rfnoc.open_sweep(tmp_path / "s")
    assert again.results == s.results and again.axes == list(axes)
    agg = again.aggregate()
    assert len(agg) == 8 and all(a["runs"] == 3 for a in agg)
    assert repr(s.aggregate()) == repr(agg)  # kept from the sweep's end: the same as from the table (NaN too)
    point = {"sensing.range": 4.5, "controller.R": [0.1, 0.1], "estimator.negative_information": True}
    rerun = s.run(point, rep=2)
    row = next(r for r in s.results if all(r[k] == v for k, v in point.items()) and r["rep"] == 2)
    assert rerun.metrics == {k: row[k] for k in rerun.metrics} and rerun.truth.shape == (sc.time.steps + 1, 3)
    resumed = rfnoc.sweep(sc, axes, seeds=3, workers=1, out=tmp_path / "s", logs="none")  # nothing left to run
    assert resumed.results == s.results
    paired = s.compare("estimator.negative_information", False)  # rfnoc report --baseline, from Python
    assert len(paired) == 4 and {c["estimator.negative_information"] for c in paired} == {True}
    c = next(c for c in paired if c["sensing.range"] == 3 and c["controller.R"] == [0.05, 0.05])
    pick = df[(df["sensing.range"] == 3) & (df["controller.R"].map(lambda r: r == [0.05, 0.05]))]
    by = {flag: g.set_index("rep")["E_nominal"] for flag, g in pick.groupby("estimator.negative_information")}
    assert c["compared"] == 3 and c["difference"] == pytest.approx((by[True] - by[False]).mean(), rel=1e-12)
    with pytest.raises(rfnoc.SweepError, match="not an axis"):
        s.compare("sensing.peak", 1.0)
    with pytest.raises(rfnoc.SweepError, match="no point"):
        s.run({"sensing.range": 2, "controller.R": [0.1, 0.1], "estimator.negative_information": True}, 0)


def test_figures_are_returned_as_matplotlib_figures(tmp_path):
    pytest.importorskip("matplotlib")
    from matplotlib.figure import Figure

    import rfnoc.figures

    sc = rfnoc.load(PAPER, {"time.horizon": 10.0})
    result = rfnoc.run(sc, out=tmp_path)
    s = rfnoc.sweep(sc, {"sensing.range": [3, 4]}, seeds=2, workers=1, out=tmp_path / "s", logs="none")
    for fig in (rfnoc.figures.run_figure(result), rfnoc.figures.estimation_figure(result.path),
                rfnoc.figures.sweep_figure(s), rfnoc.figures.bound_figure(tmp_path / "s")):  # fmt: skip
        assert isinstance(fig, Figure) and fig.axes
    with pytest.raises(ValueError, match="wrote no log"):
        rfnoc.figures.run_figure(rfnoc.run(sc))


def test_importing_rfnoc_leaves_the_backend_and_the_environment_alone():
    code = (
        "import os, matplotlib; b = matplotlib.get_backend(); env = dict(os.environ)\n"
        "import rfnoc, rfnoc.figures, rfnoc.api, rfnoc.cli, rfnoc.report, rfnoc.sweeps, rfnoc.engine, rfnoc.executors\n"
        "assert matplotlib.get_backend() == b, (b, matplotlib.get_backend())\n"
        "assert dict(os.environ) == env\n"
    )
    env = {**os.environ, "MPLBACKEND": "svg"}  # a backend the user chose, not Agg
    subprocess.run([sys.executable, "-c", code], check=True, env=env, cwd=ROOT)
    # the issue's own check, as given
    cmd = ("import rfnoc, matplotlib; b = matplotlib.get_backend(); import rfnoc.figures; "
           "assert matplotlib.get_backend() == b")  # fmt: skip
    subprocess.run([sys.executable, "-c", cmd], check=True, cwd=ROOT)


def test_the_example_runs(tmp_path):
    pytest.importorskip("pandas")
    pytest.importorskip("matplotlib")
    example = ROOT / "examples" / "range_sweep.py"
    env = {**os.environ, "RFNOC_EXAMPLE_SEEDS": "3", "RFNOC_EXAMPLE_OUT": str(tmp_path)}
    out = subprocess.run([sys.executable, str(example)], check=True, cwd=ROOT, env=env, capture_output=True,
                         text=True, timeout=600).stdout  # fmt: skip
    summary = json.loads(out.strip().splitlines()[-1])
    assert summary["rows"] == 3 * 3 * 2 and Path(summary["figure"]).stat().st_size > 0
