"""Replay: an estimator run open loop over a logged run (its heard sets, readings and applied
controls) or over a recorded one (a CSV of :mod:`rfnoc.recordings`), scored against its truth and
written as a log of the usual contract; estimators compared on the very same data."""

from __future__ import annotations

import hashlib
import json
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from .core.consistency import estimated_dof
from .core.kinematics import odometry_noise_scale, saturated
from .core.metrics import initial_spread, summarize
from .core.noise import NoiseModel
from .errors import CsvError, ReplayError
from .experiment import Notify, RunResult, compile_kernels, prepare, write_logged
from .log import Filtered, describe_run, open_log, read_run, summary_record, write_run
from .packets import is_packets, read_packets, rows, windows
from .recordings import Recording, prefix_of, read_recording, to_unit
from .scenario import Scenario, override, validate_data
from .version import __version__


def replay(
    source: Path,
    changes: dict[str, Any],
    out_dir: Path | None = None,
    force: bool = False,
    notify: Notify | None = None,
) -> RunResult:
    """Run the estimator of the log's scenario, with ``changes`` (dotted paths, e.g. ``estimator.kind``),
    over the logged run: its heard sets, readings and applied controls, scored against its truth
    (open loop). Writes a log in the usual contract to ``out_dir`` (default: beside the source),
    named ``<source>-<kind>[-neg].mcap``; its ``rfnoc.scenario`` record says what was replayed.
    ``notify`` is told when the replay kernel is compiled (:func:`rfnoc.experiment.compile_kernels`)."""
    from .engine import replay as replay_run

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
    compile_kernels([(scenario.estimator_settings().kernel, scenario.sensing.model)], True, notify)
    heard, readings = log.heard_and_readings()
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
    sensitivity: float | None = None, seed: int | None = None, allow_large: bool = False, notify: Notify | None = None,
) -> RunResult:  # fmt: skip
    """Run ``scenario``'s estimator over a recorded run (a CSV, :func:`rfnoc.recordings.read_recording`)
    from the scenario's estimator start, predicting over each of the recording's own steps; scored
    against its true pose where the recording has one (without it only the NIS and the heard
    counts are metrics). There is no plan, so the tracking metrics are NaN and the log has no
    /desired, /nominal or /gain. ``sensitivity`` (log_distance, dBm) raises the threshold: readings
    below it count as not heard, and the estimators know it, emulating a shorter range on real
    data. ``seed`` (default the scenario's) seeds the particle filter as ``rfnoc run`` does. Writes
    ``<source>-<kind>[-neg].mcap`` to ``out_dir`` (default: beside the recording). A file that does not
    fit is refused before the replay kernel is compiled (``notify`` is told when it is)."""
    from .engine import replay as replay_run

    given = scenario.sensing.sensitivity
    if sensitivity is not None:
        if scenario.sensing.model != "log_distance" or given is None:
            raise ReplayError("a raised sensitivity needs a log_distance sensing model (a sensitivity in dBm)")
        if sensitivity < given:
            raise ReplayError(f"sensitivity {sensitivity:g} dBm is below the scenario's {given:g} dBm: it can only "
                              "be raised (nothing below the receiver's threshold was recorded)")  # fmt: skip
        scenario = scenario.override({"sensing.sensitivity": sensitivity})
    model = scenario.model()
    tag = scenario.estimator.motion != "inputs"
    rec = _recorded(source, scenario, allow_large)
    z = to_unit(rec.readings, rec.unit, model_unit(scenario), str(source))
    if given is not None:  # below the receiver's own threshold nothing can be heard: a wrong scenario or file
        below = np.isfinite(z) & (z < given - 0.5 * scenario.sensing.quantization - 1e-9)
        if np.any(below):
            k, j = (int(v) for v in np.argwhere(below)[0])
            where = f"{source}:{k + 2}: column {prefix_of(rec.unit)}{scenario.sensors.id_list()[j]}"
            if rec.inputs == "packets":  # no line per sample
                where = f"{source}: sensor {scenario.sensors.id_list()[j]} at t = {rec.t[k]:g} s"
            raise CsvError(f"{where}: {z[k, j]:g} dBm is below the scenario's sensitivity {given:g} dBm, where nothing "
                           "is heard: lower sensing.sensitivity, or check the file")  # fmt: skip
    heard = np.isfinite(z)
    if sensitivity is not None:
        heard &= np.nan_to_num(z, nan=-np.inf) >= sensitivity
    readings = np.where(heard, z, 0.0)
    compile_kernels([(scenario.estimator_settings().kernel, scenario.sensing.model)], True, notify)
    N1 = rec.t.size
    truth = rec.truth if rec.truth is not None else np.full((N1, 3), np.nan)
    unplanned = np.full((N1, 3), np.nan)
    start, estimator = scenario.estimator_start(), scenario.estimator_settings()
    stream = np.random.SeedSequence(scenario.seed if seed is None else seed)
    spread = None
    if tag:  # the tag's motion noise (variance per second) as the seam's wheel noise (core.model.Estimator.motion)
        walk = scenario.estimator
        model = replace(model, actuator_noise=NoiseModel("gaussian", 0.0, walk.motion_std))
        if notify is not None and 3 in (len(walk.initial_estimate), len(walk.initial_covariance)):
            notify("estimator.initial_estimate / initial_covariance: the heading's entries are not used (a tag "
                   "without odometry: its position is estimated)")  # fmt: skip
    elif rec.inputs == "odometry":  # noise per increment, not per second held over each step
        o, q = scenario.noise.odometry, float(model.actuator_noise.variance(2))
        wheel = o.wheel_std**2 if o.wheel_std is not None else q * scenario.time.dt**2
        spread = odometry_noise_scale(rec.control, rec.dt, wheel, o.per_radian, q)
    errors, tr = replay_run(model, start, estimator, stream, unplanned, unplanned, truth, heard, readings,
                            rec.control, rec.dt, spread, rec.unknown)  # fmt: skip
    errors.saturated[0] = saturated(rec.control, np.asarray(model.robot.u_max))
    if tag:  # consistency over the dimensions estimated
        errors = errors.of_position(tr.estimate[0], tr.covariance[0], truth)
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
    dof = estimated_dof(scenario.estimator.motion)
    metrics = {k: float(v[0]) for k, v in summarize(errors, float(np.mean(rec.dt)), dof).items()}
    path = (out_dir or source.parent) / name
    times = {"dt": json.dumps(float(np.median(rec.dt))), "horizon": json.dumps(float(rec.t[-1] - rec.t[0]))}
    with open_log(path, __version__, force=force) as w:
        describe_run(w, scenario, model, record, None, model_changes=times)
        assert errors.nis is not None and errors.ess is not None and tr.prior is not None
        assert tr.prior_covariance is not None
        filtered = Filtered(errors.nis[0], errors.ess[0], tr.prior[0], tr.prior_covariance[0])
        write_run(w, rec.t, None, None, None, rec.truth, tr.estimate[0], tr.covariance[0], heard, readings,
                  rec.control, None, None, filtered)  # fmt: skip
        w.metadata("rfnoc.summary", summary_record(metrics, status, reason))
    return RunResult(scenario, metrics, status, reason, path, rec.t, truth, tr.estimate[0], tr.covariance[0], heard,
                     readings, rec.control)  # fmt: skip


def _recorded(source: Path, scenario: Scenario, allow_large: bool) -> Recording:
    """The recording at ``source`` on its samples: one row per epoch (:func:`rfnoc.recordings.read_recording`),
    or a packet recording's rows (:mod:`rfnoc.packets`), a tag's."""
    ids = scenario.sensors.id_list()
    tag = scenario.estimator.motion != "inputs"
    if not is_packets(source):
        return read_recording(source, scenario.model().robot, ids, allow_large, tag)
    if not tag:
        raise CsvError(f"{source}: a packet recording (t, sensor, rss) has no inputs: replay it as a tag's, with "
                       "estimator.motion: random_walk or constant_velocity")  # fmt: skip
    if scenario.sensing.model != "log_distance":
        raise CsvError(f"{source}: packets carry rss in dBm: replay them with sensing.model: log_distance")
    p = read_packets(source, ids, allow_large)
    r = rows(p, len(ids), windows(p, len(ids), scenario.estimator.miss_window))
    if r.t.size < 2:
        raise CsvError(f"{source}: all its packets came at one time; a recording needs at least two samples")
    readings = np.where(r.heard, r.readings, np.nan)
    truth = r.truth if p.truth is not None else None
    return Recording(source, r.t, np.zeros((r.t.size - 1, 2)), readings, truth, "packets", "dBm", r.unknown)


def model_unit(scenario: Scenario) -> str:
    """The unit of a sensing model's readings: the quartic's are a linear power (mW), a radio's dBm."""
    return "dBm" if scenario.sensing.model == "log_distance" else "mW"
