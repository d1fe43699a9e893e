"""The checks of the Python API's arguments, one way for every public function: a wrong type is a
``TypeError`` and a wrong value a ``ValueError``, each naming the argument and what it accepts,
never an error from deep inside rfnoc or numpy. ``bool`` is not taken for a number, nor a string
for a number or a sequence of values."""

from __future__ import annotations

import math
import numbers
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from .errors import ArgumentError


def _type(value: Any) -> str:
    return type(value).__name__


def integer(value: Any, name: str, minimum: int | None = 0) -> int:
    """An integer (Python's or numpy's) of at least ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be an integer, not {_type(value)} {value!r}")
    if minimum is not None and value < minimum:
        raise ArgumentError(f"{name} must be an integer of at least {minimum}, not {value}")
    return int(value)


def optional_integer(value: Any, name: str, minimum: int | None = 0) -> int | None:
    return None if value is None else integer(value, name, minimum)


def number(value: Any, name: str) -> float:
    """A finite real number (an int or a float, Python's or numpy's)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a number, not {_type(value)} {value!r}")
    if not math.isfinite(value):
        raise ArgumentError(f"{name} must be a finite number, not {value}")
    return float(value)


def optional_number(value: Any, name: str) -> float | None:
    return None if value is None else number(value, name)


def flag(value: Any, name: str) -> bool:
    if not isinstance(value, bool):
        raise TypeError(f"{name} must be True or False, not {_type(value)} {value!r}")
    return value


def path(value: Any, name: str) -> Path:
    """A file or directory path: a str or an os.PathLike."""
    if not isinstance(value, (str, os.PathLike)) or (isinstance(value, str) and not value):
        raise TypeError(f"{name} must be a path (a str or pathlib.Path), not {_type(value)} {value!r}")
    return Path(value)


def optional_path(value: Any, name: str) -> Path | None:
    return None if value is None else path(value, name)


def output_directory(value: Any, name: str) -> Path | None:
    """A directory to write into (made if absent); an existing file there is refused."""
    out = optional_path(value, name)
    if out is not None and out.exists() and not out.is_dir():
        raise ArgumentError(f"{name}: {out} exists and is not a directory")
    return out


def mapping(value: Any, name: str) -> dict[str, Any]:
    """A mapping of dotted field paths (strings) to values; None is an empty one."""
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise TypeError(f"{name} must be a mapping of dotted field paths to values, e.g. "
                        f"{{'sensing.range': 3.0}}, not {_type(value)}")  # fmt: skip
    for key in value:
        if not isinstance(key, str) or not key.strip():
            raise TypeError(f"{name}: the key {key!r} is not a dotted field path (a non-empty str such as "
                            "'sensing.range')")  # fmt: skip
    return dict(value)


def values(value: Any, name: str) -> tuple[Any, ...]:
    """An axis's values: a list, tuple or array (not a string, which would be split into characters,
    nor a single number), and not empty."""
    import numpy as np

    if isinstance(value, (str, bytes, Mapping)) or not isinstance(value, (Sequence, np.ndarray)):
        raise TypeError(f"{name} must be a list of values, e.g. [2, 3, 4], not {_type(value)} {value!r}")
    out = tuple(v.item() if isinstance(v, np.generic) else v for v in value)  # numpy scalars as Python's
    if not out:
        raise ArgumentError(f"{name} is empty: give at least one value")
    return out


def choice(value: Any, name: str, options: Sequence[str]) -> str:
    if value not in options:
        raise ArgumentError(f"{name} must be one of {', '.join(map(repr, options))}, not {value!r}")
    return str(value)
