"""The errors rfnoc raises for what a user gave it, in its own words: each says which file, field or
value is wrong and why. A leaf: it imports nothing of rfnoc's, so the command line can map these to
messages and exit codes without loading a numerical library."""

from __future__ import annotations

import errno
from typing import Any


class ScenarioError(ValueError):
    """A scenario that cannot be used, with where and why."""

    def __init__(self, message: str, source: str | None = None, field: str | None = None, line: int | None = None):
        self.message, self.source, self.field, self.line = message, source, field, line
        where = ":".join(str(p) for p in (source, line) if p is not None)
        super().__init__(": ".join(p for p in (where, field, message) if p))

    def located(self, source: str) -> ScenarioError:
        """This error, said of ``source`` where it names no file of its own."""
        return self if self.source is not None else ScenarioError(self.message, source, self.field, self.line)


class ArgumentError(ValueError):
    """An argument that cannot be used (an output directory that is a file, a value out of its range),
    named as the function names it."""


class SweepError(ValueError):
    """A sweep that cannot run as asked (bad axis, invalid points, a directory in use)."""


class SweepExists(SweepError):
    """A sweep directory that holds this sweep already (resume it, or choose another directory)."""


class FileExists(FileExistsError):
    """The target exists and overwriting it (``force``) was not asked for."""


LogExists = FileExists  # the log's final name is taken and overwriting was not asked for


class UnsafeTarget(ValueError):
    """The target is not a regular file (nor a symlink to one): rfnoc never replaces it."""


class DiskFull(Exception):
    """The disk filled while rfnoc wrote; what was written before is kept consistent."""


def disk_full(e: OSError) -> bool:
    """Whether an OSError is the disk (or the user's quota) being full."""
    return e.errno in (errno.ENOSPC, errno.EDQUOT)


class LogCorrupt(ValueError):
    """A log whose bytes fail a CRC check or do not parse: damaged, cut short or not MCAP."""


class ReplayError(ValueError):
    """A log that cannot be replayed, or changes that do not fit it."""


class CsvError(ValueError):
    """A CSV file that does not hold what its format says, naming the file, line and column."""


class ReportError(ValueError):
    """A path that is not a run log, a directory of logs or a sweep directory."""


class TooLarge(ValueError):
    """Work whose estimate exceeds the limits; the caller may run it anyway if asked to."""

    def __init__(self, estimate: Any, why: str):
        self.estimate = estimate
        super().__init__(f"{estimate.text()}, {why}")


class RiccatiFailure(RuntimeError):
    """The Riccati solution could not be computed or is not positive definite. ``log``: the log that
    records the failed run, where one was written."""

    log: Any = None


class InfeasibleTrajectory(ValueError):
    """The desired trajectory asks for something the robot cannot do."""


class CalibrationError(ValueError):
    """A fit that is no result: a parameter on its optimiser's bound, a likelihood flat in some
    direction (a singular information matrix), or data too thin to fit; the message names the
    parameter and why."""
