"""numpy's PCG64 bit generator, its doubles and its ziggurat normals, compiled, on a run's state.

The kernel cannot take a ``numpy.random.Generator`` per run cheaply (numba unboxes one in ~15 us,
as much as a tenth of a run), so it carries the PCG64 state itself as four uint64 words: the
128-bit state and increment, high word first, read from ``PCG64(seed).state`` (:func:`state_of`).
The same draws as numpy to the bit (tested on millions of draws).
"""

from __future__ import annotations

import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic
from numba.np.random._constants import fi_double, ki_double, wi_double, ziggurat_nor_inv_r, ziggurat_nor_r

from .jit import inlined_step, step

_MASK = (1 << 64) - 1
MULTIPLIER = (2549297995355413924 << 64) + 4865540595714422341  # PCG_DEFAULT_MULTIPLIER_128
_ROT, _63, _64 = np.uint64(58), np.uint64(63), np.uint64(64)


def state_of(seed: np.random.SeedSequence) -> tuple[int, int, int, int]:
    """The four words of ``PCG64(seed)``'s state and increment, as numpy seeds it."""
    s = np.random.PCG64(seed).state["state"]
    return s["state"] >> 64, s["state"] & _MASK, s["inc"] >> 64, s["inc"] & _MASK


@intrinsic
def _lcg128(typingctx, s_hi, s_lo, i_hi, i_lo):
    """(state * multiplier + inc) mod 2^128 on (high, low) words, in LLVM's 128-bit integers (numba has
    none): three multiplies and a carry, where 32-bit halves took six and a dozen shifts and masks."""
    u64 = types.uint64
    sig = types.UniTuple(u64, 2)(u64, u64, u64, u64)

    def codegen(context, builder, signature, args):
        i128, i64 = ir.IntType(128), ir.IntType(64)

        def join(hi, lo):
            return builder.or_(builder.shl(builder.zext(hi, i128), ir.Constant(i128, 64)), builder.zext(lo, i128))

        s = builder.add(builder.mul(join(args[0], args[1]), ir.Constant(i128, MULTIPLIER)), join(args[2], args[3]))
        hi = builder.trunc(builder.lshr(s, ir.Constant(i128, 64)), i64)
        return context.make_tuple(builder, signature.return_type, (hi, builder.trunc(s, i64)))

    return sig, codegen


@step
def next_uint64(st):
    """state = state * multiplier + inc (mod 2^128), then the XSL-RR output of the new state."""
    hi, lo = _lcg128(st[0], st[1], st[2], st[3])
    st[0], st[1] = hi, lo
    x, rot = hi ^ lo, hi >> _ROT
    return (x >> rot) | (x << ((_64 - rot) & _63))


@step
def next_double(st):
    return float(np.int64(next_uint64(st) >> np.uint64(11))) * (1.0 / 9007199254740992.0)  # signed: one instruction


@inlined_step
def standard_normal(st):
    """numpy's random_standard_normal: the 256-layer ziggurat."""
    while True:
        r = next_uint64(st)
        idx = r & 0xFF
        r >>= 8
        sign = r & 0x1
        rabs = (r >> 1) & 0x000FFFFFFFFFFFFF
        x = np.int64(rabs) * wi_double[idx]  # rabs < 2^52: exact as a signed integer, converted in one instruction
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
