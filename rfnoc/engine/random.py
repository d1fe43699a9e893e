"""numpy's PCG64 bit generator, its doubles and its ziggurat normals, compiled, on a run's state.

The kernel cannot take a ``numpy.random.Generator`` per run cheaply (numba unboxes one in ~15 us,
as much as a tenth of a run), so it carries the PCG64 state itself as four uint64 words: the
128-bit state and increment, high word first, read from ``PCG64(seed).state`` (:func:`state_of`).
The same draws as numpy to the bit (tested on millions of draws).
"""

from __future__ import annotations

import numpy as np
from numba.np.random._constants import fi_double, ki_double, wi_double, ziggurat_nor_inv_r, ziggurat_nor_r

from .jit import inlined

_MASK = (1 << 64) - 1
MUL_HI, MUL_LO = np.uint64(2549297995355413924), np.uint64(4865540595714422341)  # PCG_DEFAULT_MULTIPLIER_128
_M32, _S32 = np.uint64(0xFFFFFFFF), np.uint64(32)
_ROT, _63, _64 = np.uint64(58), np.uint64(63), np.uint64(64)


def state_of(seed: np.random.SeedSequence) -> tuple[int, int, int, int]:
    """The four words of ``PCG64(seed)``'s state and increment, as numpy seeds it."""
    s = np.random.PCG64(seed).state["state"]
    return s["state"] >> 64, s["state"] & _MASK, s["inc"] >> 64, s["inc"] & _MASK


@inlined
def _mul64(a, b):
    """The 128-bit product of two uint64, as (high, low)."""
    a0, a1 = a & _M32, a >> _S32
    b0, b1 = b & _M32, b >> _S32
    p00, p01, p10, p11 = a0 * b0, a0 * b1, a1 * b0, a1 * b1
    mid = (p00 >> _S32) + (p01 & _M32) + (p10 & _M32)
    return p11 + (p01 >> _S32) + (p10 >> _S32) + (mid >> _S32), (p00 & _M32) | (mid << _S32)


@inlined
def next_uint64(st):
    """state = state * multiplier + inc (mod 2^128), then the XSL-RR output of the new state."""
    hi, lo = _mul64(st[1], MUL_LO)
    hi = hi + st[1] * MUL_HI + st[0] * MUL_LO
    lo2 = lo + st[3]
    hi = hi + st[2] + (np.uint64(1) if lo2 < lo else np.uint64(0))
    st[0], st[1] = hi, lo2
    x, rot = hi ^ lo2, hi >> _ROT
    return (x >> rot) | (x << ((_64 - rot) & _63))


@inlined
def next_double(st):
    return float(next_uint64(st) >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@inlined
def standard_normal(st):
    """numpy's random_standard_normal: the 256-layer ziggurat."""
    while True:
        r = next_uint64(st)
        idx = r & 0xFF
        r >>= 8
        sign = r & 0x1
        rabs = (r >> 1) & 0x000FFFFFFFFFFFFF
        x = rabs * wi_double[idx]
        if sign & 0x1:
            x = -x
        if rabs < ki_double[idx]:
            return x
        if idx == 0:
            while True:
                xx = -ziggurat_nor_inv_r * np.log1p(-next_double(st))
                yy = -np.log1p(-next_double(st))
                if yy + yy > xx * xx:
                    if (rabs >> 8) & 0x1:
                        return -(ziggurat_nor_r + xx)
                    return ziggurat_nor_r + xx
        elif (fi_double[idx - 1] - fi_double[idx]) * next_double(st) + fi_double[idx] < np.exp(-0.5 * x * x):
            return x
