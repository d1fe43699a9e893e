"""rfnoc report: metrics from logs, comparisons, sweep aggregates and the critical range, figures."""

import json
import struct

import numpy as np
import pytest
from typer.testing import CliRunner

from rfnoc.cli import app
from rfnoc.core.metrics import METRICS
from rfnoc.experiment import run
from rfnoc.log import read_run
from rfnoc.report import run_report
from rfnoc.stats import critical_ranges

from .conftest import CONFIGS

runner = CliRunner()


@pytest.fixture(scope="module")
def logs(paper_prepared, tmp_path_factory):
    out = tmp_path_factory.mktemp("logs")
    return [run(paper_prepared, s, out) for s in (1, 2)], out


@pytest.fixture(scope="module")
def sweep_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep") / "s"
    res = runner.invoke(app, ["sweep", str(CONFIGS / "paper.yaml"), "--range", "2,3,4", "--seeds", "4",
                              "--workers", "1", "--out", str(out)])  # fmt: skip
    assert res.exit_code == 0, res.output
    return out


def test_metrics_from_the_messages_equal_the_runs(logs):
    results, _ = logs
    for result in results:
        report = run_report(result.path)
        assert report.disagreements == {}
        for k in METRICS:
            assert np.isclose(report.metrics[k], result.metrics[k], rtol=1e-12, atol=1e-15), k


def test_json_output_parses_and_carries_every_metric(logs, sweep_dir):
    results, _ = logs
    res = runner.invoke(app, ["report", str(results[0].path), str(sweep_dir), "--format", "json"])
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    assert set(data["runs"][0]["metrics"]) == set(METRICS)
    assert data["runs"][0]["parameters"]["sensing_range"] == 4.0
    points = data["sweeps"][0]["points"]
    assert [p["sensing.range"] for p in points] == [2.0, 3.0, 4.0] and all(p["runs"] == 4 for p in points)
    assert data["sweeps"][0]["critical_range"][0]["interval"][1] in (2.0, 3.0, 4.0)


def test_a_directory_of_logs_and_compare(logs):
    _, out = logs
    res = runner.invoke(app, ["report", str(out), "--compare"])
    assert res.exit_code == 0, res.output
    assert "paper-seed1.mcap" in res.stdout and "paper-seed2.mcap" in res.stdout
    csv_out = runner.invoke(app, ["report", str(out), "--format", "csv"]).stdout.splitlines()
    assert len(csv_out) == 3 and csv_out[0].startswith("path,status,scenario")


def test_a_tampered_summary_is_reported(paper_prepared, tmp_path):
    # Rewrite a log with a wrong summary record: the report trusts the messages and says so.
    from rfnoc.log import Filtered, open_log, write_run

    result = run(paper_prepared, 3, tmp_path)
    log = read_run(result.path)
    bad = tmp_path / "tampered.mcap"
    with open_log(bad, "test") as w:
        write_run(w, log.t, log.desired, log.nominal, log.u_nominal[:-1], log.truth, log.estimate, log.covariance,
                  np.array([[j in v for j in range(25)] for v in log.visible]),
                  np.array([[dict(zip(v, z, strict=True)).get(j, 0.0) for j in range(25)]
                            for v, z in zip(log.visible, log.readings, strict=True)]),
                  log.control, np.vstack([log.gain_P, log.gain_P[-1:]]), log.gain_C,
                  Filtered(log.nis, log.ess, log.prior, log.prior_covariance))  # fmt: skip
        for name, data in log.metadata.items():
            if name == "rfnoc.summary":
                data = {**data, "json": json.dumps({**log.summary, "E_nominal": 1.0})}
            w.metadata(name, data)
    res = runner.invoke(app, ["report", str(bad)])
    assert res.exit_code == 0
    assert "E_nominal is 1.0 in the summary record" in res.stderr
    assert f"{result.metrics['E_nominal']:.4g}" in res.stdout


def test_critical_range_and_its_interval():
    pts = [{"sensing.range": r, "E_nominal_median": m} for r, m in [(1.0, 50.0), (2.0, 12.0), (3.0, 9.0), (4.0, 5.0),
                                                                    (5.0, 6.0)]]  # fmt: skip
    (c,) = critical_ranges(pts, ["sensing.range"], 2.0)
    assert c["critical_range"] == 3.0 and c["interval"] == [2.0, 3.0] and c["best_median_E_nominal"] == 5.0
    (c,) = critical_ranges(pts, ["sensing.range"], 20.0)
    assert c["critical_range"] == 1.0 and c["interval"] == [None, 1.0]
    # per value of another swept field
    two = [{**p, "noise.measurement.std": s} for p in pts for s in (0.1, 0.2)]
    assert len(critical_ranges(two, ["sensing.range", "noise.measurement.std"], 2.0)) == 2


def png_size(path):
    head = path.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", head[16:24])


def test_figures_are_written_with_the_expected_size(logs, sweep_dir, tmp_path):
    results, _ = logs
    res = runner.invoke(app, ["report", str(results[0].path), str(sweep_dir), "--plot", str(tmp_path / "fig")])
    assert res.exit_code == 0, res.output
    fig = tmp_path / "fig"
    assert png_size(fig / "paper-seed1-fig2.png") == (1800, 2100)  # 12 x 14 in at 150 dpi
    assert png_size(fig / "paper-seed1-estimation.png") == (1500, 2250)  # 10 x 15 in: heard, errors, NEES, NIS
    assert png_size(fig / f"{sweep_dir.name}-sweep.png") == (2250, 690)
    assert all(p.stat().st_size > 20_000 for p in fig.iterdir())


def test_the_drawn_paths_are_the_logged_ones(logs):
    from rfnoc import figures

    results, _ = logs
    log = read_run(results[0].path)
    fig = figures.run_figure(log)
    lines = {ln.get_label(): ln.get_xydata() for ln in fig.axes[0].get_lines()}
    assert np.array_equal(lines["true"], log.truth[:, :2])
    assert np.array_equal(lines["estimate"], log.estimate[:, :2])
    assert np.array_equal(lines["nominal"], log.nominal[:, :2])
    snapshot = fig.axes[1]  # (b): heard sensors lit at t = 0.2 s
    k = int(np.argmin(np.abs(log.t - 0.2)))
    lit = [c for c in snapshot.collections if c.get_label() == "heard"][0].get_offsets()
    assert np.array_equal(np.asarray(lit), np.asarray(log.model["sensors"])[log.visible[k]])


def test_animation_writes_a_gif(logs, tmp_path):
    results, _ = logs
    gif = tmp_path / "run.gif"
    res = runner.invoke(app, ["report", str(results[0].path), "--animate", str(gif), "--frame-every", "10"])
    assert res.exit_code == 0, res.output
    assert gif.read_bytes()[:6] in (b"GIF89a", b"GIF87a") and "7 frames" in res.stdout
    from PIL import Image

    with Image.open(gif) as im:
        assert im.n_frames == 7 and im.size == (560, 560)


@pytest.mark.parametrize(
    "args, message",
    [
        (["nowhere.mcap"], "no such file"),
        (["--format", "xml", "."], "--format must be"),
        (["--tolerance", "0.5", "."], "--tolerance must be at least 1"),
    ],
)
def test_bad_report_input(args, message, tmp_path):
    res = runner.invoke(app, ["report", *args])
    assert res.exit_code == 2 and message in res.stderr and "Traceback" not in res.output


def test_a_file_that_is_not_a_log(tmp_path):
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap file at all")
    res = runner.invoke(app, ["report", str(junk)])
    assert res.exit_code == 2 and "not a readable rfnoc log" in res.stderr


def test_importing_the_figures_leaves_the_users_matplotlib_backend_alone():
    import os
    import subprocess
    import sys

    code = (
        "import rfnoc, matplotlib; b = matplotlib.get_backend(); import rfnoc.figures; "
        "assert matplotlib.get_backend() == b, matplotlib.get_backend()"
    )
    env = {**os.environ, "MPLBACKEND": "svg"}  # not Agg, which is what the figures render with
    res = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr


def test_provenance_is_in_every_log_and_report_warns_when_compared_runs_differ(paper_prepared, tmp_path):
    import sys

    import numpy

    from rfnoc.experiment import run_logged
    from rfnoc.provenance import provenance

    same = run(paper_prepared, 1, tmp_path)
    record = read_run(same.path).metadata["rfnoc.provenance"]
    assert record["numpy"] == numpy.__version__ and record["python"] == ".".join(map(str, sys.version_info[:3]))
    assert record["stream_version"] == "2" and record["rfnoc"] and "command" in record
    other = run_logged(paper_prepared, np.random.SeedSequence(2), {"seed": "2"}, tmp_path / "other.mcap",
                       provenance_record={**provenance(), "numpy": "1.0.0"})  # fmt: skip
    res = runner.invoke(app, ["report", str(same.path), str(other.path), "--compare"])
    assert res.exit_code == 0 and "made by different software (numpy: 1.0.0 vs" in res.stderr, res.output
    assert "made by" in res.stdout
    quiet = runner.invoke(app, ["report", str(same.path), str(run(paper_prepared, 3, tmp_path).path)])
    assert "different software" not in quiet.stderr
