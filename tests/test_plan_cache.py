"""The plan cache: a hit is the solved plan to the bit; the key follows the plan's fields only."""

import numpy as np

from rfnoc import paths, plan_cache
from rfnoc.experiment import prepare
from rfnoc.scenario import validate_data

from .conftest import scenario_dict


def plans_equal(a, b):
    return all(
        np.array_equal(x, y)
        for x, y in zip(
            (a.nominal.t, a.nominal.desired, a.nominal.pose, a.nominal.u, a.gains.P, a.gains.C),
            (b.nominal.t, b.nominal.desired, b.nominal.pose, b.nominal.u, b.gains.P, b.gains.C),
            strict=True,
        )
    )


def test_a_cached_plan_is_the_solved_plan(tmp_path, monkeypatch):
    monkeypatch.setenv("RFNOC_CACHE_DIR", str(tmp_path))
    sc = validate_data(scenario_dict("circle"))
    fresh = prepare(sc).plan
    first = prepare(sc, cache=True).plan  # solves and stores
    assert len(list(tmp_path.glob("plan-*.npz"))) == 1
    hit = prepare(sc, cache=True).plan  # reads
    assert plans_equal(fresh, first) and plans_equal(fresh, hit)


def test_the_key_follows_plan_fields_only():
    data = scenario_dict()
    base = plan_cache.plan_key(validate_data(data))
    data["sensing"]["range"] = 2.0
    data["noise"]["measurement"]["std"] = 0.5
    data["seed"] = 99
    assert plan_cache.plan_key(validate_data(data)) == base
    data["controller"]["R"] = [0.1, 0.1]
    assert plan_cache.plan_key(validate_data(data)) != base


def test_a_damaged_entry_is_solved_again(tmp_path, monkeypatch):
    monkeypatch.setenv("RFNOC_CACHE_DIR", str(tmp_path))
    sc = validate_data(scenario_dict())
    (tmp_path / f"plan-{plan_cache.plan_key(sc)}.npz").write_bytes(b"not an npz")
    assert plan_cache.load(sc) is None
    assert plans_equal(prepare(sc, cache=True).plan, prepare(sc).plan)


def test_an_empty_cache_dir_switches_it_off(tmp_path, monkeypatch):
    monkeypatch.setenv("RFNOC_CACHE_DIR", "")
    sc = validate_data(scenario_dict())
    prepare(sc, cache=True)
    assert paths.cache_dir() is None and plan_cache.load(sc) is None


def test_the_key_follows_the_solvers_version_and_the_code_that_converts_a_scenario(tmp_path, monkeypatch):
    import scipy

    from rfnoc.scenario import convert

    sc = validate_data(scenario_dict())
    key = plan_cache.plan_key(sc)
    for patch in ((scipy, "__version__", "0.0.0"), (convert, "__file__", str(tmp_path / "convert.py"))):
        (tmp_path / "convert.py").write_text("# another conversion\n")
        with monkeypatch.context() as m:
            m.setattr(*patch)
            plan_cache._source_digest.cache_clear()
            assert plan_cache.plan_key(sc) != key, patch[1]
    plan_cache._source_digest.cache_clear()
    assert plan_cache.plan_key(sc) == key
