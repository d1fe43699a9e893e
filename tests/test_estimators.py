"""The estimators and the instruments around them, tested on their mathematics: the UKF against the
Kalman filter on a linear measurement, the particle filter converging to it, the heard-set likelihood
summing to one, the PCRB against the Kalman covariance, the NIS against its definition, the chi-square
bands against scipy.stats, and the replay of a logged run."""

import itertools
import math

import numpy as np
import pytest
import scipy.integrate
from filterpy.kalman import KalmanFilter
from scipy.stats import chi2, norm, truncnorm

from rfnoc.core import consistency, pcrb
from rfnoc.core.kinematics import Robot, arc
from rfnoc.core.model import Estimator
from rfnoc.core.sensing import Detection, detection_probability
from rfnoc.engine import _kernel, simulate
from rfnoc.scenario import override

K = _kernel()  # numba told where its cache is, before the estimators' modules are imported
from rfnoc.engine import detection, quartic  # noqa: E402
from rfnoc.engine.estimators import ekf, gaussian, pf, ukf  # noqa: E402


def particles(n: int) -> tuple[bool, int, float, float]:
    """The estimator settings ``est`` of n particles, without negative information, resampling or roughening."""
    return False, n, 0.0, 0.0


RNG = np.random.default_rng(11)
A = RNG.normal(size=(3, 3))
P0 = A @ A.T + 0.5 * np.eye(3)
X0 = np.array([1.0, -2.0, 0.3])


def belief(x=X0, P=P0):
    return np.array([*x, P[0, 0], P[0, 1], P[0, 2], P[1, 1], P[1, 2], P[2, 2]])


def covariance(b):
    P = np.empty((3, 3))
    for e, (i, j) in enumerate(((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))):
        P[i, j] = P[j, i] = b[3 + e]
    return P


def kalman(x, P, H, z, var):
    """filterpy's Kalman update: the oracle."""
    kf = KalmanFilter(dim_x=3, dim_z=H.shape[0])
    kf.x, kf.P, kf.H, kf.R = x.copy(), P.copy(), H, var * np.eye(H.shape[0])
    kf.update(z)
    return kf.x, kf.P


def test_the_ukf_equals_the_kalman_filter_on_a_linear_measurement():
    H = np.array([[1.0, 0.5, 0.0], [-0.3, 2.0, 0.0], [0.2, 0.0, 1.5]])  # heading too: the transform is exact
    c, z, var = np.array([0.1, -0.2, 0.4]), np.array([0.7, -3.1, 1.0]), 0.09
    b = belief()
    X = np.empty((7, 3))
    assert ukf.sigma_points(b, X)
    nis = ukf.correct(b, X, X @ H.T + c, z, 3, var)
    x, P = kalman(X0, P0, H, z - c, var)
    np.testing.assert_allclose(b[:3], x, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(covariance(b), P, rtol=1e-12, atol=1e-12)
    nu, S = z - c - H @ X0, H @ P0 @ H.T + var * np.eye(3)
    assert nis == pytest.approx(nu @ np.linalg.solve(S, nu), rel=1e-12)


def test_the_sigma_points_carry_the_mean_and_covariance():
    X = np.empty((7, 3))
    assert ukf.sigma_points(belief(), X)
    wm, wc = np.array(ukf.W_MEAN), np.array(ukf.W_COV)
    np.testing.assert_allclose(wm @ X, X0, atol=1e-14)
    d = X - X0
    np.testing.assert_allclose((wc[:, None] * d).T @ d, P0, rtol=1e-12)


def test_the_ekf_nis_is_the_innovation_quadratic_form():
    sx, sy = np.array([0.0, 3.0, 1.0]), np.array([0.0, -1.0, -4.0])
    ids = np.array([0, 1, 2])
    range2, k, var = 16.0, 1.0 / 256.0, 0.04
    b = belief(np.array([1.0, -1.5, 0.3]), P0 * 0.1)
    z = np.array([0.5, 0.4, 0.3])
    H = np.zeros((3, 3))
    pred = np.empty(3)
    for a in range(3):
        dx, dy = b[0] - sx[a], b[1] - sy[a]
        d2 = dx * dx + dy * dy
        pred[a] = k * (d2 - range2) ** 2
        H[a, :2] = 4 * k * (d2 - range2) * np.array([dx, dy])
    S = H @ covariance(b) @ H.T + var * np.eye(3)
    nu = z - pred
    x_ref, P_ref = kalman(b[:3].copy(), covariance(b), H, z - pred + H @ b[:3], var)
    f = quartic.Field(sx, sy, math.sqrt(range2), range2, k, detection.HARD, 0.0, 0.0)
    prior = b.copy()
    assert ekf.readings_update(b, f, z, ids, 3, 0.0, var, False) == pytest.approx(nu @ np.linalg.solve(S, nu))
    assert np.array_equal(b, prior)  # the NIS alone: the belief untouched
    nis = ekf.readings_update(b, f, z, ids, 3, 0.0, var, True)
    assert nis == pytest.approx(nu @ np.linalg.solve(S, nu), rel=1e-10)
    np.testing.assert_allclose(b[:3], x_ref, rtol=1e-12)
    np.testing.assert_allclose(covariance(b), P_ref, rtol=1e-10, atol=1e-14)
    assert math.isnan(ekf.readings_update(belief(), f, z, ids, 0, 0.0, var, True))


def test_the_particle_filter_converges_to_the_kalman_filter_on_a_linear_gaussian_update():
    """Particles from N(x, P), weighted by a linear Gaussian likelihood (the readings' factor of
    pf.update, written out here), have the Kalman posterior's mean and covariance as n grows."""
    H, z, var = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]), np.array([1.8, -2.9]), 0.5
    x_ref, P_ref = kalman(X0, P0 * 0.1, H, z, var)
    errs = []
    for n in (1_000, 100_000):
        b = np.empty(pf.size(particles(n)))
        pf.init(b, X0, P0 * 0.1, np.array(K.random.state_of(np.random.SeedSequence(n)), dtype=np.uint64), particles(n))
        px = np.stack([b[:n], b[n : 2 * n], b[2 * n : 3 * n]], axis=1)
        w = np.exp(-0.5 * np.sum((z - px @ H.T) ** 2, axis=1) / var)
        b[3 * n : 4 * n] = w / w.sum()
        m = np.empty(9)
        pf.summary(b, m)
        errs.append((np.abs(m[:3] - x_ref).max(), np.abs(covariance(m) - P_ref).max()))
    assert errs[1][0] < 0.01 and errs[1][1] < 0.01  # ~1/sqrt(n) = 0.003
    assert errs[1][0] < errs[0][0] and errs[1][1] < errs[0][1]


def test_the_particle_filter_update_weights_by_the_readings_likelihood():
    n, sx, sy = 20_000, np.array([0.0]), np.array([0.0])
    f = quartic.Field(sx, sy, 4.0, 16.0, 1 / 256, detection.HARD, 0.0, 0.0)
    b = np.empty(pf.size(particles(n)))
    st = np.array(K.random.state_of(np.random.SeedSequence(3)), dtype=np.uint64)
    pf.init(b, np.array([1.0, 1.0, 0.0]), np.diag([0.3, 0.3, 0.01]), st, particles(n))
    px, py = b[:n].copy(), b[n : 2 * n].copy()
    z = np.array([0.6])
    nis, ess = pf.update(b, st, f, z, np.array([True]), np.array([0]), 1, 0.0, 0.04, particles(n))
    d2 = px * px + py * py
    h = np.where(d2 <= 16, (d2 - 16) ** 2 / 256, 0.0)
    w = np.exp(-0.5 * (0.6 - h) ** 2 / 0.04)
    w /= w.sum()
    np.testing.assert_allclose(b[3 * n : 4 * n], w, rtol=1e-9)
    assert ess == pytest.approx(1 / np.sum(w * w), rel=1e-9)
    S = np.mean(h * h) - np.mean(h) ** 2 + 0.04
    assert nis == pytest.approx((0.6 - h.mean()) ** 2 / S, rel=1e-9)


def test_the_particle_filter_moves_its_particles_on_the_exact_arc():
    """predict without wheel noise is kinematics.arc (numpy) to an ulp on every particle: near +-pi,
    where the heading wraps, and on turns too sharp for the sinc series (there motion.arc: to the bit)."""
    n = 4_000
    rng = np.random.default_rng(5)
    b = np.empty(pf.size(particles(n)))
    b[: 2 * n] = rng.uniform(-8, 8, 2 * n)
    b[2 * n : 3 * n] = np.concatenate([rng.uniform(-math.pi, math.pi, n - 4), [-math.pi, math.pi - 1e-12, 3.0, -3.1]])
    x, y, th = b[:n].copy(), b[n : 2 * n].copy(), b[2 * n : 3 * n].copy()
    robot = Robot(0.0825, 0.3, (100.0, 100.0))
    st = np.array(K.random.state_of(np.random.SeedSequence(1)), dtype=np.uint64)
    for uR, uL in ((3.0, 2.0), (-4.0, 4.5), (60.0, -20.0)):  # |w dt / 2|: 0.014, 0.12, 1.1 (sharp)
        pf.predict(b, st, 0.0825, 0.3, uR, uL, 0.1, 0, 0.0, 0.0, 0.0, particles(n))
        want = arc(robot, x, y, th, np.full(n, uR), np.full(n, uL), 0.1)
        for got, ref in zip((b[:n], b[n : 2 * n], b[2 * n : 3 * n]), want, strict=True):
            assert np.all(np.abs(got - ref) <= np.spacing(np.maximum(np.abs(ref), 8.0)))
            assert uR != 60.0 or np.array_equal(got, ref)
        assert np.all((-math.pi <= b[2 * n : 3 * n]) & (b[2 * n : 3 * n] < math.pi))
        x, y, th = b[:n].copy(), b[n : 2 * n].copy(), b[2 * n : 3 * n].copy()


def test_the_particle_filter_summary_is_the_weighted_mean_and_covariance():
    """summary against numpy's weighted mean and covariance, a cloud straddling the heading's wrap."""
    n = 3_000
    rng = np.random.default_rng(8)
    pose = rng.multivariate_normal([2.0, -1.0, math.pi - 0.05], np.diag([0.5, 0.2, 0.01]), n)
    w = rng.uniform(0.1, 1.0, n)
    b = np.empty(pf.size(particles(n)))
    b[: 3 * n] = np.concatenate([pose[:, 0], pose[:, 1], np.mod(pose[:, 2] + math.pi, 2 * math.pi) - math.pi])
    b[3 * n : 4 * n] = w / w.sum()
    m = np.empty(9)
    pf.summary(b, m)
    mean = np.average(pose, axis=0, weights=w)
    assert m[0] == pytest.approx(mean[0], abs=1e-13) and m[1] == pytest.approx(mean[1], abs=1e-13)
    assert m[2] == pytest.approx(mean[2], abs=1e-13)  # (a fifth of the headings wrapped to -pi + ...)
    assert np.mean(b[2 * n : 3 * n] < 0) > 0.2
    np.testing.assert_allclose(covariance(m), np.cov(pose.T, aweights=w, bias=True), rtol=1e-11, atol=1e-15)


@pytest.mark.parametrize("det", [Detection(), Detection("logistic", 0.3, 0.1), Detection("hard", 0.0, 0.2)])
def test_the_heard_set_likelihood_sums_to_one(det):
    """Over every heard / not-heard pattern of three sensors, and over the heard ones' readings, the
    likelihood of the PF (P_d(d) N(z; rho, var) if heard, 1 - P_d(d) if not) integrates to one."""
    sx, sy, p = np.array([0.0, 3.0, 1.0]), np.array([0.0, -1.0, 4.5]), (1.2, 0.4)
    kind = detection.HARD if det.kind == "hard" else detection.LOGISTIC
    d2 = (p[0] - sx) ** 2 + (p[1] - sy) ** 2
    probs = [detection.probability(kind, float(d), 4.0, 16.0, det.width, det.miss) for d in d2]
    np.testing.assert_allclose(probs, detection_probability(det, d2, 4.0), rtol=1e-15)
    var, total = 0.04, 0.0
    for pattern in itertools.product((False, True), repeat=3):
        term = 1.0
        for j, heard in enumerate(pattern):
            if heard:
                rho = (d2[j] - 16) ** 2 / 256 if d2[j] <= 16 else 0.0
                mass = scipy.integrate.quad(norm.pdf, -np.inf, np.inf, args=(rho, math.sqrt(var)))[0]
                term *= probs[j] * mass
            else:
                term *= 1.0 - probs[j]
        total += term
    assert total == pytest.approx(1.0, abs=1e-12)
    # and the filter's log factors are those probabilities, floored
    for q in (0.0, 0.3, 1.0):
        assert math.exp(detection.log_heard(q)) == pytest.approx(max(q, detection.FLOOR), rel=1e-12)
        assert math.exp(detection.log_not_heard(q)) == pytest.approx(max(1 - q, detection.FLOOR), rel=1e-12)


@pytest.mark.parametrize("mu, s2, sign", [(3.0, 0.5, 1.0), (4.5, 0.2, -1.0), (4.0, 1.0, 1.0)])
def test_the_hard_edge_moments_are_those_of_the_truncated_gaussian(mu, s2, sign):
    m, v = gaussian.probit_moments(mu, s2, 4.0, 0.0, sign, 0.0)
    sd = math.sqrt(s2)
    a, b = ((4.0 - mu) / sd, np.inf) if sign > 0 else (-np.inf, (4.0 - mu) / sd)
    ref = truncnorm(a, b, loc=mu, scale=sd)
    assert m == pytest.approx(ref.mean(), rel=1e-10) and v == pytest.approx(ref.var(), rel=1e-8)


@pytest.mark.parametrize("sign, miss", [(1.0, 0.0), (-1.0, 0.0), (1.0, 0.2)])
def test_the_soft_edge_moments_match_numerical_integration(sign, miss):
    mu, s2, e = 3.6, 0.3, 0.5

    def lik(d):
        return miss + (1 - miss) * norm.cdf((d - 4.0) / e) if sign > 0 else norm.cdf((4.0 - d) / e)

    def moment(k):
        return scipy.integrate.quad(lambda d: d**k * norm.pdf(d, mu, math.sqrt(s2)) * lik(d), -20, 30)[0]

    Z = moment(0)
    m, v = gaussian.probit_moments(mu, s2, 4.0, e, sign, miss)
    assert m == pytest.approx(moment(1) / Z, rel=1e-9)
    assert v == pytest.approx(moment(2) / Z - (moment(1) / Z) ** 2, rel=1e-7)


def test_the_pcrb_equals_the_kalman_covariance_on_a_linear_gaussian_model():
    F = np.array([[1.0, 0.0, 0.3], [0.0, 1.0, -0.2], [0.0, 0.0, 1.0]])
    B = np.array([[0.1, 0.05], [0.02, 0.1], [0.3, -0.3]])
    Q = 0.01 * B @ B.T  # rank 2: the form without Q^-1
    H = np.array([[1.0, 0.2, 0.0], [0.0, 1.0, 0.0]])
    var, N = 0.25, 40
    Jz = np.broadcast_to(H.T @ H / var, (N + 1, 3, 3))
    got = pcrb.bound(P0, np.broadcast_to(F, (N, 3, 3)), np.broadcast_to(Q, (N, 3, 3)), Jz)
    kf = KalmanFilter(dim_x=3, dim_z=2)
    kf.P, kf.F, kf.Q, kf.H, kf.R = P0.copy(), F, Q, H, var * np.eye(2)
    kf.update(np.zeros(2))
    np.testing.assert_allclose(got[0], kf.P, rtol=1e-10)
    for k in range(1, N + 1):
        kf.predict()
        kf.update(np.zeros(2))
        np.testing.assert_allclose(got[k], kf.P, rtol=1e-9, atol=1e-14)


def test_the_readings_information_is_the_sum_of_gradient_outer_products(paper_prepared):
    p = paper_prepared
    pose = np.array([[-5.0, -1.0, 0.2]])
    J = pcrb.readings_information(p.model, pose)[0]
    s = p.model.sensing.positions
    want = np.zeros((2, 2))
    for sj in s:
        d = pose[0, :2] - sj
        d2 = d @ d
        if d2 <= 16:
            g = 4 / 256 * (d2 - 16) * d
            want += np.outer(g, g) / 0.04
    np.testing.assert_allclose(J[:2, :2], want, rtol=1e-12)
    assert not J[2].any() and not J[:, 2].any()


def test_the_engine_records_the_readings_information_at_the_truth(paper_prepared):
    p = paper_prepared
    out = simulate(p.model, p.plan, p.start, [np.random.SeedSequence(4)], record=True)
    J = pcrb.readings_information(p.model, out.trace.truth[0])
    assert out.errors.information is not None
    np.testing.assert_allclose(out.errors.information[:, 0].T, J[:, [0, 0, 1], [0, 1, 1]], rtol=1e-10, atol=1e-12)


def test_chi_square_bands_and_in_band_shares_against_scipy():
    lo, hi = consistency.band(np.array([1, 3, 7]))
    np.testing.assert_allclose(lo, chi2.ppf(0.025, [1, 3, 7]), rtol=1e-14)
    np.testing.assert_allclose(hi, chi2.ppf(0.975, [1, 3, 7]), rtol=1e-14)
    alo, ahi = consistency.averaged_band(3, 50)
    assert alo == pytest.approx(chi2.ppf(0.025, 150) / 50) and ahi == pytest.approx(chi2.ppf(0.975, 150) / 50)
    assert np.isnan(consistency.band(0)[0])
    many = np.arange(0.0, 700.0)  # the table path, and a summed dof of many runs
    np.testing.assert_allclose(consistency.band(many)[1][1:], chi2.ppf(0.975, many[1:]), rtol=1e-13)
    np.testing.assert_allclose(consistency.band(np.full(100, 3e4))[0], chi2.ppf(0.025, 3e4), rtol=1e-13)
    # a chi-square(3) sample lies in its band 95 % of the time
    x = chi2.rvs(3, size=(1, 200_000), random_state=1)
    assert consistency.nees_in_band(x)[0] == pytest.approx(0.95, abs=0.003)
    dof = np.random.default_rng(2).integers(0, 5, size=(1, 200_000))
    nis = np.where(dof > 0, chi2.rvs(np.maximum(dof, 1), random_state=3), np.nan)
    assert consistency.nis_in_band(nis, dof)[0] == pytest.approx(0.95, abs=0.003)
    assert consistency.nis_per_dof(nis, dof)[0] == pytest.approx(1.0, abs=0.01)


@pytest.mark.parametrize("kind", ["ekf", "ukf", "pf"])
def test_every_estimator_tracks_the_paper_scenario_and_is_reproducible(paper_prepared, kind):
    p = paper_prepared
    est = Estimator(kind, negative_information=True, particles=300)
    seeds = [np.random.SeedSequence([1, r]) for r in range(3)]
    a = simulate(p.model, p.plan, p.start, seeds, estimator=est)
    b = simulate(p.model, p.plan, p.start, seeds[1:2], estimator=est)
    assert a.status == ["ok"] * 3
    assert np.sqrt(a.errors.est_position_sq[:, 100:].mean()) < 0.3
    np.testing.assert_array_equal(a.errors.est_position_sq[1], b.errors.est_position_sq[0])  # alone = in a batch
    heard = a.errors.heard > 0
    assert np.isfinite(a.errors.nis[heard]).all() and np.isnan(a.errors.nis[~heard]).all()
    assert np.isfinite(a.errors.ess).all() == (kind == "pf")


def test_sampled_initial_truth_is_drawn_from_the_initial_belief(paper, paper_prepared):
    from rfnoc.experiment import prepare

    p = prepare(override(paper, {"estimator.sample_initial_truth": True}))
    seeds = [np.random.SeedSequence([7, r]) for r in range(400)]
    out = simulate(p.model, p.plan, p.start, seeds[:1], record=True)
    from rfnoc.engine import true_start

    starts = np.array([true_start(np.asarray(p.start.estimate, float), np.asarray(p.start.covariance, float), s)
                       for s in seeds])  # fmt: skip
    np.testing.assert_array_equal(out.trace.truth[0, 0], starts[0])
    e = starts - np.asarray(p.start.estimate)
    nees = np.einsum("ri,ij,rj->r", e, np.linalg.inv(p.start.covariance), e)
    assert nees.mean() == pytest.approx(3.0, abs=0.5)  # chi-square(3): mean 3, sd of the mean 0.12


def test_detection_is_drawn_from_its_probability(paper):
    from rfnoc.experiment import prepare

    p = prepare(override(paper, {"sensing.detection.miss": 0.3}))
    q = prepare(paper)
    seeds = [np.random.SeedSequence([2, r]) for r in range(40)]
    missed = simulate(p.model, p.plan, p.start, seeds).errors.heard.mean()
    full = simulate(q.model, q.plan, q.start, seeds).errors.heard.mean()
    assert missed / full == pytest.approx(0.7, abs=0.05)


def test_replaying_a_run_with_its_own_estimator_gives_its_logged_estimate(paper_prepared, tmp_path):
    from rfnoc.experiment import run
    from rfnoc.log import read_run
    from rfnoc.replays import replay

    logged = run(paper_prepared, 3, tmp_path, viz=False)
    again = replay(logged.path, {})
    a, b = read_run(logged.path), read_run(again.path)
    np.testing.assert_array_equal(a.estimate, b.estimate)
    np.testing.assert_array_equal(a.covariance, b.covariance)
    np.testing.assert_array_equal(a.nis, b.nis)
    assert again.metrics == pytest.approx(logged.metrics, nan_ok=True)
    other = replay(logged.path, {"estimator.kind": "pf", "estimator.particles": 200})
    c = read_run(other.path)
    np.testing.assert_array_equal(c.truth, a.truth)
    assert c.metadata["rfnoc.scenario"]["replay_of"] == logged.path.name
    assert not np.array_equal(c.estimate, a.estimate) and np.isfinite(c.ess).all()


def test_the_estimator_splits_batches_and_the_per_run_fields_do_not(paper):
    from rfnoc.sweeps import Axis, SweepDefinition, expand

    axes = (Axis("estimator.kind", ("ekf", "pf")), Axis("sensing.range", (2.0, 3.0)),
            Axis("estimator.negative_information", (False, True)))  # fmt: skip
    points = expand(SweepDefinition(paper.model_dump(mode="json"), axes, 1, 0))
    keys = {(dict(p.coords)["estimator.kind"], dict(p.coords)["estimator.negative_information"]): set()
            for p in points}  # fmt: skip
    for p in points:
        c = dict(p.coords)
        keys[c["estimator.kind"], c["estimator.negative_information"]].add(p.batch_key)
    assert all(len(k) == 1 for k in keys.values())  # the two ranges share a batch
    assert len(set().union(*keys.values())) == 4  # each estimator setting has its own


@pytest.mark.parametrize("miss", [0.0, 0.25])
def test_the_particle_weights_carry_the_heard_set_likelihood(miss):
    """Hard detection: P_d = 1 - miss within range, 0 beyond; weights times P_d (heard) or 1 - P_d
    (not heard) for every sensor, floored, times the readings' likelihood of the heard ones."""
    n = 5_000
    sx, sy = np.array([0.0, 3.0, -2.5, 30.0]), np.array([0.0, 1.0, 2.0, 30.0])
    f = quartic.Field(sx, sy, 2.0, 4.0, 1 / 16, detection.HARD, 0.0, miss)
    b = np.empty(pf.size(particles(n)))
    st = np.array(K.random.state_of(np.random.SeedSequence(5)), dtype=np.uint64)
    pf.init(b, np.array([0.5, 0.8, 0.0]), np.diag([2.0, 2.0, 0.01]), st, particles(n))
    px, py = b[:n].copy(), b[n : 2 * n].copy()
    heard = np.array([True, False, False, False])
    z = np.array([0.3, 0.0, 0.0, 0.0])
    pf.update(b, st, f, z, heard, np.array([0, 1, 2, 3]), 1, 0.0, 0.04, (True, n, 0.0, 0.0))
    d2 = (px[:, None] - sx) ** 2 + (py[:, None] - sy) ** 2
    pd = np.where(d2 <= 4.0, 1.0 - miss, 0.0)
    factor = np.where(heard, np.maximum(pd, detection.FLOOR), np.maximum(1 - pd, detection.FLOOR)).prod(axis=1)
    rho = np.where(d2[:, 0] <= 4.0, (d2[:, 0] - 4.0) ** 2 / 16, 0.0)
    w = factor * np.exp(-0.5 * (0.3 - rho) ** 2 / 0.04)
    np.testing.assert_allclose(b[3 * n : 4 * n], w / w.sum(), rtol=1e-9, atol=1e-300)


@pytest.mark.parametrize(
    "changes, field, message",
    [
        ({"sensing.detection": {"model": "logistic"}}, "sensing.detection", "logistic detection needs 'width'"),
        ({"sensing.detection": {"model": "hard", "width": 0.3}}, "sensing.detection", "hard detection takes no"),
        ({"sensing.detection": {"model": "hard", "miss": 1.0}}, "sensing.detection.miss", "less than 1"),
        ({"estimator.kind": "kalman"}, "estimator.kind", "'ekf', 'ukf', 'pf' or 'dead_reckoning'"),
        ({"estimator.particles": 5}, "estimator.particles", "greater than or equal to 10"),
        ({"estimator.resample_threshold": 0.0}, "estimator.resample_threshold", "greater than 0"),
    ],
)
def test_bad_estimator_and_detection_settings_name_the_field(paper, changes, field, message):
    from rfnoc.errors import ScenarioError

    data = paper.model_dump(mode="json")
    for path, value in changes.items():
        node = data
        *parents, leaf = path.split(".")
        for key in parents:
            node = node[key]
        node[leaf] = value
    from rfnoc.scenario import validate_data

    with pytest.raises(ScenarioError) as e:
        validate_data(data, "s.yaml")
    assert e.value.field == field and message in e.value.message, str(e.value)


def test_per_step_statistics_skip_a_chunk_file_superseded_after_a_resume(tmp_path):
    import os

    from rfnoc import steps

    one = {"runs": np.ones(3), "pos_sq": np.full(3, 4.0)}
    steps.write(tmp_path / "steps" / "old.npz", ["p-r0", "p-r1"], {"p": {**one, "runs": np.full(3, 2.0)}})
    os.utime(tmp_path / "steps" / "old.npz", ns=(1, 1))  # older
    steps.write(tmp_path / "steps" / "new.npz", ["p-r0", "p-r1"], {"p": {"runs": np.full(3, 2.0),
                                                                         "pos_sq": np.full(3, 8.0)}})  # fmt: skip
    steps.write(tmp_path / "steps" / "other.npz", ["p-r2"], {"p": one})
    got = steps.read(tmp_path)["p"]
    assert got.runs == 3
    np.testing.assert_allclose(got.rmse(), np.sqrt(12.0 / 3))  # the old file's 8 is left out
    assert not list((tmp_path / "steps").glob("*.tmp"))


def test_rfnoc_replay_writes_a_log_and_refuses_what_it_cannot_do(paper_prepared, tmp_path):
    from typer.testing import CliRunner

    from rfnoc.cli import app
    from rfnoc.experiment import run

    logged = run(paper_prepared, 2, tmp_path, viz=False)
    runner = CliRunner()
    res = runner.invoke(app, ["replay", str(logged.path), "--set", "estimator.kind=ukf", "--out", str(tmp_path / "r")])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "r" / "paper-seed2-ukf.mcap").exists() and "nis_mean" in res.stdout
    again = runner.invoke(
        app, ["replay", str(logged.path), "--set", "estimator.kind=ukf", "--out", str(tmp_path / "r")]
    )
    assert again.exit_code == 2 and "--force" in again.stderr
    missing = runner.invoke(app, ["replay", str(tmp_path / "none.mcap")])
    assert missing.exit_code == 2 and "no such file" in missing.stderr
    grid = runner.invoke(app, ["replay", str(logged.path), "--set", "sensors.grid.count=4"])
    assert grid.exit_code == 2 and "not what was recorded" in grid.stderr and "Traceback" not in grid.output
    bad = runner.invoke(app, ["replay", str(logged.path), "--set", "estimator.kind=kf"])
    assert bad.exit_code == 2 and "estimator.kind" in bad.stderr
