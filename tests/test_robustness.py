"""Faults lose nothing and explain themselves: killed writes, numerical faults, fuzzed input, debug output."""

import csv
import json
import subprocess
import sys

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader
from typer.testing import CliRunner

from rfnoc import cli
from rfnoc.api import runs as api_runs
from rfnoc.cli import app
from rfnoc.core.closed_loop import simulate
from rfnoc.errors import ScenarioError
from rfnoc.experiment import prepare
from rfnoc.log import read_run
from rfnoc.scenario import Scenario, load_scenario, validate_data

from .conftest import CONFIGS, scenario_dict

runner = CliRunner()

KILL_MID_WRITE = """
import os, signal, sys
import numpy as np
from rfnoc.log.mcap_writer import FastWriter
from rfnoc.experiment import prepare, run
from rfnoc.scenario import load_scenario
written = 0
real = FastWriter._close_chunk
def close_chunk(self):
    global written
    if self._messages and written == 20:  # about 200 of 601 samples in (60 chunks): die as a power cut would
        os.kill(os.getpid(), signal.SIGKILL)
    written += bool(self._messages)
    real(self)
FastWriter._close_chunk = close_chunk
run(prepare(load_scenario(sys.argv[1])), 7, __import__("pathlib").Path(sys.argv[2]))
"""


def test_a_run_killed_mid_write_leaves_no_final_log_and_recover_salvages_it(tmp_path, paper_prepared):
    proc = subprocess.run([sys.executable, "-c", KILL_MID_WRITE, str(CONFIGS / "paper.yaml"), str(tmp_path)])
    assert proc.returncode == -9
    assert not (tmp_path / "paper-seed7.mcap").exists()
    (part,) = tmp_path.glob("paper-seed7.mcap.*.part")
    res = runner.invoke(app, ["recover", str(part)])
    assert res.exit_code == 0, res.output
    log = read_run(tmp_path / "paper-seed7.recovered.mcap")
    kept = log.t.size
    assert 150 < kept < 250  # what the 20 flushed chunks held (viz on); the open chunk is lost
    tr = simulate(paper_prepared.model, paper_prepared.plan, paper_prepared.start, [np.random.SeedSequence(7)],
                  record=True).trace  # fmt: skip
    assert np.array_equal(log.truth, tr.truth[0, :kept]) and np.array_equal(log.control, tr.control[0, :kept])
    assert log.metadata["rfnoc.summary"]["status"] == "recovered"
    assert "rfnoc.model" in log.metadata and log.attachments == {}
    with open(tmp_path / "paper-seed7.recovered.mcap", "rb") as f:  # the Foxglove channels come along
        topics = {c.topic for c in make_reader(f).get_summary().channels.values()}
    assert {"/tf", "/scene", "/metrics"} <= topics
    again = runner.invoke(app, ["recover", str(part)])
    assert again.exit_code == 2 and "--force" in again.stderr
    report = runner.invoke(app, ["report", str(tmp_path / "paper-seed7.recovered.mcap")])
    assert report.exit_code == 0 and "recovered" in report.stdout


def test_recover_refuses_a_file_that_is_not_an_rfnoc_log(tmp_path):
    junk = tmp_path / "x.mcap.part"
    junk.write_bytes(b"\x89MCAP0\r\n" + b"\x00" * 20)
    res = runner.invoke(app, ["recover", str(junk)])
    assert res.exit_code == 2 and "no rfnoc.model record" in res.stderr


def huge_Q() -> dict:
    data = scenario_dict()
    data["controller"]["Q"] = [1e300, 1e300, 1e300]  # finite and positive definite, but the solve overflows
    return data


def test_a_failing_riccati_solve_is_recorded_not_crashed(tmp_path):
    path = tmp_path / "q.yaml"
    path.write_text(yaml.safe_dump(huge_Q()))
    res = runner.invoke(app, ["run", str(path), "--out", str(tmp_path / "out")])
    assert res.exit_code == 1 and "Riccati integration failed" in res.stderr and "Traceback" not in res.output
    log = read_run(tmp_path / "out" / "paper-seed1.mcap")
    assert log.metadata["rfnoc.summary"]["status"] == "riccati" and log.t.size == 0
    assert "Riccati" in log.metadata["rfnoc.summary"]["reason"]
    val = runner.invoke(app, ["validate", str(path)])
    assert val.exit_code == 1 and "the Riccati solve fails" in val.stderr


def test_a_sweep_point_whose_riccati_fails_becomes_rows_and_the_sweep_goes_on(tmp_path):
    out = tmp_path / "s"
    axis = "controller.Q=[1,1,0.5],[1e300,1e300,1e300]"
    args = ["sweep", str(CONFIGS / "paper.yaml"), "--set", axis, "--seeds", "3", "--workers", "1", "--out", str(out)]
    res = runner.invoke(app, args)
    assert res.exit_code == 0, res.output
    with open(out / "results.csv") as f:
        rows = list(csv.DictReader(f))
    statuses = sorted((r["controller.Q"], r["status"]) for r in rows)
    assert [s for _, s in statuses] == ["ok"] * 3 + ["riccati"] * 3
    assert all("Riccati" in r["reason"] for r in rows if r["status"] == "riccati")


def test_diverged_and_nonfinite_runs_are_results_with_reasons(tmp_path):
    data = scenario_dict()
    data["sensing"]["range"] = 2.0
    p = prepare(validate_data(data))
    out = simulate(p.model, p.plan, p.start, [np.random.SeedSequence([1, i]) for i in range(20)])
    diverged = [r for s, r in zip(out.status, out.reason, strict=True) if s == "diverged"]
    assert diverged and all("m off at t =" in r for r in diverged)
    data = scenario_dict()
    data["noise"]["measurement"]["std"] = 1e-200  # its variance underflows to 0: the update divides by it
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump(data))
    res = runner.invoke(app, ["run", str(path), "--out", str(tmp_path)])
    assert res.exit_code == 0 and "nonfinite" in res.stdout
    log = read_run(tmp_path / "paper-seed1.mcap")  # written, NaN as null, read back as NaN
    assert np.isnan(log.estimate).any() and log.metadata["rfnoc.summary"]["status"] == "nonfinite"


def test_validate_prints_the_resolved_scenario_and_schema_describes_it():
    res = runner.invoke(app, ["validate", str(CONFIGS / "sparse.yaml")])
    assert res.exit_code == 0
    resolved = yaml.safe_load(res.stdout)
    assert validate_data(resolved) == load_scenario(CONFIGS / "sparse.yaml")
    assert resolved["robot"]["wheel_radius"] == 0.0825  # a default, filled in
    schema = json.loads(runner.invoke(app, ["schema"]).stdout)
    assert set(schema["properties"]) == set(Scenario.model_fields)
    assert schema["additionalProperties"] is False


def test_figures_are_not_overwritten_silently(tmp_path, paper_prepared):
    from rfnoc.experiment import run

    log = run(paper_prepared, 1, tmp_path).path
    first = runner.invoke(app, ["report", str(log), "--plot", str(tmp_path / "fig")])
    assert first.exit_code == 0
    second = runner.invoke(app, ["report", str(log), "--plot", str(tmp_path / "fig")])
    assert second.exit_code == 2 and "--force" in second.stderr
    assert runner.invoke(app, ["report", str(log), "--plot", str(tmp_path / "fig"), "--force"]).exit_code == 0


def test_an_unexpected_error_is_one_line_unless_debug(monkeypatch, capsys):
    def boom(path):
        raise RuntimeError("boom")

    monkeypatch.setattr(api_runs, "read_scenario", boom)
    for argv, expect_trace in ((["rfnoc", "run", "x.yaml"], False), (["rfnoc", "--debug", "run", "x.yaml"], True)):
        monkeypatch.setattr(sys, "argv", argv)
        if expect_trace:
            with pytest.raises(RuntimeError, match="boom"):
                cli.main()
        else:
            with pytest.raises(SystemExit) as exc:
                cli.main()
            assert exc.value.code == 1
            assert "internal error: RuntimeError: boom" in capsys.readouterr().err


# ---------------------------------------------------------------- the loader never crashes

VALUES = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-10, 10)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=5),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner, max_size=4),
    max_leaves=12,
)


def paths_of(d, prefix=()):
    for k, v in d.items():
        yield (*prefix, k)
        if isinstance(v, dict):
            yield from paths_of(v, (*prefix, k))


PAPER = scenario_dict()
PATHS = list(paths_of(PAPER))


@settings(max_examples=3 * settings.default.max_examples, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(st.sampled_from(PATHS), VALUES, st.booleans()), min_size=1, max_size=4))
def test_mutated_scenarios_give_a_scenario_or_a_scenario_error(mutations):
    data = json.loads(json.dumps(PAPER))
    for path, value, delete in mutations:
        node = data
        for key in path[:-1]:
            node = node.get(key) if isinstance(node, dict) else None
        if isinstance(node, dict):
            if delete:
                node.pop(path[-1], None)
            else:
                node[path[-1]] = value
    try:
        validate_data(data, "fuzz.yaml")
    except ScenarioError as e:
        assert str(e).startswith("fuzz.yaml") and "\n" not in e.message


@settings(max_examples=2 * settings.default.max_examples, deadline=None)
@given(st.one_of(VALUES, st.text(max_size=200)))
@example({"type": None})  # found in CI: a top-level 'type' key was taken for a tagged union's
def test_random_documents_give_a_scenario_error(doc):
    text = doc if isinstance(doc, str) else yaml.safe_dump(doc)
    try:
        validate_data(yaml.safe_load(text), "fuzz.yaml")
    except ScenarioError:
        pass
    except yaml.YAMLError:
        pass  # load_scenario turns these into ScenarioError: tested on its own below


@settings(
    max_examples=settings.default.max_examples,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
@given(st.binary(max_size=300))
def test_random_bytes_as_a_file_give_a_scenario_error(tmp_path, data):
    path = tmp_path / "fuzz.yaml"
    path.write_bytes(data)
    try:
        load_scenario(path)
    except ScenarioError as e:
        assert str(path) in str(e)


def test_exponent_floats_read_as_numbers(tmp_path):
    # YAML 1.1 (PyYAML's default) reads 1e-3 as a string; a scenario must not.
    text = (CONFIGS / "paper.yaml").read_text().replace("std: 0.2}", "std: 2e-1}")
    path = tmp_path / "e.yaml"
    path.write_text(text)
    assert load_scenario(path).noise.measurement.std == 0.2
