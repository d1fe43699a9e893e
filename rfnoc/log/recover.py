"""Salvaging the complete samples of a log that a crash cut short."""

from __future__ import annotations

import json
from pathlib import Path

from mcap.exceptions import EndOfFile
from mcap.records import Attachment, Channel, Message, Metadata, Schema
from mcap.stream_reader import CRCValidationError

from .contract import NEWER_TOPICS, NS, TOPICS, open_log
from .reading import _checked_records


def recover(part: Path, out: Path, version: str, force: bool = False) -> tuple[int, float, str]:
    """Salvage a log cut short (a ``.part`` left by a crash) into a complete log at ``out``.

    Keeps the samples t_0 .. t_k that are complete on every analysis topic, read from
    chunks whose CRC checks; it stops at the first chunk that fails its check, the first
    sample missing on a topic, or the first gap in the time sequence. Viz channels are
    kept up to the last kept sample; the metadata and attachments come along, and the
    summary says the log was recovered. Returns the samples kept, the time of the last one,
    and why salvage stopped early ("" when the part ended where it was cut).
    """
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    messages: list[Message] = []  # in file order, which is the order they were written
    metadata: dict[str, dict[str, str]] = {}
    attachments: list[Attachment] = []
    stopped = ""
    with open(part, "rb") as f:
        try:
            for rec in _checked_records(f):
                if isinstance(rec, Schema):
                    schemas[rec.id] = rec
                elif isinstance(rec, Channel):
                    channels[rec.id] = rec
                elif isinstance(rec, Message):
                    messages.append(rec)
                elif isinstance(rec, Metadata):
                    metadata[rec.name] = dict(rec.metadata)
                elif isinstance(rec, Attachment):
                    attachments.append(rec)
        except EndOfFile:
            pass  # where the crash cut the file
        except CRCValidationError as e:
            stopped = f"the next chunk is damaged: it fails its CRC check ({e})"
        except Exception as e:  # noqa: BLE001 - a torn record or garbage: where the salvageable part ends
            stopped = f"the next chunk is damaged: it does not decode ({type(e).__name__}: {e})"
    if "rfnoc.model" not in metadata:
        raise ValueError(f"{part}: holds no rfnoc.model record: not an rfnoc log, or cut before anything was written")
    if "recording" in metadata.get("rfnoc.scenario", {}):
        raise ValueError(f"{part}: the log of a replayed recording, whose samples need not be regular: "
                         "replay the recording again instead")  # fmt: skip
    model = metadata["rfnoc.model"]
    dt = float(json.loads(model["dt"]))
    steps = int(round(float(json.loads(model["horizon"])) / dt))
    by_topic: dict[str, list[Message]] = {}
    for m in messages:
        if m.channel_id in channels:
            by_topic.setdefault(channels[m.channel_id].topic, []).append(m)
    kept, why = _complete_samples(by_topic, steps, dt)
    stopped = stopped or why
    until = by_topic["/estimate"][kept - 1].log_time if kept else -1
    counts = dict.fromkeys(TOPICS, 0)
    with open_log(out, version, force=force) as w:
        for name in ("rfnoc.model", "rfnoc.scenario"):
            if name in metadata:
                w.metadata(name, metadata[name])
        for a in attachments:
            w.attachment(a.name, a.media_type, a.data)
        for m in messages:
            if m.channel_id not in channels:
                continue
            topic = channels[m.channel_id].topic
            if topic in counts:
                if counts[topic] >= min(kept, steps if topic in INPUT_TOPICS else kept):
                    continue
                counts[topic] += 1
            elif m.log_time > until:
                continue
            if not w.has_channel(topic):
                schema = schemas[channels[m.channel_id].schema_id]
                w.channel(topic, json.loads(schema.data), schema.name)
            w.raw(topic, m.log_time, m.data)
        last = (kept - 1) * dt if kept else float("nan")
        reason = f"recovered from {part.name}: {kept} complete samples, up to t = {last:.10g} s"
        reason += f"; salvage stopped there: {stopped}" if stopped else ""
        w.metadata("rfnoc.summary", {"json": "{}", "status": "recovered", "reason": reason})
    return kept, last, stopped


INPUT_TOPICS = ("/control", "/gain")  # one message per applied input: samples 0 .. N-1


def _complete_samples(by_topic: dict[str, list[Message]], steps: int, dt: float) -> tuple[int, str]:
    """How many samples from t_0 on are complete and in sequence on every analysis topic, and,
    if they stop on a fault rather than at the end of what was written, which."""
    for k in range(steps + 1):
        expected = int(round(k * dt * NS))
        for topic in TOPICS:
            if topic in INPUT_TOPICS and k == steps:
                continue  # no input is applied at t_N
            if topic in NEWER_TOPICS and topic not in by_topic:
                continue  # a log of an earlier version
            msgs = by_topic.get(topic, [])
            if k >= len(msgs):
                return k, ""
            m = msgs[k]
            try:
                t = float(json.loads(m.data)["t"])
            except (ValueError, KeyError, TypeError):
                return k, f"the {topic} message at t = {k * dt:.10g} s does not parse"
            if abs(m.log_time - expected) > 1000 or abs(t - k * dt) > 1e-6:
                found = m.log_time / NS
                return k, f"a gap in the time sequence of {topic}: t = {found:.10g} s where {k * dt:.10g} s was due"
    return steps + 1, ""
