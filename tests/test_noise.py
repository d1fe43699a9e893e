"""Noise draws: distributions, the ball bound, and per-run streams independent of the batch."""

import numpy as np
import pytest

from rfnoc.core.noise import BLOCK, NoiseModel, NoiseStreams, actuator_noise, measurement_noise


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


def test_streams_do_not_depend_on_the_batch():
    seeds = [np.random.SeedSequence([5, i]) for i in range(4)]
    big = NoiseStreams(seeds, 3, bounded=True)
    alone = NoiseStreams(seeds[2:3], 3, bounded=True)
    for k in range(0, 3 * BLOCK + 5):
        nb, ub = big.sample(k)
        na, ua = alone.sample(k)
        assert np.array_equal(nb[2], na[0]) and np.array_equal(ub[2], ua[0])
