"""A straightforward implementation of the paper's loop, one run at a time, as a user would write it.

The baseline for benchmarks/bench_speed.py, and an independent reference for the batch
engine (tests/test_naive_reference.py): per-step Python loop, stacked H over the heard
sensors, the textbook Joseph update with np.linalg.inv, and the Riccati equation as one
solve_ivp call over the whole horizon. It draws its noise from rfnoc's per-run streams so
that both give the same run for the same seed. Gaussian noise only.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from rfnoc.core.kinematics import body_rates, continuous_jacobians, motion, motion_jacobians, wrap_angle
from rfnoc.core.model import EstimatorStart, Model
from rfnoc.core.nominal import Nominal


def naive_gains(model: Model, nominal: Nominal, Q: np.ndarray, R: np.ndarray, Pf: np.ndarray) -> np.ndarray:
    """C(t_k) from one backward solve_ivp over the horizon (F, G from the nominal at each time)."""
    t, dt = nominal.t, model.dt
    v, w = body_rates(model.robot, nominal.u)
    Ri = np.linalg.inv(R)

    def rhs(time: float, p: np.ndarray) -> np.ndarray:
        k = min(int(time / dt), len(v) - 1)
        F, G = continuous_jacobians(model.robot, nominal.pose[k, 2] + w[k] * (time - t[k]), v[k])
        P = p.reshape(3, 3)
        return -(F.T @ P + P @ F - P @ G @ Ri @ G.T @ P + Q).ravel()

    sol = solve_ivp(rhs, (t[-1], 0.0), Pf.ravel(), t_eval=t[::-1], rtol=1e-8, atol=1e-10)
    P = sol.y.T[::-1].reshape(-1, 3, 3)
    C = []
    for k in range(len(t) - 1):
        _, G = continuous_jacobians(model.robot, nominal.pose[k, 2], v[k])
        C.append(Ri @ G.T @ P[k])
    return np.array(C)


def naive_run(model: Model, nominal: Nominal, C: np.ndarray, start: EstimatorStart, seed: np.random.SeedSequence):
    """One closed loop; returns the truth, estimate and covariance at every sample."""
    sensors, rng2 = model.sensing.positions, model.sensing.range**2
    peak = model.sensing.peak
    a_std, a_mean = model.actuator_noise.scale, model.actuator_noise.mean
    z_std, z_mean = model.measurement_noise.scale, model.measurement_noise.mean
    g = np.random.Generator(np.random.PCG64(seed))  # drawn as used: stream version 2, Gaussian noise
    truth, x, P = nominal.pose[0].copy(), np.array(start.estimate, float), np.array(start.covariance, float)
    N = len(nominal.u)
    out_truth, out_est, out_cov = [], [], []
    for k in range(N + 1):
        d2 = np.sum((truth[:2] - sensors) ** 2, axis=1)
        heard = np.flatnonzero(d2 <= rng2)
        if heard.size:
            z = peak / rng2**2 * (d2[heard] - rng2) ** 2 + z_mean + z_std * g.standard_normal(heard.size)
            delta = x[:2] - sensors[heard]
            e2 = np.sum(delta**2, axis=1)
            h = np.where(e2 <= rng2, peak / rng2**2 * (e2 - rng2) ** 2, 0.0)
            H = np.zeros((heard.size, 3))
            H[:, :2] = np.where(e2 <= rng2, 4 * peak / rng2**2 * (e2 - rng2), 0.0)[:, None] * delta
            Rz = z_std**2 * np.eye(heard.size)
            K = P @ H.T @ np.linalg.inv(H @ P @ H.T + Rz)
            x = x + K @ (z - z_mean - h)
            x[2] = wrap_angle(x[2])
            IKH = np.eye(3) - K @ H
            P = IKH @ P @ IKH.T + K @ Rz @ K.T
        out_truth.append(truth)
        out_est.append(x)
        out_cov.append(P)
        if k == N:
            break
        dq = x - nominal.pose[k]
        dq[2] = wrap_angle(dq[2])
        u = np.clip(nominal.u[k] - C[k] @ dq, -np.asarray(model.robot.u_max), np.asarray(model.robot.u_max))
        truth = motion(model.robot, truth, u + a_mean + a_std * g.standard_normal(2), model.dt)
        A, B = motion_jacobians(model.robot, x, u + a_mean, model.dt)
        x = motion(model.robot, x, u + a_mean, model.dt)
        P = A @ P @ A.T + a_std**2 * B @ B.T
    return np.array(out_truth), np.array(out_est), np.array(out_cov)
