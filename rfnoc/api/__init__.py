"""rfnoc from Python: load a scenario, run it, read a log, sweep a grid, report, calibrate.

Everything the command line does goes through these functions (the CLI only parses flags and
prints): :mod:`.runs` (scenarios, one run, replay, export, recover), :mod:`.sweeps` (grids x
seeds), :mod:`.reports` (reports, figures, calibration), :mod:`.layouts` (bound maps, designed
layouts). Nothing here prints; what takes a while
is told to a ``notify`` callable where one is given. Errors are those of :mod:`rfnoc.errors`, each
naming the file, field or value that is wrong.

    import rfnoc
    sc = rfnoc.load("paper", {"sensing.range": 3.0})  # a shipped scenario, or a file
    result = rfnoc.run(sc)                       # arrays of one closed loop, no file written
    s = rfnoc.sweep(sc, {"sensing.range": [2, 3, 4]}, seeds=20, out="runs/ranges")
    df = s.to_pandas()                           # one row per run, swept values typed

Names load on first use: ``import rfnoc.api`` costs nothing, and a run loads neither the sweeps,
the statistics nor calibration.
"""

from __future__ import annotations

TYPE_CHECKING = False
if TYPE_CHECKING:
    from typing import Any

    from ..calibration import MAX_QUANTIZATION  # noqa: F401
    from ..core.metrics import METRICS, UNITS  # noqa: F401
    from ..log import is_log  # noqa: F401
    from ..paths import RUNS_DIR  # noqa: F401
    from ..provenance import made_by, provenance  # noqa: F401
    from ..stats import AGGREGATED  # noqa: F401
    from ..sweeps import LOG_POLICIES  # noqa: F401
    from ..sweeps.grid import MAX_AXIS_VALUES  # noqa: F401
    from .layouts import (  # noqa: F401
        design,
        design_figure,
        designed_scenario,
        map,
        map_figure,
        map_json,
        write_layout,
        write_map,
    )  # fmt: skip
    from .reports import (  # noqa: F401
        Report,
        calibrate,
        calibration_figure,
        check_figures,
        check_targets,
        report,
        write_figures,
    )  # fmt: skip
    from .runs import (  # noqa: F401
        Recovered,
        Validated,
        export,
        init,
        load,
        read_log,
        read_value,
        recover,
        replay,
        run,
        scenarios,
        schema,
        validate,
    )  # fmt: skip
    from .sweeps import Sweep, open_sweep, sweep  # noqa: F401

RANGE_PATH = "sensing.range"  # the field a sweep's range axis sets

_EXPORTS = {
    **dict.fromkeys(["Report", "calibrate", "calibration_figure", "check_figures", "check_targets", "report",
                     "write_figures"], "api.reports"),
    **dict.fromkeys(["Recovered", "Validated", "export", "init", "load", "read_log", "read_value", "recover",
                     "replay", "run", "scenarios", "schema", "validate"], "api.runs"),
    **dict.fromkeys(["Sweep", "open_sweep", "sweep"], "api.sweeps"),
    **dict.fromkeys(["map", "design", "designed_scenario", "write_layout", "write_map", "map_json", "map_figure",
                     "design_figure"], "api.layouts"),
    "METRICS": "core.metrics", "UNITS": "core.metrics", "AGGREGATED": "stats", "MAX_AXIS_VALUES": "sweeps.grid",
    "MAX_QUANTIZATION": "calibration", "LOG_POLICIES": "sweeps", "made_by": "provenance",
    "provenance": "provenance", "is_log": "log", "RUNS_DIR": "paths",
}  # fmt: skip
__all__ = ["RANGE_PATH", *_EXPORTS]


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        import importlib

        return getattr(importlib.import_module(f"rfnoc.{_EXPORTS[name]}"), name)
    raise AttributeError(f"module 'rfnoc.api' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *_EXPORTS})
