"""The log's metadata records (the log contract's ``rfnoc.model``, ``rfnoc.scenario``,
``rfnoc.provenance`` and ``rfnoc.summary``), made from a scenario, beside the topics in
:mod:`.contract`."""

from __future__ import annotations

import json
from typing import Any

import numpy as np

from ..core.model import Model
from ..core.noise import STREAM_VERSION
from ..scenario import OffsetsConfig, Scenario
from ..version import __version__
from .contract import LogWriter


def model_metadata(s: Scenario, m: Model) -> dict[str, str]:
    """The ``rfnoc.model`` record: every value a JSON string."""
    a, z = s.noise.actuator, s.noise.measurement
    rec: dict[str, Any] = {
        "wheel_radius": s.robot.wheel_radius,
        "wheel_base": s.robot.wheel_base,
        "u_max_right": s.robot.u_max_right,
        "u_max_left": s.robot.u_max_left,
        "dt": s.time.dt,
        "horizon": s.time.horizon,
        "sensing_range": s.sensing.emergent_range(),
        "sensing_peak": s.sensing.peak,
        "sensing_model": s.sensing.model,
        "actuator_noise_model": a.model,
        "measurement_noise_model": z.model,
        "actuator_noise_mean": a.mean,
        "measurement_noise_mean": z.mean,
        "sensors": m.sensing.positions.tolist(),
        "sensor_ids": s.sensors.id_list(),
        "Q": s.controller.Q,
        "R": s.controller.R,
        "Pf": s.controller.Pf,
        "riccati": s.controller.riccati,
        "controller_law": s.controller.law,
        "controller_feedback": s.controller.feedback,
        "controller_gain": s.controller.gain,
        "estimator": s.estimator.kind,
        "negative_information": s.estimator.negative_information,
        "detection_model": s.sensing.detection.model,
        "detection_width": s.sensing.detection.width,
        "detection_miss": s.sensing.detection.miss,
    }
    if s.sensing.model == "log_distance":  # the radio's parameters, as the scenario gives them
        c = s.sensing
        rec.update({f"sensing_{k}": getattr(c, k) for k in ("rss_at_ref", "ref_distance", "exponent", "shadowing_std",
                    "correlation_distance", "sensitivity", "packet_loss", "quantization", "height")})  # fmt: skip
        rec["sensing_offsets"] = c.offsets.model_dump() if isinstance(c.offsets, OffsetsConfig) else c.offsets
    for name, cfg in (("actuator", a), ("measurement", z)):
        key, value = ("std", cfg.std) if cfg.model == "gaussian" else ("radius", cfg.radius)
        rec[f"{name}_noise_{key}"] = value
    out = {k: json.dumps(v) for k, v in rec.items()}
    # noise_model is a plain string: the shared model, or "mixed" (see the *_noise_model keys).
    out["noise_model"] = a.model if a.model == z.model else "mixed"
    return out


def describe_run(
    w: LogWriter, scenario: Scenario, model: Model, seed_record: dict[str, str],
    scenario_file: tuple[str, bytes] | None, provenance_record: dict[str, str] | None = None,
    model_changes: dict[str, str] | None = None,
) -> None:  # fmt: skip
    from ..provenance import provenance

    w.metadata("rfnoc.model", {**model_metadata(scenario, model), **(model_changes or {})})
    scenario_json = json.dumps(scenario.model_dump(mode="json"))
    record = {"json": scenario_json, **seed_record, "version": __version__, "stream_version": str(STREAM_VERSION)}
    w.metadata("rfnoc.scenario", record)
    w.metadata("rfnoc.provenance", provenance_record or provenance())
    if scenario_file is not None:
        w.attachment(scenario_file[0], "application/yaml", scenario_file[1])


def summary_record(metrics: dict[str, float], status: str, reason: str) -> dict[str, str]:
    return {"json": json.dumps(_finite(metrics)), "status": status, "reason": reason}


def _finite(metrics: dict[str, float]) -> dict[str, float | None]:
    """JSON has no NaN: a metric that is not finite is written as null."""
    return {k: (v if np.isfinite(v) else None) for k, v in metrics.items()}
