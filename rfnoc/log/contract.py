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
from itertools import chain
from pathlib import Path
from typing import Any

import numpy as np
import orjson

from ..files import atomic_path
from .mcap_writer import FastWriter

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
        self._w = FastWriter(stream, CHUNK_BYTES)
        self._w.start(profile="", library=f"rfnoc {version}")
        self._channels: dict[str, int] = {}

    def channel(self, topic: str, schema: dict[str, Any], schema_name: str) -> int:
        sid = self._w.register_schema(schema_name, "jsonschema", _dumps(schema))
        self._channels[topic] = self._w.register_channel(topic, "json", sid)
        return self._channels[topic]

    def channel_id(self, topic: str) -> int:
        """``topic``'s channel, registered on first use with its schema (see :data:`TOPICS`)."""
        if topic not in self._channels:
            self.channel(topic, schema_of(topic), "rfnoc" + topic.replace("/", "."))
        return self._channels[topic]

    def message(self, topic: str, t_ns: int, payload: dict[str, Any] | bytes) -> None:
        """A message on ``topic`` (see :meth:`channel_id`); the payload a dict, or its JSON already encoded."""
        self._w.add_message(self.channel_id(topic), t_ns, payload if isinstance(payload, bytes) else _dumps(payload))

    def messages(self, channels: Array, times: Array, payloads: list[bytes]) -> None:
        """Messages in this order, on registered channels (:meth:`channel_id`), their JSON encoded."""
        self._w.add_messages(channels, times, payloads)

    def raw(self, topic: str, t_ns: int, data: bytes) -> None:
        """An already encoded message on a registered channel (log_time = publish_time)."""
        self._w.add_message(self._channels[topic], t_ns, data)

    def has_channel(self, topic: str) -> bool:
        return topic in self._channels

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
    assert t.size == N + 1
    for topic, (name, schema) in (extra_topics or {}).items():
        w.channel(topic, schema, name)
    ns = np.round(t * NS).astype(np.int64)
    held = None if u_nominal is None else np.vstack([u_nominal, u_nominal[-1:]])
    for a in range(0, N + 1, BLOCK):  # a block of samples at a time, so a long replay's texts fit in memory
        s, c = slice(a, a + BLOCK), slice(a, min(a + BLOCK, N))
        topics = _texts(t[s], _part(desired, s), _part(nominal, s), _part(held, s), _part(truth, s), estimate[s],
                        covariance[s], heard[s], readings[s], control[c], _part(gain_P, c), _part(gain_C, c),
                        filtered.nis[s], filtered.ess[s], filtered.prior[s], filtered.prior_covariance[s])  # fmt: skip
        order = [tp for tp in ("/desired", "/nominal", "/truth", "/estimate", "/prior", "/sensors") if tp in topics]
        every = order + [tp for tp in ("/control", "/gain") if tp in topics]  # these stop at t_N-1
        ids = [w.channel_id(tp) for tp in every]
        n, m = t[s].size, control[c].shape[0]  # m = n, or n - 1 in the block that holds t_N
        if extra is None:  # sample by sample, each sample's topics in order
            by_sample = zip(*(topics[tp] for tp in every), strict=False)
            data = [*chain.from_iterable(by_sample), *(topics[tp][m] for tp in order if m < n)]
            channels = np.r_[np.tile(ids, m), ids[: len(order) * (n - m)]]
            times = np.r_[np.repeat(ns[c], len(every)), np.repeat(ns[a + m : a + n], len(order))]
            w.messages(channels, times, data)
            continue
        chans, samples, data = [], [], []
        for k in range(n):
            own = [(cid, topics[tp][k]) for tp, cid in zip(every if k < m else order, ids, strict=False)]
            more = [(w.channel_id(tp), p if isinstance(p, bytes) else _dumps(p)) for tp, p in extra(a + k)]
            for cid, payload in own + more:
                chans.append(cid)
                samples.append(a + k)
                data.append(payload)
        w.messages(np.array(chans), ns[samples], data)


BLOCK = 8192  # samples


def _part(x: Array | None, rows: slice) -> Array | None:
    return None if x is None else x[rows]


def _texts(
    t: Array, desired: Array | None, nominal: Array | None, held: Array | None, truth: Array | None,
    estimate: Array, covariance: Array, heard: Array, readings: Array, control: Array, gain_P: Array | None,
    gain_C: Array | None, nis: Array, ess: Array, prior: Array, prior_covariance: Array,
) -> dict[str, list[bytes]]:  # fmt: skip
    """Each topic's messages on these samples (/control and /gain on those that have an input). Made by
    formatting the numbers' texts, which orjson writes a column at a time (NaN and infinities null, as
    encode_json of the message's dict with them None); a dict per message costs 10x."""
    tt = _numbers(t)
    topics: dict[str, list[bytes]] = {}
    if nominal is not None:
        assert desired is not None and held is not None and gain_P is not None and gain_C is not None
        topics["/desired"] = _messages(_POSE_TEXT, tt, *_columns(desired))
        topics["/nominal"] = _messages(_POSE_TEXT[:-1] + b',"uR":%s,"uL":%s}', tt, *_columns(nominal), *_columns(held))
        topics["/gain"] = _messages(b'{"t":%s,"P":[%s],"C":[%s]}', tt, _joined(gain_P.reshape(-1, 9)),
                                    _joined(gain_C.reshape(-1, 6)))  # fmt: skip
    if truth is not None:
        topics["/truth"] = _messages(_POSE_TEXT, tt, *_columns(truth))
    dof = np.sum(heard, axis=1).tolist()
    topics["/estimate"] = _messages(_POSE_TEXT[:-1] + b',"P":[%s],"nis":%s,"nis_dof":%d,"ess":%s}', tt,
                                    *_columns(estimate), _joined(covariance.reshape(-1, 9)), _numbers(nis), dof,
                                    _numbers(ess))  # fmt: skip
    topics["/prior"] = _messages(_POSE_TEXT[:-1] + b',"P":[%s]}', tt, *_columns(prior),
                                 _joined(prior_covariance.reshape(-1, 9)))  # fmt: skip
    topics["/sensors"] = _messages(b'{"t":%s,"visible":[%s],"z":[%s]}', tt, *_heard_texts(heard, readings))
    topics["/control"] = _messages(b'{"t":%s,"uR":%s,"uL":%s}', tt, *_columns(control))
    return topics


_POSE_TEXT = b'{"t":%s,"x":%s,"y":%s,"theta":%s}'


def _numbers(a: Array) -> list[bytes]:
    """Each element's JSON text (C order), null where not finite."""
    flat = np.ascontiguousarray(a, dtype=np.float64).ravel()
    return orjson.dumps(flat, option=orjson.OPT_SERIALIZE_NUMPY)[1:-1].split(b",") if flat.size else []


def _columns(a: Array) -> list[list[bytes]]:
    """``a [N, m]``'s texts, as m columns."""
    return [_numbers(a[:, i]) for i in range(a.shape[1])]


def _joined(a: Array) -> list[bytes]:
    """``a [N, m]``'s rows, each its texts joined by commas (a JSON array's inside)."""
    rows = np.ascontiguousarray(a, dtype=np.float64)
    return orjson.dumps(rows, option=orjson.OPT_SERIALIZE_NUMPY)[2:-2].split(b"],[") if rows.size else []


def _heard_texts(heard: Array, readings: Array) -> tuple[list[bytes], list[bytes]]:
    """Per sample, the heard sensors' indices and their readings, each joined by commas."""
    rows, cols = np.nonzero(heard)
    ids, z = [str(j).encode() for j in cols.tolist()], _numbers(readings[rows, cols])
    ends = np.cumsum(np.sum(heard, axis=1)).tolist()
    starts = [0, *ends[:-1]]
    spans = list(zip(starts, ends, strict=True))
    return [b",".join(ids[a:b]) for a, b in spans], [b",".join(z[a:b]) for a, b in spans]


def _messages(template: bytes, *columns: list[Any]) -> list[bytes]:
    """One message per row of the columns (as many as the shortest: /control's N beside t's N+1)."""
    return [template % row for row in zip(*columns, strict=False)]
