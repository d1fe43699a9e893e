"""Flags whose values have a syntax of their own: ``--range``, ``--set``, ``--baseline``, input files."""

from __future__ import annotations

import math
import stat
from pathlib import Path
from typing import Any, NamedTuple

from .app import fail
from .errors import OptionError


class Setting(NamedTuple):
    """A swept or set field: its dotted path and values."""

    path: str
    values: tuple[Any, ...]


def _number(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise OptionError(f"--range: {text!r} is not a number") from None
    if not math.isfinite(value):
        raise OptionError(f"--range: {text!r} is not finite")
    return value


def parse_range(text: str) -> Setting:
    """``start:stop:step`` (stop included) or a comma list, for the sensing range."""
    from .. import api

    if not text.strip():
        raise OptionError("--range is empty: give start:stop:step (e.g. 1:8:0.5) or a list (e.g. 2,3,4)")
    if ":" in text:
        parts = text.split(":")
        if len(parts) != 3:
            raise OptionError(f"--range {text!r}: write start:stop:step, e.g. 1:8:0.5")
        start, stop, step = (_number(p) for p in parts)
        if step <= 0 or stop < start:
            raise OptionError(f"--range {text!r}: need step > 0 and stop >= start")
        if not (stop - start) / step < api.MAX_AXIS_VALUES:
            raise OptionError(f"--range {text!r}: {(stop - start) / step + 1:.3g} values; an axis has at most 1e6")
        n = int(math.floor((stop - start) / step + 1e-9)) + 1
        values = [float(f"{start + i * step:.12g}") for i in range(n)]
    else:
        values = [_number(v) for v in split_values(text, f"--range {text!r}")]
    return Setting(api.RANGE_PATH, tuple(values))


def split_values(text: str, where: str = "") -> list[str]:
    """Split on commas outside brackets and quotes, so ``[1,2],[3,4]`` gives two values and ``"a,b"`` one."""
    out, depth, quote, cur = [], 0, "", ""
    for ch in text:
        if quote:
            quote = "" if ch == quote else quote
        elif ch in "'\"" and not cur.strip():  # a quoted value, as YAML reads one (robot's is plain)
            quote = ch
        else:
            depth += ch in "[{"
            depth -= ch in "]}"
        if ch == "," and depth == 0 and not quote:
            out.append(cur)
            cur = ""
        else:
            cur += ch
    out.append(cur)
    where = where or repr(text)
    if quote:
        raise OptionError(f"{where}: a quote ({quote}) is not closed")
    if len(out) == 1 and not out[0].strip():
        raise OptionError(f"{where}: no value given")
    if any(not v.strip() for v in out):
        raise OptionError(f"{where}: an empty value between commas")
    return [v.strip() for v in out]


def parse_set(text: str) -> Setting:
    """``dotted.path=v1,v2,...``; each value is read as YAML (numbers, lists, strings), with the guards of
    a scenario file's YAML (decimal numbers, no alias expansion beyond a file's size)."""

    path, sep, values = text.partition("=")
    if not sep or not path.strip():
        raise OptionError(f"--set {text!r}: write FIELD=V1,V2,... e.g. noise.measurement.std=0.1,0.2")
    try:
        parsed = tuple(value_of(v, path.strip()) for v in split_values(values, f"--set {text!r}"))
    except OptionError:
        raise
    except ValueError as e:
        raise OptionError(f"--set {text!r}: a value is not valid YAML ({e})") from None
    return Setting(path.strip(), parsed)


def value_of(text: str, path: str) -> Any:
    """A value of ``--set``/``--baseline``: YAML, or ``@FILE``, that YAML file's content (a file holding
    only ``LAST: ...``, LAST the field's last part, gives what it holds: ``sensors=@layout.yaml`` takes
    the ``sensors:`` block ``rfnoc design --out`` writes)."""
    from .. import api

    if not text.startswith("@"):
        return api.read_value(text)
    file = Path(text[1:])
    try:
        content = file.read_text(encoding="utf-8")
    except OSError as e:
        raise OptionError(f"{path}={text}: {file} cannot be read ({e.strerror or e})") from None
    try:
        value = api.read_value(content)
    except ValueError as e:
        raise OptionError(f"{path}={text}: {file} is not valid YAML ({e})") from None
    last = path.rpartition(".")[2]
    if isinstance(value, dict) and list(value) == [last]:
        return value[last]
    return value


def single_values(texts: list[str] | None) -> dict[str, Any]:
    """``--set path=value`` of run, replay and validate: the sweep's syntax, one value each, each field once."""
    changes: dict[str, Any] = {}
    for text in texts or []:
        path, values = parse_set(text)
        if len(values) != 1:
            raise OptionError(f"--set {text!r}: give one value (a list of values is a sweep: rfnoc sweep --set)")
        if path in changes:
            raise OptionError(
                f"--set {path} is given twice ({changes[path]!r} and {values[0]!r}): give each field once"
            )
        changes[path] = values[0]
    return changes


def baseline_of(text: str) -> tuple[str, Any]:
    """``--baseline FIELD=VALUE``, the value read as YAML (as in --set)."""
    field, sep, value = text.partition("=")
    if not sep or not field.strip() or not value.strip():
        raise OptionError(f"--baseline {text!r}: write FIELD=VALUE, e.g. controller.feedback=estimate")
    try:
        return field.strip(), value_of(value.strip(), field.strip())
    except OptionError:
        raise
    except ValueError as e:
        raise OptionError(f"--baseline {text!r}: the value is not valid YAML ({e})") from None


def input_file(path: Path) -> None:
    """Refuse (exit 2) an input that is not a file that can be read, saying which of the reasons it is."""
    try:
        st = path.stat()
    except FileNotFoundError:
        fail(f"{path}: no such file" + (" (a symlink to nothing)" if path.is_symlink() else ""))
    except OSError as e:  # a symlink loop, a permission
        fail(f"{path}: cannot be read: {e.strerror or e}")
    if stat.S_ISDIR(st.st_mode):
        fail(f"{path}: is a directory, not a file")
