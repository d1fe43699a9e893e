"""A sensor's share of the readings' expected Fisher information about the position (for the PCRB)."""

from __future__ import annotations

from .jit import step


@step
def information_terms(s, p, dx, dy):
    """P_d s^2 (dx^2, dx dy, dy^2): the information times the readings' variance, s the slope factor
    of the mean reading (d mean / d(x, y) = s (dx, dy)) and p the sensor's P_d."""
    if s == 0.0:  # out of range, mostly: nothing to add
        return 0.0, 0.0, 0.0
    w = p * s * s
    return w * dx * dx, w * dx * dy, w * dy * dy
