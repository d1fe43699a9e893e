"""Riccati solvers against the scalar closed form and the algebraic solutions in the long-horizon limit."""

import numpy as np
import pytest
from scipy.linalg import solve_continuous_are, solve_discrete_are

from rfnoc.core.kinematics import Robot, body_rates, continuous_jacobians, motion_jacobians
from rfnoc.core.nominal import flatness_nominal
from rfnoc.core.riccati import Weights, nominal_gains, solve_continuous_riccati, solve_discrete_riccati
from rfnoc.core.trajectories import Line

ROBOT = Robot(0.0825, 0.30, (10.0, 10.0))
WEIGHTS = Weights(np.diag([1.0, 2.0, 0.5]), np.diag([0.05, 0.08]), np.diag([3.0, 1.0, 0.2]))


@pytest.mark.parametrize(
    "f, g, r, q, pf", [(0.3, 1.0, 2.0, 1.0, 0.5), (-0.5, 0.7, 0.1, 3.0, 10.0), (0.0, 1.0, 1.0, 1.0, 0.0)]
)
def test_scalar_riccati_matches_closed_form(f, g, r, q, pf):
    # -p' = 2 f p - (g^2/r) p^2 + q. With b = g^2/r, lam = sqrt(f^2 + b q), p_pm = (f +- lam)/b,
    # y = (p - p+)/(p - p-) decays as exp(-2 lam tau) in tau = T - t.
    T = 4.0
    t = np.linspace(0.0, T, 41)
    P = solve_continuous_riccati(
        t,
        lambda k, s: np.array([[f]]),
        lambda k, s: np.array([[g]]),
        np.array([[q]]),
        np.array([[r]]),
        np.array([[pf]]),
    )[:, 0, 0]
    b = g**2 / r
    lam = np.sqrt(f**2 + b * q)
    p_plus, p_minus = (f + lam) / b, (f - lam) / b
    y = (pf - p_plus) / (pf - p_minus) * np.exp(-2 * lam * (T - t))
    exact = (p_plus - y * p_minus) / (1 - y)
    assert np.allclose(P, exact, rtol=1e-7, atol=1e-9)
    if f == 0.0 and pf == 0.0:  # the integrator: p = sqrt(q r)/g tanh(g sqrt(q/r) (T - t))
        assert np.allclose(P, np.sqrt(q * r) / g * np.tanh(g * np.sqrt(q / r) * (T - t)), rtol=1e-7, atol=1e-9)


def straight_nominal(dt, horizon=60.0):
    t = np.arange(int(round(horizon / dt)) + 1) * dt
    return flatness_nominal(ROBOT, Line((0.0, 0.0), 0.4, 0.3), t, np.array([0.0, 0.0, 0.4]))


def test_continuous_approaches_the_algebraic_solution_far_from_tf():
    nom = straight_nominal(0.1)
    gains = nominal_gains(ROBOT, nom, WEIGHTS, "continuous")
    v, _ = body_rates(ROBOT, nom.u[0])
    F, G = continuous_jacobians(ROBOT, nom.pose[0, 2], v)
    P_are = solve_continuous_are(F, G, WEIGHTS.Q, WEIGHTS.R)
    assert np.allclose(gains.P[0], P_are, rtol=1e-6)
    assert np.allclose(gains.C[0], np.linalg.solve(WEIGHTS.R, G.T @ P_are), rtol=1e-6)
    assert np.allclose(gains.P[-1], WEIGHTS.Pf)


def test_discrete_approaches_the_algebraic_discrete_solution_far_from_tf():
    nom = straight_nominal(0.1)
    gains = nominal_gains(ROBOT, nom, WEIGHTS, "discrete")
    A, B = motion_jacobians(ROBOT, nom.pose[0], nom.u[0], 0.1)
    P_dare = solve_discrete_are(A, B, WEIGHTS.Q * 0.1, WEIGHTS.R * 0.1)
    assert np.allclose(gains.P[0], P_dare, rtol=1e-8)
    K = np.linalg.solve(WEIGHTS.R * 0.1 + B.T @ P_dare @ B, B.T @ P_dare @ A)
    assert np.allclose(gains.C[0], K, rtol=1e-8)


def test_discrete_recursion_is_the_finite_horizon_optimum():
    # The optimal cost from any dq_0 is dq_0' P_0 dq_0: check by simulating the gain against
    # the cost of the same policy with a perturbed gain (which must be higher).
    rng = np.random.default_rng(3)
    N, n, m = 30, 3, 2
    A = np.eye(n) + 0.1 * rng.normal(size=(N, n, n))
    B = 0.3 * rng.normal(size=(N, n, m))
    Q, R, Pf = np.eye(n), 0.5 * np.eye(m), 2 * np.eye(n)
    P, K = solve_discrete_riccati(A, B, Q, R, Pf)
    x0 = rng.normal(size=n)

    def cost(gain):
        x, J = x0.copy(), 0.0
        for k in range(N):
            u = -gain[k] @ x
            J += x @ Q @ x + u @ R @ u
            x = A[k] @ x + B[k] @ u
        return J + x @ Pf @ x

    assert np.isclose(cost(K), x0 @ P[0] @ x0, rtol=1e-10)
    assert cost(K + 0.01 * rng.normal(size=K.shape)) > cost(K)


def test_flavours_agree_as_the_sample_time_shrinks():
    diffs = []
    for dt in (0.1, 0.01):
        nom = straight_nominal(dt, horizon=10.0)
        Pc = nominal_gains(ROBOT, nom, WEIGHTS, "continuous").P[0]
        Pd = nominal_gains(ROBOT, nom, WEIGHTS, "discrete").P[0]
        diffs.append(np.abs(Pc - Pd).max() / np.abs(Pc).max())
    assert diffs[0] < 0.1 and diffs[1] < diffs[0] / 5  # first order in dt


@pytest.mark.parametrize("flavour", ["continuous", "discrete"])
def test_paper_riccati_is_symmetric_positive_definite_everywhere(paper_prepared, flavour):
    p = paper_prepared
    gains = nominal_gains(p.model.robot, p.plan.nominal, p.scenario.weights(), flavour)
    assert np.array_equal(gains.P, np.swapaxes(gains.P, 1, 2))
    assert np.linalg.eigvalsh(gains.P).min() > 0
    assert gains.C.shape == (600, 2, 3)


def test_the_gain_at_every_sample_is_r_inverse_g_transpose_p_at_that_sample(paper_prepared):
    """C_k = R^-1 G(theta_o(t_k))' P(t_k) for every k, with P the solution at that sample (not another's)."""
    plan, sc = paper_prepared.plan, paper_prepared.scenario
    P, C = plan.gains.P, plan.gains.C
    v, _ = body_rates(paper_prepared.model.robot, plan.nominal.u)
    R = np.asarray(sc.controller.R)
    for k in (0, 1, 150, 300, len(C) - 1):
        _, G = continuous_jacobians(paper_prepared.model.robot, plan.nominal.pose[k, 2], v[k])
        np.testing.assert_allclose(C[k], np.linalg.solve(R, G.T @ P[k]), rtol=1e-12, atol=1e-14)
    assert not np.allclose(P[0], P[len(C) // 2])  # the solution varies along the horizon
