"""Foxglove channels: every message valid against its schema, frames and times equal to the analysis topics."""

import json

import numpy as np
import pytest
from jsonschema import Draft202012Validator
from mcap.reader import make_reader
from typer.testing import CliRunner

from rfnoc.cli import app
from rfnoc.experiment import prepare, run
from rfnoc.log import read_run
from rfnoc.scenario import validate_data
from rfnoc.viz import SCHEMAS, TOPICS

from .conftest import CONFIGS, ROOT, scenario_dict

runner = CliRunner()


def messages(path):
    out: dict[str, list] = {}
    with open(path, "rb") as f:
        for schema, channel, msg in make_reader(f).iter_messages():
            out.setdefault(channel.topic, []).append((schema, msg.log_time, json.loads(msg.data)))
    return out


@pytest.fixture(scope="module", params=["paper", "sparse"])
def viz_log(request, tmp_path_factory):
    p = prepare(validate_data(scenario_dict(request.param)))
    path = run(p, 1, tmp_path_factory.mktemp("viz"), viz=True).path
    return path, messages(path), read_run(path)


def test_schemas_are_valid_json_schemas():
    for schema in SCHEMAS.values():
        Draft202012Validator.check_schema(schema)


def test_every_viz_message_validates_against_its_foxglove_schema(viz_log):
    _, msgs, _ = viz_log
    for topic, name in TOPICS.items():
        validator = Draft202012Validator(SCHEMAS[name])
        assert msgs.get(topic), topic
        for schema, _, body in msgs[topic]:
            assert schema.name == name and schema.encoding == "jsonschema"
            errors = list(validator.iter_errors(body))
            assert not errors, (topic, errors[0].message)


def test_frames_and_poses_equal_the_analysis_topics(viz_log):
    _, msgs, log = viz_log
    times = [t for _, t, _ in msgs["/truth"]]
    for topic in ("/tf", "/pose/truth", "/pose/estimate", "/pose/nominal", "/scene", "/metrics"):
        assert [t for _, t, _ in msgs[topic]] == times, topic
    for (_, t, tf), truth, est in zip(msgs["/tf"], log.truth, log.estimate, strict=True):
        robot, estimate = tf["transforms"]
        assert (robot["parent_frame_id"], robot["child_frame_id"]) == ("world", "robot")
        assert estimate["child_frame_id"] == "estimate"
        assert robot["timestamp"]["sec"] * 10**9 + robot["timestamp"]["nsec"] == t
        for frame, pose in ((robot, truth), (estimate, est)):
            assert np.allclose([frame["translation"]["x"], frame["translation"]["y"]], pose[:2], atol=5e-5)
            q = frame["rotation"]
            assert np.isclose(2 * np.arctan2(q["z"], q["w"]), pose[2], atol=3e-4) or np.isclose(
                abs(2 * np.arctan2(q["z"], q["w"]) - pose[2]), 2 * np.pi, atol=3e-4
            )
    for name, arr in (("truth", log.truth), ("estimate", log.estimate), ("nominal", log.nominal)):
        xy = np.array([[m["pose"]["position"]["x"], m["pose"]["position"]["y"]] for _, _, m in msgs[f"/pose/{name}"]])
        assert np.allclose(xy, arr[:, :2], atol=5e-5)


def test_the_scene_lights_the_sensors_heard_and_resends_the_static_field(viz_log):
    _, msgs, log = viz_log
    sensors = np.asarray(log.model["sensors"])
    static_times = []
    for k, (_, t, scene) in enumerate(msgs["/scene"]):
        by_id = {e["id"]: e for e in scene["entities"]}
        lit = np.array([[s["pose"]["position"]["x"], s["pose"]["position"]["y"]] for s in by_id["heard"]["spheres"]])
        assert np.allclose(lit.reshape(-1, 2), sensors[log.visible[k]], atol=1e-4)
        if "sensors" in by_id:
            static_times.append(t)
            assert len(by_id["sensors"]["spheres"]) == len(sensors)
            assert [x["text"] for x in by_id["sensors"]["texts"]] == [str(j) for j in range(len(sensors))]
            assert by_id["sensing-range"]["frame_id"] == "robot" and by_id["sensing-range"]["frame_locked"]
            assert by_id["sensing-range"]["cylinders"][0]["size"]["x"] == 2 * log.model["sensing_range"]
            assert {"desired-path", "nominal-path"} <= set(by_id)
    assert static_times[0] == 0 and set(np.diff(static_times)) == {10**9}  # every second


def test_events_follow_the_blind_spells(viz_log):
    path, msgs, log = viz_log
    heard = np.array([len(v) for v in log.visible])
    starts = [k for k in range(len(heard)) if heard[k] == 0 and (k == 0 or heard[k - 1] > 0)]
    ends = [k for k in range(1, len(heard)) if heard[k] > 0 and heard[k - 1] == 0]
    events = msgs.get("/events", [])
    blind = [t for _, t, e in events if e["message"].startswith("blind")]
    again = [t for _, t, e in events if e["message"].startswith("hearing again")]
    assert blind == [k * 10**8 for k in starts] and again == [k * 10**8 for k in ends]
    assert all(e["level"] == 3 for _, _, e in events if e["message"].startswith("blind"))  # WARNING
    if "sparse" in path.name:
        assert starts  # the sparse field does leave the robot blind


def test_no_viz_logs_hold_no_viz_channels(tmp_path):
    res = runner.invoke(app, ["run", str(CONFIGS / "paper.yaml"), "--out", str(tmp_path), "--no-viz"])
    assert res.exit_code == 0
    assert not set(messages(tmp_path / "paper-seed1.mcap")) & set(TOPICS)
    out = tmp_path / "s"
    res = runner.invoke(app, ["sweep", str(CONFIGS / "paper.yaml"), "--range", "4", "--seeds", "1", "--workers", "1",
                              "--out", str(out)])  # fmt: skip
    assert res.exit_code == 0
    (log,) = (out / "logs").iterdir()
    assert not set(messages(log)) & set(TOPICS)  # sweeps default to --no-viz
    res = runner.invoke(app, ["sweep", str(CONFIGS / "paper.yaml"), "--range", "4", "--seeds", "1", "--workers", "1",
                              "--out", str(tmp_path / "s2"), "--viz"])  # fmt: skip
    (log,) = (tmp_path / "s2" / "logs").iterdir()
    assert set(TOPICS) - {"/events"} <= set(messages(log))


def test_the_layout_names_topics_the_log_has():
    layout = json.loads((ROOT / "docs" / "foxglove-layout.json").read_text())
    text = json.dumps(layout["configById"])
    for path in ("/metrics.error_nominal", "/metrics.heard", "/scene", "/events"):
        assert path in text
    for config in layout["configById"].values():
        for series in config.get("paths", []):
            topic, field = series["value"].split(".")
            assert topic in TOPICS and field in SCHEMAS[TOPICS[topic]]["properties"], series["value"]
