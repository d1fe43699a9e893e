"""Foxglove channels for a run log: the experiment in Foxglove's 3D panel with no setup.

Extra channels beside the analysis topics (which stay as the log contract says), JSON
encoded with Foxglove's well-known schemas by their exact names:

- ``/tf`` (foxglove.FrameTransforms): world -> robot (truth) and world -> estimate;
- ``/pose/truth``, ``/pose/estimate``, ``/pose/nominal`` (foxglove.PoseInFrame);
- ``/scene`` (foxglove.SceneUpdate): sensors with id labels, desired and nominal paths
  (static: re-sent every second so a seek shows them), the sensing range as a disk that
  follows the robot, the sensors heard lit with lines to them, the 2-sigma ellipse;
- ``/events`` (foxglove.Log): going blind and hearing again, wheel saturation, EKF faults;
- ``/metrics`` (rfnoc.Metrics): per-sample tracking and estimate errors and sensors heard,
  for Plot panels.

The schemas below follow Foxglove's published definitions (field names, types, enums);
the tests validate every message against them.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from .core.kinematics import wrap_angle
from .log import encode_json

Array = np.ndarray
NS = 1_000_000_000
STATIC_EVERY = 1.0  # s between re-sends of the static entities
PATH_STEP = 0.5  # s between the points drawn of the desired and nominal paths

# ---------------------------------------------------------------- schemas

_NUM = {"type": "number"}


def _obj(props: dict[str, Any], title: str | None = None, required: list[str] | None = None) -> dict[str, Any]:
    out: dict[str, Any] = {"type": "object", "properties": props, "additionalProperties": False}
    out["required"] = list(props) if required is None else required
    if title:
        out["title"] = title
    return out


TIME = _obj({"sec": {"type": "integer", "minimum": 0}, "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}})
DURATION = _obj({"sec": {"type": "integer"}, "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}})
VECTOR3 = _obj({"x": _NUM, "y": _NUM, "z": _NUM}, "foxglove.Vector3")
POINT3 = _obj({"x": _NUM, "y": _NUM, "z": _NUM}, "foxglove.Point3")
QUATERNION = _obj({"x": _NUM, "y": _NUM, "z": _NUM, "w": _NUM}, "foxglove.Quaternion")
COLOR = _obj({k: {"type": "number", "minimum": 0, "maximum": 1} for k in "rgba"}, "foxglove.Color")
POSE = _obj({"position": VECTOR3, "orientation": QUATERNION}, "foxglove.Pose")

FRAME_TRANSFORM = _obj(
    {"timestamp": TIME, "parent_frame_id": {"type": "string"}, "child_frame_id": {"type": "string"},
     "translation": VECTOR3, "rotation": QUATERNION},
    "foxglove.FrameTransform",
)  # fmt: skip
SPHERE = _obj({"pose": POSE, "size": VECTOR3, "color": COLOR}, "foxglove.SpherePrimitive")
CYLINDER = _obj(
    {"pose": POSE, "size": VECTOR3, "bottom_scale": _NUM, "top_scale": _NUM, "color": COLOR},
    "foxglove.CylinderPrimitive",
)
LINE_TYPE = {"title": "foxglove.LineType", "oneOf": [{"title": n, "const": i} for i, n in
                                                      enumerate(("LINE_STRIP", "LINE_LOOP", "LINE_LIST"))]}  # fmt: skip
LINE = _obj(
    {"type": LINE_TYPE, "pose": POSE, "thickness": _NUM, "scale_invariant": {"type": "boolean"},
     "points": {"type": "array", "items": POINT3}, "color": COLOR, "colors": {"type": "array", "items": COLOR},
     "indices": {"type": "array", "items": {"type": "integer", "minimum": 0}}},
    "foxglove.LinePrimitive",
    required=["type", "pose", "thickness", "scale_invariant", "points", "color", "colors", "indices"],
)  # fmt: skip
TEXT = _obj(
    {"pose": POSE, "billboard": {"type": "boolean"}, "font_size": _NUM, "scale_invariant": {"type": "boolean"},
     "color": COLOR, "text": {"type": "string"}},
    "foxglove.TextPrimitive",
)  # fmt: skip
_LISTS = ("arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts", "models")
ENTITY = _obj(
    {"timestamp": TIME, "frame_id": {"type": "string"}, "id": {"type": "string"}, "lifetime": DURATION,
     "frame_locked": {"type": "boolean"},
     "metadata": {"type": "array", "items": _obj({"key": {"type": "string"}, "value": {"type": "string"}})},
     "arrows": {"type": "array", "maxItems": 0}, "cubes": {"type": "array", "maxItems": 0},
     "spheres": {"type": "array", "items": SPHERE}, "cylinders": {"type": "array", "items": CYLINDER},
     "lines": {"type": "array", "items": LINE}, "triangles": {"type": "array", "maxItems": 0},
     "texts": {"type": "array", "items": TEXT}, "models": {"type": "array", "maxItems": 0}},
    "foxglove.SceneEntity",
)  # fmt: skip
DELETION = _obj(
    {"timestamp": TIME, "type": {"oneOf": [{"title": "MATCHING_ID", "const": 0}, {"title": "ALL", "const": 1}]},
     "id": {"type": "string"}},
    "foxglove.SceneEntityDeletion",
)  # fmt: skip
LOG_LEVELS = {"UNKNOWN": 0, "DEBUG": 1, "INFO": 2, "WARNING": 3, "ERROR": 4, "FATAL": 5}

SCHEMAS: dict[str, dict[str, Any]] = {
    "foxglove.FrameTransforms": _obj({"transforms": {"type": "array", "items": FRAME_TRANSFORM}}),
    "foxglove.PoseInFrame": _obj({"timestamp": TIME, "frame_id": {"type": "string"}, "pose": POSE}),
    "foxglove.SceneUpdate": _obj(
        {"deletions": {"type": "array", "items": DELETION}, "entities": {"type": "array", "items": ENTITY}}
    ),
    "foxglove.Log": _obj(
        {
            "timestamp": TIME,
            "level": {"title": "foxglove.LogLevel", "oneOf": [{"title": n, "const": v} for n, v in LOG_LEVELS.items()]},
            "message": {"type": "string"},
            "name": {"type": "string"},
            "file": {"type": "string"},
            "line": {"type": "integer", "minimum": 0},
        },
    ),  # fmt: skip
    "rfnoc.Metrics": _obj(
        {
            "t": _NUM,
            "error_nominal": _NUM,
            "error_desired": _NUM,
            "estimate_error": _NUM,
            "heading_error": _NUM,
            "heard": {"type": "integer", "minimum": 0},
            "sigma_position": _NUM,
        },
    ),  # fmt: skip
}
for name, schema in SCHEMAS.items():
    schema["title"] = name

TOPICS = {
    "/tf": "foxglove.FrameTransforms",
    "/pose/truth": "foxglove.PoseInFrame",
    "/pose/estimate": "foxglove.PoseInFrame",
    "/pose/nominal": "foxglove.PoseInFrame",
    "/scene": "foxglove.SceneUpdate",
    "/events": "foxglove.Log",
    "/metrics": "rfnoc.Metrics",
}

# ---------------------------------------------------------------- messages


def _time(ns: int) -> dict[str, int]:
    return {"sec": ns // NS, "nsec": ns % NS}


def _r(v: float) -> float:
    return round(float(v), 4)  # 0.1 mm: plenty for a view, and it keeps the log small


def _quat(theta: float) -> dict[str, float]:
    return {"x": 0.0, "y": 0.0, "z": _r(np.sin(theta / 2)), "w": _r(np.cos(theta / 2))}


def _pose(x: float, y: float, theta: float = 0.0, *, z: float = 0.0) -> dict[str, Any]:
    return {"position": {"x": _r(x), "y": _r(y), "z": _r(z)}, "orientation": _quat(theta)}


def _color(r: float, g: float, b: float, a: float = 1.0) -> dict[str, float]:
    return {"r": r, "g": g, "b": b, "a": a}


def _entity(ns: int, eid: str, frame: str = "world", locked: bool = False, **prims: list[Any]) -> dict[str, Any]:
    e: dict[str, Any] = {"timestamp": _time(ns), "frame_id": frame, "id": eid, "lifetime": {"sec": 0, "nsec": 0},
                         "frame_locked": locked, "metadata": []}  # fmt: skip
    e.update({k: prims.get(k, []) for k in _LISTS})
    return e


def _line(points: Array, kind: int, color: dict[str, float], thickness: float = 0.04) -> dict[str, Any]:
    return {"type": kind, "pose": _pose(0.0, 0.0), "thickness": thickness, "scale_invariant": False,
            "points": [{"x": _r(p[0]), "y": _r(p[1]), "z": 0.0} for p in points], "color": color,
            "colors": [], "indices": []}  # fmt: skip


GREY, ORANGE, RED, GREEN, BLUE = (_color(0.55, 0.55, 0.55), _color(1.0, 0.6, 0.0), _color(0.85, 0.1, 0.1),
                                  _color(0.1, 0.65, 0.2), _color(0.12, 0.45, 0.8))  # fmt: skip


@dataclass(frozen=True)
class RunView:
    """What the viz channels are drawn from: one run's arrays on the sample grid."""

    t: Array
    desired: Array
    nominal: Array
    truth: Array
    estimate: Array
    covariance: Array
    heard: Array  # [N+1, S] bool
    saturated: Array  # [N] bool
    sensors: Array
    sensing_range: float
    status: str
    reason: str
    sensor_ids: list[str] | None = None  # the labels (default: the indices)


class Painter:
    """Builds the viz messages of one run, sample by sample; what does not change is built once."""

    def __init__(self, v: RunView):
        self.v = v
        # Rounded once for the whole run (0.1 mm, 1e-4 of a quaternion): cheap messages, small logs.
        arrays = {"truth": v.truth, "estimate": v.estimate, "nominal": v.nominal}
        self.poses = {name: np.round(a[:, :2], 4).tolist() for name, a in arrays.items()}
        self.quats = {
            name: np.round(np.column_stack([np.sin(a[:, 2] / 2), np.cos(a[:, 2] / 2)]), 4).tolist()
            for name, a in arrays.items()
        }
        self.ns = [int(round(t * NS)) for t in v.t]
        self.finite = np.isfinite(np.hstack([v.truth, v.estimate, v.covariance.reshape(-1, 9)])).all(axis=1)
        # The static entities change only in their stamps: encoded once, the stamps put in when sent.
        self.static = encode_json(static_entities(v, 0))[1:-1]
        self.static_every = max(1, int(round(STATIC_EVERY / (v.t[1] - v.t[0]))))
        self.sensor_poses = [_pose(float(x), float(y), z=0.05) for x, y in v.sensors]
        self.ellipses = _ellipses(v.covariance, self.finite)
        e = v.truth - v.estimate
        self.metrics = np.round(np.column_stack([
            np.hypot(*(v.truth[:, :2] - v.nominal[:, :2]).T), np.hypot(*(v.truth[:, :2] - v.desired[:, :2]).T),
            np.hypot(e[:, 0], e[:, 1]), wrap_angle(e[:, 2]),
            np.sqrt(np.maximum(v.covariance[:, 0, 0] + v.covariance[:, 1, 1], 0.0)),
        ]), 4).tolist()  # fmt: skip

    def _pose(self, name: str, k: int) -> dict[str, Any]:
        (x, y), (qz, qw) = self.poses[name][k], self.quats[name][k]
        return {"position": {"x": x, "y": y, "z": 0.0}, "orientation": {"x": 0.0, "y": 0.0, "z": qz, "w": qw}}

    def messages(self, k: int) -> Iterator[tuple[str, dict[str, Any] | bytes]]:
        """The viz messages of sample k, as (topic, payload: a dict, or its JSON); only the events once a
        run is not finite (Foxglove's schemas have no null, and there is nothing to draw)."""
        v, ns = self.v, self.ns[k]
        stamp = _time(ns)
        if not self.finite[k]:
            yield from self._events(stamp, k)
            return
        poses = {name: self._pose(name, k) for name in ("truth", "estimate", "nominal")}
        yield "/tf", {"transforms": [
            {"timestamp": stamp, "parent_frame_id": "world", "child_frame_id": child,
             "translation": poses[name]["position"], "rotation": poses[name]["orientation"]}
            for child, name in (("robot", "truth"), ("estimate", "estimate"))
        ]}  # fmt: skip
        for name in ("truth", "estimate", "nominal"):
            yield f"/pose/{name}", {"timestamp": stamp, "frame_id": "world", "pose": poses[name]}

        heard = np.flatnonzero(v.heard[k])
        tx, ty = self.poses["truth"][k]
        size = {"x": 0.45, "y": 0.45, "z": 0.45}
        lit = [{"pose": self.sensor_poses[j], "size": size, "color": ORANGE} for j in heard]
        links = np.array([p for j in heard for p in ((tx, ty), v.sensors[j])]).reshape(-1, 2)
        lines = [_line(links, 2, ORANGE, 0.02)] if heard.size else []
        major, minor, angle = self.ellipses[k]
        ex, ey = self.poses["estimate"][k]
        ellipse = {"pose": _pose(ex, ey, angle), "size": {"x": major, "y": minor, "z": 0.01},
                   "color": _color(0.1, 0.65, 0.2, 0.35)}  # fmt: skip
        moving = encode_json([_entity(ns, "heard", spheres=lit, lines=lines),
                          _entity(ns, "covariance-2sigma", spheres=[ellipse])])[1:-1]  # fmt: skip
        if k % self.static_every == 0:
            moving = self.static.replace(_STAMP_0, encode_json({"timestamp": stamp})[1:-1]) + "," + moving
        yield "/scene", f'{{"deletions":[],"entities":[{moving}]}}'.encode()

        m = self.metrics[k]
        yield "/metrics", {"t": float(v.t[k]), "error_nominal": m[0], "error_desired": m[1], "estimate_error": m[2],
                           "heading_error": m[3], "heard": int(heard.size), "sigma_position": m[4]}  # fmt: skip
        yield from self._events(stamp, k)

    def _events(self, stamp: dict[str, int], k: int) -> Iterator[tuple[str, dict[str, Any]]]:
        for level, text in events(self.v, k):
            yield "/events", {"timestamp": stamp, "level": LOG_LEVELS[level], "message": text, "name": "rfnoc",
                              "file": "", "line": 0}  # fmt: skip


def _ellipses(covariance: Array, finite: Array) -> list[tuple[float, float, float]]:
    """Per sample, the 2-sigma ellipse of the position's covariance: its diameters (2 x 2 sigma) along the
    major and minor axes, rounded, and the direction of the major axis (rows not finite: unused)."""
    c = np.where(finite[:, None, None], covariance[:, :2, :2], np.eye(2))
    vals, vecs = np.linalg.eigh(c)
    axes = 4.0 * np.sqrt(np.maximum(vals, 0.0))
    angle = np.arctan2(vecs[:, 1, 1], vecs[:, 0, 1])
    rows = zip(axes[:, 1].tolist(), axes[:, 0].tolist(), angle.tolist(), strict=True)
    return [(_r(a), _r(b), c) for a, b, c in rows]


_STAMP_0 = '"timestamp":{"sec":0,"nsec":0}'  # as the static entities are built, and encoded once


def static_entities(v: RunView, ns: int) -> list[dict[str, Any]]:
    """Sensors with their ids, the desired and nominal paths, the sensing-range disk (in the robot frame)."""
    step = max(1, int(round(PATH_STEP / (v.t[1] - v.t[0]))))
    idx = np.r_[np.arange(0, v.t.size, step), v.t.size - 1]
    xy = [(float(x), float(y)) for x, y in v.sensors]
    sensors = [{"pose": _pose(x, y), "size": {"x": 0.25, "y": 0.25, "z": 0.25}, "color": GREY} for x, y in xy]
    ids = v.sensor_ids or [str(j) for j in range(len(xy))]
    labels = [{"pose": _pose(x, y + 0.45, z=0.1), "billboard": True, "font_size": 14.0, "scale_invariant": True,
               "color": GREY, "text": ids[j]} for j, (x, y) in enumerate(xy)]  # fmt: skip
    disk = {"pose": _pose(0.0, 0.0), "size": {"x": 2 * v.sensing_range, "y": 2 * v.sensing_range, "z": 0.01},
            "bottom_scale": 1.0, "top_scale": 1.0, "color": _color(1.0, 0.6, 0.0, 0.12)}  # fmt: skip
    return [
        _entity(ns, "sensors", spheres=sensors, texts=labels),
        _entity(ns, "desired-path", lines=[_line(v.desired[idx, :2], 0, GREY, 0.03)]),
        _entity(ns, "nominal-path", lines=[_line(v.nominal[idx, :2], 0, BLUE, 0.04)]),
        _entity(ns, "sensing-range", frame="robot", locked=True, cylinders=[disk]),  # follows the robot
    ]


def events(v: RunView, k: int) -> list[tuple[str, str]]:
    """What changed at sample k: blind / hearing again, saturation on / off, the run's fault."""
    out = []
    n = int(v.heard[k].sum())
    before = int(v.heard[k - 1].sum()) if k > 0 else None
    if n == 0 and (before is None or before > 0):
        out.append(("WARNING", "blind: no sensor heard; the estimate runs on prediction alone"))
    elif n > 0 and before == 0:
        out.append(("INFO", f"hearing again: {n} sensor{'s' if n > 1 else ''}"))
    if k < v.saturated.size:
        was = bool(v.saturated[k - 1]) if k > 0 else False
        if v.saturated[k] and not was:
            out.append(("WARNING", "wheel saturation: the command is clipped at its limit"))
        elif was and not v.saturated[k]:
            out.append(("INFO", "wheel saturation ended"))
    if k == v.t.size - 1 and v.status != "ok":
        out.append(("ERROR", f"run {v.status}: {v.reason}"))
    if k == 0:
        out.insert(0, ("INFO", f"start: {n} sensors heard, sensing range {v.sensing_range:g} m"))
    return out
