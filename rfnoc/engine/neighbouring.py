"""The paper's neighbouring optimal control law: u = u_o - C (q - q_o) (saturated by the loop)."""

from __future__ import annotations

from .jit import step
from .motion import wrap_angle


@step
def command(x, y, th, k, plan, gains):
    """Raw wheel speeds (uR, uL) at sample k for the pose (x, y, th) fed to the law (:mod:`.control`)."""
    nominal, u_nom, C, _, _ = plan
    e0, e1, e2 = x - nominal[k, 0], y - nominal[k, 1], wrap_angle(th - nominal[k, 2])
    uR = u_nom[k, 0] - (e0 * C[k, 0, 0] + e1 * C[k, 0, 1] + e2 * C[k, 0, 2])
    uL = u_nom[k, 1] - (e0 * C[k, 1, 0] + e1 * C[k, 1, 1] + e2 * C[k, 1, 2])
    return uR, uL
