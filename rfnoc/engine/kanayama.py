"""Kanayama's tracking law (Kanayama et al., 1990) about the nominal, the common alternative in robotics.

With the error in the robot's frame, e_x = cos th dx + sin th dy, e_y = -sin th dx + cos th dy
(dx, dy = q_o - q), e_th = q_o,th - th, and the nominal's body rates v_o, w_o:
v = v_o cos e_th + k_x e_x, w = w_o + v_o (k_y e_y + k_th sin e_th), turned into wheel speeds.
Written as a correction to u_o, so that a zero error gives u_o to the bit.
"""

from __future__ import annotations

import math

from .jit import step
from .motion import wrap_angle


@step
def command(x, y, th, k, plan, gains):
    """Raw wheel speeds (uR, uL) at sample k for the pose (x, y, th) fed to the law (:mod:`.control`)."""
    nominal, u_nom, _, r, l = plan  # noqa: E741
    k_x, k_y, k_theta = gains
    dx, dy = nominal[k, 0] - x, nominal[k, 1] - y
    c, s = math.cos(th), math.sin(th)
    ex, ey = c * dx + s * dy, -s * dx + c * dy
    eth = wrap_angle(nominal[k, 2] - th)
    v_o = 0.5 * r * (u_nom[k, 0] + u_nom[k, 1])
    dv = v_o * (math.cos(eth) - 1.0) + k_x * ex
    dw = v_o * (k_y * ey + k_theta * math.sin(eth))
    return u_nom[k, 0] + (dv + 0.5 * l * dw) / r, u_nom[k, 1] + (dv - 0.5 * l * dw) / r
