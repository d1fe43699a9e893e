"""Bias states (rfnoc.core.biases): the augmented EKF against filterpy's Kalman filter on the augmented
model, the recursion's autocorrelation, the Rao-Blackwellised particle filter against the augmented
Kalman filter, and the bound with biases against the Kalman covariance."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter

import rfnoc
from rfnoc.core import pcrb
from rfnoc.core.biases import BiasModel, of_truth
from rfnoc.core.kinematics import motion, motion_jacobians
from rfnoc.engine import replay, simulate
from rfnoc.engine.estimators.ekf_biases import NEAR
from rfnoc.experiment import prepare

ROOT = Path(__file__).resolve().parent.parent
RADIO = {"sensing.model": "log_distance", "sensing.rss_at_ref": -40.0, "sensing.exponent": 2.5,
         "sensing.shadowing_std": 3.0, "sensing.sensitivity": -55.0, "time.horizon": 12.0}  # fmt: skip


def scenario(**changes):
    base = rfnoc.load(ROOT / "rfnoc" / "scenarios" / "paper.yaml")
    return base.override({**RADIO, **changes})


def augmented_ekf(sc, log, bias: BiasModel):
    """The augmented EKF written out with filterpy: the pose and every sensor's bias components in one
    KalmanFilter, the readings linearised at the prior mean (z - h(x0) + H x0 = H x + v), the pose
    predicted through the exact arc, the biases by their diagonal transition. Returns the estimates and
    covariances of the pose [N+1, 3], [N+1, 3, 3] and the bias means [N+1, S, C]."""
    model, start = sc.model(), sc.estimator_start()
    pl, pos = model.sensing.path_loss, model.sensing.positions
    S, var = pos.shape[0], np.array(bias.components)
    C = var.size
    n = 3 + S * C
    kf = KalmanFilter(dim_x=n, dim_z=1)
    kf.x = np.zeros(n)
    kf.x[:3] = start.estimate
    kf.P = np.zeros((n, n))
    kf.P[:3, :3] = start.covariance
    kf.P[3:, 3:] = np.diag(np.tile(var, S))
    robot, dt = model.robot, model.dt
    a = model.actuator_noise
    q = float(a.variance(2))
    heard, z, u = log["heard"], log["readings"], log["control"]
    out_x, out_P, out_b = [], [], []
    for k in range(heard.shape[0]):
        ids = np.flatnonzero(heard[k])
        if ids.size:
            x0 = kf.x.copy()
            d = x0[:2] - pos
            d2 = np.sum(d * d, axis=1)
            H = np.zeros((ids.size, n))
            H[:, :2] = (pl.slope(d2)[:, None] * d)[ids]
            for c in range(C):
                H[np.arange(ids.size), 3 + ids * C + c] = 1.0
            h = pl.mean(d2)[ids] + H[:, 3:] @ x0[3:]
            # the second-order terms: the mean's Hessian in the position, 1/2 tr(Hess P) and 1/2 tr((Hess P)^2)
            D2 = d2[ids] + pl.heights[ids] ** 2
            a_ = 10.0 * pl.exponent / np.log(10.0)  # mean = level - a_ ln D: grad -a_ d / D^2
            c = -a_ / D2
            hess = c[:, None, None] * np.eye(2) + (2.0 * a_ / D2**2)[:, None, None] * np.einsum(
                "ki,kj->kij", d[ids], d[ids]
            )
            HP = hess @ kf.P[:2, :2]
            curve = 0.5 * np.trace(HP, axis1=1, axis2=2)
            spread = 0.5 * np.einsum("kij,kji->k", HP, HP)
            # sensors within NEAR position std: the mean's statistical linear regression on the UKF's
            # 7 sigma points instead (row, predicted reading, the variance it leaves)
            near = d2[ids] <= NEAR**2 * np.trace(kf.P[:2, :2])
            if near.any():
                L = np.linalg.cholesky(kf.P[:3, :3]) * np.sqrt(3.0)
                X = np.vstack([x0[:3], x0[:3] + L.T, x0[:3] - L.T])
                wm, wc = np.r_[0.0, np.full(6, 1 / 6)], np.r_[2.0, np.full(6, 1 / 6)]
                for i in np.flatnonzero(near):
                    Z = np.array([pl.mean(np.sum((xi[:2] - pos) ** 2, axis=1))[ids[i]] for xi in X])
                    zhat = wm @ Z
                    cross = (wc * (Z - zhat)) @ (X - x0[:3])
                    H[i, :3] = np.linalg.solve(kf.P[:3, :3], cross)
                    h[i] = zhat + H[i, 3:] @ x0[3:]
                    curve[i] = 0.0
                    spread[i] = max(wc @ (Z - zhat) ** 2 - H[i, :3] @ cross, 0.0)
            kf.dim_z = ids.size
            kf.update(z[k, ids] - h - curve + H @ x0, R=np.diag(bias.white_var + spread), H=H)
        out_x.append(kf.x[:3].copy())
        out_P.append(kf.P[:3, :3].copy())
        out_b.append(kf.x[3:].reshape(S, C).copy())
        if k == u.shape[0]:
            break
        w = u[k] + a.mean
        A, B = motion_jacobians(robot, kf.x[:3], w, dt)
        path = abs(0.5 * robot.wheel_radius * (w[0] + w[1])) * dt
        rho, noise = bias.transition(path)
        F, Q = np.eye(n), np.zeros((n, n))
        F[:3, :3], Q[:3, :3] = A, q * B @ B.T
        F[3:, 3:], Q[3:, 3:] = np.diag(np.tile(rho, S)), np.diag(np.tile(noise, S))
        pose = motion(robot, kf.x[:3], w, dt)
        kf.predict(F=F, Q=Q)
        kf.x[:3] = pose
    return np.array(out_x), np.array(out_P), np.array(out_b)


def recorded(sc):
    """One closed-loop run of ``sc`` with its trace: what a replay is given."""
    p = prepare(sc)
    o = simulate(p.model, p.plan, p.start, [np.random.SeedSequence([3, 0])], record=True,
                 estimator=sc.estimator_settings())  # fmt: skip
    t = o.trace
    return p, {"truth": t.truth[0], "heard": t.heard[0], "readings": t.readings[0], "control": t.control[0]}


@pytest.mark.parametrize(
    "changes",
    [
        {"sensing.offsets": {"std": 4.0}, "estimator.offsets": "estimate"},  # d_c -> infinity: calibration online
        {"sensing.correlation_distance": 2.0, "estimator.shadowing": "gauss_markov", "estimator.white_fraction": 0.1},
        {
            "sensing.correlation_distance": 2.0,
            "sensing.offsets": {"std": 2.0},
            "sensing.quantization": 1.0,
            "estimator.shadowing": "gauss_markov",
            "estimator.offsets": "estimate",
            "estimator.white_fraction": 0.0,
        },
    ],
    ids=["offsets", "shadowing", "both"],
)
def test_the_augmented_ekf_is_filterpys_kalman_filter_on_the_augmented_model(changes):
    sc = scenario(**changes)
    p, log = recorded(sc)
    est = sc.estimator_settings()
    nom = p.plan.nominal
    _, trace = replay(p.model, p.start, est, np.random.SeedSequence(0), nom.desired, nom.pose, log["truth"],
                      log["heard"], log["readings"], log["control"])  # fmt: skip
    x, P, _ = augmented_ekf(sc, log, est.biases)
    assert log["heard"].sum() > 100
    np.testing.assert_allclose(trace.estimate[0], x, rtol=0, atol=1e-9)
    np.testing.assert_allclose(trace.covariance[0], P, rtol=1e-8, atol=1e-12)


def test_the_bias_recursion_has_the_autocorrelation_exp_minus_path_over_d_c():
    """b <- rho b + sqrt(1 - rho^2) sigma eps over steps of 0.05 m: stationary at sigma^2, and the
    correlation over a lag of L metres exp(-L / d_c) (Gudmundson's), checked over 20,000 chains."""
    m = BiasModel(4.0, 2.0, 0.0, 0.0)
    rng = np.random.default_rng(5)
    rho, noise = m.transition(0.05)
    b = np.empty((60, 20_000))
    b[0] = 2.0 * rng.standard_normal(20_000)
    for k in range(1, 60):
        b[k] = rho[0] * b[k - 1] + np.sqrt(noise[0]) * rng.standard_normal(20_000)
    assert np.var(b[-1]) == pytest.approx(4.0, rel=0.04)
    for lag in (10, 20, 40):  # 0.5, 1 and 2 m
        r = np.corrcoef(b[0], b[lag])[0, 1]
        assert r == pytest.approx(np.exp(-0.05 * lag / 2.0), abs=0.02)
    # the constant offset: rho 1, no process noise
    rho, noise = BiasModel(0.0, 1.0, 9.0, 0.0).transition(3.0)
    assert rho.tolist() == [1.0] and noise.tolist() == [0.0]


def test_the_bound_with_biases_is_the_kalman_covariance_of_the_augmented_linear_model():
    """With every sensor heard (P_d = 1) the bound's recursion is the Kalman filter's covariance on the
    model linearised along the nominal: filterpy's, step by step, from the same F, Q, H, R."""
    sc = scenario(**{"sensing.sensitivity": -120.0, "sensing.correlation_distance": 2.0,
                     "sensing.offsets": {"std": 2.0}, "sensing.quantization": 1.0, "time.horizon": 3.0})  # fmt: skip
    p = prepare(sc)
    model, nom = p.model, p.plan.nominal
    P0 = np.diag([0.3, 0.2, 0.01])
    bound = pcrb.with_biases(model, nom, P0)
    pl, pos = model.sensing.path_loss, model.sensing.positions
    m = of_truth(pl.shadowing_std, pl.correlation_distance, pl.offset_std, pl.quantization)
    S, C = pos.shape[0], 2
    assert pl.detection_probability(np.full(S, 400.0)).min() > 1 - 1e-12
    n = 3 + S * C
    kf = KalmanFilter(dim_x=n, dim_z=S)
    kf.P = np.zeros((n, n))
    kf.P[:3, :3], kf.P[3:, 3:] = P0, np.diag(np.tile(m.components, S))
    a = model.actuator_noise
    F3, B = motion_jacobians(model.robot, nom.pose[:-1], nom.u + a.mean, model.dt)
    for k in range(nom.pose.shape[0]):
        if k > 0:
            rho, noise = m.transition(float(np.hypot(*(nom.pose[k, :2] - nom.pose[k - 1, :2]))))
            F, Q = np.eye(n), np.zeros((n, n))
            F[:3, :3], Q[:3, :3] = F3[k - 1], float(a.variance(2)) * B[k - 1] @ B[k - 1].T
            F[3:, 3:], Q[3:, 3:] = np.diag(np.tile(rho, S)), np.diag(np.tile(noise, S))
            kf.predict(F=F, Q=Q)
        d = nom.pose[k, :2] - pos
        H = np.zeros((S, n))
        H[:, :2] = pl.slope(np.sum(d * d, axis=1))[:, None] * d
        H[np.arange(S), 3 + 2 * np.arange(S)] = H[np.arange(S), 4 + 2 * np.arange(S)] = 1.0
        kf.update(np.zeros(S), R=m.white_var * np.eye(S), H=H)
        np.testing.assert_allclose(bound[k], kf.P[:3, :3], rtol=1e-7, atol=1e-12)


def test_the_bound_with_biases_is_the_readings_only_bound_without_them_and_above_it_with_them():
    """White shadowing and no drawn offsets: no bias states, the information form's bound (a different
    recursion) to 1e-9; correlated shadowing: above it at every step."""
    P0 = np.diag([1.0, 1.0, 0.01])
    p = prepare(scenario())
    along = pcrb.along_nominal(p.model, p.plan.nominal, P0)
    np.testing.assert_allclose(pcrb.with_biases(p.model, p.plan.nominal, P0, BiasModel(0.0, 1.0, 0.0, 9.0)), along,
                               rtol=1e-9, atol=1e-13)  # fmt: skip
    q = prepare(scenario(**{"sensing.correlation_distance": 2.0}))
    biased = pcrb.position_rms(pcrb.with_biases(q.model, q.plan.nominal, P0))
    assert np.all(biased[1:] > pcrb.position_rms(along)[1:])


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"sensing.model": "quartic", "estimator.shadowing": "gauss_markov"}, "need sensing.model: log_distance"),
        ({"estimator.shadowing": "gauss_markov"}, "estimator.correlation_distance"),
        ({"estimator.offsets": "estimate"}, "estimator.offset_std"),
        (
            {"estimator.kind": "dead_reckoning", "estimator.offsets": "estimate", "estimator.offset_std": 2.0},
            "no readings",
        ),
    ],
)
def test_bias_states_the_scenario_cannot_have_are_refused_naming_the_field(changes, message):
    base = rfnoc.load(ROOT / "rfnoc" / "scenarios" / "paper.yaml")
    radio = {k: v for k, v in RADIO.items() if changes.get("sensing.model") != "quartic" or k == "time.horizon"}
    with pytest.raises(rfnoc.ScenarioError, match=message):
        base.override({**radio, **changes})


def test_the_rao_blackwellised_pf_converges_to_the_augmented_kalman_filter_as_particles_grow():
    """One update with three sensors heard, a prior narrow enough (5 cm) that the mean is linear over it
    to 1e-2 of the noise: the particles' weighted pose mean and bias means approach filterpy's Kalman
    posterior on the augmented linearised model, closer with 100,000 particles than with 1,000."""
    from rfnoc.engine import _kernel, _sensing
    from rfnoc.engine import log_distance as radio
    from rfnoc.engine.estimators import pf_biases

    sc = scenario(**{"sensing.offsets": {"std": 2.0}, "estimator.offsets": "estimate", "estimator.kind": "pf"})
    model = sc.model()
    sx, sy, params = _sensing(_kernel(), model)
    f = radio.field(sx, sy, 4.0, 1.0, params)
    bias = sc.estimator_settings().biases
    ids = np.array([6, 7, 11])  # (-4, -4), (0, -4), (-4, 0): 1.5 to 3.2 m from x0
    x0, P0 = np.array([-2.8, -2.9, 0.3]), np.diag([0.05**2, 0.05**2, 0.01])
    pl = model.sensing.path_loss
    d = x0[:2] - model.sensing.positions
    d2 = np.sum(d * d, axis=1)
    z = np.zeros(25)
    z[ids] = pl.mean(d2)[ids] + np.array([1.5, -2.0, 0.7])
    heard = np.zeros(25, dtype=bool)
    heard[ids] = True
    n_b = 3 + ids.size
    kf = KalmanFilter(dim_x=n_b, dim_z=ids.size)
    kf.x, kf.P = np.concatenate([x0, np.zeros(ids.size)]), np.zeros((n_b, n_b))
    kf.P[:3, :3], kf.P[3:, 3:] = P0, bias.offset_var * np.eye(ids.size)
    H = np.zeros((ids.size, n_b))
    H[:, :2], H[:, 3:] = (pl.slope(d2)[:, None] * d)[ids], np.eye(ids.size)
    kf.update(z[ids] - pl.mean(d2)[ids] + H @ kf.x, R=bias.white_var * np.eye(ids.size), H=H)
    errors = []
    for n in (1_000, 100_000):
        est = (False, n, 0.0, 0.0, (25, 25, 0.0, 1.0, bias.offset_var, bias.white_var))
        b = np.empty(pf_biases.size(est))
        st = np.array(_kernel().random.state_of(np.random.SeedSequence(n)), dtype=np.uint64)
        pf_biases.init(b, x0, P0, st, est)
        pf_biases.update(b, st, f, z, heard, ids, ids.size, 0.0, 9.0, est)
        m = np.empty(9)
        pf_biases.summary(b, m)
        w = b[3 * n : 4 * n]
        means = b[8 * n : 8 * n + 25 * n].reshape(25, n)[ids] @ w
        errors.append((np.abs(m[:2] - kf.x[:2]).max(), np.abs(means - kf.x[3:]).max()))
    assert errors[1][0] < 5e-4 and errors[1][1] < 1e-3, errors
    assert errors[1][0] < errors[0][0] and errors[1][1] < errors[0][1], errors


def test_a_dropped_bias_slot_is_marginalised_out_and_the_rest_of_the_belief_kept():
    """With two slots and a third sensor heard, the slot heard longest ago is given back: the pose's and
    the other slot's mean and covariance are those before, entry for entry (dropping a state of a
    Gaussian is marginalising it); a shadowing slot unheard for 10 correlation distances goes too."""
    from rfnoc.engine import _kernel, _sensing
    from rfnoc.engine import log_distance as radio
    from rfnoc.engine.estimators import bias_slots as slots
    from rfnoc.engine.estimators import ekf_biases as e

    sc = scenario(**{"sensing.correlation_distance": 2.0, "estimator.shadowing": "gauss_markov"})
    sx, sy, params = _sensing(_kernel(), sc.model())
    f = radio.field(sx, sy, 4.0, 1.0, params)
    bias = sc.estimator_settings().biases
    est = (False, 0, 0.0, 0.0, (25, 2, bias.shadowing_var, 2.0, 0.0, bias.white_var))
    S, K, C, n, p, slot, since, smap, used, scratch = slots.dims(est)
    b = np.empty(e.size(est))
    st = np.zeros(4, dtype=np.uint64)
    e.init(b, np.array([-2.8, -2.9, 0.3]), np.diag([0.3, 0.3, 0.01]), st, est)
    z, heard = np.full(25, -50.0), np.zeros(25, dtype=bool)

    def hear(ids):
        heard[:] = False
        heard[ids] = True
        e.update(b, st, f, z, heard, np.array(ids + [0] * (25 - len(ids))), len(ids), 0.0, 9.0, est)

    hear([6])
    e.predict(b, st, 0.0825, 0.3, 2.0, 2.0, 0.1, 0, 0.0, 0.1, 0.01, est)  # 1.65 cm of path
    hear([7])
    P = b[p : p + n * n].reshape(n, n)
    kept = [0, 1, 2, 3 + int(b[smap + 7])]
    before_mean, before_cov = b[kept].copy(), P[np.ix_(kept, kept)].copy()
    assert slots.slot_of(b, est, 11) == 1 and b[smap + 6] == -1.0 and b[smap + 7] == 0.0  # 6: heard longest ago
    np.testing.assert_array_equal(b[[0, 1, 2, 3]], before_mean)
    np.testing.assert_array_equal(P[np.ix_([0, 1, 2, 3], [0, 1, 2, 3])], before_cov)
    assert P[4, 4] == bias.shadowing_var and np.all(P[4, :4] == 0.0) and b[4] == 0.0  # 11's prior
    for _ in range(int(10 * 2.0 / 0.0165) + 2):  # 10 d_c of path unheard: both slots given back
        e.predict(b, st, 0.0825, 0.3, 2.0, 2.0, 0.1, 0, 0.0, 0.1, 0.01, est)
    assert b[used] == 0 and b[smap + 7] == -1.0 and b[smap + 11] == -1.0
    assert np.all(P[3:, :] == 0.0) and np.all(P[:, 3:] == 0.0)


def test_the_ukf_with_biases_is_the_ekf_with_biases_where_the_pose_is_nearly_certain():
    """The UKF's statistical linearisations tend to the EKF's Jacobians (and the regression's residual
    and the second-order terms to 0) as the pose's covariance does: with P(0) and the wheel noise tiny,
    the two replay a run to 1e-6 of its metres, every state of its biases and the pose's covariance."""
    sc = scenario(**{"sensing.correlation_distance": 2.0, "estimator.shadowing": "gauss_markov",
                     "sensing.offsets": {"std": 2.0}, "estimator.offsets": "estimate",
                     "estimator.initial_covariance": [1e-6, 1e-6, 1e-8], "noise.actuator.std": 1e-4})  # fmt: skip
    p, log = recorded(sc)
    nom = p.plan.nominal
    out = {}
    for kind in ("ekf", "ukf"):
        est = sc.override({"estimator.kind": kind}).estimator_settings()
        assert est.kernel == f"{kind}_biases"
        _, trace = replay(p.model, p.start, est, np.random.SeedSequence(0), nom.desired, nom.pose, log["truth"],
                          log["heard"], log["readings"], log["control"])  # fmt: skip
        out[kind] = trace
    assert log["heard"].sum() > 100
    np.testing.assert_allclose(out["ukf"].estimate[0], out["ekf"].estimate[0], rtol=0, atol=1e-6)
    np.testing.assert_allclose(out["ukf"].covariance[0], out["ekf"].covariance[0], rtol=1e-4, atol=1e-12)
