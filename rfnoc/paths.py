"""Where rfnoc keeps things on disk: a leaf, so that no module reaches up for a directory's name.

``RFNOC_CACHE_DIR`` moves the cache (default ``~/.cache/rfnoc``: solved plans and, unless
``NUMBA_CACHE_DIR`` is set, compiled kernels); an empty value switches it off."""

from __future__ import annotations

import os
from pathlib import Path

RUNS_DIR = Path("runs")  # logs and sweeps, unless told otherwise (relative: beside the user)


def cache_dir() -> Path | None:
    value = os.environ.get("RFNOC_CACHE_DIR")
    if value is None:
        return Path.home() / ".cache" / "rfnoc"
    return Path(value) if value else None
