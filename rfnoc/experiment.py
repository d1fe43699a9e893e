"""Experiments: a scenario prepared once (nominal, Riccati), then simulated and logged.

This is the layer between the pure core and the outside: it owns seeds, file names
and the log's metadata. Nothing here prints.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from . import __version__
from .core.closed_loop import Controller, Estimator, EstimatorStart, Model, Plan, Trace
from .core.metrics import METRICS, StepErrors, initial_spread, summarize
from .core.nominal import InfeasibleTrajectory, flatness_nominal, tracking_nominal
from .core.riccati import Gains, nominal_gains
from .log import Filtered, LogWriter, open_log, write_run
from .scenario import OffsetsConfig, Scenario, ScenarioError
from .viz import SCHEMAS, Painter, RunView
from .viz import TOPICS as VIZ_TOPICS


@dataclass(frozen=True)
class Prepared:
    """A scenario turned into the core's objects, with its seed-independent plan solved."""

    scenario: Scenario
    model: Model
    plan: Plan
    start: EstimatorStart

    @property
    def estimator(self) -> Estimator:
        return self.scenario.estimator_settings()

    @property
    def controller(self) -> Controller:
        return self.scenario.controller_settings()


def prepare(scenario: Scenario, cache: bool = False) -> Prepared:
    """Nominal trajectory and Riccati gains for a scenario (no randomness involved).

    With ``cache``, a plan solved before for the same plan fields is read from the disk
    cache (:mod:`rfnoc.plan_cache`) instead of solved again.
    """
    if cache:
        from . import plan_cache

        plan = plan_cache.load(scenario)
        if plan is None:
            plan = prepare(scenario).plan
            plan_cache.store(scenario, plan)
        return Prepared(scenario, scenario.model(), plan, scenario.estimator_start())
    model = scenario.model()
    t, start = scenario.times(), np.asarray(scenario.nominal.start)
    try:
        if scenario.nominal.method == "flatness":
            nominal = flatness_nominal(model.robot, scenario.desired(), t, start)
        else:
            nominal = tracking_nominal(model.robot, scenario.desired(), t, start, scenario.tracking_gains())
    except InfeasibleTrajectory as e:
        raise ScenarioError(str(e), field="trajectory") from None
    # A RiccatiFailure is a numerical fault, not a bad file: callers record it as a result.
    c = scenario.controller
    gains = nominal_gains(model.robot, nominal, scenario.weights(), c.riccati, c.gain)
    return Prepared(scenario, model, Plan(nominal, gains), scenario.estimator_start())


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


def _empty() -> np.ndarray:
    return np.empty(0)


@dataclass(frozen=True, eq=False)
class RunResult:
    """One run: its trace on the sample grid t_k = k dt, k = 0..N, its metrics and verdict.

    t ``[N+1]``; truth, estimate ``[N+1, 3]`` (x, y, theta); covariance ``[N+1, 3, 3]``; heard
    ``[N+1, S]`` (bool); readings ``[N+1, S]`` (0 where not heard); control ``[N, 2]`` (the applied
    wheel speeds, after saturation); gains: the Riccati solution P ``[N, 3, 3]`` and the gain C
    ``[N, 2, 3]`` applied at t_0..t_N-1 (as on ``/gain``); metrics: every metric of
    ``rfnoc.core.metrics.METRICS``; status ``ok`` or what went wrong (``diverged``, ``covariance``,
    ``nonfinite``, ``riccati``), reason: when and why; scenario: the resolved scenario; path: its
    log, or None when none was written. A run that never started (its Riccati solve failed) has
    empty arrays."""

    scenario: Scenario
    metrics: dict[str, float]
    status: str
    reason: str = ""
    path: Path | None = None
    t: np.ndarray = field(default_factory=_empty)
    truth: np.ndarray = field(default_factory=_empty)
    estimate: np.ndarray = field(default_factory=_empty)
    covariance: np.ndarray = field(default_factory=_empty)
    heard: np.ndarray = field(default_factory=_empty)
    readings: np.ndarray = field(default_factory=_empty)
    control: np.ndarray = field(default_factory=_empty)
    gains: Gains | None = None

    def __repr__(self) -> str:
        where = f", path={str(self.path)!r}" if self.path else ""
        e = self.metrics["E_nominal"]
        return f"RunResult({self.scenario.name!r}, status={self.status!r}, E_nominal={e:.4g}{where})"


def _result(p: Prepared, errors: StepErrors, tr: Trace, status: str, reason: str, path: Path | None) -> RunResult:
    metrics = {k: float(v[0]) for k, v in summarize(errors, p.model.dt).items()}
    g = p.plan.gains
    return RunResult(p.scenario, metrics, status, reason, path, p.plan.nominal.t, tr.truth[0], tr.estimate[0],
                     tr.covariance[0], tr.heard[0], tr.readings[0], tr.control[0], Gains(g.P[:-1], g.C))  # fmt: skip


def log_name(scenario: Scenario, seed: int, rep: int | None = None) -> str:
    return f"{scenario.name}-seed{seed}{'' if rep is None else f'-rep{rep}'}.mcap"


def run(
    prepared: Prepared,
    seed: int,
    out_dir: Path,
    scenario_file: tuple[str, bytes] | None = None,
    force: bool = False,
    viz: bool = True,
    rep: int | None = None,
) -> RunResult:
    """Simulate one run and write its log under ``out_dir``: from ``SeedSequence(seed)``, or with
    ``rep``, from ``SeedSequence([seed, rep])``, the stream of repetition ``rep`` of a sweep."""
    path = out_dir / log_name(prepared.scenario, seed, rep)
    if rep is None:
        return run_logged(prepared, np.random.SeedSequence(seed), {"seed": str(seed)}, path, scenario_file, force, viz)
    return run_logged(prepared, *repetition_stream(seed, rep), path, scenario_file, force, viz)


def repetition_seed(seed: int, rep: int) -> np.random.SeedSequence:
    """Repetition ``rep``'s stream: ``SeedSequence([seed, rep])`` (a sweep's)."""
    return np.random.SeedSequence([seed, rep])


def repetition_stream(seed: int, rep: int) -> tuple[np.random.SeedSequence, dict[str, str]]:
    """Repetition ``rep``'s stream (:func:`repetition_seed`) and how its log records it."""
    return repetition_seed(seed, rep), {
        "seed": str(seed),
        "rep": str(rep),
        "seed_entropy": json.dumps([seed, rep]),
    }


def run_logged(
    prepared: Prepared,
    seed: np.random.SeedSequence,
    seed_record: dict[str, str],
    path: Path,
    scenario_file: tuple[str, bytes] | None = None,
    force: bool = False,
    viz: bool = False,
    provenance_record: dict[str, str] | None = None,
) -> RunResult:
    """Simulate one run from ``seed`` and write its log to ``path`` (with the Foxglove channels if ``viz``).

    ``seed_record`` says in the ``rfnoc.scenario`` record how to draw the same stream again;
    ``provenance_record`` (default: this process's) goes into ``rfnoc.provenance``.
    """
    errors, tr, status, reason = _simulate(prepared, seed)
    return write_logged(prepared, errors, tr, status, reason, seed_record, path, scenario_file, force, viz,
                        provenance_record)  # fmt: skip


def _simulate(p: Prepared, seed: np.random.SeedSequence) -> tuple[StepErrors, Trace, str, str]:
    from .engine import simulate

    outcome = simulate(p.model, p.plan, p.start, [seed], record=True, estimator=p.estimator, controller=p.controller)
    assert outcome.trace is not None
    return outcome.errors, outcome.trace, outcome.status[0], outcome.reason[0]


def simulate_run(p: Prepared, seed: np.random.SeedSequence) -> RunResult:
    """One run from ``seed`` with its full trace, no log written."""
    return _result(p, *_simulate(p, seed), None)


def write_logged(
    p: Prepared, errors: StepErrors, tr: Trace, status: str, reason: str, seed_record: dict[str, str], path: Path,
    scenario_file: tuple[str, bytes] | None = None, force: bool = False, viz: bool = False,
    provenance_record: dict[str, str] | None = None,
) -> RunResult:  # fmt: skip
    """Write the log of one simulated (or replayed) run, row 0 of ``errors`` and ``tr``."""
    assert (
        errors.nis is not None and errors.ess is not None and tr.prior is not None and tr.prior_covariance is not None
    )
    metrics = {k: float(v[0]) for k, v in summarize(errors, p.model.dt).items()}
    nom, gains = p.plan.nominal, p.plan.gains
    with open_log(path, __version__, force=force) as w:
        # What the run is comes first, so a log cut short still says it (see rfnoc recover).
        _describe_run(w, p.scenario, p.model, seed_record, scenario_file, provenance_record)
        topics, extra = None, None
        if viz:
            view = RunView(
                nom.t, nom.desired, nom.pose, tr.truth[0], tr.estimate[0], tr.covariance[0], tr.heard[0],
                errors.saturated[0], p.model.sensing.positions, float(p.model.sensing.range), status, reason,
            )  # fmt: skip
            topics = {topic: (name, SCHEMAS[name]) for topic, name in VIZ_TOPICS.items()}
            extra = Painter(view).messages
        write_run(
            w, nom.t, nom.desired, nom.pose, nom.u, tr.truth[0], tr.estimate[0], tr.covariance[0],
            tr.heard[0], tr.readings[0], tr.control[0], gains.P, gains.C,
            Filtered(errors.nis[0], errors.ess[0], tr.prior[0], tr.prior_covariance[0]), topics, extra,
        )  # fmt: skip
        w.metadata("rfnoc.summary", summary_record(metrics, status, reason))
    return _result(p, errors, tr, status, reason, path)


def _describe_run(
    w: LogWriter, scenario: Scenario, model: Model, seed_record: dict[str, str],
    scenario_file: tuple[str, bytes] | None, provenance_record: dict[str, str] | None = None,
    model_changes: dict[str, str] | None = None,
) -> None:  # fmt: skip
    from .provenance import provenance

    w.metadata("rfnoc.model", {**model_metadata(scenario, model), **(model_changes or {})})
    scenario_json = json.dumps(scenario.model_dump(mode="json"))
    from .core.noise import STREAM_VERSION

    record = {"json": scenario_json, **seed_record, "version": __version__, "stream_version": str(STREAM_VERSION)}
    w.metadata("rfnoc.scenario", record)
    w.metadata("rfnoc.provenance", provenance_record or provenance())
    if scenario_file is not None:
        w.attachment(scenario_file[0], "application/yaml", scenario_file[1])


def summary_record(metrics: dict[str, float], status: str, reason: str) -> dict[str, str]:
    return {"json": json.dumps(_finite(metrics)), "status": status, "reason": reason}


def write_failed_run(
    scenario: Scenario, seed: int, out_dir: Path, status: str, reason: str,
    scenario_file: tuple[str, bytes] | None = None, force: bool = False,
) -> RunResult:  # fmt: skip
    """A log for a run that could not start (its Riccati solve failed): what it was, and why not."""
    path = out_dir / log_name(scenario, seed)
    metrics = {k: float("nan") for k in METRICS}
    with open_log(path, __version__, force=force) as w:
        _describe_run(w, scenario, scenario.model(), {"seed": str(seed)}, scenario_file)
        w.metadata("rfnoc.summary", summary_record(metrics, status, reason))
    return RunResult(scenario, metrics, status, reason, path)


def result_of_log(path: Path) -> RunResult:
    """A run log read back as the :class:`RunResult` its run returned (the same arrays, to the bit)."""
    from .log import read_run
    from .scenario import validate_data

    log = read_run(path)
    meta = log.metadata.get("rfnoc.scenario")
    if meta is None:
        raise ValueError(f"{path}: an MCAP file, but not an rfnoc run log (no rfnoc.scenario record)")
    scenario = validate_data(json.loads(meta["json"]), source=str(path))
    summary = log.metadata.get("rfnoc.summary", {})
    recorded = json.loads(summary["json"]) if "json" in summary else {}
    metrics = {k: float("nan") if recorded.get(k) is None else float(recorded[k]) for k in METRICS}
    status, reason = summary.get("status", "incomplete"), summary.get("reason", "")
    if log.t.size == 0:
        return RunResult(scenario, metrics, status, reason, path)
    S = len(log.model["sensors"])
    heard = np.zeros((log.t.size, S), dtype=bool)
    readings = np.zeros((log.t.size, S))
    for k, (ids, z) in enumerate(zip(log.visible, log.readings, strict=True)):
        heard[k, ids], readings[k, ids] = True, z
    return RunResult(scenario, metrics, status, reason, path, log.t, log.truth, log.estimate, log.covariance, heard,
                     readings, log.control, Gains(log.gain_P, log.gain_C))  # fmt: skip


def _finite(metrics: dict[str, float]) -> dict[str, float | None]:
    """JSON has no NaN: a metric that is not finite is written as null."""
    return {k: (v if np.isfinite(v) else None) for k, v in metrics.items()}


class ReplayError(ValueError):
    """A log that cannot be replayed, or changes that do not fit it."""


def replay(source: Path, changes: dict[str, Any], out_dir: Path | None = None, force: bool = False) -> RunResult:
    """Run the estimator of the log's scenario, with ``changes`` (dotted paths, e.g. ``estimator.kind``),
    over the logged run: its heard sets, readings and applied controls, scored against its truth
    (open loop). Writes a log in the usual contract to ``out_dir`` (default: beside the source),
    named ``<source>-<kind>[-neg].mcap``; its ``rfnoc.scenario`` record says what was replayed."""
    from .engine import replay as replay_run
    from .log import read_run
    from .scenario import override, validate_data

    log = read_run(source)
    meta = log.metadata.get("rfnoc.scenario")
    if meta is None or log.t.size == 0:
        raise ReplayError(f"{source}: not an rfnoc run log with samples (no rfnoc.scenario record or no messages)")
    scenario = override(validate_data(json.loads(meta["json"])), changes)
    p = prepare(scenario, cache=True)
    sensors = p.model.sensing.positions.shape[0]
    if sensors != len(log.model["sensors"]) or p.plan.nominal.t.size != log.t.size:
        raise ReplayError(f"{source}: the changes alter the sensors or the time grid of the logged run; "
                          "replay can change the estimator and its model, not what was recorded")  # fmt: skip
    seed = np.random.SeedSequence(json.loads(meta["seed_entropy"]) if "seed_entropy" in meta else int(meta["seed"]))
    heard = np.zeros((log.t.size, sensors), dtype=bool)
    readings = np.zeros((log.t.size, sensors))
    for k, (ids, z) in enumerate(zip(log.visible, log.readings, strict=True)):
        heard[k, ids], readings[k, ids] = True, z
    errors, tr = replay_run(p.model, p.start, p.estimator, seed, log.desired, log.nominal, log.truth, heard,
                            readings, log.control)  # fmt: skip
    errors.saturated[0] = log.saturated()
    status, reason = errors.status(p.model.sensing.range, p.model.dt, initial_spread(p.start.covariance))[0]
    e = scenario.estimator
    name = f"{source.name.removesuffix('.mcap')}-{e.kind}{'-neg' if e.negative_information else ''}.mcap"
    record = {k: v for k, v in meta.items() if k in ("seed", "rep", "seed_entropy")}
    record["replay_of"] = source.name
    return write_logged(p, errors, tr, status, reason, record, (out_dir or source.parent) / name, force=force)


def replay_recording(
    source: Path, scenario: Scenario, out_dir: Path | None = None, force: bool = False,
    sensitivity: float | None = None, seed: int | None = None, allow_large: bool = False,
) -> RunResult:  # fmt: skip
    """Run ``scenario``'s estimator over a recorded run (a CSV, :func:`rfnoc.recordings.read_recording`)
    from the scenario's estimator start, predicting over each of the recording's own steps; scored
    against its true pose where the recording has one (without it only the NIS and the heard
    counts are metrics). There is no plan, so the tracking metrics are NaN and the log has no
    /desired, /nominal or /gain. ``sensitivity`` (log_distance, dBm) raises the threshold: readings
    below it count as not heard, and the estimators know it, emulating a shorter range on real
    data. ``seed`` (default the scenario's) seeds the particle filter as ``rfnoc run`` does. Writes
    ``<source>-<kind>[-neg].mcap`` to ``out_dir`` (default: beside the recording)."""
    import hashlib

    from .engine import replay as replay_run
    from .recordings import CsvError, prefix_of, read_recording, to_unit

    given = scenario.sensing.sensitivity
    if sensitivity is not None:
        if scenario.sensing.model != "log_distance" or given is None:
            raise ReplayError("a raised sensitivity needs a log_distance sensing model (a sensitivity in dBm)")
        if sensitivity < given:
            raise ReplayError(f"sensitivity {sensitivity:g} dBm is below the scenario's {given:g} dBm: it can only "
                              "be raised (nothing below the receiver's threshold was recorded)")  # fmt: skip
        scenario = scenario.override({"sensing.sensitivity": sensitivity})
    model = scenario.model()
    S = model.sensing.positions.shape[0]
    rec = read_recording(source, model.robot, S, allow_large)
    z = to_unit(rec.readings, rec.unit, model_unit(scenario), str(source))
    if given is not None:  # below the receiver's own threshold nothing can be heard: a wrong scenario or file
        below = np.isfinite(z) & (z < given - 0.5 * scenario.sensing.quantization - 1e-9)
        if np.any(below):
            k, j = (int(v) for v in np.argwhere(below)[0])
            raise CsvError(f"{source}:{k + 2}: column {prefix_of(rec.unit)}{j}: "
                           f"{z[k, j]:g} dBm is below the scenario's sensitivity {given:g} dBm, where nothing is "
                           "heard: lower sensing.sensitivity, or check the file")  # fmt: skip
    heard = np.isfinite(z)
    if sensitivity is not None:
        heard &= np.nan_to_num(z, nan=-np.inf) >= sensitivity
    readings = np.where(heard, z, 0.0)
    N1 = rec.t.size
    truth = rec.truth if rec.truth is not None else np.full((N1, 3), np.nan)
    unplanned = np.full((N1, 3), np.nan)
    start, estimator = scenario.estimator_start(), scenario.estimator_settings()
    stream = np.random.SeedSequence(scenario.seed if seed is None else seed)
    errors, tr = replay_run(model, start, estimator, stream, unplanned, unplanned, truth, heard, readings,
                            rec.control, rec.dt)  # fmt: skip
    u_max = np.asarray(model.robot.u_max)
    errors.saturated[0] = np.any(np.isclose(np.abs(rec.control), u_max, rtol=0, atol=1e-12), axis=1)
    # No plan, so the verdict looks at the estimate alone (and at its error where there is truth).
    judged = replace(
        errors,
        to_nominal=np.zeros_like(errors.to_nominal),
        est_position_sq=np.where(np.isfinite(truth[:, 0]), errors.est_position_sq, 0.0),
    )
    status, reason = judged.status(model.sensing.range, 0.0, initial_spread(start.covariance), t=rec.t)[0]
    if status == "ok" and not np.all(np.isfinite(tr.estimate)):
        status, reason = "nonfinite", "the estimate became NaN or infinite"
    e = scenario.estimator
    name = f"{source.name.removesuffix('.csv')}-{e.kind}{'-neg' if e.negative_information else ''}.mcap"
    record = {"seed": str(stream.entropy), "recording": source.name,
              "recording_sha256": hashlib.sha256(source.read_bytes()).hexdigest(), "inputs": rec.inputs}  # fmt: skip
    metrics = {k: float(v[0]) for k, v in summarize(errors, float(np.mean(rec.dt))).items()}
    path = (out_dir or source.parent) / name
    times = {"dt": json.dumps(float(np.median(rec.dt))), "horizon": json.dumps(float(rec.t[-1] - rec.t[0]))}
    with open_log(path, __version__, force=force) as w:
        _describe_run(w, scenario, model, record, None, model_changes=times)
        assert errors.nis is not None and errors.ess is not None and tr.prior is not None
        assert tr.prior_covariance is not None
        filtered = Filtered(errors.nis[0], errors.ess[0], tr.prior[0], tr.prior_covariance[0])
        write_run(w, rec.t, None, None, None, rec.truth, tr.estimate[0], tr.covariance[0], heard, readings,
                  rec.control, None, None, filtered)  # fmt: skip
        w.metadata("rfnoc.summary", summary_record(metrics, status, reason))
    return RunResult(scenario, metrics, status, reason, path, rec.t, truth, tr.estimate[0], tr.covariance[0], heard,
                     readings, rec.control)  # fmt: skip


def model_unit(scenario: Scenario) -> str:
    """The unit of a sensing model's readings: the quartic's are a linear power (mW), a radio's dBm."""
    return "dBm" if scenario.sensing.model == "log_distance" else "mW"


def export_csv(source: Path, out_dir: Path | None = None, force: bool = False) -> list[Path]:
    """A run log as the CSV files of a real run (:mod:`rfnoc.recordings`): ``<stem>.recording.csv``
    (t, the applied wheel speeds, the readings heard, the true pose), ``<stem>.measurements.csv``
    (the true positions and the readings) and ``<stem>.sensors.csv`` (id, x, y, z), in ``out_dir``
    (default: beside the log). So ``rfnoc calibrate`` and ``rfnoc replay`` can be checked on a run
    whose model is known."""
    from .files import destination, write_file
    from .recordings import measurements_csv, recording_csv, sensors_csv

    try:
        run = result_of_log(source)
    except ValueError as e:  # not an rfnoc run log
        raise ReplayError(str(e)) from None
    if run.t.size == 0:
        raise ReplayError(f"{source}: a run log without samples (its run never started)")
    sensors = run.scenario.sensors.positions_array()
    heights = np.broadcast_to(np.asarray(run.scenario.sensing.height, dtype=float), (sensors.shape[0],))
    scored = bool(np.all(np.isfinite(run.truth)))
    stem, where = source.name.removesuffix(".mcap"), out_dir or source.parent
    unit = model_unit(run.scenario)
    files = {where / f"{stem}.recording.csv": recording_csv(run.t, run.control, run.readings, run.heard,
                                                            run.truth if scored else None, unit),
             where / f"{stem}.sensors.csv": sensors_csv(sensors, heights)}  # fmt: skip
    if scored:
        files[where / f"{stem}.measurements.csv"] = measurements_csv(run.truth[:, :2], run.readings, run.heard, unit)
    for path in files:
        destination(path, force)  # every target checked before any is written
    for path, text in files.items():
        write_file(path, text, force)
    return list(files)
