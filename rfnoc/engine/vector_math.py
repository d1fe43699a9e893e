"""sin, cos, exp and log as branch-free arithmetic, so that LLVM vectorises the loops that call them.

numba calls libm for ``math.sin``, ``math.cos``, ``math.exp`` and ``math.log``, one element at a time;
the particle filter takes a sine, a cosine and an exponential per particle per step, and the radio a
logarithm per sensor (and per particle) per step. These are fdlibm's (``__kernel_sin``,
``__kernel_cos``, ``__ieee754_exp``, ``__ieee754_log``: the same polynomials and the same order of
operations), with the argument reduction and the branches written as selects: within 1 ulp of libm
(equal to it for 90-98 % of arguments), tested against numpy. Their domains are what the engine
needs: :func:`sincos` for |x| < 2^19 pi / 2 (a two-part Cody-Waite reduction), :func:`exp_nonpositive`
for x <= 0 (below -708 it gives 0, where libm gives a subnormal), :func:`log` everywhere.
"""

from __future__ import annotations

import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from .jit import inlined_step

# fdlibm k_sin.c / k_cos.c: sin(x) ~ x + x^3 (S1 + x^2 (S2 + ...)), cos(x) ~ 1 - x^2 / 2 + x^4 (C1 + ...)
S1, S2, S3 = -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04
S4, S5, S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10
C1, C2, C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05
C4, C5, C6 = -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11
# fdlibm e_rem_pio2.c: pi / 2 in parts, and 2 / pi
PIO2_1, PIO2_2, PIO2_2T = 1.57079632673412561417e00, 6.07710050630396597660e-11, 2.02226624879595063154e-21
INV_PIO2 = 6.36619772367581382433e-01
# fdlibm e_exp.c: ln 2 in parts, 1 / ln 2, the remez coefficients of R(r^2) on [-ln2 / 2, ln2 / 2]
LN2_HI, LN2_LO, INV_LN2 = 6.93147180369123816490e-01, 1.90821492927058770002e-10, 1.44269504088896338700e00
P1, P2, P3 = 1.66666666666666019037e-01, -2.77777777770155933842e-03, 6.61375632143793436117e-05
P4, P5 = -1.65339022054652515390e-06, 4.13813679705723846039e-08
EXP_FLOOR = -708.0  # exp below it gives 0: 2^k of the reduction stays a normal number
MIN_NORMAL, TWO_54 = 2.2250738585072014e-308, 18014398509481984.0
# fdlibm e_log.c: the remez coefficients of R(s^2) for log(1 + f) = 2 s + R, s = f / (2 + f)
LG1, LG2, LG3 = 6.666666666666735130e-01, 3.999999999940941908e-01, 2.857142874366239149e-01
LG4, LG5 = 2.222219843214978396e-01, 1.818357216161805012e-01
LG6, LG7 = 1.531383769920937332e-01, 1.479819860511658591e-01


@intrinsic
def _bits(typingctx, x):
    """The int64 whose bits are those of the float64 x."""

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.IntType(64))

    return types.int64(types.float64), codegen


@intrinsic
def _from_bits(typingctx, i):
    """The float64 whose bits are those of the int64 i."""

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.DoubleType())

    return types.float64(types.int64), codegen


@intrinsic
def _two_to(typingctx, k):
    """2.0 ** k for an int64 k in [-1022, 1023]: its exponent bits, reinterpreted (a shift, no call)."""

    def codegen(context, builder, signature, args):
        i64 = ir.IntType(64)
        bits = builder.shl(builder.add(args[0], ir.Constant(i64, 1023)), ir.Constant(i64, 52))
        return builder.bitcast(bits, ir.DoubleType())

    return types.float64(types.int64), codegen


@inlined_step
def sincos(x: float):
    """(sin x, cos x): fdlibm's kernels on x reduced by the nearest multiple k of pi / 2."""
    k = round(x * INV_PIO2)  # (to an int64; exact for the domain)
    kf = float(k)
    t = x - kf * PIO2_1
    w = kf * PIO2_2
    r = t - w
    w = kf * PIO2_2T - ((t - r) - w)
    y0 = r - w  # x - k pi / 2 = y0 + y1, |y0| <= pi / 4
    y1 = (r - y0) - w
    z = y0 * y0
    v = z * y0
    rs = S2 + z * (S3 + z * (S4 + z * (S5 + z * S6)))
    s = y0 - ((z * (0.5 * y1 - v * rs) - y1) - v * S1)
    rc = z * (C1 + z * (C2 + z * (C3 + z * (C4 + z * (C5 + z * C6)))))
    hz = 0.5 * z
    ww = 1.0 - hz
    c = ww + (((1.0 - ww) - hz) + (z * rc - y0 * y1))
    odd = (k & 1) == 1  # quadrant k mod 4: (s, c), (c, -s), (-s, -c), (-c, s)
    sn = c if odd else s
    cs = s if odd else c
    sn = -sn if (k & 2) == 2 else sn
    cs = -cs if ((k + 1) & 2) == 2 else cs
    return sn, cs


@inlined_step
def exp_nonpositive(x):  # (no annotations: mypy takes an intrinsic's typing function for its signature)
    """exp(x) for x <= 0 (fdlibm's, reduced by the nearest multiple k of ln 2); 0 below EXP_FLOOR."""
    low = x < EXP_FLOOR
    x = 0.0 if low else x
    k = round(x * INV_LN2)
    kf = float(k)
    hi = x - kf * LN2_HI
    lo = kf * LN2_LO
    r = hi - lo
    t = r * r
    c = r - t * (P1 + t * (P2 + t * (P3 + t * (P4 + t * P5))))
    y = 1.0 - ((lo - (r * c) / (2.0 - c)) - hi)
    return 0.0 if low else y * _two_to(k)


@inlined_step
def log(x):  # (no annotations: see exp_nonpositive)
    """log(x), fdlibm's: x = 2^k (1 + f), sqrt(2) / 2 <= 1 + f < sqrt(2), log(1 + f) from s = f / (2 + f)
    (a subnormal x scaled by 2^54 first); -inf at 0, nan below it and for nan, inf at inf."""
    tiny = x < MIN_NORMAL
    hx = _bits(x * TWO_54 if tiny else x)
    m = (hx >> 32) & 0xFFFFF  # the high word's 20 bits of mantissa
    half = (m + 0x95F64) & 0x100000  # 1 + f above sqrt(2): take x / 2
    k = (hx >> 52) - 1023 + (half >> 20) - (54 if tiny else 0)
    f = _from_bits(((m | (half ^ 0x3FF00000)) << 32) | (hx & 0xFFFFFFFF)) - 1.0
    s = f / (2.0 + f)
    dk = float(k)
    z = s * s
    w = z * z
    t1 = w * (LG2 + w * (LG4 + w * LG6))
    t2 = z * (LG1 + w * (LG3 + w * (LG5 + w * LG7)))
    R = t2 + t1
    hfsq = 0.5 * f * f
    wide = ((m - 0x6147A) | (0x6B851 - m)) > 0  # f beyond about [-0.24, 0.26]: fdlibm's two forms
    near = dk * LN2_HI - ((s * (f - R) - dk * LN2_LO) - f)
    y = dk * LN2_HI - ((hfsq - (s * (hfsq + R) + dk * LN2_LO)) - f) if wide else near
    if 0.0 < x < np.inf:
        return y
    return -np.inf if x == 0.0 else (x if x == np.inf else np.nan)
