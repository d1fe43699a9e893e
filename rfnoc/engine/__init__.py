"""The compiled closed-loop engine: one per-run kernel (numba), the same numbers as the numpy
engine of :mod:`rfnoc.core.closed_loop` to the bit, several times faster.

:func:`simulate` has the signature of the numpy engine's ``simulate`` and returns the same
:class:`Outcome`. Each estimator's kernel is compiled on its first use and cached on disk, in
``kernels-<digest>`` under ``NUMBA_CACHE_DIR`` if set, else under ``RFNOC_CACHE_DIR`` (default
``~/.cache/rfnoc``): the digest covers the engine's source and numba's version, so an edited step
is never served stale; :func:`needs_compile` says whether the next call will compile.
Importing this package does not import numba: the kernel is loaded on the first :func:`simulate`.
"""

from __future__ import annotations

import contextlib
import fcntl
import functools
import hashlib
import os
from collections.abc import Iterator, Sequence
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np

from ..core.biases import BiasModel
from ..core.kinematics import wrap_angle
from ..core.metrics import StepErrors, initial_spread
from ..core.model import TAG_MOTIONS, Controller, Estimator, EstimatorStart, Model, Outcome, Plan, Trace
from ..core.noise import DETECTION, ESTIMATOR, INITIAL_TRUTH, SHADOWING, NoiseModel, child
from .estimators import ESTIMATORS

ENGINE_DIR = Path(__file__).parent


@functools.cache
def source_digest() -> str:
    from importlib.metadata import version

    h = hashlib.sha256(version("numba").encode())
    for f in sorted(ENGINE_DIR.rglob("*.py")):
        h.update(str(f.relative_to(ENGINE_DIR)).encode() + f.read_bytes())
    return h.hexdigest()[:16]


def kernel_cache_dir() -> Path | None:
    """Where the compiled kernels are kept (None: no cache directory, so numba's default beside the source)."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        root: Path | None = Path(os.environ["NUMBA_CACHE_DIR"])
    else:
        from ..paths import cache_dir

        root = cache_dir()
    return None if root is None else root / f"kernels-{source_digest()}"


@functools.cache
def _kernel() -> Any:
    """The kernel modules, imported once numba is told where its cache is (read as they are decorated)."""
    import numba

    where = kernel_cache_dir()
    if where is not None:
        numba.config.CACHE_DIR = str(where)  # type: ignore[attr-defined]
    from . import control, kernel, noise, random, sensing

    return SimpleNamespace(kernel=kernel, noise=noise, random=random, sensing=sensing, control=control)


KINDS = tuple(k for k, kind in ESTIMATORS.items() if not (kind.biases or kind.tag))  # estimator.kind
# sensing.model -> the file of that name (engine.sensing.MODELS imports them: listed here, numba-free)
SENSING_MODELS = ("quartic", "log_distance")
# every kernel there is, as warm_up's (kind, for_replay, sensing): one per estimator, sensing model and use, a
# pair's loop and replay side by side (.ci/run compiles each pair in one process)
KERNELS = tuple(
    (k, r, m)
    for k in ESTIMATORS
    for m in SENSING_MODELS
    for r in (False, True)
    if (m == "log_distance" or not ESTIMATORS[k].biases) and (r or not ESTIMATORS[k].tag)
)  # bias states are in dB; a tag without odometry is only replayed (last, so the pairs before stay aligned)


def _mark(kind: str, sensing: str, for_replay: bool) -> str:
    return f".compiled-{kind}-{sensing}{'-replay' if for_replay else ''}"


def needs_compile(kind: str = "ekf", for_replay: bool = False, sensing: str = "quartic") -> bool:
    """Whether the closed loop of estimator ``kind`` with sensing model ``sensing`` (``for_replay``: its
    replay kernel) still needs compiling (seconds to tens of seconds, once per pair): :func:`warm_up`
    compiles it and leaves a mark in the cache directory."""
    if _kernel.cache_info().currsize and _kernel().kernel.loops(kind, sensing)[int(for_replay)].signatures:
        return False
    where = kernel_cache_dir()
    return where is None or not (where / _mark(kind, sensing, for_replay)).exists()


def numba_version() -> str:
    import numba

    return str(numba.__version__)


def _f64(a: object) -> np.ndarray:
    """An own, writable, C-ordered float64 copy: numba compiles one signature per array layout and
    flags, so every call must pass the same kind (a broadcast view would be read-only)."""
    return np.array(a, dtype=float, order="C")


def _per_run(v: object, R: int) -> np.ndarray:
    return _f64(np.broadcast_to(np.asarray(v, dtype=float), (R,)))


def simulate(
    model: Model,
    plan: Plan,
    start: EstimatorStart,
    seeds: Sequence[np.random.SeedSequence],
    record: bool = False,
    estimator: Estimator | None = None,
    controller: Controller | None = None,
) -> Outcome:
    """Run ``len(seeds)`` independent closed loops; run i draws only from ``seeds[i]`` (and its children).
    ``estimator``: which filter, default the EKF; ``controller``: which law fed what, default the paper's."""
    estimator = estimator or Estimator()
    controller = controller or Controller()
    if ESTIMATORS[estimator.kernel].tag:
        raise ValueError("an estimator for a tag without odometry (a tag's motion) is for replay: a closed loop "
                         "drives a robot by its inputs")  # fmt: skip
    robot, sensing, dt = model.robot, model.sensing, float(model.dt)
    nom, C = plan.nominal, _f64(plan.gains.C)
    R, N, S = len(seeds), nom.u.shape[0], sensing.positions.shape[0]
    rng = _per_run(sensing.range, R)
    x0, P0 = _start(start, R)
    t0 = _f64(np.broadcast_to(nom.pose[0], (R, 3)))
    if start.sample_truth:
        t0 = _f64([true_start(x0[i], P0[i], seed) for i, seed in enumerate(seeds)])
    err = np.zeros((ROWS, R, N + 1))
    ok = np.ones((R, N + 1), dtype=bool)
    saturated = np.zeros((R, N), dtype=bool)
    shape = (R, N + 1) if record else (0, 0)
    tr = Trace(
        np.empty((*shape, 3)), np.empty((*shape, 3)), np.empty((*shape, 3, 3)),
        np.zeros((*shape, S if record else 0), dtype=bool), np.empty((*shape, S if record else 0)),
        np.empty((R, N, 2) if record else (0, 0, 2)), np.empty((*shape, 3)), np.empty((*shape, 3, 3)),
    )  # fmt: skip
    k = _kernel()
    a, zm = model.actuator_noise, model.measurement_noise
    kind, est = _settings(estimator, S)
    per_run = (rng, _per_run(sensing.peak, R), _per_run(a.mean, R), _per_run(a.scale, R), _per_run(zm.mean, R),
               _per_run(zm.scale, R))  # fmt: skip
    motion = (float(robot.wheel_radius), float(robot.wheel_base), _f64(robot.u_max), dt)
    with _compiling(kind, model.sensing.model, False):
        k.kernel.loops(kind, model.sensing.model)[0](
        _states(seeds, *_draws(model, estimator)), est, _sensing(k, model), _control(k, controller), per_run, motion,
        (_f64(nom.desired), _f64(nom.pose), _f64(nom.u), C), (_noise_kind(k, a), _noise_kind(k, zm)), x0, P0, t0,
        (err, ok, saturated), record,
        (tr.truth, tr.estimate, tr.covariance, tr.prior, tr.prior_covariance, tr.heard, tr.readings, tr.control),
    )  # fmt: skip
    errors = _errors(err, ok, saturated)
    verdicts = errors.status(rng, dt, initial_spread(P0))
    return Outcome(errors, [v[0] for v in verdicts], [v[1] for v in verdicts], tr if record else None)


def replay(
    model: Model,
    start: EstimatorStart,
    estimator: Estimator,
    seed: np.random.SeedSequence,
    desired: np.ndarray,
    nominal: np.ndarray,
    truth: np.ndarray,
    heard: np.ndarray,
    readings: np.ndarray,
    control: np.ndarray,
    dt: np.ndarray | None = None,
    noise_scale: np.ndarray | None = None,
    unknown: np.ndarray | None = None,
) -> tuple[StepErrors, Trace]:
    """Run an estimator over one logged run: ``heard``, ``readings`` ``[N+1, S]`` and the applied
    ``control`` ``[N, 2]``, scored against the logged ``truth`` ``[N+1, 3]`` (open loop; NaN where
    there is no truth). ``dt`` ``[N]``: the length of each step (default: the model's);
    ``noise_scale`` ``[N]``: a factor on the wheel noise's spread over each step (default 1: the
    noise held over the step, as simulated; odometry increments:
    :func:`rfnoc.core.kinematics.odometry_noise_scale`); ``unknown`` ``[N+1, S]``: the sensors neither
    heard nor missed at a sample (packets: between their windows), which negative information passes
    over (log_distance, where a heard state adds nothing to its reading; default: none)."""
    sensing, N1 = model.sensing, truth.shape[0]
    x0, P0 = _start(start, 1)
    err = np.zeros((ROWS, 1, N1))
    ok = np.ones((1, N1), dtype=bool)
    tr = Trace(truth[None], np.empty((1, N1, 3)), np.empty((1, N1, 3, 3)), heard[None], readings[None],
               control[None], np.empty((1, N1, 3)), np.empty((1, N1, 3, 3)))  # fmt: skip
    k = _kernel()
    a, zm = model.actuator_noise, model.measurement_noise
    kind, est = _settings(estimator, sensing.positions.shape[0])
    steps = np.full(N1 - 1, float(model.dt)) if dt is None else _f64(dt)
    spread = np.ones(N1 - 1) if noise_scale is None else _f64(noise_scale)
    heard = np.array(heard, dtype=bool)
    told = heard if unknown is None else heard | np.asarray(unknown, dtype=bool)
    scalars = (float(model.robot.wheel_radius), float(model.robot.wheel_base), float(sensing.range),
               float(sensing.peak), _noise_kind(k, a), float(a.mean), float(a.scale), _noise_kind(k, zm),
               float(zm.scale), float(zm.mean))  # fmt: skip
    with _compiling(kind, model.sensing.model, True):
        k.kernel.loops(kind, model.sensing.model)[1](
        _states([seed], *_draws(model, estimator))[0], est, _sensing(k, model), scalars,
        (_f64(desired), _f64(nominal)), x0[0], P0[0],
        (_f64(truth), heard, _f64(readings), _f64(control), steps, spread, told), (err, ok),
        (tr.estimate, tr.covariance, tr.prior, tr.prior_covariance),
    )  # fmt: skip
    return _errors(err, ok, np.zeros((1, N1 - 1), dtype=bool)), tr


# The rows of the kernel's err: to_desired, to_nominal, est_position_sq, est_heading_sq, nees, heard, nis, ess, J_z (3)
ROWS = 11


def _errors(err: np.ndarray, ok: np.ndarray, saturated: np.ndarray) -> StepErrors:
    return StepErrors(err[0], err[1], err[2], err[3], err[4], ok, err[5], saturated, err[6], err[7], err[8:11])


def _start(start: EstimatorStart, R: int) -> tuple[np.ndarray, np.ndarray]:
    x0 = _f64(np.broadcast_to(np.asarray(start.estimate, dtype=float), (R, 3)))
    return x0, _f64(np.broadcast_to(np.asarray(start.covariance, dtype=float), (R, 3, 3)))


def true_start(x0: np.ndarray, P0: np.ndarray, seed: np.random.SeedSequence) -> np.ndarray:
    """A draw from N(x0, P0) on the run's initial-truth stream (heading wrapped)."""
    n = np.random.default_rng(child(seed, INITIAL_TRUTH)).standard_normal(3)
    q = x0 + np.linalg.cholesky(P0) @ n
    q[2] = wrap_angle(q[2])
    return q


def _states(
    seeds: Sequence[np.random.SeedSequence], detection: bool, estimator: bool, shadowing: bool = False
) -> np.ndarray:
    """The four PCG64 states of each run: the truth's noise, detection, the estimator's, shadowing (and
    packet loss); a stream that will not be drawn from is left zero (seeding one costs a few percent
    of a run)."""
    k = _kernel()
    out = np.zeros((len(seeds), 4, 4), dtype=np.uint64)
    out[:, 0] = k.random.states_of(seeds)
    for stream, which, drawn in ((1, DETECTION, detection), (2, ESTIMATOR, estimator), (3, SHADOWING, shadowing)):
        if drawn:
            out[:, stream] = k.random.states_of(seeds, which)
    return out


def _draws(model: Model, estimator: Estimator) -> tuple[bool, bool, bool]:
    """Whether a run draws from its detection stream, from its estimator stream, and from its radio stream."""
    detection, radio = _kernel().sensing.MODELS[model.sensing.model].draws(model)
    return detection, ESTIMATORS[estimator.kernel].draws, radio


def _noise_kind(k: Any, m: NoiseModel) -> int:
    return int(k.noise.BOUNDED if m.kind == "bounded" else k.noise.GAUSSIAN)


# The most sensors whose biases the EKF carries at once (the one heard longest ago is dropped for another)
MAX_BIAS_SLOTS = 32


def _settings(e: Estimator, sensors: int) -> tuple[str, tuple[Any, ...]]:
    """The estimator's kernel and the kernels' ``est`` tuple (with bias states: their model, appended)."""
    est: tuple[Any, ...] = (bool(e.negative_information), int(e.particles), float(e.resample_threshold),
                            float(e.roughening))  # fmt: skip
    if e.biases is not None:
        m = e.biases
        est += ((sensors, min(sensors, MAX_BIAS_SLOTS), float(m.shadowing_var), float(m.correlation_distance),
                 float(m.offset_var), float(m.white_var)),)  # fmt: skip
    return e.kernel, est


def _control(k: Any, c: Controller) -> tuple[int, int, tuple[float, float, float]]:
    """The kernels' ``ctrl`` tuple: the law's index in ``control.LAWS``, feedback, the tracking gains."""
    feedback = {"estimate": k.control.ESTIMATE, "truth": k.control.TRUTH, "none": k.control.NONE}[c.feedback]
    g = c.tracking_gains
    return list(k.control.LAWS).index(c.law), feedback, (float(g.k_x), float(g.k_y), float(g.k_theta))


def _sensing(k: Any, model: Model) -> tuple[Any, ...]:
    """The kernels' ``sens`` tuple: sensor x, y, and the sensing model's parameters."""
    positions = model.sensing.positions
    params = k.sensing.MODELS[model.sensing.model].params(model)
    return _f64(positions[:, 0]), _f64(positions[:, 1]), params


@contextlib.contextmanager
def _compiling(kind: str, sensing: str, for_replay: bool) -> Iterator[None]:
    """Around a kernel's call: if it compiles, one process at a time compiles it (another one starting
    meanwhile, a test worker or a second run, waits and then loads it from the cache), and a mark left
    in the cache says it is there."""
    where = kernel_cache_dir()
    if where is None or not needs_compile(kind, for_replay, sensing):
        yield
        return
    mark = where / _mark(kind, sensing, for_replay)
    try:
        where.mkdir(parents=True, exist_ok=True)
        lock = open(f"{mark}.lock", "a")  # noqa: SIM115 - held until compiled
    except OSError:
        yield  # no cache to share: this process compiles for itself
        return
    with lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        yield
        with contextlib.suppress(OSError):  # an unwritable cache only costs a compile next time
            mark.touch()


def warm_up(kind: str = "ekf", for_replay: bool = False, sensing: str = "quartic") -> None:
    """Compile the closed loop of estimator ``kind`` with sensing model ``sensing`` now (``for_replay``:
    its replay kernel, which ``run`` and ``sweep`` never need), or load it from the cache, on a one-step,
    one-sensor problem: numba specialises on types, not sizes, so this serves every later call."""
    from ..core.kinematics import Robot
    from ..core.noise import NoiseModel
    from ..core.nominal import Nominal
    from ..core.riccati import Gains

    z = np.zeros
    model = Model(Robot(0.1, 0.3, (10.0, 10.0)), _kernel().sensing.MODELS[sensing].example(),
                  NoiseModel("gaussian", 0.0, 0.1), NoiseModel("gaussian", 0.0, 0.1), 0.1)  # fmt: skip
    plan = Plan(Nominal(z(2), z((2, 3)), z((2, 3)), z((1, 2))), Gains(z((2, 3, 3)), z((1, 2, 3))))
    start = EstimatorStart(z(3), np.eye(3))
    one = np.zeros((2, 3))
    v = ESTIMATORS[kind]
    base, suffix = kind.rsplit("_", 1) if v.biases or v.tag else (kind, "")
    motion = next((m for m, s in TAG_MOTIONS.items() if s == suffix), "inputs")
    est = Estimator(base, particles=10, biases=BiasModel(1.0, 1.0, 1.0, 1.0) if v.biases else None,
                    motion=motion)  # fmt: skip
    if for_replay:
        replay(model, start, est, np.random.SeedSequence(0), one, one, one, np.zeros((2, 1), dtype=bool),
               np.zeros((2, 1)), np.zeros((1, 2)))  # fmt: skip
    else:
        simulate(model, plan, start, [np.random.SeedSequence(0)], record=True, estimator=est)  # record: a value
