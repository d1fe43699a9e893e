"""The command line end to end: runs in a temporary directory, and every kind of bad input."""

import subprocess
import sys

import pytest
import yaml
from typer.testing import CliRunner

from rfnoc.cli import app
from rfnoc.log import read_run

from .conftest import CONFIGS, scenario_dict

runner = CliRunner()


def test_run_writes_a_log_and_prints_its_summary(tmp_path):
    res = runner.invoke(app, ["run", str(CONFIGS / "paper.yaml"), "--out", str(tmp_path), "--seed", "2"])
    assert res.exit_code == 0, res.output
    path = tmp_path / "paper-seed2.mcap"
    assert str(path) in res.stdout and "E_nominal" in res.stdout and "status: ok" in res.stdout
    log = read_run(path)
    assert log.metadata["rfnoc.scenario"]["seed"] == "2"
    assert log.attachments["paper.yaml"] == (CONFIGS / "paper.yaml").read_bytes()
    assert f"{log.summary['E_nominal']:.4g}" in res.stdout
    assert [p.name for p in tmp_path.iterdir()] == ["paper-seed2.mcap"]  # no .part left behind
    again = runner.invoke(app, ["run", str(CONFIGS / "paper.yaml"), "--out", str(tmp_path), "--seed", "2"])
    assert again.exit_code == 2 and "--force" in again.stderr
    forced = runner.invoke(app, ["run", str(CONFIGS / "paper.yaml"), "--out", str(tmp_path), "--seed", "2", "--force"])
    assert forced.exit_code == 0


@pytest.mark.parametrize("name", ["paper", "sparse", "circle", "figure8", "radio"])
def test_every_shipped_scenario_runs(name, tmp_path):
    res = runner.invoke(app, ["run", str(CONFIGS / f"{name}.yaml"), "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    assert "status: ok" in res.stdout


def edit(path_value: tuple[str, object] | None = None, drop: str | None = None) -> str:
    data = scenario_dict()
    if path_value is not None:
        *parents, leaf = path_value[0].split(".")
        node = data
        for p in parents:
            node = node[p]
        node[leaf] = path_value[1]
    if drop is not None:
        *parents, leaf = drop.split(".")
        node = data
        for p in parents:
            node = node[p]
        del node[leaf]
    return yaml.safe_dump(data, sort_keys=False)


BAD = [
    ("missing file", None, ["no such file"]),
    ("invalid yaml", "name: [unclosed\n", ["invalid YAML", ":2:"]),
    ("empty file", "", ["is empty"]),
    ("not a mapping", "- 1\n- 2\n", ["must be a mapping"]),
    ("unknown key", edit(("sensing.rnage", 4.0)), ["sensing.rnage", "unknown key", "did you mean 'range'"]),
    ("wrong type", edit(("noise.measurement.std", "abc")), ["noise.measurement.std", "valid number"]),
    ("missing field", edit(drop="estimator"), ["estimator", "required field is missing"]),
    ("non-positive range", edit(("sensing.range", 0.0)), ["sensing.range", "greater than 0"]),
    ("negative std", edit(("noise.actuator.std", -0.1)), ["noise.actuator.std", "greater than 0"]),
    ("zero dt", edit(("time.dt", 0.0)), ["time.dt", "greater than 0"]),
    ("dt not dividing", edit(("time.dt", 0.7)), ["time.dt", "does not divide"]),
    ("non-positive horizon", edit(("time.horizon", -5.0)), ["time.horizon", "greater than 0"]),
    ("Q not PD", edit(("controller.Q", [[1, 2, 0], [2, 1, 0], [0, 0, 1]])), ["controller.Q", "not positive definite"]),
    ("R not symmetric", edit(("controller.R", [[1, 0.5], [0, 1]])), ["controller.R", "not symmetric"]),
    ("Pf wrong size", edit(("controller.Pf", [1, 1])), ["controller.Pf", "3 diagonal entries"]),
    ("P0 not PD", edit(("estimator.initial_covariance", [1, 0, 1])), ["estimator.initial_covariance", "positive"]),
    ("zero sensors", edit(("sensors.grid.count", 0)), ["sensors.grid.count", "greater than or equal to 1"]),
    ("sensor shape", edit(("sensors", {"positions": [[1, 2, 3]]})), ["sensors.positions.0", "at most 2"]),
    ("two layouts", edit(("sensors.positions", [[0, 0]])), ["sensors", "exactly one sensor layout"]),
    ("nan", edit(("noise.actuator.std", float("nan"))), ["noise.actuator.std", "finite"]),
    ("infinity", edit(("trajectory.speed", float("inf"))), ["trajectory.speed", "finite"]),
    ("unknown trajectory", edit(("trajectory.type", "spiral")), ["trajectory.type", "unknown type 'spiral'"]),
    ("unknown method", edit(("nominal.method", "magic")), ["nominal.method", "'flatness' or 'tracking'"]),
    ("infeasible", edit(("trajectory.speed", 2.0)), ["trajectory", "rad/s", "beyond its limit"]),
    ("bounded without radius", edit(("noise.actuator", {"model": "bounded", "std": 0.1})), ["needs 'radius'"]),
]


@pytest.mark.parametrize("case, text, expected", BAD, ids=[b[0] for b in BAD])
def test_bad_input_gives_one_clear_line_and_exit_2(case, text, expected, tmp_path):
    path = tmp_path / "scenario.yaml"
    if text is not None:
        path.write_text(text)
    res = runner.invoke(app, ["run", str(path), "--out", str(tmp_path / "out")])
    assert res.exit_code == 2, res.output
    message = res.stderr.strip()
    assert message.startswith("error: ") and str(path) in message
    assert len(message.splitlines()) == 1 and "Traceback" not in res.output
    for part in expected:
        assert part in message, (part, message)
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


def test_two_processes_write_identical_logs(tmp_path):
    for d in ("a", "b"):  # the same command (the log records it), in two directories
        (tmp_path / d).mkdir()
        cmd = [sys.executable, "-m", "rfnoc", "run", str(CONFIGS / "circle.yaml"), "--out", "."]
        subprocess.run(cmd, check=True, capture_output=True, cwd=tmp_path / d)
    assert (tmp_path / "a" / "circle-seed1.mcap").read_bytes() == (tmp_path / "b" / "circle-seed1.mcap").read_bytes()


@pytest.mark.parametrize("make, expected", [("dir", "is a directory"), ("binary", "cannot be read")])
def test_an_unreadable_scenario_file(make, expected, tmp_path):
    path = tmp_path / "scenario.yaml"
    if make == "dir":
        path.mkdir()
    else:
        path.write_bytes(b"\xff\xfe\x00name: x\n")
    res = runner.invoke(app, ["run", str(path), "--out", str(tmp_path / "out")])
    assert res.exit_code == 2 and expected in res.stderr and str(path) in res.stderr
    assert "Traceback" not in res.output


# ---------------------------------------------------------------- the shipped scenarios


def test_a_shipped_scenario_runs_by_its_name_from_anywhere(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # no scenario file here: "paper" is the one shipped with rfnoc
    res = runner.invoke(app, ["run", "paper", "--out", "logs", "--no-viz"])
    assert res.exit_code == 0, res.output
    log = read_run(tmp_path / "logs" / "paper-seed1.mcap")
    assert log.attachments["paper.yaml"] == (CONFIGS / "paper.yaml").read_bytes()
    assert f"{log.summary['E_nominal']:.4g}" == "5.802"  # the paper scenario's number, as the docs give it
    (tmp_path / "paper").write_text("name: [not a scenario")  # a file of that name is what it names
    mine = runner.invoke(app, ["run", "paper", "--out", "logs"])
    assert mine.exit_code == 2 and "paper:1: invalid YAML" in mine.stderr
    gone = runner.invoke(app, ["run", "papr", "--out", "logs"])
    assert gone.exit_code == 2 and "papr: no such file (nor a scenario shipped with rfnoc: circle, figure8, paper" in (
        gone.stderr
    )


def test_scenarios_lists_the_shipped_ones_and_init_copies_one_out(tmp_path):
    import rfnoc

    listed = runner.invoke(app, ["scenarios"])
    assert listed.exit_code == 0
    names = sorted(p.stem for p in CONFIGS.glob("*.yaml"))
    assert list(rfnoc.scenarios()) == names == ["circle", "figure8", "paper", "radio", "sparse"]
    for name, description in rfnoc.scenarios().items():
        assert name in listed.stdout and description[:40] in listed.stdout.replace("\n", " ") or description == ""
    out = runner.invoke(app, ["init", "radio", str(tmp_path / "mine")])
    assert out.exit_code == 0, out.output
    copy = tmp_path / "mine" / "radio.yaml"
    assert copy.read_bytes() == (CONFIGS / "radio.yaml").read_bytes() and str(copy) in out.stdout
    assert rfnoc.load(copy) == rfnoc.load("radio")
    again = runner.invoke(app, ["init", "radio", str(tmp_path / "mine")])
    assert again.exit_code == 2 and "--force" in again.stderr
    assert runner.invoke(app, ["init", "radio", str(tmp_path / "mine"), "--force"]).exit_code == 0
    unknown = runner.invoke(app, ["init", "nope", str(tmp_path)])
    assert unknown.exit_code == 2 and "no scenario shipped with rfnoc is named 'nope': one of circle" in unknown.stderr


def test_an_output_directory_that_is_a_file_is_the_users_error_not_an_internal_one(tmp_path):
    taken = tmp_path / "file"
    taken.write_text("keep")
    for args in (["run", "paper", "--out", str(taken)], ["sweep", "paper", "--range", "3", "--seeds", "2", "--out",
                 str(taken)], ["init", "paper", str(taken)]):  # fmt: skip
        res = runner.invoke(app, args)
        assert res.exit_code == 2 and f"{taken} exists and is not a directory" in res.stderr, (args, res.output)
    assert taken.read_text() == "keep"
