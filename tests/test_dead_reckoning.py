"""Dead reckoning (``estimator.kind: dead_reckoning``): the EKF's prediction alone, never updated."""

import numpy as np
import pytest

import rfnoc
from rfnoc.core import closed_loop, consistency
from rfnoc.core.ekf import Belief, predict_belief
from rfnoc.engine import simulate
from rfnoc.experiment import prepare

SEEDS = [np.random.SeedSequence([4, r]) for r in range(40)]


def closed_loops(paper, kind, seeds, record=False, **changes):
    p = prepare(paper.override({"estimator.kind": kind, "controller.feedback": "truth", **changes}))
    return p, simulate(p.model, p.plan, p.start, seeds, record, estimator=p.estimator, controller=p.controller)


def test_its_belief_is_the_numpy_ekfs_prediction_chain_from_the_applied_inputs_to_the_bit(paper):
    p, out = closed_loops(paper, "dead_reckoning", SEEDS[:3], record=True)
    tr, R = out.trace, 3
    a = p.model.actuator_noise
    u_var = a.variance(np.full(R, 2))
    b = Belief.from_arrays(np.broadcast_to(p.start.estimate, (R, 3)), np.broadcast_to(p.start.covariance, (R, 3, 3)))
    for k in range(tr.control.shape[1] + 1):
        assert np.array_equal(tr.estimate[:, k], b.pose()) and np.array_equal(tr.covariance[:, k], b.covariance())
        if k < tr.control.shape[1]:
            uR, uL = tr.control[:, k, 0] + a.mean, tr.control[:, k, 1] + a.mean
            b = predict_belief(p.model.robot, b, uR, uL, p.model.dt, u_var)


def test_it_hears_what_the_ekf_hears_and_ignores_it(paper):
    """Fed the truth, the controls do not depend on the estimate: the truth, the heard sets and the
    readings are the EKF's to the bit (the truth's streams are the estimator's own business)."""
    _, dr = closed_loops(paper, "dead_reckoning", SEEDS[:4], record=True)
    _, ekf = closed_loops(paper, "ekf", SEEDS[:4], record=True)
    for name in ("truth", "heard", "readings", "control"):
        assert np.array_equal(getattr(dr.trace, name), getattr(ekf.trace, name)), name
    assert (dr.errors.heard > 0).any() and np.isnan(dr.errors.nis).all() and np.isnan(dr.errors.ess).all()
    drift = np.sqrt(dr.errors.est_position_sq[:, -1])
    assert np.median(drift) > 5 * np.median(np.sqrt(ekf.errors.est_position_sq[:, -1]))  # what the radio buys


def test_its_covariance_is_consistent_with_its_drift(paper):
    """The truth starts from a draw of N(q_hat(0), P(0)) and moves with the very wheel noise the
    prediction assumes: the NEES averaged over 40 runs lies in its 95 % band, chi-square(3 x 40) / 40,
    at most samples (they are correlated in time, so not at 95 % of them exactly)."""
    _, out = closed_loops(paper, "dead_reckoning", SEEDS, **{"estimator.sample_initial_truth": True})
    nees = out.errors.nees
    assert np.isfinite(nees).all()
    lo, hi = consistency.averaged_band(3, len(SEEDS))
    assert consistency.inside(nees.mean(axis=0), lo, hi).mean() > 0.9


def test_it_runs_and_reports_like_any_estimator(paper):
    result = rfnoc.run(paper.override({"estimator.kind": "dead_reckoning"}), seed=2)
    assert np.isfinite(result.metrics["nees_mean"]) and np.isnan(result.metrics["nis_mean"])
    assert result.metrics["rmse_position"] > 0.2


def test_the_oracle_refuses_it(paper):
    p = prepare(paper.override({"estimator.kind": "dead_reckoning"}))
    with pytest.raises(closed_loop.NotModelled, match="dead_reckoning"):
        closed_loop.simulate(p.model, p.plan, p.start, SEEDS[:1], estimator=p.estimator)
