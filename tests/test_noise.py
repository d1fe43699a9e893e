"""Noise draws: distributions, the ball bound, and per-run streams independent of the batch."""

import numpy as np
import pytest

from rfnoc.core.noise import NoiseModel, NoiseStreams, actuator_noise, measurement_noise


def test_gaussian_actuator_noise_has_its_mean_and_std():
    rng = np.random.default_rng(0)
    xi = actuator_noise(NoiseModel("gaussian", 0.3, 0.1), rng.standard_normal((200_000, 2)), None)
    assert np.allclose(xi.mean(axis=0), 0.3, atol=1e-3) and np.allclose(xi.std(axis=0), 0.1, rtol=1e-2)


@pytest.mark.parametrize("dim", [1, 2, 5])
def test_ball_noise_is_bounded_with_the_ball_covariance(dim):
    rng = np.random.default_rng(dim)
    model = NoiseModel("bounded", 0.5, 0.4)
    n = 100_000
    heard = np.zeros((n, 7), bool)
    heard[:, :dim] = True
    zeta = measurement_noise(model, rng.standard_normal((n, 7)), rng.random(n), heard)
    dev = zeta[:, :dim] - 0.5
    assert np.linalg.norm(dev, axis=1).max() <= 0.4 + 1e-12
    assert np.all(zeta[:, dim:] == 0.0)
    cov = np.cov(dev.T).reshape(dim, dim)
    assert np.allclose(cov, model.variance(dim) * np.eye(dim), atol=3e-3)
    # uniform in the ball: P(|x| < r/2) = 2^-dim
    assert abs(np.mean(np.linalg.norm(dev, axis=1) < 0.2) - 0.5**dim) < 0.01


def test_streams_do_not_depend_on_the_batch_and_draw_only_what_is_used():
    seeds = [np.random.SeedSequence([5, i]) for i in range(4)]
    big, alone = NoiseStreams(seeds, True, True), NoiseStreams(seeds[2:3], True, True)
    rng = np.random.default_rng(0)
    for _ in range(50):
        heard = rng.random((4, 6)) < 0.4
        (nb, ub), (na, ua) = big.measurement(heard), alone.measurement(heard[2:3])
        assert np.array_equal(nb[2], na[0]) and ub[2] == ua[0] and np.all(nb[~heard] == 0.0)
        (wb, vb), (wa, va) = big.actuator(), alone.actuator()
        assert np.array_equal(wb[2], wa[0]) and vb[2] == va[0]
    # the layout (version 2): per sample, a normal per heard sensor, a uniform if any (ball), then the wheels
    g = np.random.Generator(np.random.PCG64(seeds[0]))
    s = NoiseStreams(seeds[:1], True, True)
    heard = np.array([[False, True, False, True]])
    normal, uniform = s.measurement(heard)
    expected = g.standard_normal(2)
    assert np.array_equal(normal[0, [1, 3]], expected) and uniform[0] == g.random()
    wheels, u = s.actuator()
    assert np.array_equal(wheels[0], g.standard_normal(2)) and u[0] == g.random()
