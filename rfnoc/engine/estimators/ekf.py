"""The EKF of :mod:`rfnoc.core.ekf`, compiled, on one run's state (the layout of :mod:`.gaussian`):
``readings_update`` with the heard sensors' readings (asking the sensing model for mean and slope),
``propagate`` through the exact arc with its Jacobians."""

from __future__ import annotations

import numpy as np

from .. import sensing
from ..jit import step
from ..motion import arc_with_jacobians, wrap_angle
from .gaussian import init, negative_information, size, summary

__all__ = ["init", "predict", "size", "summary", "update"]


@step
def update(b, st, f, z, heard, heard_ids, count, z_mean, z_var, est):
    """The seam's update (:mod:`rfnoc.engine.estimators`). With negative information the belief is
    conditioned on the heard set first, so the readings are linearised where it allows the robot to
    be; the NIS is still that of the readings against the prior (computed first, the belief untouched)."""
    if not est[0]:
        return readings_update(b, f, z, heard_ids, count, z_mean, z_var, True), np.nan
    nis = readings_update(b, f, z, heard_ids, count, z_mean, z_var, False)
    negative_information(b, f, heard)
    readings_update(b, f, z, heard_ids, count, z_mean, z_var, True)
    return nis, np.nan


@step
def predict(b, st, r, l, uR, uL, dt, a_kind, a_mean, a_scale, q, est):  # noqa: E741
    """The seam's predict: the commanded input plus the wheel noise's mean, its variance q."""
    propagate(b, r, l, uR + a_mean, uL + a_mean, dt, q)


@step
def readings_update(
    b: np.ndarray,
    f: sensing.Field,
    z: np.ndarray,
    heard_ids: np.ndarray,
    count: int,
    z_mean: float,
    z_var: float,
    apply: bool,
) -> float:
    """Joseph-form update with the ``count`` heard sensors ``heard_ids[:count]`` (2x2 algebra in the
    information of the heard set), their sums taken in ascending order. Returns the NIS
    nu' S^-1 nu (S = H P H' + var I) by the matrix inversion lemma, w nu'nu - g' Kp g: the first
    two rows of Kp are P_pp (I + Lam P_pp)^-1 = (P_pp^-1 + Lam)^-1. NaN when nothing is heard.
    Not ``apply``: the NIS alone, the belief left as it is."""
    bx, by, sx, sy = b[0], b[1], f.sx, f.sy
    s00 = s01 = s11 = s0 = s1 = nn = 0.0
    for a in range(count):
        j = heard_ids[a]
        dx, dy = bx - sx[j], by - sy[j]
        d2 = dx * dx + dy * dy
        nu = z[j] - z_mean - sensing.mean(f, j, d2)
        scale = sensing.slope(f, j, d2)
        gx, gy = scale * dx, scale * dy
        s00 += gx * gx
        s01 += gx * gy
        s11 += gy * gy
        s0 += gx * nu
        s1 += gy * nu
        nn += nu * nu
    w = 1.0 / z_var
    l00, l01, l11, g0, g1 = s00 * w, s01 * w, s11 * w, s0 * w, s1 * w

    p00, p01, p02, p11, p12, p22 = b[3], b[4], b[5], b[6], b[7], b[8]
    P = ((p00, p01, p02), (p01, p11, p12), (p02, p12, p22))
    m00, m01 = 1.0 + l00 * p00 + l01 * p01, l00 * p01 + l01 * p11  # M = I + Lam P_pp
    m10, m11 = l01 * p00 + l11 * p01, 1.0 + l01 * p01 + l11 * p11
    det = m00 * m11 - m01 * m10
    i00, i01, i10, i11 = m11 / det, -m01 / det, -m10 / det, m00 / det
    K0 = (P[0][0] * i00 + P[0][1] * i10, P[0][0] * i01 + P[0][1] * i11)  # Kp = P E M^-1
    K1 = (P[1][0] * i00 + P[1][1] * i10, P[1][0] * i01 + P[1][1] * i11)
    K2 = (P[2][0] * i00 + P[2][1] * i10, P[2][0] * i01 + P[2][1] * i11)
    G0 = (K0[0] * l00 + K0[1] * l01, K0[0] * l01 + K0[1] * l11)  # Kp Lam
    G1 = (K1[0] * l00 + K1[1] * l01, K1[0] * l01 + K1[1] * l11)
    G2 = (K2[0] * l00 + K2[1] * l01, K2[0] * l01 + K2[1] * l11)
    T0, T1, T2 = (1.0 - G0[0], -G0[1]), (-G1[0], 1.0 - G1[1]), (-G2[0], -G2[1])  # I - Kp Lam E'
    U0 = (T0[0] * P[0][0] + T0[1] * P[1][0] + 0.0, T0[0] * P[0][1] + T0[1] * P[1][1] + 0.0,
          T0[0] * P[0][2] + T0[1] * P[1][2] + 0.0)  # fmt: skip
    U1 = (T1[0] * P[0][0] + T1[1] * P[1][0] + 0.0, T1[0] * P[0][1] + T1[1] * P[1][1] + 0.0,
          T1[0] * P[0][2] + T1[1] * P[1][2] + 0.0)  # fmt: skip
    U2 = (T2[0] * P[0][0] + T2[1] * P[1][0] + P[2][0], T2[0] * P[0][1] + T2[1] * P[1][1] + P[2][1],
          T2[0] * P[0][2] + T2[1] * P[1][2] + P[2][2])  # fmt: skip
    # (T P T')_ij + (Kp Lam Kp')_ij for the upper triangle
    j00 = U0[0] * T0[0] + U0[1] * T0[1] + 0.0 + K0[0] * G0[0] + K0[1] * G0[1]
    j01 = U0[0] * T1[0] + U0[1] * T1[1] + 0.0 + K0[0] * G1[0] + K0[1] * G1[1]
    j02 = U0[0] * T2[0] + U0[1] * T2[1] + U0[2] + K0[0] * G2[0] + K0[1] * G2[1]
    j11 = U1[0] * T1[0] + U1[1] * T1[1] + 0.0 + K1[0] * G1[0] + K1[1] * G1[1]
    j12 = U1[0] * T2[0] + U1[1] * T2[1] + U1[2] + K1[0] * G2[0] + K1[1] * G2[1]
    j22 = U2[0] * T2[0] + U2[1] * T2[1] + U2[2] + K2[0] * G2[0] + K2[1] * G2[1]
    if apply:  # else the NIS alone (against this prior)
        b[0] = bx + K0[0] * g0 + K0[1] * g1
        b[1] = by + K1[0] * g0 + K1[1] * g1
        b[2] = wrap_angle(b[2] + K2[0] * g0 + K2[1] * g1)
        b[3], b[4], b[5], b[6], b[7], b[8] = j00, j01, j02, j11, j12, j22
    if count == 0:
        return np.nan
    return w * nn - (g0 * (K0[0] * g0 + K0[1] * g1) + g1 * (K1[0] * g0 + K1[1] * g1))


@step
def propagate(b: np.ndarray, r: float, l: float, uR: float, uL: float, dt: float, q: float) -> None:  # noqa: E741
    """Through the exact arc: P+ = A P A' + q B B' (A the identity but for its theta column)."""
    x, y, th, a02, a12, bxR, byR, bxL, byL, bt = arc_with_jacobians(r, l, b[0], b[1], b[2], uR, uL, dt)
    p00, p01, p02, p11, p12, p22 = b[3], b[4], b[5], b[6], b[7], b[8]
    b[0], b[1], b[2] = x, y, th
    b[3] = p00 + 2.0 * a02 * p02 + a02 * a02 * p22 + q * (bxR * bxR + bxL * bxL)
    b[4] = p01 + a02 * p12 + a12 * p02 + a02 * a12 * p22 + q * (bxR * byR + bxL * byL)
    b[5] = p02 + a02 * p22 + q * bt * (bxR - bxL)
    b[6] = p11 + 2.0 * a12 * p12 + a12 * a12 * p22 + q * (byR * byR + byL * byL)
    b[7] = p12 + a12 * p22 + q * bt * (byR - byL)
    b[8] = p22 + q * 2.0 * bt * bt
