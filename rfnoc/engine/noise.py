"""Per-run noise, compiled: the formulas of :mod:`rfnoc.core.noise`, drawing from the run's PCG64
state ``st`` (:mod:`rfnoc.engine.random`) in the order of its stream layout (version 2: what is
used, as it is used)."""

from __future__ import annotations

import math

import numpy as np

from . import random
from .jit import step as jit

GAUSSIAN, BOUNDED = 0, 1


@jit
def _block_sum(a: np.ndarray, lo: int, n: int) -> float:
    """numpy's pairwise_sum for n <= 128: sequential below 8, else 8 accumulators."""
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[lo + i]
        return res
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = 8
    while i < n - (n % 8):
        r0 += a[lo + i]
        r1 += a[lo + i + 1]
        r2 += a[lo + i + 2]
        r3 += a[lo + i + 3]
        r4 += a[lo + i + 4]
        r5 += a[lo + i + 5]
        r6 += a[lo + i + 6]
        r7 += a[lo + i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@jit
def _split(n: int) -> int:
    n2 = n // 2
    return n2 - n2 % 8


@jit
def pairwise_sum(a: np.ndarray, lo: int, n: int) -> float:
    """numpy's pairwise summation of a[lo:lo+n], as in np.add.reduce: halves (cut at a multiple of 8)
    summed separately down to blocks of 128. numpy recurses; a recursive function cannot be cached
    by numba, so this walks the same tree with a stack."""
    if n <= 128:
        return _block_sum(a, lo, n)
    los, ns = np.empty(64, np.int64), np.empty(64, np.int64)
    left, stage = np.empty(64), np.zeros(64, np.int64)  # stage 1: left child pending, 2: right child pending
    top, los[0], ns[0] = 0, lo, n
    while True:
        if ns[top] > 128:  # descend into the left half
            stage[top] = 1
            top += 1
            los[top], ns[top], stage[top] = los[top - 1], _split(ns[top - 1]), 0
            continue
        v = _block_sum(a, los[top], ns[top])
        while True:  # hand v up: a left half waits for its right, a right half completes its parent
            top -= 1
            if top < 0:
                return v
            if stage[top] == 1:
                left[top], stage[top] = v, 2
                n2 = _split(ns[top])
                top += 1
                los[top], ns[top], stage[top] = los[top - 1] + n2, ns[top - 1] - n2, 0
                break
            v = left[top] + v


@jit
def row_sum(a: np.ndarray) -> float:
    """``a.sum()`` of a 1-D array, bit for bit (numpy adds the pairwise sum to its identity 0)."""
    return 0.0 + pairwise_sum(a, 0, a.shape[0])


@jit
def actuator(st, kind: int, mean: float, scale: float):
    """Wheel noise (xi_R, xi_L): two standard normals, and for the ball a uniform for its radius."""
    n0, n1 = random.standard_normal(st), random.standard_normal(st)
    if kind == GAUSSIAN:
        return mean + scale * n0, mean + scale * n1
    u0 = random.next_double(st)
    norm = math.sqrt(0.0 + ((0.0 + n0 * n0) + n1 * n1))
    k = scale * math.sqrt(u0)
    return mean + k * (n0 / norm), mean + k * (n1 / norm)


@jit
def measurement(st, kind: int, mean: float, scale: float, heard_ids: np.ndarray, count: int, work: np.ndarray,
                out: np.ndarray) -> None:  # fmt: skip
    """Add the reading noise of the ``count`` heard sensors ``heard_ids[:count]`` (ascending) to ``out``:
    one standard normal each, and for the ball a uniform for its radius."""
    if kind == GAUSSIAN:
        for a in range(count):
            out[heard_ids[a]] += mean + scale * random.standard_normal(st)
        return
    s2 = 0.0
    for a in range(count):
        work[a] = random.standard_normal(st)
        s2 += work[a] * work[a]
    if count == 0:
        return
    norm = math.sqrt(s2)
    radius = scale * (random.next_double(st) ** (1.0 / count))
    sc = radius / (norm if norm > 0 else 1.0)
    for a in range(count):
        out[heard_ids[a]] += mean + sc * work[a]


@jit
def variance(kind: int, scale: float, dim: int) -> float:
    """Per-component variance of a dim-dimensional draw (ball: radius^2 / (dim + 2))."""
    s2 = scale * scale
    if kind == GAUSSIAN:
        return s2
    return s2 / (dim + 2.0)
