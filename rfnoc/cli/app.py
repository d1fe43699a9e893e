"""The typer app, its two consoles (stdout for results, stderr for everything else) and ``fail``."""

from __future__ import annotations

import os
import sys
from typing import Annotated, NoReturn

import typer
from rich.console import Console
from rich.markup import escape

USER_HELP = """A differential-drive robot tracks a planned trajectory while it estimates its pose from the
signal strength of RF sensors it hears only within a limited range: run that closed loop, sweep it
over grids of parameters and seeds, and report how tracking degrades.

\b
  rfnoc run paper                      one run: an MCAP log and its metrics
  rfnoc sweep paper --range 2:6:0.5    a grid x 100 seeds, in parallel
  rfnoc report runs/paper-sweep-XXXXXXXX --plot figures/
  rfnoc map paper --plot figures/      what a layout hears, how well it fixes
  rfnoc scenarios                      the shipped scenarios (rfnoc init NAME)

From Python: import rfnoc (rfnoc.load, rfnoc.run, rfnoc.sweep). See rfnoc COMMAND --help."""

app = typer.Typer(add_completion=True, no_args_is_help=True, help=USER_HELP, pretty_exceptions_enable=False)
# Piped output (files, CI logs) is not cut to 80 columns: tables stay one line per row.
out = Console(width=None if sys.stdout.isatty() else 160)
err = Console(stderr=True)
STATE = {"debug": False}  # --debug: an unexpected error shows its traceback


def _closed_pipe() -> None:
    """stdout's reader closed the pipe (``rfnoc report ... | head``): it had enough, a clean exit (rich's
    own exits 1). Later writes and the final flush go to /dev/null."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    raise SystemExit(0)


out.on_broken_pipe = _closed_pipe  # type: ignore[method-assign]


@app.callback()
def _root(
    debug: Annotated[bool, typer.Option("--debug", help="show the traceback of an unexpected error")] = False,
    version: Annotated[
        bool,
        typer.Option("--version", help="print rfnoc's version and exit", callback=lambda v: _version(v), is_eager=True),
    ] = False,
) -> None:
    STATE["debug"] = debug


def _version(asked: bool) -> None:
    if asked:
        from .. import api

        print(api.made_by(api.provenance([])))
        raise typer.Exit()


def fail(message: str, code: int = 2) -> NoReturn:
    # escaped: a message quoting brackets (a list, "rfnoc[plot]") is text, not console markup
    err.print(f"[bold red]error:[/] {escape(message)}", highlight=False, soft_wrap=True)
    raise typer.Exit(code)


def warn(message: str) -> None:
    err.print(f"[yellow]warning:[/] {escape(message)}", highlight=False)


def say(message: str) -> None:
    """A line on stderr about what is happening (the library's ``notify``)."""
    err.print(message, highlight=False)
