"""The log-distance sensing model: its mean, slope and detection probability against closed forms and
finite differences, the simulated radio (censoring, packet loss, rounding, correlated shadowing,
offsets) against what the model says it does, every estimator running on it, and the schema's errors."""

import math

import numpy as np
import pytest
from scipy.stats import norm

import rfnoc
from rfnoc.core import pcrb
from rfnoc.engine import _kernel

from .conftest import CONFIGS

K = _kernel()  # numba told where its cache is, before the engine's modules are imported
from rfnoc.engine import log_distance  # noqa: E402

sensing = log_distance  # the model's answers, which the seam's questions call inside compiled code
RADIO = {"sensing.model": "log_distance", "sensing.rss_at_ref": -40.0, "sensing.exponent": 2.5,
         "sensing.shadowing_std": 3.0, "sensing.sensitivity": -55.0}  # fmt: skip


def scenario(**changes):
    return rfnoc.load(CONFIGS / "paper.yaml", {**RADIO, **{k.replace("__", "."): v for k, v in changes.items()}})


def field(sc, sx, sy):
    """The kernel's Field of a scenario's radio (rfnoc.engine._sensing's parameters), at sensors (sx, sy)."""
    from rfnoc.engine import _sensing

    return log_distance.field(sx, sy, 4.0, 1.0, _sensing(K, sc.model())[2])


def test_mean_slope_and_detection_probability_are_the_closed_forms():
    sc = scenario(sensing__height=[1.5] * 25, sensing__offsets=list(np.linspace(-2, 2, 25)), sensing__packet_loss=0.1)
    pl = sc.path_loss()
    sx, sy = np.zeros(25), np.zeros(25)
    f = field(sc, sx, sy)
    for j, (x, y) in enumerate([(1.0, 0.5), (3.0, -2.0), (0.2, 0.1)]):
        d2 = x * x + y * y
        D = math.sqrt(d2 + 1.5**2)
        expected = -40.0 + pl.offsets[j] - 25.0 * math.log10(D)
        assert sensing.mean(f, j, d2) == pytest.approx(expected, rel=1e-13)
        assert pl.mean(np.full(25, d2))[j] == pytest.approx(expected, rel=1e-13)
        h = 1e-6  # the slope factor: d mean / dx = c x
        fd = (sensing.mean(f, j, (x + h) ** 2 + y * y) - sensing.mean(f, j, (x - h) ** 2 + y * y)) / (2 * h)
        assert sensing.slope(f, j, d2) * x == pytest.approx(fd, rel=1e-7)
        p = 0.9 * norm.cdf((expected - (-55.0)) / 3.0)
        assert sensing.probability(f, j, d2) == pytest.approx(p, rel=1e-12)
        assert pl.detection_probability(np.full(25, d2))[j] == pytest.approx(p, rel=1e-12)
        # censoring: a heard packet's state adds nothing to its reading; a miss is 1 - P_d
        assert sensing.log_heard_state(f, j, d2, True) == 0.0
        assert sensing.log_heard_state(f, j, d2, False) == pytest.approx(math.log(1 - p), rel=1e-12)
    f2 = field(scenario(sensing__ref_distance=2.0), sx, sy)  # rss_at_ref is at 2 m
    assert sensing.mean(f2, 0, 9.0) == pytest.approx(-40.0 - 25.0 * math.log10(3.0 / 2.0), rel=1e-13)
    # the 50 % distance: the mean equals the sensitivity there
    r, e = sensing.rim(f, 0)
    assert sensing.mean(f, 0, r * r) == pytest.approx(-55.0, abs=1e-9)
    assert e == pytest.approx(3.0 * math.log(10) / 25.0 * math.hypot(r, 1.5) ** 2 / r, rel=1e-12)


def test_the_engines_jitted_mean_and_rim_are_the_cores():
    """The compiled copy of the log-distance mean (rfnoc.engine.log_distance.mean) and its 50 % rim,
    pinned to the one definition of the core (rfnoc.core.sensing.log_distance), which the scenario's
    emergent range and calibration use too."""
    from rfnoc.core.sensing import half_heard_distance, mean_rss

    heights = list(np.linspace(0.0, 3.0, 25))
    sc = scenario(sensing__height=heights, sensing__offsets=list(np.linspace(-3, 3, 25)))
    pl = sc.path_loss()
    f = field(sc, np.zeros(25), np.zeros(25))
    rng = np.random.default_rng(4)
    for j in range(25):
        for d2 in rng.uniform(0.0, 100.0, 20):
            D = np.sqrt(d2 + pl.heights[j] ** 2)
            core = mean_rss(D, pl.rss_at_ref + pl.offsets[j], pl.exponent, pl.ref_distance)
            assert sensing.mean(f, j, d2) == pytest.approx(float(core), rel=1e-13, abs=1e-12)
        assert sensing.rim(f, j)[0] == pytest.approx(pl.horizontal_ranges()[j], rel=1e-12)
    d50 = half_heard_distance(-40.0, -55.0, 2.5, 1.0)
    assert mean_rss(d50, -40.0, 2.5, 1.0) == pytest.approx(-55.0, abs=1e-12)
    level = scenario(sensing__height=heights)  # the scenario's range: no offset, the lowest sensor's
    emergent = level.sensing.emergent_range()  # numpy's vectorised pow may differ from its scalar one by an ulp
    assert emergent == pytest.approx(level.path_loss().horizontal_ranges().max(), rel=1e-15)
    assert emergent == pytest.approx(sensing.rim(field(level, np.zeros(25), np.zeros(25)), 0)[0], rel=1e-12)


def heard_against_predicted(results, pl, positions):
    """Each (sample, sensor) of the runs: whether it was heard, and the model's P_d at the truth."""
    heard, p = [], []
    for r in results:
        d2 = np.sum((r.truth[:, None, :2] - positions) ** 2, axis=-1)
        heard.append(r.heard.ravel())
        p.append(pl.detection_probability(d2).ravel())
    return np.concatenate(heard), np.concatenate(p)


def test_the_simulated_radio_hears_with_the_models_probability():
    sc = scenario(sensing__packet_loss=0.2)
    pl, positions = sc.path_loss(), sc.sensors.positions_array()
    results = [rfnoc.run(sc, rep=i) for i in range(4)]
    heard, p = heard_against_predicted(results, pl, positions)
    for lo, hi in ((0.05, 0.3), (0.3, 0.6), (0.6, 0.81)):
        pick = (p >= lo) & (p < hi)
        n = pick.sum()
        assert n > 200
        assert abs(heard[pick].mean() - p[pick].mean()) < 4 * math.sqrt(0.25 / n)
    readings = np.concatenate([r.readings[r.heard] for r in results])
    assert readings.min() >= -55.0  # censored at the sensitivity


def test_packet_loss_rounding_and_drawn_offsets():
    loud = scenario(sensing__sensitivity=-150.0, sensing__packet_loss=0.3, sensing__quantization=1.0)
    r = rfnoc.run(loud)
    assert abs(r.heard.mean() - 0.7) < 4 * math.sqrt(0.21 / r.heard.size)  # every packet above: loss alone
    z = r.readings[r.heard]
    assert np.array_equal(z, np.round(z)) and not np.array_equal(z, np.zeros_like(z))
    offsets = scenario(sensing__sensitivity=-150.0, sensing__offsets={"std": 6.0})
    r = rfnoc.run(offsets)
    pl, positions = offsets.path_loss(), offsets.sensors.positions_array()
    d2 = np.sum((r.truth[:, None, :2] - positions) ** 2, axis=-1)
    residual = (r.readings - pl.mean(d2)).mean(axis=0)  # per sensor: its unknown offset (+ shadowing / sqrt(601))
    assert 3.5 < residual.std() < 8.5 and np.abs(residual).max() > 3.0
    again = rfnoc.run(offsets, rep=1)
    assert not np.allclose((again.readings - pl.mean(d2)).mean(axis=0), residual, atol=1)  # drawn once per run


def test_shadowing_is_exponentially_correlated_along_the_path():
    sc = scenario(sensing__sensitivity=-150.0, sensing__correlation_distance=0.1)
    pl, positions = sc.path_loss(), sc.sensors.positions_array()
    lag1, expected = [], []
    for i in range(3):
        r = rfnoc.run(sc, rep=i)
        d2 = np.sum((r.truth[:, None, :2] - positions) ** 2, axis=-1)
        psi = r.readings - pl.mean(d2)
        step = np.hypot(*np.diff(r.truth[:, :2], axis=0).T)
        lag1.append(np.mean(psi[1:] * psi[:-1]) / np.mean(psi * psi))
        expected.append(np.mean(np.exp(-step / 0.1)))
    assert np.mean(lag1) == pytest.approx(np.mean(expected), abs=0.03)  # ~0.82: 0.02 m per sample
    white = rfnoc.run(scenario(sensing__sensitivity=-150.0))
    d2 = np.sum((white.truth[:, None, :2] - positions) ** 2, axis=-1)
    psi = white.readings - pl.mean(d2)
    assert abs(np.mean(psi[1:] * psi[:-1]) / 9.0) < 0.03 and psi.std() == pytest.approx(3.0, rel=0.03)


@pytest.mark.parametrize("kind, negative", [("ekf", False), ("ekf", True), ("ukf", True), ("pf", True)])
def test_every_estimator_tracks_with_the_radio(kind, negative):
    sc = scenario(estimator__kind=kind, estimator__negative_information=negative)
    if kind == "pf":
        sc = sc.override({"estimator.particles": 300})
    out = [rfnoc.run(sc, rep=i) for i in range(3)]
    assert [r.status for r in out] == ["ok"] * 3
    assert np.median([r.metrics["rmse_position"] for r in out]) < 0.2


def test_the_bound_uses_the_radios_slope_and_detection():
    sc = scenario()
    model, pl = sc.model(), sc.path_loss()
    pose = np.array([[0.5, -1.0, 0.0]])
    J = pcrb.readings_information(model, pose)[0]
    delta = pose[0, :2] - sc.sensors.positions_array()
    d2 = np.sum(delta**2, axis=1)
    w = pl.detection_probability(d2) * pl.slope(d2) ** 2 / 9.0
    np.testing.assert_allclose(J[:2, :2], np.einsum("s,si,sj->ij", w, delta, delta), rtol=1e-12)
    assert model.sensing.range == pytest.approx(10 ** (15 / 25))  # the emergent range: 50 % heard


def test_the_bounds_table_of_phi_and_the_information_the_engine_records():
    import numba
    from scipy.special import ndtr

    @numba.njit
    def table(z):
        return np.array([log_distance.normal_cdf(v) for v in z])

    z = np.linspace(-12.0, 12.0, 400_001)
    assert np.abs(table(z) - ndtr(z)).max() < 2e-10  # the Hermite table the bound's P_d is read from
    sc = scenario(sensing__packet_loss=0.1, sensing__height=1.0)
    out = rfnoc.engine.simulate(sc.model(), rfnoc.experiment.prepare(sc).plan, sc.estimator_start(),
                                [np.random.SeedSequence(3)], record=True)  # fmt: skip
    J = pcrb.readings_information(sc.model(), out.trace.truth[0])  # numpy, with scipy's exact Phi
    assert out.errors.information is not None and out.status == ["ok"]
    np.testing.assert_allclose(out.errors.information[:, 0].T, J[:, [0, 0, 1], [0, 1, 1]], rtol=1e-8, atol=1e-9)


def test_radio_fields_are_validated_with_clear_errors():
    for changes, says in (
        ({"sensing.model": "log_distance"}, "log_distance needs rss_at_ref, exponent, shadowing_std, sensitivity"),
        ({**RADIO, "sensing.sensitivity": -30.0}, "is not below rss_at_ref"),
        ({**RADIO, "sensing.exponent": -2.0}, "sensing.exponent"),
        ({**RADIO, "sensing.height": [1.0, 2.0]}, "lists 2 values for 25 sensors"),
        ({"sensing.shadowing_std": 3.0}, "the quartic model takes no shadowing_std"),
    ):
        with pytest.raises(rfnoc.ScenarioError, match=says):
            rfnoc.load(CONFIGS / "paper.yaml", changes)


def test_a_sweep_over_sensitivity_and_correlation_runs_the_radio_and_finds_the_emergent_critical_range(tmp_path):
    from rfnoc.report import sweep_report

    sc = scenario()
    axes = {"sensing.sensitivity": [-58.0, -52.0], "sensing.correlation_distance": [0.0, 2.0]}
    s = rfnoc.sweep(sc, axes, seeds=3, workers=1, out=tmp_path / "s", logs="none")
    rows = s.results
    point = {"sensing.sensitivity": -52.0, "sensing.correlation_distance": 2.0}
    row = next(r for r in rows if all(r[k] == v for k, v in point.items()) and r["rep"] == 1)
    assert s.run(point, 1).metrics == {k: row[k] for k in s.run(point, 1).metrics}  # a row is its run, radio and all
    white = [r["E_nominal"] for r in rows if r["sensing.correlation_distance"] == 0.0]
    correlated = [r["E_nominal"] for r in rows if r["sensing.correlation_distance"] == 2.0]
    assert white != correlated
    report = sweep_report(tmp_path / "s")
    ranges = sorted({p["sensing.range"] for p in report.points})
    assert ranges == pytest.approx([10 ** (12 / 25), 10 ** (18 / 25)])  # d50 = 10^((rss - s) / (10 n))
    assert len(report.critical) == 2 and all(c["critical_range"] in ranges for c in report.critical)


def test_a_logged_radio_run_replays_to_its_estimate_and_says_what_radio_it_had(tmp_path):
    from rfnoc.log import read_run

    sc = scenario(sensing__offsets={"std": 1.0}, sensing__quantization=1.0)
    logged = rfnoc.run(sc, out=tmp_path)
    model = read_run(logged.path).model
    assert model["sensing_model"] == "log_distance" and model["sensing_offsets"] == {"std": 1.0}
    assert model["sensing_range"] == pytest.approx(10 ** (15 / 25))
    replayed = rfnoc.replay(logged.path, out=tmp_path / "r")
    assert np.array_equal(replayed.estimate, logged.estimate)
