"""Real radios' data: calibration against simulated measurements of known parameters (and the
likelihood against scipy.stats), CSV recordings replayed (irregular steps against the numpy EKF,
odometry, no truth, a raised sensitivity), the round trip export -> calibrate / replay, and the
files' errors."""

import json
import math

import numpy as np
import pytest
from scipy import stats
from typer.testing import CliRunner

import rfnoc
from rfnoc.cli import app
from rfnoc.core import ekf
from rfnoc.core.calibration import _negative_log_likelihood, fit_log_distance, fit_quartic
from rfnoc.core.kinematics import arc, odometry_wheel_speeds, wrap_angle
from rfnoc.log import read_run
from rfnoc.recordings import recording_csv

from .conftest import CONFIGS

runner = CliRunner()


def simulated(M, a=-45.0, n=2.7, sigma=4.0, loss=0.0, censored=0.3, step=0.0, seed=0):
    """M readings at log-uniform distances 1-30 m; the sensitivity at the ``censored`` quantile."""
    rng = np.random.default_rng(seed)
    D = np.exp(rng.uniform(0.0, np.log(30.0), M))
    rss = a - 10 * n * np.log10(D) + sigma * rng.standard_normal(M)
    s = float(np.quantile(rss, censored)) if censored > 0 else -np.inf
    heard = (rss >= s) & (rng.random(M) >= loss)
    z = np.round(rss / step) * step if step > 0 else rss
    return D, np.where(heard, z, np.nan), s


def test_calibration_recovers_exponent_shadowing_and_sensitivity_with_30_percent_censored():
    D, z, s = simulated(5000)
    assert np.isnan(z).mean() == pytest.approx(0.3, abs=1e-3)
    f = fit_log_distance(D, z)
    assert abs(f.exponent - 2.7) <= 0.05
    assert abs(f.shadowing_std / 4.0 - 1) <= 0.05
    assert abs(f.sensitivity - s) <= 1.0
    assert f.packet_loss < 0.01 and f.explains_misses == "censoring below the sensitivity"
    assert f.misses_lost < 15
    # least squares on the heard readings alone is what the censoring biases: the MLE is needed
    slope, _ = np.polyfit(-10 * np.log10(D[np.isfinite(z)]), z[np.isfinite(z)], 1)
    assert abs(slope - 2.7) > 0.1
    # its standard errors are of the size of its errors (not orders off)
    assert 0.005 < f.stderr["exponent"] < 0.05 and 0.02 < f.stderr["shadowing_std"] < 0.2
    assert f.ks_pvalue > 0.01


def test_packet_loss_alone_is_not_mistaken_for_a_weak_signal():
    D, z, _ = simulated(5000, loss=0.2, censored=0.0, seed=1)
    f = fit_log_distance(D, z)
    assert abs(f.packet_loss - 0.2) <= 0.02
    assert f.explains_misses == "packet loss" and f.misses_lost > 0.97 * f.missed
    assert abs(f.exponent - 2.7) <= 0.05 and abs(f.shadowing_std / 4.0 - 1) <= 0.05
    # and both causes at once are told apart
    D, z, s = simulated(5000, loss=0.1, censored=0.3, seed=2)
    f = fit_log_distance(D, z)
    assert abs(f.packet_loss - 0.1) <= 0.02 and abs(f.sensitivity - s) <= 1.0


def test_rounded_readings_enter_as_intervals():
    D, z, s = simulated(5000, step=2.0, seed=3)
    f = fit_log_distance(D, z, quantization=2.0)
    assert abs(f.exponent - 2.7) <= 0.05 and abs(f.shadowing_std / 4.0 - 1) <= 0.05
    assert abs(f.sensitivity - s) <= 1.0
    assert f.ks_pvalue > 0.01  # the randomised PIT is uniform; the continuous one is not
    assert fit_log_distance(D, z, quantization=0.0).ks_pvalue < 0.01


def test_the_likelihood_is_the_censored_mixture_written_with_scipy_stats():
    rng = np.random.default_rng(4)
    x_h, x_m = -10 * np.log10(rng.uniform(1, 20, 50)), -10 * np.log10(rng.uniform(1, 20, 30))
    z = rng.normal(-60, 5, 50)
    a, n, sigma, q, s = -42.0, 2.2, 3.5, 0.15, -70.0
    theta = np.array([a, n, math.log(sigma), math.log(q / (1 - q))])
    heard = np.sum(np.log(1 - q) + stats.norm.logpdf(z, a + n * x_h, sigma))
    missed = np.sum(np.log(q + (1 - q) * stats.norm.cdf(s, a + n * x_m, sigma)))
    assert -_negative_log_likelihood(theta, x_h, z, x_m, s, 0.0) == pytest.approx(heard + missed, rel=1e-12)
    zr = np.round(z)
    lo = np.maximum(zr - 0.5, s)
    N = stats.norm(a + n * x_h, sigma)  # the interval's mass, from the nearer tail
    mass = np.where(lo > a + n * x_h, N.sf(lo) - N.sf(zr + 0.5), N.cdf(zr + 0.5) - N.cdf(lo))
    rounded = np.sum(np.log(1 - q) + np.log(mass))
    assert -_negative_log_likelihood(theta, x_h, zr, x_m, s, 1.0) == pytest.approx(rounded + missed, rel=1e-12)


def test_quartic_fit_recovers_peak_and_range_in_mw():
    rng = np.random.default_rng(5)
    d = rng.uniform(0, 6, 3000)
    peak, rng_ = 2e-4, 4.0
    lin = np.where(d < rng_, peak * (1 - (d / rng_) ** 2) ** 2, 0.0) + rng.normal(0, 2e-6, d.size)
    heard = (d < rng_) & (lin > 0)
    f = fit_quartic(d, np.where(heard, lin, np.nan))
    assert f.peak == pytest.approx(peak, rel=0.01) and f.range == pytest.approx(rng_, rel=0.01)
    assert f.residual_std == pytest.approx(2e-6, rel=0.1)


def test_odometry_is_the_inverse_of_the_arc():
    robot = rfnoc.load(CONFIGS / "paper.yaml").model().robot
    rng = np.random.default_rng(6)
    u, dt = rng.uniform(-8, 8, (200, 2)), rng.uniform(0.01, 0.5, 200)
    x, y, th = arc(robot, 0.0, 0.0, 0.0, u[:, 0], u[:, 1], dt)  # from the origin: the robot frame
    inc = np.column_stack([x, y, wrap_angle(th)])
    turned = np.abs(inc[:, 2]) < np.pi * 0.999  # a turn of more than half a circle is ambiguous
    assert np.allclose(odometry_wheel_speeds(robot, inc, dt)[turned], u[turned], rtol=0, atol=1e-9)


@pytest.fixture(scope="module")
def radio_run(tmp_path_factory):
    """A 60 s run of configs/radio.yaml (EKF) and its CSV export."""
    d = tmp_path_factory.mktemp("radio")
    res = rfnoc.run(rfnoc.load(CONFIGS / "radio.yaml"), out=d)
    files = rfnoc.export(res.path)
    return res, {p.name.split(".")[-2]: p for p in files}


def test_export_then_calibrate_recovers_the_simulated_radio(radio_run, tmp_path):
    res, files = radio_run
    args = ["calibrate", str(files["measurements"]), "--sensors", str(files["sensors"]), "--format", "json"]
    out = runner.invoke(app, [*args, "--out", str(tmp_path / "sensing.yaml"), "--plot", str(tmp_path)])
    assert out.exit_code == 0, out.output
    fit = json.loads(out.stdout)["log_distance"]
    assert abs(fit["exponent"] - 2.5) <= 0.05 and abs(fit["shadowing_std"] / 3.0 - 1) <= 0.05
    assert abs(fit["sensitivity"] + 55.0) <= 1.0 and abs(fit["packet_loss"] - 0.05) <= 0.02
    assert abs(fit["rss_at_ref"] + 40.0) <= 0.5 and fit["quantization"] == 1.0 and fit["height"] == 0.5
    assert fit["explains_misses"] == "censoring below the sensitivity"
    assert (tmp_path / "radio-seed1.measurements-calibration.png").stat().st_size > 10_000
    # the block written is a scenario's: pasted into the paper's, it validates and runs
    block = rfnoc.scenario.yaml_load((tmp_path / "sensing.yaml").read_text())
    update = {"sensing": block["sensing"], "sensors": block["sensors"]}
    sc = rfnoc.load(CONFIGS / "paper.yaml").model_copy(update=update)
    assert sc.sensing.exponent == fit["exponent"] and sc.sensors.count() == 25


def test_replay_of_an_exported_run_reproduces_the_logged_estimate(radio_run, tmp_path):
    res, files = radio_run
    out = runner.invoke(app, ["replay", str(files["recording"]), "--scenario", str(CONFIGS / "radio.yaml"),
                              "--out", str(tmp_path)])  # fmt: skip
    assert out.exit_code == 0, out.output
    again = rfnoc.read_log(tmp_path / "radio-seed1.recording-ekf.mcap")
    assert np.abs(again.estimate - res.estimate).max() < 1e-9
    assert np.abs(again.covariance - res.covariance).max() < 1e-9
    assert np.array_equal(again.heard, res.heard) and np.array_equal(again.truth, res.truth)
    for m in ("rmse_position", "nees_mean", "nis_mean", "visible_mean"):
        assert again.metrics[m] == pytest.approx(res.metrics[m], rel=1e-9)
    assert math.isnan(again.metrics["E_nominal"])  # no plan: no tracking metrics
    log = read_run(again.path)
    meta = log.metadata["rfnoc.scenario"]
    assert meta["recording"] == "radio-seed1.recording.csv" and meta["inputs"] == "wheel speeds"
    assert log.gain_P.size == 0 and np.isnan(log.nominal).all()
    assert runner.invoke(app, ["report", str(again.path)]).exit_code == 0


def test_replay_with_odometry_and_without_truth(radio_run, tmp_path):
    res, files = radio_run
    sc = rfnoc.load(CONFIGS / "radio.yaml")
    robot = sc.model().robot
    dt = np.diff(res.t)
    x, y, th = arc(robot, 0.0, 0.0, 0.0, res.control[:, 0], res.control[:, 1], dt)
    lines = files["recording"].read_text().splitlines()
    header = lines[0].split(",")
    S = 25
    rows = [line.split(",") for line in lines[1:]]
    # odometry increments: row k is the motion from t_k-1 to t_k; no truth columns
    text = ",".join(["t", "dx", "dy", "dtheta", *header[3 : 3 + S]]) + "\n"
    for k, r in enumerate(rows):
        inc = ["", "", ""] if k == 0 else [repr(float(v)) for v in (x[k - 1], y[k - 1], wrap_angle(th[k - 1]))]
        text += ",".join([r[0], *inc, *r[3 : 3 + S]]) + "\n"
    (tmp_path / "odo.csv").write_text(text)
    again = rfnoc.replay(tmp_path / "odo.csv", scenario=sc, out=tmp_path)
    assert np.abs(again.estimate - res.estimate).max() < 1e-9
    for m in ("nis_mean", "visible_mean"):
        assert again.metrics[m] == pytest.approx(res.metrics[m], rel=1e-9)
    assert math.isnan(again.metrics["rmse_position"]) and again.status == "ok"
    log = read_run(again.path)
    assert np.isnan(log.truth).all() and log.metadata["rfnoc.scenario"]["inputs"] == "odometry"
    # and it reports, figures included (no plan, no truth: those panels stay empty)
    out = runner.invoke(app, ["report", str(again.path), "--plot", str(tmp_path / "figs")])
    assert out.exit_code == 0, out.output
    assert (tmp_path / "figs" / "odo-ekf-fig2.png").exists() and (tmp_path / "figs" / "odo-ekf-estimation.png").exists()


def test_a_raised_sensitivity_drops_the_weaker_readings(radio_run, tmp_path):
    res, files = radio_run
    out = runner.invoke(app, ["replay", str(files["recording"]), "--scenario", str(CONFIGS / "radio.yaml"),
                              "--sensitivity", "-50", "--out", str(tmp_path)])  # fmt: skip
    assert out.exit_code == 0, out.output
    again = rfnoc.read_log(tmp_path / "radio-seed1.recording-ekf.mcap")
    kept = res.heard & (res.readings >= -50)
    assert np.array_equal(again.heard, kept) and kept.sum() < 0.6 * res.heard.sum()
    assert again.scenario.sensing.sensitivity == -50.0
    assert again.scenario.sensing.emergent_range() < res.scenario.sensing.emergent_range()
    low = runner.invoke(app, ["replay", str(files["recording"]), "--scenario", str(CONFIGS / "radio.yaml"),
                              "--sensitivity", "-60", "--out", str(tmp_path)])  # fmt: skip
    assert low.exit_code == 2 and "can only be raised" in low.output


def test_irregular_steps_are_predicted_over_each_gap(tmp_path):
    """A recording with irregular sample times against the numpy EKF stepped by hand."""
    sc = rfnoc.load(CONFIGS / "paper.yaml", {"time.horizon": 20.0})
    res = rfnoc.run(sc)
    keep = np.sort(np.random.default_rng(7).choice(np.arange(1, res.t.size), 120, replace=False))
    keep = np.concatenate([[0], keep])
    t = res.t[keep] + np.linspace(0, 0.03, keep.size) ** 2  # not on any grid
    control = res.control[keep[:-1]]
    (tmp_path / "irregular.csv").write_text(
        recording_csv(t, control, res.readings[keep], res.heard[keep], res.truth[keep], "mW")  # the quartic's unit
    )
    again = rfnoc.replay(tmp_path / "irregular.csv", scenario=sc, out=tmp_path)
    m = sc.model()
    start = sc.estimator_start()
    x, P = np.asarray(start.estimate, float)[None], np.asarray(start.covariance, float)[None]
    z_var = np.array([0.2**2])
    u_var = np.array([0.1**2])
    for k in range(t.size):
        x, P = ekf.update(m.sensing, x, P, res.readings[keep[k]][None], res.heard[keep[k]][None], 0.0, z_var)
        assert np.allclose(again.estimate[k], x[0], rtol=0, atol=1e-10)
        assert np.allclose(again.covariance[k], P[0], rtol=0, atol=1e-10)
        if k < t.size - 1:
            x, P = ekf.predict(m.robot, x, P, control[k][None], float(t[k + 1] - t[k]), u_var)


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("uR,uL,rss_0\n1,1,\n", "no column 't'"),
        ("t,uR,uL\n0,1,1\n0.1,1,1\n", "no column for sensor(s) 0"),
        ("t,uR,uL,rss_0\n0,1,1,\n0,1,1,\n", "must increase"),
        ("t,uR,uL,dx,dy,dtheta,rss_0\n0,1,1,0,0,0,\n1,1,1,0,0,0,\n", "one of the two"),
        ("t,uR,rss_0\n0,1,\n1,1,\n", "one of the two"),
        ("t,uR,uL,rss_0\n0,1,x,\n1,1,1,\n", ":2: column 'uL': 'x' is not a decimal number"),
        ("t,uR,uL,rss_0,x,y\n0,1,1,,0,0\n1,1,1,,0,0\n", "the true pose needs x, y, theta"),
        ("t,uR,uL,rss_0,speed\n0,1,1,,3\n1,1,1,,3\n", "unknown column(s) 'speed'"),
        ("t,uR,uL,rss_0\n0,1,1\n", "3 fields where the header has 4"),
        ("t,uR,uL,rss_0\n0,,1,\n1,1,1,\n", ":2: column 'uR' is empty"),
    ],
)
def test_a_bad_recording_is_one_clear_line_and_exit_2(text, expected, tmp_path):
    sc = tmp_path / "one.yaml"
    sc.write_text(rfnoc.load(CONFIGS / "paper.yaml", {"sensors": {"positions": [[0.0, 0.0]]}}).to_yaml())
    (tmp_path / "rec.csv").write_text(text)
    out = runner.invoke(app, ["replay", str(tmp_path / "rec.csv"), "--scenario", str(sc)])
    assert out.exit_code == 2 and expected in out.output and "Traceback" not in out.output, out.output
    assert len(out.output.strip().splitlines()) <= 3


def test_bad_calibration_input_and_bad_flags(tmp_path):
    m, s = tmp_path / "m.csv", tmp_path / "s.csv"
    m.write_text("x,y,rss_a,rss_b\n0,0,-40,\n1,0,-45,-50\n2,0,-48,\n")
    s.write_text("id,x,y\na,0,1\n")
    cases = [
        (["calibrate", str(m), "--sensors", str(s)], "rss_b name no sensor"),
        (["calibrate", str(m), "--sensors", str(tmp_path / "none.csv")], "no such file"),
        (["calibrate", str(m), "--sensors", str(s), "--model", "cubic"], "--model must be"),
        (["replay", str(m)], "pass --scenario"),
        (["export", str(tmp_path / "none.mcap")], "no such file"),
    ]
    for args, expected in cases:
        out = runner.invoke(app, args)
        assert out.exit_code == 2 and expected in out.output and "Traceback" not in out.output, (args, out.output)
    s.write_text("id,x\na,0\n")
    out = runner.invoke(app, ["calibrate", str(m), "--sensors", str(s)])
    assert out.exit_code == 2 and "no column(s) y" in out.output


def test_an_error_quoting_brackets_is_printed_as_written(tmp_path):
    (tmp_path / "m.csv").write_text("x,y,rss_[a]\n0,0,-40\n")
    (tmp_path / "s.csv").write_text("id,x,y\nb,0,1\n")
    out = runner.invoke(app, ["calibrate", str(tmp_path / "m.csv"), "--sensors", str(tmp_path / "s.csv")])
    assert out.exit_code == 2 and "rss_[a] name no sensor" in out.output, out.output


def test_sensor_offsets_are_fitted_and_written_as_known_offsets(tmp_path):
    rng = np.random.default_rng(8)
    S, M = 10, 800
    offsets = rng.normal(0, 3, S)
    offsets -= offsets.mean()
    sensors = rng.uniform(-15, 15, (S, 2))
    receiver = rng.uniform(-15, 15, (M, 2))
    D = np.sqrt(np.sum((receiver[:, None] - sensors) ** 2, axis=-1) + 0.25)  # 0.5 m above the antenna
    rss = -45 + offsets - 27 * np.log10(D) + 4 * rng.standard_normal((M, S))
    z = np.where(rss >= np.quantile(rss, 0.3), rss, np.nan)
    (tmp_path / "m.csv").write_text(rfnoc.recordings.measurements_csv(receiver, np.nan_to_num(z), np.isfinite(z)))
    (tmp_path / "s.csv").write_text(rfnoc.recordings.sensors_csv(sensors, np.full(S, 0.5)))
    cal = rfnoc.calibrate(tmp_path / "m.csv", tmp_path / "s.csv", offsets=True)
    f = cal.log_distance
    assert np.abs(np.array(f.offsets) - offsets).max() < 0.5
    assert abs(f.exponent - 2.7) <= 0.05 and abs(f.shadowing_std / 4.0 - 1) <= 0.05 and f.ks_pvalue > 0.01
    plain = rfnoc.calibrate(tmp_path / "m.csv", tmp_path / "s.csv").log_distance
    assert plain.shadowing_std > 1.2 * 4.0  # unfitted, the offsets end up in the shadowing
    out = runner.invoke(app, ["calibrate", str(tmp_path / "m.csv"), "--sensors", str(tmp_path / "s.csv"),
                              "--offsets", "--out", str(tmp_path / "sensing.yaml")])  # fmt: skip
    assert out.exit_code == 0 and "sensor offsets fitted" in out.output, out.output
    block = rfnoc.scenario.yaml_load((tmp_path / "sensing.yaml").read_text())
    update = {"sensing": block["sensing"], "sensors": block["sensors"]}
    sc = rfnoc.load(CONFIGS / "paper.yaml").model_copy(update=update)
    assert np.allclose(sc.path_loss().offsets, f.offsets, atol=1e-5) and sc.sensing.height == 0.5


def test_a_particle_filter_replays_a_recording_from_the_runs_seed(tmp_path):
    sc = rfnoc.load(CONFIGS / "radio.yaml", {"estimator.kind": "pf", "estimator.particles": 200, "time.horizon": 20.0})
    res = rfnoc.run(sc, out=tmp_path)  # seed 1, the scenario's
    recording = next(p for p in rfnoc.export(res.path) if p.name.endswith(".recording.csv"))
    again = rfnoc.replay(recording, scenario=sc, out=tmp_path / "again")
    assert np.abs(again.estimate - res.estimate).max() < 1e-9
    other = rfnoc.replay(recording, scenario=sc, seed=2, out=tmp_path / "other")
    assert np.abs(other.estimate - res.estimate).max() > 1e-6  # the particles come from the seed
