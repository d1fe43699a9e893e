"""Signal strength closed forms, its gradient against central differences, visibility at the rim."""

import numpy as np

from rfnoc.core.sensing import Sensing, offsets, signal_gradient, signal_strength, visible

SENSING = Sensing(np.array([[0.0, 0.0], [4.0, 0.0], [0.0, 4.0 + 1e-9], [1.0, 1.0], [-3.0, -2.0]]), 2.0, 4.0)


def rho_at(p):
    return signal_strength(SENSING, np.sum(offsets(SENSING, p) ** 2, axis=-1))


def test_closed_form_values():
    d = np.array([0.0, 4.0 / np.sqrt(2.0), 4.0, 4.0 + 1e-12, 10.0])
    # peak at the sensor, a quarter of it at d = range / sqrt 2, zero at and beyond the rim
    assert np.allclose(signal_strength(SENSING, d**2), [2.0, 0.5, 0.0, 0.0, 0.0])


def test_gradient_matches_central_differences_inside_range():
    p = np.array([0.7, -0.4])
    delta = offsets(SENSING, p)
    grad = signal_gradient(SENSING, delta)
    h = 1e-6
    num = np.stack([(rho_at(p + e) - rho_at(p - e)) / (2 * h) for e in np.eye(2) * h], axis=-1)
    inside = np.sum(delta**2, axis=-1) < 16.0 - 1e-3
    assert inside.sum() >= 3
    assert np.allclose(grad[inside], num[inside], atol=1e-7)
    assert np.all(grad[~inside] == 0.0)


def test_gradient_vanishes_at_the_sensor_and_at_the_rim():
    assert np.allclose(signal_gradient(SENSING, np.array([[0.0, 0.0]])), 0.0)
    assert np.allclose(signal_gradient(SENSING, np.array([[4.0, 0.0], [0.0, -4.0]])), 0.0)


def test_visible_set_at_inside_and_beyond_the_range():
    heard = visible(SENSING, np.array([0.0, 0.0]))
    # (0,0) d=0 inside; (4,0) exactly at d_bar: heard; (0, 4+1e-9) just beyond; (1,1) inside; (-3,-2) d=3.6
    assert heard.tolist() == [True, True, False, True, True]
    assert visible(SENSING, np.array([[10.0, 10.0]])).sum() == 0
