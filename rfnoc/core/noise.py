"""Actuator and measurement noise: Gaussian, or uniform in a ball (the paper's bounded statement).

Every run draws from its own ``numpy.random.Generator``, in blocks of ``BLOCK`` samples
with a fixed layout, so a run's numbers do not depend on which batch it runs in, how
large the batch is, or how many workers share the work.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]
BLOCK = 64  # samples drawn per generator call; part of the stream layout, do not change casually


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
    """Per-run noise for a batch, served one sample at a time from pre-drawn blocks.

    Each block of a run holds ``standard_normal((BLOCK, 2 + S))`` then, when any model is
    bounded, ``random((BLOCK, 2))``: two wheel components, one per sensor, and the two
    uniforms that set the radius of the ball draws.
    """

    def __init__(self, seeds: Sequence[np.random.SeedSequence], n_sensors: int, bounded: bool):
        self._rngs = [np.random.Generator(np.random.PCG64(s)) for s in seeds]
        self._normal = np.empty((len(seeds), BLOCK, 2 + n_sensors))
        self._uniform = np.empty((len(seeds), BLOCK, 2)) if bounded else None
        self._start = -BLOCK

    def _refill(self, k: int) -> None:
        self._start = k
        for g, normal, i in zip(self._rngs, self._normal, range(len(self._rngs)), strict=True):
            g.standard_normal(out=normal)
            if self._uniform is not None:
                g.random(out=self._uniform[i])

    def sample(self, k: int) -> tuple[Array, Array | None]:
        """Standard normals ``[R, 2 + S]`` and uniforms ``[R, 2]`` (or None) for sample ``k``."""
        if k >= self._start + BLOCK:
            self._refill(k)
        i = k - self._start
        # copies: contiguous arrays make every later operation on them faster
        return self._normal[:, i].copy(), (None if self._uniform is None else self._uniform[:, i].copy())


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
    norm = np.linalg.norm(g, axis=-1)
    # libm's pow (numpy's own power differs in the last bit between CPUs): the same as the compiled engine
    exponent = 1.0 / np.maximum(s, 1)
    radius = np.ravel(model.scale * np.array([math.pow(u, e) for u, e in zip(uniform, exponent, strict=True)])[:, None])
    scale = np.where(s > 0, radius / np.where(norm > 0, norm, 1.0), 0.0)
    return np.where(heard, model.mean + scale[:, None] * g, 0.0)
