"""Exact sampled motion against a fine ODE solution; analytic Jacobians against central differences."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from rfnoc.core.kinematics import (
    Robot,
    body_rates,
    continuous_jacobians,
    motion,
    motion_jacobians,
    saturate,
    wheel_speeds,
    wrap_angle,
)

ROBOT = Robot(0.0825, 0.30, (10.0, 8.0))
INPUTS = [(3.0, 3.0), (4.0, 2.5), (-2.0, 5.0), (5.0, -5.0), (0.0, 0.0), (3.0, 3.0 + 1e-9), (-7.0, -6.0)]


def ode(q, u, dt):
    v, w = body_rates(ROBOT, np.asarray(u))
    f = lambda t, s: [v * np.cos(s[2]), v * np.sin(s[2]), w]  # noqa: E731
    sol = solve_ivp(f, (0, dt), q, rtol=1e-12, atol=1e-13, method="DOP853")
    end = sol.y[:, -1]
    return np.array([end[0], end[1], wrap_angle(end[2])])


@pytest.mark.parametrize("u", INPUTS)
@pytest.mark.parametrize("dt", [0.1, 1.0])
def test_exact_arc_matches_fine_ode(u, dt):
    q = np.array([0.4, -1.2, 3.0])
    assert np.allclose(motion(ROBOT, q, np.array(u), dt), ode(q, u, dt), rtol=0, atol=1e-10)


def central(fun, x, h=1e-6):
    cols = []
    for i in range(x.size):
        e = np.zeros_like(x)
        e[i] = h
        d = fun(x + e) - fun(x - e)
        d[..., 2] = wrap_angle(d[..., 2]) if d.shape[-1] == 3 else d[..., 2]
        cols.append(d / (2 * h))
    return np.stack(cols, axis=-1)


@pytest.mark.parametrize("u", INPUTS)
def test_motion_jacobians_match_central_differences(u):
    q, u = np.array([1.0, 2.0, -0.7]), np.array(u)
    A, B = motion_jacobians(ROBOT, q, u, 0.1)
    assert np.allclose(A, central(lambda x: motion(ROBOT, x, u, 0.1), q), atol=1e-8)
    assert np.allclose(B, central(lambda x: motion(ROBOT, q, x, 0.1), u), atol=1e-8)


def test_motion_jacobians_broadcast_over_a_batch():
    rng = np.random.default_rng(0)
    q, u = rng.normal(size=(5, 3)), rng.normal(scale=4, size=(5, 2))
    A, B = motion_jacobians(ROBOT, q, u, 0.1)
    for i in range(5):
        Ai, Bi = motion_jacobians(ROBOT, q[i], u[i], 0.1)
        assert np.array_equal(A[i], Ai) and np.array_equal(B[i], Bi)


def test_continuous_jacobians_match_the_vector_field():
    def f(q, u):
        v, w = body_rates(ROBOT, u)
        return np.array([v * np.cos(q[2]), v * np.sin(q[2]), w])

    q, u = np.array([1.0, 2.0, 0.9]), np.array([4.0, 2.0])
    v, _ = body_rates(ROBOT, u)
    F, G = continuous_jacobians(ROBOT, q[2], v)
    # central() wraps column 2 as an angle difference; f's third row is a rate, harmless here.
    assert np.allclose(F, central(lambda x: f(x, u), q), atol=1e-8)
    assert np.allclose(G, central(lambda x: f(q, x), u), atol=1e-8)
    # G = (r/2) B(theta) with the 2/l row of the paper's B.
    r, l = ROBOT.wheel_radius, ROBOT.wheel_base
    assert np.allclose(G[2], [r / l, -r / l])


def test_wheel_speeds_invert_body_rates():
    u = np.array([[3.0, -1.0], [0.5, 0.5]])
    v, w = body_rates(ROBOT, u)
    assert np.allclose(wheel_speeds(ROBOT, v, w), u)


def test_wrap_angle_range():
    a = np.array([-np.pi, np.pi, 3 * np.pi, -3 * np.pi + 1e-9, 0.0, 7.0])
    w = wrap_angle(a)
    assert np.all((w >= -np.pi) & (w < np.pi))
    assert np.allclose(np.cos(w), np.cos(a)) and np.allclose(np.sin(w), np.sin(a))
    assert wrap_angle(np.pi) == -np.pi


def test_saturate_clips_each_wheel_to_its_own_limit():
    out = saturate(ROBOT, np.array([[12.0, -9.0], [-11.0, 7.9], [1.0, 2.0]]))
    assert np.array_equal(out, [[10.0, -8.0], [-10.0, 7.9], [1.0, 2.0]])


def test_sinc_and_its_derivative_by_their_series_are_the_closed_forms_to_an_ulp_or_two():
    """Below |a| = 0.5 the motion takes sin(a)/a and its derivative from their Taylor series (no libm
    call); the engine's scalar code and the numpy engine's give the same bits."""
    from rfnoc.core.kinematics import _sinc_half
    from rfnoc.engine.motion import dsinc_series, sinc_series

    a = np.concatenate([np.linspace(-0.6, 0.6, 20001), [0.0, 1e-300, -1e-8, 0.4999999, 0.5, -0.5, 3.0]])
    from scipy.special import spherical_jn  # j0(a) = sin(a)/a, j1(a) = -d/da sin(a)/a: an independent oracle

    s, ds = _sinc_half(a)
    np.testing.assert_allclose(s, np.sinc(a / np.pi), rtol=3e-16, atol=0)
    np.testing.assert_allclose(s, spherical_jn(0, a), rtol=3e-16, atol=0)
    normal = np.abs(a) > 1e-150  # scipy's j1 underflows to 0 below
    np.testing.assert_allclose(ds[normal], -spherical_jn(1, a[normal]), rtol=4e-15, atol=0)
    assert np.all(ds[a == 0.0] == 0.0) and np.all(ds[a == 1e-300] == -1e-300 / 3.0)
    assert np.array_equal(s, [sinc_series(v) for v in a]) and np.array_equal(ds, [dsinc_series(v) for v in a])
