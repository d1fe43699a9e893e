"""rfnoc sweep: the grid, seeds, parallel and Dask equivalence, interruption and resume, errors."""

import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from rfnoc import sweeps as sweep_mod
from rfnoc.cli import app
from rfnoc.cli.options import parse_range, parse_set
from rfnoc.core.closed_loop import simulate
from rfnoc.core.metrics import METRICS, summarize
from rfnoc.experiment import prepare
from rfnoc.log import read_run
from rfnoc.scenario import load_scenario, validate_data
from rfnoc.sweeps import Axis, batching

from .conftest import CONFIGS

ORACLE_LACKS = ("nis_mean", "nis_in_band")  # the numpy oracle computes no NIS (the engine's is tested elsewhere)

runner = CliRunner()
PAPER = str(CONFIGS / "paper.yaml")


def sweep(out: Path, *args: str) -> list[dict[str, str]]:
    res = runner.invoke(app, ["sweep", PAPER, "--out", str(out), *args])
    assert res.exit_code == 0, res.output
    with open(out / "results.csv") as f:
        return list(csv.DictReader(f))


def metric_table(rows):
    return [(r["run_id"], r["status"], *(r[m] for m in METRICS)) for r in rows]


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """3 ranges x 6 seeds on one worker, logs off: the table the other tests must reproduce."""
    out = tmp_path_factory.mktemp("ref")
    return sweep(out, "--range", "2.5,3.5,4.5", "--seeds", "6", "--workers", "1", "--logs", "none")


def test_grid_is_the_product_of_the_axes(tmp_path):
    rows = sweep(tmp_path / "s", "--range", "3:4:1", "--set", "noise.measurement.std=0.1,0.3", "--seeds", "3",
                 "--workers", "1", "--logs", "none")  # fmt: skip
    assert len(rows) == 12
    coords = sorted({(r["sensing.range"], r["noise.measurement.std"]) for r in rows})
    assert coords == [("3.0", "0.1"), ("3.0", "0.3"), ("4.0", "0.1"), ("4.0", "0.3")]
    for c in coords:
        assert sorted(int(r["rep"]) for r in rows if (r["sensing.range"], r["noise.measurement.std"]) == c) == [0, 1, 2]
    assert len({r["run_id"] for r in rows}) == 12
    assert all(r["status"] == "ok" for r in rows)


def test_rows_are_the_documented_runs(reference):
    # Run (point, rep) is SeedSequence([root_seed, rep]) on that point's scenario: check two rows.
    sc = load_scenario(PAPER)
    for row in (reference[0], reference[-1]):
        data = sc.model_dump(mode="json")
        data["sensing"]["range"] = float(row["sensing.range"])
        p = prepare(validate_data(data))
        out = simulate(p.model, p.plan, p.start, [np.random.SeedSequence([1, int(row["rep"])])])
        m = summarize(out.errors, 0.1)
        for name in METRICS:
            if name not in ORACLE_LACKS:
                assert repr(float(m[name][0])) == row[name], name


@pytest.mark.parametrize("chunk", ["1", "4", "18"])
def test_one_and_two_workers_and_any_chunking_give_the_same_table(reference, tmp_path, chunk):
    rows = sweep(tmp_path / "s", "--range", "2.5,3.5,4.5", "--seeds", "6", "--workers", "2", "--logs", "none",
                 "--chunk", chunk)  # fmt: skip
    assert metric_table(rows) == metric_table(reference)


def test_a_local_dask_cluster_gives_the_same_table(reference, tmp_path):
    pytest.importorskip("dask.distributed")
    rows = sweep(tmp_path / "s", "--range", "2.5,3.5,4.5", "--seeds", "6", "--executor", "dask", "--workers", "2",
                 "--logs", "none")  # fmt: skip
    assert metric_table(rows) == metric_table(reference)


def test_resume_runs_only_what_is_missing(reference, tmp_path):
    out = tmp_path / "s"
    first = sweep(out, "--range", "2.5,3.5,4.5", "--seeds", "3", "--workers", "1", "--logs", "none")
    assert len(first) == 9
    # The same sweep with more seeds is a different sweep: refused, not mixed.
    res = runner.invoke(app, ["sweep", PAPER, "--out", str(out), "--range", "2.5,3.5,4.5", "--seeds", "6", "--resume"])
    assert res.exit_code == 2 and "different sweep" in res.stderr
    res = runner.invoke(app, ["sweep", PAPER, "--out", str(out), "--range", "2.5,3.5,4.5", "--seeds", "3"])
    assert res.exit_code == 2 and "--resume" in res.stderr
    # Drop some rows and tear the last line, as a crash mid-append would.
    lines = (out / "results.csv").read_text().splitlines(keepends=True)
    (out / "results.csv").write_text("".join(lines[:4]) + lines[4][:25])
    again = sweep(out, "--range", "2.5,3.5,4.5", "--seeds", "3", "--workers", "1", "--logs", "none", "--resume")
    assert metric_table(again) == metric_table(first)


def interrupt_and_resume(tmp_path: Path, sig: int, reference) -> None:
    out = tmp_path / "s"
    cmd = [sys.executable, "-m", "rfnoc", "sweep", PAPER, "--out", str(out), "--range", "2.5,3.5,4.5",
           "--seeds", "6", "--workers", "2", "--logs", "all", "--chunk", "2"]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    results = out / "results.csv"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and proc.poll() is None:
        if results.exists() and len(results.read_text().splitlines()) >= 2:
            break
        time.sleep(0.002)  # (at 20 ms a fast machine under load finished all 18 runs before the signal: 1 CI in 5)
    assert proc.poll() is None, "the sweep finished before it could be interrupted"
    if sig == signal.SIGKILL:
        os.killpg(proc.pid, sig)  # the whole group: parent and workers die at once
    else:
        proc.send_signal(sig)
    _, stderr = proc.communicate(timeout=60)
    kept = sweep_mod.ResultsTable(results, []).read()
    assert 0 < len(kept) < 18
    if sig in (signal.SIGINT, signal.SIGTERM):
        assert proc.returncode == {signal.SIGINT: 130, signal.SIGTERM: 143}[sig] and b"--resume" in stderr
        assert b"Traceback" not in stderr
    for log in out.glob("logs/*.mcap"):  # a log killed mid-write never takes its final name
        read_run(log)
    if sig in (signal.SIGINT, signal.SIGTERM):
        assert not list(out.glob("logs/*.part"))  # workers finish their chunk, then stop
    rows = sweep(out, "--range", "2.5,3.5,4.5", "--seeds", "6", "--workers", "2", "--logs", "all", "--resume",
                 "--chunk", "5")  # fmt: skip
    assert metric_table(rows) == metric_table(reference)
    for log in out.glob("logs/*.mcap"):
        row = next(r for r in rows if f"range{r['sensing.range']}-rep{int(r['rep']):04d}" == log.stem)
        assert repr(read_run(log).summary["E_nominal"]) == row["E_nominal"]
    assert len(list(out.glob("logs/*.mcap"))) == 18 and not list(out.glob("logs/*.part"))


def test_ctrl_c_keeps_finished_runs_and_resume_completes(reference, tmp_path):
    interrupt_and_resume(tmp_path, signal.SIGINT, reference)


def test_sigterm_stops_like_ctrl_c_and_resume_completes(reference, tmp_path):
    interrupt_and_resume(tmp_path, signal.SIGTERM, reference)


def test_sigkill_then_resume_ends_with_every_run_once(reference, tmp_path):
    interrupt_and_resume(tmp_path, signal.SIGKILL, reference)


def test_logs_first_writes_repetition_zero_of_each_point(tmp_path):
    rows = sweep(tmp_path / "s", "--range", "3,4", "--seeds", "2", "--workers", "1")
    assert len(rows) == 4
    logs = sorted(p.stem for p in (tmp_path / "s" / "logs").iterdir())
    assert logs == ["range3.0-rep0000", "range4.0-rep0000"]  # named by the point's coordinates
    log = read_run(tmp_path / "s" / "logs" / f"{logs[0]}.mcap")
    assert log.metadata["rfnoc.scenario"]["seed_entropy"] == "[1, 0]"


def test_the_plan_is_solved_once_per_distinct_plan(monkeypatch):
    calls = []
    real = batching.prepare
    monkeypatch.setattr(batching, "prepare", lambda sc, **kw: calls.append(sc) or real(sc, **kw))
    sc = load_scenario(PAPER)
    axes = [Axis(*parse_range("2:5:1")), Axis(*parse_set("noise.measurement.std=0.1,0.2"))]
    defn = sweep_mod.SweepDefinition(sc.model_dump(mode="json"), tuple(axes), 2, 1)
    sweep_mod.prepare_points(sweep_mod.expand(defn))
    assert len(calls) == 1  # 8 points, one nominal and Riccati solve
    axes.append(Axis(*parse_set("controller.riccati=continuous,discrete")))
    defn = sweep_mod.SweepDefinition(sc.model_dump(mode="json"), tuple(axes), 2, 1)
    calls.clear()
    sweep_mod.prepare_points(sweep_mod.expand(defn))
    assert len(calls) == 2


def test_range_syntax():
    assert parse_range("1:8:0.5").values == tuple(np.arange(1, 8.25, 0.5))
    assert parse_range("2:6:1").values == (2.0, 3.0, 4.0, 5.0, 6.0)
    assert parse_range("0.1:0.3:0.1").values == (0.1, 0.2, 0.3)
    assert parse_range("3, 1.5").values == (3.0, 1.5)
    assert parse_set("controller.R=[0.1,0.1],[1,1]").values == ([0.1, 0.1], [1, 1])


@pytest.mark.parametrize(
    "args, expected",
    [
        (["--set", "sensing.rnage=1,2"], ["no field 'sensing.rnage'", "did you mean 'sensing.range'"]),
        (["--set", "noise.measurement.std=0.1,-0.2"], ["1 grid point is invalid", "noise.measurement.std=-0.2"]),
        (["--range", "2,0"], ["sensing.range=0.0", "greater than 0"]),
        (["--set", "trajectory.speed=0.2,3.0"], ["cannot run", "trajectory.speed=3.0", "beyond its limit"]),
        (["--range", "1:x:1"], ["'x' is not a number"]),
        (["--range", "4:1:1"], ["stop >= start"]),
        (["--set", "nonsense"], ["FIELD=V1,V2"]),
        (["--seeds", "0"], ["--seeds must be at least 1"]),
        (["--logs", "some"], ["--logs must be one of"]),
        (["--range", "2,3", "--set", "sensing.range=1,2"], ["swept twice: sensing.range"]),
    ],
)
def test_bad_sweeps_are_refused_before_anything_runs(args, expected, tmp_path):
    res = runner.invoke(app, ["sweep", PAPER, "--out", str(tmp_path / "s"), "--seeds", "2", *args])
    assert res.exit_code == 2, res.output
    for part in expected:
        assert part in res.stderr, (part, res.stderr)
    assert "Traceback" not in res.output and not (tmp_path / "s").exists()


def test_a_failing_chunk_becomes_error_rows_and_the_sweep_goes_on(reference):
    from rfnoc.executors import run_serial

    sc = load_scenario(PAPER)
    defn = sweep_mod.SweepDefinition(sc.model_dump(mode="json"), (Axis(*parse_range("3,4")),), 2, 1)
    points = sweep_mod.expand(defn)
    prepared, _ = sweep_mod.prepare_points(points)
    good = sweep_mod.Chunk(((points[1], 0), (points[1], 1)), prepared, 1, (), None)
    broken = sweep_mod.Chunk(((points[0], 0), (points[0], 1)), {}, 1, (), None)
    got: list = []
    header = sweep_mod.columns(defn)
    run_serial([broken, good], lambda c, lines: got.extend(csv.DictReader(lines.splitlines(), header)))
    assert [r["status"] for r in got] == ["error", "error", "ok", "ok"]
    assert "KeyError" in got[0]["reason"] and np.isnan(float(got[0]["E_nominal"]))


def test_a_sweep_row_reruns_alone_with_its_full_log(tmp_path):
    """`rfnoc run SCENARIO --rep R --set ...` (the row's `rerun` column) gives the row's metrics exactly."""
    import shlex

    out = tmp_path / "s"
    rows = sweep(out, "--range", "2.5,3.5", "--set", "noise.measurement.std=0.1,0.3", "--seeds", "3", "--workers", "1",
                 "--logs", "none")  # fmt: skip
    for row in (rows[4], rows[-1]):
        args = shlex.split(row["rerun"])
        assert args[:3] == ["rfnoc", "run", "scenario.yaml"] and f"--rep {row['rep']}" in row["rerun"]
        res = runner.invoke(app, [*args[1:2], str(out / "scenario.yaml"), *args[3:], "--out", str(tmp_path / "r"),
                                  "--no-viz"])  # fmt: skip
        assert res.exit_code == 0, res.output
        log = read_run(tmp_path / "r" / f"paper-seed1-rep{row['rep']}.mcap")
        for m in METRICS:
            assert repr(float(log.summary[m])) == row[m], m
        assert log.metadata["rfnoc.scenario"]["stream_version"] == "2"


def test_a_streamed_grid_gives_the_table_the_whole_grid_gives(reference, tmp_path, monkeypatch):
    """A grid of more than sweeps.STREAMED points is validated point by point as its chunks go out (here with
    the threshold lowered): the same rows as the grid validated first, also across worker processes and a
    resume, and its log names carry the point id."""
    monkeypatch.setattr(sweep_mod, "STREAMED", 2)
    args = ("--range", "2.5,3.5,4.5", "--seeds", "6", "--chunk", "4")
    streamed = sweep(tmp_path / "a", *args, "--workers", "2", "--logs", "none")
    assert metric_table(streamed) == metric_table(reference)
    first = sweep(tmp_path / "b", *args, "--workers", "1", "--logs", "first", "--set", "noise.measurement.std=0.2")
    assert sorted(p.name for p in (tmp_path / "b" / "logs").iterdir()) == sorted(
        f"range{r}-std0.2-{pid[:8]}-rep0000.mcap" for r, pid in {(r["sensing.range"], r["point"]) for r in first}
    )
    lines = (tmp_path / "b" / "results.csv").read_text().splitlines()
    (tmp_path / "b" / "results.csv").write_text("\n".join(lines[:1] + lines[3:14]) + "\n")  # runs lost: resume
    assert metric_table(sweep(tmp_path / "b", *args, "--resume", "--workers", "1", "--logs", "first",
                              "--set", "noise.measurement.std=0.2")) == metric_table(first)  # fmt: skip


def test_a_million_point_grid_starts_with_the_points_of_its_first_chunk(tmp_path):
    """Planned, a million-point grid has validated each axis value alone (2,000 points) and no grid point;
    its first chunk validates the five points it runs, in grid order."""
    sc = load_scenario(PAPER)
    axes = [Axis("sensing.range", tuple(1.0 + 0.01 * i for i in range(1000))),
            Axis("noise.measurement.std", tuple(0.1 + 1e-4 * i for i in range(1000)))]  # fmt: skip
    plan = sweep_mod.plan_sweep(sc, None, axes, 1, 0, tmp_path / "s", "none", False, 2, chunk_runs=5,
                                allow_large=True)  # fmt: skip
    try:
        assert plan.total == 10**6 and plan.reached == []
        chunk = next(iter(plan.chunks))
        assert [dict(pt.coords) for pt, _ in chunk.runs] == [
            {"sensing.range": 1.0, "noise.measurement.std": 0.1 + 1e-4 * i} for i in range(5)
        ]
        assert plan.reached == [pt.point_id for pt, _ in chunk.runs]
    finally:
        plan.lock.release()


def test_a_streamed_grid_refuses_a_bad_value_first_and_a_bad_point_when_it_is_reached(tmp_path, monkeypatch):
    monkeypatch.setattr(sweep_mod, "STREAMED", 2)
    res = runner.invoke(app, ["sweep", PAPER, "--out", str(tmp_path / "s"), "--seeds", "2", "--range", "3,4",
                              "--set", "noise.measurement.std=0.1,-0.2"])  # fmt: skip
    assert res.exit_code == 2 and "1 value is invalid" in res.stderr and "noise.measurement.std=-0.2" in res.stderr
    assert not (tmp_path / "s").exists()
    # each value is valid on the paper's 60 s at 0.1 s, but 0.3 s does not divide a horizon of 1 s
    res = runner.invoke(app, ["sweep", PAPER, "--out", str(tmp_path / "t"), "--seeds", "2", "--workers", "1",
                              "--set", "time.horizon=60.0,1.0", "--set", "time.dt=0.1,0.3"])  # fmt: skip
    assert res.exit_code == 2, res.output
    assert "grid point time.horizon=1.0, time.dt=0.3: time.dt: dt = 0.3 does not divide horizon = 1.0" in res.stderr
    assert "Traceback" not in res.output


CELL = st.text(alphabet=st.sampled_from(["a", "1", ".", "-", " ", ",", '"', "\n", "é"]), max_size=4)


@settings(max_examples=300)
@given(st.lists(st.lists(CELL, min_size=3, max_size=3), min_size=1, max_size=6))
def test_the_table_is_read_and_rewritten_as_the_csv_module_reads_and_writes_it(tmp_path_factory, cells):
    """results.csv's direct split of a table without quotes (rfnoc.sweeps.store) against the csv module, on
    tables with and without commas, quotes and line breaks in their cells."""
    import io

    from rfnoc.sweeps.store import ResultsTable, _read_lines

    header = ["run_id", "point", "rep"]
    rows = [[f"{i}{r[0]}", r[1], str(i)] for i, r in enumerate(cells)]  # unique run ids, reps in order
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerows([header, *rows])
    path = tmp_path_factory.mktemp("t") / "results.csv"
    path.write_text(buf.getvalue(), encoding="utf-8", newline="")
    expected = [r for r in csv.reader(io.StringIO(buf.getvalue()))][1:]
    assert _read_lines(path)[:2] == (header, expected)
    ResultsTable(path, header).rewrite_sorted({})
    assert path.read_text(encoding="utf-8") == buf.getvalue()  # in order already: rewritten as it was
