"""Per-step statistics of a sweep's grid points over their runs: what consistency tests and the
bound need, which the per-run rows of ``results.csv`` do not hold.

Each chunk writes ``steps/<chunk>.npz`` (atomically) before its rows are appended: for every
grid point in it, sums over its runs at each step, and the point's nominal (what the bound is
taken along: a report reads it, it never solves a plan again). A chunk cut short by a crash is run
again on resume, so a file whose runs appear in a newer file is superseded and skipped when reading.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from .core.consistency import POSE_DOF, band, inside
from .core.metrics import StepErrors
from .core.nominal import Nominal
from .files import atomic_path

Array = NDArray[np.float64]
FIELDS = ("runs", "pos_sq", "nees", "nees_runs", "nees_in", "nis", "nis_dof", "nis_in", "nis_runs", "info_xx",
          "info_xy", "info_yy")  # fmt: skip


def sums(errors: StepErrors, rows: NDArray[np.int64]) -> dict[str, Array]:
    """The per-step sums over the runs ``rows`` of a batch's errors."""
    e = errors
    nees, nis, dof = e.nees[rows], e.nis[rows] if e.nis is not None else None, e.heard[rows]
    lo, hi = band(POSE_DOF)
    finite = np.isfinite(nees)
    out = {
        "runs": np.full(nees.shape[1], float(rows.size)),
        "pos_sq": e.est_position_sq[rows].sum(axis=0),
        "nees": np.where(finite, nees, 0.0).sum(axis=0),
        "nees_runs": finite.sum(axis=0).astype(float),
        "nees_in": inside(nees, lo, hi).sum(axis=0).astype(float),
    }
    if nis is not None:
        heard = (dof > 0) & np.isfinite(nis)
        nlo, nhi = band(dof)
        out.update(
            nis=np.where(heard, nis, 0.0).sum(axis=0), nis_dof=np.where(heard, dof, 0.0).sum(axis=0),
            nis_in=(inside(nis, nlo, nhi) & heard).sum(axis=0).astype(float), nis_runs=heard.sum(axis=0).astype(float),
        )  # fmt: skip
    if e.information is not None:
        info = e.information[:, rows].sum(axis=1)
        out.update(info_xx=info[0], info_xy=info[1], info_yy=info[2])
    return out


NOMINAL = ("t", "desired", "pose", "u")  # stored as nominal_<field>, not summed


def write(
    path: Path, run_ids: list[str], by_point: dict[str, dict[str, Array]], nominals: dict[str, Nominal] | None = None
) -> bool:
    """One chunk's sums and its points' nominals, by point id, atomically; False (and nothing left
    behind) if it cannot be written: these statistics are auxiliary, so a full disk is met where the
    results rows are appended, and the report says over how many runs its per-step statistics are."""
    arrays = {f"{pid}/{name}": v for pid, s in by_point.items() for name, v in s.items()}
    arrays |= {f"{pid}/nominal_{k}": getattr(n, k) for pid, n in (nominals or {}).items() for k in NOMINAL}
    try:
        with atomic_path(path, force=True) as part, open(part, "wb") as f:
            np.savez(f, run_ids=np.array(run_ids), **arrays)  # type: ignore[arg-type]
    except (OSError, ValueError):
        return False
    return True


@dataclass(frozen=True)
class PointSteps:
    """Per-step statistics of one grid point over its runs (sums; see the properties for the tests),
    and its nominal (None in sweeps of earlier versions)."""

    sums: dict[str, Array]
    nominal: Nominal | None = None

    @property
    def runs(self) -> int:
        return int(self.sums["runs"][0])

    def rmse(self) -> Array:
        return np.sqrt(self.sums["pos_sq"] / self.sums["runs"])

    def nees_average(self) -> tuple[Array, Array, Array]:
        """The run-averaged NEES per step and its 95 % band, chi2(3 M) / M over the M runs with a finite NEES."""
        M = self.sums["nees_runs"]
        with np.errstate(invalid="ignore", divide="ignore"):
            avg = self.sums["nees"] / M
            lo, hi = band(POSE_DOF * M)
            return avg, lo / M, hi / M

    def nis_average(self) -> tuple[Array, Array, Array]:
        """The NIS summed over the runs per step, over its summed dof, and that ratio's 95 % band."""
        dof = self.sums["nis_dof"]
        with np.errstate(invalid="ignore", divide="ignore"):
            lo, hi = band(dof)
            return self.sums["nis"] / dof, lo / dof, hi / dof

    def share_in_band(self) -> tuple[Array, Array]:
        """Per step: the share of runs whose NEES, and of runs that heard something whose NIS, is in its band."""
        with np.errstate(invalid="ignore", divide="ignore"):
            return self.sums["nees_in"] / self.sums["runs"], self.sums["nis_in"] / self.sums["nis_runs"]

    def information(self) -> Array:
        """The readings' Fisher information averaged over the runs' truths, ``[N+1, 3]`` (xx, xy, yy)."""
        s = self.sums
        return np.stack([s["info_xx"], s["info_xy"], s["info_yy"]], axis=-1) / s["runs"][:, None]


def read(directory: Path) -> dict[str, PointSteps]:
    """The per-step statistics of every point of a sweep directory (empty if it has none)."""
    files = sorted((directory / "steps").glob("*.npz"), key=lambda p: p.stat().st_mtime_ns, reverse=True)
    seen: set[str] = set()
    total: dict[str, dict[str, Array]] = {}
    nominals: dict[str, dict[str, Array]] = {}
    for f in files:
        with np.load(f) as data:
            ids = set(data["run_ids"].tolist())
            if ids & seen:
                continue  # superseded: its chunk was run again after a crash
            seen |= ids
            for key in data.files:
                if key == "run_ids":
                    continue
                pid, name = key.split("/")
                if name.startswith("nominal_"):  # the same in every chunk of the point
                    nominals.setdefault(pid, {})[name.removeprefix("nominal_")] = data[key]
                    continue
                acc = total.setdefault(pid, {})
                acc[name] = acc[name] + data[key] if name in acc else data[key].copy()
    return {pid: PointSteps(s, Nominal(**nominals[pid]) if pid in nominals else None) for pid, s in total.items()}
