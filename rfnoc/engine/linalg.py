"""Small dense linear algebra for the estimators' innovation covariances (n = number heard)."""

from __future__ import annotations

import math

import numpy as np
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

from .jit import step


@step
def cholesky(A: np.ndarray, n: int) -> bool:
    """Overwrite the lower triangle of A[:n, :n] with its Cholesky factor; False if not positive definite."""
    for j in range(n):
        s = A[j, j]
        for c in range(j):
            s -= A[j, c] * A[j, c]
        if not s > 0.0:
            return False
        A[j, j] = math.sqrt(s)
        for i in range(j + 1, n):
            t = A[i, j]
            for c in range(j):
                t -= A[i, c] * A[j, c]
            A[i, j] = t / A[j, j]
    return True


@step
def forward_solve(L: np.ndarray, v: np.ndarray, n: int) -> None:
    """v[:n] <- L^-1 v[:n] for the lower-triangular L[:n, :n]."""
    for i in range(n):
        t = v[i]
        for c in range(i):
            t -= L[i, c] * v[c]
        v[i] = t / L[i, i]


@intrinsic
def _lane_sums(typingctx, u, v):
    """(s_0, s_1, s_2, s_3), s_l = sum over k of u[4k + l] v[4k + l] in order, over the first 4 floor(n / 4)
    elements: one loop on LLVM vectors of four doubles (the same arithmetic on any vector width)."""
    if not all(isinstance(a, types.Array) and a.ndim == 1 and a.layout == "C" for a in (u, v)):
        return None
    sig = types.UniTuple(types.float64, 4)(u, v)

    def codegen(context, builder, signature, args):
        vec = ir.VectorType(ir.DoubleType(), 4)
        au, av = (context.make_array(t)(context, builder, a) for t, a in zip(signature.args, args, strict=True))
        n = builder.extract_value(au.shape, 0)
        acc = cgutils.alloca_once_value(builder, ir.Constant(vec, [0.0] * 4))
        zero, four = ir.Constant(n.type, 0), ir.Constant(n.type, 4)
        with cgutils.for_range_slice(builder, zero, builder.and_(n, ir.Constant(n.type, -4)), four, n.type) as (i, _):
            pu = builder.bitcast(builder.gep(au.data, [i]), vec.as_pointer())
            pv = builder.bitcast(builder.gep(av.data, [i]), vec.as_pointer())
            product = builder.fmul(builder.load(pu, align=8), builder.load(pv, align=8))
            builder.store(builder.fadd(builder.load(acc), product), acc)
        total = builder.load(acc)
        lanes = [builder.extract_element(total, ir.Constant(ir.IntType(32), k)) for k in range(4)]
        return context.make_tuple(builder, signature.return_type, lanes)

    return sig, codegen


@step
def dot(u, v):  # (no annotations: mypy takes an intrinsic's typing function for its signature)
    """sum u_i v_i (equal lengths, contiguous) in four lanes, element i in lane i mod 4 (the last n mod 4
    in lane 0), then (s_0 + s_1) + (s_2 + s_3): a fixed order, so the same on every machine (BLAS's is
    its processor kernel's), and four times as fast as a sum in order, which waits on each addition."""
    s0, s1, s2, s3 = _lane_sums(u, v)
    for i in range(u.shape[0] - u.shape[0] % 4, u.shape[0]):
        s0 += u[i] * v[i]
    return (s0 + s1) + (s2 + s3)
