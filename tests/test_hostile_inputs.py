"""The second hostile campaign (issue 21), on what rfnoc reads: fits that are no result, readings in
the wrong unit, numbers that are not numbers, inputs that cannot be what they claim, the Python
API's arguments, sweep points and directories that lie, ``--set`` and exit codes. Each case is one
clear error (or a note the table carries), never a number that is silently wrong."""

import json
import os

import numpy as np
import pytest
from typer.testing import CliRunner

import rfnoc
from rfnoc.cli import app
from rfnoc.errors import CalibrationError, CsvError, SweepError
from rfnoc.recordings import measurements_csv, sensors_csv
from rfnoc.scenario import yaml_load

from .conftest import CONFIGS

runner = CliRunner()
PAPER = str(CONFIGS / "paper.yaml")


def radio_data(d, M=600, S=6, seed=0, height=0.5, rss=None, sensitivity=-60.0):
    """Measurements of a log-distance radio (A -40 dBm, n 2.5, sigma 3 dB, sensitivity -60 dBm) at M
    random receiver positions from S sensors, written as CSV files in ``d``: their paths."""
    rng = np.random.default_rng(seed)
    sensors, receiver = rng.uniform(-8, 8, (S, 2)), rng.uniform(-8, 8, (M, 2))
    D = np.sqrt(np.sum((receiver[:, None] - sensors) ** 2, axis=-1) + height**2)
    z = -40 - 25 * np.log10(D) + 3 * rng.standard_normal(D.shape) if rss is None else rss(D)
    heard = np.isfinite(z) & (z >= sensitivity)
    (d / "m.csv").write_text(measurements_csv(receiver, np.nan_to_num(z), heard))
    (d / "s.csv").write_text(sensors_csv(sensors, np.full(S, height)))
    return d / "m.csv", d / "s.csv"


def calibrate_cli(m, s, *extra):
    return runner.invoke(app, ["calibrate", str(m), "--sensors", str(s), *extra])


# ---------------------------------------------------------------- fits that are no result


@pytest.mark.parametrize(
    "case, expected",
    [
        ("ref distance 1e-300", "rss_at_ref stopped on its bound (1000)"),
        ("constant readings", "shadowing_std stopped on its bound (0.001)"),
        ("heights of 1e6 m", "reaches its optimiser's bound"),
        ("three readings, stronger further away", "exponent"),
    ],
)
def test_a_fit_on_a_bound_or_outside_the_schema_is_an_error_not_a_result(tmp_path, case, expected):
    extra = []
    if case == "ref distance 1e-300":
        m, s = radio_data(tmp_path)
        extra = ["--ref-distance", "1e-300"]
    elif case == "constant readings":
        m, s = radio_data(tmp_path, rss=lambda D: np.where(D < 6, -50.0, np.nan))
    elif case == "heights of 1e6 m":
        noise = np.random.default_rng(1).normal(0, 3, (600, 6))
        m, s = radio_data(tmp_path, height=1e6, rss=lambda D: 110 - 25 * np.log10(D) + noise)  # about -40 dBm
    else:
        (tmp_path / "s.csv").write_text("id,x,y\n0,0,0\n")
        (tmp_path / "m.csv").write_text("x,y,rss_0\n1,0,-58\n2,0,-49.5\n4,0,-42.3\n8,0,\n")
        m, s = tmp_path / "m.csv", tmp_path / "s.csv"
    out = calibrate_cli(m, s, *extra, "--out", str(tmp_path / "sensing.yaml"))
    assert out.exit_code == 2 and expected in out.stderr and "not a result" in out.stderr, out.output
    assert out.stdout == "" and not (tmp_path / "sensing.yaml").exists()  # no table, no YAML block
    with pytest.raises(CalibrationError, match="not a result"):
        rfnoc.calibrate(m, s, ref_distance=1e-300 if extra else 1.0)


def test_a_quartic_on_its_bound_is_no_result():
    from rfnoc.core.calibration import fit_quartic

    with pytest.raises(CalibrationError, match="the quartic's fit stopped at peak"):
        fit_quartic(np.array([1.0, 2.0, 3.0, 4.0]), np.array([-1.0, -2.0, -0.5, -0.1]))  # no positive power
    f = fit_quartic(np.array([1.0, 2.0, 3.0, 3.5]), np.array([0.9, 0.6, 0.1, 0.02]))
    assert 1.0 < f.peak < 1.2 and 3.6 < f.range < 3.9


def test_a_good_fit_still_passes_its_checks(tmp_path):
    cal = rfnoc.calibrate(*radio_data(tmp_path, M=3000))
    f = cal.log_distance
    assert abs(f.exponent - 2.5) < 0.1 and abs(f.shadowing_std - 3) < 0.2 and abs(f.rss_at_ref + 40) < 0.5
    assert all(v > 0 for k, v in f.stderr.items() if k != "packet_loss") and cal.notes == ()


@pytest.mark.parametrize("flag, value", [("--quantization", "inf"), ("--quantization", "1e9"),
                                         ("--quantization", "-1"), ("--quantization", "nan"),
                                         ("--ref-distance", "inf"), ("--ref-distance", "0")])  # fmt: skip
def test_flags_out_of_their_range_are_refused_before_the_fit(tmp_path, flag, value):
    out = calibrate_cli(*radio_data(tmp_path), flag, value)
    assert out.exit_code == 2 and f"{flag} must be" in out.stderr and "DLASCL" not in out.output, out.output


@pytest.mark.parametrize("kw", [{"quantization": -1.0}, {"quantization": float("nan")}, {"quantization": 1e9},
                                {"ref_distance": float("inf")}, {"ref_distance": -1.0}])  # fmt: skip
def test_the_api_refuses_the_same_values(tmp_path, kw):
    with pytest.raises(ValueError, match=next(iter(kw))):
        rfnoc.calibrate(*radio_data(tmp_path), **kw)


# ---------------------------------------------------------------- the readings' unit


@pytest.fixture(scope="module")
def quartic_export(tmp_path_factory):
    """The paper's 60 s run (the quartic, peak 1 mW, range 4 m) exported as CSV."""
    d = tmp_path_factory.mktemp("quartic")
    res = rfnoc.run(rfnoc.load(PAPER), out=d)
    return res, {p.name.split(".")[-2]: p for p in rfnoc.export(res.path)}


def test_a_quartic_run_exports_mw_and_calibrates_back_to_its_peak_and_range(quartic_export, tmp_path):
    res, files = quartic_export
    header = files["measurements"].read_text().splitlines()[0].split(",")
    assert header[2:] == [f"mw_{j}" for j in range(25)]  # the unit in the column names
    out = calibrate_cli(files["measurements"], files["sensors"], "--format", "json", "--model", "quartic",
                        "--out", str(tmp_path / "q.yaml"))  # fmt: skip
    assert out.exit_code == 0, out.output
    fit = json.loads(out.stdout)
    assert fit["unit"] == "mW" and fit["log_distance"] is None and "no value in dBm" in fit["notes"][-1]
    q = fit["quartic"]
    assert abs(q["peak"] - 1.0) < 0.03 and abs(q["range"] - 4.0) < 0.05 and abs(q["residual_std"] - 0.2) < 0.01
    block = yaml_load((tmp_path / "q.yaml").read_text())
    assert block["sensing"]["model"] == "quartic" and block["noise"]["measurement"]["std"] == pytest.approx(0.2, 0.05)
    # the log-distance block cannot be written from mW readings with no dBm value
    out = calibrate_cli(files["measurements"], files["sensors"], "--out", str(tmp_path / "ld.yaml"))
    assert out.exit_code == 2 and "pass --model quartic" in out.stderr and not (tmp_path / "ld.yaml").exists()


def test_a_quartic_recording_replays_in_its_own_unit_and_is_refused_by_a_radio(quartic_export, tmp_path):
    res, files = quartic_export
    again = rfnoc.replay(files["recording"], scenario=rfnoc.load(PAPER), out=tmp_path)
    assert np.abs(again.estimate - res.estimate).max() < 1e-9  # mW read as mW: no conversion
    with pytest.raises(CsvError, match="0 mW or less"):
        rfnoc.replay(files["recording"], scenario=rfnoc.load(CONFIGS / "radio.yaml"), out=tmp_path)


def test_readings_in_dbm_are_converted_for_the_quartic(tmp_path):
    (tmp_path / "m.csv").write_text("x,y,rss_0\n0,0,0\n1,0,-3.0102999566398121\n2,0,\n3,0,-10\n")
    (tmp_path / "s.csv").write_text("id,x,y\n0,0,0\n")
    from rfnoc.recordings import read_measurements, to_unit

    m = read_measurements(tmp_path / "m.csv")
    assert m.unit == "dBm" and np.allclose(to_unit(m.rss, "dBm", "mW", "")[:, 0], [1, 0.5, np.nan, 0.1],
                                           equal_nan=True)  # fmt: skip
    (tmp_path / "both.csv").write_text("x,y,rss_0,mw_1\n0,0,-40,1\n")
    with pytest.raises(CsvError, match="in dBm .* and in mW .* at once"):
        read_measurements(tmp_path / "both.csv")


# ---------------------------------------------------------------- numbers as a reader reads them


@pytest.mark.parametrize(
    "cell, expected",
    [("inf", "not a decimal number"), ("-inf", "not a decimal number"), ("Infinity", "not a decimal number"),
     ("1e400", "not a finite number"),
     ("-٥٠", "not a decimal number"), ("-5_0", "not a decimal number"), ("0x10", "not a decimal number"),
     ("500", "a reading of 500 dBm is not a received power"), ("1e300", "is not a received power")],
)  # fmt: skip
def test_cells_that_are_not_numbers_are_refused_with_file_line_and_column(tmp_path, cell, expected):
    m, s = radio_data(tmp_path, M=50)
    lines = m.read_text().splitlines()
    cells = lines[3].split(",")
    cells[4] = cell
    lines[3] = ",".join(cells)
    m.write_text("\n".join(lines) + "\n")
    out = calibrate_cli(m, s)
    assert out.exit_code == 2 and f"{m}:4: column 'rss_2'" in out.stderr and expected in out.stderr, out.output


def test_yaml_numbers_are_decimal_or_refused(tmp_path):
    assert yaml_load("010") == 10 and yaml_load("-007.5") == -7.5 and yaml_load("+3") == 3
    for text in ("0x10", "0o10", "0b1", "1_0", "-5_0", "1_000.5"):
        with pytest.raises(Exception, match="not a decimal number"):
            yaml_load(text)
    text = (CONFIGS / "paper.yaml").read_text()
    (tmp_path / "octal.yaml").write_text(text.replace("  range: 4.0", "  range: 010"))
    assert rfnoc.load(tmp_path / "octal.yaml").sensing.range == 10.0
    (tmp_path / "hex.yaml").write_text(text.replace("  range: 4.0", "  range: 0x10"))
    out = runner.invoke(app, ["validate", str(tmp_path / "hex.yaml")])
    assert out.exit_code == 2 and "'0x10' is not a decimal number" in out.stderr and "hex.yaml:" in out.stderr
    out = runner.invoke(app, ["validate", PAPER, "--set", "sensing.range=010"])
    assert out.exit_code == 0 and "range: 10.0" in out.stdout, out.output
    out = runner.invoke(app, ["validate", PAPER, "--set", "sensing.range=1_0"])
    assert out.exit_code == 2 and "not a decimal number" in out.stderr, out.output


# ---------------------------------------------------------------- inputs that cannot be what they claim


def test_sensors_at_one_position_and_readings_in_the_sensors_file_are_refused(tmp_path):
    m, s = radio_data(tmp_path)
    s.write_text("id,x,y\na,1,2\nb,3,4\nc,1,2\n")
    out = calibrate_cli(m, s)
    assert out.exit_code == 2 and "sensors a, c are at the same position" in out.stderr, out.output
    s.write_text("id,x,y,rss_0\na,1,2,-40\n")
    out = calibrate_cli(m, s)
    assert out.exit_code == 2 and "'rss_0'" in out.stderr and "belong in a measurements file" in out.stderr


def test_a_sensor_never_heard_is_left_out_of_the_fit_with_a_note(tmp_path):
    base = rfnoc.calibrate(*radio_data(tmp_path, M=2000))
    m = tmp_path / "m.csv"
    lines = m.read_text().splitlines()
    m.write_text("\n".join([lines[0] + ",rss_6"] + [line + "," for line in lines[1:]]) + "\n")
    s = tmp_path / "s.csv"
    s.write_text(s.read_text() + "6,0.0,0.0,0.5\n")  # in the middle of the field, never heard: switched off
    cal = rfnoc.calibrate(m, s)
    assert "sensor(s) 6 never heard in 2,000 readings" in cal.notes[0]
    assert cal.log_distance.packet_loss == pytest.approx(base.log_distance.packet_loss, abs=1e-9)
    out = calibrate_cli(m, s)
    assert out.exit_code == 0 and "note: sensor(s) 6 never heard" in out.stdout
    s.write_text(s.read_text().replace("6,0.0,0.0,0.5", "6,900.0,900.0,0.5"))  # out of reach: rightly never heard
    far = rfnoc.calibrate(m, s)
    assert far.notes == () and far.log_distance.missed == base.log_distance.missed + 2000


def test_a_recording_is_recognised_by_its_bytes_not_its_name(tmp_path, quartic_export):
    res, files = quartic_export
    txt = tmp_path / "run.txt"
    txt.write_text(files["recording"].read_text())
    out = runner.invoke(app, ["replay", str(txt)])
    assert out.exit_code == 2 and "not an MCAP log" in out.stderr and "--scenario" in out.stderr, out.output
    again = rfnoc.replay(txt, scenario=rfnoc.load(PAPER), out=tmp_path)
    assert np.abs(again.estimate - res.estimate).max() < 1e-9
    named = tmp_path / "log.csv"  # and a log named .csv is a log
    named.write_bytes(res.path.read_bytes())
    assert rfnoc.replay(named, out=tmp_path).status == res.status


def test_wheel_speeds_beyond_the_robot_and_readings_below_the_sensitivity_are_refused(tmp_path):
    sc = rfnoc.load(CONFIGS / "radio.yaml", {"sensors": {"positions": [[0.0, 0.0]]}})
    (tmp_path / "fast.csv").write_text("t,uR,uL,rss_0\n0,1,1,\n1,1,900,\n2,1,1,\n")
    with pytest.raises(CsvError, match=r"fast.csv:3: column 'uL' 900 rad/s, beyond the robot's limit"):
        rfnoc.replay(tmp_path / "fast.csv", scenario=sc, out=tmp_path)
    low = sc.sensing.sensitivity - 5
    (tmp_path / "low.csv").write_text(f"t,uR,uL,rss_0\n0,1,1,\n1,1,1,{low}\n2,1,1,\n")
    with pytest.raises(CsvError, match=r"low.csv:3: column rss_0: .* below the scenario's sensitivity"):
        rfnoc.replay(tmp_path / "low.csv", scenario=sc, out=tmp_path)


# ---------------------------------------------------------------- the Python API's arguments


@pytest.fixture(scope="module")
def sc():
    return rfnoc.load(PAPER, {"time.horizon": 5.0})


API_CASES = {
    "run(dict)": (lambda sc: rfnoc.run(sc.model_dump()), TypeError, "scenario must be a Scenario"),
    "run(number)": (lambda sc: rfnoc.run(3), TypeError, "a scenario file or a shipped scenario's name"),
    "sweep(dict)": (lambda sc: rfnoc.sweep(sc.model_dump(), {}), TypeError, "scenario must be a Scenario"),
    "seed='7'": (lambda sc: rfnoc.run(sc, seed="7"), TypeError, "seed must be an integer"),
    "seed=7.5": (lambda sc: rfnoc.run(sc, seed=7.5), TypeError, "seed must be an integer"),
    "seed=True": (lambda sc: rfnoc.run(sc, seed=True), TypeError, "seed must be an integer"),
    "rep=-1": (lambda sc: rfnoc.run(sc, rep=-1), ValueError, "rep must be an integer of at least 0"),
    "rep=1.5": (lambda sc: rfnoc.run(sc, rep=1.5), TypeError, "rep must be an integer"),
    "seeds=2.5": (lambda sc: rfnoc.sweep(sc, {"sensing.range": [3]}, seeds=2.5), TypeError, "seeds must be"),
    "workers=-1": (lambda sc: rfnoc.sweep(sc, {"sensing.range": [3]}, workers=-1), ValueError, "workers must be"),
    "axis 3": (lambda sc: rfnoc.sweep(sc, {"sensing.range": 3}), TypeError, "must be a list of values"),
    "axis '2,3'": (lambda sc: rfnoc.sweep(sc, {"sensing.range": "2,3"}), TypeError, "must be a list of values"),
    "empty axis": (lambda sc: rfnoc.sweep(sc, {"sensing.range": []}), ValueError, "is empty"),
    "override({None: 1})": (lambda sc: sc.override({None: 1}), TypeError, "not a dotted field path"),
    "override([1])": (lambda sc: sc.override([1]), TypeError, "changes must be a mapping"),
    "replay(scenario=dict)": (lambda sc: rfnoc.replay("x.csv", scenario={}), TypeError, "scenario must be"),
    "sensitivity='-50'": (
        lambda sc: rfnoc.replay("x.csv", scenario=sc, sensitivity="-50"),
        TypeError,
        "sensitivity must be a number",
    ),  # fmt: skip
    "load(3)": (lambda sc: rfnoc.load(3), TypeError, "path must be a path"),
    "logs='some'": (lambda sc: rfnoc.sweep(sc, {}, logs="some"), ValueError, "logs must be one of"),
    "force='yes'": (lambda sc: rfnoc.run(sc, force="yes"), TypeError, "force must be True or False"),
}


@pytest.mark.parametrize("case", list(API_CASES))
def test_the_apis_arguments_are_checked_and_named(sc, case):
    call, error, expected = API_CASES[case]
    with pytest.raises(error, match=expected):
        call(sc)


def test_out_an_existing_file_is_refused(sc, tmp_path):
    (tmp_path / "f").write_text("keep")
    for call in (lambda: rfnoc.run(sc, out=tmp_path / "f"), lambda: rfnoc.sweep(sc, {}, out=tmp_path / "f"),
                 lambda: rfnoc.export(tmp_path / "x.mcap", out=tmp_path / "f")):  # fmt: skip
        with pytest.raises(ValueError, match="out: .* exists and is not a directory"):
            call()
    assert (tmp_path / "f").read_text() == "keep"


# ---------------------------------------------------------------- sweeps


def test_values_equal_once_validated_are_one_point_and_refused(sc, tmp_path):
    with pytest.raises(SweepError, match="sensing.range=3 and sensing.range=3.0 are the same point"):
        rfnoc.sweep(sc, {"sensing.range": [3, 3.0]}, seeds=2, out=tmp_path / "a")
    out = runner.invoke(app, ["sweep", PAPER, "--set", "sensing.range=3,3.0", "--seeds", "2", "--out",
                              str(tmp_path / "b")])  # fmt: skip
    assert out.exit_code == 2 and "are the same point" in out.stderr, out.output


@pytest.fixture(scope="module")
def small_sweep(tmp_path_factory, sc):
    d = tmp_path_factory.mktemp("sweep") / "s"
    rfnoc.sweep(sc, {"sensing.range": [2.0, 3.0]}, seeds=4, workers=1, out=d, logs="none")
    return d


def test_sweep_directories_that_lie_are_named_errors(small_sweep, tmp_path):
    import shutil

    d = tmp_path / "copy"
    shutil.copytree(small_sweep, d)
    s = rfnoc.open_sweep(d)
    assert len(s.results) == 8
    shutil.rmtree(d)
    with pytest.raises(SweepError, match="the sweep's directory is gone"):
        _ = s.results
    with pytest.raises(SweepError, match="no such directory"):
        rfnoc.open_sweep(d)
    for text in ('{"definition": {}}', "[1, 2]", "{}", "not json"):
        shutil.copytree(small_sweep, d)
        (d / "sweep.json").write_text(text)
        with pytest.raises(SweepError, match=r"sweep.json: not the definition of a sweep"):
            rfnoc.open_sweep(d)
        out = runner.invoke(app, ["report", str(d)])
        assert out.exit_code == 2 and "sweep.json: not the definition of a sweep" in out.stderr, out.output
        shutil.rmtree(d)
    shutil.copytree(small_sweep, d)
    rows = (d / "results.csv").read_text().splitlines()
    header = rows[0].split(",")
    cells = rows[3].split(",")
    cells[header.index("E_nominal")] = "abc"
    rows[3] = ",".join(cells)
    (d / "results.csv").write_text("\n".join(rows) + "\n")
    with pytest.raises(SweepError, match=r"results.csv:4: column 'E_nominal': 'abc' is not a number"):
        _ = rfnoc.open_sweep(d).results
    out = runner.invoke(app, ["report", str(d)])
    assert out.exit_code == 2 and "results.csv:4: column 'E_nominal': 'abc' is not a number" in out.stderr


def test_a_report_of_an_incomplete_sweep_says_so(small_sweep, tmp_path):
    import shutil

    from rfnoc.sweeps import DirectoryLock

    d = tmp_path / "partial"
    shutil.copytree(small_sweep, d)
    rows = (d / "results.csv").read_text().splitlines()
    (d / "results.csv").write_text("\n".join(rows[:4]) + "\n")  # 3 of 8 runs: the first point's, stopped
    out = runner.invoke(app, ["report", str(d)])
    said = " ".join(out.stderr.split())
    assert out.exit_code == 0 and "incomplete, stopped before it finished: 3 of 8 runs" in said, out.output
    assert "runs per point reported: 3, 1 point(s) with no run yet" in said
    lock = DirectoryLock(d)  # a sweep running in it
    try:
        out = runner.invoke(app, ["report", str(d), "--format", "json"])
        assert f"still running (pid {os.getpid()})" in " ".join(out.stderr.split()), out.stderr
        assert json.loads(out.stdout)["sweeps"][0]["complete"] is False
    finally:
        lock.release()
    out = runner.invoke(app, ["report", str(small_sweep)])
    assert out.exit_code == 0 and "incomplete" not in out.stderr


# ---------------------------------------------------------------- --set


def test_set_values_get_the_files_guards(tmp_path):
    bomb = "[" + ",".join(["&a [x,x,x,x,x,x,x,x,x]"] + [f"&{c} [" + ",".join([f"*{p}"] * 9) + "]" for p, c in
                           zip("abcdefgh", "bcdefghi", strict=True)]) + "]"  # fmt: skip
    out = runner.invoke(app, ["validate", PAPER, "--set", f"description={bomb}"])
    assert out.exit_code == 2 and "aliases expand the document beyond" in out.stderr, out.output
    out = runner.invoke(app, ["validate", PAPER, "--set", "sensing.range=3", "--set", "sensing.range=4"])
    assert out.exit_code == 2 and "--set sensing.range is given twice" in out.stderr, out.output
    out = runner.invoke(app, ["validate", PAPER, "--set", 'description="a, b"'])
    assert out.exit_code == 0 and "description: a, b" in out.stdout, out.output
    out = runner.invoke(app, ["validate", PAPER, "--set", "a.b.c="])
    assert out.exit_code == 2 and "--set 'a.b.c=': no value given" in out.stderr, out.output


# ---------------------------------------------------------------- exit codes


def test_a_directory_or_a_symlink_loop_as_input_exits_2(tmp_path):
    (tmp_path / "d").mkdir()
    os.symlink(tmp_path / "l2", tmp_path / "l1")
    os.symlink(tmp_path / "l1", tmp_path / "l2")
    for path, expected in ((tmp_path / "d", "is a directory"), (tmp_path / "l1", "symbolic links")):
        for args in (["replay", str(path)], ["export", str(path)], ["recover", str(path)],
                     ["calibrate", str(path), "--sensors", str(path)], ["run", str(path)]):  # fmt: skip
            out = runner.invoke(app, args)
            assert out.exit_code == 2 and expected in out.stderr and "Traceback" not in out.output, (args, out.output)


def test_flags_a_typo_away_are_usage_errors_and_dev_zero_is_capped(tmp_path):
    out = runner.invoke(app, ["replay", "x.csv", "--scenario", PAPER, "--seed", "-3"])
    assert out.exit_code == 2 and "internal error" not in out.output
    (tmp_path / "s.csv").write_text("id,x,y\n0,0,0\n")
    out = runner.invoke(app, ["calibrate", "/dev/zero", "--sensors", str(tmp_path / "s.csv")])
    assert out.exit_code == 2 and "larger than 256 MiB" in out.stderr and "--allow-large" in out.stderr


def test_a_particle_filter_log_of_a_repetition_replays_onto_itself(tmp_path):
    sc = rfnoc.load(PAPER, {"estimator.kind": "pf", "estimator.particles": 200, "time.horizon": 10.0})
    res = rfnoc.run(sc, rep=3, out=tmp_path)
    again = rfnoc.replay(res.path, out=tmp_path / "again")
    assert np.array_equal(again.estimate, res.estimate)  # the stream is in the log: no --rep needed


@pytest.mark.parametrize("field", ["controller.Q", "estimator.initial_covariance"])
def test_a_diagonal_matrix_is_checked_without_numpy_as_numpy_checks_it(field):
    """The fast path for diagonal weights (entries, or written out as a resolved scenario holds them) gives
    the matrix and the error numpy's eigenvalues give."""
    from rfnoc.scenario import _spd

    for entries in ([1.0, 2.0, 0.5], [1.0, -1.0, 0.01], [3.0, 0.0, 1.0]):
        written = np.diag(entries).tolist()
        for value in (entries, written, [[1.0, 1e-3, 0.0], [1e-3, entries[1], 0.0], [0.0, 0.0, entries[2]]]):
            M = np.asarray(value if np.ndim(value) == 2 else np.diag(value), dtype=float)
            if np.linalg.eigvalsh(M).min() > 0:
                assert _spd(value, 3, field) == M.tolist()
            else:
                with pytest.raises(ValueError, match=rf"{field} is not positive definite \(smallest eigenvalue "
                                                     rf"{np.linalg.eigvalsh(M).min():.3g}\)"):  # fmt: skip
                    _spd(value, 3, field)
