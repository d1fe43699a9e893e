"""Reading a run log back, every CRC checked: a damaged log is refused, never computed on."""

from __future__ import annotations

import json
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from mcap.exceptions import EndOfFile
from mcap.records import Attachment, Channel, DataEnd, Message, Metadata
from mcap.stream_reader import CRCValidationError, StreamReader

from ..core.consistency import estimated_dof
from ..core.kinematics import saturated
from ..errors import LogCorrupt
from .contract import PLAN_TOPICS, TOPICS, Array


@dataclass(frozen=True)
class RunLog:
    """A run log read back: arrays on the sample grid plus the metadata records."""

    t: Array
    desired: Array
    nominal: Array
    u_nominal: Array
    truth: Array
    estimate: Array
    covariance: Array
    visible: list[list[int]]
    readings: list[list[float]]
    control_t: Array
    control: Array
    gain_P: Array
    gain_C: Array
    nis: Array  # NaN where nothing was heard, and in logs written before rfnoc logged it
    ess: Array
    prior: Array  # [N+1, 3]; empty in logs written before rfnoc logged it
    prior_covariance: Array
    metadata: dict[str, dict[str, str]]
    attachments: dict[str, bytes]

    @property
    def model(self) -> dict[str, Any]:
        """``rfnoc.model`` with every value decoded from its JSON string."""
        return {k: json.loads(v) if k != "noise_model" else v for k, v in self.metadata["rfnoc.model"].items()}

    def saturated(self) -> Array:
        """Per applied input: whether a wheel was saturated (a logged command exactly at its limit was
        clipped there)."""
        return saturated(self.control, np.array([self.model["u_max_right"], self.model["u_max_left"]]))

    def heard_and_readings(self) -> tuple[Array, Array]:
        """The heard sets and readings as arrays ``[N+1, S]`` (False and 0 where a sensor was not heard)."""
        S = len(self.model["sensors"])
        heard = np.zeros((self.t.size, S), dtype=bool)
        readings = np.zeros((self.t.size, S))
        for k, (ids, z) in enumerate(zip(self.visible, self.readings, strict=True)):
            heard[k, ids], readings[k, ids] = True, z
        return heard, readings

    @property
    def nees_dof(self) -> int:
        """The dimensions its estimator estimated: the pose's 3, or a tag's position 2 (``estimator.motion``
        not ``inputs``)."""
        scenario = json.loads(self.metadata.get("rfnoc.scenario", {}).get("json", "{}"))
        return estimated_dof(scenario.get("estimator", {}).get("motion", "inputs"))

    @property
    def summary(self) -> dict[str, Any]:
        return dict(json.loads(self.metadata["rfnoc.summary"]["json"]))


def _checked_records(stream: Any) -> Iterator[Any]:
    """The records of the data section, every chunk CRC and the data section CRC checked.

    Ends at DataEnd: what follows is an index, which this reader does not need.
    """
    for rec in StreamReader(stream, validate_crcs=True).records:
        yield rec
        if isinstance(rec, DataEnd):
            return


def read_run(path: str | Path) -> RunLog:
    """Read a run log written by :func:`write_run` (any MCAP reader can open it too).

    Raises :class:`LogCorrupt` when a CRC check fails or the file ends early or does not parse.
    """
    cols: dict[str, list[Any]] = {topic: [] for topic in TOPICS}
    topics: dict[int, str] = {}
    metadata: dict[str, dict[str, str]] = {}
    attachments: dict[str, bytes] = {}
    with open(path, "rb") as f:
        try:
            for rec in _checked_records(f):
                if isinstance(rec, Channel):
                    topics[rec.id] = rec.topic
                elif isinstance(rec, Message) and topics.get(rec.channel_id) in cols:
                    cols[topics[rec.channel_id]].append(json.loads(rec.data))
                elif isinstance(rec, Metadata):
                    metadata[rec.name] = dict(rec.metadata)
                elif isinstance(rec, Attachment):
                    attachments[rec.name] = bytes(rec.data)
        except CRCValidationError as e:
            raise LogCorrupt(f"{path}: fails its CRC check ({e}): the file is damaged") from None
        except EndOfFile:
            raise LogCorrupt(f"{path}: ends early: an incomplete log (rfnoc recover salvages a .part)") from None
        except Exception as e:  # noqa: BLE001 - any parse failure of the bytes means a damaged or foreign file
            raise LogCorrupt(f"{path}: not a readable MCAP log ({type(e).__name__}: {e})") from None

    est, gain, ctrl, prior = cols["/estimate"], cols["/gain"], cols["/control"], cols["/prior"]
    samples = len(est)
    u_nominal = (np.array([[r["uR"], r["uL"]] for r in cols["/nominal"]], dtype=float).reshape(-1, 2)
                 if cols["/nominal"] else np.full((samples, 2), np.nan))  # fmt: skip

    def pose(rows: list[dict[str, Any]], topic: str = "") -> Array:
        if topic in PLAN_TOPICS and not rows:  # a replayed recording: no plan, maybe no truth
            return np.full((samples, 3), np.nan)
        return np.array([[r["x"], r["y"], r["theta"]] for r in rows], dtype=float).reshape(-1, 3)

    def field(rows: list[dict[str, Any]], name: str) -> Array:
        return np.array([np.nan if r.get(name) is None else r[name] for r in rows], dtype=float)

    return RunLog(
        t=np.array([r["t"] for r in est], dtype=float),
        desired=pose(cols["/desired"], "/desired"),
        nominal=pose(cols["/nominal"], "/nominal"),
        u_nominal=u_nominal,
        truth=pose(cols["/truth"], "/truth"),
        estimate=pose(est),
        covariance=np.array([r["P"] for r in est], dtype=float).reshape(-1, 3, 3),
        visible=[r["visible"] for r in cols["/sensors"]],
        readings=[[np.nan if z is None else z for z in r["z"]] for r in cols["/sensors"]],
        control_t=np.array([r["t"] for r in ctrl], dtype=float),
        control=np.array([[r["uR"], r["uL"]] for r in ctrl], dtype=float).reshape(-1, 2),
        gain_P=np.array([r["P"] for r in gain], dtype=float).reshape(-1, 3, 3),
        gain_C=np.array([r["C"] for r in gain], dtype=float).reshape(-1, 2, 3),
        nis=field(est, "nis"),
        ess=field(est, "ess"),
        prior=pose(prior),
        prior_covariance=np.array([r["P"] for r in prior], dtype=float).reshape(-1, 3, 3),
        metadata=metadata,
        attachments=attachments,
    )
