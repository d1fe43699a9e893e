"""The compiled closed-loop engine: one per-run kernel (numba), the same numbers as the numpy
engine of :mod:`rfnoc.core.closed_loop` to the bit, several times faster.

:func:`simulate` has the signature of the numpy engine's ``simulate`` and returns the same
:class:`Outcome`. The kernel is compiled once and cached on disk (``RFNOC_CACHE_DIR``, default
``~/.cache/rfnoc``, in ``engine-<digest of the engine's source>``; ``NUMBA_CACHE_DIR`` overrides),
so a source change compiles afresh; :func:`needs_compile` says whether the next call will compile.
Importing this package does not import numba: the kernel is loaded on the first :func:`simulate`.
"""

from __future__ import annotations

import functools
import hashlib
import os
from collections.abc import Sequence
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np

from ..core.closed_loop import EstimatorStart, Model, Outcome, Plan, Trace
from ..core.metrics import StepErrors

ENGINE_DIR = Path(__file__).parent


@functools.cache
def source_digest() -> str:
    from importlib.metadata import version

    h = hashlib.sha256(version("numba").encode())
    for f in sorted(ENGINE_DIR.glob("*.py")):
        h.update(f.name.encode() + f.read_bytes())
    return h.hexdigest()[:16]


def kernel_cache_dir() -> Path | None:
    """Where the compiled kernel is kept (None: numba's own default, beside the source)."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return Path(os.environ["NUMBA_CACHE_DIR"])
    from ..plan_cache import cache_dir

    root = cache_dir()
    return None if root is None else root / f"engine-{source_digest()}"  # the digest covers numba's version


@functools.cache
def _kernel() -> Any:
    """The kernel modules, imported once numba is told where its cache is (read as they are decorated)."""
    import numba

    where = kernel_cache_dir()
    if where is not None and not os.environ.get("NUMBA_CACHE_DIR"):
        numba.config.CACHE_DIR = str(where)  # type: ignore[attr-defined]
    from . import kernel, noise, random, sensing

    return SimpleNamespace(kernel=kernel, noise=noise, random=random, sensing=sensing)


_MARK = ".compiled"


def needs_compile() -> bool:
    """Whether the next :func:`simulate` in this process compiles the kernel (about 10 s) first."""
    if _kernel.cache_info().currsize and _kernel().kernel.run_batch.signatures:
        return False
    where = kernel_cache_dir()
    return where is None or not (where / _MARK).exists()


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
) -> Outcome:
    """Run ``len(seeds)`` independent closed loops; run i draws only from ``seeds[i]``."""
    robot, sensing, dt = model.robot, model.sensing, float(model.dt)
    nom, C = plan.nominal, _f64(plan.gains.C)
    R, N, S = len(seeds), nom.u.shape[0], sensing.positions.shape[0]
    sx, sy = _f64(sensing.positions[:, 0]), _f64(sensing.positions[:, 1])
    desired, nominal, u_nom = _f64(nom.desired), _f64(nom.pose), _f64(nom.u)
    u_max = _f64(robot.u_max)
    rng, peak = _per_run(sensing.range, R), _per_run(sensing.peak, R)
    a, zm = model.actuator_noise, model.measurement_noise
    a_mean, a_scale, z_mean, z_scale = (_per_run(v, R) for v in (a.mean, a.scale, zm.mean, zm.scale))
    x0 = _f64(np.broadcast_to(np.asarray(start.estimate, dtype=float), (R, 3)))
    P0 = _f64(np.broadcast_to(np.asarray(start.covariance, dtype=float), (R, 3, 3)))
    err = np.zeros((6, R, N + 1))
    ok = np.ones((R, N + 1), dtype=bool)
    saturated = np.zeros((R, N), dtype=bool)
    shape = (R, N + 1) if record else (0, 0)
    tr = Trace(
        np.empty((*shape, 3)), np.empty((*shape, 3)), np.empty((*shape, 3, 3)),
        np.zeros((*shape, S if record else 0), dtype=bool), np.empty((*shape, S if record else 0)),
        np.empty((R, N, 2) if record else (0, 0, 2)),
    )  # fmt: skip
    r, l = float(robot.wheel_radius), float(robot.wheel_base)  # noqa: E741
    compiling = needs_compile()
    k = _kernel()
    a_kind, z_kind = (k.noise.BOUNDED if m.kind == "bounded" else k.noise.GAUSSIAN for m in (a, zm))
    states = np.array([k.random.state_of(seed) for seed in seeds], dtype=np.uint64).reshape(R, 4)
    k.kernel.run_batch(
        states, k.kernel.EKF, k.sensing.QUARTIC, sx, sy, r, l, u_max, dt, desired, nominal, u_nom, C,
        rng, peak, a_kind, a_mean, a_scale, z_kind, z_mean, z_scale, x0, P0, err, ok, saturated, record,
        tr.truth, tr.estimate, tr.covariance, tr.heard, tr.readings, tr.control,
    )  # fmt: skip
    if compiling:
        _mark_compiled()
    errors = StepErrors(err[0], err[1], err[2], err[3], err[4], ok, err[5], saturated)
    verdicts = errors.status(rng, dt)
    return Outcome(errors, [v[0] for v in verdicts], [v[1] for v in verdicts], tr if record else None)


def _mark_compiled() -> None:
    where = kernel_cache_dir()
    if where is not None:
        try:
            where.mkdir(parents=True, exist_ok=True)
            (where / _MARK).touch()
        except OSError:
            pass  # an unwritable cache only costs a compile next time


def warm_up() -> None:
    """Compile the kernel now (or load it from the cache), on a one-step, one-sensor problem:
    numba specialises on types, not sizes, so this serves every later call."""
    from ..core.kinematics import Robot
    from ..core.noise import NoiseModel
    from ..core.nominal import Nominal
    from ..core.riccati import Gains
    from ..core.sensing import Sensing

    z = np.zeros
    model = Model(Robot(0.1, 0.3, (10.0, 10.0)), Sensing(z((1, 2)), 1.0, 1.0), NoiseModel("gaussian", 0.0, 0.1),
                  NoiseModel("gaussian", 0.0, 0.1), 0.1)  # fmt: skip
    plan = Plan(Nominal(z(2), z((2, 3)), z((2, 3)), z((1, 2))), Gains(z((2, 3, 3)), z((1, 2, 3))))
    start = EstimatorStart(z(3), np.eye(3))
    simulate(model, plan, start, [np.random.SeedSequence(0)], record=True)  # record is a value, not a type
