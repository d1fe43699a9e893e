"""Per-sensor reading biases as estimator states (``estimator.shadowing: gauss_markov``,
``estimator.offsets: estimate``): the model both the estimators and the bound use.

A reading of sensor j is z_j = P_j(D) + b_j + v_j. The bias b_j has up to two components, each a
Gauss-Markov process along the robot's path with its own stationary variance:

- **shadowing** (``gauss_markov``): b ← ρ b + √(1 − ρ²) σ_m ε, ρ = exp(−Δs / d_c), Δs the path over
  the step (the simulator's Gudmundson shadowing, :mod:`rfnoc.engine.log_distance`);
- **offset** (``estimate``): constant, d_c → ∞, prior std σ_o (calibration online).

v_j is the part of the reading's noise the biases leave white: the shadowing's share
``white_fraction`` (of σ², the rest σ_m² is the correlated state) and the rounding's q²/12. With white
shadowing (``shadowing: white``) v_j carries all of σ².
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


@dataclass(frozen=True)
class BiasModel:
    """Stationary variances (dB²) of the bias components, the shadowing's correlation distance (m) and
    the white variance v left in each reading. A component of variance 0 is absent."""

    shadowing_var: float  # σ_m², correlated over correlation_distance
    correlation_distance: float
    offset_var: float  # σ_o², constant
    white_var: float

    @property
    def components(self) -> tuple[float, ...]:
        """The variances of the components present: shadowing first, then the offset."""
        return tuple(v for v in (self.shadowing_var, self.offset_var) if v > 0.0)

    def correlations(self, path: float | Array) -> Array:
        """ρ of each component over ``path`` m: ``[..., C]``."""
        path = np.asarray(path, dtype=float)
        rho = []
        if self.shadowing_var > 0.0:
            rho.append(np.exp(-path / self.correlation_distance))
        if self.offset_var > 0.0:
            rho.append(np.ones_like(path))
        return np.stack(rho, axis=-1) if rho else np.zeros((*path.shape, 0))

    def transition(self, path: float) -> tuple[Array, Array]:
        """The biases' (diagonal) transition and process noise over ``path`` m, per component."""
        rho = self.correlations(path)
        return rho, (1.0 - rho * rho) * np.asarray(self.components)


def of_truth(shadowing_std: float, correlation_distance: float, offset_std: float, quantization: float) -> BiasModel:
    """The simulator's own radio as a bias model: all of the shadowing correlated when it is (white
    otherwise), the drawn offsets, rounding left white. What the bound with biases assumes. With no white
    part at all (correlated, not rounded) the expected information of a reading heard with any P_d > 0 is
    infinite and the bound degenerate: the white part is then floored at :data:`WHITE_FLOOR` of σ² (on the
    paper's radio the bound moves by under 2 % from 0.1 % to 10 %)."""
    s2 = shadowing_std**2
    correlated = correlation_distance > 0.0
    white = (0.0 if correlated else s2) + quantization**2 / 12.0
    return BiasModel(s2 if correlated else 0.0, correlation_distance, offset_std**2, max(white, WHITE_FLOOR * s2))


WHITE_FLOOR = 1e-3
