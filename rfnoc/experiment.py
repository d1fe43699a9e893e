"""Experiments: a scenario prepared once (nominal, Riccati), then simulated and logged.

This is the layer between the pure core and the outside: it owns seeds, file names
and the log's metadata. Nothing here prints.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .core.metrics import METRICS, StepErrors, summarize
from .core.model import Controller, Estimator, EstimatorStart, Model, Plan, Trace
from .core.nominal import flatness_nominal, tracking_nominal
from .core.riccati import Gains, nominal_gains
from .errors import InfeasibleTrajectory, ScenarioError
from .log import Filtered, describe_run, open_log, summary_record, write_run
from .scenario import Scenario
from .version import __version__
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
    if scenario.estimator.motion != "inputs":
        raise ScenarioError(f"{scenario.estimator.motion} is for a tag without odometry, replayed from a recording "
                            "(rfnoc replay REC.csv --scenario S.yaml): a run, a sweep or a log's replay moves a robot "
                            "by its inputs", field="estimator.motion")  # fmt: skip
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


Notify = Callable[[str], None]  # told what is happening that takes a while (compiling the engine)


def compile_kernels(kernels: Iterable[tuple[str, str]], for_replay: bool = False, notify: Notify | None = None) -> None:
    """Compile the engine's closed loop (``for_replay``: its replay kernel) for these (estimator kernel,
    ``Estimator.kernel``, and sensing model) pairs now if they are not in the kernel cache yet (a sweep,
    once in its own process, before any worker needs them), telling ``notify`` what is compiled, where it
    is cached and how long it took (cached kernels load on first use)."""
    from . import engine

    say = notify or (lambda message: None)

    for kind, model in sorted(set(kernels)):
        if (kind, for_replay, model) in engine.KERNELS and engine.needs_compile(kind, for_replay, model):
            where = engine.kernel_cache_dir() or "rfnoc/engine"
            what = "replay of the" if for_replay else "engine for the"
            base = kind.removesuffix("_biases")
            name = (base.upper() if len(base) <= 3 else base.replace("_", " ")) + (
                " with bias states" if base != kind else ""
            )  # EKF, UKF, PF; dead reckoning
            radio = " with the log-distance radio" if model == "log_distance" else ""
            say(f"compiling the {what} {name}{radio} once (cached in {where}) ...")
            start = time.perf_counter()
            engine.warm_up(kind, for_replay, model)
            say(f"compiled in {time.perf_counter() - start:.0f} s")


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
        describe_run(w, p.scenario, p.model, seed_record, scenario_file, provenance_record)
        topics, extra = None, None
        if viz:
            view = RunView(
                nom.t, nom.desired, nom.pose, tr.truth[0], tr.estimate[0], tr.covariance[0], tr.heard[0],
                errors.saturated[0], p.model.sensing.positions, float(p.model.sensing.range), status, reason,
                p.scenario.sensors.id_list(),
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


def write_failed_run(
    scenario: Scenario, seed_record: dict[str, str], path: Path, status: str, reason: str,
    scenario_file: tuple[str, bytes] | None = None, force: bool = False,
) -> RunResult:  # fmt: skip
    """A log for a run that could not start (its Riccati solve failed): what it was, and why not."""
    metrics = {k: float("nan") for k in METRICS}
    with open_log(path, __version__, force=force) as w:
        describe_run(w, scenario, scenario.model(), seed_record, scenario_file)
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
    heard, readings = log.heard_and_readings()
    return RunResult(scenario, metrics, status, reason, path, log.t, log.truth, log.estimate, log.covariance, heard,
                     readings, log.control, Gains(log.gain_P, log.gain_C))  # fmt: skip
