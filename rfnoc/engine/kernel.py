"""The closed loop of one run, compiled: hear, update, record, control law, move, predict.

:func:`loops` builds the loop and the replay of one estimator with one sensing model: the
estimator's module (one file of :mod:`rfnoc.engine.estimators`, behind the seam described there)
and the sensing model's (one file, behind :mod:`rfnoc.engine.sensing`) are constants of the compiled
functions, so each pair's kernel holds only its own code, compiles on its own (on first use), and is
cached on its own; the estimators ask the model their questions through the seam, resolved when
numba compiles. The control law is chosen per run (:mod:`rfnoc.engine.control`). The other steps
are plain compiled functions of their own files (the noise in ``noise``, the motion in ``motion``),
which LLVM inlines where that pays. (numba's IR inlining, ``inline="always"``, copied every step
into every call site: the EKF's kernel then took minutes to compile, and ran no faster.)

Streams of a run (``states[i]``, four PCG64 states): 0 the truth's noise (layout of
:mod:`rfnoc.core.noise`), 1 detection (one uniform per sensor whose P_d is not 0 or 1, when
hearing is random), 2 the estimator's own draws (the particle filter's), 3 the log-distance radio's
(its unknown offsets once, then per sample and sensor within reach a shadowing normal and, with
packet loss, a uniform).
"""

from __future__ import annotations

import functools
import importlib
import math
from typing import Any

import numpy as np

from . import control, noise, sensing
from .jit import jit, step
from .motion import arc, wrap_angle


@step
def record_errors(i, k, tx, ty, tth, m, desired, nominal, count, nis, ess, info, err, ok):
    """Column k of the step errors (metrics.StepErrors) from the truth and the estimate's summary m;
    ``info``: the readings' expected Fisher information at the truth (xx, xy, yy)."""
    ex, ey, et = tx - m[0], ty - m[1], wrap_angle(tth - m[2])
    a, c_, c = m[3], m[4], m[5]
    d, e, f_ = m[6], m[7], m[8]
    c00, c01, c02 = d * f_ - e * e, c * e - c_ * f_, c_ * e - c * d
    c11, c12, c22 = a * f_ - c * c, c_ * c - a * e, a * d - c_ * c_
    det = a * c00 + c_ * c01 + c * c02
    quad = c00 * ex * ex + c11 * ey * ey + c22 * et * et + 2.0 * (c01 * ex * ey + c02 * ex * et + c12 * ey * et)
    pd = (a > 0) and (c22 > 0) and (det > 0)
    dx, dy, nx, ny = tx - desired[k, 0], ty - desired[k, 1], tx - nominal[k, 0], ty - nominal[k, 1]
    err[0, i, k] = math.sqrt(dx * dx + dy * dy)  # as core.metrics: not hypot, 5 % of an EKF run
    err[1, i, k] = math.sqrt(nx * nx + ny * ny)
    err[2, i, k] = ex * ex + ey * ey
    err[3, i, k] = et * et
    err[4, i, k] = quad / (det if pd else np.nan)
    err[5, i, k] = count
    err[6, i, k] = nis
    err[7, i, k] = ess
    err[8, i, k], err[9, i, k], err[10, i, k] = info
    ok[i, k] = pd


@step
def record_pose(out, i, k, m, cov):
    for a in range(3):
        out[i, k, a] = m[a]
    cov[i, k, 0, 0], cov[i, k, 1, 1], cov[i, k, 2, 2] = m[3], m[6], m[8]
    cov[i, k, 0, 1] = cov[i, k, 1, 0] = m[4]
    cov[i, k, 0, 2] = cov[i, k, 2, 0] = m[5]
    cov[i, k, 1, 2] = cov[i, k, 2, 1] = m[7]


@functools.cache
def loops(name: str, sensing_model: str = "quartic") -> tuple[Any, Any]:
    """The compiled closed loop and replay of estimator ``name`` with sensing model ``sensing_model``
    (built once per pair and process)."""
    estimator = importlib.import_module(f"{__package__}.estimators.{name}")
    sm = sensing.MODELS[sensing_model]

    def run_batch(states, est, sens, ctrl, per_run, motion, plan, noise_kinds, x0s, P0s, t0s, out, record, tr):
        """Simulate every run i of a batch from its own PCG64 states ``states[i]`` (module docstring)
        and parameters ``[i]``; write its row of ``err [11, R, N+1]`` (rows: ``rfnoc.engine.ROWS``),
        ``ok``, ``saturated`` and, if ``record``, the trace. Each sample: hear, update, record, then
        (k < N) the control law, move, predict.

        est = (negative, particles, threshold, roughening); sens = (sx, sy, the model's params); ctrl =
        (law, feedback, gains) (``control.command``); per_run = (range, peak, a_mean, a_scale,
        z_mean, z_scale), arrays over the runs; motion = (r, l, u_max, dt); plan = (desired, nominal,
        u_nom, C); noise_kinds = (a_kind, z_kind); out = (err, ok, saturated); tr = (truth, estimate,
        covariance, prior, prior_covariance, heard, readings, control)."""
        ranges, peaks, a_means, a_scales, z_means, z_scales = per_run
        a_kind, z_kind = noise_kinds
        sx, sy, params = sens
        r, l, u_max, dt = motion  # noqa: E741
        desired, nominal, u_nom, C = plan
        err, ok, saturated = out
        tr_truth, tr_est, tr_cov, tr_prior, tr_prior_cov, tr_heard, tr_z, tr_u = tr
        for i in range(states.shape[0]):
            streams, est_st = (states[i, 0], states[i, 1], states[i, 3]), states[i, 2]
            st = streams[0]
            a_mean, a_scale = a_means[i], a_scales[i]
            x0, P0, t0 = x0s[i], P0s[i], t0s[i]
            S, N = sx.shape[0], u_nom.shape[0]
            f = sm.field(sx, sy, ranges[i], peaks[i], params)
            state = sm.start(f, streams[2], t0[0], t0[1])
            u_var = noise.variance(a_kind, a_scale, 2)
            b, m, mp = np.empty(estimator.size(est)), np.empty(9), np.empty(9)
            estimator.init(b, x0, P0, est_st, est)
            z, work = np.empty(S), np.empty(S)
            heard, heard_ids = np.empty(S, dtype=np.bool_), np.empty(S, dtype=np.int64)
            tx, ty, tth = t0[0], t0[1], t0[2]
            z_noise = (z_kind, z_means[i], z_scales[i])
            law_plan = (nominal, u_nom, C, r, l)
            for k in range(N + 1):
                # hear: the sensors the truth hears, their readings
                count, z_bias, z_var, info = sm.observe(f, state, tx, ty, streams, z_noise, z, heard, heard_ids, work)
                if record:
                    estimator.summary(b, mp)
                nis, ess = estimator.update(b, est_st, f, z, heard, heard_ids, count, z_bias, z_var, est)
                estimator.summary(b, m)
                info = (info[0] / z_var, info[1] / z_var, info[2] / z_var)
                record_errors(i, k, tx, ty, tth, m, desired, nominal, count, nis, ess, info, err, ok)
                if record:
                    tr_truth[i, k, 0], tr_truth[i, k, 1], tr_truth[i, k, 2] = tx, ty, tth
                    record_pose(tr_est, i, k, m, tr_cov)
                    record_pose(tr_prior, i, k, mp, tr_prior_cov)
                    for j in range(S):
                        tr_heard[i, k, j], tr_z[i, k, j] = heard[j], z[j]
                if k == N:
                    break
                # the control law, saturated: the paper's u = sat(u_o - C (q_hat - q_o)) by default
                uR_raw, uL_raw = control.command(ctrl, k, m, tx, ty, tth, law_plan)
                uR = -u_max[0] if uR_raw < -u_max[0] else (u_max[0] if uR_raw > u_max[0] else uR_raw)
                uL = -u_max[1] if uL_raw < -u_max[1] else (u_max[1] if uL_raw > u_max[1] else uL_raw)
                saturated[i, k] = (abs(uR_raw) > u_max[0]) or (abs(uL_raw) > u_max[1])
                # move the truth with noisy wheels; predict with the commanded input and the noise model
                xiR, xiL = noise.actuator(st, a_kind, a_mean, a_scale)
                tx, ty, tth = arc(r, l, tx, ty, tth, uR + xiR, uL + xiL, dt)
                estimator.predict(b, est_st, r, l, uR, uL, dt, a_kind, a_mean, a_scale, u_var, est)
                if record:
                    tr_u[i, k, 0], tr_u[i, k, 1] = uR, uL

    def replay(states, est, sens, scalars, plan, x0, P0, logged, out, tr):
        """The estimator alone over one logged run (open loop): update with the logged heard set and
        readings, score against the logged truth, predict with the logged controls over each step's own
        dt (a recording's sample times need not be regular), the wheel noise's spread times each step's
        factor (odometry: its noise per increment, :func:`rfnoc.core.kinematics.odometry_noise_scale`).
        est, sens: as for :func:`run_batch`; scalars = (r, l, range, peak, a_kind, a_mean, a_scale, z_kind,
        z_scale, z_mean); plan = (desired, nominal); logged = (truth, heard, readings, control, dt [N],
        noise factor [N], the heard state negative information is told [N+1, S]: heard, or nothing known
        of the sensor at that row, as heard is for log_distance); out = (err, ok); tr = (estimate,
        covariance, prior, prior_covariance)."""
        sx, sy, params = sens
        r, l, range_, peak, a_kind, a_mean, a_scale, z_kind, z_scale, z_mean = scalars  # noqa: E741
        desired, nominal = plan
        truth, heard_log, z_log, u_log, dts, spread, told = logged
        err, ok = out
        tr_est, tr_cov, tr_prior, tr_prior_cov = tr
        est_st = states[2]
        S, N = sx.shape[0], u_log.shape[0]
        f = sm.field(sx, sy, range_, peak, params)
        u_var = noise.variance(a_kind, a_scale, 2)
        b, m, mp = np.empty(estimator.size(est)), np.empty(9), np.empty(9)
        estimator.init(b, x0, P0, est_st, est)
        heard_ids = np.empty(S, dtype=np.int64)
        for k in range(N + 1):
            count = 0
            for j in range(S):
                if heard_log[k, j]:
                    heard_ids[count] = j
                    count += 1
            z_bias, z_var = sensing.reading_noise(f, z_kind, z_mean, z_scale, count)
            estimator.summary(b, mp)
            nis, ess = estimator.update(b, est_st, f, z_log[k], told[k], heard_ids, count, z_bias, z_var, est)
            estimator.summary(b, m)
            j00, j01, j11 = sensing.information(f, truth[k, 0], truth[k, 1])
            info = (j00 / z_var, j01 / z_var, j11 / z_var)
            record_errors(0, k, truth[k, 0], truth[k, 1], truth[k, 2], m, desired, nominal, count, nis, ess, info,
                          err, ok)  # fmt: skip
            record_pose(tr_est, 0, k, m, tr_cov)
            record_pose(tr_prior, 0, k, mp, tr_prior_cov)
            if k < N:
                c = spread[k]
                estimator.predict(b, est_st, r, l, u_log[k, 0], u_log[k, 1], dts[k], a_kind, a_mean * c, a_scale * c,
                                  u_var * (c * c), est)  # fmt: skip

    # their own cache files, per estimator and sensing model
    run_batch.__qualname__ = f"run_batch_{name}_{sensing_model}"
    replay.__qualname__ = f"replay_{name}_{sensing_model}"
    return jit(run_batch), jit(replay)
