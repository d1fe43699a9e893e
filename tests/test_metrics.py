"""The metric formulas, the run verdicts and the sweep statistics, pinned to independently computed values."""

import math

import numpy as np
import pytest
import scipy.integrate
import scipy.stats

from rfnoc.core.ekf import Belief
from rfnoc.core.metrics import METRICS, StepErrors, initial_spread, nees, summarize
from rfnoc.stats import critical_ranges, summarize_group


def hand_errors() -> StepErrors:
    """Two runs of 4 samples (3 steps), every signal written out."""
    f = lambda *rows: np.array(rows, dtype=float)  # noqa: E731
    return StepErrors(
        to_desired=f([0.0, 1.0, 2.0, 3.0], [1.0, 1.0, 1.0, 1.0]),
        to_nominal=f([0.5, 0.5, 1.5, 2.5], [0.0, 2.0, 0.0, 2.0]),
        est_position_sq=f([4.0, 0.0, 0.0, 0.0], [1.0, 1.0, 1.0, 1.0]),
        est_heading_sq=f([0.0, 0.25, 0.0, 0.0], [0.01, 0.01, 0.01, 0.01]),
        nees=f([0.1, 2.0, 3.0, 6.9], [3.0, 3.0, 3.0, 3.0]),
        covariance_ok=np.ones((2, 4), bool),
        heard=f([0, 2, 4, 0], [1, 1, 1, 1]),
        saturated=np.array([[True, False, False], [False, False, False]]),
        nis=f([np.nan, 1.0, 14.0, np.nan], [0.0001, 1.0, 2.0, 3.0008]),
    )


def test_every_metric_equals_its_hand_worked_value():
    m = summarize(hand_errors(), dt=0.5)
    expected = {
        # trapezoid, dt = 0.5: 0.5 * (0/2 + 1 + 2 + 3/2) = 2.25 (a plain sum would give 3)
        "E_desired": [2.25, 1.5],
        "E_nominal": [0.5 * (0.25 + 0.5 + 1.5 + 1.25), 0.5 * (0.0 + 2.0 + 0.0 + 1.0)],
        "error_nominal_mean": [5.0 / 4, 1.0],
        "error_nominal_max": [2.5, 2.0],
        "error_desired_mean": [1.5, 1.0],
        "error_desired_max": [3.0, 1.0],
        "rmse_position": [1.0, 1.0],  # sqrt(4 / 4), sqrt(1)
        "rmse_heading": [0.25, 0.1],  # sqrt(0.25 / 4), sqrt(0.01)
        "nees_mean": [3.0, 3.0],
        # chi2(3) 95 % band [0.2158, 9.348]: 0.1 is below it
        "nees_in_band": [3 / 4, 1.0],
        # over the steps with something heard: (1 + 14) / (2 + 4); (0.0001 + 1 + 2 + 3.0008) / 4
        "nis_mean": [2.5, 6.0009 / 4],
        # chi2(2) [0.0506, 7.378] holds 1, chi2(4) [0.4844, 11.14] not 14; chi2(1) [0.000982, 5.024] not 0.0001
        "nis_in_band": [1 / 2, 3 / 4],
        "visible_mean": [1.5, 1.0],
        "blind_fraction": [0.5, 0.0],  # samples with nothing heard
        "saturated_fraction": [1 / 3, 0.0],  # over the N = 3 applied inputs
    }
    assert set(expected) == set(METRICS)
    for name, want in expected.items():
        np.testing.assert_allclose(m[name], want, rtol=1e-15, atol=1e-15, err_msg=name)


def test_the_error_integral_is_scipys_trapezoid():
    rng = np.random.default_rng(4)
    e = hand_errors()
    e.to_nominal = rng.random((2, 4))
    got = summarize(e, dt=0.1)["E_nominal"]
    np.testing.assert_allclose(got, scipy.integrate.trapezoid(e.to_nominal, dx=0.1, axis=1), rtol=1e-14)


def test_nees_is_the_quadratic_form_of_the_inverse_covariance():
    rng = np.random.default_rng(0)
    A = rng.normal(size=(50, 3, 3))
    P = A @ A.transpose(0, 2, 1) + 0.1 * np.eye(3)
    e = rng.normal(size=(50, 3))
    value, pd = nees(e[:, 0], e[:, 1], e[:, 2], Belief.from_arrays(np.zeros((50, 3)), P))
    want = np.einsum("ri,ri->r", e, np.linalg.solve(P, e[..., None])[..., 0])
    np.testing.assert_allclose(value, want, rtol=1e-10)
    assert pd.all()
    P[0] = np.diag([1.0, -1.0, 1.0])  # not positive definite
    _, pd = nees(e[:, 0], e[:, 1], e[:, 2], Belief.from_arrays(np.zeros((50, 3)), P))
    assert not pd[0] and pd[1:].all()


@pytest.mark.parametrize("off, status", [(7.9, "ok"), (8.1, "diverged")])
def test_a_run_diverges_when_its_estimate_is_more_than_twice_the_range_off(off, status):
    e = hand_errors()
    e.est_position_sq = np.zeros((2, 4))
    e.est_position_sq[0, 2] = off * off  # at t = 2 dt, with a 4 m range: the limit is 8 m
    verdicts = e.status(np.array([4.0, 4.0]), dt=0.5)
    assert verdicts[0][0] == status and verdicts[1] == ("ok", "")
    if status == "diverged":
        assert (
            verdicts[0][1]
            == "the position estimate was 8.10 m off at t = 1.0 s (limit: twice the sensing range, 8.00 m)"
        )


def test_run_faults_are_reported_first_nonfinite_then_covariance():
    e = hand_errors()
    e.covariance_ok[0, 1] = False
    e.to_nominal[1, 3] = np.nan
    (s0, r0), (s1, r1) = e.status(4.0, dt=0.5)
    assert (s0, s1) == ("covariance", "nonfinite")
    assert r0.endswith("at t = 0.5 s") and r1.endswith("at t = 1.5 s")


def rows_of(values, statuses=None):
    statuses = statuses or ["ok"] * len(values)
    names = (
        "E_desired",
        "E_nominal",
        "rmse_position",
        "visible_mean",
        "blind_fraction",
        "nees_mean",
        "nees_in_band",
        "nis_mean",
        "nis_in_band",
    )
    return [{"status": s, **dict.fromkeys(names, v)} for v, s in zip(values, statuses, strict=True)]


def test_the_confidence_interval_is_students_t_from_scipy_stats():
    x = np.array([5.1, 6.3, 4.8, 7.2, 5.9, 6.6, 5.0])
    entry = summarize_group({"sensing.range": 4.0}, rows_of(x))
    lo, hi = scipy.stats.t.interval(0.95, len(x) - 1, loc=x.mean(), scale=scipy.stats.sem(x))
    assert entry["E_nominal"] == pytest.approx(x.mean(), rel=1e-15)
    assert entry["E_nominal_ci95"] == pytest.approx((hi - lo) / 2, rel=1e-12)
    assert entry["runs"] == 7 and entry["failed"] == 0.0 and entry["sensing.range"] == 4.0


def test_failed_runs_count_in_the_failed_share_and_not_in_the_mean():
    entry = summarize_group({}, rows_of([1.0, 2.0, 3.0, 100.0], ["ok", "ok", "ok", "diverged"]))
    assert entry["failed"] == 0.25 and entry["runs"] == 4 and entry["E_nominal"] == 2.0
    one = summarize_group({}, rows_of([1.0]))
    assert one["E_nominal"] == 1.0 and math.isnan(one["E_nominal_ci95"])  # no interval from one run


def test_the_critical_range_is_the_smallest_from_which_on_the_median_stays_within_tolerance():
    medians = {2.0: 20.0, 3.0: 8.0, 4.0: 6.0, 5.0: 5.7, 6.0: 5.8}
    points = [{"sensing.range": r, "E_nominal_median": m} for r, m in medians.items()]
    (c,) = critical_ranges(points, ["sensing.range"], tolerance=2.0)  # 2 x 5.7 = 11.4
    assert c["critical_range"] == 3.0 and c["interval"] == [2.0, 3.0] and c["best_median_E_nominal"] == 5.7
    (c,) = critical_ranges(points, ["sensing.range"], tolerance=1.05)  # 5.985: 6.0 at 4 m is out
    assert c["critical_range"] == 5.0 and c["interval"] == [4.0, 5.0]
    (c,) = critical_ranges(points, ["sensing.range"], tolerance=4.0)
    assert c["critical_range"] == 2.0 and c["interval"] == [None, 2.0]


def test_the_error_signals_of_a_logged_run_are_the_distances_written_out():
    """StepErrors.from_poses (the reader's path) on poses whose distances are 3-4-5 triangles."""
    desired = np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 0.0]])
    nominal = np.array([[0.0, 1.0, 0.0], [2.0, 0.0, 0.0]])
    truth = np.array([[3.0, 4.0, 0.5], [4.0, 5.0, -3.0]])
    est = np.array([[0.0, 0.0, 0.25], [4.0, 2.0, 3.0]])
    P = np.broadcast_to(np.diag([4.0, 1.0, 0.25]), (2, 3, 3))
    e = StepErrors.from_poses(desired, nominal, truth, est, P, np.array([2, 0]), np.array([False]))
    np.testing.assert_allclose(e.to_desired[0], [5.0, 5.0])  # (3, 4) and (3, 4)
    np.testing.assert_allclose(e.to_nominal[0], [np.hypot(3, 3), np.hypot(2, 5)])
    np.testing.assert_allclose(e.est_position_sq[0], [25.0, 9.0])
    wrapped = -6.0 + 2 * np.pi  # -3 - 3 wrapped into [-pi, pi)
    np.testing.assert_allclose(e.est_heading_sq[0], [0.0625, wrapped**2])
    np.testing.assert_allclose(e.nees[0], [9 / 4 + 16 + 0.0625 / 0.25, 0 + 9 + wrapped**2 / 0.25])
    assert e.covariance_ok.all() and list(e.heard[0]) == [2.0, 0.0]


@pytest.mark.parametrize(
    "P",
    [np.diag([0.0, 1.0, 1.0]), np.diag([1.0, 1.0, 0.0]), np.array([[1.0, 1.0, 0.0], [1.0, 1.0, 0.0], [0, 0, 1.0]])],
    ids=["p00 = 0", "p22 = 0", "singular"],
)
def test_a_covariance_on_the_boundary_of_positive_definiteness_is_not(P):
    _, pd = nees(np.ones(1), np.ones(1), np.ones(1), Belief.from_arrays(np.zeros((1, 3)), P[None]))
    assert not pd[0]


def test_an_estimate_exactly_twice_the_range_off_has_not_diverged():
    e = hand_errors()
    e.est_position_sq = np.zeros((2, 4))
    e.est_position_sq[0, 1] = 64.0
    assert e.status(4.0, dt=0.5)[0] == ("ok", "")


def test_two_runs_give_an_interval_and_no_runs_give_nan():
    entry = summarize_group({}, rows_of([1.0, 3.0]))
    lo, hi = scipy.stats.t.interval(0.95, 1, loc=2.0, scale=scipy.stats.sem([1.0, 3.0]))
    assert entry["E_nominal_ci95"] == pytest.approx((hi - lo) / 2, rel=1e-12)
    empty = summarize_group({"x": 1}, [])
    assert empty["runs"] == 0 and math.isnan(empty["failed"]) and math.isnan(empty["E_nominal"])


def test_the_critical_range_counts_from_the_largest_range_and_includes_the_tolerance_bound():
    pts = lambda medians: [{"sensing.range": r, "E_nominal_median": m} for r, m in medians.items()]  # noqa: E731
    (c,) = critical_ranges(pts({2.0: 5.0, 3.0: 5.0, 4.0: 20.0}), ["sensing.range"], 2.0)
    assert c["critical_range"] is None and c["interval"] == [None, None]  # the largest range fails: none on the grid
    (c,) = critical_ranges(pts({2.0: 10.0, 3.0: 5.0}), ["sensing.range"], 2.0)  # exactly 2 x the best qualifies
    assert c["critical_range"] == 2.0
    (c,) = critical_ranges(pts({2.0: float("nan"), 3.0: float("nan")}), ["sensing.range"], 2.0)
    assert c["critical_range"] is None and math.isnan(c["best_median_E_nominal"])
    two = [{"sensing.range": r, "noise.std": s, "E_nominal_median": m} for r, s, m in
           [(2.0, 0.1, 9.0), (3.0, 0.1, 4.0), (2.0, 0.3, 30.0), (3.0, 0.3, 10.0)]]  # fmt: skip
    got = {c["noise.std"]: c["critical_range"] for c in critical_ranges(two, ["sensing.range", "noise.std"], 2.0)}
    assert got == {0.1: 3.0, 0.3: 3.0}


def test_the_divergence_limit_grows_with_a_wide_initial_belief():
    e = hand_errors()
    e.est_position_sq = np.zeros((2, 4))
    e.est_position_sq[:, 1] = 5.0**2  # 5 m off at t = dt
    P0 = np.array([np.diag([1.0, 1.0, 0.01]), np.diag([4.0, 3.0, 0.01])])
    spread = initial_spread(P0)
    np.testing.assert_allclose(spread, [1.0, 2.0], rtol=1e-15)
    (s0, r0), (s1, r1) = e.status(2.0, dt=0.5, initial_spread=spread)  # limits max(4, 3) = 4 and max(4, 6) = 6
    assert s0 == "diverged" and "twice the sensing range, 4.00 m" in r0
    assert s1 == "ok"
    e.est_position_sq[1, 2] = 6.5**2
    assert "three initial standard deviations, 6.00 m" in e.status(2.0, dt=0.5, initial_spread=spread)[1][1]
