"""Errors become messages and exit codes, in one place: a library error is said in its own words
(exit 2: what was given is wrong; 1: a fault met while working, such as a full disk or a failed
solve), Ctrl-C exits 130 and SIGTERM 143 with one line, an unexpected error is one line unless
``--debug``."""

from __future__ import annotations

import functools
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any, NoReturn

import typer

from ..errors import (
    ArgumentError,
    CalibrationError,
    CsvError,
    DiskFull,
    FileExists,
    LogCorrupt,
    ReplayError,
    ReportError,
    RiccatiFailure,
    ScenarioError,
    SweepError,
    SweepExists,
    TooLarge,
    UnsafeTarget,
    disk_full,
)  # fmt: skip
from .app import STATE, app, err, fail

ALLOW_LARGE = "pass --allow-large to run it anyway"
# Said in their own words, exit 2: what the user gave cannot be used.
USER_ERRORS = (
    ArgumentError,
    SweepError,
    ReplayError,
    LogCorrupt,
    CsvError,
    ReportError,
    CalibrationError,
    UnsafeTarget,
)


class OptionError(ValueError):
    """A flag's value that cannot be read (--range, --set): said as it is, exit 2."""


class Terminated(KeyboardInterrupt):
    """SIGTERM, handled like Ctrl-C: a clean stop."""


# A Ctrl-C or a SIGTERM arrived; its one line was printed. (Raised inside a library's callback, e.g.
# numba's while it compiles, the signal's exception may come out as another error: it is still a stop.)
SIGNALLED = {"interrupt": False, "terminate": False, "said": False}


def on_sigterm(signum: int, frame: Any) -> None:
    SIGNALLED["terminate"] = True
    raise Terminated


def on_sigint(signum: int, frame: Any) -> None:
    SIGNALLED["interrupt"] = True
    raise KeyboardInterrupt


def unraisable(u: Any) -> None:
    """Python's report of an exception in a finalizer, except after a Ctrl-C or SIGTERM: then it is an
    object the stop cut short while it was built (a ``ZipFile`` interrupted in its constructor, whose
    ``__del__`` then fails; seen in CI), part of the stop, not news (``--debug`` shows it)."""
    if STATE["debug"] or not (SIGNALLED["interrupt"] or SIGNALLED["terminate"]):
        sys.__unraisablehook__(u)


def interrupted(e: KeyboardInterrupt | None, what: str = "") -> NoReturn:
    """Ctrl-C (exit 130) or SIGTERM (143): one line, no traceback."""
    terminated = isinstance(e, Terminated) or (e is None and SIGNALLED["terminate"])
    err.print(f"{'terminated' if terminated else 'interrupted'}{': ' + what if what else ''}", highlight=False)
    SIGNALLED["said"] = True
    raise typer.Exit(143 if terminated else 130)


def oserror(e: OSError) -> str:
    return f"{e.strerror or e}{f': {e.filename}' if e.filename else ''}"


@contextmanager
def said(
    source: object = None, *, writing: str = "the output", stopped: str | Callable[[], str] = "",
    full: Callable[[], str] = lambda: "", values: bool = False,
) -> Iterator[None]:  # fmt: skip
    """Every error a command may meet, as a message and an exit code. ``source``: the file the command
    reads (named where an error does not name it); ``writing``: what an OSError failed to write;
    ``stopped``: what a Ctrl-C leaves behind; ``full``: what a full disk leaves behind; ``values``:
    a ValueError is the user's (a value of the input), not rfnoc's."""
    where = f"{source}: " if source is not None else ""
    try:
        yield
    except typer.Exit:
        raise
    except ScenarioError as e:
        fail(str(e.located(str(source)) if source is not None else e))
    except SweepExists as e:
        fail(f"{e}: pass --resume to continue it, or another --out")
    except FileExists as e:
        fail(f"{e}; pass --force to overwrite it")
    except TooLarge as e:
        fail(f"{where or 'this is too large: '}{e}; {ALLOW_LARGE}")
    except RiccatiFailure as e:
        fail(f"{where}{e}" + (f"; the log {e.log} records it" if e.log is not None else ""), code=1)
    except DiskFull as e:
        fail(f"{e}{full()}", code=1)
    except (OptionError, *USER_ERRORS) as e:
        fail(str(e))
    except KeyboardInterrupt as e:
        interrupted(e, stopped() if callable(stopped) else stopped)
    except ImportError as e:  # an extra not installed (matplotlib for figures): its message says which
        if SIGNALLED["interrupt"] or SIGNALLED["terminate"]:
            interrupted(None, stopped() if callable(stopped) else stopped)
        fail(str(e))
    except OSError as e:
        fail(f"cannot write {writing}: {oserror(e)}", code=1 if disk_full(e) else 2)
    except ValueError as e:
        if not values:
            raise
        fail(str(e))
    except Exception:
        if SIGNALLED["interrupt"] or SIGNALLED["terminate"]:  # a Ctrl-C inside numba's compiler, as its own error
            interrupted(None, stopped() if callable(stopped) else stopped)
        raise


def command(name: str) -> Callable[[Callable[..., None]], Callable[..., None]]:
    """``@app.command(name)`` with :func:`said` around the command (what its own ``said`` leaves)."""

    def register(f: Callable[..., None]) -> Callable[..., None]:
        @functools.wraps(f)
        def handled(*args: Any, **kwargs: Any) -> None:
            with said():
                f(*args, **kwargs)

        return app.command(name)(handled)

    return register
