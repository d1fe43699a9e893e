"""The closed loop of one run, compiled: hear, update, record, control law, move, predict.

:func:`loops` builds the loop and the replay of one estimator: the estimator's module (one file of
:mod:`rfnoc.engine.estimators`, its steps behind the seam described there) is a constant of the
compiled functions, so each kind's kernel holds only its own estimator, compiles on its own, and
is cached on its own. The other steps are plain compiled functions of their own files (the sensing
model in ``quartic``, ``log_distance`` and ``detection`` behind ``sensing``, the control laws in
``neighbouring`` and ``kanayama``, the noise in ``noise``, the motion in ``motion``), which LLVM
inlines where that pays. (numba's IR inlining, ``inline="always"``, copied every step into every
call site: the EKF's kernel then took minutes to compile, and ran no faster.)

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

from . import detection, kanayama, log_distance, neighbouring, noise, random, sensing
from .jit import jit, step
from .motion import arc, wrap_angle
from .sensing import Field

NEIGHBOURING, KANAYAMA = 0, 1  # control laws (controller.law)
GATE_SIGMAS = 8.0  # log_distance: a sensor whose mean RSS is this many stds below the sensitivity is out of reach
ESTIMATE, TRUTH, NONE = 0, 1, 2  # what the law is fed (controller.feedback); NONE: u = u_o


@step
def controller_command(ctrl, k, m, tx, ty, tth, nominal, u_nom, C, r, l):  # noqa: E741
    """The law's raw wheel speeds at sample k, fed the estimate's pose m[:3] or the truth (or nothing)."""
    law, feedback, k_x, k_y, k_theta = ctrl
    if feedback == NONE:
        return u_nom[k, 0], u_nom[k, 1]
    x, y, th = (m[0], m[1], m[2]) if feedback == ESTIMATE else (tx, ty, tth)
    if law == KANAYAMA:
        return kanayama.command(x, y, th, k, nominal, u_nom, r, l, k_x, k_y, k_theta)
    return neighbouring.command(x, y, th, k, nominal, u_nom, C)


@step
def information_terms(f, j, d2, dx, dy, p):
    """A sensor's share of the readings' expected Fisher information at the truth (for the PCRB), times
    the readings' variance: P_d s^2 (dx^2, dx dy, dy^2), s the slope factor of the mean reading."""
    s = sensing.slope(f, j, d2)
    if s == 0.0:  # out of range, mostly: nothing to add
        return 0.0, 0.0, 0.0
    w = p * s * s
    return w * dx * dx, w * dx * dy, w * dy * dy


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
    err[0, i, k] = math.hypot(tx - desired[k, 0], ty - desired[k, 1])
    err[1, i, k] = math.hypot(tx - nominal[k, 0], ty - nominal[k, 1])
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


@jit
def field(sx, sy, model, range_, peak, det_kind, width, miss, pl):
    """The run's :class:`Field`; pl = (rss, 5 n, d0^2, shadowing std, sensitivity, loss, h^2 [S], known
    offsets [S], correlation distance, quantization, unknown offsets' std) (log_distance)."""
    range2 = range_ * range_
    rss, n5, d0sq, sigma, sensitivity, loss, h2, offset = pl[0], pl[1], pl[2], pl[3], pl[4], pl[5], pl[6], pl[7]
    a = n5 / log_distance.LN10
    level = rss + offset + a * math.log(d0sq)
    return Field(sx, sy, model, range_, range2, peak / (range2 * range2), det_kind, width, miss, a, sigma,
                 sensitivity, loss, h2, level)  # fmt: skip


@functools.cache
def loops(name: str) -> tuple[Any, Any]:
    """The compiled closed loop and replay of estimator ``name`` (built once per kind and process)."""
    estimator = importlib.import_module(f"{__package__}.estimators.{name}")

    def run_batch(states, est, sens, ctrl, per_run, motion, plan, noise_kinds, x0s, P0s, t0s, out, record, tr):
        """Simulate every run i of a batch from its own PCG64 states ``states[i]`` (module docstring)
        and parameters ``[i]``; write its row of ``err [11, R, N+1]`` (rows: ``rfnoc.engine.ROWS``),
        ``ok``, ``saturated`` and, if ``record``, the trace. Each sample: hear, update, record, then
        (k < N) the control law, move, predict.

        est = (negative, particles, threshold, roughening); sens = (model, det_kind, width, miss, sx,
        sy, pl); ctrl = (law, feedback, k_x, k_y, k_theta) (Kanayama's gains); per_run = (range,
        peak, a_mean, a_scale, z_mean, z_scale), arrays over the runs; motion = (r, l, u_max, dt);
        plan = (desired, nominal, u_nom, C); noise_kinds = (a_kind, z_kind); out = (err, ok,
        saturated); tr = (truth, estimate, covariance, prior, prior_covariance, heard, readings, control)."""
        ranges, peaks, a_means, a_scales, z_means, z_scales = per_run
        a_kind, z_kind = noise_kinds
        model, det_kind, width, miss, sx, sy, pl = sens
        r, l, u_max, dt = motion  # noqa: E741
        desired, nominal, u_nom, C = plan
        err, ok, saturated = out
        tr_truth, tr_est, tr_cov, tr_prior, tr_prior_cov, tr_heard, tr_z, tr_u = tr
        for i in range(states.shape[0]):
            st, det_st, est_st, sh_st = states[i, 0], states[i, 1], states[i, 2], states[i, 3]
            range_, a_mean, a_scale, z_mean, z_scale = ranges[i], a_means[i], a_scales[i], z_means[i], z_scales[i]
            x0, P0, t0 = x0s[i], P0s[i], t0s[i]
            S, N = sx.shape[0], u_nom.shape[0]
            f = field(sx, sy, model, range_, peaks[i], det_kind, width, miss, pl)
            range2 = f.range2
            random_hearing = detection.is_random(det_kind, miss)
            path_loss = model == sensing.LOG_DISTANCE
            corr, quant, offset_std = pl[8], pl[9], pl[10]
            inv_sigma = 1.0 / f.sigma if path_loss else 0.0
            # log_distance: each sensor's shadowing, the path since it was last drawn (its correlation is
            # exp(-path / corr), so a draw skipped while a sensor is out of reach is made up exactly later),
            # its unknown offset, and the squared distance beyond which its mean RSS is GATE_SIGMAS
            # shadowing stds below the sensitivity (heard with probability < 1e-15: not drawn, not heard)
            psi, since, unknown, gate2 = np.zeros(S), np.full(S, np.inf), np.zeros(S), np.full(S, np.inf)
            if path_loss:
                for j in range(S):
                    if offset_std > 0.0:
                        unknown[j] = offset_std * random.standard_normal(sh_st)
                    gate2[j] = (
                        math.exp((f.level[j] + unknown[j] - f.sensitivity + GATE_SIGMAS * f.sigma) / f.a) - f.h2[j]
                    )
            px, py = t0[0], t0[1]
            u_var = noise.variance(a_kind, a_scale, 2)
            b, m, mp = np.empty(estimator.size(est)), np.empty(9), np.empty(9)
            estimator.init(b, x0, P0, est_st, est)
            z, work, mu_of = np.empty(S), np.empty(S), np.empty(S)
            heard, heard_ids = np.empty(S, dtype=np.bool_), np.empty(S, dtype=np.int64)
            tx, ty, tth = t0[0], t0[1], t0[2]
            for k in range(N + 1):
                # hear: the sensors the truth hears (in range, drawn from P_d, or the radio's packets), their readings
                count = 0
                j00 = j01 = j11 = 0.0
                moved = 0.0
                if path_loss:  # the path since the last sample, for the shadowing's correlation
                    moved = math.hypot(tx - px, ty - py)
                    px, py = tx, ty
                if path_loss:  # the mean RSS of every sensor in reach, for its packet and its P_d: a logarithm
                    for j in range(S):  # each, in a loop of their own, where they overlap
                        dx, dy = tx - sx[j], ty - sy[j]
                        d2 = dx * dx + dy * dy
                        mu_of[j] = sensing.mean(f, j, d2) if d2 <= gate2[j] else -np.inf
                for j in range(S):
                    dx, dy = tx - sx[j], ty - sy[j]
                    d2 = dx * dx + dy * dy
                    if path_loss:  # heard when the packet's RSS clears the sensitivity and it is not lost
                        since[j] += moved
                        if d2 > gate2[j]:
                            heard[j], z[j], p = False, 0.0, 0.0
                        else:
                            g = random.standard_normal(sh_st)
                            if corr > 0.0:  # since is inf before a first draw
                                rho = math.exp(-since[j] / corr)
                                psi[j] = rho * psi[j] + math.sqrt(1.0 - rho * rho) * f.sigma * g
                            else:  # white: the same number, without a square root on the way to the packet
                                psi[j] = f.sigma * g
                            since[j] = 0.0
                            rss = mu_of[j] + unknown[j] + psi[j]
                            heard[j] = rss >= f.sensitivity and (f.loss == 0.0 or random.next_double(sh_st) >= f.loss)
                            z[j] = (math.floor(rss / quant + 0.5) * quant if quant > 0.0 else rss) if heard[j] else 0.0
                            p = log_distance.probability_of_bound(mu_of[j], f.sensitivity, inv_sigma, f.loss)
                    elif random_hearing:
                        p = sensing.probability(f, j, d2)
                        heard[j] = p > 0.0 and (p >= 1.0 or random.next_double(det_st) < p)
                    else:
                        heard[j] = sensing.heard(model, d2, range2)
                        p = 1.0 if heard[j] else 0.0  # the hard rule's P_d (the slope is 0 beyond the range)
                    a, c, e = information_terms(f, j, d2, dx, dy, p) if p > 0.0 else (0.0, 0.0, 0.0)
                    if a != 0.0 or e != 0.0:
                        j00, j01, j11 = j00 + a, j01 + c, j11 + e
                    if not path_loss:
                        z[j] = sensing.mean(f, j, d2) if heard[j] else 0.0
                    if heard[j]:
                        heard_ids[count] = j
                        count += 1
                if path_loss:
                    z_var = log_distance.reading_variance(f.sigma, quant)
                else:
                    noise.measurement(st, z_kind, z_mean, z_scale, heard_ids, count, work, z)
                    z_var = noise.variance(z_kind, z_scale, count)
                if record:
                    estimator.summary(b, mp)
                z_bias = 0.0 if path_loss else z_mean
                nis, ess = estimator.update(b, est_st, f, z, heard, heard_ids, count, z_bias, z_var, est)
                estimator.summary(b, m)
                info = (j00 / z_var, j01 / z_var, j11 / z_var)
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
                uR_raw, uL_raw = controller_command(ctrl, k, m, tx, ty, tth, nominal, u_nom, C, r, l)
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
        dt (a recording's sample times need not be regular). est, sens: as for :func:`run_batch`;
        scalars = (r, l, range, peak, a_kind, a_mean, a_scale, z_kind, z_scale, z_mean); plan =
        (desired, nominal); logged = (truth, heard, readings, control, dt [N]); out = (err, ok); tr =
        (estimate, covariance, prior, prior_covariance)."""
        model, det_kind, width, miss, sx, sy, pl = sens
        r, l, range_, peak, a_kind, a_mean, a_scale, z_kind, z_scale, z_mean = scalars  # noqa: E741
        desired, nominal = plan
        truth, heard_log, z_log, u_log, dts = logged
        err, ok = out
        tr_est, tr_cov, tr_prior, tr_prior_cov = tr
        est_st = states[2]
        S, N = sx.shape[0], u_log.shape[0]
        f = field(sx, sy, model, range_, peak, det_kind, width, miss, pl)
        path_loss = model == sensing.LOG_DISTANCE
        if path_loss:
            z_mean = 0.0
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
            z_var = (
                log_distance.reading_variance(f.sigma, pl[9]) if path_loss else noise.variance(z_kind, z_scale, count)
            )
            estimator.summary(b, mp)
            nis, ess = estimator.update(b, est_st, f, z_log[k], heard_log[k], heard_ids, count, z_mean, z_var,
                                        est)  # fmt: skip
            estimator.summary(b, m)
            j00 = j01 = j11 = 0.0
            for j in range(S):
                dx, dy = truth[k, 0] - sx[j], truth[k, 1] - sy[j]
                d2 = dx * dx + dy * dy
                a, c, e = information_terms(f, j, d2, dx, dy, sensing.probability_of_bound(f, j, d2))
                j00, j01, j11 = j00 + a, j01 + c, j11 + e
            info = (j00 / z_var, j01 / z_var, j11 / z_var)
            record_errors(0, k, truth[k, 0], truth[k, 1], truth[k, 2], m, desired, nominal, count, nis, ess, info,
                          err, ok)  # fmt: skip
            record_pose(tr_est, 0, k, m, tr_cov)
            record_pose(tr_prior, 0, k, mp, tr_prior_cov)
            if k < N:
                estimator.predict(
                    b, est_st, r, l, u_log[k, 0], u_log[k, 1], dts[k], a_kind, a_mean, a_scale, u_var, est
                )

    run_batch.__qualname__, replay.__qualname__ = f"run_batch_{name}", f"replay_{name}"  # their own cache files
    return jit(run_batch), jit(replay)
