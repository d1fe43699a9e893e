"""The MCAP log: read back equal to the simulation, the contract's layout, deterministic, crash-safe."""

import json

import numpy as np
import pytest
from mcap.reader import make_reader

from rfnoc.core.closed_loop import simulate
from rfnoc.core.metrics import METRICS
from rfnoc.errors import LogExists
from rfnoc.experiment import run
from rfnoc.log import open_log, read_run
from rfnoc.report import recompute_metrics


@pytest.fixture(scope="module")
def logged(paper_prepared, tmp_path_factory):
    out = tmp_path_factory.mktemp("runs")
    return run(paper_prepared, 5, out, ("paper.yaml", b"name: paper\n"), viz=False), out


def test_log_reads_back_equal_to_the_simulation(paper_prepared, logged):
    result, _ = logged
    p = paper_prepared
    tr = simulate(p.model, p.plan, p.start, [np.random.SeedSequence(5)], record=True).trace
    log = read_run(result.path)
    nom = p.plan.nominal
    assert np.array_equal(log.t, nom.t)
    assert np.array_equal(log.desired, nom.desired) and np.array_equal(log.nominal, nom.pose)
    assert np.array_equal(log.u_nominal[:-1], nom.u) and np.array_equal(log.u_nominal[-1], nom.u[-1])
    assert np.array_equal(log.truth, tr.truth[0]) and np.array_equal(log.estimate, tr.estimate[0])
    assert np.array_equal(log.covariance, tr.covariance[0]) and np.array_equal(log.control, tr.control[0])
    assert np.array_equal(log.gain_P, p.plan.gains.P[:-1]) and np.array_equal(log.gain_C, p.plan.gains.C)
    for k in range(nom.t.size):
        ids = np.flatnonzero(tr.heard[0, k])
        assert log.visible[k] == ids.tolist() and log.readings[k] == tr.readings[0, k, ids].tolist()


def test_log_layout_follows_the_contract(logged):
    result, _ = logged
    counts: dict[str, list[int]] = {}
    with open(result.path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        for schema, channel, message in reader.iter_messages():
            assert channel.message_encoding == "json" and schema.encoding == "jsonschema"
            body = json.loads(message.data)
            assert message.log_time == message.publish_time == round(body["t"] * 1e9)
            if "theta" in body:
                assert -np.pi <= body["theta"] < np.pi
            counts.setdefault(channel.topic, []).append(message.log_time)
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        attachments = {a.name: a.data for a in reader.iter_attachments()}
    assert summary is not None and summary.statistics.message_count == 601 * 6 + 600 * 2
    grid = [k * 100_000_000 for k in range(601)]
    for topic in ("/desired", "/nominal", "/truth", "/estimate", "/prior", "/sensors"):
        assert counts[topic] == grid
    assert counts["/control"] == counts["/gain"] == grid[:-1]
    model = meta["rfnoc.model"]
    for key in (
        "wheel_radius",
        "wheel_base",
        "u_max_right",
        "u_max_left",
        "dt",
        "horizon",
        "sensing_range",
        "sensing_peak",
        "noise_model",
        "actuator_noise_mean",
        "actuator_noise_std",
        "measurement_noise_mean",
        "measurement_noise_std",
        "sensors",
        "Q",
        "R",
        "Pf",
        "riccati",
        "estimator",
        "negative_information",
        "detection_model",
    ):
        assert key in model, key
    assert len(json.loads(model["sensors"])) == 25 and model["noise_model"] == "gaussian"
    assert json.loads(model["Q"]) == [[1.0, 0, 0], [0, 1.0, 0], [0, 0, 0.5]]
    scenario = meta["rfnoc.scenario"]
    sensing = json.loads(scenario["json"])["sensing"]
    quartic = {
        "model": "quartic",
        "peak": 1.0,
        "range": 4.0,
        "detection": {"model": "hard", "width": None, "miss": 0.0},
    }
    assert {k: sensing[k] for k in quartic} == quartic  # the resolved scenario, every default filled in
    assert sensing["rss_at_ref"] is None and sensing["offsets"] is None  # the radio's fields, unused
    assert scenario["seed"] == "5"
    assert set(json.loads(meta["rfnoc.summary"]["json"])) == set(METRICS)
    assert attachments == {"paper.yaml": b"name: paper\n"}


def test_metrics_recomputed_from_the_log_equal_the_runs(logged):
    result, _ = logged
    log = read_run(result.path)
    again = recompute_metrics(log)
    for name in METRICS:
        assert np.isclose(again[name], result.metrics[name], rtol=1e-12, atol=1e-15), name
    assert log.summary == result.metrics


def test_same_seed_gives_a_byte_identical_log(paper_prepared, logged, tmp_path):
    result, _ = logged
    again = run(paper_prepared, 5, tmp_path, ("paper.yaml", b"name: paper\n"), viz=False)
    assert again.path.read_bytes() == result.path.read_bytes()


@pytest.mark.parametrize("viz", [False, True])
def test_a_log_written_in_blocks_of_samples_is_the_same_bytes(paper_prepared, tmp_path, monkeypatch, viz):
    """Blocks of 7 samples, and of 100 (601 samples: the last block holds t_N alone, which has no /control),
    write what one block does; with the Foxglove view's messages between a sample's and the next's too."""
    from rfnoc.log import contract

    logs = []
    for block in (10_000, 100, 7):
        monkeypatch.setattr(contract, "BLOCK", block)
        logs.append(run(paper_prepared, 5, tmp_path / str(block), viz=viz).path.read_bytes())
    assert logs[1] == logs[0] and logs[2] == logs[0]


def test_existing_log_is_not_overwritten_silently(paper_prepared, logged):
    result, out = logged
    before = result.path.read_bytes()
    with pytest.raises(LogExists, match="exists"):
        run(paper_prepared, 5, out)
    assert result.path.read_bytes() == before


def test_a_failed_write_leaves_neither_final_nor_part_file(tmp_path):
    path = tmp_path / "x.mcap"
    with pytest.raises(RuntimeError), open_log(path, "test") as w:
        w.message("/control", 0, {"t": 0.0, "uR": 1.0, "uL": 1.0})
        raise RuntimeError("killed mid-write")
    assert list(tmp_path.iterdir()) == []


def _write(w, library: bool, batched: bool, seed: int) -> None:
    """The same calls to the library's writer and to rfnoc's: schemas and channels registered mid-chunk,
    metadata and an attachment between chunks, messages of many sizes over many chunks."""
    rng = np.random.default_rng(seed)
    w.start(profile="", library="rfnoc test")
    w.add_metadata("first", {"a": "1"})
    w.add_attachment(0, 0, "scenario.yaml", "application/yaml", b"name: x\n")
    channels: dict[str, int] = {}
    for k in range(1200):
        batch = []
        for topic in ("/a", "/b", "/c")[: 1 + k % 3] + (("/late",) if k > 600 else ()):
            if topic not in channels:
                channels[topic] = w.register_channel(topic, "json", w.register_schema(topic, "jsonschema", b"{}"))
            data = json.dumps({"k": k, "v": rng.standard_normal(rng.integers(0, 40)).tolist()}).encode()
            batch.append((channels[topic], 1_000_000 * k + int(rng.integers(0, 3)), data))
        if library:
            for cid, t, data in batch:
                w.add_message(cid, t, data, t)
        elif batched:
            w.add_messages(np.array([b[0] for b in batch]), np.array([b[1] for b in batch]), [b[2] for b in batch])
        else:
            for cid, t, data in batch:
                w.add_message(cid, t, data)
        if k == 900:
            w.add_metadata("middle", {"b": "2"})
    w.finish()


@pytest.mark.parametrize("batched", [False, True])
def test_the_log_writer_writes_the_mcap_librarys_bytes(batched):
    """rfnoc's writer (a message at a time, or batches) against mcap's own on the same calls: the same bytes,
    so every reader that opens the library's files opens rfnoc's, CRCs, indexes and summary included."""
    import io

    from mcap.writer import Writer

    from rfnoc.log.mcap_writer import FastWriter

    for seed, chunk in ((0, 64 * 1024), (1, 3000), (2, 50)):  # chunks of many messages, of a few, of one
        theirs, ours = io.BytesIO(), io.BytesIO()
        _write(Writer(theirs, chunk_size=chunk, enable_data_crcs=True), True, False, seed)
        _write(FastWriter(ours, chunk), False, batched, seed)
        assert ours.getvalue() == theirs.getvalue()
