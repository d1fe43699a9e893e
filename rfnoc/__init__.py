"""rfnoc: neighbouring optimal control of a differential-drive robot with range-limited RF sensing.

The Python API (the command line is a thin shell over it)::

    import rfnoc
    sc = rfnoc.load("paper", {"sensing.range": 3.0})              # a shipped scenario or a file
    result = rfnoc.run(sc)                                        # RunResult: arrays and metrics
    s = rfnoc.sweep(sc, {"sensing.range": [2, 3, 4]}, seeds=20)   # Sweep: results, aggregate()
    df = s.to_pandas()

``rfnoc.read_log(path)`` reads a run log back as a RunResult, ``rfnoc.open_sweep(directory)`` a
sweep, ``rfnoc.replay(log, {"estimator.kind": "pf"})`` runs another estimator over a logged run (or,
given a scenario, over a recorded run in CSV), ``rfnoc.calibrate(measurements, sensors)`` fits a
sensing model to RSS measurements, ``rfnoc.export(log)`` writes a run as CSV, ``rfnoc.map(sc)`` maps how
well one sample fixes a position over the field and ``rfnoc.design(sc, sensors=N)`` chooses a layout;
``rfnoc.figures`` draws matplotlib Figures from logs and sweep reports.
"""

from __future__ import annotations

from .version import __version__

TYPE_CHECKING = False  # not typing's: importing typing would be most of `import rfnoc` (and of Ctrl-C's window)
if TYPE_CHECKING:
    from typing import Any

    from .api import Sweep, calibrate, design, export, load, map, open_sweep, read_log, replay, run, sweep  # noqa: F401
    from .errors import ScenarioError, SweepError  # noqa: F401
    from .experiment import RunResult  # noqa: F401
    from .scenario import Scenario  # noqa: F401

# Loaded on first use, so that `import rfnoc` stays cheap and has no side effects.
_EXPORTS = {
    "load": "api", "run": "api", "read_log": "api", "replay": "api", "sweep": "api", "open_sweep": "api",
    "Sweep": "api", "calibrate": "api", "export": "api", "scenarios": "api", "init": "api", "map": "api",
    "design": "api",
    "RunResult": "experiment", "Scenario": "scenario", "ScenarioError": "errors", "SweepError": "errors",
}  # fmt: skip
__all__ = ["__version__", *_EXPORTS]


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        import importlib

        return getattr(importlib.import_module(f".{_EXPORTS[name]}", __name__), name)
    raise AttributeError(f"module 'rfnoc' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *_EXPORTS})
