"""Run metrics from per-step errors.

The closed loop fills a :class:`StepErrors` as it goes and a log reader builds the same
object from logged poses, so both reach the numbers through :func:`summarize`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .kinematics import wrap_angle

Array = NDArray[np.float64]

METRICS = (
    "E_desired",
    "E_nominal",
    "error_nominal_mean",
    "error_nominal_max",
    "error_desired_mean",
    "error_desired_max",
    "rmse_position",
    "rmse_heading",
    "nees_mean",
    "visible_mean",
    "blind_fraction",
    "saturated_fraction",
)


def nees(err: Array, P: Array) -> tuple[Array, NDArray[np.bool_]]:
    """Normalised estimation error squared ``e' P^-1 e`` and whether P is positive definite.

    ``err[..., 3]``, ``P[..., 3, 3]`` symmetric; written out with the adjugate, which is
    far cheaper than a batched solve for 3x3 matrices.
    """
    a, b, c = P[..., 0, 0], P[..., 0, 1], P[..., 0, 2]
    d, e, f = P[..., 1, 1], P[..., 1, 2], P[..., 2, 2]
    c00, c01, c02 = d * f - e * e, c * e - b * f, b * e - c * d
    c11, c12, c22 = a * f - c * c, b * c - a * e, a * d - b * b
    det = a * c00 + b * c01 + c * c02
    ex, ey, et = err[..., 0], err[..., 1], err[..., 2]
    quad = c00 * ex * ex + c11 * ey * ey + c22 * et * et + 2 * (c01 * ex * ey + c02 * ex * et + c12 * ey * et)
    pd = (a > 0) & (c22 > 0) & (det > 0)
    return quad / np.where(pd, det, np.nan), pd


@dataclass
class StepErrors:
    """Per-run, per-step error signals, ``[R, N+1]`` (``saturated`` ``[R, N]``).

    Attributes: distance of the true position to the desired and to the nominal one,
    squared position and heading estimate errors, NEES, covariance positive definite,
    number of sensors heard, wheel saturated over the sample.
    """

    to_desired: Array
    to_nominal: Array
    est_position_sq: Array
    est_heading_sq: Array
    nees: Array
    covariance_ok: NDArray[np.bool_]
    heard: Array
    saturated: NDArray[np.bool_]

    @classmethod
    def empty(cls, runs: int, steps: int) -> StepErrors:
        f = lambda: np.zeros((runs, steps + 1))  # noqa: E731
        return cls(f(), f(), f(), f(), f(), np.ones((runs, steps + 1), bool), f(), np.zeros((runs, steps), bool))

    def record(self, k: int, truth: Array, est: Array, P: Array, desired: Array, nominal: Array, heard: Array) -> None:
        """Fill column k from poses ``[R, 3]``, covariances ``[R, 3, 3]`` and counts ``[R]``."""
        self.to_desired[:, k] = np.hypot(*(truth[:, :2] - desired[:2]).T)
        self.to_nominal[:, k] = np.hypot(*(truth[:, :2] - nominal[:2]).T)
        e = truth - est
        e[:, 2] = wrap_angle(e[:, 2])
        self.est_position_sq[:, k] = e[:, 0] ** 2 + e[:, 1] ** 2
        self.est_heading_sq[:, k] = e[:, 2] ** 2
        self.nees[:, k], self.covariance_ok[:, k] = nees(e, P)
        self.heard[:, k] = heard

    @classmethod
    def from_poses(
        cls, desired: Array, nominal: Array, truth: Array, est: Array, P: Array, heard: Array, saturated: Array
    ) -> StepErrors:
        """Build from whole logged arrays of one run (``[N+1, 3]`` etc.) as a batch of one."""
        out = cls.empty(1, truth.shape[0] - 1)
        for k in range(truth.shape[0]):
            out.record(k, truth[k][None], est[k][None], P[k][None], desired[k], nominal[k], heard[k][None])
        out.saturated[0] = saturated
        return out

    def status(self, sensing_range: float) -> list[str]:
        """``ok``, or the first fault of each run.

        ``nonfinite``: a NaN or infinity appeared; ``covariance``: the EKF covariance
        stopped being positive definite; ``diverged``: the position estimate strayed more
        than twice the sensing range from the truth, so the sensors it hears no longer
        match where it thinks it is.
        """
        finite = np.isfinite(self.est_position_sq) & np.isfinite(self.to_nominal)
        diverged = self.est_position_sq > (2.0 * sensing_range) ** 2
        out = []
        for r in range(self.to_nominal.shape[0]):
            if not finite[r].all():
                out.append("nonfinite")
            elif not self.covariance_ok[r].all():
                out.append("covariance")
            elif diverged[r].any():
                out.append("diverged")
            else:
                out.append("ok")
        return out


def summarize(errors: StepErrors, dt: float) -> dict[str, Array]:
    """Every metric of :data:`METRICS`, one value per run."""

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
        "visible_mean": errors.heard.mean(axis=1),
        "blind_fraction": (errors.heard == 0).mean(axis=1),
        "saturated_fraction": errors.saturated.mean(axis=1),
    }
