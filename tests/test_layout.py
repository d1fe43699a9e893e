"""The layout the project set itself, checked: layers import only downwards, the command line only
the API (and the error types, and its own modules), no module grows past a page or two."""

from __future__ import annotations

import ast
from pathlib import Path

from .conftest import ROOT

PACKAGE = ROOT / "rfnoc"
# From the bottom: each layer may import its own and those below, never one above.
LAYERS = [
    {"version", "paths", "errors", "checks", "budget", "files"},  # leaves
    {"core"},  # the pure numerical core: the maths, and the numpy oracle
    {"engine"},  # the compiled engine
    {"scenario", "provenance"},  # scenario files and what made the numbers
    {
        "plan_cache",
        "log",
        "recordings",
        "packets",
        "viz",
        "steps",
    },  # files: plans, logs, CSV, Foxglove, per-step statistics
    {"experiment"},  # a scenario prepared, run and logged
    {"replays", "calibration", "stats", "sweeps", "executors", "layouts"},  # what is built on runs
    {"report"},  # reading results back
    {"figures"},  # drawing them
    {"api"},  # rfnoc from Python
    {"cli", "__main__"},  # the command line
]
LAYER = {name: i for i, names in enumerate(LAYERS) for name in names}
MAX_LINES = 400


def modules() -> list[Path]:
    return sorted(p for p in PACKAGE.rglob("*.py") if "__pycache__" not in p.parts)


def top(path: Path) -> str:
    """The part of rfnoc a file belongs to: ``rfnoc/sweeps/grid.py`` -> sweeps."""
    return path.relative_to(PACKAGE).parts[0].removesuffix(".py")


def imported(path: Path) -> set[str]:
    """The rfnoc modules a file imports (anywhere in it), as dotted names below rfnoc."""
    package = list(path.relative_to(PACKAGE).parent.parts)
    names = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                target = [*base, *(node.module.split(".") if node.module else [])]
            elif node.module and node.module.split(".")[0] == "rfnoc":
                target = node.module.split(".")[1:]
            else:
                continue
            for alias in node.names:  # "from . import api" names a module
                names.add(".".join([*target, alias.name] if not target else target))
        elif isinstance(node, ast.Import):
            names |= {a.name.removeprefix("rfnoc.") for a in node.names if a.name.startswith("rfnoc.")}
    return names


def test_every_part_of_rfnoc_has_a_layer():
    assert {top(p) for p in modules()} - {"__init__"} <= set(LAYER)


def test_no_import_runs_from_a_lower_layer_to_a_higher_one():
    upward = []
    for path in modules():
        here = top(path)
        if here == "__init__":
            continue  # the package's front: it names the API's functions, loaded on first use
        for name in imported(path):
            there = name.split(".")[0]
            if LAYER.get(there, -1) > LAYER[here]:
                upward.append(f"{path.relative_to(ROOT)} imports rfnoc.{name}")
    assert not upward, "\n".join(upward)


def test_the_command_line_imports_only_the_api_the_errors_and_itself():
    for path in (PACKAGE / "cli").glob("*.py"):
        others = {n for n in imported(path) if n.split(".")[0] not in ("api", "errors", "cli")}
        assert not others, f"{path.name} imports {others}"


def test_no_module_is_longer_than_a_page_or_two():
    long = {str(p.relative_to(ROOT)): n for p in modules() if (n := len(p.read_text().splitlines())) > MAX_LINES}
    assert not long, long


def test_the_log_distance_mean_is_defined_once_in_the_core_and_once_in_the_engine():
    """The formula ``10 n log10(D / d0)`` (the engine's ``a ln D^2``, a = 5 n / ln 10) appears where it is defined."""
    where = [str(p.relative_to(PACKAGE)) for p in modules() if "10.0 * exponent * np.log10" in p.read_text()]
    assert where == ["core/sensing/log_distance.py"]
    jitted = [str(p.relative_to(PACKAGE)) for p in modules() if "f.a * vector_math.log(" in p.read_text()]
    assert jitted == ["engine/log_distance.py"]
