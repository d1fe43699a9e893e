"""The batch engine against an independent, straightforward per-step implementation (benchmarks/naive.py)."""

import sys
from pathlib import Path

import numpy as np

from rfnoc.core.closed_loop import simulate

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
from naive import naive_gains, naive_run  # noqa: E402


def test_engine_equals_the_naive_loop(paper_prepared):
    p = paper_prepared
    seeds = [np.random.SeedSequence([4, i]) for i in range(3)]
    batch = simulate(p.model, p.plan, p.start, seeds, record=True).trace
    for i, seed in enumerate(seeds):
        truth, est, cov = naive_run(p.model, p.plan.nominal, p.plan.gains.C, p.start, seed)
        assert np.allclose(batch.truth[i], truth, rtol=0, atol=1e-9)
        assert np.allclose(batch.estimate[i], est, rtol=0, atol=1e-9)
        assert np.allclose(batch.covariance[i], cov, rtol=0, atol=1e-12)


def test_one_solve_ivp_call_gives_the_same_gains_less_accurately(paper_prepared):
    p = paper_prepared
    w = p.scenario.weights()
    C = naive_gains(p.model, p.plan.nominal, w.Q, w.R, w.Pf)
    # One call steps across the nominal's jumps at every sample: same equation, ~1e-6 of scale off.
    assert np.abs(C - p.plan.gains.C).max() < 1e-5 * np.abs(p.plan.gains.C).max()
