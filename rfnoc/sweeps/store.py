"""The sweep directory on disk: ``results.csv`` (appended a chunk at a time, read back tolerating a
torn last line), atomic writes, a full disk, and the directory's lock."""

from __future__ import annotations

import csv
import io
import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..core.metrics import METRICS
from ..files import LOCK_NAME, DirectoryLock, raise_if_disk_full, write_file  # noqa: F401 - re-exported
from .grid import SweepDefinition


def columns(defn: SweepDefinition) -> list[str]:
    return ["run_id", "point", *(a.path for a in defn.axes), "rep", "seed", "status", "reason", *METRICS, "rerun"]


def csv_lines(rows: Sequence[dict[str, Any]]) -> str:
    """Rows made by :func:`make_row` (their keys in the order of :func:`columns`) as CSV lines."""
    buf = io.StringIO()
    plain = (float, int, str)  # written by the csv module as _cell writes them (a float's str is its repr)
    csv.writer(buf, lineterminator="\n").writerows([v if type(v) in plain else _cell(v) for v in r.values()]
                                                   for r in rows)  # fmt: skip
    return buf.getvalue()


def _cell(v: Any) -> str:
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, (list, dict, bool)):  # JSON, so that a reader gets the value back (true, not "True")
        return json.dumps(v)
    return str(v)


def parse_cell(text: str) -> Any:
    """A results.csv cell read back (the inverse of :func:`_cell`): a number, list or boolean where it is one (sweeps
    of earlier versions wrote booleans as True and False)."""
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return {"True": True, "False": False}.get(text, text)


def read_results(path: Path) -> tuple[list[dict[str, str]], bool]:
    """The rows of a ``results.csv`` and whether its last line was torn (cut by a crash: dropped)."""
    header, rows, torn, _ = _read_lines(path)
    return [dict(zip(header, r, strict=True)) for r in rows], torn


def _read_lines(path: Path) -> tuple[list[str], list[list[str]], bool, bool]:
    """Header, the complete rows (as many cells as the header), whether a torn last line was dropped, and
    whether the table is plain: no quote anywhere, so no cell holds a comma, a quote or a line break (the
    usual table). A plain table is split into lines and cells directly, as the csv module would split it
    but 5x faster (a sweep of 10,000 runs: 0.2 s)."""
    text = path.read_text(encoding="utf-8")
    torn = bool(text) and not text.endswith("\n")
    if torn:
        text = text[: text.rfind("\n") + 1]
    plain = '"' not in text  # (read_text has made every line break a \n)
    lines = iter([line.split(",") for line in text.split("\n")[:-1]] if plain else csv.reader(io.StringIO(text)))
    header = next(lines, [])
    return header, [r for r in lines if len(r) == len(header)], torn, plain


def count_errors(path: Path) -> tuple[int, int, str]:
    """The rows of a ``results.csv``, how many have status ``error`` and the first one's reason, read a
    line at a time (a streamed grid's table can hold millions of rows)."""
    runs, errors, first = 0, 0, ""
    if not path.exists():
        return runs, errors, first
    with open(path, newline="", encoding="utf-8") as f:
        lines = csv.reader(f)
        header = next(lines, [])
        status, reason = header.index("status"), header.index("reason")
        for row in lines:
            if len(row) == len(header):
                runs += 1
                if row[status] == "error":
                    errors += 1
                    first = first or row[reason]
    return runs, errors, first


class ResultsTable:
    """``results.csv``: appended one chunk at a time, read back tolerating a torn last line."""

    def __init__(self, path: Path, header: list[str]):
        self.path, self.header = path, header

    def read(self) -> dict[str, dict[str, str]]:
        """Rows by run id; a row cut short by a crash is dropped (it will run again)."""
        if not self.path.exists():
            return {}
        return {r["run_id"]: r for r in read_results(self.path)[0]}

    def cut_torn_tail(self) -> None:
        """Drop a last line left incomplete by a crash, so appends start on a fresh line."""
        if self.path.exists():
            data = self.path.read_bytes()
            if data and not data.endswith(b"\n"):
                with open(self.path, "r+b") as f:
                    f.truncate(data.rfind(b"\n") + 1)

    def append(self, lines: str) -> None:
        """Append whole CSV lines (:func:`csv_lines`), flushed to disk; a failed write (a full disk) is
        undone, so the table never holds a torn line, and raises :class:`DiskFull` or the OSError."""
        header = "" if self.path.exists() else ",".join(self.header) + "\n"
        with open(self.path, "ab") as f:
            size = f.tell()
            try:
                f.write((header + lines).encode("utf-8"))
                f.flush()
                os.fsync(f.fileno())
            except OSError as e:
                _truncate(f, size)
                raise_if_disk_full(e, str(self.path))
                raise

    def rewrite_sorted(self, order: dict[str, int]) -> list[dict[str, str]]:
        """Rewrite atomically, one row per run (the latest), in grid then repetition order."""
        header, lines, _, plain = _read_lines(self.path)
        rid, pt, rep = header.index("run_id"), header.index("point"), header.index("rep")
        latest = {r[rid]: r for r in lines}
        rows = sorted(latest.values(), key=lambda r: (order.get(r[pt], len(order)), int(r[rep])))  # (points not
        # reached this time, by an interrupted resume, after the others)
        if plain:
            text = "".join(",".join(r) + "\n" for r in (header, *rows))  # what the csv module writes of such cells
        else:
            buf = io.StringIO()
            csv.writer(buf, lineterminator="\n").writerows([header, *rows])
            text = buf.getvalue()
        write_atomic(self.path, text)
        return [dict(zip(header, r, strict=True)) for r in rows]


def _truncate(f: Any, size: int) -> None:
    try:
        f.truncate(size)
    except OSError:
        pass  # the torn tail then goes at the next open (cut_torn_tail)


def write_atomic(path: Path, text: str) -> None:
    """Replace ``path`` with ``text`` all at once; on a full disk the old file stays as it was."""
    try:
        write_file(path, text, force=True)
    except OSError as e:
        raise_if_disk_full(e, str(path))
        raise
