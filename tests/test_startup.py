"""What rfnoc imports to start, in a fresh interpreter: the command line itself no numerical library,
a run only what a run uses."""

import subprocess
import sys
from pathlib import Path

from .conftest import CONFIGS

NUMERICAL = {"numpy", "scipy", "pydantic", "mcap", "numba", "yaml"}
NOT_FOR_A_RUN = {"scipy.stats", "scipy.optimize", "matplotlib", "pandas", "dask"}
NOR_THESE = {"rfnoc.sweeps", "rfnoc.calibration", "rfnoc.report", "rfnoc.figures", "rfnoc.stats"}


def modules_after(tmp_path: Path, *argv: str) -> set[str]:
    """The modules loaded once ``rfnoc ARGV`` (or, with no argv, ``import rfnoc.cli``) has run."""
    listing = tmp_path / "modules.txt"
    code = (
        "import sys\n"
        "import rfnoc.cli\n"
        f"sys.argv = ['rfnoc', *{list(argv)!r}]\n"
        f"if len(sys.argv) > 1:\n"
        "    try:\n"
        "        rfnoc.cli.main()\n"
        "    except SystemExit as e:\n"
        "        assert e.code in (0, None), e.code\n"
        f"open({str(listing)!r}, 'w').write(' '.join(sys.modules))\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True)
    return set(listing.read_text().split())


def test_the_command_line_loads_no_numerical_library_to_start_or_to_say_its_version_or_help(tmp_path):
    for argv in ((), ("--version",), ("--help",)):
        assert not modules_after(tmp_path, *argv) & NUMERICAL, argv
    # a command's help: typer's parameter adapters import pydantic themselves; nothing of rfnoc's does
    assert not modules_after(tmp_path, "run", "--help") & (NUMERICAL - {"pydantic"})


def test_a_warm_run_loads_neither_the_statistics_nor_the_sweep_layer(tmp_path):
    """Warm: its plan in the plan cache (a cold one solves the Riccati with scipy.integrate, which
    imports scipy.optimize) and its kernel compiled."""
    run = ("run", str(CONFIGS / "paper.yaml"), "--out", str(tmp_path), "--force")
    modules_after(tmp_path, *run)
    loaded = modules_after(tmp_path, *run)
    assert "numba" in loaded and "rfnoc.engine.kernel" in loaded  # it ran the engine
    assert not loaded & (NOT_FOR_A_RUN | NOR_THESE)
    assert not {m for m in loaded if m.split(".")[0] in {"matplotlib", "pandas", "dask"}}


def test_the_version_is_said_without_the_command_line_and_as_the_command_line_says_it():
    """`rfnoc --version` alone is answered before typer and rich load; with another flag it goes through typer."""
    code = "import sys, rfnoc.__main__ as m; sys.argv = ['rfnoc', '--version']; m.main(); print('typer' in sys.modules)"
    fast = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True).stdout.split("\n")
    assert fast[1] == "False"
    typer = subprocess.run([sys.executable, "-m", "rfnoc", "--debug", "--version"], check=True, capture_output=True,
                           text=True).stdout  # fmt: skip
    assert fast[0] == typer.strip() and fast[0].startswith("rfnoc ")


def test_a_sweep_on_local_workers_is_told_from_its_arguments_before_the_command_line_loads():
    from rfnoc.__main__ import _sweeps_on_local_workers as starts

    assert starts(["sweep", "s.yaml"]) and starts(["sweep", "s.yaml", "--workers", "2"])
    assert starts(["sweep", "s.yaml", "--executor=local", "--workers=4"])
    assert not starts(["run", "s.yaml"]) and not starts(["sweep", "--help"])
    assert not starts(["sweep", "s.yaml", "--workers", "1"]) and not starts(["sweep", "s.yaml", "--workers=1"])
    assert not starts(["sweep", "s.yaml", "--executor", "dask"]) and not starts(["sweep", "s.yaml", "--executor=dask"])
