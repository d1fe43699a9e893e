"""Imported by the sweep's forkserver: load the compiled kernel there once, so every worker forked
from it starts with the kernel in memory (rather than each loading it from the disk cache)."""

from . import needs_compile, warm_up

if not needs_compile():  # a kernel not compiled yet is compiled by the sweep itself, once, first
    try:
        warm_up()
    except Exception:  # noqa: BLE001 - a forkserver that fails here would start no worker; they load it themselves
        pass
