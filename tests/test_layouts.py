"""Maps and designed layouts: the single-fix information against closed forms and finite differences,
the bound's singular geometry, the heard set's information, the map against the PCRB, the design
against brute force, and the commands."""

import itertools
import json

import numpy as np
import pytest
import yaml
from scipy.stats import norm
from typer.testing import CliRunner

from rfnoc.cli import app
from rfnoc.core import layout_design, pcrb, single_fix
from rfnoc.core.sensing import signal_strength
from rfnoc.layouts import design, field_map, regular_grid
from rfnoc.scenario import load_scenario

from .conftest import CONFIGS

runner = CliRunner()
RADIO = {"sensing.model": "log_distance", "sensing.rss_at_ref": -45.0, "sensing.exponent": 2.5,
         "sensing.shadowing_std": 5.5, "sensing.sensitivity": -70.0, "sensing.packet_loss": 0.1,
         "sensing.quantization": 1.0, "sensing.height": 0.8}  # fmt: skip


def two_sensors(overrides=None):
    sc = load_scenario(CONFIGS / "paper.yaml").override({"sensors": {"positions": [[1.5, 0.0], [0.0, 2.0]]},
                                                         **(overrides or {})})  # fmt: skip
    return sc, sc.model()


def test_the_quartics_readings_information_at_two_sensors_is_the_closed_form():
    """rho = k (d^2 - r^2)^2, so d rho / dp = 4 k (d^2 - r^2) (p - s): J = sum [4 k (d^2 - r^2)]^2 (p - s)(p - s)'
    / var, and with the sensors along x and y from p, sqrt(tr J^-1) = sqrt(1 / J_xx + 1 / J_yy)."""
    sc, model = two_sensors({"sensing.range": 3.0, "noise.measurement.std": 0.2})
    p = np.array([0.0, 0.0])
    r, heard, pd = single_fix.sensor_information(model, p)
    k = 1.0 / 3.0**4
    wx = (4 * k * (1.5**2 - 9.0)) ** 2 * 1.5**2 / 0.04
    wy = (4 * k * (2.0**2 - 9.0)) ** 2 * 2.0**2 / 0.04
    assert np.allclose(r, [[wx, 0.0, 0.0], [0.0, 0.0, wy]], rtol=1e-13)
    assert np.array_equal(pd, [1.0, 1.0]) and np.array_equal(heard, np.zeros((2, 3)))  # hard edge: none
    assert single_fix.bound(r.sum(axis=0)) == pytest.approx(np.sqrt(1 / wx + 1 / wy), rel=1e-13)
    # and the gradient against central differences of the model's own rho, at an arbitrary point
    q, h = np.array([0.7, -0.4]), 1e-6
    grad = np.array([[(signal_strength(model.sensing, np.sum((q + e - s) ** 2)[None]) -
                       signal_strength(model.sensing, np.sum((q - e - s) ** 2)[None]))[0] / (2 * h)
                      for e in (np.array([h, 0]), np.array([0, h]))] for s in model.sensing.positions])  # fmt: skip
    want = sum(np.array([g[0] ** 2, g[0] * g[1], g[1] ** 2]) / 0.04 for g in grad)
    assert np.allclose(single_fix.sensor_information(model, q)[0].sum(axis=0), want, rtol=1e-7)


def test_the_radios_information_at_two_sensors_is_the_closed_form():
    """mean = A - 10 n log10(D / d0), D^2 = d^2 + h^2: d mean / dp = -10 n / (ln 10 D^2) (p - s); P_d = (1 - L)
    Phi((mean - sens) / sigma); J_z = sum P_d g g' / (sigma^2 + q^2 / 12); J_heard = sum P_d' P_d'' / (P_d (1 - P_d))
    with d P_d / dp by central differences of P_d."""
    sc, model = two_sensors(RADIO)
    q = np.array([0.3, -0.6])
    r, heard, pd = single_fix.sensor_information(model, q)
    n, A, sens, sigma, L, hgt = 2.5, -45.0, -70.0, 5.5, 0.1, 0.8

    def mean(p, s):
        return A - 10 * n * np.log10(np.sqrt(np.sum((p - s) ** 2) + hgt**2))

    def detect(p, s):
        return (1 - L) * norm.cdf((mean(p, s) - sens) / sigma)

    want_r, want_h = np.zeros(3), np.zeros(3)
    for j, s in enumerate(model.sensing.positions):
        delta = q - s
        g = -10 * n / (np.log(10) * (delta @ delta + hgt**2)) * delta
        P = detect(q, s)
        assert pd[j] == pytest.approx(P, rel=1e-13)
        want_r += P * np.array([g[0] ** 2, g[0] * g[1], g[1] ** 2]) / (sigma**2 + 1.0 / 12)
        e = 1e-6
        dP = np.array([(detect(q + v, s) - detect(q - v, s)) / (2 * e) for v in (np.array([e, 0]), np.array([0, e]))])
        want_h += np.array([dP[0] ** 2, dP[0] * dP[1], dP[1] ** 2]) / (P * (1 - P))
    assert np.allclose(r.sum(axis=0), want_r, rtol=1e-12)
    assert np.allclose(heard.sum(axis=0), want_h, rtol=1e-6)
    assert np.all(heard.sum(axis=0)[[0, 2]] > 0)


def test_the_logistic_edges_heard_set_information_is_its_derivatives():
    sc, model = two_sensors({"sensing.detection": {"model": "logistic", "width": 0.4, "miss": 0.1}})
    q = np.array([-2.1, 0.9])
    _, heard, pd = single_fix.sensor_information(model, q)

    def detect(p, s):
        return 0.9 / (1 + np.exp((np.linalg.norm(p - s) - 4.0) / 0.4))

    want = np.zeros(3)
    for s in model.sensing.positions:
        e = 1e-6
        dP = np.array([(detect(q + v, s) - detect(q - v, s)) / (2 * e) for v in (np.array([e, 0]), np.array([0, e]))])
        P = detect(q, s)
        want += np.array([dP[0] ** 2, dP[0] * dP[1], dP[1] ** 2]) / (P * (1 - P))
    assert np.allclose(heard.sum(axis=0), want, rtol=1e-6)


def test_no_fix_where_fewer_than_two_sensors_are_heard_or_they_are_on_one_line_through_the_position():
    sc = load_scenario(CONFIGS / "paper.yaml").override({"sensors": {"positions": [[-2.0, 0.0], [2.0, 0.0]]}})
    model = sc.model()
    r, _, _ = single_fix.sensor_information(model, np.array([[0.5, 0.0], [0.5, 1.0], [-5.0, 0.0]]))
    b = single_fix.bound(r.sum(axis=-2))
    assert np.isinf(b[0])  # both sensors on the x axis through the point: nothing across it
    assert np.isfinite(b[1])  # off the line: two directions
    assert np.isinf(b[2])  # one sensor in range (the other 7 m away)
    assert np.isinf(single_fix.bound(np.zeros(3)))


def test_the_heard_set_carries_nothing_where_every_sensor_is_heard_with_certainty():
    sc, model = two_sensors({**RADIO, "sensing.sensitivity": -200.0, "sensing.packet_loss": 0.0})
    _, heard, pd = single_fix.sensor_information(model, np.array([[0.2, 0.1], [3.0, -2.0]]))
    assert np.array_equal(pd, np.ones_like(pd)) and np.array_equal(heard, np.zeros_like(heard))
    m = field_map(load_scenario(CONFIGS / "paper.yaml"), resolution=0.5)  # the hard edge: none anywhere
    assert np.array_equal(m.bound, m.readings_bound) and np.all(np.isinf(m.heard_set_bound))


def test_hearing_at_least_n_sensors_is_the_poisson_binomial_by_enumeration():
    rng = np.random.default_rng(3)
    pd = rng.uniform(0, 1, (4, 6))
    got = single_fix.at_least(pd)
    for row in range(4):
        counts = np.zeros(7)
        for heard in itertools.product([0, 1], repeat=6):
            h = np.array(heard)
            counts[h.sum()] += np.prod(np.where(h, pd[row], 1 - pd[row]))
        for n in (1, 2, 3):
            assert got[n - 1, row] == pytest.approx(counts[n:].sum(), abs=1e-14)


def test_the_map_meets_the_pcrb_along_the_nominal():
    """The PCRB adds what the past carries to each sample's J_z, so it is at most the map's single-fix bound at
    every point of the nominal; a tag standing at a point with no memory (a random walk of huge spread)
    has the map's bound as its PCRB, to 1e-9."""
    sc = load_scenario(CONFIGS / "paper.yaml")
    m = field_map(sc, resolution=0.5)
    assert np.all(np.isfinite(m.path_readings_bound))  # d = 4 m: a fix all along
    assert np.all(m.pcrb <= m.path_readings_bound * (1 + 1e-9))
    points = m.path[::60]
    for p, want in zip(points, m.path_readings_bound[::60], strict=True):
        B = pcrb.random_walk(sc.model(), np.repeat(p[None], 5, axis=0), np.full(4, 1.0), np.eye(2) * 1e12, 1e9)
        assert np.sqrt(np.trace(B[-1])) == pytest.approx(want, rel=1e-9)


def test_the_map_covers_the_field_with_the_sensors_and_the_path():
    sc = load_scenario(CONFIGS / "paper.yaml").override({"sensing.range": 3.0})
    m = field_map(sc, resolution=0.25)
    assert m.x[0] - 0.125 == pytest.approx(-9.5) and m.y[-1] + 0.125 == pytest.approx(9.5)  # +- 8 m and 1.5 m
    assert m.bound.shape == (m.y.size, m.x.size) == m.expected_heard.shape
    assert np.all((m.at_least[0] >= m.at_least[1]) & (m.at_least[1] >= m.at_least[2]))
    # at a sensor (0, 0) the hard 3 m range hears it alone: one sensor, no fix
    i, j = np.argmin(np.abs(m.y - 0.125)), np.argmin(np.abs(m.x - 0.125))
    assert m.expected_heard[i, j] == 1.0 and np.isinf(m.bound[i, j])


def brute_force(info, n, objective, prior):
    best = None
    for combo in itertools.combinations(range(info.shape[0]), n):
        total = info[list(combo)].sum(axis=0)
        total[:, 0] += prior
        total[:, 2] += prior
        v = layout_design.scores(total, objective)
        if best is None or (v[0], v[1]) < best[0]:
            best = ((float(v[0]), float(v[1])), combo)
    return best


@pytest.mark.parametrize("objective", ["worst", "mean"])
def test_the_design_finds_the_best_layout_of_a_small_problem(objective):
    sc = load_scenario(CONFIGS / "paper.yaml").override({"sensing.range": 3.0})
    rng = np.random.default_rng(1)
    cand = rng.uniform(-7, 7, (10, 2))
    path = np.column_stack([np.linspace(-5, 5, 40), np.sin(np.linspace(0, 3, 40))])
    r, h, _ = single_fix.sensor_information(sc.model(), path, cand)
    info = np.swapaxes(r + h, 0, 1)
    chosen = layout_design.choose(info, 4, objective, 1e-3)
    (value, _), combo = brute_force(info, 4, objective, 1e-3)
    total = info[chosen].sum(axis=0) + np.array([1e-3, 0, 1e-3])
    assert layout_design.scores(total, objective)[0] == pytest.approx(value, rel=1e-9)
    assert sorted(combo) == chosen.tolist()


def test_the_paper_designed_with_the_grids_25_sensors_fixes_the_whole_path_where_the_grid_does_not():
    sc = load_scenario(CONFIGS / "paper.yaml").override({"sensing.range": 3.0})
    layout = design(sc, 25, "grid:1.0")
    v = layout.values
    assert np.isinf(v["grid"]) and np.isinf(v["scenario"])  # blind where two grid sensors line up with the path
    assert v["every candidate"] <= v["designed"] < 0.5
    assert layout.positions.shape == (25, 2) and len(set(map(tuple, layout.positions))) == 25
    assert np.allclose(regular_grid(25, (-8, 8, -8, 8)), sc.sensors.positions_array())


def test_rfnoc_map_and_design_from_the_command_line(tmp_path):
    res = runner.invoke(app, ["map", "paper", "--resolution", "0.5", "--format", "json"])
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    assert data["summary"]["share heard >= 1"] == 1.0 and len(data["x"]) == 40 and None not in data["pcrb"]
    res = runner.invoke(
        app, ["map", "paper", "--resolution", "0.5", "--format", "npz", "--out", str(tmp_path / "m.npz")]
    )
    assert res.exit_code == 0, res.output
    with np.load(tmp_path / "m.npz") as z:
        assert z["bound"].shape == (40, 40) and list(z["sensor_ids"][:2]) == ["0", "1"]
    out = tmp_path / "layout.yaml"
    res = runner.invoke(app, ["design", "paper", "--sensors", "9", "--set", "sensing.range=3", "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert "every candidate" in res.stdout and "designed" in res.stdout
    block = yaml.safe_load(out.read_text())["sensors"]
    assert len(block["positions"]) == 9 and block["ids"][0] == "D0"
    res = runner.invoke(app, ["validate", "paper", "--set", f"sensors=@{out}"])
    assert res.exit_code == 0, res.output
    res = runner.invoke(
        app, ["map", "paper", "--resolution", "0.5", "--set", f"sensors=@{out}", "--plot", str(tmp_path)]
    )
    assert res.exit_code == 0 and (tmp_path / "paper-map.png").stat().st_size > 10_000, res.output
    res = runner.invoke(app, ["design", "paper", "--sensors", "4", "--candidates", "grid:2", "--plot", str(tmp_path)])
    assert res.exit_code == 0 and (tmp_path / "paper-design.png").stat().st_size > 10_000, res.output


@pytest.mark.parametrize(
    "args, message",
    [
        (["map", "paper", "--bounds", "1,0,0,1"], "X0 < X1"),
        (["map", "paper", "--format", "npz"], "--out"),
        (["map", "paper", "--resolution", "0"], "positive"),
        (["design", "paper", "--sensors", "500"], "500 sensors: choose between 1 and the 400 candidates"),
        (["design", "paper", "--sensors", "3", "--candidates", "grid:-1"], "grid:SPACING"),
        (["design", "paper", "--sensors", "3", "--objective", "best"], "worst or mean"),
        (["run", "paper", "--set", "sensors=@missing.yaml"], "missing.yaml cannot be read"),
    ],
)
def test_bad_input_to_map_and_design_is_a_clear_error(args, message):
    res = runner.invoke(app, args)
    assert res.exit_code == 2 and message in res.stderr, res.output


def test_a_candidates_file_that_is_not_x_y_is_refused(tmp_path):
    bad = tmp_path / "c.csv"
    bad.write_text("x,z\n1,2\n")
    res = runner.invoke(app, ["design", "paper", "--sensors", "1", "--candidates", str(bad)])
    assert res.exit_code == 2 and "columns x, y" in res.stderr
    bad.write_text("x,y\n1,two\n")
    res = runner.invoke(app, ["design", "paper", "--sensors", "1", "--candidates", str(bad)])
    assert res.exit_code == 2 and "c.csv:2" in res.stderr


@pytest.mark.parametrize(
    "args",
    [["map", "paper", "--resolution", "1", "--plot", "figs"], ["design", "paper", "--sensors", "2", "--plot", "figs"],
     ["report", "nothing-here", "--plot", "figs"]],
)  # fmt: skip
def test_figures_without_matplotlib_are_refused_before_any_work(args, monkeypatch, tmp_path):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "matplotlib" else real(name, *a))
    monkeypatch.chdir(tmp_path)
    res = runner.invoke(app, args)
    assert res.exit_code == 2 and "pip install 'rfnoc[plot]'" in res.stderr and res.stdout == "", res.output
    assert not (tmp_path / "figs").exists()
