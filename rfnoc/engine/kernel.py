"""The closed loop of one run, compiled: hear, update, record, control law, move, predict.

One call simulates one run from its own PCG64 state and writes its row of the outputs. Each
named step is a function of its own file (the sensing model in ``quartic``, the estimator
in ``ekf``, the noise in ``noise``, the motion in ``motion``), behind the seams of
``sensing`` and of :func:`estimator_update` / :func:`estimator_predict`; the loop is written once.
Adding an estimator means a file with ``init / update / predict / summary`` on a flat
state array, and one branch in :func:`estimator_update` and :func:`estimator_predict`.
"""

from __future__ import annotations

import math

import numpy as np

from . import ekf, noise, sensing
from .jit import inlined, jit
from .motion import arc, wrap_angle

EKF = 0  # estimator kinds (estimator.kind in the scenario)


@inlined
def estimator_update(kind, b, model, sx, sy, z, heard_ids, count, range2, k, z_mean, z_var):
    if kind == EKF:
        ekf.update(b, model, sx, sy, z, heard_ids, count, range2, k, z_mean, z_var)


@inlined
def estimator_predict(kind, b, r, l, uR, uL, dt, q):  # noqa: E741
    if kind == EKF:
        ekf.predict(b, r, l, uR, uL, dt, q)


@inlined
def record_errors(i, k, tx, ty, tth, m, desired, nominal, count, err, ok):
    """Column k of the step errors (metrics.StepErrors) from the truth and the estimate's summary m."""
    ex, ey, et = tx - m[0], ty - m[1], wrap_angle(tth - m[2])
    a, c_, c = m[3], m[4], m[5]
    d, e, f = m[6], m[7], m[8]
    c00, c01, c02 = d * f - e * e, c * e - c_ * f, c_ * e - c * d
    c11, c12, c22 = a * f - c * c, c_ * c - a * e, a * d - c_ * c_
    det = a * c00 + c_ * c01 + c * c02
    quad = c00 * ex * ex + c11 * ey * ey + c22 * et * et + 2.0 * (c01 * ex * ey + c02 * ex * et + c12 * ey * et)
    pd = (a > 0) and (c22 > 0) and (det > 0)
    err[0, i, k] = math.hypot(tx - desired[k, 0], ty - desired[k, 1])
    err[1, i, k] = math.hypot(tx - nominal[k, 0], ty - nominal[k, 1])
    err[2, i, k] = ex * ex + ey * ey
    err[3, i, k] = et * et
    err[4, i, k] = quad / (det if pd else np.nan)
    err[5, i, k] = count
    ok[i, k] = pd


@jit
def run(
    st, i, kind, model, sx, sy, r, l, u_max, dt, desired, nominal, u_nom, C,
    range_, peak, a_kind, a_mean, a_scale, z_kind, z_mean, z_scale, x0, P0,
    err, ok, saturated, record, tr_truth, tr_est, tr_cov, tr_heard, tr_z, tr_u,
):  # fmt: skip
    """Simulate run ``i`` drawing from its PCG64 state ``st`` (in the order of the stream layout, see
    :mod:`rfnoc.core.noise`); write its row of ``err [6, R, N+1]`` (to_desired, to_nominal,
    est_position_sq, est_heading_sq, nees, heard), ``ok``, ``saturated`` and, if ``record``, of the
    trace arrays. Each sample: hear, update, record, then (k < N) the control law, move, predict."""
    S, N = sx.shape[0], u_nom.shape[0]
    range2 = range_ * range_
    k_rho = peak / (range2 * range2)
    u_var = noise.variance(a_kind, a_scale, 2)
    b, m = np.empty(ekf.STATE_SIZE), np.empty(9)
    ekf.init(b, x0, P0)
    z, work = np.empty(S), np.empty(S)
    heard, heard_ids = np.empty(S, dtype=np.bool_), np.empty(S, dtype=np.int64)
    tx, ty, tth = nominal[0, 0], nominal[0, 1], nominal[0, 2]
    for k in range(N + 1):
        # hear: the sensors within range of the true position, their readings with noise
        count = 0
        for j in range(S):
            dx, dy = tx - sx[j], ty - sy[j]
            d2 = dx * dx + dy * dy
            heard[j] = sensing.heard(model, d2, range2)
            z[j] = sensing.mean(model, d2, range2, k_rho) if heard[j] else 0.0
            if heard[j]:
                heard_ids[count] = j
                count += 1
        noise.measurement(st, z_kind, z_mean, z_scale, heard_ids, count, work, z)
        z_var = noise.variance(z_kind, z_scale, count)
        estimator_update(kind, b, model, sx, sy, z, heard_ids, count, range2, k_rho, z_mean, z_var)
        ekf.summary(b, m)
        record_errors(i, k, tx, ty, tth, m, desired, nominal, count, err, ok)
        if record:
            tr_truth[i, k, 0], tr_truth[i, k, 1], tr_truth[i, k, 2] = tx, ty, tth
            for a in range(3):
                tr_est[i, k, a] = m[a]
            tr_cov[i, k, 0, 0], tr_cov[i, k, 1, 1], tr_cov[i, k, 2, 2] = m[3], m[6], m[8]
            tr_cov[i, k, 0, 1] = tr_cov[i, k, 1, 0] = m[4]
            tr_cov[i, k, 0, 2] = tr_cov[i, k, 2, 0] = m[5]
            tr_cov[i, k, 1, 2] = tr_cov[i, k, 2, 1] = m[7]
            for j in range(S):
                tr_heard[i, k, j], tr_z[i, k, j] = heard[j], z[j]
        if k == N:
            break
        # the control law: u = sat(u_o - C (q_hat - q_o))
        e0, e1, e2 = m[0] - nominal[k, 0], m[1] - nominal[k, 1], wrap_angle(m[2] - nominal[k, 2])
        uR_raw = u_nom[k, 0] - (e0 * C[k, 0, 0] + e1 * C[k, 0, 1] + e2 * C[k, 0, 2])
        uL_raw = u_nom[k, 1] - (e0 * C[k, 1, 0] + e1 * C[k, 1, 1] + e2 * C[k, 1, 2])
        uR = -u_max[0] if uR_raw < -u_max[0] else (u_max[0] if uR_raw > u_max[0] else uR_raw)
        uL = -u_max[1] if uL_raw < -u_max[1] else (u_max[1] if uL_raw > u_max[1] else uL_raw)
        saturated[i, k] = (abs(uR_raw) > u_max[0]) or (abs(uL_raw) > u_max[1])
        # move the truth with noisy wheels; predict with the commanded input plus the known noise mean
        xiR, xiL = noise.actuator(st, a_kind, a_mean, a_scale)
        tx, ty, tth = arc(r, l, tx, ty, tth, uR + xiR, uL + xiL, dt)
        estimator_predict(kind, b, r, l, uR + a_mean, uL + a_mean, dt, u_var)
        if record:
            tr_u[i, k, 0], tr_u[i, k, 1] = uR, uL


@jit
def run_batch(
    states, kind, model, sx, sy, r, l, u_max, dt, desired, nominal, u_nom, C,
    range_, peak, a_kind, a_mean, a_scale, z_kind, z_mean, z_scale, x0, P0,
    err, ok, saturated, record, tr_truth, tr_est, tr_cov, tr_heard, tr_z, tr_u,
):  # fmt: skip
    """:func:`run` for every run i of a batch: its own state ``states[i]`` and parameters ``[i]``."""
    for i in range(states.shape[0]):
        run(
            states[i], i, kind, model, sx, sy, r, l, u_max, dt, desired, nominal, u_nom, C,
            range_[i], peak[i], a_kind, a_mean[i], a_scale[i], z_kind, z_mean[i], z_scale[i], x0[i], P0[i],
            err, ok, saturated, record, tr_truth, tr_est, tr_cov, tr_heard, tr_z, tr_u,
        )  # fmt: skip
