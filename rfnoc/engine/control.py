"""The control-law seam of the engine: the laws, one file each, listed in :data:`LAWS`.

A law's file holds ``command(x, y, th, k, plan, gains) -> (uR, uL)``: the raw wheel speeds at sample k
for the pose (x, y, th) it is fed, with plan = (nominal [N+1, 3], u_nom [N, 2], C [N, 2, 3], r, l)
and gains = (k_x, k_y, k_theta) (``nominal.gains``). The loop saturates them.

The law is chosen per run, at run time: :func:`command` calls the one at its index in :data:`LAWS`
through a chain of compiled functions built from the registry (no list of laws anywhere else).
Adding a law: its file, one line in :data:`LAWS`, the literal of ``controller.law`` in
:mod:`rfnoc.scenario`, and its tests.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from . import kanayama, neighbouring
from .jit import step

# controller.law -> its compiled law
LAWS = {"neighbouring": neighbouring, "kanayama": kanayama}
ESTIMATE, TRUTH, NONE = 0, 1, 2  # what the law is fed (controller.feedback); NONE: u = u_o


def _chain(names: list[str]) -> Callable[..., Any]:
    """A compiled ``pick(law, x, y, th, k, plan, gains)`` calling law ``names[law]`` (each link its own
    function and cache file)."""
    first = LAWS[names[0]].command
    if len(names) == 1:

        def pick(law, x, y, th, k, plan, gains):
            return first(x, y, th, k, plan, gains)

    else:
        rest = _chain(names[1:])

        def pick(law, x, y, th, k, plan, gains):
            if law == 0:
                return first(x, y, th, k, plan, gains)
            return rest(law - 1, x, y, th, k, plan, gains)

    pick.__qualname__ = f"pick_from_{names[0]}"
    return step(pick)


_pick = _chain(list(LAWS))


@step
def command(ctrl, k, m, tx, ty, tth, plan):
    """The law's raw wheel speeds at sample k, fed the estimate's pose m[:3] or the truth (or nothing);
    ctrl = (law: its index in LAWS, feedback, gains)."""
    law, feedback, gains = ctrl
    if feedback == NONE:
        return plan[1][k, 0], plan[1][k, 1]
    x, y, th = (m[0], m[1], m[2]) if feedback == ESTIMATE else (tx, ty, tth)
    return _pick(law, x, y, th, k, plan, gains)
