"""Real recordings as they come: odometry noise per increment (a stretched step), sensors named by
their ids from calibrate to replay, sensors below the tag."""

import numpy as np
import pytest
from typer.testing import CliRunner

import rfnoc
from rfnoc.cli import app
from rfnoc.core.kinematics import arc, odometry_noise_scale, wrap_angle
from rfnoc.errors import CsvError, ScenarioError
from rfnoc.log import read_run
from rfnoc.recordings import read_sensors

from .conftest import CONFIGS

runner = CliRunner()


def odometry_recording(res, stretch_at=None, stretch=0.0):
    """A run as a recording with odometry increments (row k: the motion from t_k-1 to t_k) and its
    truth; with ``stretch_at``, every sample from that row on ``stretch`` s later, the increments
    unchanged (the robot stood still that long, its encoders saying so)."""
    robot = res.scenario.model().robot
    dt = np.diff(res.t)
    x, y, th = arc(robot, 0.0, 0.0, 0.0, res.control[:, 0], res.control[:, 1], dt)
    t = res.t.copy()
    if stretch_at is not None:
        t[stretch_at:] += stretch
    ids = res.scenario.sensors.id_list()
    lines = [",".join(["t", "dx", "dy", "dtheta", *(f"rss_{i}" for i in ids), "x", "y", "theta"])]
    for k in range(t.size):
        inc = ["", "", ""] if k == 0 else [repr(float(v)) for v in (x[k - 1], y[k - 1], wrap_angle(th[k - 1]))]
        z = ["" if not h else repr(float(v)) for v, h in zip(res.readings[k], res.heard[k], strict=True)]
        lines.append(",".join([repr(float(t[k])), *inc, *z, *(repr(float(v)) for v in res.truth[k])]))
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("kind", ["ekf", "ukf", "pf"])
def test_a_step_stretched_by_20_s_with_its_increment_unchanged_replays_as_before(kind, tmp_path):
    """The noise of a step of odometry is its increment's, not the wheel speed's held over the step:
    a sample 20 s late whose increment says the robot stood still replays to the same estimates (the
    issue's target: within 1 % of the RMSE; held over 20 s, the PF's RMSE grew several-fold)."""
    sc = rfnoc.load(CONFIGS / "radio.yaml", {"time.horizon": 20.0, "estimator.kind": kind,
                                              "estimator.particles": 500})  # fmt: skip
    res = rfnoc.run(sc, out=tmp_path)
    (tmp_path / "regular.csv").write_text(odometry_recording(res))
    (tmp_path / "stretched.csv").write_text(odometry_recording(res, stretch_at=100, stretch=20.0))
    a = rfnoc.replay(tmp_path / "regular.csv", scenario=sc, out=tmp_path / "a")
    b = rfnoc.replay(tmp_path / "stretched.csv", scenario=sc, out=tmp_path / "b")
    assert b.t[100] - b.t[99] == pytest.approx(20.1)
    assert b.metrics["rmse_position"] == pytest.approx(a.metrics["rmse_position"], rel=0.01)
    np.testing.assert_allclose(b.estimate, a.estimate, rtol=0, atol=1e-9)
    np.testing.assert_allclose(b.covariance, a.covariance, rtol=0, atol=1e-9)


def test_the_noise_of_an_increment_grows_with_it_and_defaults_to_the_wheel_noise_over_dt():
    q, dt_nom = 0.1**2, 0.1
    control = np.array([[2.0, 2.0], [2.0, 2.0], [-4.0, 4.0], [0.0, 0.0]])
    dt = np.array([0.1, 20.1, 0.1, 5.0])
    c = odometry_noise_scale(control, dt, q * dt_nom**2, 0.0, q)
    assert c[0] == pytest.approx(1.0) and c[1] == pytest.approx(0.1 / 20.1)  # per increment: c dt is constant
    np.testing.assert_allclose(q * (c * dt) ** 2, q * dt_nom**2)
    grows = odometry_noise_scale(control, dt, 1e-4, 0.01, q)
    # wheel rotation variance 1e-4 + 0.01 rad^2/rad x the wheels' mean rotation over the step
    np.testing.assert_allclose(q * (grows * dt) ** 2, 1e-4 + 0.01 * np.array([0.2, 40.2, 0.4, 0.0]))


def test_a_larger_per_radian_widens_the_replayed_belief(tmp_path):
    sc = rfnoc.load(CONFIGS / "radio.yaml", {"time.horizon": 10.0})
    res = rfnoc.run(sc, out=tmp_path)
    (tmp_path / "odo.csv").write_text(odometry_recording(res))
    plain = rfnoc.replay(tmp_path / "odo.csv", scenario=sc, out=tmp_path / "a")
    grows = rfnoc.replay(tmp_path / "odo.csv", {"noise.odometry.per_radian": 0.01}, scenario=sc, out=tmp_path / "b")
    assert np.all(np.trace(grows.covariance[1:], axis1=1, axis2=2) > np.trace(plain.covariance[1:], axis1=1, axis2=2))


def test_calibrate_out_then_replay_a_recording_named_by_the_same_ids(tmp_path):
    """A site's files name their sensors by id: calibrate's --out carries the ids, and the recording's
    rss_<id> columns are matched to them, no renaming between the two commands."""
    ids = [f"anchor-{c}{j}" for c in "ABCDE" for j in range(1, 6)]
    site = rfnoc.load(CONFIGS / "radio.yaml", {"time.horizon": 20.0, "sensors.ids": ids})
    res = rfnoc.run(site, out=tmp_path)
    files = {p.name.split(".")[-2]: p for p in rfnoc.export(res.path)}
    assert files["sensors"].read_text().splitlines()[1].startswith("anchor-A1,")
    assert "rss_anchor-E5" in files["recording"].read_text().splitlines()[0]
    out = runner.invoke(app, ["calibrate", str(files["measurements"]), "--sensors", str(files["sensors"]),
                              "--out", str(tmp_path / "sensing.yaml")])  # fmt: skip
    assert out.exit_code == 0, out.output
    block = rfnoc.scenario.yaml_load((tmp_path / "sensing.yaml").read_text())
    assert block["sensors"]["ids"] == ids
    # pasted into a scenario, as a user does
    data = rfnoc.load(CONFIGS / "radio.yaml").model_dump(mode="json") | {"sensing": block["sensing"],
                                                                          "sensors": block["sensors"]}  # fmt: skip
    (tmp_path / "site.yaml").write_text(rfnoc.scenario.validate_data(data).to_yaml())
    out = runner.invoke(app, ["replay", str(files["recording"]), "--scenario", str(tmp_path / "site.yaml"),
                              "--out", str(tmp_path / "replayed")])  # fmt: skip
    assert out.exit_code == 0, out.output
    log = read_run(next((tmp_path / "replayed").glob("*.mcap")))
    assert log.model["sensor_ids"] == ids and np.isfinite(log.estimate).all()
    assert np.array_equal(log.heard_and_readings()[0], res.heard)
    # the same recording with a scenario whose sensors are indices: refused, naming both
    out = runner.invoke(app, ["replay", str(files["recording"]), "--scenario", str(CONFIGS / "radio.yaml")])
    assert out.exit_code == 2 and "rss_anchor-A1" in out.output and "named by their index" in out.output, out.output


@pytest.mark.parametrize(
    ("ids", "expected"),
    [
        (["a", "b"], "ids lists 2 ids for 25 sensors"),
        (["a"] * 25, "sensor id(s) a given twice"),
        (["a b", *map(str, range(24))], "sensor id 'a b' is not a name a CSV column can carry"),
    ],
)
def test_sensor_ids_that_cannot_name_the_columns_are_refused(ids, expected):
    with pytest.raises(ScenarioError, match=expected.replace("(", r"\(").replace(")", r"\)")):
        rfnoc.load(CONFIGS / "paper.yaml", {"sensors.ids": ids})


def test_a_recording_column_naming_no_sensor_is_one_clear_error(tmp_path):
    sc = rfnoc.load(CONFIGS / "paper.yaml", {"sensors": {"positions": [[0.0, 0.0], [1.0, 0.0]], "ids": ["a", "b"]}})
    (tmp_path / "rec.csv").write_text("t,uR,uL,rss_a,rss_c\n0,1,1,,\n0.1,1,1,,\n")
    with pytest.raises(CsvError, match="column\\(s\\) rss_c name no sensor of the scenario.*rss_a, rss_b"):
        rfnoc.replay(tmp_path / "rec.csv", scenario=sc)


def test_a_sensor_below_the_tag_hears_as_one_as_far_above_it(tmp_path):
    """Heights are signed (z below the tag is negative): only the square enters the distance."""
    above, below = (rfnoc.load(CONFIGS / "radio.yaml", {"time.horizon": 10.0, "sensing.height": h})
                    for h in (0.5, -0.5))  # fmt: skip
    a, b = rfnoc.run(above), rfnoc.run(below)
    np.testing.assert_array_equal(a.estimate, b.estimate)
    assert below.sensing.emergent_range() == above.sensing.emergent_range()
    (tmp_path / "sensors.csv").write_text("id,x,y,z\nceiling,0,0,2.5\nfloor,3,0,-0.4\n")
    assert read_sensors(tmp_path / "sensors.csv").heights.tolist() == [2.5, -0.4]


# ---------------------------------------------------------------- tags without odometry


def tag_recording(res, path):
    """A run's readings and true positions only (t, rss_<id>, x, y): a carried tag's recording."""
    lines = [",".join(["t", *(f"rss_{i}" for i in res.scenario.sensors.id_list()), "x", "y"])]
    for k in range(res.t.size):
        z = ["" if not h else repr(float(v)) for v, h in zip(res.readings[k], res.heard[k], strict=True)]
        lines.append(",".join([repr(float(res.t[k])), *z, repr(float(res.truth[k, 0])), repr(float(res.truth[k, 1]))]))
    path.write_text("\n".join(lines) + "\n")
    return path


TAG = {"estimator.motion": "random_walk", "estimator.motion_std": 0.3, "estimator.initial_estimate": [-7.0, -3.0],
       "estimator.initial_covariance": [1.0, 1.0]}  # fmt: skip


@pytest.fixture(scope="module")
def tag_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("tag")
    res = rfnoc.run(rfnoc.load(CONFIGS / "radio.yaml", {"time.horizon": 20.0}), out=d)
    return res, tag_recording(res, d / "tag.csv")


def test_a_tags_ekf_is_filterpys_kalman_filter_on_the_2d_random_walk(tag_run, tmp_path):
    """The EKF with motion random_walk over a recording of readings and positions only: filterpy's
    Kalman filter on the position, F = I, Q = sigma_w^2 dt I, the readings linearised at the prior."""
    from filterpy.kalman import KalmanFilter

    res, path = tag_run
    sc = res.scenario.override(TAG)
    out = rfnoc.replay(path, scenario=sc, out=tmp_path)
    pl, pos = sc.model().sensing.path_loss, sc.model().sensing.positions
    kf = KalmanFilter(dim_x=2, dim_z=1)
    kf.x, kf.P = np.array([-7.0, -3.0]), np.eye(2)
    var = pl.reading_variance()
    for k in range(res.t.size):
        ids = np.flatnonzero(res.heard[k])
        if ids.size:
            d = kf.x - pos
            d2 = np.sum(d * d, axis=1)
            H = (pl.slope(d2)[:, None] * d)[ids]
            kf.dim_z = ids.size
            kf.update(res.readings[k, ids] - pl.mean(d2)[ids] + H @ kf.x, R=var * np.eye(ids.size), H=H)
        np.testing.assert_allclose(out.estimate[k, :2], kf.x, rtol=0, atol=1e-9)
        np.testing.assert_allclose(out.covariance[k, :2, :2], kf.P, rtol=1e-9, atol=1e-12)
        if k < res.t.size - 1:
            kf.predict(F=np.eye(2), Q=0.3**2 * (res.t[k + 1] - res.t[k]) * np.eye(2))
    assert np.all(out.covariance[:, 2, :2] == 0.0) and np.all(out.estimate[:, 2] == 0.0)  # the heading: untouched
    log = read_run(out.path)
    assert log.nees_dof == 2 and np.isnan(out.metrics["rmse_heading"])
    from rfnoc.core.consistency import position_nees

    e = position_nees(out.estimate, out.covariance, res.truth)
    assert out.metrics["nees_mean"] == pytest.approx(np.mean(e), rel=1e-12)


@pytest.mark.parametrize("kind", ["ukf", "pf"])
def test_every_kind_tracks_a_tag_and_knows_how_well(kind, tag_run, tmp_path):
    res, path = tag_run
    out = rfnoc.replay(path, {"estimator.kind": kind}, scenario=res.scenario.override(TAG), out=tmp_path)
    ekf = rfnoc.replay(path, scenario=res.scenario.override(TAG), out=tmp_path / "ekf")
    assert out.status == "ok" and out.metrics["rmse_position"] < 1.3 * ekf.metrics["rmse_position"]
    assert 0.5 < out.metrics["nees_mean"] / 2 < 2.0  # 2 dof


def test_the_particle_filters_random_walk_spreads_as_sigma_squared_t(tmp_path):
    """Nothing heard for 10 s: the cloud's covariance grows from P0 by sigma_w^2 t per axis."""
    sc = rfnoc.load(CONFIGS / "radio.yaml").override({**TAG, "estimator.kind": "pf", "estimator.particles": 20000,
                                                      "estimator.motion_std": 0.5})  # fmt: skip
    rows = ["t," + ",".join(f"rss_{j}" for j in range(25))] + [f"{0.1 * k!r}" + "," * 25 for k in range(101)]
    (tmp_path / "silent.csv").write_text("\n".join(rows) + "\n")
    out = rfnoc.replay(tmp_path / "silent.csv", scenario=sc, out=tmp_path)
    grown = out.covariance[-1, :2, :2]
    np.testing.assert_allclose(np.diag(grown), 1.0 + 0.25 * 10.0, rtol=0.05)
    assert abs(grown[0, 1]) < 0.1


def test_the_tags_bound_is_the_kalman_covariance_with_the_readings_information(tag_run):
    """pcrb.random_walk against filterpy's Kalman filter whose readings are the bound's J_z: rows the
    gradients, variances var / P_d."""
    from filterpy.kalman import KalmanFilter

    from rfnoc.core import pcrb

    res, _ = tag_run
    m = res.scenario.model()
    pl, pos = m.sensing.path_loss, m.sensing.positions
    dt = np.diff(res.t)
    B = pcrb.random_walk(m, res.truth[:, :2], dt, np.eye(2), 0.3)
    kf = KalmanFilter(dim_x=2, dim_z=pos.shape[0])
    kf.P = np.eye(2)
    for k in range(res.t.size):
        d = res.truth[k, :2] - pos
        d2 = np.sum(d * d, axis=1)
        pd = pl.detection_probability(d2)
        kf.update(np.zeros(pos.shape[0]), R=np.diag(pl.reading_variance() / np.maximum(pd, 1e-300)),
                  H=pl.slope(d2)[:, None] * d)  # fmt: skip
        np.testing.assert_allclose(B[k], kf.P, rtol=1e-8, atol=1e-14)
        if k < dt.size:
            kf.predict(F=np.eye(2), Q=0.09 * dt[k] * np.eye(2))


def test_a_tags_model_is_refused_where_it_cannot_serve(tmp_path):
    tag = rfnoc.load(CONFIGS / "radio.yaml", TAG)
    with pytest.raises(ScenarioError, match="random_walk is for a tag without odometry, replayed from a recording"):
        rfnoc.run(tag)
    for changes, expected in (
        ({"estimator.kind": "dead_reckoning"}, "dead_reckoning has no motion but the inputs"),
        ({"estimator.shadowing": "gauss_markov", "sensing.correlation_distance": 2.0}, "not supported yet"),
        ({"estimator.motion": "inputs"}, "need x, y and theta"),
    ):
        with pytest.raises(ScenarioError, match=expected):
            rfnoc.load(CONFIGS / "radio.yaml", {**TAG, **changes})
    out = runner.invoke(app, ["replay", str(tmp_path / "none.csv"), "--scenario", "radio"])
    assert out.exit_code == 2


# ---------------------------------------------------------------- packets at their own times


def test_packets_on_a_recordings_epochs_replay_as_its_epochs_with_negative_information(tag_run, tmp_path):
    """Every reading of an epoch recording as a packet at its epoch, the miss window the epoch: the
    same samples, heard sets and misses, so the same estimates (negative information on)."""
    from rfnoc.recordings import packets_csv

    res, epochs = tag_run
    sc = res.scenario.override({**TAG, "estimator.negative_information": True, "estimator.miss_window": 0.1})
    a = rfnoc.replay(epochs, scenario=sc, out=tmp_path / "a")
    (tmp_path / "tag.packets.csv").write_text(packets_csv(res.t, res.heard, res.readings, sc.sensors.id_list(),
                                                          res.truth))  # fmt: skip
    b = rfnoc.replay(tmp_path / "tag.packets.csv", scenario=sc, out=tmp_path / "b")
    np.testing.assert_allclose(b.t, a.t, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(b.heard, a.heard)
    np.testing.assert_allclose(b.estimate, a.estimate, rtol=0, atol=1e-9)
    assert b.metrics["rmse_position"] == pytest.approx(a.metrics["rmse_position"], rel=1e-9)
    assert read_run(b.path).metadata["rfnoc.scenario"]["inputs"] == "packets"
    # and exported as packets, the replayed log replays to itself
    out = runner.invoke(app, ["export", str(b.path), "--format", "packets", "--out", str(tmp_path / "c")])
    assert out.exit_code == 0, out.output
    again = rfnoc.replay(next((tmp_path / "c").glob("*.packets.csv")), scenario=sc, out=tmp_path / "d")
    np.testing.assert_allclose(again.estimate, b.estimate, rtol=0, atol=1e-9)


def test_a_sensors_silence_counts_one_miss_per_window_of_its_advertising_interval(tmp_path):
    """Three sensors advertising at 10 Hz: the window is estimated as 0.1 s; sensor 2 silent from 1 s
    to 2 s counts its 10 windows as misses, and the others' states between their packets are unknown."""
    from rfnoc.packets import read_packets, rows, windows

    lines = ["t,sensor,rss"]
    for k in range(31):
        for j, offset in enumerate((0.0, 0.03, 0.06)):
            if not (j == 2 and 10 <= k < 20):
                lines.append(f"{0.1 * k + offset!r},{'abc'[j]},-60")
    (tmp_path / "p.csv").write_text("\n".join(lines) + "\n")
    p = read_packets(tmp_path / "p.csv", ["a", "b", "c"])
    W = windows(p, 3, None)
    np.testing.assert_allclose(W, 0.1)
    r = rows(p, 3, W)
    missed = ~(r.heard | r.unknown)
    assert missed[:, 2].sum() == 10 and missed[:, :2].sum() == 0
    np.testing.assert_allclose(r.t[missed[:, 2]], 0.06 + 0.1 * np.arange(10, 20), atol=1e-9)
    assert r.heard.sum() == 31 * 3 - 10 and r.unknown[r.heard[:, 0], 1:].all()


def test_misses_follow_each_sensors_own_clock_when_its_advertising_wanders(tmp_path):
    """BLE adds a random 0-10 ms to every advertising interval, so a sensor's phase wanders (by some 70 ms
    over a minute at 10 Hz): its misses are the packets it lost, counted between its own packets (a
    fixed grid of windows drifts out of phase and counts misses where nothing was lost)."""
    from rfnoc.packets import read_packets, rows, windows

    rng = np.random.default_rng(4)
    sent = [np.cumsum(0.1 + rng.uniform(0, 0.01, 600)) + j * 0.03 for j in range(2)]
    kept = [t[rng.uniform(size=t.size) > (0.0, 0.2)[j]] for j, t in enumerate(sent)]
    lost = [t.size - k.size for t, k in zip(sent, kept, strict=True)]
    packets = sorted((t, j) for j, k in enumerate(kept) for t in k.tolist())
    lines = ["t,sensor,rss"] + [f"{t!r},{'ab'[j]},-60" for t, j in packets]
    (tmp_path / "p.csv").write_text("\n".join(lines) + "\n")
    p = read_packets(tmp_path / "p.csv", ["a", "b"])
    W = windows(p, 2, None)
    np.testing.assert_allclose(W, 0.105, atol=0.003)  # the interval with its mean delay
    r = rows(p, 2, W)
    missed = ~(r.heard | r.unknown)
    assert missed[:, 0].sum() == 0 and lost[0] == 0
    lost_b = np.setdiff1d(sent[1], kept[1])  # sensor b's lost packets within the recording (a's first to last)
    assert abs(int(missed[:, 1].sum()) - int(np.sum((lost_b >= r.t[0]) & (lost_b <= r.t[-1])))) <= 1


@pytest.mark.parametrize(
    ("text", "changes", "expected"),
    [
        ("t,sensor,rss\n0,0,-50\n0.1,0,-50\n", {"estimator.motion": "inputs"}, "has no inputs"),
        ("t,sensor,rss\n0,0,-50\n0.1,zz,-50\n", {}, ":3: sensor 'zz' is none of the scenario's"),
        ("t,sensor,rss\n0.2,0,-50\n0.1,0,-50\n", {}, ":3: t = 0.1 s comes before 0.2 s"),
        ("t,sensor,rss,x\n0,0,-50,1\n0.1,0,-50,1\n", {}, "needs x and y"),
        ("t,sensor,rss\n0,0,-50\n0.1,1,-50\n", {}, "give estimator.miss_window"),
    ],
)
def test_a_bad_packet_recording_is_one_clear_error(text, changes, expected, tmp_path):
    sc = rfnoc.load(CONFIGS / "radio.yaml", {**TAG, **changes} if "estimator.motion" not in changes else
                    {"estimator.negative_information": False})  # fmt: skip
    (tmp_path / "p.csv").write_text(text)
    with pytest.raises(CsvError, match=expected):
        rfnoc.replay(tmp_path / "p.csv", scenario=sc)


# ---------------------------------------------------------------- a tag at a constant velocity

CV = {**TAG, "estimator.motion": "constant_velocity", "estimator.motion_std": 0.5}


def cv_filter(P0xy):
    """filterpy's Kalman filter on (x, y, vx, vy), the velocity's prior (1 m/s)^2 per axis."""
    from filterpy.kalman import KalmanFilter

    kf = KalmanFilter(dim_x=4, dim_z=1)
    kf.x, kf.P = np.array([-7.0, -3.0, 0.0, 0.0]), np.diag([*P0xy, 1.0, 1.0])
    return kf


def cv_step(dt, q):
    F = np.eye(4)
    F[0, 2] = F[1, 3] = dt
    Q = np.zeros((4, 4))
    for a in range(2):
        Q[a, a], Q[a, a + 2], Q[a + 2, a], Q[a + 2, a + 2] = q * dt**3 / 3, q * dt**2 / 2, q * dt**2 / 2, q * dt
    return F, Q


def test_a_tags_constant_velocity_ekf_is_filterpys_kalman_filter_on_position_and_velocity(tag_run, tmp_path):
    """The EKF with motion constant_velocity: filterpy's Kalman filter on (x, y, vx, vy), F and Q of
    a white acceleration, the readings linearised at the prior; the velocity carried by its regression
    on the position is the joint update's."""
    res, path = tag_run
    sc = res.scenario.override(CV)
    out = rfnoc.replay(path, scenario=sc, out=tmp_path)
    pl, pos = sc.model().sensing.path_loss, sc.model().sensing.positions
    kf, var = cv_filter([1.0, 1.0]), pl.reading_variance()
    for k in range(res.t.size):
        ids = np.flatnonzero(res.heard[k])
        if ids.size:
            d = kf.x[:2] - pos
            d2 = np.sum(d * d, axis=1)
            H = np.zeros((ids.size, 4))
            H[:, :2] = (pl.slope(d2)[:, None] * d)[ids]
            kf.dim_z = ids.size
            kf.update(res.readings[k, ids] - pl.mean(d2)[ids] + H @ kf.x, R=var * np.eye(ids.size), H=H)
        np.testing.assert_allclose(out.estimate[k, :2], kf.x[:2], rtol=0, atol=1e-9)
        np.testing.assert_allclose(out.covariance[k, :2, :2], kf.P[:2, :2], rtol=1e-9, atol=1e-12)
        if k < res.t.size - 1:
            F, Q = cv_step(res.t[k + 1] - res.t[k], 0.25)
            kf.predict(F=F, Q=Q)
    assert read_run(out.path).nees_dof == 2


@pytest.mark.parametrize("kind", ["ukf", "pf"])
def test_every_kind_tracks_a_tag_at_a_constant_velocity(kind, tag_run, tmp_path):
    res, path = tag_run
    ekf = rfnoc.replay(path, scenario=res.scenario.override(CV), out=tmp_path / "ekf")
    out = rfnoc.replay(path, {"estimator.kind": kind}, scenario=res.scenario.override(CV), out=tmp_path)
    assert out.status == "ok" and out.metrics["rmse_position"] < 1.3 * ekf.metrics["rmse_position"]
    assert 0.5 < out.metrics["nees_mean"] / 2 < 2.0


def test_the_particle_filters_constant_velocity_spreads_as_the_model_says(tmp_path):
    """Nothing heard for 10 s: P_pp = P0 + T^2 P_vv(0) + q T^3 / 3 per axis (the velocity's prior 1)."""
    sc = rfnoc.load(CONFIGS / "radio.yaml").override({**CV, "estimator.kind": "pf", "estimator.particles": 20000})
    rows = ["t," + ",".join(f"rss_{j}" for j in range(25))] + [f"{0.1 * k!r}" + "," * 25 for k in range(101)]
    (tmp_path / "silent.csv").write_text("\n".join(rows) + "\n")
    out = rfnoc.replay(tmp_path / "silent.csv", scenario=sc, out=tmp_path)
    np.testing.assert_allclose(np.diag(out.covariance[-1, :2, :2]), 1.0 + 100.0 + 0.25 * 1000 / 3, rtol=0.05)


def test_the_constant_velocity_bound_is_the_kalman_covariance_with_the_readings_information(tag_run):
    from filterpy.kalman import KalmanFilter

    from rfnoc.core import pcrb

    res, _ = tag_run
    m = res.scenario.model()
    pl, pos = m.sensing.path_loss, m.sensing.positions
    dt = np.diff(res.t)
    P0 = np.diag([1.0, 1.0, 1.0, 1.0])
    B = pcrb.constant_velocity(m, res.truth[:, :2], dt, P0, 0.5)
    kf = KalmanFilter(dim_x=4, dim_z=pos.shape[0])
    kf.P = P0.copy()
    for k in range(res.t.size):
        d = res.truth[k, :2] - pos
        d2 = np.sum(d * d, axis=1)
        H = np.zeros((pos.shape[0], 4))
        H[:, :2] = pl.slope(d2)[:, None] * d
        kf.update(np.zeros(pos.shape[0]), R=np.diag(pl.reading_variance() / np.maximum(pl.detection_probability(d2),
                                                                                        1e-300)), H=H)  # fmt: skip
        np.testing.assert_allclose(B[k], kf.P, rtol=1e-7, atol=1e-12)
        if k < dt.size:
            F, Q = cv_step(dt[k], 0.25)
            kf.predict(F=F, Q=Q)


@pytest.mark.parametrize("kind", ["ekf", "ukf", "pf"])
def test_a_tag_at_a_constant_velocity_is_extrapolated_through_a_silence(kind, tmp_path):
    """A tag walking along x at 0.5 m/s, heard for 20 s and then not at all for 5 s: the velocity each
    estimator learnt carries its estimate the 2.5 m on (a random walk would stay where it was; a particle
    filter whose velocities were not resampled with their particles ends 2.8 m off)."""
    line = {"estimator.initial_estimate": [-5.0, 0.0], "estimator.motion_std": 0.05, "estimator.kind": kind}
    sc = rfnoc.load(CONFIGS / "radio.yaml").override({**CV, **line})
    pl, pos = sc.model().sensing.path_loss, sc.model().sensing.positions
    t = np.arange(251) * 0.1
    xy = np.column_stack([-5.0 + 0.5 * t, np.zeros_like(t)])
    z = pl.mean(np.sum((xy[:, None] - pos) ** 2, -1)) + pl.shadowing_std * np.random.default_rng(0).standard_normal(
        (t.size, 25)
    )
    heard = (z >= pl.sensitivity) & (t[:, None] < 20.0)
    lines = ["t," + ",".join(f"rss_{j}" for j in range(25)) + ",x,y"]
    for k in range(t.size):
        cells = [repr(float(v)) if h else "" for v, h in zip(z[k], heard[k], strict=True)]
        lines.append(",".join([repr(float(t[k])), *cells, repr(float(xy[k, 0])), "0.0"]))
    (tmp_path / "line.csv").write_text("\n".join(lines) + "\n")
    out = rfnoc.replay(tmp_path / "line.csv", scenario=sc, out=tmp_path)
    assert np.hypot(*(out.estimate[200, :2] - xy[200])) < 0.4
    assert np.hypot(*(out.estimate[-1, :2] - xy[-1])) < 1.0
    walk = rfnoc.replay(tmp_path / "line.csv", {"estimator.motion": "random_walk"}, scenario=sc, out=tmp_path / "w")
    assert np.hypot(*(walk.estimate[-1, :2] - xy[-1])) > 2.0
