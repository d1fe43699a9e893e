"""``rfnoc calibrate``: RSS measurements and sensor positions (CSV) in, both sensing models fitted
(:mod:`rfnoc.core.calibration`), and the ``sensing:`` block of a scenario out."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np
import yaml

from .core.calibration import LogDistanceFit, QuarticFit, fit_log_distance, fit_quartic
from .errors import CalibrationError, CsvError
from .files import write_file
from .recordings import Sensors, prefix_of, read_measurements, read_sensors, to_unit


@dataclass(frozen=True)
class Calibration:
    """Both fits, and the data they were fitted to: ``distance`` (3-D) and ``horizontal`` ``[M, S]``
    (m) and ``rss`` ``[M, S]`` (dBm, NaN: not heard), sensors in the sensors file's order."""

    measurements: Path
    sensors: Sensors
    log_distance: LogDistanceFit | None  # None: readings in mW with no dBm value (see notes)
    quartic: QuarticFit
    distance: np.ndarray
    horizontal: np.ndarray
    rss: np.ndarray  # dBm (mW when log_distance is None: readings in mW that have no dBm value)
    measured: np.ndarray  # [S] bool: the sensors with a column in the measurements, heard at least once
    unit: str = "dBm"  # of the readings in the measurements file
    notes: tuple[str, ...] = ()  # what the fit left out or could not do, for the table

    def heights(self) -> float | list[float]:
        h = [round(float(v), 6) for v in self.sensors.heights]
        return h[0] if len(set(h)) == 1 else h

    def sensing_block(self, model: Literal["log_distance", "quartic"] = "log_distance") -> dict[str, Any]:
        """The ``sensing:`` section of a scenario with this fit (numbers to 6 significant digits)."""
        if model == "quartic":
            q = self.quartic
            return {"model": "quartic", "peak": _g(q.peak), "range": _g(q.range)}
        f = self.log_distance
        if f is None:
            raise CalibrationError(f"{self.measurements}: {' '.join(self.notes)}; only the quartic was fitted")
        block = {"model": "log_distance", "rss_at_ref": _g(f.rss_at_ref), "ref_distance": _g(f.ref_distance),
                 "exponent": _g(f.exponent), "shadowing_std": _g(f.shadowing_std),
                 "sensitivity": _g(f.sensitivity), "packet_loss": _g(f.packet_loss)}  # fmt: skip
        if f.quantization > 0:
            block["quantization"] = _g(f.quantization)
        if self.heights() != 0.0:
            block["height"] = self.heights()
        if f.offsets is not None:  # known offsets, one per sensor of the sensors file (0: not fitted)
            block["offsets"] = [_g(v) for v in self.sensor_offsets()]
        return block

    def sensor_offsets(self) -> np.ndarray:
        """The fitted offset of each sensor of the sensors file (0 where none was fitted)."""
        o = None if self.log_distance is None else self.log_distance.offsets
        return np.zeros(len(self.sensors.ids)) if o is None else np.pad(o, (0, len(self.sensors.ids) - len(o)))

    def reading_offsets(self) -> np.ndarray:
        """``[M, S']``: the offset of each reading's sensor, the layout of ``rss``."""
        return np.broadcast_to(self.sensor_offsets()[self.measured], self.rss.shape)

    def pit(self) -> np.ndarray:
        """The heard readings' probability integral transform under the fitted truncated normal (uniform
        on [0, 1] when the model holds; the KS p-value of the fit is of these), in reading order."""
        from .core.calibration import probability_integral_transform

        f = self.log_distance
        if f is None:
            raise ValueError("no log-distance fit: readings in mW with no dBm value")
        D, z, offset = self.distance.ravel(), self.rss.ravel(), self.reading_offsets().ravel()
        heard = np.isfinite(z)
        return probability_integral_transform(f, D[heard], z[heard], offset[heard])

    def scenario_yaml(self, model: Literal["log_distance", "quartic"] = "log_distance") -> str:
        """The ``sensing:`` block (and the quartic's measurement noise, and the sensors in the order
        of the sensors file), as YAML to paste into a scenario."""
        doc: dict[str, Any] = {"sensing": self.sensing_block(model)}
        if model == "quartic":
            doc["noise"] = {"measurement": {"model": "gaussian", "mean": 0.0, "std": _g(self.quartic.residual_std)}}
        doc["sensors"] = {"positions": [[_g(x), _g(y)] for x, y in self.sensors.positions],
                          "ids": list(self.sensors.ids)}  # fmt: skip
        head = (f"# rfnoc calibrate {self.measurements.name}: {model} fitted to {self.heard:,} readings "
                f"heard and {self.missed:,} missed.\n# Sensors in the order of the sensors file, by their ids "
                "(a recording's reading columns name them so).\n")  # fmt: skip
        return head + yaml.safe_dump(doc, sort_keys=False)

    def write_block(self, path: Path, model: Literal["log_distance", "quartic"] = "log_distance",
                    force: bool = False) -> Path:  # fmt: skip
        """Write :meth:`scenario_yaml` to ``path`` atomically (:func:`rfnoc.files.write_file`)."""
        return write_file(path, self.scenario_yaml(model), force)

    @property
    def heard(self) -> int:
        return int(np.isfinite(self.rss).sum())

    @property
    def missed(self) -> int:
        return int(self.rss.size - self.heard)

    def to_json(self) -> dict[str, Any]:
        f, q = self.log_distance, self.quartic
        fit = None if f is None else {
            **self.sensing_block(), "stderr": f.stderr, "heard": f.heard, "missed": f.missed,
            "misses_lost": f.misses_lost, "misses_censored": f.misses_censored, "explains_misses": f.explains_misses,
            "residual_std": f.residual_std, "ks_pvalue": f.ks_pvalue, "log_likelihood": f.log_likelihood,
            "offsets_fitted": f.offsets is not None,
        }  # fmt: skip
        return {
            "measurements": str(self.measurements),
            "unit": self.unit,
            "notes": list(self.notes),
            "log_distance": fit,
            "quartic": {**self.sensing_block("quartic"), "residual_std": q.residual_std, "unit": "mW",
                        "heard_beyond": q.heard_beyond, "missed_within": q.missed_within},
        }  # fmt: skip


def _g(v: float) -> float:
    return float(f"{v:.6g}")


def rounding_step(z: np.ndarray) -> float:
    """The step readings are rounded to (e.g. 1 dB, as BLE stacks report), or 0 when they are not:
    every reading a multiple of the smallest gap between distinct readings, with far fewer distinct
    values than readings."""
    values = np.unique(z[np.isfinite(z)])
    if values.size < 2 or values.size > z[np.isfinite(z)].size / 5:
        return 0.0
    step = float(np.min(np.diff(values)))
    units = (values - values[0]) / step
    return round(step, 9) if np.allclose(units, np.round(units), atol=1e-6) else 0.0


MAX_QUANTIZATION = 20.0  # dB; radios round to 1 or 2 dB, a step beyond this is a wrong number


def calibrate(
    measurements: Path, sensors: Path, ref_distance: float = 1.0, quantization: float | None = None,
    offsets: bool = False, allow_large: bool = False,
) -> Calibration:  # fmt: skip
    """Read the measurements and the sensors, match the reading columns to the sensors' ids and fit both
    models: the quartic in mW, the log-distance one in dBm with the readings' rounding (``quantization``
    dB; default: :func:`rounding_step` of the readings) and, with ``offsets``, each sensor's calibration
    offset. Readings in mW (a simulated quartic's, ``mw_<id>``) are converted to dBm for the log-distance
    fit when all are positive; otherwise that fit is not made (``log_distance`` is None, ``notes`` says
    why). A sensor never heard is left out of the fits, with a note. Raises :class:`CsvError` for files
    that do not fit their format or each other, :class:`CalibrationError` for a fit that is no result
    (a parameter on a bound, a flat likelihood, values outside the scenario schema's limits)."""
    if not (isinstance(ref_distance, (int, float)) and math.isfinite(ref_distance) and ref_distance > 0):
        raise ValueError(f"ref_distance must be a finite distance above 0 m, not {ref_distance!r}")
    if quantization is not None and not (
        isinstance(quantization, (int, float)) and 0 <= quantization <= MAX_QUANTIZATION
    ):
        raise ValueError(f"quantization must be 0 (not rounded) or a step of at most {MAX_QUANTIZATION:g} dB, "
                         f"not {quantization!r}")  # fmt: skip
    m, s = read_measurements(measurements, allow_large), read_sensors(sensors, allow_large)
    prefix = prefix_of(m.unit)
    unknown = [i for i in m.ids if i not in s.ids]
    if unknown:
        raise CsvError(f"{measurements}: column(s) {', '.join(prefix + i for i in unknown)} name no sensor of "
                       f"{sensors} (its ids: {', '.join(s.ids)})")  # fmt: skip
    rss = np.full((m.position.shape[0], len(s.ids)), np.nan)
    for col, i in enumerate(m.ids):
        rss[:, s.ids.index(i)] = m.rss[:, col]
    delta = m.position[:, None, :] - s.positions[None, :, :]
    horizontal = np.hypot(delta[..., 0], delta[..., 1])
    distance = np.sqrt(horizontal**2 + s.heights**2)
    measured = np.zeros(len(s.ids), dtype=bool)
    measured[[s.ids.index(i) for i in m.ids]] = True  # a sensor without a column was not listened to
    if not np.isfinite(rss).any():
        raise CalibrationError(f"{measurements}: no sensor was ever heard: nothing to fit")
    notes = []
    where = str(measurements)
    power = to_unit(rss, m.unit, "mW", where)
    try:
        dbm: np.ndarray | None = to_unit(rss, m.unit, "dBm", where)
    except CsvError as e:
        dbm = None
        notes.append(f"log_distance not fitted: {str(e).removeprefix(where + ': ')} (the quartic's readings, in mW)")

    def fit(used: np.ndarray) -> Calibration:
        ld = None
        if dbm is not None:
            step = rounding_step(dbm) if quantization is None else quantization
            index = np.broadcast_to(np.arange(len(s.ids)), rss.shape)[:, used] if offsets else None
            ld = fit_log_distance(distance[:, used], dbm[:, used], ref_distance, step, index)
        qu = fit_quartic(horizontal[:, used], power[:, used])
        return Calibration(measurements, s, ld, qu, distance[:, used], horizontal[:, used],
                           (dbm if dbm is not None else power)[:, used], used, m.unit, tuple(notes))  # fmt: skip

    try:
        cal = fit(measured)
        silent = _silent(cal, distance, horizontal, np.isfinite(rss), measured)
        if silent:  # their misses would be put down to packet loss (or a weak signal) everywhere
            measured[silent] = False
            notes.append(f"sensor(s) {', '.join(s.ids[j] for j in silent)} never heard in {rss.shape[0]:,} readings, "
                         "where the fit expects them heard: left out of the fits (switched off?)")  # fmt: skip
            cal = fit(measured)
        for model in ("log_distance", "quartic") if cal.log_distance is not None else ("quartic",):
            _check_schema(cal.sensing_block(model))
        if cal.log_distance is not None:
            cal = replace(cal, notes=(*notes, *_outliers(cal)))
    except CalibrationError as e:
        raise CalibrationError(f"{measurements}: {e}") from None
    return cal


def _silent(cal: Calibration, distance: np.ndarray, horizontal: np.ndarray, heard: np.ndarray,
            measured: np.ndarray) -> list[int]:  # fmt: skip
    """The sensors never heard although the fit gives hearing none of their readings a chance below
    1e-3 (a sensor out of reach of every receiver position is never heard, and rightly kept)."""
    f = cal.log_distance
    silent = []
    for j in np.flatnonzero(measured & ~heard.any(axis=0)):
        p = f.detection_probability(distance[:, j]) if f is not None else (horizontal[:, j] < cal.quartic.range) * 1.0
        if np.sum(np.log1p(-np.minimum(p, 1.0 - 1e-300))) < np.log(1e-3):
            silent.append(int(j))
    return silent


OUTLIER_SIGMAS = 6.0


def _outliers(cal: Calibration) -> list[str]:
    """A note on heard readings far from the fitted mean: a chance of 2e-9 each under the model, so a few
    are a wrong position, a wrong sensor id or a reflection, and they inflate sigma."""
    f = cal.log_distance
    assert f is not None
    residual = cal.rss - f.mean(cal.distance, cal.reading_offsets())
    far = np.abs(residual[np.isfinite(residual)]) > OUTLIER_SIGMAS * f.shadowing_std
    if not far.any():
        return []
    return [
        f"{int(far.sum()):,} reading(s) lie more than {OUTLIER_SIGMAS:g} sigma from the fitted mean (the largest "
        f"{np.nanmax(np.abs(residual)):.1f} dB off): a wrong position or sensor id, or a reflection?"
    ]


def _check_schema(block: dict[str, Any]) -> None:
    """A fitted block the scenario schema refuses is no result (e.g. a negative exponent from three readings)."""
    from pydantic import ValidationError

    from .scenario import SensingConfig

    try:
        SensingConfig.model_validate(block)
    except ValidationError as e:
        err = e.errors()[0]
        field = ".".join(str(p) for p in err["loc"]) or "the block"
        value = block.get(str(err["loc"][0]), "") if err["loc"] else ""
        raise CalibrationError(
            f"the fitted {block['model']} {field} {value} is outside the scenario's limits ({err['msg']}): not a result"
        ) from None
