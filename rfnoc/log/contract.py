"""The log contract and its writer: one MCAP file per run, JSON messages, written crash-safely.

The topics, fields and metadata records (:mod:`.records`) are the log contract (docs: the log
contract): other tools read them, so extend, never break. Each writer writes its own ``NAME.XXXXXXXX.part``
(created exclusively, so two writers never share one) with every finished chunk flushed,
and the file takes its final name only when complete, never replacing a log it did not
expect. Reading checks every CRC: a damaged log is refused, never computed on.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from mcap.writer import Writer

from ..files import atomic_path

Array = np.ndarray
NS = 1_000_000_000
CHUNK_BYTES = 64 * 1024

_NUM = {"type": ["number", "null"]}  # null: not finite (a run that blew up)
_ARR = {"type": "array", "items": _NUM}
_POSE = {"t": _NUM, "x": _NUM, "y": _NUM, "theta": _NUM}
TOPICS: dict[str, dict[str, Any]] = {
    "/desired": _POSE,
    "/nominal": {**_POSE, "uR": _NUM, "uL": _NUM},
    "/truth": _POSE,
    "/estimate": {
        **_POSE,
        "P": {**_ARR, "minItems": 9, "maxItems": 9},
        "nis": _NUM,
        "nis_dof": {"type": "integer"},
        "ess": _NUM,
    },  # fmt: skip
    "/prior": {**_POSE, "P": {**_ARR, "minItems": 9, "maxItems": 9}},
    "/sensors": {"t": _NUM, "visible": {"type": "array", "items": {"type": "integer"}}, "z": _ARR},
    "/control": {"t": _NUM, "uR": _NUM, "uL": _NUM},
    "/gain": {"t": _NUM, "P": {**_ARR, "minItems": 9, "maxItems": 9}, "C": {**_ARR, "minItems": 6, "maxItems": 6}},
}


NEWER_TOPICS = ("/prior",)  # topics that logs of earlier versions do not have
PLAN_TOPICS = ("/desired", "/nominal", "/truth")  # absent from a replayed recording's log (NaN when read)


def schema_of(topic: str) -> dict[str, Any]:
    props = TOPICS[topic]
    return {"type": "object", "title": "rfnoc" + topic.replace("/", "."), "properties": props, "required": list(props)}


# Every message's JSON, compact and without NaN (made once: json.dumps builds an encoder per call).
encode_json = json.JSONEncoder(separators=(",", ":"), allow_nan=False).encode


def _dumps(obj: Any) -> bytes:
    return encode_json(obj).encode()


class LogWriter:
    """Write an MCAP log to a stream; see :func:`open_log`."""

    def __init__(self, stream: Any, version: str):
        self._stream = stream
        self._w = Writer(stream, chunk_size=CHUNK_BYTES, enable_data_crcs=True)
        self._w.start(profile="", library=f"rfnoc {version}")
        self._channels: dict[str, int] = {}

    def channel(self, topic: str, schema: dict[str, Any], schema_name: str) -> int:
        sid = self._w.register_schema(schema_name, "jsonschema", _dumps(schema))
        self._channels[topic] = self._w.register_channel(topic, "json", sid)
        return self._channels[topic]

    def message(self, topic: str, t_ns: int, payload: dict[str, Any] | bytes) -> None:
        """A message on ``topic`` (registered on first use with its schema, see :data:`TOPICS`); the payload
        a dict, or its JSON already encoded."""
        if topic not in self._channels:
            self.channel(topic, schema_of(topic), "rfnoc" + topic.replace("/", "."))
        self.raw(topic, t_ns, payload if isinstance(payload, bytes) else _dumps(payload))

    def raw(self, topic: str, t_ns: int, data: bytes) -> None:
        """An already encoded message on a registered channel (log_time = publish_time)."""
        self._w.add_message(self._channels[topic], t_ns, data, t_ns)

    def has_channel(self, topic: str) -> bool:
        return topic in self._channels

    def flush(self) -> None:
        self._stream.flush()

    def metadata(self, name: str, data: dict[str, str]) -> None:
        self._w.add_metadata(name, data)

    def attachment(self, name: str, media_type: str, data: bytes) -> None:
        self._w.add_attachment(0, 0, name, media_type, data)  # times 0: logs stay deterministic

    def finish(self) -> None:
        self._w.finish()


MAGIC = b"\x89MCAP"  # every MCAP file's first bytes


def is_log(path: Path) -> bool:
    """Whether ``path`` holds an MCAP file (by its first bytes, whatever its name); a file that cannot
    be read is taken for what its suffix says, so that reading it says why not."""
    try:
        with open(path, "rb") as f:
            return f.read(len(MAGIC)) == MAGIC
    except OSError:
        return Path(path).suffix.lower() == ".mcap"


@contextmanager
def open_log(path: Path, version: str, force: bool = False) -> Iterator[LogWriter]:
    """Write to a part file of this writer's own (:func:`rfnoc.files.atomic_path`): on success it is
    synced and published as ``path``, on error (or when ``path`` was taken meanwhile) removed."""
    with atomic_path(path, force) as part, open(part, "wb") as f:
        w = LogWriter(f, version)
        yield w
        w.finish()


def part_stem(part: Path) -> str:
    """``NAME`` of a part file ``NAME.mcap.XXXXXXXX.part`` (or an older ``NAME.mcap.part``)."""
    name = part.name.removesuffix(".part")
    stem, _, tail = name.rpartition(".")
    if stem.endswith(".mcap") and len(tail) == 8:
        name = stem
    return name.removesuffix(".mcap")


@dataclass(frozen=True)
class Filtered:
    """What the estimator says beside its estimate, per sample: the NIS of the heard readings
    against the prior (NaN when nothing is heard), the effective sample size (NaN but for a particle
    filter), and the prior itself (after the predict, before the update), ``[N+1, 3]``, ``[N+1, 3, 3]``."""

    nis: Array
    ess: Array
    prior: Array
    prior_covariance: Array


def write_run(
    w: LogWriter,
    t: Array,
    desired: Array | None,
    nominal: Array | None,
    u_nominal: Array | None,
    truth: Array | None,
    estimate: Array,
    covariance: Array,
    heard: Array,
    readings: Array,
    control: Array,
    gain_P: Array | None,
    gain_C: Array | None,
    filtered: Filtered,
    extra_topics: dict[str, tuple[str, dict[str, Any]]] | None = None,
    extra: Callable[[int], Iterable[tuple[str, dict[str, Any] | bytes]]] | None = None,
) -> None:
    """Write one run's analysis topics, one message per topic per sample, in time order.

    ``extra_topics`` (topic -> schema name, JSON schema) and ``extra(k)`` add channels, written
    after the analysis messages of each sample (the Foxglove view, see :mod:`rfnoc.viz`).

    ``u_nominal`` and ``control`` have N rows; the nominal's input at t_N repeats the
    last one (it is held), while /control and /gain stop at t_N-1, the last sample
    at which an input is applied. A replayed recording has no plan (``desired``, ``nominal``,
    ``u_nominal``, the gains None: no /desired, /nominal, /gain) and maybe no ``truth`` (no /truth).
    """
    N = control.shape[0]
    planned, scored = nominal is not None, truth is not None
    rows = {
        "t": _json_rows(t),
        "estimate": _json_rows(estimate),
        "cov": _json_rows(covariance.reshape(-1, 9)),
        "control": _json_rows(control),
    }
    if nominal is not None:
        assert desired is not None and u_nominal is not None and gain_P is not None and gain_C is not None
        held = np.vstack([u_nominal, u_nominal[-1:]])
        rows.update(desired=_json_rows(desired), nominal=_json_rows(nominal), u_nom=_json_rows(held),
                    gP=_json_rows(gain_P[:N].reshape(-1, 9)), gC=_json_rows(gain_C.reshape(-1, 6)))  # fmt: skip
    if truth is not None:
        rows["truth"] = _json_rows(truth)
    rows.update(nis=_json_rows(filtered.nis), ess=_json_rows(filtered.ess), prior=_json_rows(filtered.prior),
                    prior_cov=_json_rows(filtered.prior_covariance.reshape(-1, 9)))  # fmt: skip
    ids = np.arange(heard.shape[1])
    for topic, (name, schema) in (extra_topics or {}).items():
        w.channel(topic, schema, name)
    for k in range(t.size):
        tk, ns, e = rows["t"][k], int(round(t[k] * NS)), rows["estimate"][k]
        if planned:
            d, n, u = rows["desired"][k], rows["nominal"][k], rows["u_nom"][k]
            w.message("/desired", ns, {"t": tk, "x": d[0], "y": d[1], "theta": d[2]})
            w.message("/nominal", ns, {"t": tk, "x": n[0], "y": n[1], "theta": n[2], "uR": u[0], "uL": u[1]})
        if scored:
            q = rows["truth"][k]
            w.message("/truth", ns, {"t": tk, "x": q[0], "y": q[1], "theta": q[2]})
        vis = ids[heard[k]]
        est = {"t": tk, "x": e[0], "y": e[1], "theta": e[2], "P": rows["cov"][k]}
        w.message("/estimate", ns, {**est, "nis": rows["nis"][k], "nis_dof": int(vis.size), "ess": rows["ess"][k]})
        pr = rows["prior"][k]
        w.message("/prior", ns, {"t": tk, "x": pr[0], "y": pr[1], "theta": pr[2], "P": rows["prior_cov"][k]})
        w.message("/sensors", ns, {"t": tk, "visible": vis.tolist(), "z": _json_rows(readings[k, vis])})
        if k < N:
            c = rows["control"][k]
            w.message("/control", ns, {"t": tk, "uR": c[0], "uL": c[1]})
            if planned:
                w.message("/gain", ns, {"t": tk, "P": rows["gP"][k], "C": rows["gC"][k]})
        if extra is not None:
            for topic, payload in extra(k):
                w.message(topic, ns, payload)
        w.flush()


def _json_rows(a: Array) -> Any:
    """``a.tolist()``, with NaN and infinities as null (JSON has neither; the reader gives NaN back)."""
    if np.all(np.isfinite(a)):
        return a.tolist()
    out = a.astype(object)
    out[~np.isfinite(a)] = None
    return out.tolist()
