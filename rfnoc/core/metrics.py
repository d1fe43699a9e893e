"""Run metrics from per-step errors.

The closed loop fills a :class:`StepErrors` as it goes and a log reader builds the same
object from logged poses, so both reach the numbers through :func:`summarize`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .ekf import Belief
from .kinematics import wrap_angle

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Metric:
    """A run metric: its name (a column of results.csv), unit and definition."""

    name: str
    unit: str
    formula: str


# Every metric of a run, in the order of tables and results.csv: the one place that names them.
REGISTRY = (
    Metric("E_desired", "m s", "integral of |p_d - p| dt (trapezoid): tracking error to the desired path"),
    Metric("E_nominal", "m s", "integral of |p_o - p| dt (trapezoid): tracking error to the nominal"),
    Metric("error_nominal_mean", "m", "mean over the samples of |p_o - p|"),
    Metric("error_nominal_max", "m", "largest |p_o - p|"),
    Metric("error_desired_mean", "m", "mean over the samples of |p_d - p|"),
    Metric("error_desired_max", "m", "largest |p_d - p|"),
    Metric("rmse_position", "m", "sqrt(mean |p_hat - p|^2): the estimate's position error"),
    Metric("rmse_heading", "rad", "sqrt(mean (theta_hat - theta)^2), wrapped"),
    Metric("nees_mean", "", "mean of e' P^-1 e over the samples (3 when consistent)"),
    Metric("nees_in_band", "", "share of samples with the NEES inside its 95 % chi2(3) band"),
    Metric("nis_mean", "per dof", "NIS summed over the samples with a reading, per summed dof (1 when consistent)"),
    Metric("nis_in_band", "", "share of those samples with the NIS inside its 95 % chi2(dof) band"),
    Metric("visible_mean", "sensors", "mean number of sensors heard"),
    Metric("blind_fraction", "", "share of samples with no sensor heard"),
    Metric("saturated_fraction", "", "share of samples with a wheel command clipped at its limit"),
)
METRICS = tuple(m.name for m in REGISTRY)
UNITS = {m.name: m.unit for m in REGISTRY}


def label(name: str) -> str:
    """A metric with its unit, for tables and figure axes: ``E_nominal (m s)``."""
    unit = UNITS.get(name, "")
    return f"{name} ({unit})" if unit else name


def nees(ex: Array, ey: Array, et: Array, b: Belief) -> tuple[Array, NDArray[np.bool_]]:
    """Normalised estimation error squared ``e' P^-1 e`` and whether P is positive definite.

    Written out with the adjugate of the symmetric P, far cheaper than a batched solve.
    """
    a, c_, c = b.p00, b.p01, b.p02
    d, e, f = b.p11, b.p12, b.p22
    c00, c01, c02 = d * f - e * e, c * e - c_ * f, c_ * e - c * d
    c11, c12, c22 = a * f - c * c, c_ * c - a * e, a * d - c_ * c_
    det = a * c00 + c_ * c01 + c * c02
    quad = c00 * ex * ex + c11 * ey * ey + c22 * et * et + 2 * (c01 * ex * ey + c02 * ex * et + c12 * ey * et)
    pd = (a > 0) & (c22 > 0) & (det > 0)
    return quad / np.where(pd, det, np.nan), pd


@dataclass
class StepErrors:
    """Per-run, per-step error signals, ``[R, N+1]`` (``saturated`` ``[R, N]``).

    Attributes: distance of the true position to the desired and to the nominal one,
    squared position and heading estimate errors, NEES, covariance positive definite,
    number of sensors heard, wheel saturated over the sample; where the engine gives them, the
    NIS of the heard readings (NaN when none is heard), the effective sample size (NaN but for
    a particle filter) and the readings' expected Fisher information at the truth, ``[3, R, N+1]``
    (its position block: xx, xy, yy), for the PCRB.
    """

    to_desired: Array
    to_nominal: Array
    est_position_sq: Array
    est_heading_sq: Array
    nees: Array
    covariance_ok: NDArray[np.bool_]
    heard: Array
    saturated: NDArray[np.bool_]
    nis: Array | None = None
    ess: Array | None = None
    information: Array | None = None

    @classmethod
    def empty(cls, runs: int, steps: int) -> StepErrors:
        f = lambda: np.zeros((runs, steps + 1))  # noqa: E731
        return cls(f(), f(), f(), f(), f(), np.ones((runs, steps + 1), bool), f(), np.zeros((runs, steps), bool))

    def record(self, k: int, truth: tuple[Array, Array, Array], b: Belief, desired: Array, nominal: Array,
               heard: Array) -> None:  # fmt: skip
        """Fill column k from the true pose components, the belief and the counts heard, all ``[R]``."""
        for name, value in _errors(truth, b, desired, nominal).items():
            getattr(self, name)[:, k] = value
        self.heard[:, k] = heard

    @classmethod
    def from_poses(
        cls, desired: Array, nominal: Array, truth: Array, est: Array, P: Array, heard: Array, saturated: Array,
        nis: Array | None = None, nees_dof: int = 3,
    ) -> StepErrors:  # fmt: skip
        """Build from one run's logged arrays (``[N+1, 3]`` etc.): time takes the batch's place.
        ``nees_dof`` 2: a tag's position alone was estimated (its NEES and no heading error)."""
        b = Belief.from_arrays(est, P)
        c = {
            name: v[None]
            for name, v in _errors((truth[:, 0], truth[:, 1], truth[:, 2]), b, desired.T, nominal.T).items()
        }
        errors = cls(
            c["to_desired"], c["to_nominal"], c["est_position_sq"], c["est_heading_sq"], c["nees"],
            c["covariance_ok"].astype(bool), heard[None].astype(float), saturated[None].astype(bool),
            None if nis is None else nis[None],
        )  # fmt: skip
        return errors.of_position(est, P, truth) if nees_dof == 2 else errors

    def of_position(self, est: Array, P: Array, truth: Array) -> StepErrors:
        """One run's errors when only the position was estimated (a tag's): its NEES over the position
        (``est`` ``[N+1, 3]``, ``P`` ``[N+1, 3, 3]``), no heading error."""
        from dataclasses import replace

        from .consistency import position_nees

        return replace(self, nees=position_nees(est, P, truth)[None],
                       est_heading_sq=np.full_like(self.est_heading_sq, np.nan))  # fmt: skip

    def status(self, sensing_range: float | Array, dt: float, initial_spread: float | Array = 0.0,
               t: Array | None = None) -> list[tuple[str, str]]:  # fmt: skip
        """``(status, reason)`` of each run: ``("ok", "")`` or its first fault.

        ``nonfinite``: a NaN or infinity appeared; ``covariance``: the estimator's covariance
        stopped being positive definite; ``diverged``: the position estimate strayed more
        than twice the sensing range from the truth, so the sensors it hears no longer
        match where it thinks it is, or, if that is larger, more than three standard
        deviations of the initial belief (``initial_spread``, see :func:`initial_spread`):
        an estimate still within what it was told at the start has not lost the robot. Reasons
        give sample k's time as k dt, or ``t[k]`` when the sample times ``t`` are given.
        """
        at = (lambda k: k * dt) if t is None else (lambda k: float(t[k]))  # noqa: E731
        finite = np.isfinite(self.est_position_sq) & np.isfinite(self.to_nominal)
        runs = self.to_nominal.shape[:1]
        twice = 2.0 * np.broadcast_to(np.asarray(sensing_range, dtype=float), runs)
        spread = 3.0 * np.broadcast_to(np.asarray(initial_spread, dtype=float), runs)
        limit = np.maximum(twice, spread)
        with np.errstate(invalid="ignore"):
            diverged = self.est_position_sq > (limit * limit)[:, None]
        out = []
        # which runs are ok, reduced over time at once (a reduction per run was most of this function's time)
        all_finite = np.all(finite, axis=1).tolist()
        all_pd = np.all(self.covariance_ok, axis=1).tolist()
        any_diverged = np.any(diverged, axis=1).tolist()
        for r in range(self.to_nominal.shape[0]):
            if all_finite[r] and all_pd[r] and not any_diverged[r]:
                out.append(("ok", ""))
            elif not all_finite[r]:
                k = int(np.argmin(finite[r]))
                out.append(("nonfinite", f"the state or estimate became NaN or infinite at t = {at(k):.1f} s"))
            elif not all_pd[r]:
                k = int(np.argmin(self.covariance_ok[r]))
                out.append(
                    ("covariance", f"the estimator's covariance stopped being positive definite at t = {at(k):.1f} s")
                )
            else:
                k = int(np.argmax(diverged[r]))
                off = float(np.sqrt(self.est_position_sq[r, k]))
                why = "twice the sensing range" if twice[r] >= spread[r] else "three initial standard deviations"
                out.append(("diverged", f"the position estimate was {off:.2f} m off at t = {at(k):.1f} s "
                                        f"(limit: {why}, {limit[r]:.2f} m)"))  # fmt: skip
        return out


def initial_spread(P0: Array) -> Array:
    """The initial belief's position standard deviation along its widest axis, per run (P0 ``[..., 3, 3]``)."""
    return np.sqrt(np.linalg.eigvalsh(np.asarray(P0, dtype=float)[..., :2, :2])[..., -1])


def _errors(truth: tuple[Array, Array, Array], b: Belief, desired: Array, nominal: Array) -> dict[str, Any]:
    """Elementwise error signals; ``desired`` and ``nominal`` index their components first."""
    tx, ty, tth = truth
    ex, ey, et = tx - b.x, ty - b.y, wrap_angle(tth - b.th)
    value, pd = nees(ex, ey, et, b)
    dx, dy, nx, ny = tx - desired[0], ty - desired[1], tx - nominal[0], ty - nominal[1]
    return {  # distances as sqrt(dx^2 + dy^2), not hypot: a fifth of its cost in the compiled loop, metres apart
        "to_desired": np.sqrt(dx * dx + dy * dy),
        "to_nominal": np.sqrt(nx * nx + ny * ny),
        "est_position_sq": ex * ex + ey * ey,
        "est_heading_sq": et * et,
        "nees": value,
        "covariance_ok": pd,
    }


def summarize(errors: StepErrors, dt: float, nees_dof: int = 3) -> dict[str, Array]:
    """Every metric of :data:`METRICS`, one value per run (the NIS ones NaN when not recorded).

    ``nees_in_band``: share of steps with the NEES inside its 95 % chi-square(``nees_dof``) band (3: the
    pose; 2: a tag's position);
    ``nis_mean``: the NIS per degree of freedom over the steps with something heard (1 when
    consistent); ``nis_in_band``: share of those steps with the NIS inside its chi-square band.
    """
    from .consistency import nees_in_band, nis_in_band, nis_per_dof

    nan = np.full(errors.nees.shape[0], np.nan)
    nis = errors.nis

    def integral(e: Array) -> Array:
        return dt * (e.sum(axis=1) - 0.5 * (e[:, 0] + e[:, -1]))  # trapezoid on the sample grid

    return {
        "E_desired": integral(errors.to_desired),
        "E_nominal": integral(errors.to_nominal),
        "error_nominal_mean": errors.to_nominal.mean(axis=1),
        "error_nominal_max": errors.to_nominal.max(axis=1),
        "error_desired_mean": errors.to_desired.mean(axis=1),
        "error_desired_max": errors.to_desired.max(axis=1),
        "rmse_position": np.sqrt(errors.est_position_sq.mean(axis=1)),
        "rmse_heading": np.sqrt(errors.est_heading_sq.mean(axis=1)),
        "nees_mean": errors.nees.mean(axis=1),
        "nees_in_band": nees_in_band(errors.nees, nees_dof),
        "nis_mean": nan if nis is None else nis_per_dof(nis, errors.heard),
        "nis_in_band": nan if nis is None else nis_in_band(nis, errors.heard),
        "visible_mean": errors.heard.mean(axis=1),
        "blind_fraction": (errors.heard == 0).mean(axis=1),
        "saturated_fraction": errors.saturated.mean(axis=1),
    }
