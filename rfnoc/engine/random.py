"""numpy's PCG64 bit generator, its doubles and its ziggurat normals, compiled, on a run's state.

The kernel cannot take a ``numpy.random.Generator`` per run cheaply (numba unboxes one in ~15 us,
as much as a tenth of a run), so it carries the PCG64 state itself as four uint64 words: the
128-bit state and increment, high word first, read from ``PCG64(seed).state`` (:func:`state_of`).
The same draws as numpy to the bit (tested on millions of draws).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic
from numba.np.random._constants import fi_double, ki_double, wi_double, ziggurat_nor_inv_r, ziggurat_nor_r

from ..core.noise import child
from .jit import inlined_step, step

_MASK, _MASK128 = (1 << 64) - 1, (1 << 128) - 1
MULTIPLIER = (2549297995355413924 << 64) + 4865540595714422341  # PCG_DEFAULT_MULTIPLIER_128
_ROT, _63, _64 = np.uint64(58), np.uint64(63), np.uint64(64)


def state_of(seed: np.random.SeedSequence) -> tuple[int, int, int, int]:
    """The four words of ``PCG64(seed)``'s state and increment, as numpy seeds it."""
    s = np.random.PCG64(seed).state["state"]
    return s["state"] >> 64, s["state"] & _MASK, s["inc"] >> 64, s["inc"] & _MASK


# numpy's SeedSequence hashes (numpy/random/bit_generator.pyx), on 32-bit words
_INIT_A, _MULT_A, _INIT_B, _MULT_B = 0x43B0D7E5, 0x931E8875, 0x8B51F9DD, 0x58F38DED
_MIX_L, _MIX_R, _M32, _POOL = 0xCA01F9DD, 0x4973F715, 0xFFFFFFFF, 4


def states_of(seeds: Sequence[np.random.SeedSequence], which: int | None = None) -> np.ndarray:
    """:func:`state_of` of every seed, or of its child stream ``which`` (:func:`rfnoc.core.noise.child`), as
    rows ``[R, 4]``: numpy's seeding written out, its hashing vectorised over the runs (a seed whose entropy
    is not made of Python integers goes through numpy). 9 us a run here, where building a PCG64 took 24."""
    out: list[tuple[int, int, int, int]] = [(0, 0, 0, 0)] * len(seeds)
    rows: dict[int, list[tuple[int, list[int]]]] = {}  # by the number of entropy words
    for i, s in enumerate(seeds):
        words = _entropy_words(s, which)
        if words is None:
            out[i] = state_of(s if which is None else child(s, which))
        else:
            rows.setdefault(len(words), []).append((i, words))
    for group in rows.values():
        seed_words = _generate_state(_mix_entropy(np.array([w for _, w in group], dtype=np.uint32)))
        for (i, _), (s_hi, s_lo, i_hi, i_lo) in zip(group, seed_words.tolist(), strict=True):
            inc = ((((i_hi << 64) | i_lo) << 1) | 1) & _MASK128  # pcg_setseq_128_srandom_r: step from 0, add, step
            state = (((inc + ((s_hi << 64) | s_lo)) & _MASK128) * MULTIPLIER + inc) & _MASK128
            out[i] = state >> 64, state & _MASK, inc >> 64, inc & _MASK
    return np.array(out, dtype=np.uint64).reshape(len(seeds), 4)


def _words(v: object) -> list[int] | None:
    """An integer's 32-bit words, least significant first ([0] for 0), or a sequence's, joined; None for
    anything else (numpy arrays, negatives: left to numpy)."""
    if type(v) is int and v >= 0:
        out = [v & _M32]
        while v > _M32:
            v >>= 32
            out.append(v & _M32)
        return out
    if isinstance(v, (list, tuple)) and v:
        out = []
        for x in v:
            words = _words(x)
            if words is None:
                return None
            out += words
        return out
    return None


def _entropy_words(s: np.random.SeedSequence, which: int | None) -> list[int] | None:
    """SeedSequence.get_assembled_entropy: the run entropy's words, padded to the pool with zeros when a
    spawn key follows, then the spawn key's."""
    run = _words(s.entropy)
    key = (*s.spawn_key, which) if which is not None else tuple(s.spawn_key)
    spawn = _words(key) if key else []
    if run is None or spawn is None or s.pool_size != _POOL:
        return None
    padding = [0] * (_POOL - len(run)) if spawn else []  # (none when the run's entropy fills the pool)
    return run + padding + spawn


def _mix_entropy(entropy: np.ndarray) -> list[np.ndarray]:
    """SeedSequence.mix_entropy on each row of ``entropy`` (its hash constant is the same for every row)."""
    h = _INIT_A

    def hashmix(v: np.ndarray) -> np.ndarray:
        nonlocal h
        v = v ^ np.uint32(h)
        h = (h * _MULT_A) & _M32
        v = v * np.uint32(h)
        return v ^ (v >> np.uint32(16))

    def mix(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        r: np.ndarray = x * np.uint32(_MIX_L) - y * np.uint32(_MIX_R)  # (uint32: wraps, as numpy's C does)
        return r ^ (r >> np.uint32(16))

    n, width = entropy.shape
    pool = [hashmix(entropy[:, i] if i < width else np.zeros(n, dtype=np.uint32)) for i in range(_POOL)]
    for src in range(_POOL):
        for dst in range(_POOL):
            if src != dst:
                pool[dst] = mix(pool[dst], hashmix(pool[src]))
    for src in range(_POOL, width):
        for dst in range(_POOL):
            pool[dst] = mix(pool[dst], hashmix(entropy[:, src]))
    return pool


def _generate_state(pool: list[np.ndarray]) -> np.ndarray:
    """SeedSequence.generate_state(4, np.uint64) of each row's pool: ``[n, 4]`` uint64."""
    h, words = _INIT_B, []
    for i in range(8):
        v = pool[i % _POOL] ^ np.uint32(h)
        h = (h * _MULT_B) & _M32
        v = v * np.uint32(h)
        words.append((v ^ (v >> np.uint32(16))).astype(np.uint64))
    return np.stack([words[2 * k] | (words[2 * k + 1] << np.uint64(32)) for k in range(4)], axis=1)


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
