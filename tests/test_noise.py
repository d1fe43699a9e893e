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


def test_the_engines_seeding_is_numpys_pcg64_for_every_kind_of_seed_and_child():
    """engine.random.states_of writes out SeedSequence's hashing and PCG64's seeding: against numpy's own."""
    from rfnoc.core.noise import child
    from rfnoc.engine.random import state_of, states_of

    rng = np.random.default_rng(0)
    seeds = [np.random.SeedSequence([1, i]) for i in range(300)]  # a sweep's
    seeds += [np.random.SeedSequence(i) for i in (0, 1, 2**32 - 1, 2**32, 2**64 + 5)]  # a run's, several words
    seeds += [np.random.SeedSequence(int(v) << 70) for v in rng.integers(0, 2**62, 20)]
    seeds += [np.random.SeedSequence([2**40 + 7, 3, 0, 9, 11, 2**33]), np.random.SeedSequence()]  # a long pool
    seeds += [np.random.SeedSequence(5).spawn(3)[2], np.random.SeedSequence(np.array([1, 2], dtype=np.uint32))]
    for which in (None, 0, 1, 3, 2**35):
        own = [s if which is None else child(s, which) for s in seeds]
        expected = np.array([state_of(s) for s in own], dtype=np.uint64)  # from np.random.PCG64(s).state
        assert np.array_equal(states_of(seeds, which), expected), which
    assert states_of([]).shape == (0, 4)


def test_the_engines_draws_are_numpys():
    """engine.random's ziggurat normals and doubles against numpy's Generator on PCG64, to the bit, over
    400,000 normals (the ziggurat's wedges and tail included), and the state left as numpy's."""
    from rfnoc.engine import _kernel

    _kernel()  # numba's cache directory, before the engine's modules are compiled
    from numba import njit

    from rfnoc.engine import random

    @njit
    def normals(st, out):
        for i in range(out.shape[0]):
            out[i] = random.standard_normal(st)

    seed = np.random.SeedSequence(42)
    g = np.random.Generator(np.random.PCG64(seed))
    st = np.array(random.state_of(seed), dtype=np.uint64)
    out = np.empty(400_000)
    normals(st, out)
    assert np.array_equal(out, g.standard_normal(400_000))
    assert [random.next_double(st) for _ in range(5)] == list(g.random(5))
    s = g.bit_generator.state["state"]
    assert st.tolist() == [s["state"] >> 64, s["state"] & (2**64 - 1), s["inc"] >> 64, s["inc"] & (2**64 - 1)]
