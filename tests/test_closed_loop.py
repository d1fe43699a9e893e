"""The closed loop: the control law as applied, saturation, determinism, batch independence, the paper's figures."""

import numpy as np
import pytest

from rfnoc.core.closed_loop import simulate
from rfnoc.core.kinematics import saturate, wrap_angle
from rfnoc.experiment import prepare
from rfnoc.scenario import validate_data

from .conftest import scenario_dict


def one(p, seed=1, record=True):
    return simulate(p.model, p.plan, p.start, [np.random.SeedSequence(seed)], record=record)


def test_applied_input_is_the_saturated_neighbouring_optimal_law(paper_prepared):
    p = paper_prepared
    tr = one(p).trace
    nom, C = p.plan.nominal, p.plan.gains.C
    dq = tr.estimate[0, :-1] - nom.pose[:-1]
    dq[:, 2] = wrap_angle(dq[:, 2])
    expected = saturate(p.model.robot, nom.u - np.einsum("kij,kj->ki", C, dq))
    assert np.allclose(tr.control[0], expected, rtol=0, atol=1e-12)


def test_saturation_is_applied_and_counted():
    data = scenario_dict()
    data["robot"].update(u_max_right=4.0, u_max_left=4.0)
    data["controller"]["R"] = [0.005, 0.005]  # aggressive gains on a tight wheel budget
    p = prepare(validate_data(data))
    out = one(p)
    u = out.trace.control[0]
    assert np.abs(u).max() <= 4.0
    at_limit = np.any(np.abs(u) == 4.0, axis=1)
    assert at_limit.any()
    assert np.array_equal(out.errors.saturated[0], at_limit)


def test_noise_free_loop_from_a_true_start_stays_on_the_nominal():
    data = scenario_dict()
    data["noise"] = {"actuator": {"std": 1e-12}, "measurement": {"std": 1e-12}}
    data["estimator"] = {"initial_estimate": data["nominal"]["start"], "initial_covariance": [1e-6, 1e-6, 1e-6]}
    p = prepare(validate_data(data))
    errors = one(p, record=False).errors
    assert errors.to_nominal.max() < 1e-6 and errors.est_position_sq.max() < 1e-12


def test_same_seed_same_run_and_other_seed_other_run(paper_prepared):
    a, b, c = one(paper_prepared, 3), one(paper_prepared, 3), one(paper_prepared, 4)
    assert np.array_equal(a.trace.truth, b.trace.truth) and np.array_equal(a.trace.covariance, b.trace.covariance)
    assert not np.array_equal(a.trace.truth, c.trace.truth)


@pytest.mark.parametrize("name", ["paper", "circle", "sparse"])
def test_a_run_does_not_depend_on_its_batch(name):
    # Bitwise, not just close: sweeps and resumes batch runs differently and must give the
    # same table. circle has bounded noise and saturates; sparse goes blind.
    p = prepare(validate_data(scenario_dict(name)))
    seeds = [np.random.SeedSequence([9, i]) for i in range(64)]
    big = simulate(p.model, p.plan, p.start, seeds, record=True).trace
    seven = simulate(p.model, p.plan, p.start, seeds[:7], record=True).trace
    for i in (0, 4, 6, 63):
        single = simulate(p.model, p.plan, p.start, seeds[i : i + 1], record=True).trace
        for field in ("truth", "estimate", "covariance", "control", "heard", "readings"):
            assert np.array_equal(getattr(big, field)[i], getattr(single, field)[0]), field
            if i < 7:
                assert np.array_equal(getattr(seven, field)[i], getattr(single, field)[0]), field


def test_paper_scenario_reproduces_the_papers_figure(paper_prepared):
    out = one(paper_prepared)
    tr, err, t = out.trace, out.errors, paper_prepared.plan.nominal.t
    assert tr.heard[0, 0].sum() == 4  # "about four sensors" at the start
    assert np.abs(tr.control).max() <= 10.0
    assert err.to_nominal.mean() < 0.5
    est = np.sqrt(err.est_position_sq[0])
    assert est[0] > 2 * est[t >= 5.0].mean() and est[t >= 5.0].max() < 0.4  # converged after the first seconds
    assert out.status == ["ok"]


def test_sparse_scenario_goes_blind_and_predicts_through_it():
    p = prepare(validate_data(scenario_dict("sparse")))
    out = one(p)
    blind = out.trace.heard[0].sum(axis=1) == 0
    assert 0.1 < blind.mean() < 0.9
    # predict-only while blind: the covariance grows over every blind sample
    det = np.linalg.det(out.trace.covariance[0])
    k = np.flatnonzero(blind[1:] & blind[:-1]) + 1
    assert np.all(det[k] > det[k - 1])
