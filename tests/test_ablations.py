"""Controller ablations (controller.feedback, .gain, .law) and paired comparisons of settings: each
ablation against what it must do exactly, the constant gain against scipy's algebraic Riccati solvers
and finite differences, Kanayama's law against its textbook form, and the paired statistics against
hand-worked values and scipy.stats."""

import csv
import dataclasses
import json
import math

import numpy as np
import pytest
import scipy.linalg
from scipy import stats
from typer.testing import CliRunner

from rfnoc import engine
from rfnoc.cli import app
from rfnoc.core.kinematics import motion, saturate, wheel_speeds, wrap_angle
from rfnoc.core.noise import NoiseModel
from rfnoc.errors import ScenarioError
from rfnoc.experiment import prepare
from rfnoc.scenario import override
from rfnoc.stats import paired

from .conftest import CONFIGS

SEEDS = [np.random.SeedSequence([3, r]) for r in range(6)]
runner = CliRunner()


def prepared(paper, **changes):
    return prepare(override(paper, changes))


def simulate(p, model=None, seeds=SEEDS):
    return engine.simulate(model or p.model, p.plan, p.start, seeds, record=True, controller=p.controller)


def quiet_wheels(p):
    """The model with noise-free wheels (a std of 0 is not a valid scenario, but is a valid model)."""
    return dataclasses.replace(p.model, actuator_noise=NoiseModel("gaussian", 0.0, 0.0))


@pytest.mark.parametrize("law", ["neighbouring", "kanayama"])
def test_fed_the_truth_with_noise_free_wheels_the_robot_follows_the_nominal_exactly(paper, law):
    p = prepared(paper, **{"controller.feedback": "truth", "controller.law": law, "sensing.range": 2.0})
    out = simulate(p, quiet_wheels(p))
    nominal = np.broadcast_to(p.plan.nominal.pose, out.trace.truth.shape)
    assert np.array_equal(out.trace.truth, nominal)  # the estimate is off and diverges at 2 m: no matter
    assert np.array_equal(out.trace.control, np.broadcast_to(p.plan.nominal.u, out.trace.control.shape))
    assert np.all(out.errors.to_nominal == 0.0)


def test_with_no_feedback_the_law_applies_u_o_unchanged_whatever_the_noise(paper):
    for law in ("neighbouring", "kanayama"):
        p = prepared(paper, **{"controller.feedback": "none", "controller.law": law})
        out = simulate(p)
        assert np.array_equal(out.trace.control, np.broadcast_to(p.plan.nominal.u, out.trace.control.shape))
        assert out.errors.to_nominal[:, -1].mean() > 0.2  # the noisy wheels drift away, uncorrected


def applied_neighbouring(trace, nominal, C, u_max):
    """u_k = sat(u_o - C_k (q_hat_k - q_o_k)) from the logged estimate, in numpy."""
    e = trace.estimate[:, :-1] - nominal.pose[None, :-1]
    e[..., 2] = wrap_angle(e[..., 2])
    u = nominal.u[None] - np.einsum("kij,rkj->rki", C, e)
    return np.clip(u, -np.asarray(u_max), np.asarray(u_max))


def test_the_frozen_gain_is_c0_at_every_step_of_the_loop(paper):
    riccati = prepared(paper, **{"sensing.range": 3.0})
    p = prepared(paper, **{"sensing.range": 3.0, "controller.gain": "frozen"})
    C0 = riccati.plan.gains.C[0]
    assert np.array_equal(p.plan.gains.C, np.broadcast_to(C0, p.plan.gains.C.shape))
    assert not np.allclose(riccati.plan.gains.C[-1], C0)  # the time-varying gain does change
    out = simulate(p)
    expected = applied_neighbouring(out.trace, p.plan.nominal, p.plan.gains.C, p.model.robot.u_max)
    np.testing.assert_allclose(out.trace.control, expected, rtol=0, atol=1e-12)
    assert not np.array_equal(out.trace.control, simulate(riccati).trace.control)


def jacobians_by_differences(p, k, h=1e-6):
    """A, B of the sampled motion at the nominal's sample k by central differences."""
    robot, q, u, dt = p.model.robot, p.plan.nominal.pose[k], p.plan.nominal.u[k], p.model.dt
    A, B = np.empty((3, 3)), np.empty((3, 2))
    for j in range(3):
        d = np.eye(3)[j] * h
        A[:, j] = (motion(robot, q + d, u, dt) - motion(robot, q - d, u, dt)) / (2 * h)
    for j in range(2):
        d = np.eye(2)[j] * h
        B[:, j] = (motion(robot, q, u + d, dt) - motion(robot, q, u - d, dt)) / (2 * h)
    return A, B


def test_the_constant_gain_is_scipys_algebraic_solution_at_every_step(paper):
    p = prepared(paper, **{"controller.gain": "constant"})
    Q, R = np.asarray(paper.controller.Q), np.asarray(paper.controller.R)
    r, l = paper.robot.wheel_radius, paper.robot.wheel_base  # noqa: E741
    nom = p.plan.nominal
    for k in (0, 137, nom.u.shape[0] - 1):
        th, v = nom.pose[k, 2], 0.5 * r * nom.u[k].sum()
        F = np.array([[0, 0, -v * np.sin(th)], [0, 0, v * np.cos(th)], [0, 0, 0]])
        G = np.array([[0.5 * r * np.cos(th)] * 2, [0.5 * r * np.sin(th)] * 2, [r / l, -r / l]])
        P = scipy.linalg.solve_continuous_are(F, G, Q, R)
        np.testing.assert_allclose(p.plan.gains.C[k], np.linalg.solve(R, G.T @ P), rtol=1e-9, atol=1e-12)
        residual = F.T @ P + P @ F - P @ G @ np.linalg.solve(R, G.T @ P) + Q
        assert np.abs(residual).max() < 1e-10
        assert np.all(np.linalg.eigvals(F - G @ p.plan.gains.C[k]).real < 0)  # stabilising
    assert not np.allclose(p.plan.gains.C, prepared(paper).plan.gains.C, rtol=1e-3)


def test_the_discrete_constant_gain_solves_the_dare_of_the_sampled_motion(paper):
    p = prepared(paper, **{"controller.gain": "constant", "controller.riccati": "discrete"})
    dt = p.model.dt
    Q, R = np.asarray(paper.controller.Q) * dt, np.asarray(paper.controller.R) * dt
    for k in (0, 300):
        A, B = jacobians_by_differences(p, k)
        P = scipy.linalg.solve_discrete_are(A, B, Q, R)
        K = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
        np.testing.assert_allclose(p.plan.gains.C[k], K, rtol=1e-6)
        assert np.all(np.abs(np.linalg.eigvals(A - B @ K)) < 1)


def test_kanayamas_law_is_the_textbook_law_fed_the_estimate(paper):
    p = prepared(paper, **{"controller.law": "kanayama", "sensing.range": 3.0})
    g, robot, nom = paper.nominal.gains, p.model.robot, p.plan.nominal
    out = simulate(p)
    q = out.trace.estimate[:, :-1]
    v_o, w_o = (
        0.5 * robot.wheel_radius * nom.u.sum(1),
        robot.wheel_radius / robot.wheel_base * (nom.u[:, 0] - nom.u[:, 1]),
    )
    dx, dy = nom.pose[None, :-1, 0] - q[..., 0], nom.pose[None, :-1, 1] - q[..., 1]
    ex = np.cos(q[..., 2]) * dx + np.sin(q[..., 2]) * dy
    ey = -np.sin(q[..., 2]) * dx + np.cos(q[..., 2]) * dy
    eth = nom.pose[None, :-1, 2] - q[..., 2]
    v = v_o * np.cos(eth) + g.k_x * ex
    w = w_o + v_o * (g.k_y * ey + g.k_theta * np.sin(eth))
    expected = saturate(robot, wheel_speeds(robot, v, w))
    np.testing.assert_allclose(out.trace.control, expected, rtol=0, atol=1e-9)
    assert not np.allclose(out.trace.control, simulate(prepared(paper, **{"sensing.range": 3.0})).trace.control)


def test_an_unknown_ablation_is_a_clear_error_naming_the_field(paper):
    for field, value in (("controller.feedback", "estimated"), ("controller.gain", "dare"), ("controller.law", "pid")):
        with pytest.raises(ScenarioError) as e:
            override(paper, {field: value})
        assert field in str(e.value) or field.split(".")[-1] in str(e.value)


# ---------------------------------------------------------------- paired statistics


def rows(values, statuses=None):
    statuses = statuses or ["ok"] * len(values)
    return [{"rep": i, "status": s, "E_nominal": v} for i, (v, s) in enumerate(zip(values, statuses, strict=True))]


X = [4.1, 5.3, 3.2, 6.0, 4.8, 5.5, 3.9, 4.4]
D = [0.6, 0.9, 0.3, 1.4, 0.8, -0.2, 1.1, 0.5]  # setting - baseline, pair by pair


def test_the_paired_interval_and_tests_are_the_textbook_ones():
    x, d = np.array(X), np.array(D)
    y = x + d
    c = paired(rows(x), rows(y), "E_nominal")
    n = d.size
    half = stats.t.ppf(0.975, n - 1) * d.std(ddof=1) / math.sqrt(n)
    assert c.pairs == c.compared == n and c.failed_baseline == c.failed_setting == 0 and c.failure_p == 1.0
    assert c.difference == pytest.approx(d.mean(), rel=1e-12)
    assert c.ci == pytest.approx((d.mean() - half, d.mean() + half), rel=1e-10)
    vx, vy = x.var(ddof=1) / n, y.var(ddof=1) / n  # Welch
    dof = (vx + vy) ** 2 / (vx**2 / (n - 1) + vy**2 / (n - 1))
    welch = stats.t.ppf(0.975, dof) * math.sqrt(vx + vy)
    assert c.unpaired_ci == pytest.approx((d.mean() - welch, d.mean() + welch), rel=1e-10)
    assert c.narrowing == pytest.approx(welch / half, rel=1e-10) and c.narrowing > 1  # y moves with x
    # signed ranks of |d|: the one negative difference, -0.2, has the smallest rank: W- = 1, W+ = 35;
    # exact two-sided p = 2 P(W <= 1) = 2 * 2 / 2^8 (W = 0 and W = 1: one subset each)
    assert c.wilcoxon_p == pytest.approx(4 / 256, rel=1e-12)
    assert c.sign_p == pytest.approx(2 * (1 + 8) / 256, rel=1e-12)  # 7 of 8 positive: 2 P(X >= 7)
    assert c.median_ratio == pytest.approx(np.median(y) / np.median(x), rel=1e-12)
    lo, hi = c.median_ratio_ci
    assert lo < c.median_ratio < hi
    assert paired(rows(x), rows(y), "E_nominal").median_ratio_ci == (lo, hi)  # the same report every time


def test_failed_runs_are_counted_on_their_side_not_dropped():
    x = np.array(X)
    y = x + np.array(D)
    y[2] = float("nan")  # a run that stopped with no metric: left out of the statistics, counted
    status_y = ["ok", "diverged", "error", "diverged", "diverged", "diverged", "diverged", "ok"]
    status_x = ["ok", "ok", "ok", "ok", "ok", "ok", "ok", "diverged"]
    c = paired(rows(x, status_x), rows(y, status_y), "E_nominal")
    assert (c.pairs, c.compared, c.failed_baseline, c.failed_setting) == (8, 7, 1, 6)
    # McNemar's exact test: 6 pairs where only the setting failed, 1 where only the baseline did
    assert c.failure_p == pytest.approx(stats.binomtest(6, 7).pvalue) and c.failure_p == pytest.approx(16 / 128)
    keep = np.isfinite(y)
    assert c.difference == pytest.approx((y - x)[keep].mean())  # the diverged runs keep their errors


def test_identical_settings_differ_by_nothing():
    c = paired(rows(X), rows(X), "E_nominal")
    assert c.difference == 0 and c.ci == (0.0, 0.0) and c.wilcoxon_p == 1 and c.median_ratio == 1


def sweep_and_report(tmp_path, *sweep_args, report_args=()):
    out = tmp_path / "sweep"
    res = runner.invoke(app, ["sweep", str(CONFIGS / "paper.yaml"), "--out", str(out), "--workers", "1", *sweep_args])
    assert res.exit_code == 0, res.output
    return out, runner.invoke(app, ["report", str(out), "--format", "json", *report_args])


def test_a_paired_interval_on_a_crn_sweep_is_narrower_than_the_unpaired_one(tmp_path):
    """The sweep gives repetition r the same noise at both settings: their difference is sharper."""
    out, res = sweep_and_report(
        tmp_path, "--range", "4", "--seeds", "40", "--set", "controller.gain=riccati,constant",
        report_args=("--baseline", "controller.gain=riccati"),
    )  # fmt: skip
    assert res.exit_code == 0, res.output
    report = json.loads(res.output)["sweeps"][0]["paired"]
    assert report["baseline"] == {"controller.gain": "riccati"} and report["metric"] == "E_nominal"
    (c,) = report["comparisons"]
    assert c["controller.gain"] == "constant" and c["compared"] == 40 and c["difference"] != 0
    paired_width, unpaired_width = c["ci_high"] - c["ci_low"], c["unpaired_ci_high"] - c["unpaired_ci_low"]
    assert paired_width < unpaired_width / 1.5
    with open(out / "results.csv") as f:  # and the statistics are those of the table's rows
        table = list(csv.DictReader(f))
    by = {
        g: {int(r["rep"]): float(r["E_nominal"]) for r in table if r["controller.gain"] == g}
        for g in ("riccati", "constant")
    }
    d = np.array([by["constant"][i] - by["riccati"][i] for i in range(40)])
    assert c["difference"] == pytest.approx(d.mean(), rel=1e-9)
    as_csv = runner.invoke(app, ["report", str(out), "--baseline", "controller.gain=riccati", "--format", "csv"])
    assert as_csv.exit_code == 0 and as_csv.output.splitlines()[0].startswith("sweep,sensing.range,controller.gain")
    table_out = runner.invoke(app, ["report", str(out), "--baseline", "controller.gain=riccati", "--plot",
                                    str(tmp_path / "figs")])  # fmt: skip
    assert table_out.exit_code == 0, table_out.output
    assert "McNemar" in table_out.output and (tmp_path / "figs" / "sweep-paired.png").stat().st_size > 0
    for bad, says in (("sensing.peak=1", "not an axis"), ("controller.gain=frozen", "has no value"),
                      ("controller.gain", "FIELD=VALUE")):  # fmt: skip
        res = runner.invoke(app, ["report", str(out), "--baseline", bad])
        assert res.exit_code == 2 and says in res.output and "Traceback" not in res.output
