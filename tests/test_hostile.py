"""The faults a hostile week of use found (issue 15), each reproduced: bad files, races, corrupt logs."""

import os
import stat

import pytest
from typer.testing import CliRunner

from rfnoc.cli import app
from rfnoc.scenario import MAX_FILE_BYTES, ScenarioError, load_scenario, read_scenario

from .conftest import CONFIGS

runner = CliRunner()
PAPER_TEXT = (CONFIGS / "paper.yaml").read_text()


def paper_with(old: str, new: str) -> str:
    assert old in PAPER_TEXT, old
    return PAPER_TEXT.replace(old, new, 1)


GRID = "\n".join(PAPER_TEXT.splitlines()[17:21])  # the grid block of sensors:
BAD_FILES = {
    "negative seed": (paper_with("seed: 1", "seed: -1"), "seed: Input should be greater than or equal to 0"),
    "sexagesimal horizon": (paper_with("horizon: 60.0", "horizon: 1:00"), "time.horizon: Input should be a valid"),
    "horizon 1e308": (paper_with("horizon: 60.0", "horizon: 1e308"), "horizon / dt = inf samples"),
    "5000-digit number": (paper_with("seed: 1", "seed: " + "1" * 5000), "invalid YAML: Exceeds the limit"),
    "deep nesting": ("a: " + "[" * 100_000, "invalid YAML: nested too deeply"),
    "duplicate key": (paper_with("  range: 4.0", "  range: 4.0\n  range: 0.5"), "key 'range' on lines 25 and 26"),
    "reversed random bounds": (
        paper_with(GRID, "  random: {x: [8, -8], y: [-8, 8], count: 9}"),
        "sensors.random.x: the lower bound must come first",
    ),
    "negative layout seed": (
        paper_with(GRID, "  random: {x: [-8, 8], y: [-8, 8], count: 9, seed: -3}"),
        "sensors.random.seed: Input should be greater than or equal to 0",
    ),
}


@pytest.mark.parametrize("case", list(BAD_FILES))
def test_bad_scenario_files_are_clear_errors(tmp_path, case):
    text, expected = BAD_FILES[case]
    path = tmp_path / "s.yaml"
    path.write_text(text)
    for command in (["validate", str(path)], ["run", str(path), "--out", str(tmp_path / "o")]):
        res = runner.invoke(app, command)
        assert res.exit_code == 2, (case, res.output)
        assert expected in res.stderr and str(path) in res.stderr and "Traceback" not in res.output, res.stderr


def test_consecutive_waypoints_must_differ():
    from .conftest import scenario_dict

    data = scenario_dict()
    data["trajectory"] = {"type": "waypoints", "points": [[0, 0], [1, 1], [1, 1], [2, 0]]}
    from rfnoc.scenario import validate_data

    with pytest.raises(ScenarioError, match=r"trajectory.points: points 1 and 2 are the same"):
        validate_data(data)


def test_a_wheel_speed_in_an_error_is_short(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text(paper_with("wheel_radius: 0.0825", "wheel_radius: 1.0e-300"))
    res = runner.invoke(app, ["validate", str(path)])
    assert res.exit_code == 2 and "e+299 rad/s" in res.stderr and len(res.stderr) < 400, res.stderr


def test_dev_zero_is_refused_without_reading_it_all():
    with pytest.raises(ScenarioError, match="larger than 1 MiB"):
        load_scenario("/dev/zero")
    assert MAX_FILE_BYTES == 1 << 20


def test_a_fifo_is_read_once_and_its_bytes_attached(tmp_path):
    fifo = tmp_path / "paper.yaml"
    os.mkfifo(fifo)
    assert stat.S_ISFIFO(fifo.stat().st_mode)
    import threading

    writer = threading.Thread(target=lambda: fifo.write_text(PAPER_TEXT))
    writer.start()
    sc, data = read_scenario(fifo)
    writer.join()
    assert sc.name == "paper" and data == PAPER_TEXT.encode()


def test_run_attaches_the_bytes_of_a_pipe(tmp_path):
    import threading

    from rfnoc.log import read_run

    fifo = tmp_path / "paper.yaml"
    os.mkfifo(fifo)
    writer = threading.Thread(target=lambda: fifo.write_text(PAPER_TEXT))
    writer.start()
    res = runner.invoke(app, ["run", str(fifo), "--out", str(tmp_path / "o"), "--no-viz"])
    writer.join()
    assert res.exit_code == 0, res.output
    assert read_run(tmp_path / "o" / "paper-seed1.mcap").attachments == {"paper.yaml": PAPER_TEXT.encode()}
