"""Nominal trajectories: exact on arcs, noise-free integration of u_o, limits refused, tracking converges."""

import numpy as np
import pytest

from rfnoc.core.kinematics import Robot, motion, wrap_angle
from rfnoc.core.nominal import TrackingGains, flatness_nominal, tracking_nominal
from rfnoc.core.trajectories import Circle, Lemniscate, Line, Sinusoid, Waypoints, desired_poses
from rfnoc.errors import InfeasibleTrajectory

ROBOT = Robot(0.0825, 0.30, (10.0, 10.0))
T = np.arange(601) * 0.1
PATHS = [
    Line((-6.0, -2.0), 0.3, 0.2),
    Circle((0.0, 0.0), 5.0, 0.4, -np.pi / 2, False),
    Circle((1.0, 1.0), 2.0, 0.3, 0.0, True),
    Lemniscate((0.0, 0.0), 5.0, 3.0, 60.0),
    Sinusoid((-6.0, -2.0), 0.0, 0.2, 1.5, 8.0),
    Waypoints(((-6.0, -2.0), (-2.0, 1.0), (2.0, -1.0), (6.0, 2.0)), 60.0),
]


def test_trajectory_derivatives_match_finite_differences():
    t, h = np.linspace(0.5, 55, 30), 1e-5
    for path in PATHS:
        p, dp, ddp = path.evaluate(t)
        assert np.allclose(dp, (path.evaluate(t + h)[0] - path.evaluate(t - h)[0]) / (2 * h), atol=1e-6)
        assert np.allclose(ddp, (path.evaluate(t + h)[1] - path.evaluate(t - h)[1]) / (2 * h), atol=1e-5)


@pytest.mark.parametrize("path", PATHS[:3])
def test_flatness_is_exact_on_lines_and_circles(path):
    # Constant speed and curvature: the sampled arcs are the path itself.
    nom = flatness_nominal(ROBOT, path, T, desired_poses(path, T[:1])[0])
    err = nom.pose - nom.desired
    err[:, 2] = wrap_angle(err[:, 2])
    assert np.abs(err).max() < 1e-9


@pytest.mark.parametrize("path", PATHS)
def test_flatness_nominal_follows_the_desired_path(path):
    nom = flatness_nominal(ROBOT, path, T, desired_poses(path, T[:1])[0])
    assert np.hypot(*(nom.pose[:, :2] - nom.desired[:, :2]).T).max() < 2e-3
    assert np.abs(nom.u).max() <= 10.0


@pytest.mark.parametrize("method", ["flatness", "tracking"])
def test_nominal_is_the_noise_free_integration_of_its_input(method):
    path = PATHS[4]
    start = np.array([-6.5, -1.0, 0.3])
    if method == "flatness":
        nom = flatness_nominal(ROBOT, path, T, start)
    else:
        nom = tracking_nominal(ROBOT, path, T, start, TrackingGains())
    q = nom.pose[0]
    for k in range(600):
        q = motion(ROBOT, q, nom.u[k], 0.1)
        assert np.array_equal(q, nom.pose[k + 1])


@pytest.mark.parametrize("path", [PATHS[1], PATHS[4], PATHS[3]])
def test_tracking_law_converges_from_an_offset_start(path):
    start = desired_poses(path, T[:1])[0] + np.array([1.0, -0.8, 0.4])
    nom = tracking_nominal(ROBOT, path, T, start, TrackingGains())
    e = np.hypot(*(nom.pose[:, :2] - nom.desired[:, :2]).T)
    assert e[0] > 1.0 and e[-100:].max() < 1e-2
    assert np.all(np.abs(nom.u) <= 10.0)


def test_a_trajectory_beyond_the_wheel_limits_is_refused_plainly():
    with pytest.raises(InfeasibleTrajectory, match=r"right wheel at 1[0-9.]+ rad/s .* limit of 10 rad/s"):
        flatness_nominal(ROBOT, Circle((0.0, 0.0), 0.5, 0.85, 0.0, False), T, np.array([0.5, 0.0, np.pi / 2]))
    with pytest.raises(InfeasibleTrajectory, match=r"wheel at 12.121 rad/s at t = 0.00 s"):
        tracking_nominal(ROBOT, Line((0.0, 0.0), 0.0, 1.0), T, np.zeros(3), TrackingGains())
