"""A disk cache of solved plans (nominal and Riccati gains), so repeated runs skip the solve.

The plan depends only on robot, time, trajectory, nominal and controller; the key is a
digest of those fields, the versions of rfnoc, numpy and scipy and the source of the modules
that compute it (the scenario's conversion among them), so editing the code or upgrading the
solver never reuses a stale plan. Entries are written atomically; one that
cannot be read is recomputed, never trusted. ``RFNOC_CACHE_DIR`` moves the cache
(default ``~/.cache/rfnoc``); set it to an empty string to switch the cache off.
"""

from __future__ import annotations

import functools
import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np

from .core import kinematics, nominal, riccati, trajectories
from .core.model import Plan
from .core.nominal import Nominal
from .core.riccati import Gains
from .files import atomic_path
from .paths import cache_dir
from .scenario import Scenario, convert
from .version import __version__

PLAN_FIELDS = ("time", "robot", "trajectory", "nominal", "controller")
_ARRAYS = ("t", "desired", "pose", "u", "P", "C")


@functools.cache
def _source_digest() -> str:
    """rfnoc's version, the versions of the libraries that solve the plan, and the source of the modules
    that compute it from a scenario (the scenario's conversion among them)."""
    import scipy

    h = hashlib.sha256(f"{__version__} numpy {np.__version__} scipy {scipy.__version__}".encode())
    for module in (kinematics, nominal, riccati, trajectories, convert):
        h.update(Path(module.__file__ or "").read_bytes())
    return h.hexdigest()


def plan_key(scenario: Scenario, resolved: dict[str, Any] | None = None) -> str:
    """The plan's cache key; ``resolved``: the scenario's JSON dump, where the caller has it already."""
    resolved = scenario.model_dump(mode="json") if resolved is None else resolved
    fields = json.dumps({k: resolved[k] for k in PLAN_FIELDS}, sort_keys=True)
    return hashlib.sha256((_source_digest() + fields).encode()).hexdigest()[:32]


def load(scenario: Scenario) -> Plan | None:
    root = cache_dir()
    if root is None:
        return None
    path = root / f"plan-{plan_key(scenario)}.npz"
    try:
        with np.load(path) as data:
            a = {k: np.array(data[k]) for k in _ARRAYS}
    except (OSError, KeyError, ValueError, EOFError):
        return None  # absent or damaged: solve again
    return Plan(Nominal(a["t"], a["desired"], a["pose"], a["u"]), Gains(a["P"], a["C"]))


def store(scenario: Scenario, plan: Plan) -> None:
    root = cache_dir()
    if root is None:
        return
    try:
        root.mkdir(parents=True, exist_ok=True)
        path = root / f"plan-{plan_key(scenario)}.npz"
        n, g = plan.nominal, plan.gains
        with atomic_path(path, force=True) as part, open(part, "wb") as f:
            np.savez(f, t=n.t, desired=n.desired, pose=n.pose, u=n.u, P=g.P, C=g.C)
    except (OSError, ValueError):
        pass  # a cache that cannot be written only costs time
