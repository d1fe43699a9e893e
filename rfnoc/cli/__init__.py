"""The command line: thin shells over :mod:`rfnoc.api`. Flags are parsed here, library errors become
messages (worded with the flags) and exit codes (:mod:`.errors`), results become tables
(:mod:`.tables`). One module per command group: :mod:`.runs` (run, replay, export, recover),
:mod:`.sweep`, :mod:`.report`, :mod:`.calibrate`, :mod:`.layouts` (map, design), :mod:`.scenarios`
(scenarios, init, validate, schema). Nothing below the API is imported, and nothing numerical until a command runs."""

from __future__ import annotations

import signal
import sys

from rich.markup import escape

from . import calibrate, layouts, report, runs, scenarios, sweep  # noqa: F401 - registers the commands
from .app import STATE, app, err
from .errors import SIGNALLED, Terminated, on_sigint, on_sigterm, oserror, unraisable


def main() -> None:
    signal.signal(signal.SIGINT, on_sigint)
    signal.signal(signal.SIGTERM, on_sigterm)  # every command stops as on Ctrl-C: part files removed, one line
    sys.unraisablehook = unraisable
    try:
        app()  # usage errors, Exit and Abort are handled by typer; anything else comes here
    except KeyboardInterrupt as e:
        terminated = isinstance(e, Terminated)
        err.print("terminated" if terminated else "interrupted")
        sys.exit(143 if terminated else 130)
    except SystemExit as e:  # typer turns a Ctrl-C it catches into a silent exit 130: say it
        if e.code == 130 and not SIGNALLED["said"]:
            err.print("interrupted")
        if e.code == 1 and type(sys.stdout).__name__ == "PacifyFlushWrapper":
            sys.exit(0)  # click met a closed pipe (rfnoc report ... | head): the reader had enough, a clean exit
        raise
    except Exception as e:
        if STATE["debug"]:
            raise
        if SIGNALLED["terminate"] or SIGNALLED["interrupt"]:  # e.g. an import cut short by Ctrl-C: ImportError
            err.print("terminated" if SIGNALLED["terminate"] else "interrupted")
            sys.exit(143 if SIGNALLED["terminate"] else 130)
        if isinstance(e, OSError):
            from ..errors import disk_full

            full = "no space left on the device: " if disk_full(e) else ""
            err.print(f"[bold red]error:[/] {full}{escape(oserror(e))}", highlight=False)
            sys.exit(1)
        err.print(f"[bold red]internal error:[/] {type(e).__name__}: {escape(str(e))} (run with --debug for the "
                  "traceback)", highlight=False)  # fmt: skip
        sys.exit(1)
