"""The engine's sine, cosine, exponential and logarithm (rfnoc.engine.vector_math) against numpy's:
within 1 ulp everywhere the engine takes them, equal to them for most arguments, and vectorised; and
its dot product (rfnoc.engine.linalg.dot) against its order of summation."""

import math
import re

import numpy as np
import pytest

from rfnoc.engine import _kernel

_kernel()  # numba told where its cache is, before the module is imported
from numba import njit  # noqa: E402

from rfnoc.engine import linalg, vector_math  # noqa: E402


@njit(error_model="numpy")
def _sincos(a, s, c):
    for i in range(a.shape[0]):
        s[i], c[i] = vector_math.sincos(a[i])


@njit(error_model="numpy")
def _exp(a, out):
    for i in range(a.shape[0]):
        out[i] = vector_math.exp_nonpositive(a[i])


def ulps(got, want):
    return np.abs(got - want) / np.spacing(np.abs(want))


def test_sine_and_cosine_are_within_an_ulp_of_numpy():
    rng = np.random.default_rng(2)
    k = np.arange(-8, 9) * (math.pi / 4)  # the reduction's and the quadrants' edges, and next to them
    a = np.concatenate([rng.uniform(-4, 4, 200_000), rng.uniform(-3e5, 3e5, 20_000), k, np.nextafter(k, 10),
                        np.nextafter(k, -10), [0.0, -0.0, 1e-300, -1e-12, 5e-9, math.pi, -math.pi]])  # fmt: skip
    s, c = np.empty_like(a), np.empty_like(a)
    _sincos(a, s, c)
    want_s, want_c = np.sin(a), np.cos(a)
    nonzero = (want_s != 0) & (want_c != 0)
    assert ulps(s, want_s)[nonzero].max() <= 1 and ulps(c, want_c)[nonzero].max() <= 1
    assert np.mean(s == want_s) > 0.9 and np.mean(c == want_c) > 0.9
    assert s[np.flatnonzero(a == 0.0)[0]] == 0.0 and c[np.flatnonzero(a == 0.0)[0]] == 1.0
    _sincos(np.array([np.nan]), s[:1], c[:1])
    assert np.isnan(s[0]) and np.isnan(c[0])


def test_the_exponential_is_within_an_ulp_of_numpy_and_zero_below_its_floor():
    rng = np.random.default_rng(3)
    x = np.concatenate([-rng.exponential(20.0, 200_000), -rng.uniform(0, 1e-6, 1_000), [0.0, -0.0, -math.log(2)],
                        -np.arange(1, 709) * math.log(2), [-708.0, -707.9999]])  # fmt: skip
    out = np.empty_like(x)
    _exp(x, out)
    normal = x >= vector_math.EXP_FLOOR
    assert ulps(out[normal], np.exp(x[normal])).max() <= 1
    assert np.mean(out[normal] == np.exp(x[normal])) > 0.85
    assert np.all(out[~normal] == 0.0)
    assert out[np.flatnonzero(x == 0.0)[0]] == 1.0
    _exp(np.array([-np.inf, np.nan, -745.0]), out[:3])
    assert out[0] == 0.0 and np.isnan(out[1]) and out[2] == 0.0


@njit(error_model="numpy")
def _log(a, out):
    for i in range(a.shape[0]):
        out[i] = vector_math.log(a[i])


def test_the_logarithm_is_within_an_ulp_of_numpy_with_its_edge_cases():
    rng = np.random.default_rng(4)
    x = np.concatenate([rng.uniform(0.01, 2000.0, 200_000), np.exp(rng.uniform(-700, 700, 50_000)),
                        1.0 + rng.uniform(-1e-6, 1e-6, 5_000), [0.5, 1.0, 2.0, math.sqrt(2.0), 0.7071067811865476],
                        [1e-300, 2.2250738585072014e-308, 1e-310, 5e-324, 1.7976931348623157e308]])  # fmt: skip
    out = np.empty_like(x)
    _log(x, out)
    want = np.log(x)
    nonzero = want != 0
    assert ulps(out[nonzero], want[nonzero]).max() <= 1 and np.all(out[~nonzero] == 0.0)
    assert np.mean(out == want) > 0.95
    edges = np.array([0.0, -0.0, -1.0, np.nan, np.inf])
    _log(edges, out[:5])
    assert out[0] == out[1] == -np.inf and np.isnan(out[2]) and np.isnan(out[3]) and out[4] == np.inf


@pytest.mark.parametrize("loop", [_sincos, _exp, _log])
def test_the_loops_that_call_them_are_vectorised(loop):
    """What they are for: a loop over them compiles to packed multiplies (two or more doubles at once)."""
    outs = (np.empty(64), np.empty(64)) if loop is _sincos else (np.empty(64),)
    loop(np.full(64, 0.5), *outs)
    assert re.search(r"\bv?mulpd\b", loop.inspect_asm(loop.signatures[0]))


@pytest.mark.parametrize("n", [0, 3, 4, 1000, 1003])
def test_the_dot_product_sums_in_four_lanes_in_a_fixed_order(n):
    """linalg.dot against its order written in numpy (lane l: elements 4k + l, in order; the tail in
    lane 0; then (s0 + s1) + (s2 + s3)), to the bit, and against np.dot to rounding."""
    rng = np.random.default_rng(n)
    u, v = rng.normal(size=n), rng.normal(size=n)
    m = n // 4
    lanes = np.add.reduce((u[: 4 * m] * v[: 4 * m]).reshape(m, 4), axis=0) if m else np.zeros(4)
    for i in range(4 * m, n):
        lanes[0] += u[i] * v[i]
    got = linalg.dot(u, v)
    assert got == (lanes[0] + lanes[1]) + (lanes[2] + lanes[3])
    assert got == pytest.approx(float(np.dot(u, v)), rel=1e-12, abs=1e-12)
