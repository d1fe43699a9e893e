"""Neighbouring optimal control: the Riccati equation (paper eqs. 16-18) and its gains.

Two flavours of the same finite-horizon LQR about the nominal:

- ``continuous``: the paper's differential Riccati equation
  ``-dP/dt = F'P + PF - P G R^-1 G' P + Q``, ``P(t_f) = P_f``, integrated backward
  with an adaptive scipy solver; gain ``C = R^-1 G' P``.
- ``discrete``: the Riccati recursion for the sampled linearisation
  ``dq_k+1 = A_k dq_k + B_k du_k`` with weights ``Q dt``, ``R dt``: the exact LQR for
  the zero-order-hold input the controller really applies.

Two ablations of the time-varying gain (``controller.gain``): ``frozen`` holds C(0) for the whole
run; ``constant`` takes at each sample the infinite-horizon LQ gain of that sample's linearisation,
from scipy's algebraic Riccati solvers (the "ARE at every step" of many tracking controllers).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from ..errors import RiccatiFailure
from .kinematics import Robot, body_rates, continuous_jacobians, motion_jacobians
from .nominal import Nominal

Array = NDArray[np.float64]
Flavour = Literal["continuous", "discrete"]
GainKind = Literal["riccati", "frozen", "constant"]


@dataclass(frozen=True)
class Weights:
    """Cost weights (eq. 13): Q (3x3), R (2x2), P_f (3x3), all symmetric positive definite."""

    Q: Array
    R: Array
    Pf: Array


@dataclass(frozen=True)
class Gains:
    """Riccati solution P ``[N+1, 3, 3]`` at t_k and feedback gains C ``[N, 2, 3]`` used over each sample."""

    P: Array
    C: Array


def solve_continuous_riccati(
    t: Array,
    F: Callable[[int, float], Array],
    G: Callable[[int, float], Array],
    Q: Array,
    R: Array,
    Pf: Array,
    rtol: float = 1e-8,
    atol: float = 1e-10,
) -> Array:
    """Integrate the differential Riccati equation backward from ``P(t[-1]) = Pf``.

    Each interval [t_k, t_k+1] is integrated on its own (adaptive RK45), so F and G may
    jump at the grid times, as they do about a sampled nominal: one call across the
    jumps costs ten times the evaluations for the same answer.

    Parameters
    ----------
    t : ndarray, shape (T,)
        Increasing times at which P is returned.
    F, G : callable
        ``F(k, t)`` ``(n, n)`` and ``G(k, t)`` ``(n, m)`` on interval k, t_k <= t <= t_k+1.
    Q, R, Pf : ndarray
        ``(n, n)``, ``(m, m)``, ``(n, n)`` weights.

    Returns
    -------
    ndarray, shape (T, n, n)
    """
    from scipy.integrate import solve_ivp  # here, not at the top: it costs 0.45 s of start-up

    n = Q.shape[0]
    R_inv = np.linalg.inv(R)
    P = np.empty((t.size, n, n))
    P[-1] = Pf
    for k in range(t.size - 2, -1, -1):

        def rhs(time: float, p: Array, k: int = k) -> Array:
            Pm = p.reshape(n, n)
            Fk, Gk = F(k, time), G(k, time)
            return -(Fk.T @ Pm + Pm @ Fk - Pm @ Gk @ R_inv @ Gk.T @ Pm + Q).ravel()

        with np.errstate(all="ignore"):  # an overflow ends in the failure below, not in warnings
            sol = solve_ivp(rhs, (t[k + 1], t[k]), P[k + 1].ravel(), rtol=rtol, atol=atol, method="RK45")
        if not sol.success or not np.all(np.isfinite(sol.y[:, -1])):
            raise RiccatiFailure(f"backward Riccati integration failed at t = {t[k]:.3f} s: {sol.message}")
        Pk = sol.y[:, -1].reshape(n, n)
        P[k] = 0.5 * (Pk + Pk.T)
    return P


def solve_discrete_riccati(A: Array, B: Array, Q: Array, R: Array, Pf: Array) -> tuple[Array, Array]:
    """Finite-horizon discrete Riccati recursion.

    ``K_k = (R + B'P_k+1 B)^-1 B'P_k+1 A``, ``P_k = Q + A'P_k+1 (A - B K_k)``, ``P_N = Pf``.

    Parameters
    ----------
    A : ndarray, shape (N, n, n)
    B : ndarray, shape (N, n, m)

    Returns
    -------
    P : ndarray, shape (N+1, n, n)
    K : ndarray, shape (N, m, n)
    """
    N = A.shape[0]
    P = np.empty((N + 1,) + Q.shape)
    K = np.empty((N, R.shape[0], Q.shape[0]))
    P[N] = Pf
    for k in range(N - 1, -1, -1):
        Ak, Bk, Pn = A[k], B[k], P[k + 1]
        BtP = Bk.T @ Pn
        K[k] = np.linalg.solve(R + BtP @ Bk, BtP @ Ak)
        Pk = Q + Ak.T @ Pn @ (Ak - Bk @ K[k])
        P[k] = 0.5 * (Pk + Pk.T)
    return P, K


def nominal_gains(
    robot: Robot, nominal: Nominal, weights: Weights, flavour: Flavour, kind: GainKind = "riccati"
) -> Gains:
    """Riccati solution and feedback gains about a nominal trajectory.

    Between samples the nominal moves on an arc at constant (v_k, omega_k), so F(t) and
    G(t) are known exactly inside every sample for the continuous flavour. ``kind``: the
    time-varying solution, or one of the ablations of the module docstring.
    """
    if kind == "constant":
        return algebraic_gains(robot, nominal, weights, flavour)
    if kind == "frozen":
        g = nominal_gains(robot, nominal, weights, flavour)
        return Gains(np.broadcast_to(g.P[0], g.P.shape).copy(), np.broadcast_to(g.C[0], g.C.shape).copy())
    t, dt = nominal.t, nominal.t[1] - nominal.t[0]
    if flavour == "discrete":
        A, B = motion_jacobians(robot, nominal.pose[:-1], nominal.u, dt)
        P, C = solve_discrete_riccati(A, B, weights.Q * dt, weights.R * dt, weights.Pf)
    else:
        v, w = body_rates(robot, nominal.u)
        theta0 = nominal.pose[:-1, 2]
        r, l = robot.wheel_radius, robot.wheel_base

        # Written out rather than through continuous_jacobians: this runs ~10^4 times.
        def F(k: int, time: float) -> Array:
            a = theta0[k] + w[k] * (time - t[k])
            return np.array([[0.0, 0.0, -v[k] * np.sin(a)], [0.0, 0.0, v[k] * np.cos(a)], [0.0, 0.0, 0.0]])

        def G(k: int, time: float) -> Array:
            a = theta0[k] + w[k] * (time - t[k])
            c, s = 0.5 * r * np.cos(a), 0.5 * r * np.sin(a)
            return np.array([[c, c], [s, s], [r / l, -r / l]])

        P = solve_continuous_riccati(t, F, G, weights.Q, weights.R, weights.Pf)
        _, G_k = continuous_jacobians(robot, theta0, v)
        C = np.asarray(np.linalg.solve(weights.R, np.swapaxes(G_k, 1, 2) @ P[:-1]), dtype=float)
    if not np.all(np.linalg.eigvalsh(P) > 0):
        raise RiccatiFailure("the Riccati solution lost positive definiteness")
    return Gains(P, C)


def algebraic_gains(robot: Robot, nominal: Nominal, weights: Weights, flavour: Flavour) -> Gains:
    """At each sample k the stabilising solution of the algebraic Riccati equation of the
    linearisation at the nominal's q_o(t_k), u_o(t_k), and its gain: continuous
    ``F'P + PF - P G R^-1 G'P + Q = 0``, ``C = R^-1 G'P``; discrete (weights ``Q dt``, ``R dt``)
    ``P = A'PA - A'PB (R + B'PB)^-1 B'PA + Q``, ``C = (R + B'PB)^-1 B'PA``. P at t_N repeats t_N-1's.
    The nominal never stops (a path whose speed is zero is refused), so every (F, G) is
    stabilisable."""
    from scipy.linalg import solve_continuous_are, solve_discrete_are

    t, dt = nominal.t, nominal.t[1] - nominal.t[0]
    N = nominal.u.shape[0]
    P = np.empty((N + 1, 3, 3))
    C = np.empty((N, 2, 3))
    if flavour == "discrete":
        A, B = motion_jacobians(robot, nominal.pose[:-1], nominal.u, dt)
        Qd, Rd = weights.Q * dt, weights.R * dt
    else:
        v, _ = body_rates(robot, nominal.u)
        A, B = continuous_jacobians(robot, nominal.pose[:-1, 2], v)
    for k in range(N):
        try:
            if flavour == "discrete":
                Pk = solve_discrete_are(A[k], B[k], Qd, Rd)
                C[k] = np.linalg.solve(Rd + B[k].T @ Pk @ B[k], B[k].T @ Pk @ A[k])
            else:
                Pk = solve_continuous_are(A[k], B[k], weights.Q, weights.R)
                C[k] = np.linalg.solve(weights.R, B[k].T @ Pk)
        except (ValueError, np.linalg.LinAlgError) as e:
            raise RiccatiFailure(f"the algebraic Riccati equation at t = {t[k]:.3f} s has no solution: {e}") from None
        P[k] = 0.5 * (Pk + Pk.T)
    P[N] = P[N - 1]
    if not np.all(np.linalg.eigvalsh(P) > 0):
        raise RiccatiFailure("an algebraic Riccati solution is not positive definite")
    return Gains(P, C)
