"""Actuator and measurement noise: Gaussian, or uniform in a ball (the paper's bounded statement).

Every run draws from its own ``numpy.random.Generator``, in a fixed order (the stream layout,
:data:`STREAM_VERSION`), so a run's numbers do not depend on which batch it runs in, how
large the batch is, or how many workers share the work.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from . import STREAM_VERSION  # noqa: F401 - the layout below (its history: rfnoc.core)

Array = NDArray[np.float64]
# Consumers beside the truth's noise draw from named children of a run's SeedSequence (spawn key
# extended by these numbers), so adding one never shifts another's numbers: which sensors are heard
# when hearing is random, the estimator's own draws (particles), the true start when it is sampled.
DETECTION, ESTIMATOR, INITIAL_TRUTH, SHADOWING = 1, 2, 3, 4


def child(seed: np.random.SeedSequence, which: int) -> np.random.SeedSequence:
    """The named child stream ``which`` of a run's seed."""
    return np.random.SeedSequence(seed.entropy, spawn_key=(*seed.spawn_key, which))


@dataclass(frozen=True)
class NoiseModel:
    """A noise model: ``gaussian`` (i.i.d. per component, ``scale`` = std) or ``bounded``
    (uniform in the Euclidean ball of radius ``scale`` about ``mean`` in every component).
    """

    kind: Literal["gaussian", "bounded"]
    mean: float | Array  # scalars, or one value per run of a batch
    scale: float | Array

    def variance(self, dim: Array | int) -> Array:
        """Per-component variance of a ``dim``-dimensional draw (ball: radius^2 / (dim + 2))."""
        s2 = np.asarray(self.scale, dtype=float) * self.scale
        if self.kind == "gaussian":
            return np.broadcast_to(s2, np.shape(dim)).copy()
        return s2 / (np.asarray(dim, dtype=float) + 2.0)

    def per_run(self, runs: int) -> NoiseModel:
        """The same model with mean and scale as ``[R, 1]`` arrays, for a batch."""
        as_col = lambda v: np.broadcast_to(np.asarray(v, dtype=float), (runs,))[:, None]  # noqa: E731
        return NoiseModel(self.kind, as_col(self.mean), as_col(self.scale))


class NoiseStreams:
    """Per-run noise for a batch, drawn as it is used (stream version 2). At sample k each run draws,
    in this order: one standard normal per sensor it hears (ascending ids); for the ball model of the
    readings, one uniform if it hears any; then, if an input follows (k < N), two standard normals for
    the wheels and, for the ball model of the wheels, one uniform. The compiled engine draws the same.
    """

    def __init__(self, seeds: Sequence[np.random.SeedSequence], measurement_bounded: bool, actuator_bounded: bool):
        self._rngs = [np.random.Generator(np.random.PCG64(s)) for s in seeds]
        self._z_bounded, self._a_bounded = measurement_bounded, actuator_bounded

    def measurement(self, heard: NDArray[np.bool_]) -> tuple[Array, Array | None]:
        """Standard normals ``[R, S]`` at the heard sensors (0 elsewhere) and, for the ball, uniforms ``[R]``."""
        normal = np.zeros(heard.shape)
        uniform = np.zeros(heard.shape[0]) if self._z_bounded else None
        for r, g in enumerate(self._rngs):
            count = int(heard[r].sum())
            normal[r, heard[r]] = g.standard_normal(count)
            if uniform is not None and count:
                uniform[r] = g.random()
        return normal, uniform

    def actuator(self) -> tuple[Array, Array | None]:
        """Standard normals ``[R, 2]`` for the wheels and, for the ball, uniforms ``[R]``."""
        normal = np.empty((len(self._rngs), 2))
        uniform = np.empty(len(self._rngs)) if self._a_bounded else None
        for r, g in enumerate(self._rngs):
            normal[r] = g.standard_normal(2)
            if uniform is not None:
                uniform[r] = g.random()
        return normal, uniform


def heard_sum(a: Array, heard: NDArray[np.bool_]) -> Array:
    """The sum over the heard sensors of each row of ``a [R, S]``, added in ascending order from 0
    (not numpy's pairwise order): the order of the compiled engine, which visits only those."""
    return np.cumsum(np.where(heard, a, 0.0), axis=-1)[..., -1] + 0.0  # + 0.0: no -0.0, as a sum from 0 has none


def actuator_noise(model: NoiseModel, normal: Array, uniform: Array | None) -> Array:
    """Wheel noise xi ``[R, 2]`` from standard normals ``[R, 2]``."""
    if model.kind == "gaussian":
        return model.mean + model.scale * normal
    assert uniform is not None
    direction = normal / np.linalg.norm(normal, axis=-1, keepdims=True)
    return model.mean + (model.scale * np.sqrt(uniform)[:, None]) * direction


def measurement_noise(model: NoiseModel, normal: Array, uniform: Array | None, heard: NDArray[np.bool_]) -> Array:
    """Noise zeta ``[R, S]`` for the heard sensors (zero elsewhere).

    For the ball model the heard components of a run form one draw, uniform in the
    ball of dimension s = number heard.
    """
    if model.kind == "gaussian":
        return np.where(heard, model.mean + model.scale * normal, 0.0)
    assert uniform is not None
    g = np.where(heard, normal, 0.0)
    s = heard.sum(axis=-1)
    norm = np.sqrt(heard_sum(g * g, heard))
    # libm's pow (numpy's own power differs in the last bit between CPUs): the same as the compiled engine
    exponent = 1.0 / np.maximum(s, 1)
    radius = np.ravel(model.scale * np.array([math.pow(u, e) for u, e in zip(uniform, exponent, strict=True)])[:, None])
    scale = np.where(s > 0, radius / np.where(norm > 0, norm, 1.0), 0.0)
    return np.where(heard, model.mean + scale[:, None] * g, 0.0)
