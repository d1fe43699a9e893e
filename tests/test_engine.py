"""The compiled engine against its oracle, the numpy engine: the same numbers to the bit, everywhere."""

import os
from pathlib import Path

import numpy as np
import pytest

from rfnoc import engine
from rfnoc.core import closed_loop
from rfnoc.experiment import prepare
from rfnoc.scenario import validate_data
from rfnoc.sweeps import Point, batch_inputs

from .conftest import scenario_dict

SEEDS = [np.random.SeedSequence([1, r]) for r in range(12)]
ERRORS = ("to_desired", "to_nominal", "est_position_sq", "est_heading_sq", "nees", "covariance_ok", "heard",
          "saturated")  # fmt: skip
TRACE = ("truth", "estimate", "covariance", "heard", "readings", "control")


def assert_same(a, b) -> None:
    for name in ERRORS:
        x, y = getattr(a.errors, name), getattr(b.errors, name)
        assert x.shape == y.shape and np.array_equal(x, y, equal_nan=True), name
    assert a.status == b.status and a.reason == b.reason
    if a.trace is not None or b.trace is not None:
        for name in TRACE:
            x, y = getattr(a.trace, name), getattr(b.trace, name)
            assert x.shape == y.shape and np.array_equal(x, y, equal_nan=True), name


def variant(name: str = "paper", **changes):
    data = scenario_dict(name)
    for path, value in changes.items():
        node = data
        *keys, last = path.split("__")
        for k in keys:
            node = node[k]
        node[last] = value
    return prepare(validate_data(data))


CASES = {
    "paper": lambda: variant("paper"),
    "sparse (blind stretches)": lambda: variant("sparse"),
    "circle (bounded noise, tracking nominal, discrete Riccati)": lambda: variant("circle"),
    "figure8": lambda: variant("figure8"),
    "2 m range (divergence)": lambda: variant("paper", sensing__range=2.0),
    "saturation": lambda: variant("paper", robot__u_max_right=4.0, robot__u_max_left=4.0),
    "bounded actuator, gaussian readings": lambda: variant(
        "paper", noise__actuator={"model": "bounded", "mean": 0.05, "radius": 0.2}
    ),
    "NaN blow-up": lambda: variant("paper", noise__measurement={"model": "gaussian", "mean": 0.0, "std": 1e-200}),
    "Kanayama's law fed the estimate, 3 m": lambda: variant("paper", sensing__range=3.0, controller__law="kanayama"),
    "Kanayama's law fed the truth": lambda: variant("paper", controller__law="kanayama", controller__feedback="truth"),
    "neighbouring law fed the truth, frozen gain": lambda: variant(
        "paper", sensing__range=2.0, controller__feedback="truth", controller__gain="frozen"
    ),
    "feed-forward only": lambda: variant("paper", controller__feedback="none"),
    "constant (ARE) gain, discrete": lambda: variant("circle", controller__gain="constant"),
}


@pytest.mark.parametrize("case", list(CASES))
def test_the_engine_equals_the_numpy_oracle_to_the_bit(case):
    p = CASES[case]()
    for record in (False, True):
        compiled = engine.simulate(p.model, p.plan, p.start, SEEDS, record=record, controller=p.controller)
        oracle = closed_loop.simulate(p.model, p.plan, p.start, SEEDS, record=record, controller=p.controller)
        assert_same(compiled, oracle)
    if case == "2 m range (divergence)":
        assert "diverged" in compiled.status
    if case == "NaN blow-up":
        assert set(compiled.status) == {"nonfinite"}
    if case == "saturation":
        assert compiled.errors.saturated.any()
    if case.startswith("sparse"):
        assert (compiled.errors.heard == 0).any()


def test_a_batch_of_grid_points_with_their_own_range_noise_and_start_equals_the_oracle():
    """The sweep's batches: runs of several points, each with its own range, noise scale and start."""
    points, prepared = [], {}
    for i, (rng, std, x0) in enumerate([(2.5, 0.1, -6.2), (4.0, 0.3, -5.8), (3.0, 0.2, -6.0)]):
        data = scenario_dict()
        data["sensing"]["range"] = rng
        data["noise"]["measurement"]["std"] = std
        data["estimator"]["initial_estimate"][0] = x0
        sc = validate_data(data)
        pt = Point((), sc, f"p{i}", "plan", "batch")
        points.append(pt)
        prepared[pt.point_id] = prepare(sc)
    runs = [(pt, r) for pt in points for r in range(4)]
    model, start = batch_inputs(runs, prepared)
    plan = prepared["p0"].plan
    seeds = [np.random.SeedSequence([7, r]) for _, r in runs]
    assert_same(engine.simulate(model, plan, start, seeds, True), closed_loop.simulate(model, plan, start, seeds, True))


def test_a_run_is_the_same_alone_and_in_any_batch():
    p = variant("paper", sensing__range=3.0)
    whole = engine.simulate(p.model, p.plan, p.start, SEEDS)
    for i in (0, 5, 11):
        alone = engine.simulate(p.model, p.plan, p.start, [SEEDS[i]])
        for name in ERRORS:
            assert np.array_equal(getattr(alone.errors, name)[0], getattr(whole.errors, name)[i], equal_nan=True)


def test_the_engine_is_compiled_once_and_cached_by_source():
    engine.warm_up()  # compiles (or loads) the closed loop and marks the cache
    assert not engine.needs_compile()
    engine.warm_up(for_replay=True)  # and the replay kernel, apart: run and sweep never need it
    assert not engine.needs_compile(for_replay=True)
    where = engine.kernel_cache_dir()
    assert where is not None
    if not os.environ.get("NUMBA_CACHE_DIR"):
        assert where.name == f"kernels-{engine.source_digest()}"
    assert (where / ".compiled-ekf-quartic").exists() and (where / ".compiled-ekf-quartic-replay").exists()
    assert any(where.rglob("*.nbi"))


def test_a_kernel_is_compiled_by_one_process_at_a_time_the_others_wait_for_its_cache(tmp_path):
    import fcntl
    import shutil
    import subprocess
    import sys
    import time

    engine.warm_up("dead_reckoning")
    where = engine.kernel_cache_dir()
    assert where is not None
    cache = tmp_path / where.name  # a copy without its marks: the next process thinks it must compile
    shutil.copytree(where, cache, ignore=shutil.ignore_patterns(".compiled-*"))
    mark = cache / ".compiled-dead_reckoning-quartic"
    with open(f"{mark}.lock", "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # as a process compiling it holds it
        code = "from rfnoc import engine; engine.warm_up('dead_reckoning')"
        env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
        proc = subprocess.Popen([sys.executable, "-c", code], env=env, stderr=subprocess.PIPE)

        def waiting_for_a_lock() -> bool:  # what Linux says the process is blocked in
            try:
                return "lock_inode_wait" in Path(f"/proc/{proc.pid}/wchan").read_text()
            except OSError:
                return False

        deadline = time.monotonic() + 60
        while not waiting_for_a_lock():  # a process that does not wait ends, and fails here
            assert proc.poll() is None and time.monotonic() < deadline, proc.stderr and proc.stderr.read()
            time.sleep(0.02)
        assert not mark.exists()
    assert proc.wait(timeout=60) == 0 and mark.exists()  # then loaded from the cache and marked


@pytest.mark.parametrize(
    "changes, named",
    [
        ({"sensing__model": "log_distance", "sensing__rss_at_ref": -40.0, "sensing__exponent": 2.5,
          "sensing__shadowing_std": 3.0, "sensing__sensitivity": -55.0}, "log-distance radio"),
        ({"sensing__detection": {"model": "logistic", "width": 0.3}}, "random hearing"),
        ({"sensing__detection": {"model": "hard", "miss": 0.1}}, "random hearing"),
        ({"estimator__kind": "ukf"}, "the estimator 'ukf'"),
        ({"estimator__negative_information": True}, "negative information"),
        ({"estimator__sample_initial_truth": True}, "sampled initial truth"),
    ],
)  # fmt: skip
def test_the_oracle_refuses_what_it_does_not_model(changes, named):
    p = variant("paper", **changes)
    with pytest.raises(closed_loop.NotModelled, match=named):
        closed_loop.simulate(p.model, p.plan, p.start, SEEDS[:1], estimator=p.estimator, controller=p.controller)


def test_each_seam_lists_its_kinds_once_and_the_schema_offers_exactly_those():
    from typing import get_args

    from rfnoc.core.biases import BiasModel
    from rfnoc.scenario import schema, sensing

    k = engine._kernel()
    literal = lambda config, name: get_args(config.model_fields[name].annotation)  # noqa: E731
    variants = [k for k, kind in engine.ESTIMATORS.items() if kind.biases]
    tags = [k for k, kind in engine.ESTIMATORS.items() if kind.tag]
    assert (
        literal(schema.EstimatorConfig, "kind")
        == engine.KINDS
        == tuple(k for k in engine.ESTIMATORS if k not in variants + tags)
    )
    assert all(
        engine.Estimator(k.removesuffix("_biases"), biases=BiasModel(1.0, 1.0, 0.0, 1.0)).kernel == k for k in variants
    )
    motions = {"walk": "random_walk", "cv": "constant_velocity"}
    assert all(engine.Estimator(k.rsplit("_", 1)[0], motion=motions[k.rsplit("_", 1)[1]]).kernel == k for k in tags)
    assert get_args(schema.EstimatorConfig.model_fields["motion"].annotation)[1:] == tuple(motions.values())
    assert literal(sensing.SensingConfig, "model") == engine.SENSING_MODELS == tuple(k.sensing.MODELS)
    assert literal(schema.ControllerConfig, "law") == tuple(k.control.LAWS)
    assert len(engine.KERNELS) == (len(engine.KINDS) * len(engine.SENSING_MODELS) + len(variants)) * 2 + len(tags) * 2
    assert engine.KERNELS[-len(tags) * 2 :] == tuple((k, True, m) for k in tags for m in engine.SENSING_MODELS)
