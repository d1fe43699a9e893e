"""Where a result came from: rfnoc's version and, from a git checkout, its commit; the versions of
Python and of the libraries the numbers depend on (numpy's and scipy's arithmetic, numba's compiled
engine); the command line; the layout of the random streams. Written into every log
(``rfnoc.provenance``) and into ``sweep.json``; ``rfnoc report`` shows it and warns when compared
results differ in it."""

from __future__ import annotations

import functools
import platform
import subprocess
import sys
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

from .version import __version__

LIBRARIES = ("numpy", "scipy", "numba", "mcap", "pydantic")
# What two results must share for their numbers to be comparable to the bit (the command line may differ).
COMPARED = ("rfnoc", "git_commit", "git_dirty", "python", *LIBRARIES, "stream_version")


@functools.cache
def _git() -> dict[str, str]:
    """The commit of the checkout rfnoc runs from and whether it has uncommitted changes (nothing
    when rfnoc is installed from a wheel or git is missing)."""
    root = Path(__file__).resolve().parent.parent
    if not (root / ".git").exists():
        return {}
    try:
        run = functools.partial(subprocess.run, cwd=root, capture_output=True, text=True, timeout=5, check=True)
        commit = run(["git", "rev-parse", "HEAD"]).stdout.strip()
        dirty = bool(run(["git", "status", "--porcelain", "--untracked-files=no"]).stdout.strip())
    except (OSError, subprocess.SubprocessError):
        return {}
    return {"git_commit": commit, "git_dirty": "true" if dirty else "false"}


@functools.cache
def _versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for lib in LIBRARIES:
        try:
            out[lib] = version(lib)
        except PackageNotFoundError:
            out[lib] = "absent"
    return out


def provenance(command: list[str] | None = None) -> dict[str, str]:
    """The provenance record (string values). ``command``: the command line (default: this
    process's ``sys.argv``)."""
    from .core import STREAM_VERSION

    argv = sys.argv if command is None else command
    return {
        "rfnoc": __version__,
        **_git(),
        **_versions(),
        "stream_version": str(STREAM_VERSION),
        "command": subprocess.list2cmdline([_program(argv[0]), *argv[1:]]) if argv else "",
    }


def _program(argv0: str) -> str:
    name = Path(argv0).name
    return "rfnoc" if name in ("__main__.py", "rfnoc") else name


def differences(records: list[dict[str, str]]) -> dict[str, list[str]]:
    """The compared keys whose values differ between provenance records (records without provenance,
    from earlier versions, are skipped): key -> the distinct values."""
    present = [r for r in records if r]
    out = {}
    for key in COMPARED:
        values = sorted({r.get(key, "unknown") for r in present})
        if len(values) > 1:
            out[key] = values
    return out


def made_by(p: dict[str, str]) -> str:
    """A provenance record in one line: rfnoc's version and commit, the libraries the numbers depend on."""
    commit = (
        f" git {p['git_commit'][:10]}{' (dirty)' if p.get('git_dirty') == 'true' else ''}" if "git_commit" in p else ""
    )
    return (f"rfnoc {p.get('rfnoc')}{commit}, Python {p.get('python')}, numpy {p.get('numpy')}, "
            f"scipy {p.get('scipy')}, numba {p.get('numba')}, streams v{p.get('stream_version')}")  # fmt: skip
