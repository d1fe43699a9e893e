"""The EKF against the written-out Kalman equations, and its statistical consistency."""

import numpy as np
import pytest

from rfnoc.core import ekf
from rfnoc.core.closed_loop import simulate
from rfnoc.core.kinematics import Robot, motion, motion_jacobians, wrap_angle
from rfnoc.core.model import EstimatorStart
from rfnoc.core.sensing import Sensing, offsets, signal_gradient, signal_strength

ROBOT = Robot(0.0825, 0.30, (10.0, 10.0))
SENSING = Sensing(np.array([[0.0, 0.0], [2.0, 1.0], [-1.0, 2.5], [3.0, -2.0], [9.0, 9.0]]), 1.0, 4.0)


def kalman_written_out(x, P, z, heard, mean, var):
    """Textbook EKF update over the heard sensors only: stacked H, Joseph form."""
    idx = np.flatnonzero(heard)
    if idx.size == 0:
        return x, P
    delta = offsets(SENSING, x[:2])[idx]
    h = signal_strength(SENSING, np.sum(delta**2, axis=-1))
    H = np.zeros((idx.size, 3))
    H[:, :2] = signal_gradient(SENSING, delta)
    Rz = var * np.eye(idx.size)
    S = H @ P @ H.T + Rz
    K = P @ H.T @ np.linalg.inv(S)
    x_new = x + K @ (z[idx] - mean - h)
    x_new[2] = wrap_angle(x_new[2])
    I_KH = np.eye(3) - K @ H
    return x_new, I_KH @ P @ I_KH.T + K @ Rz @ K.T


def random_spd(rng, scale):
    M = rng.normal(size=(3, 3))
    return M @ M.T * scale + np.diag([0.01, 0.01, 0.001])


@pytest.mark.parametrize("seed", range(8))
def test_update_equals_the_written_out_kalman_filter(seed):
    rng = np.random.default_rng(seed)
    R = 6
    x = np.column_stack([rng.uniform(-1, 3, R), rng.uniform(-1, 2, R), rng.uniform(-3, 3, R)])
    P = np.stack([random_spd(rng, rng.uniform(0.01, 1)) for _ in range(R)])
    heard = rng.random((R, 5)) < 0.6
    heard[0] = False  # one run hears nothing
    z = rng.uniform(0, 1, (R, 5))
    var = rng.uniform(0.01, 0.1, R)
    x_new, P_new = ekf.update(SENSING, x, P, z, heard, 0.05, var)
    for r in range(R):
        xr, Pr = kalman_written_out(x[r], P[r], z[r], heard[r], 0.05, var[r])
        assert np.allclose(x_new[r], xr, rtol=0, atol=1e-12)
        assert np.allclose(P_new[r], Pr, rtol=0, atol=1e-12)
    assert np.allclose(x_new[0], x[0], rtol=0, atol=1e-15) and np.array_equal(P_new[0], P[0])


def test_predict_equals_the_written_out_equations():
    rng = np.random.default_rng(1)
    x = np.array([[0.5, -1.0, 2.0], [3.0, 1.0, -0.5]])
    P = np.stack([random_spd(rng, 0.1) for _ in range(2)])
    u = np.array([[3.0, 2.0], [4.0, 4.0]])
    var = np.array([0.01, 0.04])
    x_new, P_new = ekf.predict(ROBOT, x, P, u, 0.1, var)
    for r in range(2):
        A, B = motion_jacobians(ROBOT, x[r], u[r], 0.1)
        assert np.allclose(x_new[r], motion(ROBOT, x[r], u[r], 0.1))
        assert np.allclose(P_new[r], A @ P[r] @ A.T + B @ (var[r] * np.eye(2)) @ B.T, atol=1e-15)


@pytest.mark.slow
def test_nees_is_consistent_over_monte_carlo_runs(paper_prepared):
    # With the initial estimate drawn from N(truth, P0), the average NEES over R runs at each
    # step is chi^2(3R)/R if the filter is consistent. Require it inside the two-sided 99 % band
    # at 90 % of the steps (the EKF linearises a nonlinear sensor, so not all of them).
    # An EKF is consistent only locally: with the paper's P0 (1 m std) a few percent of draws
    # start over 2 m off, out of range of the sensors the robot hears, and lose the robot.
    # So the check uses a P0 inside the filter's linear regime.
    from scipy.stats import chi2

    p, R = paper_prepared, 200
    rng = np.random.default_rng(7)
    P0 = np.diag([0.2**2, 0.2**2, 0.05**2])
    start = EstimatorStart(rng.multivariate_normal(p.plan.nominal.pose[0], P0, size=R), P0)
    out = simulate(p.model, p.plan, start, [np.random.SeedSequence([11, i]) for i in range(R)])
    avg = out.errors.nees.mean(axis=0)
    lo, hi = chi2.ppf([0.005, 0.995], 3 * R) / R
    inside = (avg > lo) & (avg < hi)
    assert inside.mean() > 0.9, f"NEES inside its band at {inside.mean():.0%} of steps"
    assert 2.7 < avg.mean() < 3.3
